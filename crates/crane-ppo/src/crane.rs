//! The crane as a PPO task: observation layouts, the [`PpoEnv`] over `crane_sim::Env`, and
//! a loaded policy as a `crane_core::Controller`.

use std::path::Path;
use std::str::FromStr;
use std::sync::Arc;

use crane_core::{
    Action, Controller, ControllerStats, CtrlError, DVec3, Observation, Outcome, PAPER_OBS_LEN,
    Plan, RewardSpec, Scenario, SceneKind, Task,
};
use crane_sim::{Env, SimConfig};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::PpoError;
use crate::checkpoint::LayoutInfo;
use crate::env::{EnvStep, PpoEnv};
use crate::policy::Policy;

/// Which observation vector the policy reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObsLayout {
    /// The paper's Table 1 (10 values): payload position, target position, distance,
    /// lidar warning bit, rope angle (rad), step count.
    Paper,
    /// The paper's 10 values, then the swing components and rates (x rad, y rad,
    /// x rad/s, y rad/s), the payload velocity (m/s, 3) and the lidar ranges (m, one per
    /// ray of the scenario's lidar).
    Extended,
}

/// Values of the extended layout before the lidar ranges.
const EXTENDED_FIXED: usize = PAPER_OBS_LEN + 4 + 3;

impl ObsLayout {
    /// The name used on the command line and in checkpoints.
    pub fn name(self) -> &'static str {
        match self {
            ObsLayout::Paper => "paper",
            ObsLayout::Extended => "extended",
        }
    }

    /// Length of the vector for `scenario` (the extended layout depends on its lidar).
    pub fn len(self, scenario: &Scenario) -> usize {
        match self {
            ObsLayout::Paper => PAPER_OBS_LEN,
            ObsLayout::Extended => EXTENDED_FIXED + scenario.lidar.directions().len(),
        }
    }

    /// Name and length for `scenario`, as checkpoints record them.
    pub fn info(self, scenario: &Scenario) -> LayoutInfo {
        LayoutInfo {
            name: self.name().to_string(),
            len: self.len(scenario),
        }
    }

    /// Writes the vector of `obs` into `out` (its length must be [`Self::len`]).
    pub fn write(self, obs: &Observation, out: &mut [f32]) {
        out[..PAPER_OBS_LEN].copy_from_slice(&obs.paper_vector());
        if self == ObsLayout::Extended {
            let s = &obs.swing;
            let v = obs.payload_vel.as_vec3();
            let fixed = [
                s.x_rad as f32,
                s.y_rad as f32,
                s.x_rate as f32,
                s.y_rate as f32,
                v.x,
                v.y,
                v.z,
            ];
            out[PAPER_OBS_LEN..EXTENDED_FIXED].copy_from_slice(&fixed);
            let rest = &mut out[EXTENDED_FIXED..];
            for (o, r) in rest.iter_mut().zip(obs.lidar_m.iter()) {
                *o = *r;
            }
        }
    }

    /// The vector of `obs`.
    pub fn vector(self, obs: &Observation, scenario: &Scenario) -> Vec<f32> {
        let mut out = vec![0.0; self.len(scenario)];
        self.write(obs, &mut out);
        out
    }
}

impl FromStr for ObsLayout {
    type Err = PpoError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "paper" => Ok(ObsLayout::Paper),
            "extended" => Ok(ObsLayout::Extended),
            other => Err(PpoError::Config {
                field: "layout".into(),
                problem: format!("`{other}` is not a layout (paper, extended)"),
            }),
        }
    }
}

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
                Env::new(task, SimConfig::default()).map_err(|e| PpoError::Env(e.to_string()))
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

    /// Replaces reward terms (`TERM`, `VALUE`, as `RewardSpec::set` reads them, applied in
    /// order on top of each scene's `[reward]`) from the next episode on (a curriculum
    /// stage); an empty list is the scenes' own reward. A term that a scene's reward
    /// refuses is an error, and the reward stays as it was.
    pub fn set_stage_reward(&mut self, terms: &[(String, String)]) -> Result<(), String> {
        let rewards = self
            .base
            .iter()
            .map(|s| {
                let mut r = s.reward;
                for (term, value) in terms {
                    r.set(term, value)?;
                }
                Ok(r)
            })
            .collect::<Result<Vec<_>, String>>()?;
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
    /// [`SceneWeights`]); `None` is uniform. One weight per scene, finite, at least 0,
    /// not all 0 (checked by [`Curriculum::validate_mix`]).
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

/// The observation length of `layout` over a scenario mix, or why the mix is unusable.
pub fn mix_len(scenarios: &[Arc<Scenario>], layout: ObsLayout) -> Result<usize, PpoError> {
    let Some(first) = scenarios.first() else {
        return Err(PpoError::Config {
            field: "scenario".into(),
            problem: "at least one scenario is needed".into(),
        });
    };
    let len = layout.len(first);
    for s in &scenarios[1..] {
        if layout.len(s) != len {
            return Err(PpoError::Config {
                field: "scenario".into(),
                problem: format!(
                    "`{}` gives {} observation values of layout `{}`, `{}` gives {len}: \
                     a mix needs the same lidar",
                    s.name,
                    layout.len(s),
                    layout.name(),
                    first.name
                ),
            });
        }
    }
    Ok(len)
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

/// Components of the crane's action: the boom tip's increment in x, y and z.
const TIP_ACTION_DIM: usize = 3;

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

/// A training curriculum on the reach tolerance: the episode counts as reached within a
/// larger distance first, shrinking stage by stage to the scenario's own tolerance.
/// Read from the scenario's `[planners.ppo.curriculum]` table (or the command line).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Curriculum {
    /// Reach tolerances of the stages before the scenario's own, largest first (m).
    pub reach_tol_m: Vec<f64>,
    /// A stage ends when the success rate over its latest `min_episodes` episodes
    /// reaches this (default: 0.7).
    #[serde(default = "default_advance")]
    pub advance_success: f64,
    /// The window of episodes the success rate is taken over (default: 100).
    #[serde(default = "default_min_episodes")]
    pub min_episodes: u32,
    /// A stage also ends after this many training steps, whatever its success rate
    /// (default: none). Without it a run can stay at the first stage for good: with
    /// several scenes the success rate of a stage can hover below `advance_success`.
    #[serde(default)]
    pub max_stage_steps: Option<u64>,
    /// The swing term r2 counts from this stage on and is 0 before it (default: none, it
    /// counts throughout). A heavy swing penalty from the first step can keep a run from
    /// ever finding the first stage's successes (crates/crane-ppo/REWARD.md, session 6).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub swing_from_stage: Option<u32>,
    /// Obstacle height scale of each stage of `reach_tol_m` (one per stage, in (0, 1];
    /// the scenario's own final stage has the obstacles as given). Default: none, the
    /// obstacles as given throughout. A policy with a one-bit warning learns to lift over
    /// low obstacles first, then higher ones (crates/crane-ppo/REWARD.md, session 7).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub obstacle_scale: Option<Vec<f64>>,
    /// Reward terms that change at a stage and hold from it on, over the scenes' own
    /// (default: none). A heavy collision penalty from the first step can teach a run to
    /// sit still; from a later stage it refines a policy that already reaches its targets
    /// (crates/crane-ppo/REWARD.md, session 8).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub stage_reward: Vec<StageReward>,
    /// At every stage, each episode moves the scenes' obstacles, all together, by a
    /// horizontal offset drawn from the episode's seed, up to this in x and in y (m;
    /// default: none, the obstacles where the scenes have them). A policy that has seen
    /// its obstacles only at one place learns that place, not what the warning means
    /// (crates/crane-ppo/REWARD.md, session 9).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub obstacle_shift_m: Option<f64>,
    /// From a stage on, each training episode draws this many targets and uses the one
    /// nearest to an obstacle (default: none, one target as drawn). The targets just
    /// behind an obstacle, with a steep descent after it, are the ones a policy misses
    /// (crates/crane-ppo/REWARD.md, session 10); scenes without obstacles draw as before.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub near_targets: Option<NearTargets>,
    /// The reach tolerance of the final stage, after `reach_tol_m` (m; default: none, the
    /// scenario's own). At most the scenario's: a margin below it, so that the policy
    /// learns to come nearer than the evaluation asks; checkpoint selection and evaluation
    /// keep the scenario's tolerance. Most obstacle-free misses of model #1's unloading
    /// policy come within 0.31-0.37 m of the target; a final stage at 0.25 m learned less,
    /// not more precisely (crates/crane-ppo/REWARD.md, session 12).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub final_reach_tol_m: Option<f64>,
    /// From a stage on, the episode shares of the scenes of the training mix (default:
    /// none, uniform throughout). A mix with more episodes on one scene throughout learned
    /// the others less (crates/crane-ppo/REWARD.md, sessions 9 and 12).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scene_weights: Option<SceneWeights>,
    /// Caps on the policy's log standard deviation (the exploration noise), each from a
    /// stage on (default: none, the std as learned throughout). The noise of a learned
    /// std of 0.24 (x 0.25 m per 0.1 s step) walks the boom tip by about 0.37 m over one
    /// swing period of the payload (3.9 s), more than the 0.3 m of the final stage; caps on
    /// the horizontal components that shrink with the stage's tolerance keep it below that
    /// (crates/crane-ppo/REWARD.md, session 13).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub log_std_cap: Vec<StageLogStd>,
}

/// A cap on the policy's log standard deviation from a curriculum stage on: before every
/// rollout of stage `from_stage` (0-based) and later ones, the log std of each action
/// component is set to at most its cap (until a later stage's cap takes over). Read as
/// `STAGE:MAX` (every component) or `STAGE:MX/MY/MZ` (the tip increment's x, y and z; `inf`
/// leaves a component as learned), e.g. `4:-1.8` or `4:-1.8/-1.8/inf`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageLogStd {
    /// The first stage with this cap.
    pub from_stage: u32,
    /// The largest log std (natural log of the std of the [-1, 1] action): one value for
    /// every component, or one per component.
    pub max: Vec<f64>,
}

impl FromStr for StageLogStd {
    type Err = PpoError;

    fn from_str(s: &str) -> Result<StageLogStd, PpoError> {
        let bad = || PpoError::Config {
            field: "curriculum.log_std_cap".into(),
            problem: format!("`{s}` is not STAGE:MAX or STAGE:MX/MY/MZ (e.g. 4:-1.8)"),
        };
        let (from_stage, max) = split_stage(s, &bad)?;
        let max = max
            .split('/')
            .map(|m| m.trim().parse::<f64>().map_err(|_| bad()))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(StageLogStd { from_stage, max })
    }
}

/// Episode shares of the scenes of a training mix: from stage `from_stage` (0-based) to the
/// end of the run, each episode's seed picks scene `i` with probability `weights[i] /
/// sum(weights)`; before it, uniformly. Read as `STAGE:W1,W2,...`, one weight per scene in
/// the order of `--scenario`, e.g. `6:1,1,2`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneWeights {
    /// The first stage with these shares.
    pub from_stage: u32,
    /// One weight per scene (finite, at least 0, not all 0).
    pub weights: Vec<f64>,
}

impl FromStr for SceneWeights {
    type Err = PpoError;

    fn from_str(s: &str) -> Result<SceneWeights, PpoError> {
        let bad = || PpoError::Config {
            field: "curriculum.scene_weights".into(),
            problem: format!("`{s}` is not STAGE:W1,W2,... (e.g. 6:1,1,2)"),
        };
        let (from_stage, rest) = split_stage(s, &bad)?;
        let weights = rest
            .split(',')
            .map(|w| w.trim().parse::<f64>().map_err(|_| bad()))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(SceneWeights {
            from_stage,
            weights,
        })
    }
}

/// More training episodes at the targets nearest to an obstacle: from stage `from_stage`
/// (0-based) to the end of the run, each episode draws `draws` targets and keeps the one
/// nearest to an obstacle of its scene. Read as `STAGE:DRAWS`, e.g. `4:2`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NearTargets {
    /// The first stage that draws several targets.
    pub from_stage: u32,
    /// Targets drawn per episode (at least 1; 1 is one target as drawn).
    pub draws: u32,
}

impl FromStr for NearTargets {
    type Err = PpoError;

    fn from_str(s: &str) -> Result<NearTargets, PpoError> {
        let bad = || PpoError::Config {
            field: "curriculum.near_targets".into(),
            problem: format!("`{s}` is not STAGE:DRAWS (e.g. 4:2)"),
        };
        let (from_stage, draws) = split_stage(s, &bad)?;
        Ok(NearTargets {
            from_stage,
            draws: draws.trim().parse().map_err(|_| bad())?,
        })
    }
}

/// Splits `STAGE:REST` into the stage number and the rest, `bad()` when it is not one.
fn split_stage<'a>(s: &'a str, bad: &dyn Fn() -> PpoError) -> Result<(u32, &'a str), PpoError> {
    let (stage, rest) = s.split_once(':').ok_or_else(bad)?;
    Ok((stage.trim().parse().map_err(|_| bad())?, rest))
}

/// A reward term set from a curriculum stage on: `TERM=VALUE` as `train-ppo --reward`
/// reads it, from stage `from_stage` (0-based) to the end of the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageReward {
    /// The first stage the term holds at.
    pub from_stage: u32,
    /// `p1`..`p5`, `p4_on_swing_limit` or `p4_on_side_pull`.
    pub term: String,
    /// Its value, as in a `[reward]` line.
    pub value: String,
}

impl FromStr for StageReward {
    type Err = PpoError;

    /// Reads `STAGE:TERM=VALUE`, e.g. `3:p4=-200`.
    fn from_str(s: &str) -> Result<StageReward, PpoError> {
        let bad = || PpoError::Config {
            field: "curriculum.stage_reward".into(),
            problem: format!("`{s}` is not STAGE:TERM=VALUE (e.g. 3:p4=-200)"),
        };
        let (from_stage, tv) = split_stage(s, &bad)?;
        let (term, value) = tv.split_once('=').ok_or_else(bad)?;
        Ok(StageReward {
            from_stage,
            term: term.trim().into(),
            value: value.trim().into(),
        })
    }
}

fn default_advance() -> f64 {
    0.7
}

fn default_min_episodes() -> u32 {
    100
}

/// The `[planners.ppo]` table of a scenario.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PpoScenarioConfig {
    /// Initial log standard deviation of the policy for this task (default: none, the
    /// trainer's 0).
    pub init_log_std: Option<f64>,
    /// Anneal the learning rate linearly to 0 over the run (default: none, the
    /// trainer's false).
    pub anneal_lr: Option<bool>,
    /// Discount factor for this task (default: none, the trainer's 0.99).
    pub gamma: Option<f64>,
    /// The training curriculum, if any (default: none).
    pub curriculum: Option<Curriculum>,
}

impl PpoScenarioConfig {
    /// Reads and checks `[planners.ppo]` of `scenario` (absent: the default).
    pub fn from_scenario(scenario: &Scenario) -> Result<PpoScenarioConfig, PpoError> {
        let Some(v) = scenario.planners.get("ppo") else {
            return Ok(PpoScenarioConfig::default());
        };
        let c: PpoScenarioConfig = v.clone().try_into().map_err(|e| PpoError::Config {
            field: format!("{}: [planners.ppo]", scenario.source.display()),
            problem: e.to_string(),
        })?;
        if let Some(cur) = &c.curriculum {
            cur.validate(scenario)?;
        }
        if let Some(v) = c.init_log_std
            && !v.is_finite()
        {
            return Err(PpoError::Config {
                field: format!("{}: [planners.ppo] init_log_std", scenario.source.display()),
                problem: "must be finite".into(),
            });
        }
        if let Some(g) = c.gamma
            && !(g > 0.0 && g <= 1.0)
        {
            return Err(PpoError::Config {
                field: format!("{}: [planners.ppo] gamma", scenario.source.display()),
                problem: "must be in (0, 1]".into(),
            });
        }
        Ok(c)
    }
}

impl Curriculum {
    /// A curriculum over the reach tolerances `reach_tol_m` and nothing else, with the
    /// defaults of a `[planners.ppo.curriculum]` table that gives only them.
    pub fn over(reach_tol_m: Vec<f64>) -> Curriculum {
        Curriculum {
            reach_tol_m,
            advance_success: default_advance(),
            min_episodes: default_min_episodes(),
            max_stage_steps: None,
            swing_from_stage: None,
            obstacle_scale: None,
            stage_reward: Vec::new(),
            obstacle_shift_m: None,
            near_targets: None,
            final_reach_tol_m: None,
            scene_weights: None,
            log_std_cap: Vec::new(),
        }
    }

    /// [`Self::validate`] for every scene of a training mix, and the episode shares
    /// against the number of scenes.
    pub fn validate_mix(&self, scenes: &[Arc<Scenario>]) -> Result<(), PpoError> {
        for s in scenes {
            self.validate(s)?;
        }
        if let Some(w) = &self.scene_weights
            && w.weights.len() != scenes.len()
        {
            return Err(PpoError::Config {
                field: "curriculum.scene_weights".into(),
                problem: format!(
                    "{} weights for {} scenes: give one per scene of the mix",
                    w.weights.len(),
                    scenes.len()
                ),
            });
        }
        Ok(())
    }

    /// Checks that the stages are finite, decreasing and above the final stage's tolerance
    /// (`final_reach_tol_m`, at most the scenario's, or the scenario's own), and the stage
    /// options against the stages.
    pub fn validate(&self, scenario: &Scenario) -> Result<(), PpoError> {
        let bad = |why: String| {
            Err(PpoError::Config {
                field: "curriculum.reach_tol_m".into(),
                problem: why,
            })
        };
        let own = scenario.limits.reach_tol_m;
        if let Some(f) = self.final_reach_tol_m
            && !(f.is_finite() && f > 0.0 && f <= own)
        {
            return Err(PpoError::Config {
                field: "curriculum.final_reach_tol_m".into(),
                problem: format!(
                    "must be above 0 and at most the scenario's reach_tol_m {own} (got {f})"
                ),
            });
        }
        let final_tol = self.final_reach_tol_m.unwrap_or(own);
        let mut prev = f64::INFINITY;
        for &t in &self.reach_tol_m {
            if !(t.is_finite() && t > final_tol && t < prev) {
                return bad(format!(
                    "stages must decrease and stay above the final stage's reach tolerance {final_tol} (got {:?})",
                    self.reach_tol_m
                ));
            }
            prev = t;
        }
        if let Some(k) = self.swing_from_stage {
            self.check_stage("curriculum.swing_from_stage", k)?;
        }
        if let Some(sc) = &self.obstacle_scale {
            if sc.len() != self.reach_tol_m.len() {
                return Err(PpoError::Config {
                    field: "curriculum.obstacle_scale".into(),
                    problem: format!(
                        "{} scales for {} stages: give one per stage of reach_tol_m",
                        sc.len(),
                        self.reach_tol_m.len()
                    ),
                });
            }
            if sc.iter().any(|v| !(*v > 0.0 && *v <= 1.0)) {
                return Err(PpoError::Config {
                    field: "curriculum.obstacle_scale".into(),
                    problem: format!("scales must be in (0, 1] (got {sc:?})"),
                });
            }
        }
        if let Some(m) = self.obstacle_shift_m
            && !(m.is_finite() && m >= 0.0)
        {
            return Err(PpoError::Config {
                field: "curriculum.obstacle_shift_m".into(),
                problem: format!("must be a distance >= 0 (got {m})"),
            });
        }
        if let Some(w) = &self.scene_weights {
            self.check_stage("curriculum.scene_weights", w.from_stage)?;
            let ok = w.weights.iter().all(|x| x.is_finite() && *x >= 0.0)
                && w.weights.iter().any(|x| *x > 0.0);
            if !ok {
                return Err(PpoError::Config {
                    field: "curriculum.scene_weights".into(),
                    problem: format!(
                        "weights must be finite, at least 0 and not all 0 (got {:?})",
                        w.weights
                    ),
                });
            }
        }
        if let Some(n) = self.near_targets {
            self.check_stage("curriculum.near_targets", n.from_stage)?;
            if n.draws == 0 {
                return Err(PpoError::Config {
                    field: "curriculum.near_targets".into(),
                    problem: "draws must be at least 1".into(),
                });
            }
        }
        for c in &self.log_std_cap {
            self.check_stage("curriculum.log_std_cap", c.from_stage)?;
            let ok = (c.max.len() == 1 || c.max.len() == TIP_ACTION_DIM)
                && c.max.iter().all(|m| m.is_finite() || *m == f64::INFINITY);
            if !ok {
                return Err(PpoError::Config {
                    field: "curriculum.log_std_cap".into(),
                    problem: format!(
                        "give one cap or one per component of the tip increment (x, y, z), each a number or inf (got {:?})",
                        c.max
                    ),
                });
            }
        }
        for r in &self.stage_reward {
            let field = || "curriculum.stage_reward".to_string();
            if r.from_stage as usize > self.reach_tol_m.len() {
                return Err(PpoError::Config {
                    field: field(),
                    problem: format!(
                        "{}={} from stage {}, which does not exist: the curriculum has stages 0..={}",
                        r.term,
                        r.value,
                        r.from_stage,
                        self.reach_tol_m.len()
                    ),
                });
            }
            let mut spec = scenario.reward;
            spec.set(&r.term, &r.value)
                .map_err(|problem| PpoError::Config {
                    field: field(),
                    problem,
                })?;
        }
        if !(self.advance_success > 0.0 && self.advance_success <= 1.0) {
            return Err(PpoError::Config {
                field: "curriculum.advance_success".into(),
                problem: "must be in (0, 1]".into(),
            });
        }
        Ok(())
    }

    /// That stage `k`, which `field` starts at, is one of the curriculum's (0 to the
    /// scenario's own final stage).
    fn check_stage(&self, field: &str, k: u32) -> Result<(), PpoError> {
        if k as usize > self.reach_tol_m.len() {
            return Err(PpoError::Config {
                field: field.into(),
                problem: format!(
                    "stage {k} does not exist: the curriculum has stages 0..={}",
                    self.reach_tol_m.len()
                ),
            });
        }
        Ok(())
    }

    /// Whether the swing term counts at stage `stage`.
    pub fn swing_term(&self, stage: usize) -> bool {
        self.swing_from_stage.is_none_or(|k| stage >= k as usize)
    }

    /// The reward terms that hold at stage `stage`, in the order given (a later one of the
    /// same term wins).
    pub fn reward_terms(&self, stage: usize) -> Vec<(String, String)> {
        self.stage_reward
            .iter()
            .filter(|r| r.from_stage as usize <= stage)
            .map(|r| (r.term.clone(), r.value.clone()))
            .collect()
    }

    /// The obstacle height scale at stage `stage` (1 after the last, or without scales).
    pub fn obstacle_scale(&self, stage: usize) -> f64 {
        self.obstacle_scale
            .as_ref()
            .and_then(|s| s.get(stage).copied())
            .unwrap_or(1.0)
    }

    /// Targets drawn per episode at stage `stage` (1 before `near_targets` starts, or
    /// without it).
    pub fn target_draws(&self, stage: usize) -> u32 {
        self.near_targets
            .filter(|n| stage >= n.from_stage as usize)
            .map_or(1, |n| n.draws)
    }

    /// The episode shares of the scenes at stage `stage` (none: uniform).
    pub fn scene_weights(&self, stage: usize) -> Option<&[f64]> {
        self.scene_weights
            .as_ref()
            .filter(|w| stage >= w.from_stage as usize)
            .map(|w| w.weights.as_slice())
    }

    /// The cap on the log std at stage `stage`: the one of the latest `log_std_cap` entry
    /// that has started (a later one in the list wins at the same stage), none before any.
    pub fn log_std_cap(&self, stage: usize) -> Option<&[f64]> {
        self.log_std_cap
            .iter()
            .filter(|c| c.from_stage as usize <= stage)
            .max_by_key(|c| c.from_stage)
            .map(|c| c.max.as_slice())
    }

    /// The largest obstacle offset of an episode (m; 0 without one).
    pub fn obstacle_shift(&self) -> f64 {
        self.obstacle_shift_m.unwrap_or(0.0)
    }

    /// The reach tolerance of stage `stage` (after the last, `final_reach_tol_m` or the
    /// scenario's own).
    pub fn tol(&self, stage: usize, scenario: &Scenario) -> f64 {
        self.reach_tol_m
            .get(stage)
            .copied()
            .or(self.final_reach_tol_m)
            .unwrap_or(scenario.limits.reach_tol_m)
    }
}

/// What a checkpoint records about the crane environment it was trained on.
pub fn env_info(scenario: &Scenario, layout: ObsLayout) -> toml::Table {
    let mut t = toml::Table::new();
    t.insert("scenario".into(), scenario.name.clone().into());
    t.insert(
        "source".into(),
        scenario.source.display().to_string().into(),
    );
    t.insert("layout".into(), layout.name().into());
    t.insert("task".into(), scenario.task.name().into());
    for (k, v) in reward_info(&scenario.reward) {
        t.insert(k.into(), v);
    }
    let l = &scenario.limits;
    t.insert("max_steps".into(), i64::from(l.max_steps).into());
    t.insert("theta_thr_deg".into(), l.theta_thr_deg.into());
    t.insert("reach_tol_m".into(), l.reach_tol_m.into());
    t.insert("control_period_s".into(), l.control_period_s.into());
    t.insert("max_tip_step_m".into(), l.max_tip_step_m.into());
    t
}

/// The reward terms as [`env_info`] records them, by `[reward]` key.
pub(crate) fn reward_info(r: &RewardSpec) -> [(&'static str, toml::Value); 7] {
    [
        ("p1", r.p1.into()),
        ("p2", r.p2.into()),
        ("p3", r.p3.into()),
        ("p4", r.p4.into()),
        ("p5", r.p5.into()),
        ("p4_on_swing_limit", r.p4_on_swing_limit.into()),
        ("p4_on_side_pull", r.p4_on_side_pull.into()),
    ]
}

/// The `task` that [`mix_info`] records for a mix of loading and unloading scenarios.
pub const MIXED_TASK: &str = "mixed";

/// [`env_info`] of a scenario mix: the first scenario's, with the names and files of all
/// of them (`scenarios`, `sources`) when there are several, and `task` = [`MIXED_TASK`]
/// when they are not all of one task kind.
pub fn mix_info(scenarios: &[Arc<Scenario>], layout: ObsLayout) -> toml::Table {
    let Some(first) = scenarios.first() else {
        return toml::Table::new();
    };
    let mut t = env_info(first, layout);
    if scenarios.len() > 1 {
        let names = scenarios.iter().map(|s| toml::Value::from(s.name.clone()));
        let files = scenarios
            .iter()
            .map(|s| toml::Value::from(s.source.display().to_string()));
        t.insert("scenarios".into(), toml::Value::Array(names.collect()));
        t.insert("sources".into(), toml::Value::Array(files.collect()));
        if scenarios.iter().any(|s| s.task != first.task) {
            t.insert("task".into(), MIXED_TASK.into());
        }
    }
    t
}

/// A trained policy as a `crane_core::Controller`: each control step it reads the
/// observation through the checkpoint's layout and sends the mean action as a boom-tip
/// increment (deterministic).
pub struct PpoController {
    policy: Policy,
    layout: ObsLayout,
    scenario: Option<Arc<Scenario>>,
    obs: Vec<f32>,
    stats: ControllerStats,
}

impl PpoController {
    /// Loads the controller from a checkpoint file.
    pub fn load(path: &Path) -> Result<PpoController, PpoError> {
        PpoController::new(Policy::load(path, None)?)
    }

    /// The controller of a loaded policy (its layout must be `paper` or `extended`).
    pub fn new(policy: Policy) -> Result<PpoController, PpoError> {
        let layout: ObsLayout = policy.layout().name.parse()?;
        if policy.act_dim() != TIP_ACTION_DIM {
            return Err(PpoError::Checkpoint(format!(
                "the policy has {} action components, the crane takes 3",
                policy.act_dim()
            )));
        }
        if layout == ObsLayout::Paper && policy.layout().len != PAPER_OBS_LEN {
            return Err(PpoError::Checkpoint(format!(
                "layout `paper` must have {PAPER_OBS_LEN} values, the checkpoint says {}",
                policy.layout().len
            )));
        }
        Ok(PpoController {
            policy,
            layout,
            scenario: None,
            obs: Vec::new(),
            stats: ControllerStats::default(),
        })
    }

    /// The policy.
    pub fn policy(&self) -> &Policy {
        &self.policy
    }

    /// The observation layout.
    pub fn layout(&self) -> ObsLayout {
        self.layout
    }
}

impl Controller for PpoController {
    fn reset(&mut self, task: &Task, _reference: Option<&Plan>) -> Result<(), CtrlError> {
        let want = self.layout.len(&task.scenario);
        if want != self.policy.layout().len {
            return Err(CtrlError::Config(format!(
                "the policy reads {} values of layout `{}`, scenario `{}` gives {want}",
                self.policy.layout().len,
                self.layout.name(),
                task.scenario.name
            )));
        }
        self.obs = vec![0.0; want];
        self.scenario = Some(Arc::clone(&task.scenario));
        self.stats = ControllerStats::default();
        Ok(())
    }

    fn act(&mut self, obs: &Observation) -> Action {
        self.stats.decisions += 1;
        let Some(s) = &self.scenario else {
            self.stats.fallbacks += 1;
            return Action::TipDelta(DVec3::ZERO);
        };
        let m = s.limits.max_tip_step_m;
        self.layout.write(obs, &mut self.obs);
        match self.policy.act(&self.obs) {
            Ok(a) if a.iter().all(|x| x.is_finite()) => Action::TipDelta(DVec3::new(
                f64::from(a[0]) * m,
                f64::from(a[1]) * m,
                f64::from(a[2]) * m,
            )),
            _ => {
                self.stats.fallbacks += 1;
                Action::TipDelta(DVec3::ZERO)
            }
        }
    }

    fn stats(&self) -> ControllerStats {
        self.stats
    }
}
