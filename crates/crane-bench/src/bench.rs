//! Running a benchmark: every planner of a plan on the same seeded targets of its
//! scenarios, then `episodes.csv`, `summary.csv`, `meta.json` and the plots written
//! together into the output directory (see the crate docs). `bench-planners` builds
//! the [`BenchPlan`] from its command line and calls [`run_benchmark`].

use std::num::{NonZeroU32, NonZeroUsize};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use crane_core::{FieldSet, Scenario, ScenarioError};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::error::BenchError;

use crate::metrics::{Criterion, EpisodeRecord, Summary};
use crate::output::{PendingFiles, episodes_csv, git_revision, machine, summary_csv, versions};
use crate::plots::{self, View};
use crate::registry::PlannerEntry;
use crate::run::{RunConfig, run_scenario};

/// The evaluation sets that [`ALL_SETS`] stands for (the paper's Table 3 tasks).
pub const EVALUATION_SETS: [&str; 4] = [
    "loading_free",
    "loading_fence",
    "unloading_free",
    "unloading_fence",
];

/// The name that stands for the four [`EVALUATION_SETS`].
pub const ALL_SETS: &str = "all";

/// The scenarios `spec` stands for: the four [`EVALUATION_SETS`] for [`ALL_SETS`],
/// else the one scenario [`Scenario::resolve`] finds (a shipped name or a path).
pub fn resolve_scenarios(spec: &str) -> Result<Vec<Arc<Scenario>>, ScenarioError> {
    resolve_scenarios_with(spec, &[])
}

/// [`resolve_scenarios`] with `sets` applied to every scenario's fields before it is
/// validated (see [`crane_core::overrides`]).
pub fn resolve_scenarios_with(
    spec: &str,
    sets: &[FieldSet],
) -> Result<Vec<Arc<Scenario>>, ScenarioError> {
    if spec == ALL_SETS {
        EVALUATION_SETS
            .iter()
            .map(|s| Scenario::resolve_with(s, sets).map(Arc::new))
            .collect()
    } else {
        Ok(vec![Arc::new(Scenario::resolve_with(spec, sets)?)])
    }
}

/// A benchmark to run: which planners on which scenarios, how, and where to write.
#[derive(Debug, Clone)]
pub struct BenchPlan {
    /// The scenarios, each run in turn.
    pub scenarios: Vec<Arc<Scenario>>,
    /// The planners, each run on the same targets.
    pub planners: Vec<PlannerEntry>,
    /// Episodes per planner and scenario; `None` takes each scenario's `episodes`.
    pub episodes: Option<NonZeroU32>,
    /// Base seed of the targets; `None` takes each scenario's `seed`.
    pub seed: Option<u64>,
    /// The output directory (created if missing).
    pub out: PathBuf,
    /// Worker threads.
    pub threads: NonZeroUsize,
    /// Measure wall-clock timings; without, they are written as 0 (byte-identical
    /// reruns).
    pub timings: bool,
    /// Draw the plots.
    pub plots: bool,
    /// Show a progress bar per scenario on stderr.
    pub progress: bool,
    /// Which episodes count as successes in the rates, plots and medians.
    pub criterion: Criterion,
}

/// What a benchmark wrote.
#[derive(Debug, Clone)]
pub struct BenchReport {
    /// One summary per scenario and planner, in the order of `summary.csv`.
    pub summaries: Vec<Summary>,
    /// The same with each PPO model's seeds pooled under the model's name
    /// (`ppo-model1-s0`, ... as `ppo-model1`): what the command prints.
    pub pooled: Vec<Summary>,
    /// Wall time of the episodes (s).
    pub wall_s: f64,
    /// The files written.
    pub written: Vec<PathBuf>,
}

/// Builds every planner for every scenario once, before any episode, so that a model
/// file that does not load or does not fit (another task, layout or observation size)
/// stops the run with an error naming the file and the problem, not as a column of
/// failed episodes.
pub fn preflight(scenarios: &[Arc<Scenario>], planners: &[PlannerEntry]) -> Result<(), BenchError> {
    for s in scenarios {
        for e in planners {
            (e.build)(s).map_err(|source| BenchError::Build {
                planner: e.name.to_string(),
                scenario: s.name.clone(),
                source: Box::new(source),
            })?;
        }
    }
    Ok(())
}

/// Runs `plan` and writes its files into `plan.out` (all or, on an error, none); every
/// planner is built for every scenario first ([`preflight`]).
pub fn run_benchmark(plan: &BenchPlan) -> Result<BenchReport, BenchError> {
    preflight(&plan.scenarios, &plan.planners)?;
    let t0 = Instant::now();
    let (records, runs) = run_all(
        &plan.scenarios,
        &plan.planners,
        &Sweep {
            episodes: plan.episodes,
            seed: plan.seed,
            threads: plan.threads,
            timings: plan.timings,
            progress: plan.progress,
            criterion: plan.criterion,
        },
    )?;
    let wall_s = t0.elapsed().as_secs_f64();
    let summaries = Summary::all(&records);
    let mut files = PendingFiles::default();
    let out = &plan.out;
    add_tables(&mut files, out, &records, &summaries)?;
    let doc = serde_json::json!({
        "tool": "bench-planners",
        "git_revision": git_revision(),
        "versions": versions(),
        "planners": plan.planners.iter().map(|e| e.name).collect::<Vec<_>>(),
        "scenarios": scenarios_meta(&runs, &plan.planners)?,
        "threads": plan.threads.get(),
        "timings": plan.timings,
        "success_criterion": plan.criterion.name(),
        "wall_time_s": if plan.timings { wall_s } else { 0.0 },
        "machine": machine(),
    });
    files.add(out.join("meta.json"), serde_json::to_vec_pretty(&doc)?);
    if plan.plots {
        let title = "Success rate (95 % Wilson interval)";
        add_plots(
            &mut files,
            out,
            &runs,
            &records,
            &summaries,
            true,
            (title, &[]),
        )?;
    }
    let written = commit(files, out)?;
    Ok(BenchReport {
        summaries,
        pooled: Summary::all(&pooled_by_model(&records)),
        wall_s,
        written,
    })
}

/// `records` with each PPO seed entry's episodes under its model's name
/// (`ppo-model1-s3` as `ppo-model1`).
pub(crate) fn pooled_by_model(records: &[EpisodeRecord]) -> Vec<EpisodeRecord> {
    records
        .iter()
        .map(|r| EpisodeRecord {
            planner: crate::registry::group_of(&r.planner)
                .unwrap_or(&r.planner)
                .to_string(),
            ..r.clone()
        })
        .collect()
}

/// The bytes of the CSV file `file`, or the error naming it.
/// Queues `episodes.csv` and `summary.csv` of a run under `out`.
pub(crate) fn add_tables(
    files: &mut PendingFiles,
    out: &Path,
    records: &[EpisodeRecord],
    summaries: &[Summary],
) -> Result<(), BenchError> {
    files.add(
        out.join("episodes.csv"),
        csv("episodes.csv", episodes_csv(records))?,
    );
    files.add(
        out.join("summary.csv"),
        csv("summary.csv", summary_csv(summaries))?,
    );
    Ok(())
}

pub(crate) fn csv(
    file: &'static str,
    bytes: std::io::Result<Vec<u8>>,
) -> Result<Vec<u8>, BenchError> {
    bytes.map_err(|source| BenchError::Csv { file, source })
}

/// Writes the queued files into `out`.
pub(crate) fn commit(files: PendingFiles, out: &Path) -> Result<Vec<PathBuf>, BenchError> {
    files.commit().map_err(|source| BenchError::Write {
        dir: out.to_path_buf(),
        source,
    })
}

/// How the scenarios of a run are swept.
pub(crate) struct Sweep {
    /// Episodes per planner and scenario (else the scenario's).
    pub episodes: Option<NonZeroU32>,
    /// Base seed of the targets (else the scenario's).
    pub seed: Option<u64>,
    /// Worker threads.
    pub threads: NonZeroUsize,
    /// Measure wall-clock timings.
    pub timings: bool,
    /// Show a progress bar per scenario.
    pub progress: bool,
    /// Which episodes count as successes.
    pub criterion: Criterion,
}

/// Each scenario of a run with the configuration it ran under.
pub(crate) type Runs = Vec<(Arc<Scenario>, RunConfig)>;

/// Runs every planner of `planners` on every scenario, with a progress bar per scenario
/// when `sweep.progress`. Returns the records and each scenario with the configuration
/// it ran under.
pub(crate) fn run_all(
    scenarios: &[Arc<Scenario>],
    planners: &[PlannerEntry],
    sweep: &Sweep,
) -> Result<(Vec<EpisodeRecord>, Runs), BenchError> {
    let mut records: Vec<EpisodeRecord> = Vec::new();
    let mut runs = Vec::new();
    for s in scenarios {
        let cfg = RunConfig {
            episodes: sweep.episodes.map_or(s.episodes, NonZeroU32::get),
            seed: sweep.seed.unwrap_or(s.seed),
            threads: sweep.threads.get(),
            timings: sweep.timings,
            criterion: sweep.criterion,
        };
        let total = (cfg.episodes as usize * planners.len()) as u64;
        let bar = if sweep.progress {
            let b = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
            b.set_style(
                ProgressStyle::with_template(
                    "{prefix:>16} [{bar:30}] {pos}/{len} episodes {per_sec} eta {eta}",
                )?
                .progress_chars("=> "),
            );
            b.set_prefix(s.name.clone());
            b
        } else {
            ProgressBar::hidden()
        };
        let recs = run_scenario(s, planners, &cfg, &|done| bar.set_position(done as u64));
        bar.finish();
        records.extend(recs);
        runs.push((Arc::clone(s), cfg));
    }
    Ok((records, runs))
}

/// The `scenarios` entries of `meta.json`: file, episodes, seed and every planner's
/// resolved configuration ([`crate::registry::PlannerConfig`] as JSON), or
/// `{"error": why}` for a planner that could not be built for the scenario.
pub(crate) fn scenarios_meta(
    runs: &[(Arc<Scenario>, RunConfig)],
    planners: &[PlannerEntry],
) -> Result<Vec<serde_json::Value>, BenchError> {
    let mut out = Vec::new();
    for (s, cfg) in runs {
        let mut configs = serde_json::Map::new();
        for e in planners {
            let c = match (e.build)(s) {
                Ok(pair) => serde_json::to_value(&pair.config)?,
                Err(why) => serde_json::json!({ "error": why.to_string() }),
            };
            configs.insert(e.name.to_string(), c);
        }
        let mut doc = serde_json::json!({
            "name": s.name,
            "file": s.source.display().to_string(),
            "episodes": cfg.episodes,
            "seed": cfg.seed,
            "planner_configs": configs,
        });
        if !s.overrides.is_empty() {
            doc["overrides"] = s.overrides.iter().map(ToString::to_string).collect();
        }
        out.push(doc);
    }
    Ok(out)
}

/// Queues the figures of a run: success rates (titled `success_title`, with `reference`
/// values, (planner, scenario, rate), marked beside the bars), time and swing box plots and, per
/// scenario, the lift paths from above and from the side, and (with `swing_traces`) the
/// swing of a typical episode per planner.
pub(crate) fn add_plots(
    files: &mut PendingFiles,
    out: &Path,
    runs: &[(Arc<Scenario>, RunConfig)],
    records: &[EpisodeRecord],
    summaries: &[Summary],
    swing_traces: bool,
    (success_title, reference): (&str, &[(String, String, f64)]),
) -> Result<(), BenchError> {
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
        &|a| plots::success(a, summaries, success_title, reference),
        &|a| plots::success(a, summaries, success_title, reference),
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
