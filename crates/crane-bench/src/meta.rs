//! `meta.json`: what a run was, as typed structs written and read by serde
//! ([`RunMeta`] for `bench-planners`, [`TableMeta`] for `paper-table3`).

use std::collections::BTreeMap;
use std::sync::Arc;

use crane_core::Scenario;
use serde::{Deserialize, Serialize};

use crate::bench::Request;
use crate::error::BenchError;
use crate::metrics::Criterion;
use crate::registry::{PlannerConfig, PlannerEntry};
use crate::run::RunConfig;
use crate::shard::Shard;

/// Facts about the machine a run ran on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Machine {
    /// Host name (`/etc/hostname`).
    pub host: String,
    /// CPU model (`/proc/cpuinfo`).
    pub cpu: String,
    /// Cores available to the process.
    pub cores: usize,
    /// Operating system.
    pub os: String,
    /// Architecture.
    pub arch: String,
}

impl Machine {
    /// This machine.
    pub fn here() -> Machine {
        let cpu = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|t| {
                t.lines()
                    .find(|l| l.starts_with("model name"))
                    .and_then(|l| l.split(':').nth(1))
                    .map(|s| s.trim().to_string())
            })
            .unwrap_or_else(|| "unknown".into());
        let host = std::fs::read_to_string("/etc/hostname")
            .map(|s| s.trim().to_string())
            .unwrap_or_else(|_| "unknown".into());
        Machine {
            host,
            cpu,
            cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
            os: std::env::consts::OS.into(),
            arch: std::env::consts::ARCH.into(),
        }
    }
}

/// A planner's resolved configuration on a scenario, or why it could not be built.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ConfigOrError {
    /// What it was built from.
    Config(Box<PlannerConfig>),
    /// Why it could not be built.
    Error {
        /// The message.
        error: String,
    },
}

/// The disturbances a scenario turns on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DisturbancesMeta {
    /// `[wind]`.
    pub wind: crane_core::disturbance::WindSpec,
    /// `[noise]`.
    pub noise: crane_core::disturbance::NoiseSpec,
    /// `[actuators]`.
    pub actuators: crane_core::disturbance::ActuatorSpec,
}

/// One scenario of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScenarioMeta {
    /// Its name.
    pub name: String,
    /// The file it was read from.
    pub file: String,
    /// Episodes run per planner.
    pub episodes: u32,
    /// The run's seed.
    pub seed: u64,
    /// Every planner's resolved configuration, by planner name.
    pub planner_configs: BTreeMap<String, ConfigOrError>,
    /// The fields set on it (`--set`, a sweep's cell), as `FIELD=VALUE`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub overrides: Vec<String>,
    /// The disturbances it turns on, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub disturbances: Option<DisturbancesMeta>,
}

impl ScenarioMeta {
    /// The entries of `runs` with every planner of `planners` built on each.
    pub fn of_runs(
        runs: &[(Arc<Scenario>, RunConfig)],
        planners: &[PlannerEntry],
    ) -> Vec<ScenarioMeta> {
        runs.iter()
            .map(|(s, cfg)| {
                let planner_configs = planners
                    .iter()
                    .map(|e| {
                        let c = match e.build(s) {
                            Ok(pair) => ConfigOrError::Config(Box::new(pair.config)),
                            Err(why) => ConfigOrError::Error {
                                error: why.to_string(),
                            },
                        };
                        (e.name.to_string(), c)
                    })
                    .collect();
                let d = &s.disturbances;
                ScenarioMeta {
                    name: s.name.clone(),
                    file: s.source.display().to_string(),
                    episodes: cfg.episodes,
                    seed: cfg.seed,
                    planner_configs,
                    overrides: s.overrides.iter().map(ToString::to_string).collect(),
                    disturbances: d.is_on().then_some(DisturbancesMeta {
                        wind: d.wind,
                        noise: d.noise,
                        actuators: d.actuators,
                    }),
                }
            })
            .collect()
    }
}

/// The scene family of a run over drawn scenes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FamilyMeta {
    /// The family's name.
    pub name: String,
    /// Its description.
    pub description: String,
    /// The family file.
    pub file: String,
    /// Scenes drawn.
    pub scenes: usize,
}

/// `meta.json` of a `bench-planners` run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunMeta {
    /// `bench-planners`.
    pub tool: String,
    /// The git revision of the working tree, `-dirty` with changes.
    pub git_revision: String,
    /// This crate's and the key dependencies' versions.
    pub versions: BTreeMap<String, String>,
    /// The planners run, in order.
    pub planners: Vec<String>,
    /// The scenarios run, in order.
    pub scenarios: Vec<ScenarioMeta>,
    /// Worker threads.
    pub threads: usize,
    /// Whether wall-clock timings were measured.
    pub timings: bool,
    /// The criterion of `success`, the rates and the medians.
    pub success_criterion: Criterion,
    /// Wall time of the episodes (s; 0 without timings).
    pub wall_time_s: f64,
    /// The machine.
    pub machine: Machine,
    /// What was asked, as `merge` reads it back.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub request: Option<Request>,
    /// The scene family, for a run over drawn scenes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub family: Option<FamilyMeta>,
    /// The shard, for a shard's run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<Shard>,
    /// The shard directories a merged run was joined from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub merged_from: Option<Vec<String>>,
}

/// The lidar batch of Table 3: the policies trained with the paper's lidar on the same
/// tasks with `lidar.sees = "everything"`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LidarBatchMeta {
    /// Its planners.
    pub planners: Vec<String>,
    /// Its scenarios.
    pub scenarios: Vec<ScenarioMeta>,
}

/// The bootstrap behind Table 3's intervals.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BootstrapMeta {
    /// Resamples.
    pub resamples: usize,
    /// Its seed.
    pub seed: u64,
}

/// `meta.json` of `paper-table3`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TableMeta {
    /// `paper-table3`.
    pub tool: String,
    /// The git revision of the working tree, `-dirty` with changes.
    pub git_revision: String,
    /// This crate's and the key dependencies' versions.
    pub versions: BTreeMap<String, String>,
    /// The planners run, in order.
    pub planners: Vec<String>,
    /// Where the PPO models were read from.
    pub models_dir: String,
    /// The bootstrap.
    pub bootstrap: BootstrapMeta,
    /// The scenarios run, in order.
    pub scenarios: Vec<ScenarioMeta>,
    /// The lidar batch.
    pub lidar_sees_everything: LidarBatchMeta,
    /// Worker threads.
    pub threads: usize,
    /// Wall time (s; 0 without timings).
    pub wall_time_s: f64,
    /// The machine.
    pub machine: Machine,
}

/// Versions of this crate and the key dependencies (from the build script).
pub fn versions() -> BTreeMap<String, String> {
    let mut map = BTreeMap::new();
    map.insert("crane-planners".into(), env!("CARGO_PKG_VERSION").into());
    for kv in env!("CRANE_DEP_VERSIONS")
        .split(';')
        .filter(|s| !s.is_empty())
    {
        if let Some((k, v)) = kv.split_once('=') {
            map.insert(k.into(), v.into());
        }
    }
    map
}

/// The bytes of a `meta.json`.
pub fn json_bytes<T: Serialize>(meta: &T) -> Result<Vec<u8>, BenchError> {
    Ok(serde_json::to_vec_pretty(meta)?)
}
