//! `bench-planners`: runs every registered planner on the same seeded targets of a
//! scenario set and writes episodes.csv, summary.csv, meta.json and plots.
//!
//! The command line is parsed by clap, then validated into a
//! [`crane_bench::bench::BenchPlan`] before any work is done: bad input exits with
//! code 2 and writes nothing. A run that fails afterwards exits with code 1.
// A command line prints its results and errors.
#![allow(clippy::print_stdout, clippy::print_stderr)]

use std::num::{NonZeroU32, NonZeroUsize};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Parser;
use crane_bench::bench::{
    ALL_SETS, BenchPlan, EVALUATION_SETS, preflight, resolve_scenarios_with, run_benchmark,
};
use crane_bench::{Criterion, Registry, Summary};
use crane_core::{FieldSet, Scenario};

/// Runs every planner on the same seeded targets of a scenario set and writes tidy CSV,
/// meta.json and plots.
#[derive(Debug, Parser)]
#[command(
    name = "bench-planners",
    version,
    long_about = None,
    after_help = "Writes into --out: episodes.csv (one row per scenario, planner and episode), \
                  summary.csv (one row per scenario and planner), meta.json (revision, \
                  versions, seeds, each planner's resolved configuration, machine) and the \
                  plots as PNG and SVG.\n\
                  Exit status: 0 done; 1 a run or a write failed; 2 bad input (nothing run, \
                  nothing written)."
)]
struct Args {
    /// Scenario: a shipped set name (see --list), a path to a .toml file, or `all` for
    /// the four evaluation sets (loading/unloading, free/fence).
    #[arg(long, default_value = "unloading_fence")]
    scenario: String,
    /// Comma-separated planner names (see --list); a PPO model's name (`ppo-model1`)
    /// stands for every training seed of it (`ppo-model1-s0` to `-s4`) [default: every
    /// registered planner that can run here].
    #[arg(long, value_delimiter = ',')]
    planners: Option<Vec<String>>,
    /// Set a scenario field before the scenario is validated, on every scenario of the
    /// run: `FIELD=VALUE`, FIELD its path in the scenario file (`rope.length_m`,
    /// `obstacles.fence.size.2`, `lidar.sees`), VALUE as TOML (`2.5`, `[1, 2, 0.4]`) or
    /// a bare word; repeatable. The default --out then names the settings.
    #[arg(long = "set", value_name = "FIELD=VALUE", value_parser = FieldSet::parse)]
    sets: Vec<FieldSet>,
    /// Episodes (seeded targets) per planner and scenario [default: the scenario's
    /// `episodes`, 100 for the shipped sets].
    #[arg(long)]
    episodes: Option<u32>,
    /// Base seed of the targets [default: the scenario's `seed`].
    #[arg(long)]
    seed: Option<u64>,
    /// Output directory [default: results/bench/<scenario>/, results/bench/all/ for all].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Worker threads [default: the number of cores].
    #[arg(long)]
    threads: Option<usize>,
    /// No progress bars and no summary table.
    #[arg(long)]
    quiet: bool,
    /// Write the wall-clock timing columns (plan_ms, act_us_*) as 0, so that repeated
    /// runs give byte-identical files.
    #[arg(long)]
    no_timings: bool,
    /// Skip the plots (CSV and meta.json only).
    #[arg(long)]
    no_plots: bool,
    /// What counts as a success in the printed table, the success plot, `success_rate`
    /// and the time and swing medians: `place` (reached, then within the scenario's
    /// `[success]` placement limits at the end of its placement window) or `reach` (the
    /// paper's: the payload centre within the reach tolerance once). episodes.csv and
    /// summary.csv give both rates either way.
    #[arg(long, default_value = "place", value_parser = parse_criterion)]
    success: Criterion,
    /// List the scenarios and planners, one line each, and exit.
    #[arg(long)]
    list: bool,
}

fn parse_criterion(s: &str) -> Result<Criterion, String> {
    s.parse()
}

/// Checks the arguments and resolves them into a plan; the error is the message.
fn validate(args: &Args, registry: &Registry) -> Result<BenchPlan, String> {
    let scenarios =
        resolve_scenarios_with(&args.scenario, &args.sets).map_err(|e| e.to_string())?;
    let planners = registry
        .select_for(args.planners.as_deref(), &scenarios)
        .map_err(|e| e.to_string())?;
    preflight(&scenarios, &planners).map_err(|e| e.to_string())?;
    let episodes = match args.episodes {
        None => None,
        Some(n) => Some(NonZeroU32::new(n).ok_or("--episodes must be at least 1")?),
    };
    let threads = match args.threads {
        None => std::thread::available_parallelism().unwrap_or(NonZeroUsize::MIN),
        Some(n) => NonZeroUsize::new(n).ok_or("--threads must be at least 1")?,
    };
    let name = if args.scenario == ALL_SETS {
        ALL_SETS.to_string()
    } else {
        scenarios[0].name.clone()
    };
    // A run on changed scenarios does not overwrite the shipped sets' results.
    let name = std::iter::once(name)
        .chain(args.sets.iter().map(ToString::to_string))
        .collect::<Vec<_>>()
        .join("+");
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| Path::new("results").join("bench").join(name));
    if out.exists() && !out.is_dir() {
        return Err(format!(
            "--out {} exists and is not a directory",
            out.display()
        ));
    }
    Ok(BenchPlan {
        scenarios,
        planners,
        episodes,
        seed: args.seed,
        out,
        threads,
        timings: !args.no_timings,
        plots: !args.no_plots,
        progress: !args.quiet,
        criterion: args.success,
    })
}

fn list(registry: &Registry) {
    println!("scenarios:");
    for n in Scenario::shipped_names() {
        let d = Scenario::resolve(&n)
            .map(|s| s.description)
            .unwrap_or_else(|e| format!("(invalid: {e})"));
        println!("  {n:<18} {d}");
    }
    println!(
        "  {:<18} the four evaluation sets: {}",
        ALL_SETS,
        EVALUATION_SETS.join(", ")
    );
    println!("planners:");
    for e in &registry.entries {
        let note = match (e.available)() {
            Ok(()) => String::new(),
            Err(why) => format!(" [unavailable: {why}]"),
        };
        println!("  {:<18} {}{note}", e.name, e.description);
    }
}

fn print_table(summaries: &[Summary], criterion: Criterion) {
    println!(
        "success: {}",
        match criterion {
            Criterion::Place =>
                "placed (reached, then within the placement limits at the end of the placement window)",
            Criterion::Reach => "reached (the payload centre within the reach tolerance once)",
        }
    );
    println!("PPO models: the episodes of every training seed pooled (each seed's in summary.csv)");
    println!(
        "{:<16} {:<18} {:>9} {:>15} {:>9} {:>11} {:>9} {:>9}",
        "scenario", "planner", "success", "95% CI", "time_s", "swing_deg", "plan_ms", "act_us"
    );
    for s in summaries {
        let or_dash = |x: f64, d: usize| {
            if x.is_finite() {
                format!("{x:.d$}")
            } else {
                "-".into()
            }
        };
        println!(
            "{:<16} {:<18} {:>4}/{:<4} {:>6.2}-{:<6.2} {:>9} {:>11} {:>9.2} {:>9.1}",
            s.scenario,
            s.planner,
            s.successes,
            s.episodes,
            s.success_ci_low,
            s.success_ci_high,
            or_dash(s.time_s[0], 1),
            or_dash(s.max_swing_deg[0], 2),
            s.plan_ms_mean,
            s.act_us_mean
        );
    }
}

fn main() -> ExitCode {
    let args = Args::parse();
    let registry = Registry::builtin();
    if args.list {
        list(&registry);
        return ExitCode::SUCCESS;
    }
    let plan = match validate(&args, &registry) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    match run_benchmark(&plan) {
        Ok(report) => {
            if !args.quiet {
                print_table(&report.pooled, plan.criterion);
                println!(
                    "wall time {:.1} s ({} threads)",
                    report.wall_s, plan.threads
                );
            }
            println!(
                "wrote {} files to {}",
                report.written.len(),
                plan.out.display()
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
