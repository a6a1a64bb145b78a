//! Training recipes: one typed, validated TOML file per trained policy.
//!
//! A recipe says everything a training run's result depends on apart from its seed: the
//! training scenes, the observation layout, the PPO settings, the reward terms that replace
//! the scenes' own, the curriculum of stages, the length of the run, how often it
//! checkpoints and how many validation targets choose the model. `train-ppo --recipe FILE
//! --seed S --out DIR` runs one; the resolved recipe is written into `run.toml` and into
//! every checkpoint, and resuming a run checks it against the recipe given.
//!
//! ```toml
//! description = "Model #1, loading: the desk, the tripods and the free scene"
//! scenes = ["loading_lidar", "loading_tripods", "loading_free"]
//! layout = "paper"
//! steps = 1_000_000
//!
//! [ppo]            # PpoConfig's fields; those left out take its defaults
//! n_envs = 16
//! gamma = 0.995
//!
//! [reward]         # terms of the scenes' [reward] that training replaces
//! p2 = -0.3
//!
//! [curriculum]     # stages in order; the last one is the final stage
//! max_stage_steps = 100_000
//! [[curriculum.stage]]
//! reach_tol_m = 2.0
//! [[curriculum.stage]]  # the final stage: the scenes' own reach tolerance
//!
//! [scenario.lidar] # scenario fields set on every training scene
//! sees = "everything"
//! ```
//!
//! Unknown fields are refused, and every error names the file and the field.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crane_core::{RewardSpec, Scenario};
use serde::{Deserialize, Serialize};

use crate::config::PpoConfig;
use crate::error::{PpoError, RewardTermError};
use crate::layout::{ObsLayout, TIP_ACTION_DIM, mix_len};

/// A training recipe (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Recipe {
    /// What the recipe trains, in a sentence.
    #[serde(default)]
    pub description: String,
    /// The training scenes: shipped scenario names or paths (relative to the recipe's
    /// directory). Each episode draws one of them from its seed, uniformly unless a
    /// curriculum stage gives `scene_weights`.
    pub scenes: Vec<String>,
    /// The observation layout the policy reads (`paper` or `extended`).
    pub layout: ObsLayout,
    /// Environment steps to train for.
    pub steps: u64,
    /// Environment steps between checkpoints (default: 50,000). The model is chosen among
    /// the checkpoints, so this is part of the result.
    #[serde(default = "default_checkpoint_every")]
    pub checkpoint_every: u64,
    /// Validation targets per training scene on which every checkpoint's deterministic
    /// policy runs; the best becomes `model.ppo` (default: 50; 0 keeps the final policy).
    #[serde(default = "default_validation_episodes")]
    pub validation_episodes: u32,
    /// PPO settings; the seed and the thread count are the run's, not the recipe's.
    #[serde(default)]
    pub ppo: PpoSettings,
    /// Reward terms that replace the training scenes' `[reward]` values.
    #[serde(default, skip_serializing_if = "RewardOverrides::is_empty")]
    pub reward: RewardOverrides,
    /// The curriculum (default: none, every episode at the scenes' own settings).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub curriculum: Option<Curriculum>,
    /// Scenario fields set on every training scene before it is validated, as a partial
    /// scenario file (`[scenario.lidar]` `sees = "everything"`); see
    /// [`crane_core::overrides`].
    #[serde(default, skip_serializing_if = "toml::Table::is_empty")]
    pub scenario: toml::Table,
}

// Upper bounds on a recipe's counts, far above any sensible setting, so that a typo is
// refused by name instead of running for weeks.

/// Most training steps a recipe may ask for (`steps`, `checkpoint_every`,
/// `curriculum.max_stage_steps`): ten thousand times the committed recipes' million.
pub const MAX_TRAIN_STEPS: u64 = 10_000_000_000;
/// Most validation targets per scene in model selection (`validation_episodes`).
pub const MAX_VALIDATION_EPISODES: u32 = 100_000;
/// Widest success window of a curriculum stage (`curriculum.min_episodes`).
pub const MAX_WINDOW_EPISODES: u32 = 1_000_000;
/// Most curriculum stages.
pub const MAX_STAGES: usize = 64;
/// Most target draws per episode of a stage (`target_draws`).
pub const MAX_TARGET_DRAWS: u32 = 10_000;

fn default_checkpoint_every() -> u64 {
    50_000
}

fn default_validation_episodes() -> u32 {
    50
}

/// The PPO settings of a recipe: [`PpoConfig`]'s fields but `seed` and `threads`, which
/// the command line gives (a recipe that sets them is refused).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PpoSettings(pub PpoConfig);

impl PpoSettings {
    /// The run's configuration: these settings with the run's seed and thread count.
    pub fn config(&self, seed: u64, threads: usize) -> PpoConfig {
        PpoConfig {
            seed,
            threads,
            ..self.0.clone()
        }
    }
}

/// Fields of [`PpoConfig`] that belong to a run, not to a recipe.
const RUN_FIELDS: [&str; 2] = ["seed", "threads"];

impl Serialize for PpoSettings {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut t = toml::Table::try_from(&self.0).map_err(serde::ser::Error::custom)?;
        for f in RUN_FIELDS {
            t.remove(f);
        }
        t.serialize(s)
    }
}

impl<'de> Deserialize<'de> for PpoSettings {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<PpoSettings, D::Error> {
        let t = toml::Table::deserialize(d)?;
        if let Some(f) = RUN_FIELDS.iter().find(|f| t.contains_key(**f)) {
            return Err(serde::de::Error::custom(format!(
                "`{f}` is set by the command line (--{f}), not by a recipe"
            )));
        }
        let mut full =
            toml::Table::try_from(PpoConfig::default()).map_err(serde::de::Error::custom)?;
        full.extend(t);
        full.try_into()
            .map(PpoSettings)
            .map_err(serde::de::Error::custom)
    }
}

/// Reward terms that replace a scene's `[reward]` values (the paper's Table 2; the signs
/// are checked when they are applied).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RewardOverrides {
    /// Scale of the closeness reward (> 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p1: Option<f64>,
    /// Scale of the swing penalty (< 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p2: Option<f64>,
    /// The per-step time penalty (< 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p3: Option<f64>,
    /// The collision penalty (< 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p4: Option<f64>,
    /// The reward for reaching the target (> 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p5: Option<f64>,
    /// Give p4 when the swing limit ends an episode.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p4_on_swing_limit: Option<bool>,
    /// Give p4 when the swing limit ends an episode before lift-off (a side pull).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p4_on_side_pull: Option<bool>,
}

impl RewardOverrides {
    /// Whether no term is replaced.
    pub fn is_empty(&self) -> bool {
        *self == RewardOverrides::default()
    }

    /// `reward` with these terms replaced, or the sign that Table 2 refuses.
    pub fn apply(&self, reward: &RewardSpec) -> Result<RewardSpec, RewardTermError> {
        let mut r = *reward;
        let numbers = [
            (&mut r.p1, self.p1),
            (&mut r.p2, self.p2),
            (&mut r.p3, self.p3),
            (&mut r.p4, self.p4),
            (&mut r.p5, self.p5),
        ];
        for (field, v) in numbers {
            if let Some(v) = v {
                *field = v;
            }
        }
        if let Some(b) = self.p4_on_swing_limit {
            r.p4_on_swing_limit = b;
        }
        if let Some(b) = self.p4_on_side_pull {
            r.p4_on_side_pull = b;
        }
        r.check()
            .map_err(|(term, problem)| RewardTermError { term, problem })?;
        Ok(r)
    }
}

/// A curriculum: stages in order, each with its own reach tolerance, obstacle heights,
/// reward terms, exploration-noise cap, target draws and scene shares. A stage ends when
/// the success rate over its latest `min_episodes` training episodes reaches
/// `advance_success`, or after `max_stage_steps`; the last stage lasts to the end of the
/// run. Evaluation and model selection see the scenes as given.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Curriculum {
    /// The success rate that ends a stage (default: 0.7).
    #[serde(default = "default_advance")]
    pub advance_success: f64,
    /// The window of episodes the success rate is taken over (default: 100).
    #[serde(default = "default_min_episodes")]
    pub min_episodes: u32,
    /// A stage also ends after this many training steps (default: none). With several
    /// scenes the success rate of a stage can hover below `advance_success` for good.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_stage_steps: Option<u64>,
    /// The stages, the final one last.
    #[serde(rename = "stage")]
    pub stages: Vec<Stage>,
}

/// One curriculum stage. Every field holds at this stage only; one left out takes its
/// default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stage {
    /// The distance within which the payload counts as at the target (m). Every stage but
    /// the last gives one, decreasing; the last may give one at most the scenes' own
    /// `limits.reach_tol_m` (a margin below it) and otherwise has the scenes' own.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reach_tol_m: Option<f64>,
    /// The obstacles' heights as a share of their own, scaled about the ground, in (0, 1]
    /// (default: 1). A policy that sees one warning bit learns to clear low obstacles
    /// before high ones.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub obstacle_scale: f64,
    /// Reward terms that replace the recipe's at this stage (default: none).
    #[serde(default, skip_serializing_if = "RewardOverrides::is_empty")]
    pub reward: RewardOverrides,
    /// The largest log standard deviation of the policy's Gaussian (the exploration noise
    /// of the [-1, 1] action), held before every rollout of the stage: one value for every
    /// component or one per component of the tip increment (x, y, z); `inf` leaves a
    /// component as learned (default: none, as learned). The deterministic policy that
    /// is evaluated has no noise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub log_std_cap: Option<Vec<f64>>,
    /// Targets drawn per episode, of which the one nearest to an obstacle is used
    /// (default: 1, the episode's own target; scenes without obstacles draw one).
    #[serde(default = "one_draw", skip_serializing_if = "is_one_draw")]
    pub target_draws: u32,
    /// Episode shares of the scenes, one weight per scene in the order of `scenes`
    /// (default: none, uniform).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scene_weights: Option<Vec<f64>>,
}

fn default_advance() -> f64 {
    0.7
}

fn default_min_episodes() -> u32 {
    100
}

fn one() -> f64 {
    1.0
}

#[allow(clippy::trivially_copy_pass_by_ref)]
fn is_one(x: &f64) -> bool {
    *x == 1.0
}

fn one_draw() -> u32 {
    1
}

#[allow(clippy::trivially_copy_pass_by_ref)]
fn is_one_draw(x: &u32) -> bool {
    *x == 1
}

impl Stage {
    /// A stage at reach tolerance `reach_tol_m` (none: the scenes' own) and every other
    /// field at its default.
    pub fn at(reach_tol_m: Option<f64>) -> Stage {
        Stage {
            reach_tol_m,
            obstacle_scale: 1.0,
            reward: RewardOverrides::default(),
            log_std_cap: None,
            target_draws: 1,
            scene_weights: None,
        }
    }
}

impl Curriculum {
    /// A curriculum over the reach tolerances `reach_tol_m`, then a final stage at the
    /// scenes' own, with the default advance rule and nothing else.
    pub fn over(reach_tol_m: &[f64]) -> Curriculum {
        let mut stages: Vec<Stage> = reach_tol_m.iter().map(|&t| Stage::at(Some(t))).collect();
        stages.push(Stage::at(None));
        Curriculum {
            advance_success: default_advance(),
            min_episodes: default_min_episodes(),
            max_stage_steps: None,
            stages,
        }
    }

    /// The index of the final stage.
    pub fn last(&self) -> usize {
        self.stages.len().saturating_sub(1)
    }

    /// The stage `k` (the final one past the end).
    pub fn stage(&self, k: usize) -> &Stage {
        &self.stages[k.min(self.last())]
    }

    /// The reach tolerance of stage `k` in `scenario` (m).
    pub fn tol(&self, k: usize, scenario: &Scenario) -> f64 {
        self.stage(k)
            .reach_tol_m
            .unwrap_or(scenario.limits.reach_tol_m)
    }

    /// Checks the stages against the training scenes; the error names the field.
    pub fn validate(&self, scenes: &[Arc<Scenario>]) -> Result<(), PpoError> {
        let bad = |field: String, problem: String| Err(PpoError::Config { field, problem });
        if self.stages.is_empty() {
            return bad(
                "curriculum.stage".into(),
                "give at least one stage (the last is the final stage)".into(),
            );
        }
        if !(self.advance_success > 0.0 && self.advance_success <= 1.0) {
            return bad(
                "curriculum.advance_success".into(),
                format!("must be in (0, 1] (got {})", self.advance_success),
            );
        }
        if self.min_episodes == 0 {
            return bad(
                "curriculum.min_episodes".into(),
                "must be at least 1".into(),
            );
        }
        if self.min_episodes > MAX_WINDOW_EPISODES {
            return bad(
                "curriculum.min_episodes".into(),
                format!("must be at most {MAX_WINDOW_EPISODES}"),
            );
        }
        if self.max_stage_steps == Some(0) {
            return bad(
                "curriculum.max_stage_steps".into(),
                "must be at least 1 when given".into(),
            );
        }
        if self.max_stage_steps.is_some_and(|m| m > MAX_TRAIN_STEPS) {
            return bad(
                "curriculum.max_stage_steps".into(),
                format!("must be at most {MAX_TRAIN_STEPS}"),
            );
        }
        if self.stages.len() > MAX_STAGES {
            return bad(
                "curriculum.stage".into(),
                format!("at most {MAX_STAGES} stages (got {})", self.stages.len()),
            );
        }
        let own = scenes
            .iter()
            .map(|s| s.limits.reach_tol_m)
            .fold(f64::INFINITY, f64::min);
        let last = self.last();
        let final_tol = self.stages[last].reach_tol_m.unwrap_or(own);
        let mut prev = f64::INFINITY;
        for (k, st) in self.stages.iter().enumerate() {
            let field = |f: &str| format!("curriculum.stage[{k}].{f}");
            match st.reach_tol_m {
                None if k < last => {
                    return bad(
                        field("reach_tol_m"),
                        "every stage but the last gives its reach tolerance".into(),
                    );
                }
                Some(t) if k == last && !(t.is_finite() && t > 0.0 && t <= own) => {
                    return bad(
                        field("reach_tol_m"),
                        format!(
                            "the final stage's tolerance must be above 0 and at most the scenes' reach_tol_m {own} (got {t})"
                        ),
                    );
                }
                Some(t) if k < last && !(t.is_finite() && t > final_tol && t < prev) => {
                    return bad(
                        field("reach_tol_m"),
                        format!(
                            "tolerances must decrease and stay above the final stage's {final_tol} (got {t} after {prev})"
                        ),
                    );
                }
                Some(t) => prev = t,
                None => {}
            }
            if !(st.obstacle_scale > 0.0 && st.obstacle_scale <= 1.0) {
                return bad(
                    field("obstacle_scale"),
                    format!("must be in (0, 1] (got {})", st.obstacle_scale),
                );
            }
            for s in scenes {
                st.reward.apply(&s.reward).map_err(|e| PpoError::Config {
                    field: field("reward"),
                    problem: e.to_string(),
                })?;
            }
            if let Some(cap) = &st.log_std_cap {
                let ok = (cap.len() == 1 || cap.len() == TIP_ACTION_DIM)
                    && cap.iter().all(|m| m.is_finite() || *m == f64::INFINITY);
                if !ok {
                    return bad(
                        field("log_std_cap"),
                        format!(
                            "give one cap or one per component of the tip increment (x, y, z), each a number or inf (got {cap:?})"
                        ),
                    );
                }
            }
            if st.target_draws == 0 {
                return bad(field("target_draws"), "must be at least 1".into());
            }
            if st.target_draws > MAX_TARGET_DRAWS {
                return bad(
                    field("target_draws"),
                    format!("must be at most {MAX_TARGET_DRAWS}"),
                );
            }
            if let Some(w) = &st.scene_weights {
                if w.len() != scenes.len() {
                    return bad(
                        field("scene_weights"),
                        format!(
                            "{} weights for {} scenes: give one per scene",
                            w.len(),
                            scenes.len()
                        ),
                    );
                }
                let ok = w.iter().all(|x| x.is_finite() && *x >= 0.0) && w.iter().any(|x| *x > 0.0);
                if !ok {
                    return bad(
                        field("scene_weights"),
                        format!("weights must be finite, at least 0 and not all 0 (got {w:?})"),
                    );
                }
            }
        }
        Ok(())
    }
}

/// A recipe with the scenes it names, loaded and with its reward terms applied: what a
/// training run needs.
#[derive(Debug, Clone)]
pub struct LoadedRecipe {
    /// The recipe as written.
    pub recipe: Recipe,
    /// The file it was read from (none when built in memory).
    pub file: Option<PathBuf>,
    /// The training scenes with the recipe's `[reward]` applied, in the order of `scenes`.
    pub scenes: Vec<Arc<Scenario>>,
}

impl Recipe {
    /// Parses recipe text; `path` names the file in errors.
    pub fn from_toml(text: &str, path: &Path) -> Result<Recipe, PpoError> {
        toml::from_str(text).map_err(|e| PpoError::Recipe {
            file: path.to_path_buf(),
            problem: e.to_string(),
        })
    }

    /// Reads and parses a recipe file.
    pub fn read(path: &Path) -> Result<Recipe, PpoError> {
        let text = std::fs::read_to_string(path).map_err(|source| PpoError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Recipe::from_toml(&text, path)
    }

    /// Reads a recipe file and everything it names, checked: the scenes (names, or paths
    /// relative to the recipe's directory), the PPO settings, the reward terms and the
    /// curriculum. The error names the file and the field.
    pub fn load(path: &Path) -> Result<LoadedRecipe, PpoError> {
        let recipe = Recipe::read(path)?;
        recipe
            .resolve(path.parent())
            .map(|mut l| {
                l.file = Some(path.to_path_buf());
                l
            })
            .map_err(|e| in_file(e, path))
    }

    /// Loads the scenes this recipe names (paths relative to `base`) and checks it.
    pub fn resolve(&self, base: Option<&Path>) -> Result<LoadedRecipe, PpoError> {
        self.resolve_with(base, |_| {})
    }

    /// [`Self::resolve`] with `edit` applied to each scene after loading and before the
    /// recipe's reward terms (research tools use it to train on modified scenes).
    pub fn resolve_with(
        &self,
        base: Option<&Path>,
        edit: impl Fn(&mut Scenario),
    ) -> Result<LoadedRecipe, PpoError> {
        if self.scenes.is_empty() {
            return Err(PpoError::Config {
                field: "scenes".into(),
                problem: "name at least one training scene".into(),
            });
        }
        let sets = crane_core::FieldSet::from_table(&self.scenario);
        let mut scenes = Vec::with_capacity(self.scenes.len());
        for spec in &self.scenes {
            let by_path = spec.ends_with(".toml") || spec.contains('/');
            let mut s = match base {
                Some(b) if by_path => Scenario::load_with(&b.join(spec), &sets)?,
                _ => Scenario::resolve_with(spec, &sets)?,
            };
            edit(&mut s);
            s.reward = self.reward.apply(&s.reward).map_err(|e| PpoError::Config {
                field: "reward".into(),
                problem: e.to_string(),
            })?;
            scenes.push(Arc::new(s));
        }
        mix_len(&scenes, self.layout)?;
        self.check(&scenes)?;
        Ok(LoadedRecipe {
            recipe: self.clone(),
            file: None,
            scenes,
        })
    }

    /// Checks the settings against the loaded `scenes`.
    fn check(&self, scenes: &[Arc<Scenario>]) -> Result<(), PpoError> {
        let bad = |field: &str, problem: &str| {
            Err(PpoError::Config {
                field: field.into(),
                problem: problem.into(),
            })
        };
        if self.steps == 0 {
            return bad("steps", "must be at least 1");
        }
        if self.steps > MAX_TRAIN_STEPS {
            return bad("steps", &format!("must be at most {MAX_TRAIN_STEPS}"));
        }
        if self.checkpoint_every == 0 {
            return bad("checkpoint_every", "must be at least 1");
        }
        if self.checkpoint_every > MAX_TRAIN_STEPS {
            return bad(
                "checkpoint_every",
                &format!("must be at most {MAX_TRAIN_STEPS}"),
            );
        }
        if self.validation_episodes > MAX_VALIDATION_EPISODES {
            return bad(
                "validation_episodes",
                &format!("must be at most {MAX_VALIDATION_EPISODES}"),
            );
        }
        self.ppo.config(0, 1).validate().map_err(|e| match e {
            PpoError::Config { field, problem } => PpoError::Config {
                field: format!("ppo.{field}"),
                problem,
            },
            other => other,
        })?;
        if let Some(c) = &self.curriculum {
            c.validate(scenes)?;
        }
        Ok(())
    }
}

/// Puts the recipe file's name in front of a field error.
fn in_file(e: PpoError, path: &Path) -> PpoError {
    match e {
        PpoError::Config { field, problem } => PpoError::Recipe {
            file: path.to_path_buf(),
            problem: format!("field `{field}`: {problem}"),
        },
        PpoError::Scenario(s) => PpoError::Recipe {
            file: path.to_path_buf(),
            problem: format!("field `scenes`: {s}"),
        },
        other => other,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Recipe, String> {
        Recipe::from_toml(text, Path::new("r.toml")).map_err(|e| e.to_string())
    }

    const MINIMAL: &str = "scenes = [\"loading_free\"]\nlayout = \"paper\"\nsteps = 4096\n";

    #[test]
    fn a_minimal_recipe_takes_the_defaults() {
        let r = parse(MINIMAL).unwrap();
        assert_eq!(r.ppo.0, PpoConfig::default());
        assert_eq!((r.checkpoint_every, r.validation_episodes), (50_000, 50));
        assert!(r.curriculum.is_none() && r.reward.is_empty());
        r.resolve(None).unwrap();
    }

    #[test]
    fn unknown_fields_and_run_options_are_refused_by_name() {
        for (extra, want) in [
            ("stepz = 1\n", "stepz"),
            ("[ppo]\nseed = 3\n", "--seed"),
            ("[ppo]\nthreads = 3\n", "--threads"),
            ("[ppo]\nn_envz = 3\n", "n_envz"),
            ("[reward]\np9 = 1.0\n", "p9"),
            (
                "[curriculum]\n[[curriculum.stage]]\nreach_tol = 1.0\n",
                "reach_tol",
            ),
        ] {
            let e = parse(&format!("{MINIMAL}{extra}")).unwrap_err();
            assert!(e.contains("r.toml") && e.contains(want), "{extra}: {e}");
        }
    }

    #[test]
    fn sizes_past_their_bounds_are_refused_with_their_field() {
        let check = |text: &str, want: &str| {
            let r = parse(text).unwrap();
            let e = r.resolve(None).unwrap_err().to_string();
            assert!(e.contains(&format!("`{want}`")), "{text}: {e}");
            assert!(e.contains("at most"), "{text}: {e}");
        };
        let head = "scenes = [\"loading_free\"]\nlayout = \"paper\"\n";
        check(&format!("{head}steps = 10000000001\n"), "steps");
        check(
            &format!("{head}steps = 4096\ncheckpoint_every = 10000000001\n"),
            "checkpoint_every",
        );
        check(
            &format!("{head}steps = 4096\nvalidation_episodes = 100001\n"),
            "validation_episodes",
        );
        for (ppo, field) in [
            (
                "n_envs = 8192\nn_steps = 8192\nminibatch_size = 64",
                "ppo.n_envs",
            ),
            ("n_steps = 20000000", "ppo.n_steps"),
            ("n_epochs = 1001", "ppo.n_epochs"),
            ("hidden = [64, 100000]", "ppo.hidden"),
        ] {
            check(&format!("{head}steps = 4096\n[ppo]\n{ppo}\n"), field);
        }
        let st = "[curriculum]\nmin_episodes = 2000000\n[[curriculum.stage]]\n";
        check(&format!("{MINIMAL}{st}"), "curriculum.min_episodes");
        let st = "[[curriculum.stage]]\ntarget_draws = 10001\n";
        check(
            &format!("{MINIMAL}[curriculum]\n{st}"),
            "curriculum.stage[0].target_draws",
        );
        // The largest accepted values still load.
        let r = parse(&format!(
            "{head}steps = 10000000000\nvalidation_episodes = 100000\n"
        ))
        .unwrap();
        r.resolve(None).unwrap();
    }

    #[test]
    fn bad_values_are_refused_with_their_field() {
        let check = |extra: &str, want: &str| {
            let r = parse(&format!("{MINIMAL}{extra}")).unwrap();
            let e = r.resolve(None).unwrap_err().to_string();
            assert!(e.contains(want), "{extra}: {e}");
        };
        check("[ppo]\nn_steps = 2047\n", "ppo.n_steps");
        check("[reward]\np4 = 5.0\n", "reward");
        let stages = |s: &str| format!("[curriculum]\n{s}");
        check(&stages("stage = []\n"), "curriculum.stage");
        check(
            &stages(
                "[[curriculum.stage]]\nreach_tol_m = 1.0\n[[curriculum.stage]]\nreach_tol_m = 2.0\n[[curriculum.stage]]\n",
            ),
            "curriculum.stage[1].reach_tol_m",
        );
        check(
            &stages("[[curriculum.stage]]\n[[curriculum.stage]]\n"),
            "curriculum.stage[0].reach_tol_m",
        );
        check(
            &stages("[[curriculum.stage]]\nreach_tol_m = 0.5\n"),
            "curriculum.stage[0].reach_tol_m",
        );
        check(
            &stages("[[curriculum.stage]]\nobstacle_scale = 0.0\n"),
            "obstacle_scale",
        );
        check(
            &stages("[[curriculum.stage]]\nlog_std_cap = [1.0, 2.0]\n"),
            "log_std_cap",
        );
        check(
            &stages("[[curriculum.stage]]\nscene_weights = [1.0, 1.0]\n"),
            "scene_weights",
        );
        check(
            &stages("[[curriculum.stage]]\ntarget_draws = 0\n"),
            "target_draws",
        );
        check(
            &stages("[[curriculum.stage]]\nreward = { p2 = 1.0 }\n"),
            "curriculum.stage[0].reward",
        );
    }

    #[test]
    fn a_resolved_recipe_reads_back_as_itself() {
        let text = format!(
            "{MINIMAL}[ppo]\nn_envs = 4\n[reward]\np2 = -0.3\n[curriculum]\nmax_stage_steps = 10\n\
             [[curriculum.stage]]\nreach_tol_m = 1.0\nobstacle_scale = 0.5\n\
             [[curriculum.stage]]\nlog_std_cap = [-1.0, -1.0, inf]\ntarget_draws = 2\nreward = {{ p4 = -200.0 }}\n"
        );
        let r = parse(&text).unwrap();
        let back = parse(&toml::to_string(&r).unwrap()).unwrap();
        assert_eq!(back, r);
        let l = r.resolve(None).unwrap();
        assert_eq!(l.scenes[0].reward.p2, -0.3);
        let c = r.curriculum.as_ref().unwrap();
        assert_eq!(c.tol(0, &l.scenes[0]), 1.0);
        assert_eq!(c.tol(1, &l.scenes[0]), l.scenes[0].limits.reach_tol_m);
        assert_eq!(c.stage(1).target_draws, 2);
        assert_eq!(c.stage(7), c.stage(1));
    }
}
