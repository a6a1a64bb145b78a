//! The checkpoint file: one file holding the format version, the observation layout, the
//! resolved configuration, the observation normaliser, the training progress, a
//! description of the training environment, the weights, (for resuming) the optimiser
//! state and, when the run averages its weights, the averaged weights the policy acts with.
//!
//! Layout of a `.ppo` file, all lengths little-endian `u64`:
//! ```text
//! b"CRANE-PPO\n"            magic (10 bytes)
//! len, header               TOML: [`CheckpointMeta`], starting with `format_version`
//! len, weights              burnpack bytes of the actor-critic (burn's `ModuleRecord`)
//! len, optimizer            burnpack bytes of the Adam state (len 0: none)
//! len, averaged             burnpack bytes of the averaged network (len 0: none; version 2)
//! len, run state            TOML: [`crate::resume::RunState`] (len 0: none; version 4)
//! ```
//! Version 1 files, written before weight averaging, end after the optimiser section and
//! are read as files without averaged weights; files before version 4 hold no run state
//! and cannot resume a run.
//! The header is text so that a person can read what a model is (`head -c 2000 m.ppo`).
//! Files are written to a temporary file in the same directory and renamed into place.

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::config::PpoConfig;
use crate::error::PpoError;
use crate::layout::{EnvInfo, LayoutInfo};
use crate::norm::{RewardScaler, RunningNorm};
use crate::recipe::Recipe;
use crate::resume::RunState;

/// The first bytes of every checkpoint file.
pub const MAGIC: &[u8; 10] = b"CRANE-PPO\n";

/// The version of the checkpoint format this crate writes (it reads this one and versions
/// 1 and 2, whose environment table also held the scene files' paths and the curriculum
/// of those versions, and no recipe, and 3, without the run state). Bump it whenever the header, the sections, the network or the observation layouts
/// change meaning.
pub const FORMAT_VERSION: u32 = 4;

/// How far a run got.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Progress {
    /// Environment steps done.
    pub steps_done: u64,
    /// Rollout-and-update iterations done.
    pub iterations: u64,
    /// Episodes finished.
    pub episodes: u64,
    /// Curriculum stage reached (0 without a curriculum).
    #[serde(default)]
    pub stage: u32,
}

/// The header of a checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CheckpointMeta {
    /// [`FORMAT_VERSION`] of the writer.
    pub format_version: u32,
    /// The observation layout the policy was trained on.
    pub layout: LayoutInfo,
    /// Number of action components.
    pub act_dim: usize,
    /// The resolved training configuration.
    pub config: PpoConfig,
    /// The observation normaliser (part of the policy).
    pub obs_norm: RunningNorm,
    /// The reward scaler's state (training only).
    pub reward_scaler: Option<RewardScaler>,
    /// Training progress.
    pub progress: Progress,
    /// The crane environment the policy was trained on (none for other environments).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub env: Option<EnvInfo>,
    /// The resolved recipe of the run (format 3 on; none outside `train-ppo`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recipe: Option<Recipe>,
}

impl CheckpointMeta {
    /// The environment and the recipe.
    pub fn provenance(&self) -> Provenance {
        Provenance {
            env: self.env.clone(),
            recipe: self.recipe.clone(),
        }
    }
}

/// How a policy was trained, as its checkpoint records it (both absent for environments
/// other than the crane's).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Provenance {
    /// The crane environment (scenes, reward, limits, layout, task).
    pub env: Option<EnvInfo>,
    /// The resolved recipe of the run.
    pub recipe: Option<Recipe>,
}

/// A checkpoint in memory.
#[derive(Debug, Clone, PartialEq)]
pub struct Checkpoint {
    /// The header.
    pub meta: CheckpointMeta,
    /// Burnpack bytes of the network.
    pub weights: Vec<u8>,
    /// Burnpack bytes of the optimiser state, if saved.
    pub optimizer: Option<Vec<u8>>,
    /// Burnpack bytes of the averaged network ([`PpoConfig::policy_average`]), if the run
    /// keeps one: the policy acts with these, training resumes from `weights`.
    pub averaged: Option<Vec<u8>>,
    /// What an exact resume needs beyond the networks (training checkpoints only).
    pub run_state: Option<RunState>,
}

fn bad(path: &Path, problem: impl Into<String>) -> PpoError {
    PpoError::CheckpointFile {
        path: path.to_path_buf(),
        problem: problem.into(),
    }
}

fn take<'a>(bytes: &mut &'a [u8], n: usize, what: &str, path: &Path) -> Result<&'a [u8], PpoError> {
    if bytes.len() < n {
        return Err(bad(path, format!("truncated file: {what} is cut off")));
    }
    let (head, rest) = bytes.split_at(n);
    *bytes = rest;
    Ok(head)
}

fn take_section<'a>(bytes: &mut &'a [u8], what: &str, path: &Path) -> Result<&'a [u8], PpoError> {
    let len = take(bytes, 8, what, path)?;
    let mut b = [0u8; 8];
    b.copy_from_slice(len);
    let n = usize::try_from(u64::from_le_bytes(b))
        .map_err(|_| bad(path, format!("{what}: length does not fit in memory")))?;
    take(bytes, n, what, path)
}

impl Checkpoint {
    /// The file's bytes.
    pub fn to_bytes(&self) -> Result<Vec<u8>, PpoError> {
        let header = toml::to_string(&self.meta).map_err(|e| PpoError::codec("header", e))?;
        let opt: &[u8] = self.optimizer.as_deref().unwrap_or(&[]);
        let avg: &[u8] = self.averaged.as_deref().unwrap_or(&[]);
        let run = match &self.run_state {
            Some(r) => toml::to_string(r).map_err(|e| PpoError::codec("run state", e))?,
            None => String::new(),
        };
        let mut out = Vec::with_capacity(
            MAGIC.len() + 32 + header.len() + self.weights.len() + opt.len() + avg.len(),
        );
        out.extend_from_slice(MAGIC);
        let sections: &[&[u8]] = match self.meta.format_version {
            1 => &[header.as_bytes(), &self.weights, opt],
            2 | 3 => &[header.as_bytes(), &self.weights, opt, avg],
            _ => &[header.as_bytes(), &self.weights, opt, avg, run.as_bytes()],
        };
        for section in sections {
            out.extend_from_slice(&(section.len() as u64).to_le_bytes());
            out.extend_from_slice(section);
        }
        Ok(out)
    }

    /// Parses a checkpoint file's bytes; `path` is for the messages.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Checkpoint, PpoError> {
        let mut rest = bytes;
        let magic = take(&mut rest, MAGIC.len(), "magic", path)
            .map_err(|_| bad(path, "not a crane-ppo checkpoint (file too short)"))?;
        if magic != MAGIC {
            return Err(bad(path, "not a crane-ppo checkpoint (wrong magic bytes)"));
        }
        let header = take_section(&mut rest, "header", path)?;
        let header = std::str::from_utf8(header).map_err(|_| bad(path, "header is not UTF-8"))?;
        let table: toml::Table = header
            .parse()
            .map_err(|e| bad(path, format!("header is not TOML: {e}")))?;
        let version = table
            .get("format_version")
            .and_then(toml::Value::as_integer);
        match version {
            Some(v) if (1..=i64::from(FORMAT_VERSION)).contains(&v) => {}
            Some(v) => {
                return Err(PpoError::FormatVersion {
                    path: path.to_path_buf(),
                    found: v,
                    expected: FORMAT_VERSION,
                });
            }
            None => return Err(bad(path, "header has no integer `format_version`")),
        }
        let meta: CheckpointMeta = table
            .try_into()
            .map_err(|e| bad(path, format!("header: {e}")))?;
        if meta.layout.len != meta.obs_norm.dim() {
            return Err(bad(
                path,
                format!(
                    "layout `{}` has {} components but the normaliser has {}",
                    meta.layout.name,
                    meta.layout.len,
                    meta.obs_norm.dim()
                ),
            ));
        }
        if !meta.obs_norm.is_sane() {
            return Err(bad(
                path,
                "observation normaliser holds non-finite statistics",
            ));
        }
        let weights = take_section(&mut rest, "weights", path)?.to_vec();
        let opt = take_section(&mut rest, "optimizer", path)?;
        let avg = if version == Some(1) {
            &[][..]
        } else {
            take_section(&mut rest, "averaged weights", path)?
        };
        let run = if version.is_some_and(|v| v >= 4) {
            take_section(&mut rest, "run state", path)?
        } else {
            &[][..]
        };
        let run_state = if run.is_empty() {
            None
        } else {
            let text = std::str::from_utf8(run).map_err(|_| bad(path, "run state is not UTF-8"))?;
            Some(toml::from_str(text).map_err(|e| bad(path, format!("run state: {e}")))?)
        };
        if !rest.is_empty() {
            return Err(bad(
                path,
                format!("{} unexpected bytes after the last section", rest.len()),
            ));
        }
        Ok(Checkpoint {
            meta,
            weights,
            optimizer: (!opt.is_empty()).then(|| opt.to_vec()),
            averaged: (!avg.is_empty()).then(|| avg.to_vec()),
            run_state,
        })
    }

    /// Writes the checkpoint to `path` atomically (temporary file, then rename).
    pub fn save(&self, path: &Path) -> Result<(), PpoError> {
        let bytes = self.to_bytes()?;
        write_atomic(path, &bytes)
    }

    /// Reads a checkpoint file.
    pub fn load(path: &Path) -> Result<Checkpoint, PpoError> {
        let bytes = std::fs::read(path).map_err(|e| PpoError::Io {
            path: path.to_path_buf(),
            source: e,
        })?;
        Checkpoint::from_bytes(&bytes, path)
    }

    /// Checks that the checkpoint's policy reads observations of `layout`.
    pub fn expect_layout(&self, layout: &LayoutInfo, path: &Path) -> Result<(), PpoError> {
        if &self.meta.layout != layout {
            return Err(PpoError::LayoutMismatch {
                path: path.to_path_buf(),
                found: format!(
                    "{} ({} values)",
                    self.meta.layout.name, self.meta.layout.len
                ),
                expected: format!("{} ({} values)", layout.name, layout.len),
            });
        }
        Ok(())
    }
}

/// Writes `bytes` to `path` through a temporary file in the same directory and a rename,
/// so that a reader never sees a half-written file and an old file survives a failure.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), PpoError> {
    let io = |e| PpoError::Io {
        path: path.to_path_buf(),
        source: e,
    };
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .map_or_else(|| PathBuf::from("."), Path::to_path_buf);
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(io)
}

/// The step count in a checkpoint file's name (`step_<N>.ppo`).
fn checkpoint_step(path: &Path) -> Option<u64> {
    path.file_name()?
        .to_str()?
        .strip_prefix("step_")?
        .strip_suffix(".ppo")?
        .parse()
        .ok()
}

/// The checkpoints `step_<N>.ppo` in `dir` with `N <= max_steps`, in step order.
pub fn checkpoints_in(dir: &Path, max_steps: u64) -> Result<Vec<PathBuf>, PpoError> {
    let mut found: Vec<(u64, PathBuf)> = std::fs::read_dir(dir)
        .map_err(|source| PpoError::Io {
            path: dir.to_path_buf(),
            source,
        })?
        .flatten()
        .map(|e| e.path())
        .filter_map(|p| {
            checkpoint_step(&p)
                .filter(|&k| k <= max_steps)
                .map(|k| (k, p))
        })
        .collect();
    found.sort();
    Ok(found.into_iter().map(|(_, p)| p).collect())
}

/// A checkpoint found to resume from.
#[derive(Debug)]
pub struct Found {
    /// Its file.
    pub path: PathBuf,
    /// The checkpoint.
    pub checkpoint: Checkpoint,
    /// Newer checkpoints refused on the way, newest first: (file, why).
    pub refused: Vec<(PathBuf, String)>,
}

/// The newest checkpoint of the run directory `run_dir` (in its `checkpoints/`) that
/// loads, is of this version's format and holds a run state, and every newer one refused
/// on the way, newest first, with why.
pub fn last_checkpoint(run_dir: &Path) -> Result<Found, PpoError> {
    let dir = run_dir.join("checkpoints");
    let mut refused = Vec::new();
    for path in checkpoints_in(&dir, u64::MAX)?.into_iter().rev() {
        match Checkpoint::load(&path) {
            Ok(c) if c.meta.format_version != FORMAT_VERSION => refused.push((
                path,
                format!(
                    "format version {}, this version writes {FORMAT_VERSION}",
                    c.meta.format_version
                ),
            )),
            Ok(c) if c.run_state.is_none() => {
                refused.push((path, "holds no run state".to_string()));
            }
            Ok(checkpoint) => {
                return Ok(Found {
                    path,
                    checkpoint,
                    refused,
                });
            }
            Err(e) => refused.push((path, e.to_string())),
        }
    }
    Err(PpoError::Config {
        field: "resume".into(),
        problem: format!(
            "no complete checkpoint of this version in {}{}",
            dir.display(),
            refused
                .iter()
                .map(|(p, why)| format!("; {}: {why}", p.display()))
                .collect::<String>()
        ),
    })
}
