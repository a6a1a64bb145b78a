//! Runs one episode of a controller (optionally following a plan) on an [`Env`] and
//! measures it: the numbers every harness, test and benchmark reports.

use std::time::Instant;

use crane_core::{Controller, DVec3, Outcome, Plan, SceneItem};

use crate::env::Env;

/// One sample of an episode's trace (for plots).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceSample {
    /// Time since reset (s).
    pub time_s: f64,
    /// Payload centre (m).
    pub payload: DVec3,
    /// Boom tip (m).
    pub tip: DVec3,
    /// Swing angle (deg).
    pub swing_deg: f64,
}

impl TraceSample {
    /// The sample of an observation.
    pub fn of(obs: &crane_core::Observation) -> TraceSample {
        TraceSample {
            time_s: obs.time_s,
            payload: obs.payload_pos,
            tip: obs.tip_pos,
            swing_deg: obs.swing.angle_rad.to_degrees(),
        }
    }
}

/// What an episode did.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeSummary {
    /// How it ended (`Timeout` on truncation).
    pub outcome: Outcome,
    /// Simulated time (s).
    pub time_s: f64,
    /// Control steps taken.
    pub steps: u32,
    /// Length of the payload's path (m).
    pub path_m: f64,
    /// Largest swing angle (deg).
    pub max_swing_deg: f64,
    /// Root-mean-square swing angle over the control steps (deg).
    pub rms_swing_deg: f64,
    /// Swing angle at the last step (deg).
    pub residual_swing_deg: f64,
    /// Distance from the payload centre to the target at the end (m).
    pub final_error_m: f64,
    /// Smallest distance between the payload and an obstacle or environment item over
    /// the control steps (m); infinite when the scene has none.
    pub min_clearance_m: f64,
    /// Mean wall time of one controller decision (us).
    pub act_us_mean: f64,
    /// Largest wall time of one controller decision (us).
    pub act_us_max: f64,
    /// Decisions where the controller fell back to its safe action.
    pub fallbacks: u64,
    /// The trace, when asked for.
    pub trace: Vec<TraceSample>,
}

impl EpisodeSummary {
    /// A summary of an episode that ended as `outcome` before its first step.
    pub fn before_start(outcome: Outcome, final_error_m: f64) -> EpisodeSummary {
        EpisodeSummary {
            outcome,
            time_s: 0.0,
            steps: 0,
            path_m: 0.0,
            max_swing_deg: 0.0,
            rms_swing_deg: 0.0,
            residual_swing_deg: 0.0,
            final_error_m,
            min_clearance_m: f64::INFINITY,
            act_us_mean: 0.0,
            act_us_max: 0.0,
            fallbacks: 0,
            trace: Vec::new(),
        }
    }
}

/// Options of [`run_episode`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RunOptions {
    /// Record a [`TraceSample`] every control step.
    pub trace: bool,
    /// Measure the payload's clearance to obstacles every control step.
    pub clearance: bool,
}

/// Runs `ctrl` on `env` from its current (freshly reset) state until the episode ends.
/// The controller must have been `reset` for the env's task already.
pub fn run_episode(env: &mut Env, ctrl: &mut dyn Controller, opts: RunOptions) -> EpisodeSummary {
    let scenario = std::sync::Arc::clone(env.scenario());
    let blockers: Vec<&SceneItem> = scenario
        .scene
        .items
        .iter()
        .filter(|i| i.lidar_visible)
        .collect();
    let payload_shape = scenario.payload.shape();
    let mut obs = env.observe();
    let mut s = EpisodeSummary::before_start(Outcome::Timeout, obs.distance_m);
    let mut sum_sq = 0.0;
    let mut act_total_us = 0.0;
    loop {
        if opts.trace {
            s.trace.push(TraceSample::of(&obs));
        }
        if opts.clearance {
            let pose = scenario
                .payload
                .pose_at(obs.payload_pos, scenario.payload.yaw_rad);
            for b in &blockers {
                if let Ok(d) = parry3d::query::distance(
                    &b.pose,
                    b.shape.as_ref(),
                    &pose,
                    payload_shape.as_ref(),
                ) {
                    s.min_clearance_m = s.min_clearance_m.min(f64::from(d.distance));
                }
            }
        }
        let t0 = Instant::now();
        let action = ctrl.act(&obs);
        let us = t0.elapsed().as_secs_f64() * 1e6;
        act_total_us += us;
        s.act_us_max = s.act_us_max.max(us);
        let prev = obs.payload_pos;
        let st = env.step(action);
        s.steps += 1;
        s.path_m += (st.obs.payload_pos - prev).length();
        s.max_swing_deg = s.max_swing_deg.max(st.info.max_swing_rad.to_degrees());
        let swing = st.obs.swing.angle_rad.to_degrees();
        sum_sq += swing * swing;
        obs = st.obs;
        if let Some(o) = st.terminated {
            s.outcome = o;
            break;
        }
        if st.truncated {
            s.outcome = Outcome::Timeout;
            break;
        }
    }
    s.time_s = obs.time_s;
    s.residual_swing_deg = obs.swing.angle_rad.to_degrees();
    s.final_error_m = obs.distance_m;
    s.rms_swing_deg = (sum_sq / f64::from(s.steps.max(1))).sqrt();
    s.act_us_mean = act_total_us / f64::from(s.steps.max(1));
    s.fallbacks = ctrl.stats().fallbacks;
    if opts.trace {
        s.trace.push(TraceSample::of(&obs));
    }
    s
}

/// Convenience for tests and tools: resets `env` to `task`, resets `ctrl` with `plan`,
/// and runs the episode. A controller that refuses the task ends the episode as
/// `PlanFailed` without a step.
pub fn run_task(
    env: &mut Env,
    ctrl: &mut dyn Controller,
    task: crane_core::Task,
    plan: Option<&Plan>,
    opts: RunOptions,
) -> EpisodeSummary {
    let reset = env.reset_to(task.clone());
    let refused = reset.is_err() || ctrl.reset(&task, plan).is_err();
    if refused {
        let outcome = if reset.is_err() {
            Outcome::Unreachable
        } else {
            Outcome::PlanFailed
        };
        return EpisodeSummary::before_start(outcome, env.observe().distance_m);
    }
    run_episode(env, ctrl, opts)
}
