//! The planner registry: one line per planner, a name, a description and a constructor
//! of (optional path planner, controller) from the scenario (which carries the
//! `[planners.<name>]` tables), with the resolved configuration it built them from.

use std::path::PathBuf;

use crane_core::{Budget, Controller, PathPlanner, Scenario, TaskKind};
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

/// One registered planner.
#[derive(Clone, Copy)]
pub struct PlannerEntry {
    /// Name used on the command line and in the CSV.
    pub name: &'static str,
    /// One-line description for `--list`.
    pub description: &'static str,
    /// The constructor.
    pub build: Constructor,
    /// Whether it can run here (e.g. its model file exists); `Err` says why not.
    pub available: fn() -> Result<(), Unavailable>,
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
/// `results/models` (see [`model_path`]).
pub fn models_dir() -> PathBuf {
    match std::env::var_os("CRANE_MODELS") {
        Some(d) => d.into(),
        None => std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../results/models"),
    }
}

/// The policy file of the registered PPO model `model` (`model1`, `model2`, `extended`)
/// for a `task` scenario: `<models>/<model>/model.ppo` when the model is one policy for
/// both tasks, else `<models>/<model>/<task>/model.ppo` (one policy trained per task, the
/// layout of the committed models; docs/experiments.md says why).
pub fn model_path(model: &str, task: TaskKind) -> PathBuf {
    model_path_in(&models_dir(), model, task)
}

/// [`model_path`] under the models directory `models`.
pub fn model_path_in(models: &std::path::Path, model: &str, task: TaskKind) -> PathBuf {
    let dir = models.join(model);
    let one = dir.join("model.ppo");
    if one.is_file() {
        one
    } else {
        dir.join(task.name()).join("model.ppo")
    }
}

fn model_available(model: &str) -> Result<(), Unavailable> {
    let files: Vec<PathBuf> = TaskKind::ALL
        .iter()
        .map(|&t| model_path(model, t))
        .filter(|p| !p.is_file())
        .collect();
    if files.is_empty() {
        Ok(())
    } else {
        Err(Unavailable::MissingModel { files })
    }
}

fn ppo(model: &str, s: &Scenario) -> Result<PlannerPair, BuildError> {
    ppo_at(&model_path(model, s.task), s)
}

/// The PPO controller of the checkpoint at `path` for scenario `s`, refusing a policy of
/// the other task kind or one that reads another number of values.
fn ppo_at(path: &std::path::Path, s: &Scenario) -> Result<PlannerPair, BuildError> {
    let c = crane_ppo::PpoController::load(path)?;
    let env = c.policy().provenance().env.as_ref();
    let trained_on = env.map(|e| e.scene_names().join(", ")).unwrap_or_default();
    // Checkpoints written before the task was recorded carry no `task`: accepted.
    if let Some(trained) = env.and_then(|e| e.task)
        && !trained.serves(s.task)
    {
        return Err(BuildError::WrongTask {
            path: path.to_path_buf(),
            trained: trained.name().to_string(),
            scenario: s.name.clone(),
            task: s.task.name().to_string(),
        });
    }
    let want = c.layout().len(s);
    if want != c.policy().layout().len {
        return Err(BuildError::WrongInputs {
            path: path.to_path_buf(),
            reads: c.policy().layout().len,
            layout: c.layout().name().to_string(),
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
                model: path.to_path_buf(),
                layout: c.layout().name().to_string(),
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
        let e = |name, description, build: Constructor| PlannerEntry {
            name,
            description,
            build,
            available: always,
        };
        Registry {
            entries: vec![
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
                PlannerEntry {
                    name: "ppo-model1",
                    description: "PPO policy #1 (paper states), trained with the desk and scanners",
                    build: |s| ppo("model1", s),
                    available: || model_available("model1"),
                },
                PlannerEntry {
                    name: "ppo-model2",
                    description: "PPO policy #2 (paper states), trained without obstacles",
                    build: |s| ppo("model2", s),
                    available: || model_available("model2"),
                },
                PlannerEntry {
                    name: "ppo-extended",
                    description: "PPO policy, extended states (swing components, lidar ranges)",
                    build: |s| ppo("extended", s),
                    available: || model_available("extended"),
                },
            ],
        }
    }

    /// The PPO models trained with the other seeds (`results/models/<model>_seed<k>`),
    /// named `ppo-model1-seed1`, ...: `paper-table3` reports their range; they are not
    /// in [`Self::builtin`], so `bench-planners` runs only the registered models.
    pub fn seed_variants() -> Registry {
        let e = |name, build: Constructor, available| PlannerEntry {
            name,
            description: "PPO model trained with another seed",
            build,
            available,
        };
        Registry {
            entries: vec![
                e(
                    "ppo-model1-seed1",
                    |s| ppo("model1_seed1", s),
                    || model_available("model1_seed1"),
                ),
                e(
                    "ppo-model1-seed2",
                    |s| ppo("model1_seed2", s),
                    || model_available("model1_seed2"),
                ),
                e(
                    "ppo-model2-seed1",
                    |s| ppo("model2_seed1", s),
                    || model_available("model2_seed1"),
                ),
                e(
                    "ppo-model2-seed2",
                    |s| ppo("model2_seed2", s),
                    || model_available("model2_seed2"),
                ),
                e(
                    "ppo-extended-seed1",
                    |s| ppo("extended_seed1", s),
                    || model_available("extended_seed1"),
                ),
                e(
                    "ppo-extended-seed2",
                    |s| ppo("extended_seed2", s),
                    || model_available("extended_seed2"),
                ),
            ],
        }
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
        (e.available)().map_err(|why| BenchError::Unavailable {
            name: name.to_string(),
            why,
        })?;
        Ok(*e)
    }

    /// The entries called `names`, in that order, each checked to run here; `None`
    /// takes every entry that can run here. An unknown or unavailable name and an
    /// empty choice are refused.
    pub fn select(&self, names: Option<&[String]>) -> Result<Vec<PlannerEntry>, BenchError> {
        let chosen: Vec<PlannerEntry> = match names {
            Some(names) => names
                .iter()
                .map(|n| self.require(n))
                .collect::<Result<_, _>>()?,
            None => self.available().into_iter().copied().collect(),
        };
        if chosen.is_empty() {
            return Err(BenchError::NoPlanner);
        }
        Ok(chosen)
    }

    /// The entries that can run here.
    pub fn available(&self) -> Vec<&PlannerEntry> {
        self.entries
            .iter()
            .filter(|e| (e.available)().is_ok())
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_model_is_one_policy_or_one_per_task() {
        let root = std::env::temp_dir().join(format!("crane-models-{}", std::process::id()));
        let per_task = root.join("m").join("unloading");
        std::fs::create_dir_all(&per_task).unwrap();
        // One policy per task: each task gets its own file.
        assert_eq!(
            model_path_in(&root, "m", TaskKind::Loading),
            root.join("m/loading/model.ppo")
        );
        assert_eq!(
            model_path_in(&root, "m", TaskKind::Unloading),
            root.join("m/unloading/model.ppo")
        );
        // A `model.ppo` in the model directory serves both tasks.
        std::fs::write(root.join("m/model.ppo"), b"x").unwrap();
        for t in TaskKind::ALL {
            assert_eq!(model_path_in(&root, "m", t), root.join("m/model.ppo"));
        }
        std::fs::remove_dir_all(&root).unwrap();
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
            let pair = (reg.get(name).unwrap().build)(&s).unwrap();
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

    #[test]
    fn a_policy_of_one_task_is_refused_for_the_other() {
        let loading = Scenario::by_name("loading_free").unwrap();
        let unloading = Scenario::by_name("unloading_free").unwrap();
        let committed = model_path("model1", TaskKind::Loading);
        let mut ckpt = crane_ppo::Checkpoint::load(&committed).unwrap();
        let path = std::env::temp_dir().join(format!("crane-task-{}.ppo", std::process::id()));
        let mut run = |task: Option<&str>, s: &Scenario| {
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
            ppo_at(&path, s).map(|_| ()).map_err(|e| e.to_string())
        };
        assert_eq!(run(Some("loading"), &loading), Ok(()));
        let err = run(Some("loading"), &unloading).unwrap_err();
        assert!(err.contains("policy for loading"), "{err}");
        assert_eq!(run(Some("mixed"), &unloading), Ok(()));
        // Checkpoints from before the task was recorded are accepted.
        assert_eq!(run(None, &unloading), Ok(()));
        std::fs::remove_file(&path).unwrap();
    }
}
