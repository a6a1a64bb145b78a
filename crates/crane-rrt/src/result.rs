//! What a search returns: the outcome, the path with its length and clearance, and
//! the statistics of the run.

use crane_core::{Plan, PlanError};
use glamx::DVec3;

/// How a search ended (OMPL's planner status, less the cases that cannot occur here).
#[derive(Debug, Clone, PartialEq)]
pub enum RrtOutcome {
    /// A path from the start to the goal was found.
    Exact,
    /// The budget ran out before the goal was reached; the path leads to the tree's
    /// node closest to the pre-goal (where the final descent would begin).
    Approximate {
        /// Distance from the path's end to the pre-goal (m).
        distance_m: f64,
    },
    /// The budget ran out with no node nearer the goal than the start.
    Timeout,
    /// The start (or the lift off the start surface) is outside the reach or blocked;
    /// nothing was searched.
    InvalidStart(String),
    /// The goal is outside the reach or in collision; nothing was searched.
    InvalidGoal(String),
}

/// One improvement of the best path in the tree.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CostSample {
    /// Time since the call began (s).
    pub time_s: f64,
    /// Iteration at which it was found.
    pub iteration: u64,
    /// Cost of the tree's best path, lift and final descent included, in the search's
    /// metric: its length at the tip (m) in tip space, its scaled joint length (s) in
    /// joint space.
    pub cost_m: f64,
}

/// Counters and timings of one search.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RrtStats {
    /// Iterations (samples drawn).
    pub iterations: u64,
    /// Nodes in the tree at the end (root and goal included).
    pub tree_nodes: usize,
    /// State validity checks.
    pub state_checks: u64,
    /// Motion (edge) validity checks, shortcutting included.
    pub motion_checks: u64,
    /// Successful re-parentings during rewiring.
    pub rewires: u64,
    /// Time from the call to the first path to the goal (s).
    pub first_solution_s: Option<f64>,
    /// Iteration of the first path to the goal.
    pub first_solution_iteration: Option<u64>,
    /// Cost of the tree's best path when the search ended, before shortcutting, lift
    /// and final descent included, in the search's metric (see [`CostSample::cost_m`]).
    pub tree_cost_m: Option<f64>,
    /// Every improvement of the tree's best path, in order.
    pub cost_history: Vec<CostSample>,
    /// Time to build the checker for a new scenario and validate the problem (s).
    pub setup_s: f64,
    /// Time in the search loop (s).
    pub search_s: f64,
    /// Time shortcutting and measuring the final path (s).
    pub post_s: f64,
    /// Time of the whole call (s).
    pub total_s: f64,
}

/// The result of [`crate::RrtStar::solve`].
#[derive(Debug, Clone, PartialEq)]
pub struct RrtSolution {
    /// How the search ended.
    pub outcome: RrtOutcome,
    /// Boom-tip waypoints from the resting start (m): the tip over the resting payload,
    /// the tip after the vertical lift, the search path's waypoints and, for
    /// [`RrtOutcome::Exact`], the pre-goal and the goal, the last segment being the
    /// final vertical descent (none where the goal needs no descent); empty for invalid
    /// problems.
    pub waypoints: Vec<DVec3>,
    /// Length of the waypoint polyline (m).
    pub length_m: f64,
    /// Smallest distance from the exact (unswung) load to any scene item along the
    /// path after the lift (the final descent included), sampled every
    /// `clearance_step_m` (m); `None` without a path.
    pub min_clearance_m: Option<f64>,
    /// Counters and timings.
    pub stats: RrtStats,
    /// The swing angle the load's envelope allows for (rad).
    pub swing_envelope_rad: f64,
}

impl RrtSolution {
    /// The plan for the harness: the waypoints of an exact solution, or why there is
    /// none.
    pub fn to_plan(&self) -> Result<Plan, PlanError> {
        match &self.outcome {
            RrtOutcome::Exact => Ok(Plan {
                waypoints: self.waypoints.clone(),
                length_m: self.length_m,
                min_clearance_m: self.min_clearance_m,
                plan_time_s: self.stats.total_s,
                swing_envelope_deg: Some(self.swing_envelope_rad.to_degrees()),
            }),
            RrtOutcome::Approximate { distance_m } => Err(PlanError::NoPath(format!(
                "the closest path found ends {distance_m:.3} m from the goal after {} iterations",
                self.stats.iterations
            ))),
            RrtOutcome::Timeout => Err(PlanError::NoPath(format!(
                "no progress towards the goal in {} iterations",
                self.stats.iterations
            ))),
            RrtOutcome::InvalidStart(why) => Err(PlanError::InvalidStart(why.clone())),
            RrtOutcome::InvalidGoal(why) => Err(PlanError::InvalidGoal(why.clone())),
        }
    }
}

/// Length of a polyline (m).
pub fn polyline_length(points: &[DVec3]) -> f64 {
    points.windows(2).map(|w| w[0].distance(w[1])).sum()
}
