//! Errors of crane-core: every one names the file, the field and the problem.

use std::path::PathBuf;

/// A URDF that cannot describe the crane this toolkit simulates.
#[derive(Debug, thiserror::Error)]
pub enum CraneError {
    /// The URDF file could not be read or parsed.
    #[error("{file}: cannot read URDF: {message}")]
    Read {
        /// The URDF file.
        file: PathBuf,
        /// What urdf-rs reported.
        message: String,
    },
    /// The URDF parsed but does not match the crane's convention.
    #[error("{file}: joint or link `{field}`: {problem}")]
    Invalid {
        /// The URDF file.
        file: PathBuf,
        /// The joint or link at fault.
        field: String,
        /// What is wrong with it.
        problem: String,
    },
}

/// A scenario file that cannot be turned into a valid [`crate::Scenario`].
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The scenario file.
        file: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The TOML is malformed, has an unknown or missing field or a wrong type.
    #[error("{file}:{line}: {message}")]
    Parse {
        /// The scenario file.
        file: PathBuf,
        /// 1-based line of the problem (0 when unknown).
        line: usize,
        /// The parser's message, which names the field.
        message: String,
    },
    /// A field parsed but its value is not acceptable.
    #[error("{file}: field `{field}`: {problem}")]
    Invalid {
        /// The scenario file.
        file: PathBuf,
        /// Dotted path of the field, e.g. `payload.mass_kg`.
        field: String,
        /// What is wrong with it.
        problem: String,
    },
    /// The crane URDF named by the scenario is invalid.
    #[error("{file}: field `crane.urdf`: {source}")]
    Crane {
        /// The scenario file.
        file: PathBuf,
        /// The URDF error.
        source: CraneError,
    },
    /// A scenario name that is neither a shipped scenario nor a path to a file.
    #[error("unknown scenario `{name}` (shipped: {}; or give a path to a .toml file)", shipped.join(", "))]
    Unknown {
        /// The name asked for.
        name: String,
        /// The shipped scenario names.
        shipped: Vec<String>,
    },
}
