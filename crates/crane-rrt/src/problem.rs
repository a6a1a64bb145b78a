//! The problem definition: where the path starts and ends, checked before any search.
//!
//! The search runs between two tips where the load's full envelope (swing margin,
//! downward margin, safety distance) is clear; short vertical segments join them to the
//! tips where the payload rests at its start and hovers over its target:
//! - the lift: at the start the payload rests on its start surface, so every path
//!   begins with a vertical lift, checked with the exact load (no margins: the load is
//!   at rest) and with contact with the start surface allowed. It ends at the root of
//!   the search, where the envelope must be clear of everything, so it is longer than
//!   the downward margin plus the safety distance. Its height is `lift_m` or, by
//!   default, derived: the lowest height on a 1 cm grid above that bound where the
//!   envelope is clear (by at least 1 mm);
//! - the descent: the target hovers over its support (0.25 m over the bed or the
//!   ground), within the downward margin, so the search ends at the pre-goal, the
//!   lowest tip on a 1 cm grid straight above the goal where the envelope is clear (by
//!   at least 1 mm), and
//!   every path ends with the vertical descent from there to the goal, checked with the
//!   exact load dilated by the safety distance (no swing or downward margin) against
//!   everything. Where the envelope is clear at the goal itself there is no descent.
//!
//! The goal itself must be within the reach and clear with the swing margin and the
//! safety distance (no downward margin), and the crane's structure must keep its safety
//! distance on the lift, at the goal and on the descent. Starts and goals that fail are
//! reported with the item in the way and how far into it the load or the crane reaches.

use crane_core::Task;
use glamx::DVec3;

use crate::boom::{BoomContact, BoomItem};
use crate::validity::ValidityChecker;

/// Spacing of the heights tried for a derived lift or descent (m).
pub const RAISE_STEP_M: f64 = 0.01;

/// The highest lift or descent tried above its lower bound (m).
pub const MAX_RAISE_M: f64 = 2.0;

/// A derived lift or descent ends where the envelope is at least this far from every
/// item, not merely touching (m).
pub const CLEAR_GAP_M: f64 = 1e-3;

/// Start and goal of one task, validated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProblemDefinition {
    /// The tip with the payload resting at its start (m): the path's first waypoint.
    pub rest: DVec3,
    /// The tip after the vertical lift (m): the root of the search tree.
    pub start: DVec3,
    /// The tip over the goal where the search ends and the final descent begins (m);
    /// the goal itself where no descent is needed.
    pub pre_goal: DVec3,
    /// The tip holding the payload centre at the task's target (m): the last waypoint.
    pub goal: DVec3,
    /// The slew the episode starts at, turned the short way towards the target (rad).
    pub start_slew_rad: f64,
    /// The height of the lift (m).
    pub lift_m: f64,
    /// The height of the final descent (m; 0 without one).
    pub descent_m: f64,
    /// The scene item the payload starts on, exempt on the lift.
    pub start_surface: Option<u32>,
}

/// Why a task's start or goal is invalid.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProblemError {
    /// The start or the lift off the start surface is outside the reach or blocked.
    #[error("invalid start: {0}")]
    InvalidStart(String),
    /// The goal, or the descent to it, is outside the reach or in collision.
    #[error("invalid goal: {0}")]
    InvalidGoal(String),
}

/// The lowest height `h = from_m + k RAISE_STEP_M` (`k = 0, 1, ...`, up to
/// `MAX_RAISE_M` over `from_m`) at which the tip `base + h z` is within the reach and
/// the envelope there is at least `CLEAR_GAP_M` from every item.
fn clear_height(checker: &ValidityChecker, base: DVec3, from_m: f64) -> Option<f64> {
    let steps = (MAX_RAISE_M / RAISE_STEP_M).round() as u32;
    (0..=steps)
        .map(|k| from_m + f64::from(k) * RAISE_STEP_M)
        .find(|&h| {
            let tip = base + DVec3::Z * h;
            checker.space.reach.contains(tip)
                && checker.collision_at(&checker.envelope, tip, None).is_none()
                && checker.clearance(&checker.envelope, tip, None, CLEAR_GAP_M) >= CLEAR_GAP_M
        })
}

/// What the envelope at `tip` touches and how deep, for messages.
fn blocker(checker: &ValidityChecker, tip: DVec3) -> String {
    match checker.collision_at(&checker.envelope, tip, None) {
        Some(id) => format!(
            "`{}`, {:.2} m into it",
            checker.name(id),
            checker.depth(&checker.envelope, tip, id)
        ),
        None if !checker.space.reach.contains(tip) => "the reach".to_string(),
        None => match checker.boom_contact_at(tip) {
            Some(c) => boom_words(checker, &c),
            None => "nothing".to_string(),
        },
    }
}

/// A crane contact in words.
fn boom_words(checker: &ValidityChecker, c: &BoomContact) -> String {
    let what = match c.item {
        BoomItem::Scene(id) => format!("`{}`", checker.name(id)),
        BoomItem::Load(part) => format!("the {part}"),
    };
    format!(
        "the crane's {} is {:.2} m from {what} (it keeps {:.2} m)",
        c.link,
        c.distance_m,
        checker.boom.as_ref().map_or(0.0, |b| b.safety_m)
    )
}

impl ProblemDefinition {
    /// The start, lift, pre-goal, descent and goal of `task`, each checked against
    /// `checker`; `lift_m` is the lift's height, `None` to derive it.
    pub fn new(
        task: &Task,
        checker: &ValidityChecker,
        lift_m: Option<f64>,
    ) -> Result<ProblemDefinition, ProblemError> {
        let s = &task.scenario;
        let rest = s.tip_for(s.payload.start);
        let goal = s.tip_for(task.target);
        let start_surface = checker.scene.find(&s.start_surface.0);
        let lift_m = match lift_m {
            Some(l) => l,
            None => {
                // Below this the envelope reaches into the surface the payload rests on.
                let bound = checker.envelope.below_m + checker.envelope.safety_m;
                let from = ((bound / RAISE_STEP_M + 1e-6).floor() + 1.0) * RAISE_STEP_M;
                clear_height(checker, rest, from).ok_or_else(|| {
                    ProblemError::InvalidStart(format!(
                        "the lifted load with its swing and downward margins is blocked at \
                         every height from {from:.2} m to {:.2} m over its start (at the \
                         lowest by `{}`)",
                        from + MAX_RAISE_M,
                        blocker(checker, rest + DVec3::Z * from)
                    ))
                })?
            }
        };
        let start = rest + DVec3::Z * lift_m;
        check_start(checker, rest, start, start_surface)?;
        check_goal(checker, goal)?;
        let descent_m = clear_height(checker, goal, 0.0).ok_or_else(|| {
            ProblemError::InvalidGoal(format!(
                "the load with its swing and downward margins is blocked at every height up \
                 to {MAX_RAISE_M} m over the target (at the lowest by {})",
                blocker(checker, goal)
            ))
        })?;
        let pre_goal = goal + DVec3::Z * descent_m;
        if descent_m > 0.0 {
            check_descent(checker, pre_goal, goal)?;
        }
        Ok(ProblemDefinition {
            rest,
            start,
            pre_goal,
            goal,
            start_slew_rad: s.start_joints(task.target).slew_rad,
            lift_m,
            descent_m,
            start_surface,
        })
    }
}

fn check_start(
    checker: &ValidityChecker,
    rest: DVec3,
    start: DVec3,
    start_surface: Option<u32>,
) -> Result<(), ProblemError> {
    let reach = &checker.space.reach;
    if !reach.contains(rest) || !reach.segment_inside(rest, start, 1e-4) {
        return Err(ProblemError::InvalidStart(format!(
            "the lift from the tip {rest} to {start} is outside the crane's reach"
        )));
    }
    if let Some(id) = checker.swept_collision(&checker.exact, rest, start, start_surface) {
        return Err(ProblemError::InvalidStart(format!(
            "the load lifted off its start surface hits `{}`",
            checker.name(id)
        )));
    }
    if let Some(id) = checker.collision_at(&checker.envelope, start, None) {
        return Err(ProblemError::InvalidStart(format!(
            "the lifted load with its swing and downward margins touches `{}`, {:.2} m \
             into it",
            checker.name(id),
            checker.depth(&checker.envelope, start, id)
        )));
    }
    if let Some(c) = checker.boom_contact(rest, start) {
        return Err(ProblemError::InvalidStart(format!(
            "on the lift off the start surface, {}",
            boom_words(checker, &c)
        )));
    }
    Ok(())
}

fn check_goal(checker: &ValidityChecker, goal: DVec3) -> Result<(), ProblemError> {
    if !checker.space.reach.contains(goal) {
        return Err(ProblemError::InvalidGoal(format!(
            "the tip {goal} over the target is outside the crane's reach"
        )));
    }
    if let Some(id) = checker.collision_at(&checker.swing, goal, None) {
        return Err(ProblemError::InvalidGoal(format!(
            "the load over the target with its swing margin touches `{}`, {:.2} m into it",
            checker.name(id),
            checker.depth(&checker.swing, goal, id)
        )));
    }
    if let Some(c) = checker.boom_contact_at(goal) {
        return Err(ProblemError::InvalidGoal(format!(
            "with the load over the target, {}",
            boom_words(checker, &c)
        )));
    }
    Ok(())
}

fn check_descent(
    checker: &ValidityChecker,
    pre_goal: DVec3,
    goal: DVec3,
) -> Result<(), ProblemError> {
    if !checker.space.reach.segment_inside(pre_goal, goal, 1e-4) {
        return Err(ProblemError::InvalidGoal(format!(
            "the descent from the tip {pre_goal} to {goal} is outside the crane's reach"
        )));
    }
    if let Some(id) = checker.swept_collision(&checker.guarded, pre_goal, goal, None) {
        return Err(ProblemError::InvalidGoal(format!(
            "the load descending onto the target hits `{}`",
            checker.name(id)
        )));
    }
    if let Some(c) = checker.boom_contact(pre_goal, goal) {
        return Err(ProblemError::InvalidGoal(format!(
            "on the descent onto the target, {}",
            boom_words(checker, &c)
        )));
    }
    Ok(())
}
