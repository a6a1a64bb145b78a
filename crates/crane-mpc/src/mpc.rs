//! The MPC controller: each control step, estimate the swing, update and solve the QP,
//! and turn the first planned tip velocity into joint targets for the actuators.

use std::sync::Arc;

use crane_core::{
    Action, Controller, ControllerStats, CtrlError, DVec3, JointPos, Observation, Plan, Scenario,
    Task,
};

use crate::config::MpcConfig;
use crate::estimate::SwingFilter;
use crate::kin::{joint_speeds, targets_for_speeds, tip_velocity};
use crate::model::SwingModel;
use crate::qp::{MpcQp, QpState, SolveStatus};
use crate::reference::{Reference, direct_path};

/// How many decisions ended in each solver outcome since the last reset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SolveCounts {
    /// Solved: the plan was used.
    pub solved: u64,
    /// Solved only to reduced accuracy: fell back.
    pub inaccurate: u64,
    /// Infeasible constraint set: fell back.
    pub infeasible: u64,
    /// Iteration or time limit, numerical trouble, unbounded, update failure: fell back.
    pub failed: u64,
}

/// Everything that lives for one episode.
struct Episode {
    scenario: Arc<Scenario>,
    model: SwingModel,
    qp: MpcQp,
    reference: Reference,
    /// Planned velocities of the last successful solve (world, m/s), steps 1..=N.
    plan: Vec<DVec3>,
    has_plan: bool,
    /// Tip acceleration commanded for the last step (world, m/s^2).
    prev_accel: DVec3,
    window: Vec<(DVec3, DVec3)>,
    poses: Vec<DVec3>,
    /// The swing estimator, where the scenario's swing is observed with noise.
    filter: Option<SwingFilter>,
    /// With the set-down ending: the payload centre's height at rest on its support.
    rest_z: Option<f64>,
    /// The payload has come down onto its support in the set-down's descent: from then on
    /// the tip follows the descent's reference directly, since a slack rope's swing is no
    /// swing to suppress.
    landed: bool,
}

/// How close above its resting height the payload counts as landed (m): within it, a
/// column tilted by 1 degree touches its support with one end.
const LANDED_M: f64 = 0.05;

/// The swing-suppression MPC, a [`Controller`]: follows the reference plan given to
/// [`Controller::reset`], or the operator's direct path when none is given.
pub struct MpcController {
    cfg: MpcConfig,
    ep: Option<Episode>,
    stats: ControllerStats,
    counts: SolveCounts,
    last_status: Option<SolveStatus>,
}

impl std::fmt::Debug for MpcController {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MpcController")
            .field("cfg", &self.cfg)
            .field("stats", &self.stats)
            .field("counts", &self.counts)
            .field("last_status", &self.last_status)
            .finish()
    }
}

impl MpcController {
    /// A controller with `cfg` (validated here).
    pub fn new(cfg: MpcConfig) -> Result<MpcController, crate::ConfigError> {
        cfg.validate()?;
        Ok(MpcController {
            cfg,
            ep: None,
            stats: ControllerStats::default(),
            counts: SolveCounts::default(),
            last_status: None,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &MpcConfig {
        &self.cfg
    }

    /// Outcome of the last decision's solve (`None` before the first decision).
    pub fn last_status(&self) -> Option<SolveStatus> {
        self.last_status
    }

    /// Solver outcomes since the last reset.
    pub fn solve_counts(&self) -> SolveCounts {
        self.counts
    }

    /// The reference being followed (after a reset).
    pub fn reference(&self) -> Option<&Reference> {
        self.ep.as_ref().map(|e| &e.reference)
    }

    /// The QP of the episode (after a reset).
    pub fn qp(&self) -> Option<&MpcQp> {
        self.ep.as_ref().map(|e| &e.qp)
    }

    /// The decision state the QP starts from for observation `obs`: the observed swing,
    /// or its estimate where the swing is observed with noise.
    fn state(ep: &mut Episode, obs: &Observation) -> QpState {
        let measured = ep.model.observe(obs);
        let [along, across] = match &mut ep.filter {
            Some(f) => f.update(ep.prev_accel, measured),
            None => measured,
        };
        QpState {
            tip_pos: obs.tip_pos,
            tip_vel: tip_velocity(&ep.scenario.crane, &obs.joints, obs.joint_vel),
            joints: obs.joints,
            joint_vel: obs.joint_vel,
            prev_accel: ep.prev_accel,
            along,
            across,
        }
    }

    /// Joint speeds that slow every joint down at `fallback_decel_fraction` of its
    /// acceleration limit.
    fn decelerate(&self, ep: &Episode, obs: &Observation) -> [f64; 3] {
        let lims = ep.scenario.crane.limits();
        let dt = ep.scenario.limits.control_period_s;
        let mut want = obs.joint_vel;
        for (i, w) in want.iter_mut().enumerate() {
            let dv = self.cfg.fallback_decel_fraction * lims[i].acceleration * dt;
            *w = w.signum() * (w.abs() - dv).max(0.0);
        }
        want
    }
}

/// A small command: the tip where it is.
fn hold(obs: &Observation) -> Action {
    Action::TipTarget(obs.tip_pos)
}

impl Controller for MpcController {
    fn reset(&mut self, task: &Task, reference: Option<&Plan>) -> Result<(), CtrlError> {
        self.cfg
            .validate()
            .map_err(|e| CtrlError::Config(e.to_string()))?;
        self.stats = ControllerStats::default();
        self.counts = SolveCounts::default();
        self.last_status = None;
        self.ep = None;
        let s = Arc::clone(&task.scenario);
        let start_tip = s.tip_for(s.payload.start);
        let plan = match reference {
            Some(p) => p.clone(),
            None => direct_path(task, &self.cfg.reference),
        };
        let reference = Reference::from_plan(&s, &plan, start_tip, &self.cfg.reference)?
            .with_ending(task, &self.cfg.reference);
        let model = SwingModel::from_scenario(&s);
        let filter = SwingFilter::for_scenario(&s, &model, self.cfg.estimator_accel_std);
        let theta_max = self
            .cfg
            .theta_max_deg
            .unwrap_or(s.limits.theta_thr_deg)
            .to_radians();
        let dt = s.limits.control_period_s;
        let joints: JointPos = s.crane.ik(start_tip, 0.0).joints;
        let qp = MpcQp::new(&s.crane, &model, dt, theta_max, &joints, &self.cfg)
            .map_err(|e| CtrlError::Config(e.to_string()))?;
        let n = self.cfg.horizon;
        let rest_z =
            (s.success.ending == crane_core::Ending::SetDown).then(|| s.rest_for(task.target).0.z);
        self.ep = Some(Episode {
            scenario: s,
            model,
            qp,
            reference,
            plan: vec![DVec3::ZERO; n],
            has_plan: false,
            prev_accel: DVec3::ZERO,
            window: vec![(DVec3::ZERO, DVec3::ZERO); n],
            poses: vec![DVec3::ZERO; n],
            filter,
            rest_z,
            landed: false,
        });
        Ok(())
    }

    fn act(&mut self, obs: &Observation) -> Action {
        self.stats.decisions += 1;
        let Some(mut ep) = self.ep.take() else {
            self.stats.fallbacks += 1;
            return hold(obs);
        };
        let s = Arc::clone(&ep.scenario);
        let dt = s.limits.control_period_s;
        let n = self.cfg.horizon;
        let descending = ep
            .reference
            .descent_from_s()
            .is_some_and(|t0| obs.time_s >= t0);
        ep.landed |= descending && ep.rest_z.is_some_and(|z| obs.payload_pos.z <= z + LANDED_M);
        if ep.landed {
            let goal = ep.reference.at(obs.time_s + dt).pos;
            self.ep = Some(ep);
            return Action::TipTarget(goal);
        }
        let state = Self::state(&mut ep, obs);
        for k in 0..n {
            let r = ep.reference.at(obs.time_s + dt * (k + 1) as f64);
            ep.window[k] = (r.pos, r.vel);
        }
        // Poses for the joint rows: the last plan shifted by a step, else the reference.
        if ep.has_plan {
            let mut p = state.tip_pos;
            let mut v = state.tip_vel;
            for k in 0..n {
                let vn = ep.plan[(k + 1).min(n - 1)];
                p += (v + vn) * (0.5 * dt);
                ep.poses[k] = p;
                v = vn;
            }
        } else {
            for k in 0..n {
                ep.poses[k] = ep.window[k].0;
            }
        }
        let status = ep.qp.solve(&state, &ep.window, &ep.poses);
        self.last_status = Some(status);
        let want = if status.is_ok() {
            self.counts.solved += 1;
            for k in 0..n {
                ep.plan[k] = ep.qp.velocity(k + 1);
            }
            ep.has_plan = true;
            let v1 = ep.plan[0];
            ep.prev_accel = (v1 - state.tip_vel) / dt;
            let p1 = state.tip_pos + (state.tip_vel + v1) * (0.5 * dt);
            let q1 = s.crane.ik(p1, obs.joints.slew_rad).joints;
            joint_speeds(&s.crane, &q1, v1)
        } else {
            match status {
                SolveStatus::Inaccurate => self.counts.inaccurate += 1,
                SolveStatus::Infeasible => self.counts.infeasible += 1,
                _ => self.counts.failed += 1,
            }
            self.stats.fallbacks += 1;
            ep.has_plan = false;
            let want = self.decelerate(&ep, obs);
            let v1 = tip_velocity(&s.crane, &obs.joints, want);
            ep.prev_accel = (v1 - state.tip_vel) / dt;
            want
        };
        let substeps = s.limits.physics_substeps;
        let dt_sub = dt / f64::from(substeps);
        let targets =
            targets_for_speeds(&s.crane, &obs.joints, obs.joint_vel, want, substeps, dt_sub);
        let mut tip = s.crane.tip(&targets);
        // In the set-down's descent the tip's height follows the reference, as a
        // crane lowers a load at a set speed; the MPC keeps the swing in check across.
        if ep
            .reference
            .descent_from_s()
            .is_some_and(|t0| obs.time_s + dt > t0)
        {
            tip.z = ep.reference.at(obs.time_s + dt).pos.z;
        }
        self.ep = Some(ep);
        Action::TipTarget(tip)
    }

    fn stats(&self) -> ControllerStats {
        self.stats
    }
}
