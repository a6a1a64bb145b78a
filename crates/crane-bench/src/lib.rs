//! The harness behind `bench-planners` and `paper-table3`: a registry of planners,
//! paired parallel runs of every planner on the same seeded targets, per-episode
//! metrics, tidy CSV, `meta.json`, plots and progress bars. The commands (in the root
//! package) parse their arguments into a [`BenchPlan`] or a [`paper::TablePlan`] and
//! call [`run_benchmark`] or [`paper::write_table3`]; every failure is a
//! [`BenchError`].
//!
//! # Output
//! `episodes.csv` (one row per scenario x planner x episode), `summary.csv` (one row per
//! scenario x planner), `meta.json` (revision, versions, seeds, each planner's resolved
//! configuration as a [`registry::PlannerConfig`] object, machine) and plots as PNG and
//! SVG, all written atomically (temporary file, then rename) so a failed run never
//! leaves a half-written file over a good one.
//!
//! # Determinism
//! Every planner sees the targets `Task::sample(scenario, Task::episode_seed(seed, e))`
//! for episode `e`; every planner is reset before each episode and seeded from the
//! task, so results do not depend on the thread that ran them. Wall-clock timings
//! (`plan_ms`, `act_us_*`) are the only values that vary from run to run;
//! [`BenchPlan::timings`] `false` (`bench-planners --no-timings`) writes them as 0 for
//! byte-identical files.
//!
//! # Fonts
//! Plot text is rendered with plotters' `ab_glyph` backend from DejaVu Sans embedded in
//! the binary (crate `dejavu`), registered at start-up, so text renders on a machine
//! with no system fonts.

pub mod bench;
pub mod error;
pub mod mesh;
pub mod meta;
pub mod metrics;
pub mod output;
pub mod paper;
pub mod plots;
pub mod plots3d;
pub mod registry;
pub mod replay;
pub mod run;
pub mod shard;
pub mod stats;
pub mod sweep;
pub mod table;
pub mod trace;

pub use bench::{BenchPlan, BenchReport, run_benchmark};
pub use error::{BenchError, BuildError, Unavailable};
pub use metrics::{Criterion, EpisodeRecord, RecordOutcome, Summary};
pub use registry::{EntryKind, PlannerConfig, PlannerEntry, PpoModel, Registry};
pub use run::{RunConfig, run_scenario};
