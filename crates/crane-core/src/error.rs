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
    /// A field change (`FIELD=VALUE`, a sweep's or a recipe's) cannot be applied to the
    /// file's table: the path leads nowhere in it.
    #[error("{file}: field `{field}`: {source}")]
    Override {
        /// The scenario file.
        file: PathBuf,
        /// Dotted path of the field that was to be set.
        field: String,
        /// Why it cannot be set.
        source: OverrideError,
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

/// A field change (`rope.length_m=2.5`, see [`crate::overrides`]) that cannot be read, or
/// cannot be applied to a scenario file's table. A value the scenario's validator refuses
/// is not one of these: it is a [`ScenarioError::Invalid`] of the changed file.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum OverrideError {
    /// The text is not `FIELD=VALUE`.
    #[error("`{spec}`: expected FIELD=VALUE")]
    Malformed {
        /// The text as given.
        spec: String,
    },
    /// The field path is empty or has an empty key (`rope..length_m`).
    #[error("`{path}`: a field path is keys joined by dots")]
    BadPath {
        /// The path as given.
        path: String,
    },
    /// The path's first key is neither in the file nor a section with defaults.
    #[error("the scenario has no `{key}`")]
    NoSection {
        /// The first key of the path.
        key: String,
    },
    /// A table has no such key, or an array no such index or `name`d element.
    #[error("`{parent}` has no `{key}`")]
    NoField {
        /// Dotted path of the table or array that was searched.
        parent: String,
        /// The key, index or name not found in it.
        key: String,
    },
    /// The path goes on past a value that is neither a table nor an array
    /// (`rope.length_m.x`).
    #[error("`{parent}` has no `{key}`")]
    NotATable {
        /// Dotted path of the plain value.
        parent: String,
        /// The key the path asks of it.
        key: String,
    },
}
