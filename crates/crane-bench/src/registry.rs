//! The planner registry: one line per planner, a name, a description and a constructor
//! of (optional path planner, controller) from the scenario (which carries the
//! `[planners.<name>]` tables), with the resolved configuration it built them from.

use std::path::PathBuf;

use crane_core::{Budget, Controller, LidarSees, PathPlanner, Scenario, TaskKind};
use serde::{Deserialize, Serialize};

use crate::error::{BenchError, BuildError, Unavailable};

/// The resolved configuration of a path planner, as `meta.json` records it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum PathPlannerConfig {
    /// RRT* ([`crane_rrt::RrtStar`]) with its settings resolved for the scenario and
    /// the harness's budget.
    RrtStar {
        /// The planner's settings ([`crane_rrt::RrtConfig::resolved`]).
        rrt: crane_rrt::RrtConfig,
        /// The search budget ([`RRT_BUDGET`]).
        budget: Budget,
    },
}

/// The resolved configuration of a controller, as `meta.json` records it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ControllerConfig {
    /// The swing-suppression MPC. Its reference is written beside it (the scenario's
    /// `[planners.reference]` table), not inside it (see [`Self::from_mpc`],
    /// [`Self::mpc`]).
    Mpc {
        /// `[planners.mpc]` resolved.
        mpc: crane_mpc::MpcConfig,
        /// `[planners.reference]` resolved.
        reference: crane_mpc::ReferenceConfig,
    },
    /// The proportional tip tracker. Its reference is written beside it (see
    /// [`Self::from_track`], [`Self::track`]).
    Track {
        /// `[planners.track]` resolved.
        track: crane_mpc::TrackConfig,
        /// `[planners.reference]` resolved.
        reference: crane_mpc::ReferenceConfig,
    },
    /// A trained PPO policy.
    Ppo {
        /// The checkpoint file.
        model: PathBuf,
        /// The observation layout the policy reads.
        layout: String,
        /// The protocol that chose this policy for the scenario.
        protocol: Protocol,
        /// The policy's training seed.
        train_seed: u64,
        /// The scenarios the policy was trained on, as its checkpoint records them.
        trained_on: String,
    },
    /// A controller registered outside this crate (a test's, say): its settings as
    /// any JSON value.
    Custom {
        /// What the controller is.
        name: String,
        /// Its settings.
        settings: serde_json::Value,
    },
}

impl ControllerConfig {
    /// The record of `cfg`: its reference moves out into `reference` (the `mpc` part
    /// keeps the default one, which is what it reads back with).
    pub fn from_mpc(cfg: &crane_mpc::MpcConfig) -> ControllerConfig {
        ControllerConfig::Mpc {
            mpc: crane_mpc::MpcConfig {
                reference: crane_mpc::ReferenceConfig::default(),
                ..cfg.clone()
            },
            reference: cfg.reference.clone(),
        }
    }

    /// The record of `cfg`: its reference moves out into `reference`.
    pub fn from_track(cfg: &crane_mpc::TrackConfig) -> ControllerConfig {
        ControllerConfig::Track {
            track: crane_mpc::TrackConfig {
                reference: crane_mpc::ReferenceConfig::default(),
                ..cfg.clone()
            },
            reference: cfg.reference.clone(),
        }
    }

    /// The MPC's configuration with its reference put back in, for [`Self::Mpc`].
    pub fn mpc(&self) -> Option<crane_mpc::MpcConfig> {
        match self {
            ControllerConfig::Mpc { mpc, reference } => Some(crane_mpc::MpcConfig {
                reference: reference.clone(),
                ..mpc.clone()
            }),
            _ => None,
        }
    }

    /// The tracker's configuration with its reference put back in, for
    /// [`Self::Track`].
    pub fn track(&self) -> Option<crane_mpc::TrackConfig> {
        match self {
            ControllerConfig::Track { track, reference } => Some(crane_mpc::TrackConfig {
                reference: reference.clone(),
                ..track.clone()
            }),
            _ => None,
        }
    }
}

/// The resolved configuration of a registry entry for one scenario: what `meta.json`
/// holds under `planner_configs.<name>`, and what a reader loads back with serde.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannerConfig {
    /// The path planner's, for entries that plan a path first.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub path_planner: Option<PathPlannerConfig>,
    /// The controller's.
    pub controller: ControllerConfig,
}

/// What a registry constructor builds for one scenario.
pub struct PlannerPair {
    /// The offline path planner, if the entry plans a path first.
    pub planner: Option<Box<dyn PathPlanner>>,
    /// The budget for the path planner.
    pub budget: Budget,
    /// The feedback controller run every control step.
    pub controller: Box<dyn Controller>,
    /// The resolved configuration, for `meta.json`.
    pub config: PlannerConfig,
}

/// A constructor: builds the planner for a scenario, or says why it cannot.
pub type Constructor = fn(&Scenario) -> Result<PlannerPair, BuildError>;

/// What a registry entry is, and so how it is built.
#[derive(Clone, Copy)]
pub enum EntryKind {
    /// A classical planner (or any other built by a function of the scenario).
    Classical {
        /// The constructor.
        build: Constructor,
        /// Whether it can run here; `Err` says why not.
        available: fn() -> Result<(), Unavailable>,
    },
    /// One training seed of a PPO model of [`PPO_MODELS`].
    Ppo {
        /// The model.
        model: &'static PpoModel,
        /// The policy's training seed.
        seed: u64,
    },
}

/// One registered planner.
#[derive(Clone, Copy)]
pub struct PlannerEntry {
    /// Name used on the command line and in the CSV.
    pub name: &'static str,
    /// One-line description for `--list`.
    pub description: &'static str,
    /// What it is.
    pub kind: EntryKind,
}

impl PlannerEntry {
    /// A classical entry that can always run.
    pub fn classical(
        name: &'static str,
        description: &'static str,
        build: Constructor,
    ) -> PlannerEntry {
        PlannerEntry {
            name,
            description,
            kind: EntryKind::Classical {
                build,
                available: always,
            },
        }
    }

    /// Builds the planner for scenario `s`, or says why it cannot.
    pub fn build(&self, s: &Scenario) -> Result<PlannerPair, BuildError> {
        match self.kind {
            EntryKind::Classical { build, .. } => build(s),
            EntryKind::Ppo { model, seed } => ppo(model, seed, s),
        }
    }

    /// Whether it can run here (e.g. its model files exist); `Err` says why not.
    pub fn available(&self) -> Result<(), Unavailable> {
        match self.kind {
            EntryKind::Classical { available, .. } => available(),
            EntryKind::Ppo { model, seed } => ppo_available(model, seed),
        }
    }

    /// The PPO model and training seed, for a PPO entry.
    pub fn ppo(&self) -> Option<(&'static PpoModel, u64)> {
        match self.kind {
            EntryKind::Ppo { model, seed } => Some((model, seed)),
            EntryKind::Classical { .. } => None,
        }
    }

    /// The name of the group it belongs to: its model's entry name for a PPO entry
    /// (`ppo-model1` for `ppo-model1-s3`), its own name otherwise.
    pub fn group(&self) -> &'static str {
        self.ppo().map_or(self.name, |(m, _)| m.entry)
    }

    /// The lidar setting its policy needs, for PPO entries; none for the others, which
    /// run on any.
    pub fn lidar(&self) -> Option<LidarSees> {
        self.ppo().map(|(m, _)| m.lidar)
    }
}

impl std::fmt::Debug for PlannerEntry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PlannerEntry")
            .field("name", &self.name)
            .finish()
    }
}

fn always() -> Result<(), Unavailable> {
    Ok(())
}

/// The RRT* budget in the harness: the iteration limit binds (so results do not depend
/// on the machine's speed); the time limit is only a safety net.
pub const RRT_BUDGET: Budget = Budget {
    max_time: std::time::Duration::from_secs(10),
    max_iterations: 4000,
};

fn mpc(s: &Scenario) -> Result<(Box<dyn Controller>, ControllerConfig), BuildError> {
    let cfg = crane_mpc::MpcConfig::from_scenario(s)?;
    let record = ControllerConfig::from_mpc(&cfg);
    let c = crane_mpc::direct_mpc(cfg)?;
    Ok((Box::new(c), record))
}

fn track(s: &Scenario) -> Result<(Box<dyn Controller>, ControllerConfig), BuildError> {
    tracker_with(crane_mpc::TrackConfig::from_scenario(s)?)
}

fn tracker_with(
    cfg: crane_mpc::TrackConfig,
) -> Result<(Box<dyn Controller>, ControllerConfig), BuildError> {
    let record = ControllerConfig::from_track(&cfg);
    let c = crane_mpc::tracker(cfg)?;
    Ok((Box::new(c), record))
}

/// The plain tracker through a ZVD input shaper (the scenario's `[planners.track]`
/// otherwise).
fn track_zvd(s: &Scenario) -> Result<(Box<dyn Controller>, ControllerConfig), BuildError> {
    tracker_with(crane_mpc::TrackConfig {
        shaper: crane_mpc::ShaperKind::Zvd,
        ..crane_mpc::TrackConfig::from_scenario(s)?
    })
}

/// RRT* as `[planners.rrt]` configures it; where that table leaves the swing margin
/// unset and the controller bounds the swing (`swing_bound_deg`, the MPC's cone), the
/// margin is the rope's sideways reach at that angle, so that the envelope is the one the
/// controller keeps to rather than the episode's swing limit.
fn rrt(
    s: &Scenario,
    swing_bound_deg: Option<f64>,
    joint_space: bool,
) -> Result<(Box<dyn PathPlanner>, PathPlannerConfig), BuildError> {
    let mut cfg = crane_rrt::RrtConfig::from_scenario(s)?;
    if joint_space {
        cfg.space = crane_rrt::SearchSpace::Joint;
    }
    if cfg.swing_margin_m.is_none() {
        cfg.swing_margin_m = swing_bound_deg.map(|deg| s.rope.length_m * deg.to_radians().sin());
    }
    let cfg = cfg.resolved(s)?;
    let record = PathPlannerConfig::RrtStar {
        rrt: cfg.clone(),
        budget: RRT_BUDGET,
    };
    let p = crane_rrt::RrtStar::new(cfg)?;
    Ok((Box::new(p), record))
}

/// Where the trained PPO models live: `$CRANE_MODELS` if set, else the workspace's
/// `results/models` (see [`policy_file`]).
pub fn models_dir() -> PathBuf {
    match std::env::var_os("CRANE_MODELS") {
        Some(d) => d.into(),
        None => std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../results/models"),
    }
}

/// How a PPO model's policies are trained and which one runs a scenario.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Protocol {
    /// The paper's: one policy trained on the loading scenes only, run on every task
    /// (the unloading tasks test generalisation).
    Paper,
    /// One policy per task, each trained on that task's scenes.
    PerTask,
}

impl Protocol {
    /// The name in tables and file names.
    pub fn name(self) -> &'static str {
        match self {
            Protocol::Paper => "paper",
            Protocol::PerTask => "per-task",
        }
    }

    /// The task whose scenes trained the policy that runs a `task` scenario.
    pub fn trained_on(self, task: TaskKind) -> TaskKind {
        match self {
            Protocol::Paper => TaskKind::Loading,
            Protocol::PerTask => task,
        }
    }
}

/// The training seeds of every PPO model, fixed before training; the harness entries
/// `ppo-<model>-s<k>` run seed `k`, and a model's entry name stands for all of them.
pub const TRAIN_SEEDS: [u64; 5] = [0, 1, 2, 3, 4];

/// A trained PPO model: what the registry, Table 3, the plots and the replay know of
/// it, so that nothing is read back out of an entry's name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PpoModel {
    /// The harness's name for the model, standing for all its seeds (`ppo-model1`).
    pub entry: &'static str,
    /// The model's name in recipes and model folders (`model1`): the recipe of the
    /// policy that runs a task is `recipes/<name>_<training task>.toml`.
    pub name: &'static str,
    /// Which policy runs which task.
    pub protocol: Protocol,
    /// The observation layout its recipes train.
    pub layout: crane_ppo::ObsLayout,
    /// What the hook lidar of its training scenes sees; it runs only where the lidar
    /// sees the same.
    pub lidar: LidarSees,
    /// Its training seeds.
    pub seeds: &'static [u64],
    /// One-line description for `--list`.
    pub description: &'static str,
}

impl PpoModel {
    /// The recipe (and model folder) whose policy runs `task` scenarios: `model1_loading`.
    pub fn recipe(&self, task: TaskKind) -> String {
        recipe_name(self.name, self.protocol, task)
    }

    /// The harness entry name of training seed `seed` (`ppo-model1-s3`).
    pub fn entry_name(&'static self, seed: u64) -> &'static str {
        ppo_entries()
            .iter()
            .find(|e| e.ppo() == Some((self, seed)))
            .map_or("", |e| e.name)
    }
}

/// Every PPO model the harness runs, in display order.
pub static PPO_MODELS: [PpoModel; 6] = [
    PpoModel {
        entry: "ppo-model1",
        name: "model1",
        protocol: Protocol::Paper,
        layout: crane_ppo::ObsLayout::Paper,
        lidar: LidarSees::Obstacles,
        seeds: &TRAIN_SEEDS,
        description: "PPO #1 (paper states), trained on the loading scenes with the desk and scanners (the paper's protocol)",
    },
    PpoModel {
        entry: "ppo-model2",
        name: "model2",
        protocol: Protocol::Paper,
        layout: crane_ppo::ObsLayout::Paper,
        lidar: LidarSees::Obstacles,
        seeds: &TRAIN_SEEDS,
        description: "PPO #2 (paper states), trained on the obstacle-free loading scene (the paper's protocol)",
    },
    PpoModel {
        entry: "ppo-model2lidar",
        name: "model2lidar",
        protocol: Protocol::Paper,
        layout: crane_ppo::ObsLayout::Paper,
        lidar: LidarSees::Everything,
        seeds: &TRAIN_SEEDS,
        description: "PPO #2 trained with the paper's lidar (rays hit everything, truck and crane included); runs where `lidar.sees = everything`",
    },
    PpoModel {
        entry: "ppo-extended",
        name: "extended",
        protocol: Protocol::Paper,
        layout: crane_ppo::ObsLayout::Extended,
        lidar: LidarSees::Obstacles,
        seeds: &TRAIN_SEEDS,
        description: "PPO, extended states (swing components, lidar ranges), trained on the loading scenes (the paper's protocol)",
    },
    PpoModel {
        entry: "ppo-model1-pertask",
        name: "model1",
        protocol: Protocol::PerTask,
        layout: crane_ppo::ObsLayout::Paper,
        lidar: LidarSees::Obstacles,
        seeds: &TRAIN_SEEDS,
        description: "PPO #1 (paper states), one policy per task, each trained on its task's scenes with obstacles",
    },
    PpoModel {
        entry: "ppo-model2-pertask",
        name: "model2",
        protocol: Protocol::PerTask,
        layout: crane_ppo::ObsLayout::Paper,
        lidar: LidarSees::Obstacles,
        seeds: &TRAIN_SEEDS,
        description: "PPO #2 (paper states), one policy per task, each trained on its task's obstacle-free scene",
    },
];

/// The model called `entry` (`ppo-model1`).
pub fn ppo_model(entry: &str) -> Option<&'static PpoModel> {
    PPO_MODELS.iter().find(|m| m.entry == entry)
}

/// One entry per model of [`PPO_MODELS`] and training seed, in order (their names made
/// once).
pub fn ppo_entries() -> &'static [PlannerEntry] {
    static ENTRIES: std::sync::LazyLock<Vec<PlannerEntry>> = std::sync::LazyLock::new(|| {
        PPO_MODELS
            .iter()
            .flat_map(|m| {
                m.seeds.iter().map(move |&seed| PlannerEntry {
                    name: String::leak(format!("{}-s{seed}", m.entry)),
                    description: m.description,
                    kind: EntryKind::Ppo { model: m, seed },
                })
            })
            .collect()
    });
    &ENTRIES
}

/// The built-in PPO entry called `name` (`ppo-model1-s3`), if it is one: its model and
/// seed.
pub fn ppo_entry(name: &str) -> Option<(&'static PpoModel, u64)> {
    ppo_entries()
        .iter()
        .find(|e| e.name == name)
        .and_then(PlannerEntry::ppo)
}

/// The group of planner `name` in tables and figures: a built-in PPO entry's model
/// (`ppo-model1` for `ppo-model1-s3`), any other planner itself.
pub fn group_name(name: &str) -> &str {
    ppo_entry(name).map_or(name, |(m, _)| m.entry)
}

/// The recipe of `model`'s policy for `task` scenarios under `protocol`:
/// `<model>_<training task>` (`model1_loading`, ...).
fn recipe_name(model: &str, protocol: Protocol, task: TaskKind) -> String {
    format!("{model}_{}", protocol.trained_on(task).name())
}

/// The run directory of `model`'s policy for `task` scenarios under `protocol`, trained
/// with `seed`: `<models>/<recipe>/seed<seed>/`, the recipe being
/// `recipes/<model>_<training task>.toml` (`model1_loading`, ...).
pub fn run_dir_in(
    models: &std::path::Path,
    model: &str,
    protocol: Protocol,
    task: TaskKind,
    seed: u64,
) -> PathBuf {
    models
        .join(recipe_name(model, protocol, task))
        .join(format!("seed{seed}"))
}

/// The policy file (`model.ppo`) of [`run_dir_in`] under [`models_dir`].
pub fn policy_file(model: &str, protocol: Protocol, task: TaskKind, seed: u64) -> PathBuf {
    run_dir_in(&models_dir(), model, protocol, task, seed).join("model.ppo")
}

fn ppo_available(model: &PpoModel, seed: u64) -> Result<(), Unavailable> {
    let mut files: Vec<PathBuf> = TaskKind::ALL
        .iter()
        .map(|&t| policy_file(model.name, model.protocol, t, seed))
        .filter(|p| !p.is_file())
        .collect();
    files.dedup();
    if files.is_empty() {
        Ok(())
    } else {
        Err(Unavailable::MissingModel { files })
    }
}

/// The PPO controller of `model` trained with `seed` for scenario `s`, refusing a file
/// that does not load, a policy of another task than the protocol runs on `s`, another
/// layout or lidar than the model's, or one that reads another number of values.
fn ppo(model: &PpoModel, seed: u64, s: &Scenario) -> Result<PlannerPair, BuildError> {
    ppo_at(
        policy_file(model.name, model.protocol, s.task, seed),
        model,
        seed,
        s,
    )
}

/// [`ppo`] with the policy file at `path`.
fn ppo_at(
    path: PathBuf,
    model: &PpoModel,
    seed: u64,
    s: &Scenario,
) -> Result<PlannerPair, BuildError> {
    let protocol = model.protocol;
    let c = crane_ppo::PpoController::load(&path)?;
    let env = c.policy().provenance().env.as_ref();
    let trained_on = env.map(|e| e.scene_names().join(", ")).unwrap_or_default();
    let expected = protocol.trained_on(s.task);
    // Checkpoints written before the task was recorded carry no `task`: accepted.
    if let Some(trained) = env.and_then(|e| e.task)
        && trained.name() != expected.name()
    {
        return Err(BuildError::WrongTask {
            path,
            trained: trained.name().to_string(),
            protocol: protocol.name().to_string(),
            expected: expected.name().to_string(),
            scenario: s.name.clone(),
        });
    }
    if let Some(e) = env
        && e.lidar_sees != s.lidar.sees
    {
        return Err(BuildError::WrongLidar {
            path,
            trained: e.lidar_sees.name().to_string(),
            scenario: s.name.clone(),
            sees: s.lidar.sees.name().to_string(),
        });
    }
    let layout = c.layout();
    if layout != model.layout {
        return Err(BuildError::WrongLayout {
            path,
            layout: layout.name().to_string(),
            model: model.entry.to_string(),
            expected: model.layout.name().to_string(),
        });
    }
    let want = layout.len(s);
    if want != c.policy().layout().len {
        return Err(BuildError::WrongInputs {
            path,
            reads: c.policy().layout().len,
            layout: layout.name().to_string(),
            scenario: s.name.clone(),
            gives: want,
        });
    }
    Ok(PlannerPair {
        planner: None,
        budget: Budget::default(),
        config: PlannerConfig {
            path_planner: None,
            controller: ControllerConfig::Ppo {
                model: path.clone(),
                layout: layout.name().to_string(),
                protocol,
                train_seed: seed,
                trained_on,
            },
        },
        controller: Box::new(c),
    })
}

/// Builds a controller and its resolved configuration.
type ControllerCtor = fn(&Scenario) -> Result<(Box<dyn Controller>, ControllerConfig), BuildError>;

/// Where a pair's path comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
enum PathSource {
    /// The operator's direct path (no planner).
    Direct,
    /// RRT* as the scenario's `[planners.rrt]` configures it.
    Rrt,
    /// RRT* in joint space, the rest as the scenario configures it.
    JointRrt,
}

fn pair(
    path: PathSource,
    controller: ControllerCtor,
    s: &Scenario,
) -> Result<PlannerPair, BuildError> {
    let (controller, ccfg) = controller(s)?;
    if path == PathSource::Direct {
        return Ok(PlannerPair {
            planner: None,
            budget: Budget::default(),
            controller,
            config: PlannerConfig {
                path_planner: None,
                controller: ccfg,
            },
        });
    }
    let swing_bound_deg = match &ccfg {
        ControllerConfig::Mpc { mpc, .. } => Some(
            mpc.theta_max_deg
                .unwrap_or_else(|| s.limits.theta_thr_rad().to_degrees()),
        ),
        _ => None,
    };
    let (planner, pcfg) = rrt(s, swing_bound_deg, path == PathSource::JointRrt)?;
    Ok(PlannerPair {
        planner: Some(planner),
        budget: RRT_BUDGET,
        controller,
        config: PlannerConfig {
            path_planner: Some(pcfg),
            controller: ccfg,
        },
    })
}

/// The planners.
#[derive(Debug, Clone, Default)]
pub struct Registry {
    /// Entries in display order.
    pub entries: Vec<PlannerEntry>,
}

impl Registry {
    /// The built-in planners of this workspace.
    pub fn builtin() -> Registry {
        let e = PlannerEntry::classical;
        Registry {
            entries: [
                e(
                    "direct-track",
                    "operator's direct path (up, across, down), proportional tip tracker",
                    |s| pair(PathSource::Direct, track, s),
                ),
                e(
                    "direct-mpc",
                    "operator's direct path tracked by the swing-suppression MPC (clarabel)",
                    |s| pair(PathSource::Direct, mpc, s),
                ),
                e(
                    "direct-zvd",
                    "operator's direct path through a ZVD input shaper, proportional tip tracker",
                    |s| pair(PathSource::Direct, track_zvd, s),
                ),
                e(
                    "rrt-track",
                    "RRT* lift path (parry checks), proportional tip tracker",
                    |s| pair(PathSource::Rrt, track, s),
                ),
                e(
                    "rrt-zvd",
                    "RRT* lift path through a ZVD input shaper, proportional tip tracker",
                    |s| pair(PathSource::Rrt, track_zvd, s),
                ),
                e(
                    "rrt-mpc",
                    "RRT* lift path tracked by the swing-suppression MPC",
                    |s| pair(PathSource::Rrt, mpc, s),
                ),
                e(
                    "jrrt-mpc",
                    "RRT* lift path in joint space, tracked by the swing-suppression MPC",
                    |s| pair(PathSource::JointRrt, mpc, s),
                ),
            ]
            .into_iter()
            .chain(ppo_entries().iter().copied())
            .collect(),
        }
    }

    /// The PPO models of its entries, in order: a model's entry name on the command
    /// line (`ppo-model1`) stands for every seed of it.
    pub fn groups(&self) -> Vec<&'static str> {
        let mut out: Vec<&'static str> = Vec::new();
        for e in &self.entries {
            if let Some((m, _)) = e.ppo()
                && !out.contains(&m.entry)
            {
                out.push(m.entry);
            }
        }
        out
    }

    /// The entries of the PPO model whose entry name is `group` (see [`Self::groups`]).
    pub fn group(&self, group: &str) -> Vec<&PlannerEntry> {
        self.entries
            .iter()
            .filter(|e| e.ppo().is_some_and(|(m, _)| m.entry == group))
            .collect()
    }

    /// The entry called `name`.
    pub fn get(&self, name: &str) -> Option<&PlannerEntry> {
        self.entries.iter().find(|e| e.name == name)
    }

    /// The entry called `name`, checked to run here.
    pub fn require(&self, name: &str) -> Result<PlannerEntry, BenchError> {
        let e = self.get(name).ok_or_else(|| BenchError::UnknownPlanner {
            name: name.to_string(),
            registered: self.entries.iter().map(|e| e.name.to_string()).collect(),
        })?;
        e.available().map_err(|why| BenchError::Unavailable {
            name: name.to_string(),
            why,
        })?;
        Ok(*e)
    }

    /// The entries called `names`, in that order, each checked to run here (a group
    /// name, `ppo-model1`, stands for every seed of its model whose files exist, and is
    /// refused when none does); `None` takes every entry that can run here. An unknown or unavailable name and an
    /// empty choice are refused.
    pub fn select(&self, names: Option<&[String]>) -> Result<Vec<PlannerEntry>, BenchError> {
        let chosen: Vec<PlannerEntry> = match names {
            Some(names) => {
                let mut v = Vec::new();
                for n in names {
                    let group = self.group(n);
                    if group.is_empty() {
                        v.push(self.require(n)?);
                        continue;
                    }
                    // The seeds whose model files exist; none is an error.
                    let trained: Vec<PlannerEntry> = group
                        .iter()
                        .filter(|e| e.available().is_ok())
                        .map(|e| **e)
                        .collect();
                    if trained.is_empty() {
                        v.push(self.require(group[0].name)?);
                    }
                    v.extend(trained);
                }
                v
            }
            None => self.available().into_iter().copied().collect(),
        };
        if chosen.is_empty() {
            return Err(BenchError::NoPlanner);
        }
        Ok(chosen)
    }

    /// [`Self::select`] for a run on `scenarios`: without `names`, the PPO entries whose
    /// policies were trained with another lidar than the scenarios' are left out (named
    /// ones are refused when they are built, [`BuildError::WrongLidar`]).
    pub fn select_for(
        &self,
        names: Option<&[String]>,
        scenarios: &[std::sync::Arc<Scenario>],
    ) -> Result<Vec<PlannerEntry>, BenchError> {
        let mut chosen = self.select(names)?;
        if names.is_none() {
            chosen.retain(|e| {
                e.lidar()
                    .is_none_or(|l| scenarios.iter().all(|s| s.lidar.sees == l))
            });
            if chosen.is_empty() {
                return Err(BenchError::NoPlanner);
            }
        }
        Ok(chosen)
    }

    /// The entries that can run here.
    pub fn available(&self) -> Vec<&PlannerEntry> {
        self.entries
            .iter()
            .filter(|e| e.available().is_ok())
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_directories_follow_the_protocol_and_groups_hold_every_seed() {
        let root = std::path::Path::new("/m");
        // The paper's protocol runs the loading policy on every task.
        for t in TaskKind::ALL {
            assert_eq!(
                run_dir_in(root, "model1", Protocol::Paper, t, 3),
                root.join("model1_loading/seed3")
            );
        }
        assert_eq!(
            run_dir_in(root, "model2", Protocol::PerTask, TaskKind::Unloading, 0),
            root.join("model2_unloading/seed0")
        );
        let reg = Registry::builtin();
        let groups = reg.groups();
        assert_eq!(
            groups,
            [
                "ppo-model1",
                "ppo-model2",
                "ppo-model2lidar",
                "ppo-extended",
                "ppo-model1-pertask",
                "ppo-model2-pertask"
            ]
        );
        let lidar = |name: &str| reg.get(name).and_then(PlannerEntry::lidar);
        assert_eq!(lidar("ppo-model2lidar-s3"), Some(LidarSees::Everything));
        assert_eq!(lidar("ppo-model2-pertask-s0"), Some(LidarSees::Obstacles));
        assert_eq!(lidar("rrt-mpc"), None);
        for g in groups {
            let model = ppo_model(g).unwrap();
            let entries = reg.group(g);
            let names: Vec<&str> = entries.iter().map(|e| e.name).collect();
            let want: Vec<String> = TRAIN_SEEDS.iter().map(|k| format!("{g}-s{k}")).collect();
            assert_eq!(names, want);
            for (e, k) in entries.iter().zip(TRAIN_SEEDS) {
                assert_eq!(e.ppo(), Some((model, k)));
                assert_eq!(e.group(), g);
                assert_eq!(model.entry_name(k), e.name);
                assert_eq!(ppo_entry(e.name), Some((model, k)));
            }
        }
        assert_eq!(group_name("ppo-model1-pertask-s4"), "ppo-model1-pertask");
        assert_eq!(group_name("rrt-mpc"), "rrt-mpc");
        assert_eq!(ppo_entry("ppo-model1-s9"), None);
        let m1 = ppo_model("ppo-model1-pertask").unwrap();
        assert_eq!(m1.recipe(TaskKind::Unloading), "model1_unloading");
        assert_eq!(
            ppo_model("ppo-model1").unwrap().recipe(TaskKind::Unloading),
            "model1_loading"
        );
    }

    /// `loading_fence` with a non-default value in each planner table.
    fn tuned_fence() -> Scenario {
        let mut s = Scenario::by_name("loading_fence").unwrap();
        s.planners = toml::from_str(
            "[mpc]\nhorizon = 25\nw_swing = 1500.0\n[track]\ngain = 0.8\n\
             [reference]\nmax_speed_m_s = 0.6\n[rrt]\nrange_m = 2.5\n",
        )
        .unwrap();
        s
    }

    #[test]
    fn resolved_configs_read_back_as_the_scenario_builds_them() {
        let s = tuned_fence();
        let mpc = crane_mpc::MpcConfig::from_scenario(&s).unwrap();
        let track = crane_mpc::TrackConfig::from_scenario(&s).unwrap();
        let rrt = crane_rrt::RrtConfig::from_scenario(&s)
            .and_then(|c| c.resolved(&s))
            .unwrap();
        // The tables took effect, so equal configs below are not just the defaults.
        assert_eq!((mpc.horizon, track.gain, rrt.range_m), (25, 0.8, 2.5));
        assert_eq!(mpc.reference.max_speed_m_s, 0.6);
        let reg = Registry::builtin();
        let back = |name: &str| -> PlannerConfig {
            let pair = reg.get(name).unwrap().build(&s).unwrap();
            let json = serde_json::to_string(&pair.config).unwrap();
            let read: PlannerConfig = serde_json::from_str(&json).unwrap();
            assert_eq!(read, pair.config, "{name}: {json}");
            read
        };
        // Paired with the MPC, RRT*'s swing margin is the rope's reach at the MPC's cone;
        // with the tracker, which bounds no swing, at the episode's swing limit.
        let cone = mpc.theta_max_deg.expect("the MPC's cone").to_radians();
        let rrt_mpc = crane_rrt::RrtConfig {
            swing_margin_m: Some(s.rope.length_m * cone.sin()),
            ..rrt.clone()
        };
        let c = back("rrt-mpc");
        assert_eq!(c.controller.mpc(), Some(mpc.clone()));
        assert_eq!(
            c.path_planner,
            Some(PathPlannerConfig::RrtStar {
                rrt: rrt_mpc,
                budget: RRT_BUDGET
            })
        );
        assert_eq!(back("direct-mpc").controller.mpc(), Some(mpc));
        let c = back("rrt-track");
        assert_eq!(c.controller.track(), Some(track.clone()));
        assert_eq!(
            c.path_planner,
            Some(PathPlannerConfig::RrtStar {
                rrt: rrt.clone(),
                budget: RRT_BUDGET
            })
        );
        let c = back("direct-track");
        assert_eq!(c.controller.track(), Some(track));
        assert_eq!(c.path_planner, None);
    }

    #[test]
    fn a_record_with_an_unknown_field_is_refused() {
        let json = r#"{"controller": {"kind": "track", "track": {"gain": 1.0, "gian": 2.0},
                       "reference": {}}}"#;
        let err = serde_json::from_str::<PlannerConfig>(json).unwrap_err();
        assert!(err.to_string().contains("gian"), "{err}");
    }

    /// A policy runs where its protocol puts it and nowhere else: the paper's protocol
    /// runs a loading policy on unloading scenes, the per-task protocol refuses it there;
    /// a policy of both tasks, of another layout than its model's, or a truncated file
    /// is refused with its path in the message.
    #[test]
    fn a_policy_is_refused_where_its_protocol_does_not_put_it() {
        let loading = Scenario::by_name("loading_free").unwrap();
        let unloading = Scenario::by_name("unloading_free").unwrap();
        let committed = policy_file("model1", Protocol::Paper, TaskKind::Loading, 0);
        let mut ckpt = crane_ppo::Checkpoint::load(&committed).unwrap();
        let path = std::env::temp_dir().join(format!("crane-task-{}.ppo", std::process::id()));
        let mut run = |task: Option<&str>, model: &str, s: &Scenario| {
            let env = ckpt
                .meta
                .env
                .as_mut()
                .expect("the committed model records its env");
            env.task = task.map(|t| {
                toml::Value::from(t)
                    .try_into::<crane_ppo::TrainedTask>()
                    .expect("a task name")
            });
            ckpt.save(&path).unwrap();
            ppo_at(path.clone(), ppo_model(model).unwrap(), 0, s)
                .map(|_| ())
                .map_err(|e| e.to_string())
        };
        assert_eq!(run(Some("loading"), "ppo-model1", &loading), Ok(()));
        assert_eq!(run(Some("loading"), "ppo-model1", &unloading), Ok(()));
        let err = run(Some("loading"), "ppo-model1-pertask", &unloading).unwrap_err();
        assert!(
            err.contains("trained on loading scenes") && err.contains("per-task"),
            "{err}"
        );
        let err = run(Some("unloading"), "ppo-model1", &unloading).unwrap_err();
        assert!(err.contains("trained on unloading scenes"), "{err}");
        assert!(run(Some("mixed"), "ppo-model1", &unloading).is_err());
        // Checkpoints from before the task was recorded are accepted.
        assert_eq!(run(None, "ppo-model1", &unloading), Ok(()));
        let err = run(Some("loading"), "ppo-extended", &loading).unwrap_err();
        assert!(err.contains("`paper` observation layout"), "{err}");
        // A truncated file.
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
        let err = ppo_at(path.clone(), ppo_model("ppo-model1").unwrap(), 0, &loading)
            .map(|_| ())
            .unwrap_err()
            .to_string();
        assert!(err.contains(&path.display().to_string()), "{err}");
        std::fs::remove_file(&path).unwrap();
    }
}
