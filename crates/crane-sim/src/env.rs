//! The gym-style environment: `reset(seed)` and `step(action)` with the paper's states
//! (Table 1) and rewards (Table 2).

use std::collections::VecDeque;
use std::sync::Arc;

use crane_core::{
    Action, Actuator, DVec3, JointLimit, JointPos, Observation, Outcome, Scenario, SwingState, Task,
};
use rapier3d::prelude::Vector;

use crate::SimConfig;
use crate::disturb::{ObsNoise, Wind};
use crate::world::CraneWorld;

/// Why an environment could not be built.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A [`SimConfig`] setting is invalid.
    #[error("simulation config: {0}")]
    Config(String),
    /// The task's target cannot be reached by the crane.
    #[error("target {target} of scenario `{scenario}` is outside the crane's reach")]
    Unreachable {
        /// The scenario.
        scenario: String,
        /// The target.
        target: DVec3,
    },
}

/// Extra facts about a step.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StepInfo {
    /// The reward's five terms r1..r5 (paper, Table 2).
    pub reward_terms: [f64; 5],
    /// The requested tip was outside the reach or beyond the step limit and was clipped.
    pub clipped: bool,
    /// The payload has left its start surface.
    pub lifted: bool,
    /// Largest swing angle within this control period (rad).
    pub max_swing_rad: f64,
}

/// What `step` returns.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// The observation after the step: what a planner gets (with the scenario's
    /// `[noise]`, if any).
    pub obs: Observation,
    /// The true state after the step, in the observation's form: what outcomes,
    /// rewards and metrics are computed from. Equal to `obs` without `[noise]`.
    pub state: Observation,
    /// The reward of the step.
    pub reward: f64,
    /// Set when the episode ended by itself (reached, collision, swing limit, diverged).
    pub terminated: Option<Outcome>,
    /// Set when the episode hit the step budget N_step (bootstrap the value here).
    pub truncated: bool,
    /// Details.
    pub info: StepInfo,
}

/// A contact of the payload with its support after lift-off.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Touch {
    /// When (s since the reset).
    pub time_s: f64,
    /// The payload's landing speed: the fastest its centre came down over one control
    /// period within the last [`LANDING_PERIODS`] before the contact was seen (m/s). The
    /// speed at which the load is lowered onto its support: the solver holds a payload
    /// that comes down slowly a hair above the support before the contact shows, so the
    /// look back spans that wait; the
    /// solver's speculative contact, which slows the payload in the substep that
    /// touches, is left out, and the few-hertz bounce of the rope's joints, millimetres
    /// at up to a decimetre per second, averages out of it.
    pub speed_m_s: f64,
    /// How far the payload's centre was outside the target region's rectangle,
    /// horizontally (m; 0 inside).
    pub outside_m: f64,
    /// How far below the support's top under the target the contact was (m; 0 at or
    /// above it): a payload that meets the support's side rather than landing on it.
    pub below_top_m: f64,
}

/// Control periods before a contact with the support over which the landing speed is
/// taken ([`Touch::speed_m_s`]).
pub const LANDING_PERIODS: u32 = 3;

/// A contact lower than this below the support's top under the target is not a landing
/// on it (m).
pub const SUPPORT_TOP_TOL_M: f64 = 0.02;

/// Height above its start at which the payload counts as lifted off (m).
const LIFT_OFF_M: f64 = 0.05;

/// Horizontal distance of `p` from the target region's rectangle (0 inside).
fn outside_region(r: &crane_core::TargetRegion, p: DVec3) -> f64 {
    let dx = ((p.x - r.center.x).abs() - r.half_extents[0]).max(0.0);
    let dy = ((p.y - r.center.y).abs() - r.half_extents[1]).max(0.0);
    dx.hypot(dy)
}

/// The boom tip above `task`'s target must be within the crane's reach.
fn check_reachable(s: &Scenario, task: &Task) -> Result<(), SimError> {
    if s.crane.reachable(s.tip_for(task.target)) {
        Ok(())
    } else {
        Err(SimError::Unreachable {
            scenario: s.name.clone(),
            target: task.target,
        })
    }
}

/// The crane environment of one task; `reset` draws a new target.
pub struct Env {
    scenario: Arc<Scenario>,
    cfg: SimConfig,
    task: Task,
    world: CraneWorld,
    act: [Actuator; 3],
    tip_cmd: DVec3,
    steps: u32,
    time_s: f64,
    lifted: bool,
    tip_vel: DVec3,
    lidar_dirs: Vec<Vector>,
    /// The true state and the planner's observation of it, after the last reset or step.
    state: Observation,
    obs: Observation,
    done: Option<Outcome>,
    /// The joints' limits as the actuators move: the nominal ones, with `[actuators]`'s
    /// speed error.
    act_limits: [JointLimit; 3],
    /// Joint targets commanded but not yet acted on (`[actuators] delay_steps` long).
    pending: VecDeque<[f64; 3]>,
    wind: Option<Wind>,
    noise: Option<ObsNoise>,
    /// After [`Env::continue_after_reach`]: reaching no longer ends the episode, nor does
    /// the step budget.
    settling: bool,
    /// Where the collision that ended the episode touched (world, m).
    contact_point: Option<DVec3>,
    /// The payload's first touchdown on its support, once it has touched down.
    touchdown: Option<Touch>,
    /// The payload's resting pose below the target and its yaw
    /// (`Scenario::rest_for`), found when first asked for in the episode.
    rest: Option<(DVec3, f64)>,
    /// The payload centre's height before each physics substep of the last
    /// [`LANDING_PERIODS`] control periods, oldest first.
    recent_z: VecDeque<f64>,
    /// The contact with the support that was too fast or outside the target region,
    /// when one ended the episode.
    impact: Option<Touch>,
}

impl Env {
    /// An environment for `task`, reset to its start.
    pub fn new(task: Task, cfg: SimConfig) -> Result<Env, SimError> {
        cfg.validate()?;
        let s = Arc::clone(&task.scenario);
        check_reachable(&s, &task)?;
        let lidar_dirs = s.lidar.directions().iter().map(|d| d.as_vec3()).collect();
        let q = s.start_joints(task.target);
        let world = CraneWorld::build(&s, &q, &cfg);
        let s_limits = s.crane.limits();
        let mut env = Env {
            scenario: s,
            cfg,
            task: task.clone(),
            world,
            act: [Actuator::default(); 3],
            tip_cmd: DVec3::ZERO,
            steps: 0,
            time_s: 0.0,
            lifted: false,
            tip_vel: DVec3::ZERO,
            lidar_dirs,
            state: Observation::default(),
            obs: Observation::default(),
            done: None,
            act_limits: s_limits,
            pending: VecDeque::new(),
            wind: None,
            noise: None,
            settling: false,
            contact_point: None,
            touchdown: None,
            rest: None,
            recent_z: VecDeque::new(),
            impact: None,
        };
        env.start(task, &q);
        Ok(env)
    }

    /// Draws a new target from the scenario's region with `seed` and resets.
    pub fn reset(&mut self, seed: u64) -> Observation {
        let task = Task::sample(Arc::clone(&self.scenario), seed);
        // Targets drawn from a validated region are reachable.
        match self.reset_to(task) {
            Ok(obs) => obs,
            Err(_) => self.observe(),
        }
    }

    /// Resets to a given task of the same scenario.
    pub fn reset_to(&mut self, task: Task) -> Result<Observation, SimError> {
        let s = Arc::clone(&self.scenario);
        check_reachable(&s, &task)?;
        let q = s.start_joints(task.target);
        self.world = CraneWorld::build(&s, &q, &self.cfg);
        self.start(task, &q);
        Ok(self.observe())
    }

    /// The actuators, the tip command, the disturbances and the episode's counters at
    /// the start of `task`, for a world just built at the start joints `q`.
    fn start(&mut self, task: Task, q: &JointPos) {
        let s = Arc::clone(&self.scenario);
        self.act = [q.slew_rad, q.luff_rad, q.boom_m].map(|pos| Actuator { pos, vel: 0.0 });
        self.tip_cmd = s.tip_for(s.payload.start);
        let d = &s.disturbances;
        let speed = 1.0 + d.actuators.speed_error;
        self.act_limits = s.crane.limits().map(|l| JointLimit {
            velocity: l.velocity * speed,
            ..l
        });
        self.pending.clear();
        self.pending.extend(std::iter::repeat_n(
            q.to_array(),
            d.actuators.delay_steps as usize,
        ));
        self.wind = d.wind.is_on().then(|| Wind::new(&d.wind, task.seed));
        self.noise = d.noise.is_on().then(|| ObsNoise::new(&d.noise, task.seed));
        self.task = task;
        self.steps = 0;
        self.time_s = 0.0;
        self.lifted = false;
        self.tip_vel = DVec3::ZERO;
        self.done = None;
        self.settling = false;
        self.contact_point = None;
        self.touchdown = None;
        self.rest = None;
        self.impact = None;
        self.recent_z.clear();
        self.measure();
    }

    /// Goes on after the episode ended as [`Outcome::Reached`]: from the next step on, a
    /// placement window in which reaching and the step budget no longer end the episode
    /// (collisions, the swing limit and a diverged simulation still do). Returns whether
    /// the episode had reached; otherwise nothing changes.
    pub fn continue_after_reach(&mut self) -> bool {
        if self.done == Some(Outcome::Reached) {
            self.done = None;
            self.settling = true;
            true
        } else {
            false
        }
    }

    /// The task being run.
    pub fn task(&self) -> &Task {
        &self.task
    }

    /// The scenario.
    pub fn scenario(&self) -> &Arc<Scenario> {
        &self.scenario
    }

    /// The rapier world (for inspection, tests and benchmarks).
    pub fn world(&self) -> &CraneWorld {
        &self.world
    }

    /// Current joint positions.
    pub fn joints(&self) -> JointPos {
        JointPos::from_array(self.act.map(|a| a.pos))
    }

    /// Advances one control period under `action`.
    pub fn step(&mut self, action: Action) -> Step {
        let s = Arc::clone(&self.scenario);
        if let Some(outcome) = self.done.clone() {
            return Step {
                obs: self.obs.clone(),
                state: self.state.clone(),
                reward: 0.0,
                terminated: Some(outcome),
                truncated: false,
                info: StepInfo::default(),
            };
        }
        let mut info = StepInfo::default();
        let tip_now = self.world.tip();
        let wanted = match action {
            Action::TipDelta(d) => {
                let m = s.limits.max_tip_step_m;
                let c = d.clamp(DVec3::splat(-m), DVec3::splat(m));
                info.clipped |= c != d;
                tip_now + c
            }
            Action::TipTarget(t) => t,
        };
        let wanted = if wanted.is_finite() { wanted } else { tip_now };
        let ik = s.crane.ik(wanted, self.act[0].pos);
        info.clipped |= ik.clipped;
        self.tip_cmd = ik.tip;
        let mut target = ik.joints.to_array();
        if !self.pending.is_empty() {
            self.pending.push_back(target);
            target = self.pending.pop_front().unwrap_or(target);
        }
        let limits = self.act_limits;
        let substeps = s.limits.physics_substeps;
        let dt = s.limits.control_period_s / f64::from(substeps);
        let thr = s.limits.theta_thr_rad();
        let mut outcome = None;
        let mut tip_prev = tip_now;
        for _ in 0..substeps {
            for k in 0..3 {
                self.act[k].step(target[k], &limits[k], dt);
            }
            let q = self.joints();
            self.world.set_crane_target(&s.crane, &q);
            if let Some(w) = &mut self.wind {
                w.advance(dt);
                self.world.apply_wind(w, &s);
            }
            if self.recent_z.len() == (LANDING_PERIODS * substeps) as usize {
                self.recent_z.pop_front();
            }
            self.recent_z
                .push_back(self.world.pos(self.world.payload).z);
            self.world.step();
            self.time_s += dt;
            let tip = self.world.tip();
            self.tip_vel = (tip - tip_prev) / dt;
            tip_prev = tip;
            if !self.world.is_sane(self.cfg.max_speed_m_s) {
                outcome = Some(Outcome::SimDiverged);
                break;
            }
            let payload_z = self.world.pos(self.world.payload).z;
            self.lifted |= payload_z > s.payload.start.z + LIFT_OFF_M;
            if let Some(c) = self.world.first_contact(!self.lifted, self.lifted) {
                outcome = Some(Outcome::Collision {
                    with: c.with.to_string(),
                    by: c.by.to_string(),
                });
                self.contact_point = Some(c.point);
                break;
            }
            if self.lifted
                && let Some((point, touching)) = self.world.support_contact()
            {
                // The fastest descent of the payload's centre over one control period
                // within the last LANDING_PERIODS.
                let k = substeps as usize;
                let z = self.recent_z.make_contiguous();
                let speed = (k..z.len())
                    .map(|i| (z[i - k] - z[i]).max(0.0) / (k as f64 * dt))
                    .fold(0.0, f64::max);
                let touch = Touch {
                    time_s: self.time_s,
                    speed_m_s: speed,
                    outside_m: outside_region(&s.target, self.world.pos(self.world.payload)),
                    below_top_m: (self.rest().0.z - s.payload.radius_m - point.z).max(0.0),
                };
                let ok = touch.speed_m_s <= s.success.max_touchdown_speed_m_s
                    && touch.outside_m <= s.success.placement_tol_m
                    && touch.below_top_m <= SUPPORT_TOP_TOL_M;
                if ok {
                    self.touchdown.get_or_insert(touch);
                } else if touching {
                    // Only an actual contact is a collision: within the landing gap but
                    // not on the support, nothing has happened yet.
                    outcome = Some(Outcome::Collision {
                        with: self.world.support_name().to_string(),
                        by: "payload".to_string(),
                    });
                    self.contact_point = Some(point);
                    self.impact = Some(touch);
                    break;
                }
            }
            let swing = self.swing();
            info.max_swing_rad = info.max_swing_rad.max(swing.angle_rad);
            if swing.angle_rad > thr {
                outcome = Some(Outcome::SwingLimit);
                break;
            }
        }
        self.steps += 1;
        self.measure();
        let obs = &self.state;
        if outcome.is_none() && !self.settling && obs.distance_m < s.limits.reach_tol_m {
            outcome = Some(Outcome::Reached);
        }
        let r = &s.reward;
        let theta = if obs.swing.angle_rad.is_finite() {
            obs.swing.angle_rad
        } else {
            thr
        };
        info.reward_terms = [
            r.p1 * 2f64.powf(-obs.distance_m.min(1e3)),
            r.p2 * theta / thr,
            r.p3,
            if matches!(outcome, Some(Outcome::Collision { .. }))
                || (outcome == Some(Outcome::SwingLimit) && r.p4_at_swing_limit(self.lifted))
            {
                r.p4
            } else {
                0.0
            },
            if outcome == Some(Outcome::Reached) {
                r.p5
            } else {
                0.0
            },
        ];
        info.lifted = self.lifted;
        let reward = info.reward_terms.iter().sum();
        let truncated = outcome.is_none() && !self.settling && self.steps >= s.limits.max_steps;
        if truncated {
            self.done = Some(Outcome::Timeout);
        } else {
            self.done.clone_from(&outcome);
        }
        Step {
            obs: self.obs.clone(),
            state: self.state.clone(),
            reward,
            terminated: outcome,
            truncated,
            info,
        }
    }

    fn swing(&self) -> SwingState {
        let w = &self.world;
        SwingState::from_rope(w.tip(), self.tip_vel, w.pos(w.hook), w.vel(w.hook))
    }

    /// Where the collision that ended the episode touched, on the part that touched
    /// (world, m); `None` while no collision has ended it.
    pub fn contact_point(&self) -> Option<DVec3> {
        self.contact_point
    }

    /// The payload's resting pose below the task's target and its yaw
    /// (`Scenario::rest_for`, found once per episode).
    pub fn rest(&mut self) -> (DVec3, f64) {
        *self
            .rest
            .get_or_insert_with(|| self.scenario.rest_for(self.task.target))
    }

    /// The payload's first touchdown on its support (a slow contact over the target
    /// region after lift-off), once it has touched down.
    pub fn touchdown(&self) -> Option<Touch> {
        self.touchdown
    }

    /// The contact with the support that ended the episode as a collision (too fast, or
    /// outside the target region), if one did.
    pub fn impact(&self) -> Option<Touch> {
        self.impact
    }

    /// The sling's pull on the payload over its weight, in the last physics step: about
    /// 1 while it hangs still, about 0 once its support carries it.
    pub fn sling_tension(&self) -> f64 {
        let s = &self.scenario;
        self.world.sling_pull_n() / (s.payload.mass_kg * 9.81)
    }

    /// The payload body's orientation: the column's axis is its local x.
    pub fn payload_rotation(&self) -> crane_core::DQuat {
        self.world.rot(self.world.payload)
    }

    /// The observation of the current state a planner gets: the true state with the
    /// scenario's `[noise]`, drawn once per step.
    pub fn observe(&self) -> Observation {
        self.obs.clone()
    }

    /// The true state, in the observation's form (outcomes and metrics use it).
    pub fn state(&self) -> &Observation {
        &self.state
    }

    /// Measures the true state (casting the lidar rays) and draws the planner's
    /// observation of it.
    fn measure(&mut self) {
        let w = &self.world;
        let hook = w.pos(w.hook);
        let payload = w.pos(w.payload);
        let range = self.scenario.lidar.range_m as f32;
        let mut lidar = std::mem::take(&mut self.state.lidar_m);
        w.lidar(hook, &self.lidar_dirs, range, &mut lidar);
        let warning = lidar.iter().any(|&d| d < range);
        self.state = Observation {
            time_s: self.time_s,
            step: self.steps,
            payload_pos: payload,
            payload_vel: w.vel(w.payload),
            hook_pos: hook,
            hook_vel: w.vel(w.hook),
            tip_pos: w.tip(),
            tip_vel: self.tip_vel,
            tip_cmd: self.tip_cmd,
            target: self.task.target,
            distance_m: (payload - self.task.target).length(),
            warning,
            swing: self.swing(),
            joints: self.joints(),
            joint_vel: self.act.map(|a| a.vel),
            lidar_m: lidar,
        };
        match &mut self.noise {
            Some(n) => self.obs = n.observe(&self.state, range),
            None => self.obs.clone_from(&self.state),
        }
    }
}
