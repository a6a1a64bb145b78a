//! The crane as a PPO task: the [`PpoEnv`] over `crane_sim::Env`, with the curriculum's
//! knobs (reach tolerance, obstacle scale and shifts, target draws, scene shares, stage
//! reward terms).

use std::sync::Arc;

use crane_core::{Action, DVec3, Outcome, RewardSpec, Scenario, SceneKind, Task};
use crane_sim::{Env, SimConfig};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::env::{EnvStep, PpoEnv};
use crate::error::{PpoError, RewardTermError};
use crate::layout::{ObsLayout, TIP_ACTION_DIM, mix_len};
use crate::recipe::RewardOverrides;

/// The crane simulation as a [`PpoEnv`]: actions in `[-1, 1]^3` are boom-tip increments
/// scaled by the scenario's `max_tip_step_m`; rewards are the scenario's (paper, Table 2).
///
/// An environment may hold a mix of scenarios (for example the loading and the unloading
/// scene of one site): each episode's seed picks one of them, uniformly or in the shares
/// of [`CraneEnv::set_scene_weights`], and then its target, so a run stays a function of
/// its seed.
pub struct CraneEnv {
    envs: Vec<Env>,
    base: Vec<Arc<Scenario>>,
    current: usize,
    tol: Option<f64>,
    swing_term: bool,
    /// The reward of each of `base` with the curriculum stage's terms applied (the
    /// swing term aside).
    stage_reward: Vec<RewardSpec>,
    obstacle_scale: f64,
    /// The obstacle height scale each of `envs` was built with.
    built_scale: Vec<f64>,
    /// The largest horizontal obstacle offset of an episode, in x and in y (m; 0: none).
    obstacle_shift: f64,
    /// The obstacle offset each of `envs` was built with.
    built_shift: Vec<DVec3>,
    /// Targets drawn per episode, of which the one nearest to an obstacle is used (1: the
    /// seed's own target).
    target_draws: u32,
    /// Episode shares of the scenes (none: uniform).
    scene_weights: Option<Vec<f64>>,
    layout: ObsLayout,
    len: usize,
    last_outcome: Option<Outcome>,
}

impl CraneEnv {
    /// An environment of `scenario` read through `layout`.
    pub fn new(scenario: Arc<Scenario>, layout: ObsLayout) -> Result<CraneEnv, PpoError> {
        CraneEnv::mix(&[scenario], layout)
    }

    /// An environment whose episodes are drawn from `scenarios` (at least one; all must
    /// give the same observation length under `layout`).
    pub fn mix(scenarios: &[Arc<Scenario>], layout: ObsLayout) -> Result<CraneEnv, PpoError> {
        let len = mix_len(scenarios, layout)?;
        let envs = scenarios
            .iter()
            .map(|s| {
                let task = Task::sample(Arc::clone(s), 0);
                Env::new(task, SimConfig::default()).map_err(PpoError::from)
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(CraneEnv {
            built_scale: vec![1.0; envs.len()],
            obstacle_shift: 0.0,
            built_shift: vec![DVec3::ZERO; envs.len()],
            target_draws: 1,
            scene_weights: None,
            envs,
            base: scenarios.to_vec(),
            current: 0,
            tol: None,
            swing_term: true,
            stage_reward: scenarios.iter().map(|s| s.reward).collect(),
            obstacle_scale: 1.0,
            layout,
            len,
            last_outcome: None,
        })
    }

    /// `n` environments of `scenario`.
    pub fn many(
        scenario: &Arc<Scenario>,
        layout: ObsLayout,
        n: usize,
    ) -> Result<Vec<CraneEnv>, PpoError> {
        CraneEnv::many_mix(std::slice::from_ref(scenario), layout, n)
    }

    /// `n` environments drawing their episodes from `scenarios`.
    pub fn many_mix(
        scenarios: &[Arc<Scenario>],
        layout: ObsLayout,
        n: usize,
    ) -> Result<Vec<CraneEnv>, PpoError> {
        (0..n).map(|_| CraneEnv::mix(scenarios, layout)).collect()
    }

    /// Uses reach tolerance `tol_m` from the next episode on (a curriculum stage); the
    /// rest of the scenarios stays as given.
    pub fn set_reach_tol(&mut self, tol_m: f64) {
        self.tol = Some(tol_m);
    }

    /// Whether the swing term r2 (`p2 * theta / theta_thr`) counts, from the next episode
    /// on (a curriculum stage; the term is 0 while off). The rest of the reward stays.
    pub fn set_swing_term(&mut self, on: bool) {
        self.swing_term = on;
    }

    /// Replaces reward terms over each scene's `[reward]` from the next episode on (a
    /// curriculum stage); no terms is the scenes' own reward. Terms that a scene's reward
    /// refuses are an error, and the reward stays as it was.
    pub fn set_stage_reward(&mut self, terms: &RewardOverrides) -> Result<(), RewardTermError> {
        let rewards = self
            .base
            .iter()
            .map(|s| terms.apply(&s.reward))
            .collect::<Result<Vec<_>, _>>()?;
        self.stage_reward = rewards;
        Ok(())
    }

    /// The reward of the current episode.
    pub fn reward(&self) -> &RewardSpec {
        &self.envs[self.current].scenario().reward
    }

    /// Scales the heights of the scenes' obstacles by `scale` about the ground from the
    /// next episode on (a curriculum stage; see `StaticScene::scale_obstacle_heights`):
    /// 1 is the scenes as given. The lidar, the collisions and the targets see the scaled
    /// obstacles.
    pub fn set_obstacle_scale(&mut self, scale: f64) {
        self.obstacle_scale = scale;
    }

    /// The obstacle height scale of the current episode.
    pub fn obstacle_scale(&self) -> f64 {
        self.built_scale[self.current]
    }

    /// Moves the scenes' obstacles, all together, by a horizontal offset drawn per
    /// episode from its seed, uniform in `[-max_m, max_m]` in x and in y, from the next
    /// episode on (a curriculum's training-scene randomisation, see
    /// `StaticScene::shift_obstacles`); 0 is the scenes as given. An episode whose moved
    /// obstacles would hold the payload at its start or at its target keeps them where
    /// the scene has them.
    pub fn set_obstacle_shift(&mut self, max_m: f64) {
        self.obstacle_shift = max_m;
    }

    /// From the next episode on, draws `draws` targets from the region for each episode
    /// and uses the one nearest to an obstacle of its scene (a curriculum's focus on the
    /// targets just behind an obstacle, see [`near_target_seed`]); 1 is the seed's own
    /// target. Scenes without obstacles draw as with 1.
    pub fn set_target_draws(&mut self, draws: u32) {
        self.target_draws = draws.max(1);
    }

    /// From the next episode on, each episode's seed picks scene `i` of the mix with
    /// probability `weights[i] / sum(weights)` (a curriculum's episode shares, see
    /// `Stage::scene_weights`); `None` is uniform. One weight per scene, finite, at least
    /// 0, not all 0 (checked by `Curriculum::validate`).
    pub fn set_scene_weights(&mut self, weights: Option<&[f64]>) {
        self.scene_weights = weights.map(<[f64]>::to_vec);
    }

    /// The obstacle offset of the current episode (m).
    pub fn obstacle_offset(&self) -> DVec3 {
        self.built_shift[self.current]
    }

    /// The reach tolerance of the current episode (m).
    pub fn reach_tol(&self) -> f64 {
        self.envs[self.current].scenario().limits.reach_tol_m
    }

    /// The scenario of the current episode.
    pub fn scenario(&self) -> &Arc<Scenario> {
        self.envs[self.current].scenario()
    }

    /// How the last finished episode ended.
    pub fn last_outcome(&self) -> Option<&Outcome> {
        self.last_outcome.as_ref()
    }
}

/// The obstacle offset of the episode of `seed` in `scenario` with obstacle heights
/// scaled by `scale`: uniform in `[-max_m, max_m]` in x and in y (a stream of its own, so
/// the target drawn from the same seed is the same), or zero when `max_m` is 0 or the
/// moved obstacles would come within `SHIFT_CLEARANCE_M` of the payload at its start or
/// at the episode's target.
fn draw_obstacle_offset(scenario: &Arc<Scenario>, seed: u64, max_m: f64, scale: f64) -> DVec3 {
    if max_m <= 0.0 {
        return DVec3::ZERO;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(SHIFT_STREAM);
    let d = DVec3::new(
        rng.random_range(-max_m..=max_m),
        rng.random_range(-max_m..=max_m),
        0.0,
    );
    let mut scene = scenario.scene.clone();
    scene.items.retain(|i| i.kind == SceneKind::Obstacle);
    if scale != 1.0 {
        scene.scale_obstacle_heights(scale);
    }
    scene.shift_obstacles(d);
    let p = &scenario.payload;
    let padded = p.padded_shape(SHIFT_CLEARANCE_M);
    let target = Task::sample(Arc::clone(scenario), seed).target;
    let blocked = [p.start, target].into_iter().any(|c| {
        !scene
            .intersecting(padded.as_ref(), &p.pose_at(c, p.yaw_rad))
            .is_empty()
    });
    if blocked { DVec3::ZERO } else { d }
}

/// The seed whose target an episode of `seed` uses when `draws` targets are drawn from the
/// region of `scenario` and the one nearest to an obstacle is kept: the candidates are
/// `seed` itself and `draws - 1` seeds derived from it, each giving its target as
/// `Task::sample` draws it; the distance is the payload's (at the target, in the start's
/// yaw) to the nearest obstacle of the scene as given. The first of equal ones wins, so
/// `draws` 1, or a scene without obstacles, gives `seed`.
pub fn near_target_seed(scenario: &Arc<Scenario>, seed: u64, draws: u32) -> u64 {
    if draws <= 1 {
        return seed;
    }
    let p = &scenario.payload;
    let shape = p.shape();
    let distance = |s: u64| {
        let target = Task::sample(Arc::clone(scenario), s).target;
        scenario
            .scene
            .obstacle_distance(shape.as_ref(), &p.pose_at(target, p.yaw_rad))
    };
    let Some(mut best_d) = distance(seed) else {
        return seed;
    };
    let mut best = seed;
    for j in 1..u64::from(draws) {
        let s = Task::episode_seed(seed ^ NEAR_TARGET_SALT, j as u32);
        if let Some(d) = distance(s)
            && d < best_d
        {
            (best, best_d) = (s, d);
        }
    }
    best
}

/// Mixed into an episode seed before deriving the extra target draws from it.
const NEAR_TARGET_SALT: u64 = 0x4e45_4152_5447_5453;

/// The ChaCha stream of the obstacle offset (the target is drawn on stream 0).
const SHIFT_STREAM: u64 = 0x0053_4849_4654;

/// How close a moved obstacle may come to the payload at its start or its target (m).
pub const SHIFT_CLEARANCE_M: f64 = 0.3;

/// Which of `n` scenarios an episode seed picks (SplitMix64 finaliser, so that the choice
/// is unrelated to the target drawn from the same seed).
fn pick(seed: u64, n: usize) -> usize {
    (scene_hash(seed) % n as u64) as usize
}

/// The scene of an episode under episode shares `weights`: `i` with probability
/// `weights[i] / sum(weights)`, from the seed's hash.
fn pick_weighted(seed: u64, weights: &[f64]) -> usize {
    let total: f64 = weights.iter().sum();
    // 53 bits of the hash as a uniform draw in [0, 1).
    let u = (scene_hash(seed) >> 11) as f64 / (1u64 << 53) as f64 * total;
    let mut acc = 0.0;
    for (i, w) in weights.iter().enumerate() {
        acc += w;
        if u < acc {
            return i;
        }
    }
    weights.iter().rposition(|&w| w > 0.0).unwrap_or(0)
}

/// SplitMix64's finaliser of `seed`: the draw that picks an episode's scene.
fn scene_hash(seed: u64) -> u64 {
    let mut z = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl PpoEnv for CraneEnv {
    fn obs_dim(&self) -> usize {
        self.len
    }

    fn input_floor(&self) -> Vec<f64> {
        self.layout.input_floor(self.len)
    }

    fn act_dim(&self) -> usize {
        TIP_ACTION_DIM
    }

    fn reset(&mut self, seed: u64, obs: &mut [f32]) {
        self.current = match &self.scene_weights {
            _ if self.envs.len() == 1 => 0,
            Some(w) => pick_weighted(seed, w),
            None => pick(seed, self.envs.len()),
        };
        let i = self.current;
        let tol = self.tol.unwrap_or(self.base[i].limits.reach_tol_m);
        let mut reward = self.stage_reward[i];
        if !self.swing_term {
            reward.p2 = 0.0;
        }
        let now = self.envs[i].scenario();
        let scale = self.obstacle_scale;
        let seed = near_target_seed(&self.base[i], seed, self.target_draws);
        let shift = draw_obstacle_offset(&self.base[i], seed, self.obstacle_shift, scale);
        // A new env is built reset to this episode's task (the seed's target): its state is
        // the one `reset(seed)` would build again.
        let mut built = false;
        if tol != now.limits.reach_tol_m
            || reward != now.reward
            || scale != self.built_scale[i]
            || shift != self.built_shift[i]
        {
            let mut s = (*self.base[i]).clone();
            s.limits.reach_tol_m = tol;
            s.reward = reward;
            if scale != 1.0 {
                s.scene.scale_obstacle_heights(scale);
            }
            if shift != DVec3::ZERO {
                s.scene.shift_obstacles(shift);
            }
            let task = Task::sample(Arc::new(s), seed);
            // The scenario was validated and only the tolerance, the reward or the
            // obstacles changed (moved only where they keep the start and the target
            // free): the task's target is reachable, so building cannot fail on it; keep
            // the old env if it does.
            if let Ok(env) = Env::new(task, SimConfig::default()) {
                self.envs[i] = env;
                self.built_scale[i] = scale;
                self.built_shift[i] = shift;
                built = true;
            }
        }
        let o = if built {
            self.envs[i].observe()
        } else {
            self.envs[i].reset(seed)
        };
        self.layout.write(&o, obs);
    }

    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> EnvStep {
        let m = self.envs[self.current].scenario().limits.max_tip_step_m;
        let d = DVec3::new(
            f64::from(action[0].clamp(-1.0, 1.0)) * m,
            f64::from(action[1].clamp(-1.0, 1.0)) * m,
            f64::from(action[2].clamp(-1.0, 1.0)) * m,
        );
        let st = self.envs[self.current].step(Action::TipDelta(d));
        self.layout.write(&st.obs, obs);
        let success = st.terminated.as_ref().is_some_and(Outcome::is_success);
        if st.terminated.is_some() {
            self.last_outcome.clone_from(&st.terminated);
        } else if st.truncated {
            self.last_outcome = Some(Outcome::Timeout);
        }
        EnvStep {
            reward: st.reward as f32,
            terminated: st.terminated.is_some(),
            truncated: st.truncated,
            success,
        }
    }
}
