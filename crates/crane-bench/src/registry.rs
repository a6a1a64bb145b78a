//! The planner registry: one line per planner, a name, a description and a constructor
//! of (optional path planner, controller) from the scenario (which carries the
//! `[planners.<name>]` tables).

use crane_core::{Budget, Controller, PathPlanner, Scenario, TaskKind};

/// What a registry constructor builds for one scenario.
pub struct PlannerPair {
    /// The offline path planner, if the entry plans a path first.
    pub planner: Option<Box<dyn PathPlanner>>,
    /// The budget for the path planner.
    pub budget: Budget,
    /// The feedback controller run every control step.
    pub controller: Box<dyn Controller>,
    /// The resolved configuration, for `meta.json`.
    pub config: String,
}

/// A constructor: builds the planner for a scenario, or says why it cannot.
pub type Constructor = fn(&Scenario) -> Result<PlannerPair, String>;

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
    pub available: fn() -> Result<(), String>,
}

impl std::fmt::Debug for PlannerEntry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PlannerEntry")
            .field("name", &self.name)
            .finish()
    }
}

fn always() -> Result<(), String> {
    Ok(())
}

/// The RRT* budget in the harness: the iteration limit binds (so results do not depend
/// on the machine's speed); the time limit is only a safety net.
pub const RRT_BUDGET: Budget = Budget {
    max_time: std::time::Duration::from_secs(10),
    max_iterations: 4000,
};

fn mpc(s: &Scenario) -> Result<(Box<dyn Controller>, String), String> {
    let cfg = crane_mpc::MpcConfig::from_scenario(s).map_err(|e| e.to_string())?;
    let desc = format!("{cfg:?}");
    let c = crane_mpc::direct_mpc(cfg).map_err(|e| e.to_string())?;
    Ok((Box::new(c), desc))
}

fn track(s: &Scenario) -> Result<(Box<dyn Controller>, String), String> {
    let cfg = crane_mpc::TrackConfig::from_scenario(s).map_err(|e| e.to_string())?;
    let desc = format!("{cfg:?}");
    let c = crane_mpc::tracker(cfg).map_err(|e| e.to_string())?;
    Ok((Box::new(c), desc))
}

fn rrt(s: &Scenario) -> Result<(Box<dyn PathPlanner>, String), String> {
    let cfg = crane_rrt::RrtConfig::from_scenario(s)
        .and_then(|c| c.resolved(s))
        .map_err(|e| e.to_string())?;
    let desc = format!("{cfg:?}; budget {RRT_BUDGET:?}");
    let p = crane_rrt::RrtStar::new(cfg).map_err(|e| e.to_string())?;
    Ok((Box::new(p), desc))
}

/// Where the trained PPO models live: `$CRANE_MODELS` if set, else the workspace's
/// `results/models` (see [`model_path`]).
pub fn models_dir() -> std::path::PathBuf {
    match std::env::var_os("CRANE_MODELS") {
        Some(d) => d.into(),
        None => std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../results/models"),
    }
}

/// The policy file of the registered PPO model `model` (`model1`, `model2`, `extended`)
/// for a `task` scenario: `<models>/<model>/model.ppo` when the model is one policy for
/// both tasks, else `<models>/<model>/<task>/model.ppo` (one policy trained per task, the
/// layout of the committed models; crates/crane-ppo/REWARD.md says why).
pub fn model_path(model: &str, task: TaskKind) -> std::path::PathBuf {
    model_path_in(&models_dir(), model, task)
}

/// [`model_path`] under the models directory `models`.
pub fn model_path_in(models: &std::path::Path, model: &str, task: TaskKind) -> std::path::PathBuf {
    let dir = models.join(model);
    let one = dir.join("model.ppo");
    if one.is_file() {
        one
    } else {
        dir.join(task.name()).join("model.ppo")
    }
}

fn model_available(model: &str) -> Result<(), String> {
    let missing: Vec<String> = TaskKind::ALL
        .iter()
        .map(|&t| model_path(model, t))
        .filter(|p| !p.is_file())
        .map(|p| p.display().to_string())
        .collect();
    if missing.is_empty() {
        Ok(())
    } else {
        Err(format!(
            "no model file {} (train it with the commands in results/models/README.md, or set \
             CRANE_MODELS)",
            missing.join(", ")
        ))
    }
}

fn ppo(model: &str, s: &Scenario) -> Result<PlannerPair, String> {
    ppo_at(&model_path(model, s.task), s)
}

/// The PPO controller of the checkpoint at `path` for scenario `s`, refusing a policy of
/// the other task kind or one that reads another number of values.
fn ppo_at(path: &std::path::Path, s: &Scenario) -> Result<PlannerPair, String> {
    let c = crane_ppo::PpoController::load(path).map_err(|e| e.to_string())?;
    let env = c.policy().provenance().env.as_ref();
    let trained_on = env.map(|e| e.scene_names().join(", ")).unwrap_or_default();
    // Checkpoints written before the task was recorded carry no `task`: accepted.
    if let Some(trained) = env.and_then(|e| e.task)
        && !trained.serves(s.task)
    {
        return Err(format!(
            "{} is a policy for {} scenarios; scenario `{}` is {}",
            path.display(),
            trained.name(),
            s.name,
            s.task.name()
        ));
    }
    let want = c.layout().len(s);
    if want != c.policy().layout().len {
        return Err(format!(
            "{} reads {} values of layout `{}`; scenario `{}` gives {want}",
            path.display(),
            c.policy().layout().len,
            c.layout().name(),
            s.name
        ));
    }
    Ok(PlannerPair {
        planner: None,
        budget: Budget::default(),
        config: format!(
            "ppo: {}, layout {}, trained on {trained_on}",
            path.display(),
            c.layout().name()
        ),
        controller: Box::new(c),
    })
}

/// Builds a controller and describes its resolved configuration.
type ControllerCtor = fn(&Scenario) -> Result<(Box<dyn Controller>, String), String>;

fn pair(planned: bool, controller: ControllerCtor, s: &Scenario) -> Result<PlannerPair, String> {
    let (controller, ccfg) = controller(s)?;
    if !planned {
        return Ok(PlannerPair {
            planner: None,
            budget: Budget::default(),
            controller,
            config: ccfg,
        });
    }
    let (planner, pcfg) = rrt(s)?;
    Ok(PlannerPair {
        planner: Some(planner),
        budget: RRT_BUDGET,
        controller,
        config: format!("rrt: {pcfg}; controller: {ccfg}"),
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
                    |s| pair(false, track, s),
                ),
                e(
                    "direct-mpc",
                    "operator's direct path tracked by the swing-suppression MPC (clarabel)",
                    |s| pair(false, mpc, s),
                ),
                e(
                    "rrt-track",
                    "RRT* lift path (parry checks), proportional tip tracker",
                    |s| pair(true, track, s),
                ),
                e(
                    "rrt-mpc",
                    "RRT* lift path tracked by the swing-suppression MPC",
                    |s| pair(true, mpc, s),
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
