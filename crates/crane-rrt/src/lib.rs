//! RRT* lift path planner for the loader crane, in boom-tip space, with parry3d
//! collision checks of the hanging load against the very shapes the simulation uses.
//!
//! The parts follow OMPL's roles:
//! - state space ([`space`]): boom-tip positions within the crane's reach, the set its
//!   inverse kinematics accepts; edges are checked against the reach with a provable
//!   distance bound, not by sampling;
//! - validity ([`validity`]): the rope, hook and payload below the tip, inflated to the
//!   envelope of their swing, extended downwards by a vertical clearance margin
//!   ([`load`]) and dilated by a safety distance, must touch no scene item
//!   ([`scene`]: a parry BVH over obstacles, environment meshes and truck, plus the
//!   ground half-space); edges by parry's exact linear shape cast, since the load only
//!   translates with the tip;
//! - problem definition ([`problem`]): the resting start, a vertical lift off the start
//!   surface (the only place that surface may be touched) up to where the envelope is
//!   clear, the pre-goal over the goal where it is clear again, and a final vertical
//!   descent to the goal over the target (checked with the exact load); invalid starts
//!   and goals are reported without searching;
//! - planner ([`planner`]): k-nearest RRT* with goal bias, steering range, informed
//!   sampling after the first solution, a [`planner::Termination`] on iterations and wall
//!   time, a seed; then shortcutting ([`shortcut`]);
//! - result ([`result`]): an outcome enum, the waypoints, length, clearance and
//!   statistics (iterations, checks, time to first solution, cost over time).
//!
//! ```no_run
//! use std::sync::Arc;
//! use crane_core::{Budget, Scenario, Task};
//! use crane_rrt::{RrtOutcome, RrtStar};
//!
//! let scenario = Arc::new(Scenario::by_name("loading_fence")?);
//! let mut planner = RrtStar::from_scenario(&scenario)?;
//! let task = Task::sample(Arc::clone(&scenario), 7);
//! let solution = planner.solve(&task, &Budget::default())?;
//! assert_eq!(solution.outcome, RrtOutcome::Exact);
//! let plan = solution.to_plan()?; // boom-tip waypoints for a tracker
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod boom;
pub mod config;
pub mod load;
pub mod nn;
pub mod planner;
pub mod problem;
pub mod result;
pub mod scene;
pub mod shortcut;
pub mod space;
pub mod tree;
pub mod validity;

pub use boom::{BoomContact, BoomItem, BoomModel};
pub use config::{ConfigError, RrtConfig, SearchSpace};
pub use load::{LoadModel, LoadPart};
pub use planner::{RrtError, RrtStar, Termination};
pub use problem::{ProblemDefinition, ProblemError};
pub use result::{CostSample, RrtOutcome, RrtSolution, RrtStats};
pub use validity::{Coordinates, Margins, SetupError, SpaceInformation, ValidityChecker};
