//! The planner interface: an offline path planner (RRT*) produces a [`Plan`] of boom-tip
//! waypoints; a [`Controller`] turns observations into actions every control step
//! (MPC, a plain tracker, a PPO policy). A registry entry in the harness pairs an
//! optional path planner with a controller.

use std::time::Duration;

use glamx::DVec3;

use crate::episode::{Action, Observation, Task};

/// Limits on a path planner's search. Serialised with serde's form of a duration
/// (`max_time = { secs, nanos }`), which reads back exactly.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Budget {
    /// Wall-clock limit.
    pub max_time: Duration,
    /// Iteration limit.
    pub max_iterations: u64,
}

impl Default for Budget {
    /// One second, a million iterations.
    fn default() -> Self {
        Budget {
            max_time: Duration::from_secs(1),
            max_iterations: 1_000_000,
        }
    }
}

/// A lift path: boom-tip positions from the start tip to the tip over the target.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Plan {
    /// Boom-tip waypoints (m), first the start, last the goal.
    pub waypoints: Vec<DVec3>,
    /// Length of the polyline (m).
    pub length_m: f64,
    /// Smallest clearance of the hanging load along the path (m), if the planner knows it.
    pub min_clearance_m: Option<f64>,
    /// Wall time spent planning (s).
    pub plan_time_s: f64,
    /// The largest rope swing (deg) the plan's clearances allow for, if it assumes one:
    /// the runner counts the steps in which the executed swing leaves it.
    pub swing_envelope_deg: Option<f64>,
}

impl Plan {
    /// A plan through `waypoints`, with its length computed.
    pub fn from_waypoints(waypoints: Vec<DVec3>) -> Plan {
        let length_m = waypoints.windows(2).map(|w| (w[1] - w[0]).length()).sum();
        Plan {
            waypoints,
            length_m,
            min_clearance_m: None,
            plan_time_s: 0.0,
            swing_envelope_deg: None,
        }
    }
}

/// Why a path planner returned no plan.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// The start state is in collision or outside the reach.
    #[error("invalid start: {0}")]
    InvalidStart(String),
    /// The goal state is in collision or outside the reach.
    #[error("invalid goal: {0}")]
    InvalidGoal(String),
    /// No path was found within the budget.
    #[error("no path within the budget ({0})")]
    NoPath(String),
    /// The planner's configuration is invalid.
    #[error("planner config: {0}")]
    Config(String),
}

/// An offline path planner.
pub trait PathPlanner: Send {
    /// Plans a boom-tip path for `task` within `budget`.
    fn plan(&mut self, task: &Task, budget: &Budget) -> Result<Plan, PlanError>;
}

/// Why a controller could not start an episode.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CtrlError {
    /// The configuration is invalid or does not fit the task.
    #[error("controller config: {0}")]
    Config(String),
    /// The controller needs a reference plan and got none, or one it cannot follow.
    #[error("bad reference: {0}")]
    Reference(String),
}

/// Counters a controller keeps over an episode (solver failures, fallbacks).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ControllerStats {
    /// Decisions taken.
    pub decisions: u64,
    /// Decisions where the controller fell back to its safe action.
    pub fallbacks: u64,
}

/// A feedback controller, called once per control step.
pub trait Controller: Send {
    /// Prepares for an episode of `task`, following `reference` when given.
    fn reset(&mut self, task: &Task, reference: Option<&Plan>) -> Result<(), CtrlError>;
    /// The action for the current observation.
    fn act(&mut self, obs: &Observation) -> Action;
    /// Counters since the last reset.
    fn stats(&self) -> ControllerStats {
        ControllerStats::default()
    }
}
