//! The harness's errors: a planner that cannot be built or cannot run here, a choice
//! of planners or scenarios that cannot be served, and a run whose files cannot be
//! made or written. Each names what is wrong.

use std::path::PathBuf;

fn paths(files: &[PathBuf]) -> String {
    files
        .iter()
        .map(|p| p.display().to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

/// Why a registered planner cannot run on this machine (see
/// [`crate::PlannerEntry::available`]).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Unavailable {
    /// A PPO model's policy files are missing.
    #[error(
        "no model file {} (train it with the commands in results/models/README.md, or set \
         CRANE_MODELS)",
        paths(files)
    )]
    MissingModel {
        /// The missing policy files.
        files: Vec<PathBuf>,
    },
}

/// Why a registry constructor could not build its planner for a scenario (see
/// [`crate::registry::Constructor`]).
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    /// The MPC's, the tracker's or their reference's configuration was refused.
    #[error(transparent)]
    Mpc(#[from] crane_mpc::ConfigError),
    /// The RRT* configuration was refused.
    #[error(transparent)]
    Rrt(#[from] crane_rrt::ConfigError),
    /// The PPO checkpoint could not be loaded.
    #[error(transparent)]
    Ppo(#[from] crane_ppo::PpoError),
    /// The policy was trained on another task than the protocol runs on the scenario.
    #[error(
        "{} is a policy trained on {trained} scenes; the {protocol} protocol runs a policy trained on {expected} scenes on `{scenario}`",
        path.display()
    )]
    WrongTask {
        /// The checkpoint.
        path: PathBuf,
        /// The task kind it was trained on (`mixed` for both).
        trained: String,
        /// The protocol.
        protocol: String,
        /// The task kind the protocol's policy for the scenario is trained on.
        expected: String,
        /// The scenario it was asked to run.
        scenario: String,
    },
    /// The policy reads another observation layout than its model's recipes train.
    #[error(
        "{} reads the `{layout}` observation layout; model `{model}` is trained with `{expected}`",
        path.display()
    )]
    WrongLayout {
        /// The checkpoint.
        path: PathBuf,
        /// The layout it reads.
        layout: String,
        /// The model it was registered as.
        model: String,
        /// The model's layout.
        expected: String,
    },
    /// The policy was trained with another `[lidar] sees` than the scenario's: its
    /// warning bit and ranges would mean something else.
    #[error(
        "{} was trained with a lidar that sees {trained}; scenario `{scenario}`'s lidar sees {sees} (run it with --set lidar.sees={trained})",
        path.display()
    )]
    WrongLidar {
        /// The checkpoint.
        path: PathBuf,
        /// What its training lidar saw.
        trained: String,
        /// The scenario it was asked to run.
        scenario: String,
        /// What the scenario's lidar sees.
        sees: String,
    },
    /// The policy reads another number of observation values than the scenario gives.
    #[error(
        "{} reads {reads} values of layout `{layout}`; scenario `{scenario}` gives {gives}",
        path.display()
    )]
    WrongInputs {
        /// The checkpoint.
        path: PathBuf,
        /// The number of values the policy reads.
        reads: usize,
        /// The policy's observation layout.
        layout: String,
        /// The scenario it was asked to run.
        scenario: String,
        /// The number of values that layout has in this scenario.
        gives: usize,
    },
}

/// Why a benchmark or Table 3 could not be run or written.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// A scenario could not be resolved or loaded.
    #[error(transparent)]
    Scenario(#[from] crane_core::ScenarioError),
    /// A command-line request that cannot be run (a bad sweep, shard or setting).
    #[error("{what}: {problem}")]
    Request {
        /// The argument at fault.
        what: String,
        /// What is wrong with it.
        problem: String,
    },
    /// Traces that cannot be read into a replay page.
    #[error("{}: {problem}", path.display())]
    Replay {
        /// The file or directory at fault.
        path: PathBuf,
        /// What is wrong with it.
        problem: String,
    },
    /// Shard directories that cannot be merged into one run.
    #[error("cannot merge: {problem}")]
    Merge {
        /// Why.
        problem: String,
    },
    /// A planner name that the registry does not hold.
    #[error("unknown planner `{name}` (registered: {})", registered.join(", "))]
    UnknownPlanner {
        /// The name asked for.
        name: String,
        /// The registered names.
        registered: Vec<String>,
    },
    /// A planner that is registered but cannot run here.
    #[error("planner `{name}` cannot run: {why}")]
    Unavailable {
        /// The planner.
        name: String,
        /// Why it cannot run.
        why: Unavailable,
    },
    /// A planner could not be built for a scenario (checked before any episode).
    #[error("planner `{planner}` on scenario `{scenario}`: {source}")]
    Build {
        /// The planner.
        planner: String,
        /// The scenario.
        scenario: String,
        /// Why.
        source: Box<BuildError>,
    },
    /// The selection holds no planner.
    #[error("no planner to run")]
    NoPlanner,
    /// The progress bar's template was refused.
    #[error("progress bar: {0}")]
    Progress(#[from] indicatif::style::TemplateError),
    /// A CSV file could not be encoded.
    #[error("{file}: {source}")]
    Csv {
        /// The file's name.
        file: &'static str,
        /// The encoder's error.
        source: std::io::Error,
    },
    /// `meta.json` could not be encoded.
    #[error("meta.json: {0}")]
    Meta(#[from] serde_json::Error),
    /// A figure could not be drawn or encoded.
    #[error("figure {figure}: {source}")]
    Plot {
        /// The figure's file stem.
        figure: String,
        /// What plotters or the PNG encoder reported.
        source: crate::plots::PlotError,
    },
    /// A learning curve could not be read.
    #[error("{}: {source}", path.display())]
    ReadCurve {
        /// The `learning_curve.csv` file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A learning curve could not be parsed.
    #[error(transparent)]
    Curve(#[from] crane_ppo::PpoError),
    /// The output files could not be written (none is left half-written).
    #[error("writing {}: {source}", dir.display())]
    Write {
        /// The output directory.
        dir: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}
