//! Runs one episode of a controller (optionally following a plan) on an [`Env`] and
//! measures it: the numbers every harness, test and benchmark reports.

use std::time::Instant;

use crane_core::{Controller, DQuat, DVec3, Ending, JointPos, Outcome, Plan, SceneItem};

use crate::env::{Env, Touch};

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

/// One control step of an episode in full: what a replay of the lift, or an analysis
/// of it, needs (the true state, as [`TraceSample`]).
#[derive(Debug, Clone, PartialEq)]
pub struct TraceRow {
    /// Time since reset (s).
    pub time_s: f64,
    /// Control steps since reset.
    pub step: u32,
    /// Joint positions.
    pub joints: JointPos,
    /// Boom tip (m).
    pub tip: DVec3,
    /// Hook (m).
    pub hook: DVec3,
    /// The top end of each rope link, from the tip down (m).
    pub rope: Vec<DVec3>,
    /// Payload centre (m).
    pub payload: DVec3,
    /// Payload body orientation (the column's axis is its local x).
    pub payload_rot: DQuat,
    /// Swing angle from the vertical (deg).
    pub swing_deg: f64,
    /// Swing components in the x-z and y-z planes (deg).
    pub swing_xy_deg: [f64; 2],
    /// The lidar's collision warning.
    pub warning: bool,
    /// Distance from the payload centre to the target (m).
    pub distance_m: f64,
    /// The sling's pull on the payload over its weight ([`Env::sling_tension`]).
    pub sling_tension: f64,
    /// In the window after the first reach (placement or set-down).
    pub settling: bool,
}

impl TraceRow {
    /// The row of `env`'s current true state.
    pub fn of(env: &Env, settling: bool) -> TraceRow {
        let s = env.state();
        TraceRow {
            time_s: s.time_s,
            step: s.step,
            joints: s.joints,
            tip: s.tip_pos,
            hook: s.hook_pos,
            rope: env.world().rope_points(),
            payload: s.payload_pos,
            payload_rot: env.payload_rotation(),
            swing_deg: s.swing.angle_rad.to_degrees(),
            swing_xy_deg: [s.swing.x_rad.to_degrees(), s.swing.y_rad.to_degrees()],
            warning: s.warning,
            distance_m: s.distance_m,
            sling_tension: env.sling_tension(),
            settling,
        }
    }
}

/// The time over which the placement window measures the payload's speed (s).
pub const SPEED_WINDOW_S: f64 = 1.0;

/// How the placement window after reaching went (see `crane_core::SuccessSpec`).
#[derive(Debug, Clone, PartialEq)]
pub struct Placement {
    /// At the end of the window the payload was within the placement limits, and nothing
    /// ended the window early.
    pub placed: bool,
    /// The first time from which the payload stayed within the limits to the end of the
    /// window (s since reset; none when it did not end within them).
    pub time_s: Option<f64>,
    /// Distance from the payload centre to the target at the end (m).
    pub error_m: f64,
    /// Swing angle at the end (deg).
    pub residual_swing_deg: f64,
    /// Payload speed at the end: its displacement over the last [`SPEED_WINDOW_S`] over
    /// that time (m/s).
    pub payload_speed_m_s: f64,
    /// What ended the window early (a collision, the swing limit), if anything.
    pub ended_by: Option<Outcome>,
}

/// The set-down window after the payload reached the target (the set-down ending,
/// `crane_core::Ending::SetDown`): how the payload touched down and whether it came to
/// rest on its support (`crane_core::SuccessSpec`).
#[derive(Debug, Clone, PartialEq)]
pub struct SetDown {
    /// At the end of the window the payload rested on its support within the set-down
    /// limits, after a touchdown, and nothing ended the window early.
    pub set_down: bool,
    /// The first time from which the payload rested within the limits to the end of the
    /// window: the end of the lift's cycle (s since reset; none when not set down).
    pub time_s: Option<f64>,
    /// The first touchdown on the support, if it touched down.
    pub touchdown: Option<Touch>,
    /// Distance from the payload centre to its resting pose below the target at the end
    /// (m).
    pub error_m: f64,
    /// The sling's pull on the payload over its weight at the end.
    pub tension: f64,
    /// Payload speed at the end, as [`Placement::payload_speed_m_s`] (m/s).
    pub payload_speed_m_s: f64,
    /// What ended the window early (a collision, the swing limit), if anything.
    pub ended_by: Option<Outcome>,
}

/// The numbers a run measures of every episode, each with the format its table cell
/// takes (see [`crane_core::cells`]): a field added here is a column of the harness's
/// `episodes.csv` and of its shard records, with nothing else to change.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpisodeMetrics {
    /// Simulated time to the end of the episode, the placement window aside (s).
    #[serde(with = "crane_core::cells::dp2")]
    pub time_s: f64,
    /// Control steps taken.
    pub steps: u32,
    /// Length of the payload's path (m).
    #[serde(with = "crane_core::cells::dp4")]
    pub path_m: f64,
    /// Largest swing angle (deg).
    #[serde(with = "crane_core::cells::dp4")]
    pub max_swing_deg: f64,
    /// Root-mean-square swing angle over the control steps (deg).
    #[serde(with = "crane_core::cells::dp4")]
    pub rms_swing_deg: f64,
    /// Swing angle at the last step (deg).
    #[serde(with = "crane_core::cells::dp4")]
    pub residual_swing_deg: f64,
    /// Distance from the payload centre to the target at the end (m).
    #[serde(with = "crane_core::cells::dp4")]
    pub final_error_m: f64,
    /// Smallest distance between the payload and an obstacle or environment item over
    /// the control steps (m); infinite when the scene has none (an empty cell).
    #[serde(with = "crane_core::cells::dp4")]
    pub min_clearance_m: f64,
    /// Wall time of the path planner that planned the episode's path (ms; 0 without
    /// one): measured and set by whoever planned, the runner only follows the plan.
    #[serde(with = "crane_core::cells::dp3")]
    pub plan_ms: f64,
    /// Mean wall time of one controller decision (us).
    #[serde(with = "crane_core::cells::dp2")]
    pub act_us_mean: f64,
    /// Largest wall time of one controller decision (us).
    #[serde(with = "crane_core::cells::dp2")]
    pub act_us_max: f64,
    /// Decisions where the controller fell back to its safe action.
    pub fallbacks: u64,
}

impl EpisodeMetrics {
    /// The metrics of an episode that ended before its first step, `final_error_m` from
    /// the target.
    pub fn before_start(final_error_m: f64) -> EpisodeMetrics {
        EpisodeMetrics {
            time_s: 0.0,
            steps: 0,
            path_m: 0.0,
            max_swing_deg: 0.0,
            rms_swing_deg: 0.0,
            residual_swing_deg: 0.0,
            final_error_m,
            min_clearance_m: f64::INFINITY,
            plan_ms: 0.0,
            act_us_mean: 0.0,
            act_us_max: 0.0,
            fallbacks: 0,
        }
    }
}

impl Default for EpisodeMetrics {
    fn default() -> EpisodeMetrics {
        EpisodeMetrics::before_start(f64::NAN)
    }
}

/// What an episode did.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeSummary {
    /// How it ended (`Timeout` on truncation); `Reached` when the payload reached the
    /// target, whatever happened in the placement window after it.
    pub outcome: Outcome,
    /// What was measured.
    pub metrics: EpisodeMetrics,
    /// The placement window, for an episode that reached the target with
    /// [`RunOptions::settle`] on and the hover ending.
    pub placement: Option<Placement>,
    /// The set-down window, for an episode that reached the target with
    /// [`RunOptions::settle`] on and the set-down ending.
    pub set_down: Option<SetDown>,
    /// The contact with the support that ended the episode as a collision (too fast, or
    /// outside the target region), if one did.
    pub impact: Option<Touch>,
    /// Control steps up to the end or the first reach in which the swing passed the
    /// plan's swing envelope (`Plan::swing_envelope_deg`); `None` when the plan assumes
    /// none.
    pub envelope_exceeded_steps: Option<u32>,
    /// The trace, when asked for.
    pub trace: Vec<TraceSample>,
    /// The full trace ([`RunOptions::rows`]): a row per control step from the reset to
    /// the end, the placement window included.
    pub rows: Vec<TraceRow>,
    /// Where the collision that ended the episode touched (world, m).
    pub contact_point: Option<DVec3>,
}

impl EpisodeSummary {
    /// A summary of an episode that ended as `outcome` before its first step.
    pub fn before_start(outcome: Outcome, final_error_m: f64) -> EpisodeSummary {
        EpisodeSummary {
            outcome,
            metrics: EpisodeMetrics::before_start(final_error_m),
            envelope_exceeded_steps: None,
            placement: None,
            set_down: None,
            impact: None,
            trace: Vec::new(),
            rows: Vec::new(),
            contact_point: None,
        }
    }
}

/// Options of [`run_episode`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RunOptions {
    /// Record a [`TraceSample`] every control step.
    pub trace: bool,
    /// Record a [`TraceRow`] every control step.
    pub rows: bool,
    /// Measure the payload's clearance to obstacles every control step.
    pub clearance: bool,
    /// After reaching the target, go on for the scenario's placement window
    /// (`success.settle_s`) and judge the placement.
    pub settle: bool,
    /// Count the steps whose swing passes this angle (deg): the plan's swing envelope
    /// ([`run_task`] takes it from the plan).
    pub swing_envelope_deg: Option<f64>,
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
    // The controller acts on what it observes; the summary is of the true state.
    let mut obs = env.observe();
    let mut state = env.state().clone();
    let mut s = EpisodeSummary::before_start(Outcome::Timeout, state.distance_m);
    s.envelope_exceeded_steps = opts.swing_envelope_deg.map(|_| 0);
    let mut sum_sq = 0.0;
    let mut act_total_us = 0.0;
    loop {
        if opts.trace {
            s.trace.push(TraceSample::of(&state));
        }
        if opts.rows {
            s.rows.push(TraceRow::of(env, false));
        }
        if opts.clearance {
            let pose = scenario
                .payload
                .pose_at(state.payload_pos, scenario.payload.yaw_rad);
            for b in &blockers {
                if let Ok(d) = parry3d::query::distance(
                    &b.pose,
                    b.shape.as_ref(),
                    &pose,
                    payload_shape.as_ref(),
                ) {
                    s.metrics.min_clearance_m =
                        s.metrics.min_clearance_m.min(f64::from(d.distance));
                }
            }
        }
        let t0 = Instant::now();
        let action = ctrl.act(&obs);
        let us = t0.elapsed().as_secs_f64() * 1e6;
        act_total_us += us;
        s.metrics.act_us_max = s.metrics.act_us_max.max(us);
        let prev = state.payload_pos;
        let st = env.step(action);
        s.metrics.steps += 1;
        s.metrics.path_m += (st.state.payload_pos - prev).length();
        s.metrics.max_swing_deg = s
            .metrics
            .max_swing_deg
            .max(st.info.max_swing_rad.to_degrees());
        if let (Some(n), Some(e)) = (s.envelope_exceeded_steps.as_mut(), opts.swing_envelope_deg) {
            *n += u32::from(st.info.max_swing_rad.to_degrees() > e);
        }
        let swing = st.state.swing.angle_rad.to_degrees();
        sum_sq += swing * swing;
        obs = st.obs;
        state = st.state;
        if let Some(o) = st.terminated {
            s.outcome = o;
            break;
        }
        if st.truncated {
            s.outcome = Outcome::Timeout;
            break;
        }
    }
    s.metrics.time_s = state.time_s;
    s.metrics.residual_swing_deg = state.swing.angle_rad.to_degrees();
    s.metrics.final_error_m = state.distance_m;
    s.metrics.rms_swing_deg = (sum_sq / f64::from(s.metrics.steps.max(1))).sqrt();
    let mut decisions = s.metrics.steps;
    if opts.settle && env.continue_after_reach() {
        let ending = env.scenario().success.ending;
        let w = match ending {
            Ending::Hover => settle(env, ctrl, (obs, state), opts, (&mut s.trace, &mut s.rows)),
            Ending::SetDown => set_down(env, ctrl, (obs, state), opts, (&mut s.trace, &mut s.rows)),
        };
        decisions += w.taken;
        act_total_us += w.total_us;
        s.metrics.act_us_max = s.metrics.act_us_max.max(w.max_us);
        s.metrics.residual_swing_deg = w.state.swing.angle_rad.to_degrees();
        s.metrics.final_error_m = w.state.distance_m;
        let speed = w.speed();
        match ending {
            Ending::Hover => {
                let placed = w.ended_by.is_none() && w.since.is_some();
                s.placement = Some(Placement {
                    placed,
                    time_s: if placed { w.since } else { None },
                    error_m: w.state.distance_m,
                    residual_swing_deg: w.state.swing.angle_rad.to_degrees(),
                    payload_speed_m_s: speed,
                    ended_by: w.ended_by,
                });
            }
            Ending::SetDown => {
                let touchdown = env.touchdown();
                let ok = w.ended_by.is_none() && touchdown.is_some() && w.since.is_some();
                let (rest, _) = env.rest();
                s.set_down = Some(SetDown {
                    set_down: ok,
                    time_s: if ok { w.since } else { None },
                    touchdown,
                    error_m: (w.state.payload_pos - rest).length(),
                    tension: env.sling_tension(),
                    payload_speed_m_s: speed,
                    ended_by: w.ended_by,
                });
            }
        }
    } else {
        if opts.trace {
            s.trace.push(TraceSample::of(&state));
        }
        if opts.rows {
            s.rows.push(TraceRow::of(env, false));
        }
    }
    s.contact_point = env.contact_point();
    s.impact = env.impact();
    s.metrics.act_us_mean = act_total_us / f64::from(decisions.max(1));
    s.metrics.fallbacks = ctrl.stats().fallbacks;
    s
}

/// How a window after the first reach went.
struct Window {
    /// The first time from which the payload stayed within the window's limits to its
    /// end (none when it did not end within them).
    since: Option<f64>,
    /// What ended the window early, if anything.
    ended_by: Option<Outcome>,
    /// The true state at the end.
    state: crane_core::Observation,
    /// The payload centre at every step of the window, the reach's included.
    history: Vec<DVec3>,
    /// The control period (s).
    period: f64,
    /// Steps taken, and the decisions' total and largest wall time (us).
    taken: u32,
    total_us: f64,
    max_us: f64,
}

impl Window {
    /// The payload's speed at the end: its displacement over the last
    /// [`SPEED_WINDOW_S`] (or what there is of it) over that time; the rope's links
    /// bounce by millimetres at a few hertz, which an instantaneous velocity would count
    /// as motion.
    fn speed(&self) -> f64 {
        speed_over(&self.history, self.period)
    }
}

fn speed_over(h: &[DVec3], period: f64) -> f64 {
    let span = ((SPEED_WINDOW_S / period).round() as usize).max(1);
    let k = span.min(h.len().saturating_sub(1));
    if k == 0 {
        0.0
    } else {
        (h[h.len() - 1] - h[h.len() - 1 - k]).length() / (k as f64 * period)
    }
}

/// Runs the controller after the reach (`(observed, true)` states there) for at most
/// `max_steps` steps, or until `judge` says the window is over; `judge` also says
/// whether the payload is within the window's limits after each step (the env, the true
/// state and the payload's history given).
#[allow(clippy::type_complexity)]
fn run_window(
    env: &mut Env,
    ctrl: &mut dyn Controller,
    (mut obs, mut state): (crane_core::Observation, crane_core::Observation),
    opts: RunOptions,
    (trace, rows): (&mut Vec<TraceSample>, &mut Vec<TraceRow>),
    max_steps: u32,
    judge: &mut dyn FnMut(&Env, &crane_core::Observation, &[DVec3]) -> (bool, bool),
) -> Window {
    let period = env.scenario().limits.control_period_s;
    let mut history = vec![state.payload_pos];
    let mut since = judge(env, &state, &history).0.then_some(state.time_s);
    let (mut total_us, mut max_us) = (0.0, 0.0f64);
    let mut ended_by = None;
    let mut taken = 0;
    for k in 0..max_steps {
        if opts.trace {
            trace.push(TraceSample::of(&state));
        }
        if opts.rows {
            rows.push(TraceRow::of(env, k > 0));
        }
        let t0 = Instant::now();
        let action = ctrl.act(&obs);
        let us = t0.elapsed().as_secs_f64() * 1e6;
        total_us += us;
        max_us = max_us.max(us);
        let st = env.step(action);
        taken += 1;
        obs = st.obs;
        state = st.state;
        history.push(state.payload_pos);
        let (within, over) = judge(env, &state, &history);
        since = if within {
            since.or(Some(state.time_s))
        } else {
            None
        };
        if let Some(o) = st.terminated {
            ended_by = Some(o);
            break;
        }
        if over {
            break;
        }
    }
    if opts.trace {
        trace.push(TraceSample::of(&state));
    }
    if opts.rows {
        rows.push(TraceRow::of(env, true));
    }
    Window {
        since,
        ended_by,
        state,
        history,
        period,
        taken,
        total_us,
        max_us,
    }
}

/// The placement window: the controller acts for `success.settle_s` more on what it
/// observes; the placement is judged on the true state.
fn settle(
    env: &mut Env,
    ctrl: &mut dyn Controller,
    start: (crane_core::Observation, crane_core::Observation),
    opts: RunOptions,
    out: (&mut Vec<TraceSample>, &mut Vec<TraceRow>),
) -> Window {
    let spec = env.scenario().success;
    let period = env.scenario().limits.control_period_s;
    let steps = (spec.settle_s / period - 1e-9).ceil().max(1.0) as u32;
    let mut judge = |_: &Env, o: &crane_core::Observation, h: &[DVec3]| {
        let within = spec.holds(
            o.distance_m,
            o.swing.angle_rad.to_degrees(),
            speed_over(h, period),
        );
        (within, false)
    };
    run_window(env, ctrl, start, opts, out, steps, &mut judge)
}

/// The set-down window: the controller acts until the payload touches its support (at
/// most `success.set_down_window_s`), then for `success.settle_s` more; the payload
/// rests as [`crane_core::SuccessSpec::rests`] says.
fn set_down(
    env: &mut Env,
    ctrl: &mut dyn Controller,
    start: (crane_core::Observation, crane_core::Observation),
    opts: RunOptions,
    out: (&mut Vec<TraceSample>, &mut Vec<TraceRow>),
) -> Window {
    let s = std::sync::Arc::clone(env.scenario());
    let spec = s.success;
    let period = s.limits.control_period_s;
    let (rest, yaw) = env.rest();
    let reach_t = start.1.time_s;
    let steps = ((spec.set_down_window_s + spec.settle_s) / period - 1e-9)
        .ceil()
        .max(1.0) as u32;
    let mut judge = |env: &Env, o: &crane_core::Observation, h: &[DVec3]| {
        let touchdown = env.touchdown();
        let over = match touchdown {
            Some(t) => o.time_s >= t.time_s + spec.settle_s - 1e-9,
            None => o.time_s >= reach_t + spec.set_down_window_s - 1e-9,
        };
        let yaw_err = if s.target.yaw_rad.is_some() {
            let axis = env.payload_rotation() * DVec3::X;
            let d = (axis.y.atan2(axis.x) - yaw).rem_euclid(std::f64::consts::PI);
            d.min(std::f64::consts::PI - d).to_degrees()
        } else {
            0.0
        };
        let within = touchdown.is_some()
            && spec.rests(
                &crane_core::Rest {
                    distance_m: (o.payload_pos - rest).length(),
                    yaw_err_deg: yaw_err,
                    speed_m_s: speed_over(h, period),
                    tension: env.sling_tension(),
                    tip_offset_m: (o.tip_pos - rest).truncate().length(),
                },
                s.rope.length_m,
            );
        (within, over)
    };
    run_window(env, ctrl, start, opts, out, steps, &mut judge)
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
        return EpisodeSummary::before_start(outcome, env.state().distance_m);
    }
    let opts = RunOptions {
        swing_envelope_deg: plan.and_then(|p| p.swing_envelope_deg),
        ..opts
    };
    run_episode(env, ctrl, opts)
}
