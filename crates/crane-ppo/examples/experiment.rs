//! Reward-engineering experiments: `train-ppo` on a scenario whose reward parameters and
//! episode length are overridden in code (the scenario files stay untouched), then a
//! deterministic evaluation of the final model on validation targets drawn with seeds that
//! are not the scenario's evaluation seeds.
//!
//! `cargo run --release -p crane-ppo --example experiment -- --scenario loading_free
//!  --out /tmp/exp --p1 10 --p3 -0.01 --steps 1000000`
#![allow(clippy::print_stdout, clippy::print_stderr, missing_docs)]

use std::collections::BTreeMap;
use std::process::ExitCode;
use std::sync::Arc;

use clap::Parser;
use crane_core::{Controller, Scenario, Task};
use crane_ppo::PpoController;
use crane_ppo::cli::{Args, load_scenarios, run};
use crane_ppo::select::VALIDATION_SEED;
use crane_sim::{Env, RunOptions, SimConfig, run_task};

#[derive(Debug, Parser)]
struct Exp {
    #[command(flatten)]
    train: Args,
    /// Override reward p1 (closeness, p1 * 2^-|L|).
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
    /// Train with a constant learning rate (drops the scenarios' `anneal_lr`).
    #[arg(long)]
    constant_lr: bool,
    /// Validate on these scenarios instead of the training ones (validation seeds, not
    /// the scenarios' evaluation seeds).
    #[arg(long, value_delimiter = ',')]
    eval_scenario: Vec<String>,
    /// Evaluate this checkpoint instead of `<out>/model.ppo`.
    #[arg(long)]
    model: Option<std::path::PathBuf>,
}

fn main() -> ExitCode {
    let exp = Exp::parse();
    let mut mix = match load_scenarios(&exp.train.scenario) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::FAILURE;
        }
    };
    for s in &mut mix {
        if let Some(v) = exp.p1 {
            s.reward.p1 = v;
        }
        if let Some(v) = exp.p2 {
            s.reward.p2 = v;
        }
        if let Some(v) = exp.p3 {
            s.reward.p3 = v;
        }
        if let Some(v) = exp.p4 {
            s.reward.p4 = v;
        }
        if let Some(v) = exp.p5 {
            s.reward.p5 = v;
        }
        if exp.p4_swing {
            s.reward.p4_on_swing_limit = true;
        }
        if exp.p4_side_pull {
            s.reward.p4_on_side_pull = true;
        }
        if let Some(v) = exp.max_steps {
            s.limits.max_steps = v;
        }
        if let Some(v) = exp.max_tip_step {
            s.limits.max_tip_step_m = v;
        }
        if exp.constant_lr
            && let Some(toml::Value::Table(t)) = s.planners.get_mut("ppo")
        {
            t.remove("anneal_lr");
        }
        eprintln!(
            "scenario {}: p = ({}, {}, {}, {}, {}), N_step {}",
            s.name,
            s.reward.p1,
            s.reward.p2,
            s.reward.p3,
            s.reward.p4,
            s.reward.p5,
            s.limits.max_steps
        );
    }
    if exp.select_only {
        return select_table(&exp, &mix);
    }
    if !exp.eval_only {
        match run(&exp.train, Some(mix.clone())) {
            Ok(sum) => {
                println!("train_steps_per_s {:.1}", sum.steps_per_s);
                println!(
                    "wall_s {:.1} (rollouts {:.1} s, updates {:.1} s)",
                    sum.wall_s, sum.rollout_s, sum.update_s
                );
                if let Some(r) = sum.last {
                    println!(
                        "train_final return {:.2} success {:.3} len {:.1}",
                        r.mean_return, r.success_rate, r.mean_episode_length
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
        .unwrap_or_else(|| exp.train.out.join("model.ppo"));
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
    if !exp.eval_scenario.is_empty() {
        mix = match load_scenarios(&exp.eval_scenario) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("{e}");
                return ExitCode::FAILURE;
            }
        };
    }
    for s in mix {
        if let Err(e) = validate(&exp, &mut ctrl, Arc::new(s)) {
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
                r.outcome, r.steps, target, last.payload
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
        errors.push(r.final_error_m);
        if r.outcome.is_success() {
            times.push(r.time_s);
            swings.push(r.max_swing_deg);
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
fn select_table(exp: &Exp, mix: &[Scenario]) -> ExitCode {
    let dir = exp.train.out.join("checkpoints");
    let paths = match crane_ppo::select::checkpoints_in(&dir, u64::MAX) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::FAILURE;
        }
    };
    let scenes: Vec<Arc<Scenario>> = mix.iter().cloned().map(Arc::new).collect();
    match crane_ppo::select::select(&paths, &scenes, exp.eval_episodes, exp.train.threads) {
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
