//! `bench-planners`: raw flags parsed by clap, then validated into a run plan before any
//! work is done; bad input exits with code 2 and writes nothing.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Instant;

use clap::Parser;
use crane_core::Scenario;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::metrics::{EpisodeRecord, Summary};
use crate::output::{PendingFiles, episodes_csv, git_revision, machine, summary_csv, versions};
use crate::plots::{self, View};
use crate::registry::{PlannerEntry, Registry};
use crate::run::{RunConfig, run_scenario};

/// The evaluation sets run by `--scenario all` (the paper's Table 3 tasks).
pub const EVALUATION_SETS: [&str; 4] = [
    "loading_free",
    "loading_fence",
    "unloading_free",
    "unloading_fence",
];

/// Runs every planner on the same seeded targets of a scenario set and writes tidy CSV,
/// meta.json and plots.
#[derive(Debug, Parser)]
#[command(name = "bench-planners", version, about, long_about = None)]
pub struct Args {
    /// Scenario: a shipped set name (see --list), a path to a .toml file, or `all` for
    /// the four evaluation sets (loading/unloading, free/fence).
    #[arg(long, default_value = "unloading_fence")]
    pub scenario: String,
    /// Comma-separated planner names (see --list) [default: every registered planner
    /// that can run here].
    #[arg(long, value_delimiter = ',')]
    pub planners: Option<Vec<String>>,
    /// Episodes (seeded targets) per planner and scenario [default: the scenario's
    /// `episodes`, 100 for the shipped sets].
    #[arg(long)]
    pub episodes: Option<u32>,
    /// Base seed of the targets [default: the scenario's `seed`].
    #[arg(long)]
    pub seed: Option<u64>,
    /// Output directory [default: results/bench/<scenario>/, results/bench/all/ for all].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Worker threads [default: the number of cores].
    #[arg(long)]
    pub threads: Option<usize>,
    /// No progress bars and no summary table.
    #[arg(long)]
    pub quiet: bool,
    /// Write the wall-clock timing columns (plan_ms, act_us_*) as 0, so that repeated
    /// runs give byte-identical files.
    #[arg(long)]
    pub no_timings: bool,
    /// Skip the plots (CSV and meta.json only).
    #[arg(long)]
    pub no_plots: bool,
    /// List the scenarios and planners, one line each, and exit.
    #[arg(long)]
    pub list: bool,
}

/// A validated run.
struct Plan {
    scenarios: Vec<Arc<Scenario>>,
    planners: Vec<PlannerEntry>,
    episodes: Option<u32>,
    seed: Option<u64>,
    out: PathBuf,
    threads: usize,
    quiet: bool,
    timings: bool,
    plots: bool,
}

fn load_scenario(spec: &str) -> Result<Scenario, String> {
    let path = Path::new(spec);
    let by_path = spec.ends_with(".toml") || spec.contains('/');
    let r = if by_path {
        Scenario::load(path)
    } else {
        let file = Scenario::shipped_dir().join(format!("{spec}.toml"));
        if !file.is_file() {
            return Err(format!(
                "unknown scenario `{spec}` (shipped: {}; or give a path to a .toml file)",
                shipped_names().join(", ")
            ));
        }
        Scenario::load(&file)
    };
    r.map_err(|e| e.to_string())
}

fn shipped_names() -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(Scenario::shipped_dir())
        .map(|d| {
            d.flatten()
                .filter_map(|e| {
                    let p = e.path();
                    (p.extension().is_some_and(|x| x == "toml"))
                        .then(|| p.file_stem().map(|s| s.to_string_lossy().into_owned()))
                        .flatten()
                })
                .collect()
        })
        .unwrap_or_default();
    names.sort();
    names
}

fn validate(args: &Args, registry: &Registry) -> Result<Plan, String> {
    let specs: Vec<String> = if args.scenario == "all" {
        EVALUATION_SETS.iter().map(|s| s.to_string()).collect()
    } else {
        vec![args.scenario.clone()]
    };
    let scenarios = specs
        .iter()
        .map(|s| load_scenario(s).map(Arc::new))
        .collect::<Result<Vec<_>, _>>()?;
    let planners: Vec<PlannerEntry> = match &args.planners {
        Some(names) => {
            let mut v = Vec::new();
            for n in names {
                let e = registry.get(n).ok_or_else(|| {
                    let known: Vec<&str> = registry.entries.iter().map(|e| e.name).collect();
                    format!("unknown planner `{n}` (registered: {})", known.join(", "))
                })?;
                (e.available)().map_err(|why| format!("planner `{n}` cannot run: {why}"))?;
                v.push(*e);
            }
            v
        }
        None => registry.available().into_iter().copied().collect(),
    };
    if planners.is_empty() {
        return Err("no planner to run".into());
    }
    if args.episodes == Some(0) {
        return Err("--episodes must be at least 1".into());
    }
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if threads == 0 {
        return Err("--threads must be at least 1".into());
    }
    let name = if args.scenario == "all" {
        "all".to_string()
    } else {
        scenarios[0].name.clone()
    };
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
    Ok(Plan {
        scenarios,
        planners,
        episodes: args.episodes,
        seed: args.seed,
        out,
        threads,
        quiet: args.quiet,
        timings: !args.no_timings,
        plots: !args.no_plots,
    })
}

#[allow(clippy::print_stdout)]
fn list(registry: &Registry) {
    println!("scenarios:");
    for n in shipped_names() {
        let d = load_scenario(&n)
            .map(|s| s.description)
            .unwrap_or_else(|e| format!("(invalid: {e})"));
        println!("  {n:<18} {d}");
    }
    println!(
        "  {:<18} the four evaluation sets: {}",
        "all",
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

/// Entry point of the `bench-planners` binary.
pub fn main() -> ExitCode {
    main_with(Args::parse(), &Registry::builtin())
}

/// Runs with parsed arguments and a registry (tests pass their own registry).
#[allow(clippy::print_stdout, clippy::print_stderr)]
pub fn main_with(args: Args, registry: &Registry) -> ExitCode {
    if args.list {
        list(registry);
        return ExitCode::SUCCESS;
    }
    let plan = match validate(&args, registry) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    match execute(&plan) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Each scenario of a run with the configuration it ran under.
pub type Runs = Vec<(Arc<Scenario>, RunConfig)>;

/// Runs every planner of `planners` on every scenario, with a progress bar per scenario
/// (unless `quiet`); `episodes` and `seed` override the scenarios' own. Returns the
/// records and each scenario with the configuration it ran under.
pub fn run_all(
    scenarios: &[Arc<Scenario>],
    planners: &[PlannerEntry],
    episodes: Option<u32>,
    seed: Option<u64>,
    threads: usize,
    timings: bool,
    quiet: bool,
) -> Result<(Vec<EpisodeRecord>, Runs), String> {
    let mut records: Vec<EpisodeRecord> = Vec::new();
    let mut runs = Vec::new();
    for s in scenarios {
        let cfg = RunConfig {
            episodes: episodes.unwrap_or(s.episodes),
            seed: seed.unwrap_or(s.seed),
            threads,
            timings,
        };
        let total = (cfg.episodes as usize * planners.len()) as u64;
        let bar = if quiet {
            ProgressBar::hidden()
        } else {
            let b = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
            b.set_style(
                ProgressStyle::with_template(
                    "{prefix:>16} [{bar:30}] {pos}/{len} episodes {per_sec} eta {eta}",
                )
                .map_err(|e| e.to_string())?
                .progress_chars("=> "),
            );
            b.set_prefix(s.name.clone());
            b
        };
        let recs = run_scenario(s, planners, &cfg, &|done| bar.set_position(done as u64));
        bar.finish();
        records.extend(recs);
        runs.push((Arc::clone(s), cfg));
    }
    Ok((records, runs))
}

/// The `scenarios` entries of `meta.json`: file, episodes, seed and every planner's
/// resolved configuration (or why it could not be built).
pub fn scenarios_meta(
    runs: &[(Arc<Scenario>, RunConfig)],
    planners: &[PlannerEntry],
) -> Vec<serde_json::Value> {
    runs.iter()
        .map(|(s, cfg)| {
            let configs: serde_json::Map<String, serde_json::Value> = planners
                .iter()
                .map(|e| {
                    let c = match (e.build)(s) {
                        Ok(pair) => serde_json::to_value(&pair.config)
                            .unwrap_or_else(|e| serde_json::json!({ "error": e.to_string() })),
                        Err(why) => serde_json::json!({ "error": why.to_string() }),
                    };
                    (e.name.to_string(), c)
                })
                .collect();
            serde_json::json!({
                "name": s.name,
                "file": s.source.display().to_string(),
                "episodes": cfg.episodes,
                "seed": cfg.seed,
                "planner_configs": configs,
            })
        })
        .collect()
}

#[allow(clippy::print_stdout)]
fn execute(plan: &Plan) -> Result<(), String> {
    let t0 = Instant::now();
    let (records, runs) = run_all(
        &plan.scenarios,
        &plan.planners,
        plan.episodes,
        plan.seed,
        plan.threads,
        plan.timings,
        plan.quiet,
    )?;
    let wall_s = t0.elapsed().as_secs_f64();
    let summaries = Summary::all(&records);
    let mut files = PendingFiles::default();
    let out = &plan.out;
    files.add(
        out.join("episodes.csv"),
        episodes_csv(&records).map_err(|e| e.to_string())?,
    );
    files.add(
        out.join("summary.csv"),
        summary_csv(&summaries).map_err(|e| e.to_string())?,
    );
    files.add(out.join("meta.json"), meta(plan, &runs, wall_s)?);
    if plan.plots {
        add_plots(&mut files, out, &runs, &records, &summaries, true)?;
    }
    let written = files
        .commit()
        .map_err(|e| format!("writing {}: {e}", out.display()))?;
    if !plan.quiet {
        print_table(&summaries);
        println!("wall time {wall_s:.1} s ({} threads)", plan.threads);
    }
    println!("wrote {} files to {}", written.len(), out.display());
    Ok(())
}

fn meta(plan: &Plan, runs: &[(Arc<Scenario>, RunConfig)], wall_s: f64) -> Result<Vec<u8>, String> {
    let scenarios = scenarios_meta(runs, &plan.planners);
    let doc = serde_json::json!({
        "tool": "bench-planners",
        "git_revision": git_revision(),
        "versions": versions(),
        "planners": plan.planners.iter().map(|e| e.name).collect::<Vec<_>>(),
        "scenarios": scenarios,
        "threads": plan.threads,
        "timings": plan.timings,
        "wall_time_s": if plan.timings { wall_s } else { 0.0 },
        "machine": machine(),
    });
    serde_json::to_vec_pretty(&doc).map_err(|e| e.to_string())
}

/// Queues the figures of a run: success rates, time and swing box plots and, per
/// scenario, the lift paths from above and from the side, and (with `swing_traces`) the
/// swing of a typical episode per planner.
pub fn add_plots(
    files: &mut PendingFiles,
    out: &Path,
    runs: &[(Arc<Scenario>, RunConfig)],
    records: &[EpisodeRecord],
    summaries: &[Summary],
    swing_traces: bool,
) -> Result<(), String> {
    let wide = (1100, 620);
    let mut add = |v: Vec<(PathBuf, Vec<u8>)>| {
        for (p, b) in v {
            files.add(p, b);
        }
    };
    add(plots::render(
        out,
        "success",
        wide,
        &|a| plots::success(a, summaries),
        &|a| plots::success(a, summaries),
    )?);
    let time = |r: &EpisodeRecord| r.time_s;
    let swing = |r: &EpisodeRecord| r.max_swing_deg;
    let t_title = "Time to target (successful episodes)";
    let s_title = "Largest swing (successful episodes)";
    add(plots::render(
        out,
        "time",
        wide,
        &|a| plots::boxes(a, records, t_title, "time (s)", time),
        &|a| plots::boxes(a, records, t_title, "time (s)", time),
    )?);
    add(plots::render(
        out,
        "max_swing",
        wide,
        &|a| plots::boxes(a, records, s_title, "max swing (deg)", swing),
        &|a| plots::boxes(a, records, s_title, "max swing (deg)", swing),
    )?);
    for (s, _) in runs {
        let mine: Vec<EpisodeRecord> = records
            .iter()
            .filter(|r| r.scenario == s.name)
            .cloned()
            .collect();
        if swing_traces {
            add(plots::render(
                out,
                &format!("swing_trace_{}", s.name),
                wide,
                &|a| plots::swing_trace(a, s, &mine),
                &|a| plots::swing_trace(a, s, &mine),
            )?);
        }
        for (view, tag) in [(View::Top, "top"), (View::Side, "side")] {
            add(plots::render(
                out,
                &format!("paths_{}_{tag}", s.name),
                (900, 800),
                &|a| plots::paths(a, s, &mine, view),
                &|a| plots::paths(a, s, &mine, view),
            )?);
        }
    }
    Ok(())
}

#[allow(clippy::print_stdout)]
fn print_table(summaries: &[Summary]) {
    println!(
        "{:<16} {:<14} {:>8} {:>15} {:>9} {:>11} {:>9} {:>9}",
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
            "{:<16} {:<14} {:>3}/{:<4} {:>6.2}-{:<6.2} {:>9} {:>11} {:>9.2} {:>9.1}",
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
