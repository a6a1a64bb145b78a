//! The crate's error type: every variant says which file, field or part is at fault.

use std::path::PathBuf;

/// Everything that can go wrong in this crate.
#[derive(Debug, thiserror::Error)]
pub enum PpoError {
    /// A recipe file cannot be read as one, or a field of it is invalid.
    #[error("recipe {}: {problem}", file.display())]
    Recipe {
        /// The recipe file.
        file: PathBuf,
        /// What is wrong, naming the field.
        problem: String,
    },
    /// A configuration value is invalid.
    #[error("config field `{field}`: {problem}")]
    Config {
        /// The field.
        field: String,
        /// What is wrong.
        problem: String,
    },
    /// The simulation of a scene could not be built.
    #[error("environment: {0}")]
    Sim(#[from] crane_sim::SimError),
    /// Observations of a length the policy or layout does not read.
    #[error("environment: {given} observation values for layout `{layout}` of {expected}")]
    ObsLength {
        /// Values given.
        given: usize,
        /// The layout's name.
        layout: String,
        /// Values per observation of the layout.
        expected: usize,
    },
    /// The environments of one run differ in observation or action length.
    #[error("environment: environments differ in shape")]
    EnvShapes,
    /// The environments take no action components.
    #[error("environment: environments have no action components")]
    NoActions,
    /// An environment returned a NaN or infinite value.
    #[error("environment: an environment returned a non-finite {what}")]
    NonFinite {
        /// `observation` or `reward`.
        what: &'static str,
    },
    /// A worker thread panicked.
    #[error("environment: {task} thread failed")]
    ThreadFailed {
        /// What the thread did.
        task: &'static str,
    },
    /// Training produced a non-finite loss.
    #[error("training diverged: loss is not finite (policy {policy_loss}, value {value_loss})")]
    Diverged {
        /// The clipped policy objective.
        policy_loss: f64,
        /// The value loss.
        value_loss: f64,
    },
    /// A checkpoint's contents are inconsistent, or do not fit the run or use asked of it.
    #[error("checkpoint: {problem}")]
    Checkpoint {
        /// What does not fit.
        problem: String,
    },
    /// A part of a checkpoint or run record could not be encoded or decoded.
    #[error("checkpoint: {part}: {message}")]
    Codec {
        /// The part: `header`, `run state`, `weights`, `optimizer state`, `run.toml`.
        part: &'static str,
        /// The codec's message.
        message: String,
    },
    /// A checkpoint file cannot be read as one.
    #[error("checkpoint {}: {problem}", path.display())]
    CheckpointFile {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
    /// A checkpoint was written by another version of the format.
    #[error(
        "checkpoint {}: format version {found}, this build reads versions 1 to {expected}",
        path.display()
    )]
    FormatVersion {
        /// The file.
        path: PathBuf,
        /// The version in the file.
        found: i64,
        /// The newest version this build reads.
        expected: u32,
    },
    /// A checkpoint's policy reads another observation layout.
    #[error(
        "checkpoint {}: the policy reads observation layout {found}, expected {expected}",
        path.display()
    )]
    LayoutMismatch {
        /// The file.
        path: PathBuf,
        /// The layout in the file.
        found: String,
        /// The layout asked for.
        expected: String,
    },
    /// A scenario could not be loaded.
    #[error(transparent)]
    Scenario(#[from] crane_core::ScenarioError),
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
}

/// A reward term whose value the paper's reward (Table 2) refuses.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{term}: {problem}")]
pub struct RewardTermError {
    /// The term, e.g. `p3`.
    pub term: String,
    /// What is wrong with its value.
    pub problem: String,
}

impl PpoError {
    /// A checkpoint that does not fit, saying what.
    pub fn checkpoint(problem: impl Into<String>) -> PpoError {
        PpoError::Checkpoint {
            problem: problem.into(),
        }
    }

    /// A codec failure of `part`.
    pub fn codec(part: &'static str, e: impl std::fmt::Display) -> PpoError {
        PpoError::Codec {
            part,
            message: e.to_string(),
        }
    }
}
