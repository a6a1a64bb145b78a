//! `train-ppo`: trains a PPO lift-path policy from a recipe (see `train-ppo --help`), then
//! plots its learning curve (the paper's Figure 3) beside `learning_curve.csv`.
// A command line prints its results and errors.
#![allow(clippy::print_stdout, clippy::print_stderr)]

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use crane_ppo::{Recipe, RunOptions, TrainEvent, train};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// Train a PPO lift-path policy for the loader crane from a recipe.
///
/// A recipe (TOML, see recipes/) holds everything the result depends on but the seed: the
/// training scenes, the observation layout, the PPO settings, the reward terms and the
/// curriculum. Writes into --out: model.ppo (the checkpoint chosen on validation
/// targets), checkpoints/, learning_curve.csv and its plots, and run.toml (the resolved
/// recipe, the seed, the stages, the selection and the speed).
///
/// A run killed at any moment continues with `train-ppo --resume <out>`: from the newest
/// complete checkpoint, with the recipe and the seed stored in it, to the same learning
/// curve, checkpoints and model.ppo as the uninterrupted run.
#[derive(Debug, Parser)]
#[command(name = "train-ppo", version, about, long_about)]
struct Args {
    /// The recipe file, e.g. recipes/model1_loading.toml (with --resume: the one stored
    /// in the checkpoint unless given).
    #[arg(long, required_unless_present = "resume")]
    recipe: Option<PathBuf>,
    /// Master seed of the run [default: 0; with --resume: the checkpoint's].
    #[arg(long)]
    seed: Option<u64>,
    /// Output directory [with --resume DIR: DIR].
    #[arg(long, required_unless_present = "resume")]
    out: Option<PathBuf>,
    /// Threads stepping the environments and validating checkpoints (the results do not
    /// depend on it).
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Continue a run exactly: its run directory (the newest complete checkpoint in
    /// DIR/checkpoints is taken; truncated ones and those of another format are skipped
    /// with a message) or one checkpoint file.
    #[arg(long, value_name = "DIR|CHECKPOINT")]
    resume: Option<PathBuf>,
    /// Stop after this many environment steps in total, before the recipe's `steps` (a
    /// quick try: the run is a prefix of the recipe's, learning-rate schedule included;
    /// run.toml records it).
    #[arg(long)]
    steps: Option<u64>,
    /// No progress bar (a line per 10 % of the run instead).
    #[arg(long)]
    quiet: bool,
    /// Write into an output directory that already holds a model.
    #[arg(long)]
    force: bool,
}

fn main() -> ExitCode {
    let args = Args::parse();
    let (recipe, seed, out) = match resolve(&args) {
        Ok(x) => x,
        Err(e) => {
            eprintln!("train-ppo: {e}");
            return ExitCode::from(2);
        }
    };
    let opts = RunOptions {
        seed,
        out: out.clone(),
        threads: args.threads,
        resume: args.resume.clone(),
        stop_at: args.steps,
        force: args.force,
    };
    let bar = if args.quiet {
        ProgressBar::with_draw_target(None, ProgressDrawTarget::hidden())
    } else {
        ProgressBar::new(0)
    };
    if let Ok(style) =
        ProgressStyle::with_template("{elapsed_precise} [{wide_bar}] {pos}/{len} {msg}")
    {
        bar.set_style(style);
    }
    let mut next_line = 0u64;
    let say = |line: String| {
        if args.quiet {
            eprintln!("{line}");
        } else {
            bar.println(line);
        }
    };
    let mut on = |ev: TrainEvent<'_>| match ev {
        TrainEvent::Iteration {
            stats,
            total,
            steps_per_s,
        } => {
            let msg = format!(
                "{steps_per_s:.0} steps/s  return {:.2}  success {:.0} %  len {:.0}",
                stats.mean_return,
                100.0 * stats.success_rate,
                stats.mean_episode_length
            );
            bar.set_length(total);
            bar.set_position(stats.steps_done.min(total));
            bar.set_message(msg.clone());
            if args.quiet && stats.steps_done >= next_line {
                eprintln!("{} / {total} steps: {msg}", stats.steps_done);
                next_line = stats.steps_done + total / 10;
            }
        }
        TrainEvent::Stage(s) => say(format!(
            "curriculum: stage {}, reach tolerance {} m, from step {} ({})",
            s.stage,
            s.reach_tol_m,
            s.from_step,
            match s.by {
                crane_ppo::StageEnd::Success => "success rate reached",
                crane_ppo::StageEnd::Steps => "stage step limit",
            }
        )),
        TrainEvent::Checkpoint(_) => {}
        TrainEvent::Resumed { from, refused } => {
            for (path, why) in refused {
                say(format!("resume: skipping {}: {why}", path.display()));
            }
            say(format!("resume: from {}", from.display()));
        }
        TrainEvent::Selecting { checkpoints } => {
            say(format!(
                "model selection: validating {checkpoints} checkpoints"
            ));
        }
        TrainEvent::Selected(s) => say(format!(
            "model: checkpoint at {} steps, validation success {:.3} (mean over {} scenes, {} targets each; {:.0} s)",
            s.chosen_steps,
            s.chosen_success,
            s.scenes.len(),
            s.validation_episodes,
            s.wall_s
        )),
    };
    let summary = match train(&recipe, &opts, &mut on) {
        Ok(s) => s,
        Err(e) => {
            bar.abandon();
            eprintln!("train-ppo: {e}");
            return ExitCode::FAILURE;
        }
    };
    bar.finish();
    if let Some(r) = summary.last {
        eprintln!(
            "final: return {:.2}, success {:.1} %, episode length {:.0}; model in {}",
            r.mean_return,
            100.0 * r.success_rate,
            r.mean_episode_length,
            out.join("model.ppo").display()
        );
    }
    if let Err(e) = crane_bench::paper::plot_run_curve(&out) {
        eprintln!("train-ppo: learning-curve plot: {e}");
    }
    println!("train_steps_per_s {:.1}", summary.record.train_steps_per_s);
    ExitCode::SUCCESS
}

/// The recipe, the seed and the output directory: from the arguments, or, resuming a
/// run directory, from its newest complete checkpoint where the arguments leave them out.
fn resolve(args: &Args) -> Result<(crane_ppo::LoadedRecipe, u64, PathBuf), String> {
    let stored = match &args.resume {
        Some(p) if p.is_dir() => {
            let found = crane_ppo::last_checkpoint(p).map_err(|e| e.to_string())?;
            Some((found.checkpoint, p.clone()))
        }
        Some(p) => Some((
            crane_ppo::Checkpoint::load(p).map_err(|e| e.to_string())?,
            p.parent()
                .and_then(|d| d.parent())
                .map_or_else(|| PathBuf::from("."), PathBuf::from),
        )),
        None => None,
    };
    let recipe = match (&args.recipe, &stored) {
        (Some(file), _) => Recipe::load(file).map_err(|e| e.to_string())?,
        (None, Some((ckpt, _))) => ckpt
            .meta
            .recipe
            .as_ref()
            .ok_or("the checkpoint holds no recipe: give --recipe")?
            .resolve(None)
            .map_err(|e| e.to_string())?,
        (None, None) => return Err("--recipe is required".into()),
    };
    let seed = match (args.seed, &stored) {
        (Some(s), _) => s,
        (None, Some((ckpt, _))) => ckpt.meta.config.seed,
        (None, None) => 0,
    };
    let out = match (&args.out, &stored) {
        (Some(o), _) => o.clone(),
        (None, Some((_, dir))) => dir.clone(),
        (None, None) => return Err("--out is required".into()),
    };
    Ok((recipe, seed, out))
}
