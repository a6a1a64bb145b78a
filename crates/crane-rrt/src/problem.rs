//! The problem definition: where the path starts and ends, checked before any search.
//!
//! Every path begins with a vertical lift of `lift_m` off the start surface: at the
//! start the payload rests on that surface, so the lift is checked with the exact load
//! (no swing margin: the load is at rest) and with contact with the start surface
//! allowed. The search starts from the lifted tip, which must be a valid state. The goal
//! is the tip over the task's target, which must be a valid state too.

use crane_core::Task;
use glamx::DVec3;

use crate::validity::ValidityChecker;

/// Start and goal of one task, validated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProblemDefinition {
    /// The tip with the payload resting at its start (m): the path's first waypoint.
    pub rest: DVec3,
    /// The tip after the vertical lift (m): the root of the search tree.
    pub start: DVec3,
    /// The tip holding the payload centre at the task's target (m): the last waypoint.
    pub goal: DVec3,
    /// The scene item the payload starts on, exempt on the lift.
    pub start_surface: Option<u32>,
}

/// Why a task's start or goal is invalid.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProblemError {
    /// The start or the lift off the start surface is outside the reach or blocked.
    #[error("invalid start: {0}")]
    InvalidStart(String),
    /// The goal is outside the reach or in collision.
    #[error("invalid goal: {0}")]
    InvalidGoal(String),
}

impl ProblemDefinition {
    /// The start, lift and goal of `task`, each checked against `checker`.
    pub fn new(
        task: &Task,
        checker: &ValidityChecker,
        lift_m: f64,
    ) -> Result<ProblemDefinition, ProblemError> {
        let s = &task.scenario;
        let rest = s.tip_for(s.payload.start);
        let start = rest + DVec3::Z * lift_m;
        let goal = s.tip_for(task.target);
        let start_surface = checker.scene.find(&s.start_surface.0);
        let pd = ProblemDefinition {
            rest,
            start,
            goal,
            start_surface,
        };
        pd.check_start(checker)?;
        pd.check_goal(checker)?;
        Ok(pd)
    }

    fn check_start(&self, checker: &ValidityChecker) -> Result<(), ProblemError> {
        let reach = &checker.space.reach;
        if !reach.contains(self.rest) || !reach.segment_inside(self.rest, self.start, 1e-4) {
            return Err(ProblemError::InvalidStart(format!(
                "the lift from the tip {} to {} is outside the crane's reach",
                self.rest, self.start
            )));
        }
        if let Some(id) =
            checker.swept_collision(&checker.exact, self.rest, self.start, self.start_surface)
        {
            return Err(ProblemError::InvalidStart(format!(
                "the load lifted off its start surface hits `{}`",
                checker.name(id)
            )));
        }
        if let Some(id) = checker.collision_at(&checker.envelope, self.start, None) {
            return Err(ProblemError::InvalidStart(format!(
                "the lifted load with its swing margin touches `{}`",
                checker.name(id)
            )));
        }
        Ok(())
    }

    fn check_goal(&self, checker: &ValidityChecker) -> Result<(), ProblemError> {
        if !checker.space.reach.contains(self.goal) {
            return Err(ProblemError::InvalidGoal(format!(
                "the tip {} over the target is outside the crane's reach",
                self.goal
            )));
        }
        if let Some(id) = checker.collision_at(&checker.envelope, self.goal, None) {
            return Err(ProblemError::InvalidGoal(format!(
                "the load over the target with its swing margin touches `{}`",
                checker.name(id)
            )));
        }
        Ok(())
    }
}
