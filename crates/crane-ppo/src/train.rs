//! A training run of a recipe: the curriculum's stage loop, checkpoints, the learning curve,
//! model selection on validation targets and the run's record.
//!
//! [`train`] writes into the output directory: `model.ppo` (the chosen policy),
//! `checkpoints/step_<N>.ppo` (every `checkpoint_every` steps, with the optimiser state
//! and the run state, so that a run killed at any moment resumes from its newest
//! checkpoint to the same result: [`crate::resume`]), `learning_curve.csv` (steps, mean_return, success_rate,
//! mean_episode_length over the last 100 training episodes; rewritten atomically after
//! every iteration) and `run.toml` (a [`RunRecord`]: the resolved recipe, the seed, the
//! configuration, the stages, the selection, wall time and speed). It reports progress
//! through a callback and prints nothing.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use crane_core::Scenario;
use serde::{Deserialize, Serialize};

use crate::PpoError;
use crate::checkpoint::{Checkpoint, FORMAT_VERSION, Progress, Provenance, write_atomic};
use crate::config::PpoConfig;
use crate::crane::{CraneEnv, EnvInfo};
use crate::curve::{CurveRow, LearningCurve};
use crate::recipe::{Curriculum, LoadedRecipe, Recipe};
use crate::resume::RunState;
use crate::select::{VALIDATION_SEED, checkpoints_in, select};
use crate::trainer::{IterationStats, Trainer};

/// The options of one run that are not the recipe's: they do not change what is learned,
/// except `seed` (the run's seed) and `steps` (a shorter or longer run for quick tries).
#[derive(Debug, Clone, PartialEq)]
pub struct RunOptions {
    /// The run's master seed.
    pub seed: u64,
    /// The output directory.
    pub out: PathBuf,
    /// Threads stepping the environments and validating checkpoints (does not change the
    /// results).
    pub threads: usize,
    /// Continue the run exactly from a checkpoint of the same recipe and seed: a
    /// checkpoint file, or a run directory, whose newest complete checkpoint is taken
    /// ([`last_checkpoint`]).
    pub resume: Option<PathBuf>,
    /// Stop after this many steps in total, before the recipe's `steps` (a quick try): the
    /// run is a prefix of the recipe's, with the same learning-rate schedule.
    pub stop_at: Option<u64>,
    /// Write into an output directory that already holds a model.
    pub force: bool,
}

/// What [`train`] reports while it runs.
#[derive(Debug)]
pub enum TrainEvent<'a> {
    /// A rollout and its update are done.
    Iteration {
        /// The iteration's statistics.
        stats: &'a IterationStats,
        /// The steps this run goes to.
        total: u64,
        /// Environment steps per second since this invocation started.
        steps_per_s: f64,
    },
    /// The curriculum moved to a stage.
    Stage(&'a StageRecord),
    /// A checkpoint was written.
    Checkpoint(&'a Path),
    /// The run resumes from this checkpoint; the newer ones listed were refused (why).
    Resumed {
        /// The checkpoint.
        from: &'a Path,
        /// Newer checkpoints that could not be used, newest first.
        refused: &'a [(PathBuf, String)],
    },
    /// Model selection starts on this many checkpoints.
    Selecting {
        /// Checkpoints to validate.
        checkpoints: usize,
    },
    /// The model was chosen.
    Selected(&'a Selection),
}

/// How a curriculum stage began.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StageEnd {
    /// The previous stage's success rate reached `advance_success`.
    Success,
    /// The previous stage reached `max_stage_steps`.
    Steps,
}

/// The start of a curriculum stage in a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageRecord {
    /// The stage (0-based; stage 0 starts at step 0 and is not recorded).
    pub stage: u32,
    /// Its reach tolerance in the first training scene (m).
    pub reach_tol_m: f64,
    /// The training step it began at.
    pub from_step: u64,
    /// Why the previous stage ended.
    pub by: StageEnd,
}

/// One checkpoint's validation in the model selection.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CandidateRecord {
    /// Training steps behind the checkpoint.
    pub steps: u64,
    /// Validation success per training scene, in the recipe's order.
    pub success: Vec<f64>,
}

/// The model selection of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Selection {
    /// Steps of the chosen checkpoint.
    pub chosen_steps: u64,
    /// Mean validation success of the chosen checkpoint over the scenes.
    pub chosen_success: f64,
    /// Wall time of the selection (s).
    pub wall_s: f64,
    /// Validation targets per scene.
    pub validation_episodes: u32,
    /// The first validation seed (hexadecimal).
    pub validation_seed: String,
    /// The scenes validated on.
    pub scenes: Vec<String>,
    /// Every checkpoint's validation.
    pub candidates: Vec<CandidateRecord>,
}

/// `run.toml`: what a run was and what it did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunRecord {
    /// The recipe file as given (none: a recipe built in memory).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recipe_file: Option<String>,
    /// The run's seed.
    pub seed: u64,
    /// Threads (do not change the results).
    pub threads: usize,
    /// Where the run was asked to stop before the recipe's `steps` (`--steps`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stopped_at: Option<u64>,
    /// The checkpoint this invocation resumed from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub resumed_from: Option<String>,
    /// Steps trained in this invocation.
    pub steps_this_run: u64,
    /// Wall time of the training loop (s).
    pub wall_s: f64,
    /// Environment steps per second, network included.
    pub train_steps_per_s: f64,
    /// Time collecting rollouts (s).
    pub rollout_s: f64,
    /// Time in the PPO updates (s).
    pub update_s: f64,
    /// Time writing checkpoints, the run state included (s).
    pub checkpoint_s: f64,
    /// Checkpoints written in this invocation.
    pub checkpoints: u32,
    /// The resolved PPO configuration.
    pub config: PpoConfig,
    /// The training environment.
    pub env: EnvInfo,
    /// The curriculum stages entered so far (by a resumed run too).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub stages: Vec<StageRecord>,
    /// The model selection (none: the final policy is the model).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub selection: Option<Selection>,
    /// The recipe.
    pub recipe: Recipe,
}

/// What a finished run reports.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    /// The run's record, as written to `run.toml`.
    pub record: RunRecord,
    /// The final curve point.
    pub last: Option<CurveRow>,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> PpoError + use<> {
    let path = path.to_path_buf();
    move |source| PpoError::Io { path, source }
}

/// Sets curriculum stage `k` (reach tolerance, obstacle heights, reward terms, target
/// draws, scene shares) on every environment from their next episodes on, and its cap on
/// the policy's log std from the next rollout on; returns the stage's tolerance in the
/// first scene.
fn apply_stage(trainer: &mut Trainer<CraneEnv>, c: &Curriculum, k: usize, first: &Scenario) -> f64 {
    let st = c.stage(k);
    trainer.set_log_std_cap(st.log_std_cap.as_deref());
    trainer.envs_mut().for_each(|e| stage_env(e, c, k, first));
    c.tol(k, first)
}

/// Puts one environment in stage `k` of `c` (for its next episodes).
fn stage_env(e: &mut CraneEnv, c: &Curriculum, k: usize, first: &Scenario) {
    let st = c.stage(k);
    e.set_scene_weights(st.scene_weights.as_deref());
    e.set_target_draws(st.target_draws);
    e.set_reach_tol(c.tol(k, first));
    e.set_stage_reward(&st.reward)
        .expect("the stage's reward terms were checked by Curriculum::validate");
    e.set_obstacle_scale(st.obstacle_scale);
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
    let mut files: Vec<(u64, PathBuf)> = std::fs::read_dir(&dir)
        .map_err(io(&dir))?
        .flatten()
        .map(|e| e.path())
        .filter_map(|p| checkpoint_step(&p).map(|k| (k, p)))
        .collect();
    files.sort();
    let mut refused = Vec::new();
    for (_, path) in files.into_iter().rev() {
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

/// The trainer's checkpoint with the curriculum's state in its run state.
fn run_checkpoint(
    trainer: &Trainer<CraneEnv>,
    window: &VecDeque<bool>,
    stage_start: u64,
    stages: &[StageRecord],
) -> Result<Checkpoint, PpoError> {
    let mut c = trainer.checkpoint()?;
    if let Some(st) = c.run_state.as_mut() {
        st.stage_window = window.iter().copied().collect();
        st.stage_start = stage_start;
        st.stages = stages.to_vec();
    }
    Ok(c)
}

/// Trains `recipe` as `opts` say, reporting through `on`.
pub fn train(
    recipe: &LoadedRecipe,
    opts: &RunOptions,
    on: &mut dyn FnMut(TrainEvent<'_>),
) -> Result<RunSummary, PpoError> {
    let r = &recipe.recipe;
    let mix = &recipe.scenes;
    let first = Arc::clone(&mix[0]);
    if opts.threads == 0 {
        return Err(PpoError::Config {
            field: "threads".into(),
            problem: "must be at least 1".into(),
        });
    }
    let total = r.steps;
    let stop = opts.stop_at.unwrap_or(total);
    if !(1..=total).contains(&stop) {
        return Err(PpoError::Config {
            field: "steps".into(),
            problem: format!("must be in 1..={total}, the recipe's steps (got {stop})"),
        });
    }
    let model_path = opts.out.join("model.ppo");
    if model_path.exists() && !opts.force && opts.resume.is_none() {
        return Err(PpoError::Config {
            field: "out".into(),
            problem: format!(
                "{} already holds a model; use --force to overwrite or --resume to continue",
                opts.out.display()
            ),
        });
    }
    let layout = r.layout.info(&first);
    let env_info = EnvInfo::of_mix(mix, r.layout);
    let curve_path = opts.out.join("learning_curve.csv");
    let mut restored: Option<RunState> = None;
    let (mut trainer, mut curve) = match &opts.resume {
        Some(given) => {
            let (path, ckpt, refused) = if given.is_dir() {
                let f = last_checkpoint(given)?;
                (f.path, f.checkpoint, f.refused)
            } else {
                (given.clone(), Checkpoint::load(given)?, Vec::new())
            };
            on(TrainEvent::Resumed {
                from: &path,
                refused: &refused,
            });
            let path = &path;
            ckpt.expect_layout(&layout, path)?;
            let refuse = |problem: String| {
                Err(PpoError::Config {
                    field: "resume".into(),
                    problem,
                })
            };
            match &ckpt.meta.recipe {
                None => {
                    return refuse(format!(
                        "{} holds no recipe (written by an older version); start the run anew",
                        path.display()
                    ));
                }
                Some(was) if was != r => {
                    return refuse(format!(
                        "{} was trained with another recipe than the one given",
                        path.display()
                    ));
                }
                Some(_) => {}
            }
            if ckpt.meta.config.seed != opts.seed {
                return refuse(format!(
                    "{} was trained with seed {}, not {}",
                    path.display(),
                    ckpt.meta.config.seed,
                    opts.seed
                ));
            }
            let mut ckpt = ckpt;
            ckpt.meta.config.threads = opts.threads;
            restored.clone_from(&ckpt.run_state);
            let envs = CraneEnv::many_mix(mix, r.layout, ckpt.meta.config.n_envs)?;
            let done = ckpt.meta.progress.steps_done;
            let mut prepare = |e: &mut CraneEnv, k: u32| {
                if let Some(c) = &r.curriculum {
                    stage_env(e, c, k as usize, &first);
                }
            };
            let trainer =
                Trainer::resume(ckpt, envs, &mut prepare).map_err(|e| PpoError::Config {
                    field: "resume".into(),
                    problem: format!("{}: {e}", path.display()),
                })?;
            let mut curve = if curve_path.exists() {
                let text = std::fs::read_to_string(&curve_path).map_err(io(&curve_path))?;
                LearningCurve::from_csv(&text, &curve_path)?
            } else {
                LearningCurve::default()
            };
            curve.rows.retain(|row| row.steps <= done);
            (trainer, curve)
        }
        None => {
            let cfg = r.ppo.config(opts.seed, opts.threads);
            let envs = CraneEnv::many_mix(mix, r.layout, cfg.n_envs)?;
            let provenance = Provenance {
                env: Some(env_info.clone()),
                recipe: Some(r.clone()),
            };
            (
                Trainer::new(cfg, envs, layout, provenance)?,
                LearningCurve::default(),
            )
        }
    };
    let ckpt_dir = opts.out.join("checkpoints");
    std::fs::create_dir_all(&ckpt_dir).map_err(io(&ckpt_dir))?;
    let every = r.checkpoint_every;
    let start_steps = trainer.steps_done();
    let t0 = Instant::now();
    let mut next_ckpt = (start_steps / every + 1) * every;
    let (mut rollout_s, mut update_s, mut checkpoint_s) = (0.0, 0.0, 0.0);
    let mut checkpoints = 0u32;
    let mut stage = trainer.stage() as usize;
    // Successes of the current stage's latest episodes (a window of `min_episodes`), the
    // stages begun and the step the current one began at: a resumed run's as saved.
    let (mut window, mut stages, mut stage_start) = match restored {
        Some(st) => (VecDeque::from(st.stage_window), st.stages, st.stage_start),
        None => (VecDeque::new(), Vec::new(), start_steps),
    };
    if let Some(c) = &r.curriculum {
        apply_stage(&mut trainer, c, stage, &first);
    }
    while trainer.steps_done() < stop {
        let it = trainer.iterate(total)?;
        rollout_s += it.rollout_s;
        update_s += it.update_s;
        if let Some(c) = &r.curriculum
            && stage < c.last()
        {
            let cap = c.min_episodes as usize;
            for ep in &it.episodes {
                if window.len() == cap {
                    window.pop_front();
                }
                window.push_back(ep.success);
            }
            let wins = window.iter().filter(|&&w| w).count();
            let succeeded = window.len() == cap && wins as f64 >= c.advance_success * cap as f64;
            let timed_out = c
                .max_stage_steps
                .is_some_and(|m| it.steps_done >= stage_start + m);
            if succeeded || timed_out {
                stage_start = it.steps_done;
                stage += 1;
                trainer.set_stage(stage as u32);
                let tol = apply_stage(&mut trainer, c, stage, &first);
                let row = StageRecord {
                    stage: stage as u32,
                    reach_tol_m: tol,
                    from_step: it.steps_done,
                    by: if succeeded {
                        StageEnd::Success
                    } else {
                        StageEnd::Steps
                    },
                };
                on(TrainEvent::Stage(&row));
                stages.push(row);
                window.clear();
            }
        }
        curve.push(CurveRow {
            steps: it.steps_done,
            mean_return: it.mean_return,
            success_rate: it.success_rate,
            mean_episode_length: it.mean_episode_length,
        });
        curve.write(&curve_path)?;
        let steps_per_s = (it.steps_done - start_steps) as f64 / t0.elapsed().as_secs_f64();
        on(TrainEvent::Iteration {
            stats: &it,
            total: stop,
            steps_per_s,
        });
        if it.steps_done >= next_ckpt {
            let path = ckpt_dir.join(format!("step_{}.ppo", it.steps_done));
            let tc = Instant::now();
            run_checkpoint(&trainer, &window, stage_start, &stages)?.save(&path)?;
            checkpoint_s += tc.elapsed().as_secs_f64();
            checkpoints += 1;
            on(TrainEvent::Checkpoint(&path));
            next_ckpt += every;
        }
    }
    let wall_s = t0.elapsed().as_secs_f64();
    let steps = trainer.steps_done() - start_steps;
    let steps_per_s = steps as f64 / wall_s.max(1e-9);
    let last_path = ckpt_dir.join(format!("step_{}.ppo", trainer.steps_done()));
    run_checkpoint(&trainer, &window, stage_start, &stages)?.save(&last_path)?;
    let selection = if r.validation_episodes > 0 {
        let t_sel = Instant::now();
        let paths = checkpoints_in(&ckpt_dir, trainer.steps_done())?;
        on(TrainEvent::Selecting {
            checkpoints: paths.len(),
        });
        let (cands, best) = select(&paths, mix, r.validation_episodes, opts.threads)?;
        let chosen = &cands[best];
        let ckpt = Checkpoint::load(&chosen.path)?;
        let chosen_progress = ckpt.meta.progress.clone();
        crate::policy::Policy::from_checkpoint(ckpt)?
            .to_checkpoint(chosen_progress)?
            .save(&model_path)?;
        let sel = Selection {
            chosen_steps: chosen.steps,
            chosen_success: chosen.validation.mean(),
            wall_s: t_sel.elapsed().as_secs_f64(),
            validation_episodes: r.validation_episodes,
            validation_seed: format!("{VALIDATION_SEED:#x}"),
            scenes: mix.iter().map(|s| s.name.clone()).collect(),
            candidates: cands
                .iter()
                .map(|c| CandidateRecord {
                    steps: c.steps,
                    success: c.validation.success.clone(),
                })
                .collect(),
        };
        on(TrainEvent::Selected(&sel));
        Some(sel)
    } else {
        let progress = Progress {
            steps_done: trainer.steps_done(),
            stage: trainer.stage(),
            ..Progress::default()
        };
        trainer
            .policy()
            .to_checkpoint(progress)?
            .save(&model_path)?;
        None
    };
    let record = RunRecord {
        recipe_file: recipe.file.as_ref().map(|f| f.display().to_string()),
        seed: opts.seed,
        threads: opts.threads,
        stopped_at: opts.stop_at,
        resumed_from: opts.resume.as_ref().map(|p| p.display().to_string()),
        steps_this_run: steps,
        wall_s,
        train_steps_per_s: steps_per_s,
        rollout_s,
        update_s,
        checkpoint_s,
        checkpoints,
        config: trainer.config().clone(),
        env: env_info,
        stages,
        selection,
        recipe: r.clone(),
    };
    let text =
        toml::to_string(&record).map_err(|e| PpoError::Checkpoint(format!("run.toml: {e}")))?;
    write_atomic(&opts.out.join("run.toml"), text.as_bytes())?;
    Ok(RunSummary {
        record,
        last: curve.rows.last().copied(),
    })
}
