//! The `train-ppo` command line: train a PPO policy on a crane scenario.
//!
//! Writes into `--out`: `model.ppo` (the final policy), `checkpoints/step_<N>.ppo` (every
//! `--checkpoint-every` steps, with the optimiser state, for `--resume`),
//! `learning_curve.csv` (steps, mean_return, success_rate, mean_episode_length over the
//! last 100 training episodes; rewritten atomically after every iteration) and `run.toml`
//! (the command, the resolved configuration, the environment, wall time and speed). It
//! ends by printing `train_steps_per_s <value>`.
#![allow(clippy::print_stdout, clippy::print_stderr)]

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Instant;

use clap::Parser;
use crane_core::Scenario;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::checkpoint::{Checkpoint, write_atomic};
use crate::config::PpoConfig;
use crate::crane::{
    CraneEnv, Curriculum, NearTargets, ObsLayout, PpoScenarioConfig, SceneWeights, StageLogStd,
    StageReward, mix_info, mix_len,
};
use crate::curve::{CurveRow, LearningCurve};
use crate::select::{VALIDATION_SEED, checkpoints_in, select};
use crate::trainer::Trainer;
use crate::{PpoError, Progress};

/// Train a PPO lift-path policy on a crane scenario (paper: Xiao et al., sections 2-3).
#[derive(Debug, Clone, Parser)]
#[command(name = "train-ppo", version, about)]
pub struct Args {
    /// Scenario: a shipped set name (`loading_lidar`, `loading_free`, ...) or a TOML path.
    /// Several, comma-separated or repeated, train on a mix: each episode draws one of
    /// them; the first one's `[planners.ppo]` settings apply.
    #[arg(long, required = true, value_delimiter = ',')]
    pub scenario: Vec<String>,
    /// Environment steps to train for in total (a resumed run counts the steps done).
    #[arg(long, default_value_t = 1_000_000)]
    pub steps: u64,
    /// Master seed of the run.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output directory.
    #[arg(long, default_value = "ppo-run")]
    pub out: PathBuf,
    /// Observation layout: `paper` (Table 1) or `extended`.
    #[arg(long, default_value = "paper", value_parser = parse_layout)]
    pub layout: ObsLayout,
    /// Threads stepping the environments (does not change the results).
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Continue from a checkpoint (its configuration is used; `--threads` may differ).
    #[arg(long)]
    pub resume: Option<PathBuf>,
    /// Write into an output directory that already holds a model.
    #[arg(long)]
    pub force: bool,
    /// Steps between checkpoints.
    #[arg(long, default_value_t = 50_000)]
    pub checkpoint_every: u64,
    /// Validation targets per training scene for choosing the model: every checkpoint's
    /// deterministic policy runs on this many targets drawn with validation seeds (not
    /// the scenes' evaluation seeds) and the best becomes `model.ppo`; 0 keeps the
    /// final policy.
    #[arg(long, default_value_t = 50)]
    pub validation_episodes: u32,
    /// No progress bar (a line per 10 % instead).
    #[arg(long)]
    pub quiet: bool,
    /// Environments stepped in parallel.
    #[arg(long, default_value_t = 8)]
    pub n_envs: usize,
    /// Steps per rollout, over all environments.
    #[arg(long, default_value_t = 2048)]
    pub n_steps: usize,
    /// Optimisation epochs per rollout.
    #[arg(long, default_value_t = 10)]
    pub n_epochs: usize,
    /// Minibatch size.
    #[arg(long, default_value_t = 64)]
    pub minibatch_size: usize,
    /// Adam learning rate.
    #[arg(long, default_value_t = 3e-4)]
    pub learning_rate: f64,
    /// Anneal the learning rate linearly to 0 (also on when the scenario's
    /// `[planners.ppo] anneal_lr` is true).
    #[arg(long)]
    pub anneal_lr: bool,
    /// Discount factor (default: the scenario's `[planners.ppo] gamma`, else 0.99).
    #[arg(long)]
    pub gamma: Option<f64>,
    /// GAE lambda.
    #[arg(long, default_value_t = 0.95)]
    pub gae_lambda: f64,
    /// PPO clip range.
    #[arg(long, default_value_t = 0.2)]
    pub clip_coef: f64,
    /// Value-loss weight.
    #[arg(long, default_value_t = 0.5)]
    pub vf_coef: f64,
    /// Entropy-bonus weight.
    #[arg(long, default_value_t = 0.0)]
    pub ent_coef: f64,
    /// Global gradient-norm limit.
    #[arg(long, default_value_t = 0.5)]
    pub max_grad_norm: f64,
    /// Initial log standard deviation of the Gaussian policy (default: the scenario's
    /// `[planners.ppo] init_log_std`, else 0).
    #[arg(long, allow_hyphen_values = true)]
    pub init_log_std: Option<f64>,
    /// Hidden layer widths of the actor and of the critic, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "64,64")]
    pub hidden: Vec<usize>,
    /// Stop an update early above this approximate KL.
    #[arg(long)]
    pub target_kl: Option<f64>,
    /// Act with an exponential moving average of the weights, `avg = DECAY * avg + (1 -
    /// DECAY) * weights` after every update, in (0, 1): the checkpoints' policies (and so
    /// the chosen model) are the averaged network; training goes on with the weights.
    #[arg(long, value_name = "DECAY")]
    pub policy_average: Option<f64>,
    /// Do not scale rewards by the running return std.
    #[arg(long)]
    pub no_norm_reward: bool,
    /// Reach-tolerance curriculum: stage tolerances in m, largest first, comma-separated
    /// (replaces the scenario's `[planners.ppo.curriculum]`).
    #[arg(long, value_delimiter = ',')]
    pub reach_curriculum: Vec<f64>,
    /// With `--reach-curriculum`: success rate that ends a stage.
    #[arg(long, default_value_t = 0.7)]
    pub curriculum_success: f64,
    /// With `--reach-curriculum`: episodes a stage lasts at least.
    #[arg(long, default_value_t = 100)]
    pub curriculum_episodes: u32,
    /// With `--reach-curriculum`: training steps after which a stage ends anyway.
    #[arg(long)]
    pub curriculum_max_stage_steps: Option<u64>,
    /// With `--reach-curriculum`: the swing term r2 counts from this stage on (0-based;
    /// 0 before it). Without it r2 counts from the start.
    #[arg(long)]
    pub curriculum_swing_from_stage: Option<u32>,
    /// With `--reach-curriculum`: obstacle height scale of each stage, comma-separated,
    /// one per stage, in (0, 1] (boxes and cylinders scaled about the ground; the final
    /// stage has the scenes' own obstacles). Without it the obstacles are as given.
    #[arg(long, value_delimiter = ',')]
    pub curriculum_obstacle_scale: Vec<f64>,
    /// With `--reach-curriculum`: a reward term that holds from a stage on, as
    /// `STAGE:TERM=VALUE` (0-based stage; terms as for `--reward`, which gives the value
    /// before that stage), comma-separated or repeated; e.g. `3:p4=-200`.
    #[arg(long, value_delimiter = ',', value_name = "STAGE:TERM=VALUE")]
    pub curriculum_reward: Vec<String>,
    /// With `--reach-curriculum`: each training episode moves the scenes' obstacles, all
    /// together, by a horizontal offset up to this in x and in y (m), drawn from the
    /// episode's seed, at every stage; an offset that would put an obstacle within
    /// 0.3 m of the payload at its start or target is not used (that episode has the
    /// scene as given). Evaluation and checkpoint selection see the scenes as given.
    #[arg(long, value_name = "M")]
    pub curriculum_obstacle_shift: Option<f64>,
    /// With `--reach-curriculum`: from stage STAGE on (0-based), each training episode
    /// draws DRAWS targets from the region and uses the one nearest to an obstacle (more
    /// episodes at the targets just behind one); scenes without obstacles draw as before.
    /// Evaluation and checkpoint selection draw their targets as the scenes do.
    #[arg(long, value_name = "STAGE:DRAWS")]
    pub curriculum_near_targets: Option<String>,
    /// With `--reach-curriculum`: the reach tolerance of the final stage, after the listed
    /// ones (m, at most the scenes' own `reach_tol_m`): training asks for a margin below
    /// the tolerance that checkpoint selection and evaluation keep. Default: the scenes'
    /// own.
    #[arg(long, value_name = "M")]
    pub curriculum_final_tol: Option<f64>,
    /// With `--reach-curriculum`: from stage STAGE on (0-based), each training episode
    /// picks scene i of `--scenario` with probability Wi / (W1 + W2 + ...), one weight per
    /// scene; before it, uniformly. Checkpoint selection and evaluation are unchanged.
    #[arg(long, value_name = "STAGE:W1,W2,...")]
    pub curriculum_scene_weights: Option<String>,
    /// With `--reach-curriculum`: from stage STAGE on (0-based), the policy's log std (the
    /// exploration noise of the [-1, 1] action) is held at most MAX before every rollout,
    /// until a later stage's cap; MX/MY/MZ caps the tip increment's x, y and z apart (`inf`:
    /// as learned). Comma-separated or repeated, e.g. `4:-1.8,6:-2.3` or `4:-1.8/-1.8/inf`.
    /// The deterministic policy that is evaluated does not use the std.
    #[arg(long, value_delimiter = ',', value_name = "STAGE:MAX[/MY/MZ]")]
    pub curriculum_log_std: Vec<String>,
    /// Train without the scenario's curriculum.
    #[arg(long)]
    pub no_curriculum: bool,
    /// Reward terms that replace the training scenarios' `[reward]` values, as
    /// `TERM=VALUE`, comma-separated or repeated (`p1`..`p5`, `p4_on_swing_limit`,
    /// `p4_on_side_pull`; the signs of Table 2 are checked). The checkpoint records the
    /// reward trained with, and `--resume` refuses another (give the same terms again).
    #[arg(long, value_delimiter = ',', value_name = "TERM=VALUE")]
    pub reward: Vec<String>,
}

/// Applies `--reward` terms to every scenario of a training mix.
pub fn apply_reward_overrides(terms: &[String], mix: &mut [Scenario]) -> Result<(), PpoError> {
    for t in terms {
        let (term, value) = t.split_once('=').ok_or_else(|| PpoError::Config {
            field: "reward".into(),
            problem: format!("`{t}` is not TERM=VALUE"),
        })?;
        for s in mix.iter_mut() {
            s.reward
                .set(term.trim(), value.trim())
                .map_err(|problem| PpoError::Config {
                    field: "reward".into(),
                    problem,
                })?;
        }
    }
    Ok(())
}

/// Refuses to resume a run under another reward than the checkpoint was trained with
/// (a `--reward` left out or changed): each reward term the checkpoint records must
/// equal the first training scene's.
fn expect_same_reward(env: &toml::Table, scenario: &Scenario, path: &Path) -> Result<(), PpoError> {
    for (term, is) in crate::crane::reward_info(&scenario.reward) {
        if let Some(was) = env.get(term)
            && *was != is
        {
            return Err(PpoError::Config {
                field: "reward".into(),
                problem: format!(
                    "{} was trained with {term} = {was}, the training scenes now give {is}; \
                     resume with the same scenes and --reward",
                    path.display()
                ),
            });
        }
    }
    Ok(())
}

/// Sets curriculum stage `stage` (its reach tolerance, whether the swing term counts, its
/// reward terms and the obstacle heights) on every environment, from their next episodes
/// on, and its cap on the policy's log std from the next rollout on; returns the stage's
/// tolerance.
fn apply_stage(
    trainer: &mut Trainer<CraneEnv>,
    c: &Curriculum,
    stage: usize,
    scenario: &Scenario,
) -> f64 {
    let tol = c.tol(stage, scenario);
    let swing = c.swing_term(stage);
    let scale = c.obstacle_scale(stage);
    let terms = c.reward_terms(stage);
    let shift = c.obstacle_shift();
    let draws = c.target_draws(stage);
    let weights = c.scene_weights(stage);
    trainer.set_log_std_cap(c.log_std_cap(stage));
    trainer.envs_mut().for_each(|e| {
        e.set_scene_weights(weights);
        e.set_obstacle_shift(shift);
        e.set_target_draws(draws);
        e.set_reach_tol(tol);
        e.set_swing_term(swing);
        e.set_stage_reward(&terms)
            .expect("the stage's reward terms were checked by Curriculum::validate");
        e.set_obstacle_scale(scale);
    });
    tol
}

fn parse_layout(s: &str) -> Result<ObsLayout, String> {
    s.parse().map_err(|e: PpoError| e.to_string())
}

impl Args {
    /// The PPO configuration these arguments ask for.
    pub fn config(&self) -> PpoConfig {
        PpoConfig {
            seed: self.seed,
            n_envs: self.n_envs,
            n_steps: self.n_steps,
            n_epochs: self.n_epochs,
            minibatch_size: self.minibatch_size,
            learning_rate: self.learning_rate,
            anneal_lr: self.anneal_lr,
            gamma: self.gamma.unwrap_or(PpoConfig::default().gamma),
            gae_lambda: self.gae_lambda,
            clip_coef: self.clip_coef,
            vf_coef: self.vf_coef,
            ent_coef: self.ent_coef,
            max_grad_norm: self.max_grad_norm,
            target_kl: self.target_kl,
            norm_reward: !self.no_norm_reward,
            init_log_std: self
                .init_log_std
                .unwrap_or(PpoConfig::default().init_log_std),
            threads: self.threads,
            hidden: self.hidden.clone(),
            policy_average: self.policy_average,
            ..PpoConfig::default()
        }
    }
}

/// Loads a scenario by set name or path.
pub fn load_scenario(name_or_path: &str) -> Result<Scenario, PpoError> {
    let p = Path::new(name_or_path);
    let looks_like_path = name_or_path.ends_with(".toml") || name_or_path.contains('/');
    Ok(if looks_like_path || p.is_file() {
        Scenario::load(p)?
    } else {
        Scenario::by_name(name_or_path)?
    })
}

/// What a finished run reports.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    /// Steps trained in this invocation.
    pub steps: u64,
    /// Wall time of the training loop (s).
    pub wall_s: f64,
    /// Training speed (environment steps per second, network included).
    pub steps_per_s: f64,
    /// Time spent collecting rollouts (s).
    pub rollout_s: f64,
    /// Time spent in the PPO updates (s).
    pub update_s: f64,
    /// The final curve point.
    pub last: Option<CurveRow>,
}

/// Loads the scenarios `--scenario` names.
pub fn load_scenarios(names: &[String]) -> Result<Vec<Scenario>, PpoError> {
    names.iter().map(|n| load_scenario(n)).collect()
}

/// Trains as `args` say, reporting progress on stderr. `scenarios` overrides `--scenario`
/// (examples use this to train on modified scenarios).
pub fn run(args: &Args, scenarios: Option<Vec<Scenario>>) -> Result<RunSummary, PpoError> {
    let mut mix = match scenarios {
        Some(s) => s,
        None => load_scenarios(&args.scenario)?,
    };
    apply_reward_overrides(&args.reward, &mut mix)?;
    let mix: Vec<Arc<Scenario>> = mix.into_iter().map(Arc::new).collect();
    mix_len(&mix, args.layout)?;
    let scenario = Arc::clone(&mix[0]);
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| PpoError::Io { path, source }
    };
    let model_path = args.out.join("model.ppo");
    if model_path.exists() && !args.force && args.resume.is_none() {
        return Err(PpoError::Config {
            field: "out".into(),
            problem: format!(
                "{} already holds a model; use --force to overwrite or --resume to continue",
                args.out.display()
            ),
        });
    }
    let layout = args.layout.info(&scenario);
    let scn_cfg = PpoScenarioConfig::from_scenario(&scenario)?;
    // The options that act on curriculum stages need the stages.
    if args.reach_curriculum.is_empty() {
        let staged = [
            (
                args.curriculum_swing_from_stage.is_some(),
                "curriculum_swing_from_stage",
                "counts",
            ),
            (
                !args.curriculum_obstacle_scale.is_empty(),
                "curriculum_obstacle_scale",
                "scales",
            ),
            (
                !args.curriculum_reward.is_empty(),
                "curriculum_reward",
                "starts at",
            ),
            (
                args.curriculum_obstacle_shift.is_some(),
                "curriculum_obstacle_shift",
                "holds at",
            ),
            (
                args.curriculum_near_targets.is_some(),
                "curriculum_near_targets",
                "starts at",
            ),
            (
                args.curriculum_final_tol.is_some(),
                "curriculum_final_tol",
                "ends with",
            ),
            (
                args.curriculum_scene_weights.is_some(),
                "curriculum_scene_weights",
                "starts at",
            ),
            (
                !args.curriculum_log_std.is_empty(),
                "curriculum_log_std",
                "starts at",
            ),
        ];
        if let Some((_, field, verb)) = staged.into_iter().find(|(given, _, _)| *given) {
            return Err(PpoError::Config {
                field: field.into(),
                problem: format!("needs --reach-curriculum (the stages it {verb})"),
            });
        }
    }
    let stage_reward = args
        .curriculum_reward
        .iter()
        .map(|s| s.parse::<StageReward>())
        .collect::<Result<Vec<_>, _>>()?;
    let near_targets = args
        .curriculum_near_targets
        .as_deref()
        .map(str::parse::<NearTargets>)
        .transpose()?;
    let curriculum = if args.no_curriculum {
        None
    } else if !args.reach_curriculum.is_empty() {
        let c = Curriculum {
            reach_tol_m: args.reach_curriculum.clone(),
            advance_success: args.curriculum_success,
            min_episodes: args.curriculum_episodes,
            max_stage_steps: args.curriculum_max_stage_steps,
            swing_from_stage: args.curriculum_swing_from_stage,
            obstacle_scale: (!args.curriculum_obstacle_scale.is_empty())
                .then(|| args.curriculum_obstacle_scale.clone()),
            stage_reward,
            obstacle_shift_m: args.curriculum_obstacle_shift,
            near_targets,
            final_reach_tol_m: args.curriculum_final_tol,
            scene_weights: args
                .curriculum_scene_weights
                .as_deref()
                .map(str::parse::<SceneWeights>)
                .transpose()?,
            log_std_cap: args
                .curriculum_log_std
                .iter()
                .map(|s| s.parse::<StageLogStd>())
                .collect::<Result<Vec<_>, _>>()?,
        };
        Some(c)
    } else {
        scn_cfg.curriculum.clone()
    };
    if let Some(c) = &curriculum {
        c.validate_mix(&mix)?;
    }
    let (mut trainer, mut curve) = match &args.resume {
        Some(path) => {
            let ckpt = Checkpoint::load(path)?;
            ckpt.expect_layout(&layout, path)?;
            expect_same_reward(&ckpt.meta.env, &scenario, path)?;
            let mut cfg = ckpt.meta.config.clone();
            cfg.threads = args.threads;
            let ckpt = Checkpoint {
                meta: crate::CheckpointMeta {
                    config: cfg.clone(),
                    ..ckpt.meta
                },
                ..ckpt
            };
            let envs = CraneEnv::many_mix(&mix, args.layout, cfg.n_envs)?;
            let done = ckpt.meta.progress.steps_done;
            let trainer = Trainer::resume(ckpt, envs)?;
            let curve_path = args.out.join("learning_curve.csv");
            let mut curve = if curve_path.exists() {
                let text = std::fs::read_to_string(&curve_path).map_err(io(&curve_path))?;
                LearningCurve::from_csv(&text, &curve_path)?
            } else {
                LearningCurve::default()
            };
            curve.rows.retain(|r| r.steps <= done);
            (trainer, curve)
        }
        None => {
            let mut cfg = args.config();
            if args.init_log_std.is_none()
                && let Some(v) = scn_cfg.init_log_std
            {
                cfg.init_log_std = v;
            }
            if args.gamma.is_none()
                && let Some(v) = scn_cfg.gamma
            {
                cfg.gamma = v;
            }
            cfg.anneal_lr |= scn_cfg.anneal_lr.unwrap_or(false);
            cfg.validate()?;
            let envs = CraneEnv::many_mix(&mix, args.layout, cfg.n_envs)?;
            let mut info = mix_info(&mix, args.layout);
            if let Some(c) = &curriculum {
                let t = toml::Table::try_from(c)
                    .map_err(|e| PpoError::Checkpoint(format!("curriculum: {e}")))?;
                info.insert("curriculum".into(), t.into());
            }
            (
                Trainer::new(cfg, envs, layout, info)?,
                LearningCurve::default(),
            )
        }
    };
    let ckpt_dir = args.out.join("checkpoints");
    std::fs::create_dir_all(&ckpt_dir).map_err(io(&ckpt_dir))?;
    let total = args.steps;
    let start_steps = trainer.steps_done();
    let bar = if args.quiet {
        ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::hidden())
    } else {
        ProgressBar::new(total)
    };
    if let Ok(style) =
        ProgressStyle::with_template("{elapsed_precise} [{wide_bar}] {pos}/{len} {msg}")
    {
        bar.set_style(style);
    }
    bar.set_position(start_steps);
    let t0 = Instant::now();
    let mut next_ckpt =
        (start_steps / args.checkpoint_every.max(1) + 1) * args.checkpoint_every.max(1);
    let mut next_line = start_steps + total / 10;
    let curve_path = args.out.join("learning_curve.csv");
    let (mut rollout_s, mut update_s) = (0.0, 0.0);
    let mut stage = trainer.stage() as usize;
    // Successes of the current stage's latest episodes (a window of `min_episodes`).
    let mut window: std::collections::VecDeque<bool> = std::collections::VecDeque::new();
    let mut stages = Vec::new();
    // The step at which the current stage began (a resumed run counts from its start).
    let mut stage_start = start_steps;
    if let Some(c) = &curriculum {
        apply_stage(&mut trainer, c, stage, &scenario);
    }
    while trainer.steps_done() < total {
        let it = trainer.iterate(total)?;
        rollout_s += it.rollout_s;
        update_s += it.update_s;
        if let Some(c) = &curriculum
            && stage < c.reach_tol_m.len()
        {
            let cap = c.min_episodes.max(1) as usize;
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
                let tol = apply_stage(&mut trainer, c, stage, &scenario);
                let line = format!(
                    "curriculum: stage {stage}, reach tolerance {tol} m{}{}{} from step {} ({})",
                    if c.swing_from_stage == Some(stage as u32) {
                        ", swing term on"
                    } else {
                        ""
                    },
                    if c.obstacle_scale.is_some() {
                        format!(", obstacle heights x{}", c.obstacle_scale(stage))
                    } else {
                        String::new()
                    },
                    c.stage_reward
                        .iter()
                        .filter(|r| r.from_stage == stage as u32)
                        .map(|r| format!(", reward {}={}", r.term, r.value))
                        .chain(
                            c.near_targets
                                .filter(|n| n.from_stage == stage as u32)
                                .map(|n| format!(", nearest of {} targets", n.draws)),
                        )
                        .chain(
                            c.scene_weights
                                .as_ref()
                                .filter(|w| w.from_stage == stage as u32)
                                .map(|w| format!(", scene weights {:?}", w.weights)),
                        )
                        .chain(
                            c.log_std_cap
                                .iter()
                                .rfind(|l| l.from_stage == stage as u32)
                                .map(|l| format!(", log std at most {:?}", l.max)),
                        )
                        .collect::<String>(),
                    it.steps_done,
                    if succeeded {
                        "success rate reached"
                    } else {
                        "stage step limit"
                    }
                );
                if args.quiet {
                    eprintln!("{line}");
                } else {
                    bar.println(line);
                }
                let mut row = toml::Table::new();
                row.insert("stage".into(), (stage as i64).into());
                row.insert("reach_tol_m".into(), tol.into());
                if c.obstacle_scale.is_some() {
                    row.insert("obstacle_scale".into(), c.obstacle_scale(stage).into());
                }
                if c.near_targets.is_some() {
                    row.insert(
                        "target_draws".into(),
                        i64::from(c.target_draws(stage)).into(),
                    );
                }
                if let Some(cap) = c.log_std_cap(stage) {
                    let cap = cap.iter().map(|&m| toml::Value::Float(m));
                    row.insert("log_std_cap".into(), toml::Value::Array(cap.collect()));
                }
                let terms = c.reward_terms(stage);
                if !terms.is_empty() {
                    let t = terms.iter().map(|(k, v)| format!("{k}={v}").into());
                    row.insert("reward".into(), toml::Value::Array(t.collect()));
                }
                row.insert("from_step".into(), (it.steps_done as i64).into());
                row.insert(
                    "by".into(),
                    if succeeded { "success" } else { "steps" }.into(),
                );
                stages.push(toml::Value::Table(row));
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
        let sps = (it.steps_done - start_steps) as f64 / t0.elapsed().as_secs_f64();
        let msg = format!(
            "{sps:.0} steps/s  return {:.2}  success {:.0} %  len {:.0}",
            it.mean_return,
            100.0 * it.success_rate,
            it.mean_episode_length
        );
        bar.set_position(it.steps_done.min(total));
        bar.set_message(msg.clone());
        if args.quiet && it.steps_done >= next_line {
            eprintln!("{} / {total} steps: {msg}", it.steps_done);
            next_line += total / 10;
        }
        if it.steps_done >= next_ckpt {
            let path = ckpt_dir.join(format!("step_{}.ppo", it.steps_done));
            trainer.checkpoint()?.save(&path)?;
            next_ckpt += args.checkpoint_every.max(1);
        }
    }
    let wall_s = t0.elapsed().as_secs_f64();
    bar.finish();
    let steps = trainer.steps_done() - start_steps;
    let steps_per_s = steps as f64 / wall_s.max(1e-9);
    trainer
        .checkpoint()?
        .save(&ckpt_dir.join(format!("step_{}.ppo", trainer.steps_done())))?;
    let policy = trainer.policy();
    let progress = Progress {
        steps_done: trainer.steps_done(),
        stage: trainer.stage(),
        ..Progress::default()
    };
    let mut selection = toml::Table::new();
    if args.validation_episodes > 0 {
        let t_sel = Instant::now();
        let paths = checkpoints_in(&ckpt_dir, trainer.steps_done())?;
        let (cands, best) = select(&paths, &mix, args.validation_episodes, args.threads.max(1))?;
        let chosen = &cands[best];
        let ckpt = Checkpoint::load(&chosen.path)?;
        let chosen_progress = ckpt.meta.progress.clone();
        crate::policy::Policy::from_checkpoint(ckpt)?
            .to_checkpoint(chosen_progress)?
            .save(&model_path)?;
        let line = format!(
            "model: checkpoint at {} steps, validation success {:.3} (mean over {} scenes, {} targets each; {:.0} s)",
            chosen.steps,
            chosen.validation.mean(),
            mix.len(),
            args.validation_episodes,
            t_sel.elapsed().as_secs_f64()
        );
        eprintln!("{line}");
        selection.insert("chosen_steps".into(), (chosen.steps as i64).into());
        selection.insert("wall_s".into(), t_sel.elapsed().as_secs_f64().into());
        selection.insert(
            "validation_episodes".into(),
            i64::from(args.validation_episodes).into(),
        );
        selection.insert(
            "validation_seed".into(),
            format!("{VALIDATION_SEED:#x}").into(),
        );
        selection.insert(
            "scenes".into(),
            toml::Value::Array(mix.iter().map(|s| s.name.clone().into()).collect()),
        );
        let rows = cands
            .iter()
            .map(|c| {
                let mut t = toml::Table::new();
                t.insert("steps".into(), (c.steps as i64).into());
                t.insert(
                    "success".into(),
                    toml::Value::Array(c.validation.success.iter().map(|&x| x.into()).collect()),
                );
                toml::Value::Table(t)
            })
            .collect();
        selection.insert("candidates".into(), toml::Value::Array(rows));
    } else {
        policy.to_checkpoint(progress)?.save(&model_path)?;
    }
    let mut run = toml::Table::new();
    run.insert(
        "command".into(),
        std::env::args().collect::<Vec<_>>().join(" ").into(),
    );
    run.insert("steps_this_run".into(), (steps as i64).into());
    run.insert("wall_s".into(), wall_s.into());
    run.insert("train_steps_per_s".into(), steps_per_s.into());
    run.insert("rollout_s".into(), rollout_s.into());
    run.insert("update_s".into(), update_s.into());
    run.insert("threads".into(), (args.threads as i64).into());
    let cfg = toml::Table::try_from(trainer.config())
        .map_err(|e| PpoError::Checkpoint(format!("config: {e}")))?;
    run.insert("config".into(), cfg.into());
    run.insert("env".into(), mix_info(&mix, args.layout).into());
    if let Some(c) = &curriculum {
        let t = toml::Table::try_from(c)
            .map_err(|e| PpoError::Checkpoint(format!("curriculum: {e}")))?;
        run.insert("curriculum".into(), t.into());
        run.insert("curriculum_stages".into(), toml::Value::Array(stages));
    }
    if !selection.is_empty() {
        run.insert("selection".into(), selection.into());
    }
    let text = toml::to_string(&run).map_err(|e| PpoError::Checkpoint(format!("run.toml: {e}")))?;
    write_atomic(&args.out.join("run.toml"), text.as_bytes())?;
    Ok(RunSummary {
        steps,
        wall_s,
        steps_per_s,
        rollout_s,
        update_s,
        last: curve.rows.last().copied(),
    })
}

/// `train-ppo`'s entry point: parses the arguments, trains, prints the speed.
pub fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args, None) {
        Ok(summary) => {
            if let Some(r) = summary.last {
                eprintln!(
                    "final: return {:.2}, success {:.1} %, episode length {:.0}; model in {}",
                    r.mean_return,
                    100.0 * r.success_rate,
                    r.mean_episode_length,
                    args.out.join("model.ppo").display()
                );
            }
            println!("train_steps_per_s {:.1}", summary.steps_per_s);
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("train-ppo: {e}");
            ExitCode::FAILURE
        }
    }
}

/// The `--out` directory of this process's command line, if it parses.
pub fn out_dir_of_args() -> Option<PathBuf> {
    Args::try_parse().ok().map(|a| a.out)
}
