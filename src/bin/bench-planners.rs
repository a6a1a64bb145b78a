//! `bench-planners`: runs every registered planner on the same seeded targets of a
//! scenario set and writes episodes.csv, summary.csv, meta.json and plots.
//!
//! The command line is parsed by clap, then validated into a
//! [`crane_bench::bench::BenchPlan`] before any work is done: bad input exits with
//! code 2 and writes nothing. A run that fails afterwards exits with code 1.
// A command line prints its results and errors.
#![allow(clippy::print_stdout, clippy::print_stderr)]

use std::num::NonZeroUsize;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Parser;
use crane_bench::bench::{ALL_SETS, BenchPlan, EVALUATION_SETS, Request, merge, run_benchmark};
use crane_bench::replay::{ReplaySelection, write_replay};
use crane_bench::shard::Shard;
use crane_bench::trace::Traces;
use crane_bench::{BenchError, Criterion, Registry, Summary};
use crane_core::{FieldSet, Scenario};

/// Runs every planner on the same seeded targets of a scenario set and writes tidy CSV,
/// meta.json and plots.
#[derive(Debug, Parser)]
#[command(
    name = "bench-planners",
    version,
    long_about = None,
    args_conflicts_with_subcommands = true,
    after_help = "Writes into --out: episodes.csv (one row per scenario, planner and episode), \
                  summary.csv (one row per scenario and planner), meta.json (revision, \
                  versions, seeds, each planner's resolved configuration, machine) and the \
                  plots as PNG and SVG; with --sweep also sweep.csv and the sweep's plots; \
                  with --shard the shard's part and records.bin, for `bench-planners merge`; \
                  with --traces the episodes' traces under traces/, for `bench-planners replay`.\n\
                  Exit status: 0 done; 1 a run or a write failed; 2 bad input (nothing run, \
                  nothing written)."
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    run: Args,
}

#[derive(Debug, clap::Subcommand)]
enum Command {
    /// Join the output directories of every shard of one run (`--shard I/N`, I = 0 to
    /// N-1) into the files of the whole run: the same CSV, plots and traces, byte for
    /// byte with --no-timings. Shards of another revision, versions or request are
    /// refused.
    Merge {
        /// The shards' output directories.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Where to write the merged run.
        #[arg(long)]
        out: PathBuf,
        /// Threads for rebuilding the planners' records [default: the number of cores].
        #[arg(long)]
        threads: Option<usize>,
    },
    /// Write one HTML page that plays the episodes a run traced (`--traces`) in 3D.
    ///
    /// The page is self-contained (three.js inside, no network needed): crane, rope,
    /// hook, column, obstacles and target, with play, pause, scrub and speed, the swing
    /// angle under the view, the planners traced on the same target to switch between,
    /// and the collisions marked where they touched.
    Replay {
        /// The run's output directory (the one holding traces/).
        dir: PathBuf,
        /// Comma-separated episode numbers to include [default: every traced one].
        #[arg(long, value_delimiter = ',')]
        episodes: Option<Vec<u32>>,
        /// Comma-separated planner names to include [default: every traced one].
        #[arg(long, value_delimiter = ',')]
        planners: Option<Vec<String>>,
        /// Comma-separated scenario names to include [default: every traced one].
        #[arg(long, value_delimiter = ',')]
        scenario: Option<Vec<String>>,
        /// The page to write [default: DIR/replay.html].
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

/// The options of a run.
#[derive(Debug, clap::Args)]
struct Args {
    /// Scenario: a shipped set name (see --list), a path to a .toml file, `all` for
    /// the four evaluation sets (loading/unloading, free/fence), or `family:FILE` for
    /// the scenes drawn from a scene family file (see scenarios/families/).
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
    /// Sweep a scenario field over values: `FIELD=V1,V2,...` or `FIELD=START:STOP:STEP`
    /// (STOP included); repeat for a grid (at most 10,000 cells). Every cell is
    /// validated before any episode; writes sweep.csv and the success, time and swing
    /// against each swept field [default --out: results/sweep/<scenario>_<fields>].
    #[arg(long = "sweep", value_name = "FIELD=VALUES")]
    sweeps: Vec<String>,
    /// Scenes drawn from a scene family (`--scenario family:FILE`) [default: the
    /// family's `scenes`].
    #[arg(long)]
    scenes: Option<u32>,
    /// Run the I-th of N disjoint slices of the job list (I from 0), for `merge`
    /// [default --out: the run's with /shard-I-of-N].
    #[arg(long, value_name = "I/N", value_parser = Shard::parse)]
    shard: Option<Shard>,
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
    /// Write the traces of `all` episodes, of the `failures` (not successes under
    /// --success) or of the first N episodes of every planner (the same targets for
    /// each) under OUT/traces/: a CSV per episode at the control rate, the planned
    /// path, an index and each scene's geometry, for `bench-planners replay`
    /// [default: none].
    #[arg(long, value_name = "all|failures|N", value_parser = parse_traces)]
    traces: Option<Traces>,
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
    /// and the time and swing medians, and how the lift ends: `set-down` (reached, then
    /// lowered onto its support and at rest there at the end of the set-down window,
    /// the scenario's `[success]`), `place` (the hover ending: reached, then within the
    /// placement limits at the end of the placement window) or `reach` (the paper's: the
    /// payload centre within the reach tolerance once; the lift ends with a set-down).
    /// episodes.csv and summary.csv give every rate the ending measures.
    #[arg(long, default_value = "set-down", value_parser = parse_criterion)]
    success: Criterion,
    /// List the scenarios and planners, one line each, and exit.
    #[arg(long)]
    list: bool,
}

fn parse_criterion(s: &str) -> Result<Criterion, String> {
    s.parse()
}

fn parse_traces(s: &str) -> Result<Traces, String> {
    s.parse()
}

/// Checks the arguments and resolves them into a plan; the error is the message.
fn validate(args: &Args, registry: &Registry) -> Result<BenchPlan, String> {
    let threads = match args.threads {
        None => std::thread::available_parallelism().unwrap_or(NonZeroUsize::MIN),
        Some(n) => NonZeroUsize::new(n).ok_or("--threads must be at least 1")?,
    };
    if args.episodes == Some(0) {
        return Err("--episodes must be at least 1".into());
    }
    let request = Request {
        scenario: args.scenario.clone(),
        sets: args.sets.iter().map(ToString::to_string).collect(),
        sweep: args.sweeps.clone(),
        scenes: args.scenes,
        planners: Vec::new(),
        episodes: args.episodes,
        seed: args.seed,
        criterion: args.success,
        plots: !args.no_plots,
        timings: !args.no_timings,
        traces: args.traces.map(|t| t.to_string()),
    };
    let shard = args.shard.unwrap_or(Shard::WHOLE);
    let plan = request
        .plan(
            registry,
            args.planners.as_deref(),
            (PathBuf::new(), threads, !args.quiet, shard),
        )
        .map_err(|e| e.to_string())?;
    let out = args.out.clone().unwrap_or_else(|| default_out(args, &plan));
    if out.exists() && !out.is_dir() {
        return Err(format!(
            "--out {} exists and is not a directory",
            out.display()
        ));
    }
    Ok(BenchPlan { out, ..plan })
}

/// results/bench/<scenario> (`all` for the four sets), the settings appended with `+`;
/// a sweep's under results/sweep/ with its fields; a shard's in shard-I-of-N below.
fn default_out(args: &Args, plan: &BenchPlan) -> PathBuf {
    if let Some(f) = &plan.family {
        let mut out = Path::new("results").join("family").join(&f.name);
        if !plan.shard.is_whole() {
            out = out.join(format!(
                "shard-{}-of-{}",
                plan.shard.index, plan.shard.count
            ));
        }
        return out;
    }
    let name = if args.scenario == ALL_SETS {
        ALL_SETS.to_string()
    } else {
        match &plan.sweep {
            Some(sw) => sw.cells[0].base.clone(),
            None => plan.scenarios[0].name.clone(),
        }
    };
    // A run on changed scenarios does not overwrite the shipped sets' results.
    let mut name = std::iter::once(name)
        .chain(args.sets.iter().map(ToString::to_string))
        .collect::<Vec<_>>()
        .join("+");
    let mut out = match &plan.sweep {
        Some(sw) => {
            for a in &sw.grid.axes {
                name.push('_');
                name.push_str(&a.path);
            }
            Path::new("results").join("sweep").join(name)
        }
        None => Path::new("results").join("bench").join(name),
    };
    if !plan.shard.is_whole() {
        out = out.join(format!(
            "shard-{}-of-{}",
            plan.shard.index, plan.shard.count
        ));
    }
    out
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
        let note = match e.available() {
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
            Criterion::SetDown =>
                "set down (reached, lowered onto the support, at rest there at the end of the set-down window)",
        }
    );
    println!("PPO models: the episodes of every training seed pooled (each seed's in summary.csv)");
    println!(
        "{:<16} {:<18} {:>9} {:>15} {:>9} {:>11} {:>9} {:>9} {:>9} {:>9}",
        "scenario",
        "planner",
        "success",
        "95% CI",
        "time_s",
        "swing_deg",
        "cycle_s",
        "td_m_s",
        "plan_ms",
        "act_us"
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
            "{:<16} {:<18} {:>4}/{:<4} {:>6.2}-{:<6.2} {:>9} {:>11} {:>9} {:>9} {:>9.2} {:>9.1}",
            s.scenario,
            s.planner,
            s.successes,
            s.episodes,
            s.success_ci_low,
            s.success_ci_high,
            or_dash(s.time_s[0], 1),
            or_dash(s.max_swing_deg[0], 2),
            or_dash(s.set_down_time_s_median, 1),
            or_dash(s.touchdown_speed_median, 3),
            s.plan_ms_mean,
            s.act_us_mean
        );
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let registry = Registry::builtin();
    if let Some(Command::Merge { dirs, out, threads }) = &cli.command {
        let threads = match threads {
            None => std::thread::available_parallelism().unwrap_or(NonZeroUsize::MIN),
            Some(n) => match NonZeroUsize::new(*n) {
                Some(n) => n,
                None => {
                    eprintln!("error: --threads must be at least 1");
                    return ExitCode::from(2);
                }
            },
        };
        return match merge(dirs, out, &registry, threads) {
            Ok(report) => {
                println!(
                    "merged {} shards: wrote {} files to {}",
                    dirs.len(),
                    report.written.len(),
                    out.display()
                );
                ExitCode::SUCCESS
            }
            Err(
                e @ (BenchError::Write { .. } | BenchError::Csv { .. } | BenchError::Plot { .. }),
            ) => {
                eprintln!("error: {e}");
                ExitCode::FAILURE
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(2)
            }
        };
    }
    if let Some(Command::Replay {
        dir,
        episodes,
        planners,
        scenario,
        out,
    }) = &cli.command
    {
        let sel = ReplaySelection {
            episodes: episodes.clone(),
            planners: planners.clone(),
            scenarios: scenario.clone(),
        };
        let out = out.clone().unwrap_or_else(|| dir.join("replay.html"));
        return match write_replay(dir, &sel, &out) {
            Ok(r) => {
                println!(
                    "wrote {} ({:.2} MB): {} episodes of {} planners",
                    r.path.display(),
                    r.bytes as f64 / 1e6,
                    r.episodes,
                    r.planners
                );
                ExitCode::SUCCESS
            }
            Err(e @ BenchError::Write { .. }) => {
                eprintln!("error: {e}");
                ExitCode::FAILURE
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(2)
            }
        };
    }
    let args = cli.run;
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
