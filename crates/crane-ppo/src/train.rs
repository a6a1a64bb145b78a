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

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use crane_core::Scenario;
use serde::{Deserialize, Serialize};

use crate::checkpoint::{Checkpoint, Progress, Provenance, last_checkpoint, write_atomic};
use crate::config::PpoConfig;
use crate::crane::CraneEnv;
use crate::curve::{CurveRow, LearningCurve};
use crate::error::PpoError;
use crate::layout::{EnvInfo, LayoutInfo};
use crate::recipe::{Curriculum, LoadedRecipe, Recipe};
use crate::select::{Selection, select_model};
use crate::stages::{StageRecord, StageTracker};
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
    /// Wall time from the start of the training loop to the model written: the loop, the
    /// last checkpoint and the model selection (s; absent in runs that did not record it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub total_wall_s: Option<f64>,
    /// Environment steps per second, network included.
    pub train_steps_per_s: f64,
    /// Time collecting rollouts (s).
    pub rollout_s: f64,
    /// Of the rollouts, the time stepping the environments (s; 0 in runs that did not
    /// record it).
    #[serde(default)]
    pub rollout_env_s: f64,
    /// Time in the PPO updates (s).
    pub update_s: f64,
    /// Of the updates, the time in the optimiser's steps (s; 0 in runs that did not
    /// record it).
    #[serde(default)]
    pub update_optim_s: f64,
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
/// the policy's log std from the next rollout on.
fn apply_stage(trainer: &mut Trainer<CraneEnv>, c: &Curriculum, k: usize, first: &Scenario) {
    let st = c.stage(k);
    trainer.set_log_std_cap(st.log_std_cap.as_deref());
    trainer.envs_mut().for_each(|e| stage_env(e, c, k, first));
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

/// The trainer's checkpoint with the curriculum's state in its run state.
fn run_checkpoint(
    trainer: &Trainer<CraneEnv>,
    stages: &StageTracker,
) -> Result<Checkpoint, PpoError> {
    let mut c = trainer.checkpoint()?;
    if let Some(st) = c.run_state.as_mut() {
        st.stage_window = stages.window();
        st.stage_start = stages.start();
        st.stages = stages.begun().to_vec();
    }
    Ok(c)
}

/// The step this invocation stops at, or why the options cannot run `r`.
fn check_options(r: &Recipe, opts: &RunOptions) -> Result<u64, PpoError> {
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
    if opts.out.join("model.ppo").exists() && !opts.force && opts.resume.is_none() {
        return Err(PpoError::Config {
            field: "out".into(),
            problem: format!(
                "{} already holds a model; use --force to overwrite or --resume to continue",
                opts.out.display()
            ),
        });
    }
    Ok(stop)
}

/// A run's trainer, learning curve so far and curriculum state: a new run's, or the run
/// continued from the checkpoint `opts.resume` names (which must be of the same recipe,
/// seed and layout).
fn open_run(
    recipe: &LoadedRecipe,
    opts: &RunOptions,
    layout: &LayoutInfo,
    env_info: &EnvInfo,
    on: &mut dyn FnMut(TrainEvent<'_>),
) -> Result<(Trainer<CraneEnv>, LearningCurve, StageTracker), PpoError> {
    let r = &recipe.recipe;
    let mix = &recipe.scenes;
    let Some(given) = &opts.resume else {
        let cfg = r.ppo.config(opts.seed, opts.threads);
        let envs = CraneEnv::many_mix(mix, r.layout, cfg.n_envs)?;
        let provenance = Provenance {
            env: Some(env_info.clone()),
            recipe: Some(r.clone()),
        };
        let trainer = Trainer::new(cfg, envs, layout.clone(), provenance)?;
        let stages = StageTracker::new(trainer.stage(), 0, Vec::new(), Vec::new());
        return Ok((trainer, LearningCurve::default(), stages));
    };
    let (path, mut ckpt, refused) = if given.is_dir() {
        let f = last_checkpoint(given)?;
        (f.path, f.checkpoint, f.refused)
    } else {
        (given.clone(), Checkpoint::load(given)?, Vec::new())
    };
    on(TrainEvent::Resumed {
        from: &path,
        refused: &refused,
    });
    ckpt.expect_layout(layout, &path)?;
    let refuse = |problem: String| PpoError::Config {
        field: "resume".into(),
        problem: format!("{}{problem}", path.display()),
    };
    match &ckpt.meta.recipe {
        None => {
            return Err(refuse(
                " holds no recipe (written by an older version); start the run anew".into(),
            ));
        }
        Some(was) if was != r => {
            return Err(refuse(
                " was trained with another recipe than the one given".into(),
            ));
        }
        Some(_) => {}
    }
    if ckpt.meta.config.seed != opts.seed {
        return Err(refuse(format!(
            " was trained with seed {}, not {}",
            ckpt.meta.config.seed, opts.seed
        )));
    }
    ckpt.meta.config.threads = opts.threads;
    let saved = ckpt.run_state.clone();
    let envs = CraneEnv::many_mix(mix, r.layout, ckpt.meta.config.n_envs)?;
    let done = ckpt.meta.progress.steps_done;
    let first = &mix[0];
    let mut prepare = |e: &mut CraneEnv, k: u32| {
        if let Some(c) = &r.curriculum {
            stage_env(e, c, k as usize, first);
        }
    };
    let trainer =
        Trainer::resume(ckpt, envs, &mut prepare).map_err(|e| refuse(format!(": {e}")))?;
    let curve_path = opts.out.join("learning_curve.csv");
    let mut curve = if curve_path.exists() {
        let text = std::fs::read_to_string(&curve_path).map_err(io(&curve_path))?;
        LearningCurve::from_csv(&text, &curve_path)?
    } else {
        LearningCurve::default()
    };
    curve.rows.retain(|row| row.steps <= done);
    let stages = match saved {
        Some(st) => StageTracker::new(trainer.stage(), st.stage_start, st.stage_window, st.stages),
        None => StageTracker::new(trainer.stage(), done, Vec::new(), Vec::new()),
    };
    Ok((trainer, curve, stages))
}

/// Where the training loop's wall time went (s).
#[derive(Debug, Clone, Copy, Default)]
struct Timings {
    rollout_s: f64,
    env_s: f64,
    update_s: f64,
    optim_s: f64,
    checkpoint_s: f64,
    checkpoints: u32,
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
    let stop = check_options(r, opts)?;
    let layout = r.layout.info(&first);
    let env_info = EnvInfo::of_mix(mix, r.layout);
    let (mut trainer, mut curve, mut stages) = open_run(recipe, opts, &layout, &env_info, on)?;
    let curve_path = opts.out.join("learning_curve.csv");
    let ckpt_dir = opts.out.join("checkpoints");
    std::fs::create_dir_all(&ckpt_dir).map_err(io(&ckpt_dir))?;
    let every = r.checkpoint_every;
    let start_steps = trainer.steps_done();
    let t0 = Instant::now();
    let mut next_ckpt = (start_steps / every + 1) * every;
    let mut time = Timings::default();
    if let Some(c) = &r.curriculum {
        apply_stage(&mut trainer, c, stages.stage() as usize, &first);
    }
    while trainer.steps_done() < stop {
        let it = trainer.iterate(r.steps)?;
        time.rollout_s += it.rollout_s;
        time.env_s += it.env_s;
        time.update_s += it.update_s;
        time.optim_s += it.optim_s;
        if let Some(c) = &r.curriculum {
            let ended = it.episodes.iter().map(|ep| ep.success);
            if let Some(row) = stages.observe(c, ended, it.steps_done, &first) {
                trainer.set_stage(row.stage);
                apply_stage(&mut trainer, c, row.stage as usize, &first);
                on(TrainEvent::Stage(&row));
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
            run_checkpoint(&trainer, &stages)?.save(&path)?;
            time.checkpoint_s += tc.elapsed().as_secs_f64();
            time.checkpoints += 1;
            on(TrainEvent::Checkpoint(&path));
            next_ckpt += every;
        }
    }
    let wall_s = t0.elapsed().as_secs_f64();
    let steps = trainer.steps_done() - start_steps;
    let last_path = ckpt_dir.join(format!("step_{}.ppo", trainer.steps_done()));
    run_checkpoint(&trainer, &stages)?.save(&last_path)?;
    let model_path = opts.out.join("model.ppo");
    let selection = if r.validation_episodes > 0 {
        let sel = select_model(
            &ckpt_dir,
            trainer.steps_done(),
            mix,
            r.validation_episodes,
            opts.threads,
            &model_path,
            &mut |checkpoints| on(TrainEvent::Selecting { checkpoints }),
        )?;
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
        total_wall_s: Some(t0.elapsed().as_secs_f64()),
        train_steps_per_s: steps as f64 / wall_s.max(1e-9),
        rollout_s: time.rollout_s,
        rollout_env_s: time.env_s,
        update_s: time.update_s,
        update_optim_s: time.optim_s,
        checkpoint_s: time.checkpoint_s,
        checkpoints: time.checkpoints,
        config: trainer.config().clone(),
        env: env_info,
        stages: stages.begun().to_vec(),
        selection,
        recipe: r.clone(),
    };
    let text = toml::to_string(&record).map_err(|e| PpoError::codec("run.toml", e))?;
    write_atomic(&opts.out.join("run.toml"), text.as_bytes())?;
    Ok(RunSummary {
        record,
        last: curve.rows.last().copied(),
    })
}
