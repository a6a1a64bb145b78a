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

use crate::meta::{FamilyMeta, Machine, RunMeta, ScenarioMeta};
use crate::metrics::{Criterion, EpisodeRecord, Summary};
use crate::output::{PendingFiles, commit, csv, episodes_csv, git_revision, summary_csv};
use crate::plots::{self, View};
use crate::registry::{PlannerEntry, Registry};
use crate::run::{RunConfig, run_scenario_jobs};
use crate::shard::Shard;
use crate::sweep::{Axis, Cell, Grid};
use crate::trace::Traces;
use serde::{Deserialize, Serialize};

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
    /// The sweep whose cells the scenarios are ([`crate::sweep`]); `None` for a run
    /// of the scenarios as they are.
    pub sweep: Option<SweepRun>,
    /// The slice of the job list to run ([`Shard::WHOLE`] for all of it).
    pub shard: Shard,
    /// What the command line asked for, recorded in `meta.json` so that shards can be
    /// merged ([`merge`]); `None` for plans built in code (not mergeable).
    pub request: Option<Request>,
    /// The scene family whose drawn scenes the scenarios are (`--scenario family:FILE`).
    pub family: Option<FamilyRun>,
    /// Which episodes' traces are written to `traces/` ([`crate::trace`]); a shard
    /// writes none.
    pub traces: Traces,
}

/// A scene family in a plan: its name and description (its scenes are the plan's
/// scenarios, `<name>#<k>`).
#[derive(Debug, Clone)]
pub struct FamilyRun {
    /// The family's name.
    pub name: String,
    /// What it draws.
    pub description: String,
    /// The family file.
    pub file: PathBuf,
}

/// A sweep in a plan: its grid and its cells (the plan's scenarios, in order).
#[derive(Debug, Clone)]
pub struct SweepRun {
    /// The grid.
    pub grid: Grid,
    /// The cells.
    pub cells: Vec<Cell>,
}

/// What a `bench-planners` run was asked for, as `meta.json` records it under
/// `request`: with the same revision and models, it gives the same plan.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Request {
    /// `--scenario`.
    pub scenario: String,
    /// `--set`, in order.
    pub sets: Vec<String>,
    /// `--sweep`, in order, as given.
    pub sweep: Vec<String>,
    /// `--scenes` (scene families only).
    #[serde(default)]
    pub scenes: Option<u32>,
    /// The registry entries run, in order.
    pub planners: Vec<String>,
    /// `--episodes`.
    pub episodes: Option<u32>,
    /// `--seed`.
    pub seed: Option<u64>,
    /// `--success`.
    pub criterion: Criterion,
    /// Whether the plots are drawn.
    pub plots: bool,
    /// Whether wall-clock timings are measured.
    pub timings: bool,
    /// `--traces` (`all`, `failures` or a number), when given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub traces: Option<String>,
}

impl Request {
    /// Resolves the request into a plan (every scenario and cell validated, every
    /// planner built once, before any episode); `planners` `None` takes the registry's
    /// default choice for the scenarios.
    pub fn plan(
        &self,
        registry: &Registry,
        names: Option<&[String]>,
        (out, threads, progress, shard): (PathBuf, NonZeroUsize, bool, Shard),
    ) -> Result<BenchPlan, BenchError> {
        let sets = parse_all(&self.sets, FieldSet::parse)?;
        let axes = parse_all(&self.sweep, Axis::parse)?;
        let grid = Grid::new(axes).map_err(|problem| BenchError::Request {
            what: "--sweep".into(),
            problem: problem.to_string(),
        })?;
        let family_file = self.scenario.strip_prefix(FAMILY_PREFIX);
        if self.scenes.is_some() && family_file.is_none() {
            return Err(BenchError::Request {
                what: "--scenes".into(),
                problem: format!("only for a scene family (--scenario {FAMILY_PREFIX}FILE)"),
            });
        }
        let mut family = None;
        let (scenarios, sweep) = if let Some(file) = family_file {
            if !grid.is_empty() || !sets.is_empty() {
                return Err(BenchError::Request {
                    what: "--sweep/--set".into(),
                    problem: "a scene family draws its own scenes; set fields in its base scenario"
                        .into(),
                });
            }
            let f = crane_core::Family::load(Path::new(file)).map_err(|e| BenchError::Request {
                what: "--scenario".into(),
                problem: e.to_string(),
            })?;
            let n = self.scenes.unwrap_or(f.scenes);
            if n == 0 {
                return Err(BenchError::Request {
                    what: "--scenes".into(),
                    problem: "must be at least 1".into(),
                });
            }
            let drawn = f.draw_scenes(n).map_err(|e| BenchError::Request {
                what: "--scenario".into(),
                problem: e.to_string(),
            })?;
            family = Some(FamilyRun {
                name: f.name.clone(),
                description: f.description.clone(),
                file: f.source.clone(),
            });
            (drawn.into_iter().map(Arc::new).collect(), None)
        } else if grid.is_empty() {
            (resolve_scenarios_with(&self.scenario, &sets)?, None)
        } else {
            let bases: Vec<&str> = if self.scenario == ALL_SETS {
                EVALUATION_SETS.to_vec()
            } else {
                vec![self.scenario.as_str()]
            };
            let cells = crate::sweep::cells(&bases, &sets, &grid)?;
            let scenarios = cells.iter().map(|c| Arc::clone(&c.scenario)).collect();
            (scenarios, Some(SweepRun { grid, cells }))
        };
        let planners = registry.select_for(names, &scenarios)?;
        preflight(&scenarios, &planners)?;
        let episodes = match self.episodes {
            None => None,
            Some(n) => Some(NonZeroU32::new(n).ok_or_else(|| BenchError::Request {
                what: "--episodes".into(),
                problem: "must be at least 1".into(),
            })?),
        };
        let traces = match &self.traces {
            None => Traces::Off,
            Some(t) => t.parse().map_err(|problem| BenchError::Request {
                what: "--traces".into(),
                problem,
            })?,
        };
        if let Some(problem) = traces
            .is_on()
            .then(|| crate::trace::folder_clash(&scenarios))
            .flatten()
        {
            return Err(BenchError::Request {
                what: "--traces".into(),
                problem,
            });
        }
        let request = Request {
            planners: planners.iter().map(|e| e.name.to_string()).collect(),
            ..self.clone()
        };
        Ok(BenchPlan {
            scenarios,
            planners,
            episodes,
            seed: self.seed,
            out,
            threads,
            timings: self.timings,
            plots: self.plots,
            progress,
            criterion: self.criterion,
            sweep,
            shard,
            request: Some(request),
            family,
            traces,
        })
    }
}

fn parse_all<T, E: std::fmt::Display>(
    specs: &[String],
    f: fn(&str) -> Result<T, E>,
) -> Result<Vec<T>, BenchError> {
    specs
        .iter()
        .map(|s| {
            f(s).map_err(|problem| BenchError::Request {
                what: s.clone(),
                problem: problem.to_string(),
            })
        })
        .collect()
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
            e.build(s).map_err(|source| BenchError::Build {
                planner: e.name.to_string(),
                scenario: s.name.clone(),
                source: Box::new(source),
            })?;
        }
    }
    Ok(())
}

/// Runs `plan` and writes its files into `plan.out` (all or, on an error, none); every
/// planner is built for every scenario first ([`preflight`]). A shard of a run
/// ([`BenchPlan::shard`]) writes its part of the tables, no plots, and `records.bin`
/// for [`merge`].
pub fn run_benchmark(plan: &BenchPlan) -> Result<BenchReport, BenchError> {
    preflight(&plan.scenarios, &plan.planners)?;
    if !plan.shard.is_whole() && plan.request.is_none() {
        return Err(BenchError::Request {
            what: "--shard".into(),
            problem: "a shard records its request for the merge; this plan has none".into(),
        });
    }
    let t0 = Instant::now();
    let (records, runs) = run_shard(
        &plan.scenarios,
        &plan.planners,
        &Sweep {
            episodes: plan.episodes,
            seed: plan.seed,
            threads: plan.threads,
            timings: plan.timings,
            progress: plan.progress,
            criterion: plan.criterion,
            traces: plan.traces,
        },
        plan.shard,
    )?;
    let wall_s = t0.elapsed().as_secs_f64();
    write_run(plan, records, &runs, wall_s, None, None)
}

/// Writes a run's files: the tables, `meta.json` and (for a whole run with plots) the
/// figures; a shard also `records.bin`. `merged` lists the shard directories a merge
/// read.
fn write_run(
    plan: &BenchPlan,
    mut records: Vec<EpisodeRecord>,
    runs: &Runs,
    wall_s: f64,
    merged: Option<&[PathBuf]>,
    shard_traces: Option<Vec<(PathBuf, Vec<u8>)>>,
) -> Result<BenchReport, BenchError> {
    let mut traced = Vec::new();
    for r in &mut records {
        if let Some(t) = r.full.take() {
            traced.push((r.clone(), *t));
        }
    }
    let summaries = Summary::all(&records);
    let pooled = pooled_by_model(&records, &plan.planners);
    let mut files = PendingFiles::default();
    let out = &plan.out;
    add_tables(&mut files, out, &records, &summaries)?;
    if let Some(joined) = shard_traces {
        for (p, b) in joined {
            files.add(p, b);
        }
    } else if plan.traces.is_on() {
        let shown: Vec<Arc<Scenario>> = plan
            .scenarios
            .iter()
            .filter(|s| traced.iter().any(|(r, _)| r.scenario == s.name))
            .cloned()
            .collect();
        crate::trace::add_traces(&mut files, out, &traced, &shown)?;
    }
    let whole = plan.shard.is_whole();
    if let Some(sw) = &plan.sweep {
        crate::sweep::add_sweep_outputs(
            &mut files,
            out,
            &sw.grid,
            &sw.cells,
            &pooled,
            (plan.criterion, plan.plots && whole),
        )?;
    }
    let mut meta = RunMeta {
        tool: "bench-planners".into(),
        git_revision: git_revision(),
        versions: crate::meta::versions(),
        planners: plan.planners.iter().map(|e| e.name.to_string()).collect(),
        scenarios: ScenarioMeta::of_runs(runs, &plan.planners),
        threads: plan.threads.get(),
        timings: plan.timings,
        success_criterion: plan.criterion,
        wall_time_s: if plan.timings { wall_s } else { 0.0 },
        machine: Machine::here(),
        request: plan.request.clone(),
        family: None,
        shard: None,
        merged_from: None,
    };
    if let Some(f) = &plan.family {
        meta.family = Some(FamilyMeta {
            name: f.name.clone(),
            description: f.description.clone(),
            file: f.file.display().to_string(),
            scenes: plan.scenarios.len(),
        });
        add_family_outputs(&mut files, out, f, (runs, &pooled), plan.plots && whole)?;
    }
    if !whole {
        meta.shard = Some(plan.shard);
        files.add(
            out.join("records.bin"),
            crate::shard::records_bytes(&records),
        );
    }
    if let Some(dirs) = merged {
        meta.merged_from = Some(dirs.iter().map(|d| d.display().to_string()).collect());
    }
    files.add(out.join("meta.json"), crate::meta::json_bytes(&meta)?);
    if plan.plots && whole && plan.sweep.is_none() && plan.family.is_none() {
        let title = "Success rate (95 % Wilson interval)";
        add_plots(
            &mut files,
            out,
            runs,
            &records,
            &summaries,
            true,
            (title, &[]),
        )?;
    }
    let written = commit(files, out)?;
    if plan.traces.is_on() {
        // What an earlier run traced and this one did not would not match the index.
        crate::trace::prune(out, &written).map_err(|source| BenchError::Write {
            dir: out.join("traces"),
            source,
        })?;
    }
    // A family's printed table is over all its scenes.
    let pooled = match &plan.family {
        Some(f) => pooled
            .into_iter()
            .map(|r| EpisodeRecord {
                scenario: f.name.clone(),
                ..r
            })
            .collect(),
        None => pooled,
    };
    Ok(BenchReport {
        summaries,
        pooled: Summary::all(&pooled),
        wall_s,
        written,
    })
}

/// `--scenario family:FILE` names a scene family file ([`crane_core::family`]).
pub const FAMILY_PREFIX: &str = "family:";

/// Column names of `family_summary.csv`.
pub const FAMILY_COLUMNS: [&str; 15] = [
    "family",
    "planner",
    "scenes",
    "episodes",
    "success_rate",
    "success_ci_low",
    "success_ci_high",
    "set_down_rate",
    "placement_rate",
    "reach_rate",
    "scene_rate_min",
    "scene_rate_median",
    "scene_rate_max",
    "time_ratio_median",
    "max_swing_deg_median",
];

/// Queues a family's `family_summary.csv` (per planner, a PPO model's seeds pooled: the
/// rates over every scene's episodes with the Wilson interval, the spread of the
/// scenes' own rates) and, with `plots`, its success, time and swing figures over the
/// pooled scenes.
fn add_family_outputs(
    files: &mut PendingFiles,
    out: &Path,
    f: &FamilyRun,
    (runs, pooled): (&Runs, &[EpisodeRecord]),
    plots: bool,
) -> Result<(), BenchError> {
    let per_scene = Summary::all(pooled);
    let all: Vec<EpisodeRecord> = pooled
        .iter()
        .map(|r| EpisodeRecord {
            scenario: f.name.clone(),
            ..r.clone()
        })
        .collect();
    let totals = Summary::all(&all);
    files.add(
        out.join("family_summary.csv"),
        csv("family_summary.csv", family_csv(f, &per_scene, &totals))?,
    );
    if plots {
        let title = format!(
            "Success rate over {} drawn scenes (95 % Wilson interval)",
            per_scene
                .iter()
                .map(|s| &s.scenario)
                .collect::<std::collections::BTreeSet<_>>()
                .len()
        );
        add_plots(files, out, &[], &all, &totals, false, (&title, &[]))?;
        // The lift paths over the first scenes, to see what was drawn.
        for (s, _) in runs.iter().take(FAMILY_PATH_PLOTS) {
            let mine: Vec<EpisodeRecord> = pooled
                .iter()
                .filter(|r| r.scenario == s.name)
                .cloned()
                .collect();
            let stem = s.name.replace('#', "_");
            for (view, tag) in [(View::Top, "top"), (View::Side, "side")] {
                for (p, b) in plots::render(
                    out,
                    &format!("paths_{stem}_{tag}"),
                    (900, 800),
                    &|a| plots::paths(a, s, &mine, view),
                    &|a| plots::paths(a, s, &mine, view),
                )? {
                    files.add(p, b);
                }
            }
        }
    }
    Ok(())
}

/// The bytes of `family_summary.csv`: per planner of `totals` (the family's episodes
/// pooled), with the spread of the rates in `per_scene`.
fn family_csv(
    f: &FamilyRun,
    per_scene: &[Summary],
    totals: &[Summary],
) -> std::io::Result<Vec<u8>> {
    let mut w = ::csv::Writer::from_writer(Vec::new());
    w.write_record(FAMILY_COLUMNS)
        .map_err(std::io::Error::other)?;
    for t in totals {
        let mut rates: Vec<f64> = per_scene
            .iter()
            .filter(|s| s.planner == t.planner)
            .map(|s| s.success_rate)
            .collect();
        rates.sort_by(f64::total_cmp);
        let q = crate::metrics::quartiles(&rates);
        w.write_record([
            f.name.clone(),
            t.planner.clone(),
            rates.len().to_string(),
            t.episodes.to_string(),
            crate::output::num(t.success_rate, 4),
            crate::output::num(t.success_ci_low, 4),
            crate::output::num(t.success_ci_high, 4),
            crate::output::num(t.set_down_rate[0], 4),
            crate::output::num(t.placement_rate[0], 4),
            crate::output::num(t.reach_rate[0], 4),
            crate::output::num(rates.first().copied().unwrap_or(f64::NAN), 2),
            crate::output::num(q[0], 2),
            crate::output::num(rates.last().copied().unwrap_or(f64::NAN), 2),
            crate::output::num(t.time_ratio_median, 3),
            crate::output::num(t.max_swing_deg[0], 3),
        ])
        .map_err(std::io::Error::other)?;
    }
    w.into_inner()
        .map_err(|e| std::io::Error::other(e.to_string()))
}

/// The scenes of a family whose lift paths are drawn.
const FAMILY_PATH_PLOTS: usize = 3;

/// Joins the output directories of every shard of one run into `out`: the same
/// `episodes.csv`, `summary.csv`, `sweep.csv` and plots as the whole run (byte for byte
/// with `--no-timings`), and a `meta.json` that lists the shards. Refuses, before
/// writing anything, directories that are not shards of one request, revision and
/// versions, or that miss or repeat a shard.
pub fn merge(
    dirs: &[PathBuf],
    out: &Path,
    registry: &Registry,
    threads: NonZeroUsize,
) -> Result<BenchReport, BenchError> {
    let refuse = |problem: String| BenchError::Merge { problem };
    let mut metas: Vec<RunMeta> = Vec::new();
    for d in dirs {
        let path = d.join("meta.json");
        let text = std::fs::read(&path).map_err(|e| refuse(format!("{}: {e}", path.display())))?;
        let meta = serde_json::from_slice(&text)
            .map_err(|e| refuse(format!("{}: {e}", path.display())))?;
        metas.push(meta);
    }
    let Some(first) = metas.first() else {
        return Err(refuse("name the shard directories to merge".into()));
    };
    fn json<T: Serialize>(v: &T) -> String {
        serde_json::to_string(v).unwrap_or_default()
    }
    for (d, m) in dirs.iter().zip(&metas) {
        // The fields the shards of one run share, compared as meta.json writes them.
        let shared = [
            ("tool", json(&m.tool), json(&first.tool)),
            (
                "git_revision",
                json(&m.git_revision),
                json(&first.git_revision),
            ),
            ("versions", json(&m.versions), json(&first.versions)),
            ("request", json(&m.request), json(&first.request)),
            ("planners", json(&m.planners), json(&first.planners)),
        ];
        if let Some((key, a, b)) = shared.into_iter().find(|(_, a, b)| a != b) {
            return Err(refuse(format!(
                "{} differs from {} in `{key}`: {a} against {b}",
                d.display(),
                dirs[0].display(),
            )));
        }
    }
    let mut shards = Vec::new();
    for (d, m) in dirs.iter().zip(&metas) {
        let shard = m.shard.ok_or_else(|| {
            refuse(format!(
                "{} is not a shard's output (no `shard` in meta.json)",
                d.display()
            ))
        })?;
        shards.push(shard);
    }
    let count = shards[0].count;
    let mut seen = vec![false; count as usize];
    for (d, s) in dirs.iter().zip(&shards) {
        if s.count != count {
            return Err(refuse(format!(
                "{} is shard {s} of another split than {}/{count}",
                d.display(),
                shards[0].index
            )));
        }
        if std::mem::replace(&mut seen[s.index as usize], true) {
            return Err(refuse(format!(
                "shard {s} is given twice ({})",
                d.display()
            )));
        }
    }
    if let Some(missing) = seen.iter().position(|x| !x) {
        return Err(refuse(format!("shard {missing}/{count} is missing")));
    }
    let request: Request = first.request.clone().ok_or_else(|| {
        refuse(format!(
            "{}: meta.json has no readable `request`",
            dirs[0].display()
        ))
    })?;
    let plan = request.plan(
        registry,
        Some(&request.planners),
        (out.to_path_buf(), threads, false, Shard::WHOLE),
    )?;
    let mut records = Vec::new();
    for d in dirs {
        let path = d.join("records.bin");
        let bytes = std::fs::read(&path).map_err(|e| refuse(format!("{}: {e}", path.display())))?;
        records
            .extend(crate::shard::read_records(&bytes, &path).map_err(|e| refuse(e.to_string()))?);
    }
    // The whole run's order: scenarios, then planners, then episodes.
    let scenario_at = |name: &str| plan.scenarios.iter().position(|s| s.name == name);
    let planner_at = |name: &str| plan.planners.iter().position(|e| e.name == name);
    let mut keyed = Vec::with_capacity(records.len());
    for r in records {
        let (Some(si), Some(pi)) = (scenario_at(&r.scenario), planner_at(&r.planner)) else {
            return Err(refuse(format!(
                "a record of {} / {} that the request does not hold",
                r.scenario, r.planner
            )));
        };
        keyed.push(((si, pi, r.episode), r));
    }
    keyed.sort_by_key(|(k, _)| *k);
    let expected: usize = plan
        .scenarios
        .iter()
        .map(|s| plan.episodes.map_or(s.episodes, NonZeroU32::get) as usize * plan.planners.len())
        .sum();
    if keyed.len() != expected || keyed.windows(2).any(|w| w[0].0 == w[1].0) {
        return Err(refuse(format!(
            "the shards hold {} records; the run has {expected} episodes",
            keyed.len()
        )));
    }
    let runs: Runs = plan
        .scenarios
        .iter()
        .map(|s| {
            (
                Arc::clone(s),
                RunConfig {
                    episodes: plan.episodes.map_or(s.episodes, NonZeroU32::get),
                    seed: plan.seed.unwrap_or(s.seed),
                    threads: plan.threads.get(),
                    timings: plan.timings,
                    criterion: plan.criterion,
                    traces: Traces::Off,
                },
            )
        })
        .collect();
    let wall_s: f64 = metas.iter().map(|m| m.wall_time_s).sum();
    let shard_traces = if plan.traces.is_on() {
        let order = |s: &str, p: &str, e: u32| Some((scenario_at(s)?, planner_at(p)?, e));
        Some(crate::trace::merge_traces(dirs, out, &order).map_err(|e| refuse(e.to_string()))?)
    } else {
        None
    };
    write_run(
        &plan,
        keyed.into_iter().map(|(_, r)| r).collect(),
        &runs,
        wall_s,
        Some(dirs),
        shard_traces,
    )
}

/// `records` with each PPO seed entry's episodes under its model's name
/// (`ppo-model1-s3` as `ppo-model1`).
pub(crate) fn pooled_by_model(
    records: &[EpisodeRecord],
    entries: &[PlannerEntry],
) -> Vec<EpisodeRecord> {
    records
        .iter()
        .map(|r| EpisodeRecord {
            planner: entries
                .iter()
                .find(|e| e.name == r.planner)
                .map_or_else(|| r.planner.clone(), |e| e.group().to_string()),
            ..r.clone()
        })
        .collect()
}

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
    /// Which episodes' full traces are kept.
    pub traces: Traces,
}

/// Each scenario of a run with the configuration it ran under.
pub(crate) type Runs = Vec<(Arc<Scenario>, RunConfig)>;

/// Runs every planner of `planners` on every scenario, with one progress bar over all
/// of them when `sweep.progress`. Returns the records and each scenario with the
/// configuration it ran under.
pub(crate) fn run_all(
    scenarios: &[Arc<Scenario>],
    planners: &[PlannerEntry],
    sweep: &Sweep,
) -> Result<(Vec<EpisodeRecord>, Runs), BenchError> {
    run_shard(scenarios, planners, sweep, Shard::WHOLE)
}

/// [`run_all`] for the jobs of `shard` only.
pub(crate) fn run_shard(
    scenarios: &[Arc<Scenario>],
    planners: &[PlannerEntry],
    sweep: &Sweep,
    shard: Shard,
) -> Result<(Vec<EpisodeRecord>, Runs), BenchError> {
    let cfgs: Vec<RunConfig> = scenarios
        .iter()
        .map(|s| RunConfig {
            episodes: sweep.episodes.map_or(s.episodes, NonZeroU32::get),
            seed: sweep.seed.unwrap_or(s.seed),
            threads: sweep.threads.get(),
            timings: sweep.timings,
            criterion: sweep.criterion,
            traces: sweep.traces,
        })
        .collect();
    let jobs: Vec<usize> = cfgs
        .iter()
        .map(|c| c.episodes as usize * planners.len())
        .collect();
    let mine = |offset: usize, n: usize| (0..n).filter(|j| shard.takes(offset + j)).count();
    let mut total = 0usize;
    let mut offset = 0usize;
    for n in &jobs {
        total += mine(offset, *n);
        offset += n;
    }
    let bar = if sweep.progress {
        let b = ProgressBar::with_draw_target(Some(total as u64), ProgressDrawTarget::stderr());
        b.set_style(
            ProgressStyle::with_template(
                "{prefix:>16} [{bar:30}] {pos}/{len} episodes {per_sec} eta {eta}",
            )?
            .progress_chars("=> "),
        );
        b
    } else {
        ProgressBar::hidden()
    };
    let mut records: Vec<EpisodeRecord> = Vec::new();
    let mut runs = Vec::new();
    let mut offset = 0usize;
    let mut before = 0u64;
    for ((s, cfg), n) in scenarios.iter().zip(cfgs).zip(jobs) {
        bar.set_prefix(s.name.clone());
        let keep = |j: usize| shard.takes(offset + j);
        let recs = run_scenario_jobs(s, planners, &cfg, &keep, &|done| {
            bar.set_position(before + done as u64);
        });
        before += recs.len() as u64;
        offset += n;
        records.extend(recs);
        runs.push((Arc::clone(s), cfg));
    }
    bar.finish();
    Ok((records, runs))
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
    let time = |r: &EpisodeRecord| r.metrics.time_s;
    let swing = |r: &EpisodeRecord| r.metrics.max_swing_deg;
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
        add(plots::render(
            out,
            &format!("paths_{}_3d", s.name),
            (1000, 900),
            &|a| crate::plots3d::paths_3d(a, s, &mine),
            &|a| crate::plots3d::paths_3d(a, s, &mine),
        )?);
    }
    Ok(())
}
