//! Research experiments on a recipe: train it with the scenes' reward parameters, episode
//! length or tip step overridden in code (the scenario and recipe files stay untouched),
//! then evaluate the model deterministically on validation targets drawn with seeds that
//! are not the scenarios' evaluation seeds, or validate every checkpoint of a run.
//!
//! `cargo run --release -p crane-ppo --example experiment -- --recipe recipes/model2_loading.toml
//!  --out /tmp/exp --p1 10 --p3 -0.01 --steps 100000`
#![allow(clippy::print_stdout, clippy::print_stderr, missing_docs)]

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;

use clap::Parser;
use crane_core::{Controller, Scenario, Task};
use crane_ppo::select::VALIDATION_SEED;
use crane_ppo::{PpoController, Recipe};
use crane_sim::{Env, RunOptions, SimConfig, run_task};

#[derive(Debug, Parser)]
struct Exp {
    /// The recipe to train.
    #[arg(long)]
    recipe: PathBuf,
    /// Seed of the run.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
    /// Threads.
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Stop after this many steps (a prefix of the recipe's run).
    #[arg(long)]
    steps: Option<u64>,
    /// Overwrite a model in --out.
    #[arg(long)]
    force: bool,
    /// Override reward p1 (closeness, p1 * 2^-|L|) of every scene, before the recipe's terms.
    #[arg(long)]
    p1: Option<f64>,
    /// Override reward p2 (swing, p2 * theta / theta_thr).
    #[arg(long, allow_hyphen_values = true)]
    p2: Option<f64>,
    /// Override reward p3 (per step).
    #[arg(long, allow_hyphen_values = true)]
    p3: Option<f64>,
    /// Override reward p4 (collision).
    #[arg(long, allow_hyphen_values = true)]
    p4: Option<f64>,
    /// Override reward p5 (reaching).
    #[arg(long)]
    p5: Option<f64>,
    /// Give p4 also when the swing limit ends an episode.
    #[arg(long)]
    p4_swing: bool,
    /// Give p4 when the swing limit ends an episode before lift-off (a side pull).
    #[arg(long)]
    p4_side_pull: bool,
    /// Override N_step (episode length).
    #[arg(long)]
    max_steps: Option<u32>,
    /// Override the largest boom-tip increment per control period (m).
    #[arg(long)]
    max_tip_step: Option<f64>,
    /// Train with a constant learning rate (the recipe's `anneal_lr` off).
    #[arg(long)]
    constant_lr: bool,
    /// Validation episodes after training (0: none).
    #[arg(long, default_value_t = 50)]
    eval_episodes: u32,
    /// Only evaluate the model already in --out.
    #[arg(long)]
    eval_only: bool,
    /// Print each validation episode (outcome, payload at the end, highest payload z, and
    /// the payload's nearest approach to the target).
    #[arg(long)]
    verbose_eval: bool,
    /// With `--verbose-eval`: also print every K-th trace sample (time, tip, payload,
    /// swing) of each episode.
    #[arg(long)]
    trace_every: Option<usize>,
    /// Only validate every checkpoint in `<out>/checkpoints` (as `train-ppo` does to choose
    /// its model) and print the table.
    #[arg(long)]
    select_only: bool,
    /// Validate on these scenarios instead of the training ones (validation seeds, not
    /// the scenarios' evaluation seeds).
    #[arg(long, value_delimiter = ',')]
    eval_scenario: Vec<String>,
    /// Evaluate this checkpoint instead of `<out>/model.ppo`.
    #[arg(long)]
    model: Option<PathBuf>,
}

/// The scene edits the options ask for.
fn edit(exp: &Exp, s: &mut Scenario) {
    let r = &mut s.reward;
    for (field, v) in [
        (&mut r.p1, exp.p1),
        (&mut r.p2, exp.p2),
        (&mut r.p3, exp.p3),
        (&mut r.p4, exp.p4),
        (&mut r.p5, exp.p5),
    ] {
        if let Some(v) = v {
            *field = v;
        }
    }
    r.p4_on_swing_limit |= exp.p4_swing;
    r.p4_on_side_pull |= exp.p4_side_pull;
    if let Some(v) = exp.max_steps {
        s.limits.max_steps = v;
    }
    if let Some(v) = exp.max_tip_step {
        s.limits.max_tip_step_m = v;
    }
}

fn main() -> ExitCode {
    let exp = Exp::parse();
    let mut recipe = match Recipe::read(&exp.recipe) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::FAILURE;
        }
    };
    if exp.constant_lr {
        recipe.ppo.0.anneal_lr = false;
    }
    let loaded = match recipe.resolve_with(exp.recipe.parent(), |s| edit(&exp, s)) {
        Ok(l) => l,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::FAILURE;
        }
    };
    for s in &loaded.scenes {
        let r = &s.reward;
        eprintln!(
            "scenario {}: p = ({}, {}, {}, {}, {}), N_step {}",
            s.name, r.p1, r.p2, r.p3, r.p4, r.p5, s.limits.max_steps
        );
    }
    if exp.select_only {
        return select_table(&exp, &loaded.scenes);
    }
    if !exp.eval_only {
        let opts = crane_ppo::RunOptions {
            seed: exp.seed,
            out: exp.out.clone(),
            threads: exp.threads,
            resume: None,
            stop_at: exp.steps,
            force: exp.force,
        };
        match crane_ppo::train(&loaded, &opts, &mut |_| {}) {
            Ok(sum) => {
                let r = &sum.record;
                println!("train_steps_per_s {:.1}", r.train_steps_per_s);
                println!(
                    "wall_s {:.1} (rollouts {:.1} s, updates {:.1} s)",
                    r.wall_s, r.rollout_s, r.update_s
                );
                if let Some(c) = sum.last {
                    println!(
                        "train_final return {:.2} success {:.3} len {:.1}",
                        c.mean_return, c.success_rate, c.mean_episode_length
                    );
                }
            }
            Err(e) => {
                eprintln!("{e}");
                return ExitCode::FAILURE;
            }
        }
    }
    if exp.eval_episodes == 0 {
        return ExitCode::SUCCESS;
    }
    let path = exp
        .model
        .clone()
        .unwrap_or_else(|| exp.out.join("model.ppo"));
    let mut ctrl = match PpoController::load(&path) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::FAILURE;
        }
    };
    // The exploration noise the policy ended training with (the evaluation acts with the
    // mean): the std of each component of the [-1, 1] action.
    let std: Vec<String> = crane_ppo::model::FastNet::new(ctrl.policy().network())
        .log_std
        .iter()
        .map(|l| format!("{:.3}", l.exp()))
        .collect();
    println!("{}: action std {}", path.display(), std.join(", "));
    let scenes = if exp.eval_scenario.is_empty() {
        loaded.scenes.clone()
    } else {
        match exp
            .eval_scenario
            .iter()
            .map(|n| Scenario::resolve(n).map(Arc::new))
            .collect::<Result<Vec<_>, _>>()
        {
            Ok(s) => s,
            Err(e) => {
                eprintln!("{e}");
                return ExitCode::FAILURE;
            }
        }
    };
    for s in scenes {
        if let Err(e) = validate(&exp, &mut ctrl, s) {
            eprintln!("{e}");
            return ExitCode::FAILURE;
        }
    }
    ExitCode::SUCCESS
}

/// Runs the deterministic policy on `exp.eval_episodes` validation targets of `s`.
fn validate(exp: &Exp, ctrl: &mut PpoController, s: Arc<Scenario>) -> Result<(), String> {
    let mut env = Env::new(Task::sample(Arc::clone(&s), 0), SimConfig::default())
        .map_err(|e| e.to_string())?;
    let mut outcomes: BTreeMap<String, u32> = BTreeMap::new();
    let mut times = Vec::new();
    let mut swings = Vec::new();
    let mut errors = Vec::new();
    for i in 0..exp.eval_episodes {
        // Validation seeds: not Task::episode_seed(scenario.seed, _), the evaluation set.
        let task = Task::sample(Arc::clone(&s), VALIDATION_SEED + u64::from(i));
        let target = task.target;
        let opts = RunOptions {
            trace: exp.verbose_eval,
            ..RunOptions::default()
        };
        let r = run_task(&mut env, ctrl as &mut dyn Controller, task, None, opts);
        if exp.verbose_eval
            && let Some(last) = r.trace.last()
        {
            let top = r.trace.iter().map(|t| t.payload.z).fold(f64::MIN, f64::max);
            let (near_t, near) = r
                .trace
                .iter()
                .map(|t| (t.time_s, t.payload.distance(target)))
                .fold((0.0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
            println!(
                "episode {i}: {} after {} steps; target {:.2?}; payload at {:.2?}, highest z {top:.2}, nearest {near:.2} m at {near_t:.1} s",
                r.outcome, r.metrics.steps, target, last.payload
            );
            if let Some(k) = exp.trace_every {
                for t in r.trace.iter().step_by(k.max(1)) {
                    println!(
                        "  t {:5.1} tip {:6.2} {:6.2} {:6.2} payload {:6.2} {:6.2} {:6.2} swing {:4.1}",
                        t.time_s,
                        t.tip.x,
                        t.tip.y,
                        t.tip.z,
                        t.payload.x,
                        t.payload.y,
                        t.payload.z,
                        t.swing_deg
                    );
                }
            }
        }
        *outcomes.entry(r.outcome.to_string()).or_default() += 1;
        errors.push(r.metrics.final_error_m);
        if r.outcome.is_success() {
            times.push(r.metrics.time_s);
            swings.push(r.metrics.max_swing_deg);
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        if v.is_empty() {
            f64::NAN
        } else {
            v[v.len() / 2]
        }
    };
    let ok = times.len();
    println!(
        "final distance to target: median {:.2} m, max {:.2} m",
        median(&mut errors),
        errors.last().copied().unwrap_or(f64::NAN)
    );
    println!(
        "{}: validation success {ok}/{} = {:.3}; median time {:.1} s, median max swing {:.1} deg; outcomes {outcomes:?}",
        s.name,
        exp.eval_episodes,
        ok as f64 / f64::from(exp.eval_episodes),
        median(&mut times),
        median(&mut swings)
    );
    Ok(())
}

/// Validates every checkpoint of `<out>/checkpoints` on the training scenes.
fn select_table(exp: &Exp, scenes: &[Arc<Scenario>]) -> ExitCode {
    let dir = exp.out.join("checkpoints");
    let paths = match crane_ppo::checkpoint::checkpoints_in(&dir, u64::MAX) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::FAILURE;
        }
    };
    match crane_ppo::select::select(&paths, scenes, exp.eval_episodes, exp.threads) {
        Ok((cands, best)) => {
            for (i, c) in cands.iter().enumerate() {
                println!(
                    "{:>8} {:?} mean {:.3}{}",
                    c.steps,
                    c.validation.success,
                    c.validation.mean(),
                    if i == best { "  <- best" } else { "" }
                );
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("{e}");
            ExitCode::FAILURE
        }
    }
}
