//! The paper's Table 3 (Xiao et al., section 3.2) with this workspace's planners: the
//! four evaluation tasks (loading and unloading, without and with the fence), 100
//! seeded targets each, for every training seed of the PPO models under both protocols
//! (the paper's: models #1, #2 and the extended one trained on loading scenes only and
//! run on every task, and #2 trained and run with the paper's lidar, whose rays hit
//! everything; per task: #1 and #2 with one policy per task), `rrt-mpc` and
//! `direct-mpc`.
//!
//! [`write_table3`] writes into [`TablePlan::out`] (`results/paper/` for
//! `paper-table3`): `table3.csv` (one row per planner and task: the mean over seeds,
//! the interquartile mean, a stratified bootstrap interval, the range), `table3_seeds.csv`
//! (one row per PPO training seed and task), `table3.md` (the same beside the paper's
//! numbers), `episodes.csv` and `summary.csv` of every run behind it, `meta.json`, and
//! the figures: success rates with the paper's values marked, time and swing box plots,
//! the lift paths of each task (Figures 6 and 7) and the learning curves of the models
//! (Figure 3: the mean over seeds with the interquartile band).

use std::num::{NonZeroU32, NonZeroUsize};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use crane_core::overrides::FieldSet;
use crane_core::{LidarSees, Scenario, TaskKind};

use crate::bench::{
    EVALUATION_SETS, Runs, Sweep, add_plots, add_tables, pooled_by_model, preflight, run_all,
};
use crate::error::BenchError;
use crate::meta::{BootstrapMeta, LidarBatchMeta, Machine, ScenarioMeta, TableMeta};
use crate::metrics::{Criterion, EpisodeRecord, Summary};
use crate::output::{PendingFiles, commit, csv, git_revision};
use crate::plots::{self, Band, Curve};
use crate::registry::{PlannerEntry, Protocol, Registry, models_dir, run_dir_in};
use crate::stats;

/// The planners of the table, in row order: a PPO model's name stands for all its
/// training seeds.
pub const TABLE_PLANNERS: [&str; 8] = [
    "ppo-model1",
    "ppo-model2",
    "ppo-model2lidar",
    "ppo-extended",
    "ppo-model1-pertask",
    "ppo-model2-pertask",
    "rrt-mpc",
    "direct-mpc",
];

/// The paper's Table 3 (success rate over 100 targets, tasks in [`EVALUATION_SETS`]
/// order), for the rows of the paper's protocol.
pub const PAPER_TABLE3: [(&str, [f64; 4]); 2] = [
    ("ppo-model1", [1.00, 0.99, 1.00, 0.98]),
    ("ppo-model2", [1.00, 0.54, 0.98, 0.47]),
];

/// One row of `table3.csv`: a planner on a task over its training seeds; the columns
/// the fields in order, each with its cell's format.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct Table3Row {
    /// Planner (a PPO model's name for all its seeds).
    pub planner: String,
    /// `paper`, `per-task`, or `none` for the classical planners.
    pub protocol: String,
    /// The evaluation task.
    pub task: String,
    /// Training seeds pooled (1 for the classical planners).
    pub seeds: usize,
    /// Episodes per seed.
    pub episodes: u32,
    /// Mean over seeds of the success rate (reach).
    #[serde(with = "crane_core::cells::dp4")]
    pub success_rate: f64,
    /// Interquartile mean over seeds.
    #[serde(with = "crane_core::cells::dp4")]
    pub success_rate_iqm: f64,
    /// 95 % stratified bootstrap interval, lower end.
    #[serde(with = "crane_core::cells::dp4")]
    pub success_ci_low: f64,
    /// 95 % stratified bootstrap interval, upper end.
    #[serde(with = "crane_core::cells::dp4")]
    pub success_ci_high: f64,
    /// Lowest seed's success rate.
    #[serde(with = "crane_core::cells::dp2")]
    pub success_rate_min: f64,
    /// Highest seed's success rate.
    #[serde(with = "crane_core::cells::dp2")]
    pub success_rate_max: f64,
    /// Mean over seeds of the set-down rate (the lift's real ending: the load at rest on
    /// its support).
    #[serde(with = "crane_core::cells::dp4")]
    pub set_down_rate: f64,
    /// Its bootstrap interval, lower end.
    #[serde(with = "crane_core::cells::dp4")]
    pub set_down_ci_low: f64,
    /// Its bootstrap interval, upper end.
    #[serde(with = "crane_core::cells::dp4")]
    pub set_down_ci_high: f64,
    /// Median time to target over the successful episodes of all seeds (s).
    #[serde(with = "crane_core::cells::dp2")]
    pub time_s_median: f64,
    /// Median of the largest swing over the successful episodes of all seeds (deg).
    #[serde(with = "crane_core::cells::dp3")]
    pub max_swing_deg_median: f64,
    /// The paper's success rate, where it gives one.
    #[serde(with = "crane_core::cells::dp2")]
    pub paper_success_rate: f64,
}

/// One row of `table3_seeds.csv`: one PPO training seed on a task.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct Table3SeedRow {
    /// The PPO model.
    pub planner: String,
    /// Its protocol.
    pub protocol: String,
    /// The evaluation task.
    pub task: String,
    /// The training seed.
    pub seed: u64,
    /// Episodes.
    pub episodes: u32,
    /// Success rate (reach).
    #[serde(with = "crane_core::cells::dp2")]
    pub success_rate: f64,
    /// Set-down rate.
    #[serde(with = "crane_core::cells::dp2")]
    pub set_down_rate: f64,
    /// Median time to target over its successful episodes (s).
    #[serde(with = "crane_core::cells::dp2")]
    pub time_s_median: f64,
    /// Median of the largest swing over its successful episodes (deg).
    #[serde(with = "crane_core::cells::dp3")]
    pub max_swing_deg_median: f64,
}

/// How to run Table 3 and where to write it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TablePlan {
    /// The output directory (created if missing).
    pub out: PathBuf,
    /// Episodes (seeded targets) per planner and task; `None` takes the scenario's
    /// (100).
    pub episodes: Option<NonZeroU32>,
    /// Worker threads.
    pub threads: NonZeroUsize,
    /// Measure wall-clock timings; without, they are written as 0 (byte-identical
    /// reruns).
    pub timings: bool,
    /// Show a progress bar per task on stderr.
    pub progress: bool,
}

/// What [`write_table3`] wrote.
#[derive(Debug, Clone)]
pub struct TableReport {
    /// The text of `table3.md`.
    pub markdown: String,
    /// Wall time of the episodes (s).
    pub wall_s: f64,
    /// The files written.
    pub written: Vec<PathBuf>,
}

/// One training seed's (or a classical planner's) run of one task.
#[derive(Debug, Clone, PartialEq)]
pub struct SeedRun {
    /// The training seed; `None` for a planner that is not trained.
    pub seed: Option<u64>,
    /// Its summary (success by the paper's criterion, reached).
    pub summary: Summary,
    /// Each episode's success (reached), in episode order.
    pub reached: Vec<bool>,
    /// Each episode's set-down, in episode order.
    pub set_down: Vec<bool>,
}

/// One row of `table3.csv`: a planner (every seed of a PPO model) on one task.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Planner name (a PPO model's group name, `ppo-model1`).
    pub planner: String,
    /// `paper` or `per-task` for PPO models, `none` for the others.
    pub protocol: String,
    /// Task (evaluation scenario) name.
    pub task: String,
    /// The seeds' runs, in seed order (one for a classical planner).
    pub seeds: Vec<SeedRun>,
    /// The summary of all seeds' episodes pooled (for the medians).
    pub pooled: Summary,
}

impl Row {
    fn rates(&self, f: fn(&SeedRun) -> f64) -> Vec<f64> {
        self.seeds.iter().map(f).collect()
    }

    /// Each seed's success rate (reached).
    pub fn success_rates(&self) -> Vec<f64> {
        self.rates(|s| s.summary.success_rate)
    }

    /// Each seed's set-down rate.
    pub fn set_down_rates(&self) -> Vec<f64> {
        self.rates(|s| s.summary.set_down_rate[0])
    }

    /// The bootstrap interval of the mean success rate.
    pub fn success_interval(&self) -> (f64, f64) {
        let v: Vec<Vec<bool>> = self.seeds.iter().map(|s| s.reached.clone()).collect();
        stats::bootstrap_interval(&v)
    }

    /// The bootstrap interval of the mean set-down rate.
    pub fn set_down_interval(&self) -> (f64, f64) {
        let v: Vec<Vec<bool>> = self.seeds.iter().map(|s| s.set_down.clone()).collect();
        stats::bootstrap_interval(&v)
    }
}

fn range(xs: impl Iterator<Item = f64>) -> (f64, f64) {
    xs.filter(|x| x.is_finite())
        .fold((f64::NAN, f64::NAN), |(lo, hi), x| {
            (
                if lo.is_nan() { x } else { lo.min(x) },
                if hi.is_nan() { x } else { hi.max(x) },
            )
        })
}

/// The bytes of `table3.csv`.
pub fn table3_csv(rows: &[Row]) -> std::io::Result<Vec<u8>> {
    let out: Vec<Table3Row> = rows
        .iter()
        .map(|r| {
            let rates = r.success_rates();
            let (success_ci_low, success_ci_high) = r.success_interval();
            let (success_rate_min, success_rate_max) = range(rates.iter().copied());
            let (set_down_ci_low, set_down_ci_high) = r.set_down_interval();
            Table3Row {
                planner: r.planner.clone(),
                protocol: r.protocol.clone(),
                task: r.task.clone(),
                seeds: r.seeds.len(),
                episodes: r.seeds.first().map_or(0, |s| s.summary.episodes),
                success_rate: stats::mean(&rates),
                success_rate_iqm: stats::iqm(&rates),
                success_ci_low,
                success_ci_high,
                success_rate_min,
                success_rate_max,
                set_down_rate: stats::mean(&r.set_down_rates()),
                set_down_ci_low,
                set_down_ci_high,
                time_s_median: r.pooled.time_s[0],
                max_swing_deg_median: r.pooled.max_swing_deg[0],
                paper_success_rate: paper_value(&r.planner, &r.task).unwrap_or(f64::NAN),
            }
        })
        .collect();
    crate::table::table_bytes(&out).map_err(std::io::Error::other)
}

/// The bytes of `table3_seeds.csv`: one row per PPO model, task and training seed.
pub fn table3_seeds_csv(rows: &[Row]) -> std::io::Result<Vec<u8>> {
    let out: Vec<Table3SeedRow> = rows
        .iter()
        .flat_map(|r| {
            r.seeds.iter().filter_map(|s| {
                Some(Table3SeedRow {
                    planner: r.planner.clone(),
                    protocol: r.protocol.clone(),
                    task: r.task.clone(),
                    seed: s.seed?,
                    episodes: s.summary.episodes,
                    success_rate: s.summary.success_rate,
                    set_down_rate: s.summary.set_down_rate[0],
                    time_s_median: s.summary.time_s[0],
                    max_swing_deg_median: s.summary.max_swing_deg[0],
                })
            })
        })
        .collect();
    crate::table::table_bytes(&out).map_err(std::io::Error::other)
}

/// The paper's model a row is compared with: its own name, or for `ppo-model2lidar`
/// (model #2 trained and run with the paper's lidar) the paper's model #2.
fn paper_model(planner: &str) -> &str {
    if planner == "ppo-model2lidar" {
        "ppo-model2"
    } else {
        planner
    }
}

fn paper_value(planner: &str, task: &str) -> Option<f64> {
    let t = EVALUATION_SETS.iter().position(|x| *x == task)?;
    PAPER_TABLE3
        .iter()
        .find(|(p, _)| *p == paper_model(planner))
        .map(|(_, v)| v[t])
}

fn pct(x: f64) -> String {
    if x.is_finite() {
        format!("{:.0}", 100.0 * x)
    } else {
        "-".into()
    }
}

fn pct1(x: f64) -> String {
    if x.is_finite() {
        format!("{:.1}", 100.0 * x)
    } else {
        "-".into()
    }
}

fn fixed(x: f64, d: usize) -> String {
    if x.is_finite() {
        format!("{x:.d$}")
    } else {
        "-".into()
    }
}

/// The Markdown text of `table3.md`.
pub fn table3_md(rows: &[Row], tasks: &[String]) -> String {
    let planners = {
        let mut v: Vec<&str> = Vec::new();
        for r in rows {
            if !v.contains(&r.planner.as_str()) {
                v.push(&r.planner);
            }
        }
        v
    };
    let find = |p: &str, t: &str| rows.iter().find(|r| r.planner == p && r.task == t);
    let protocol = |p: &str| {
        rows.iter()
            .find(|r| r.planner == p)
            .map_or("", |r| r.protocol.as_str())
    };
    let mut s = String::new();
    s.push_str("# Table 3, reproduced\n\n");
    s.push_str(
        "Made by `cargo run --release --bin paper-table3` (see README.md). Each task is a \
         fixed scenario file with 100 seeded random targets, the same targets for every \
         planner and seed. PPO models are reported over all their training seeds (fixed \
         before training, none left out) under two protocols: `paper`, the paper's, one \
         policy trained on the loading scenes only and run on all four tasks (unloading \
         tests generalisation); `per-task`, one policy per task trained on that task's \
         scenes. Success is the paper's criterion: the payload centre comes within the \
         reach tolerance of the target; the set-down rate (reached, then lowered onto the \
         support and at rest there at the end of the set-down window, the lift's real \
         ending) is given beside it. `paper` rows: Xiao et al., Table 3, one model each.\n\n",
    );
    let header = |s: &mut String, title: &str| {
        s.push_str(&format!("## {title}\n\n| planner | protocol | seeds |"));
        for t in tasks {
            s.push_str(&format!(" {t} |"));
        }
        s.push_str("\n|---|---|---|");
        for _ in tasks {
            s.push_str("---|");
        }
        s.push('\n');
    };
    let line = |s: &mut String, p: &str, cell: &dyn Fn(&Row) -> String| {
        let n = rows
            .iter()
            .find(|r| r.planner == p)
            .map_or(0, |r| r.seeds.len());
        s.push_str(&format!("| {p} | {} | {n} |", protocol(p)));
        for t in tasks {
            let c = find(p, t).map_or("-".into(), cell);
            s.push_str(&format!(" {c} |"));
        }
        s.push('\n');
    };
    header(
        &mut s,
        "Success rate (%): mean over seeds [95 % stratified bootstrap interval]",
    );
    for p in &planners {
        line(&mut s, p, &|r| {
            let (lo, hi) = r.success_interval();
            format!(
                "{} [{}-{}]",
                pct1(stats::mean(&r.success_rates())),
                pct1(lo),
                pct1(hi)
            )
        });
        if let Some((_, v)) = PAPER_TABLE3.iter().find(|(n, _)| n == p) {
            s.push_str(&format!(
                "| paper, {} | | 1 |",
                p.trim_start_matches("ppo-")
            ));
            for t in tasks {
                let i = EVALUATION_SETS.iter().position(|x| x == t);
                s.push_str(&format!(" {} |", i.map_or("-".into(), |i| pct(v[i]))));
            }
            s.push('\n');
        }
    }
    s.push('\n');
    header(
        &mut s,
        "Success rate (%): interquartile mean over seeds (min-max)",
    );
    for p in &planners {
        line(&mut s, p, &|r| {
            let rates = r.success_rates();
            let (lo, hi) = range(rates.iter().copied());
            format!("{} ({}-{})", pct1(stats::iqm(&rates)), pct(lo), pct(hi))
        });
    }
    s.push('\n');
    header(&mut s, "Success rate (%) of each seed, in seed order");
    for p in &planners {
        line(&mut s, p, &|r| {
            r.success_rates()
                .iter()
                .map(|x| pct(*x))
                .collect::<Vec<_>>()
                .join(" / ")
        });
    }
    s.push('\n');
    header(
        &mut s,
        "Set-down rate (%): reached, then at rest on the support at the end of the set-down window; mean over seeds [interval]",
    );
    for p in &planners {
        line(&mut s, p, &|r| {
            let (lo, hi) = r.set_down_interval();
            format!(
                "{} [{}-{}]",
                pct1(stats::mean(&r.set_down_rates())),
                pct1(lo),
                pct1(hi)
            )
        });
    }
    s.push('\n');
    header(
        &mut s,
        "Median time to target over the successful episodes of all seeds (s)",
    );
    for p in &planners {
        line(&mut s, p, &|r| fixed(r.pooled.time_s[0], 1));
    }
    s.push('\n');
    header(
        &mut s,
        "Median of the largest swing over the successful episodes of all seeds (deg)",
    );
    for p in &planners {
        line(&mut s, p, &|r| fixed(r.pooled.max_swing_deg[0], 2));
    }
    s.push_str(
        "\nThe paper reports success rates only, of one model each; its time and swing are \
         shown for single episodes (Figures 4-7).\n",
    );
    s
}

/// The learning-curve bands of Figure 3: per model and protocol, each training
/// recipe's curves over its seeds (`<models>/<recipe>/seed<k>/learning_curve.csv`) as
/// the mean and the interquartile range at each logged step. The per-task protocol's
/// loading policies are the paper protocol's, so its unloading recipes are added alone.
fn curve_bands(models: &Path) -> Result<Vec<(Band, Band)>, BenchError> {
    let runs: [(&str, Protocol, TaskKind, &str); 6] = [
        (
            "model1",
            Protocol::Paper,
            TaskKind::Loading,
            "#1, loading scenes (paper; per-task loading)",
        ),
        (
            "model2",
            Protocol::Paper,
            TaskKind::Loading,
            "#2, loading scene (paper; per-task loading)",
        ),
        (
            "model2lidar",
            Protocol::Paper,
            TaskKind::Loading,
            "#2, paper lidar, loading scene (paper)",
        ),
        (
            "extended",
            Protocol::Paper,
            TaskKind::Loading,
            "extended, loading scenes (paper)",
        ),
        (
            "model1",
            Protocol::PerTask,
            TaskKind::Unloading,
            "#1, unloading scenes (per-task)",
        ),
        (
            "model2",
            Protocol::PerTask,
            TaskKind::Unloading,
            "#2, unloading scene (per-task)",
        ),
    ];
    let mut out = Vec::new();
    for (model, protocol, task, label) in runs {
        let mut curves = Vec::new();
        for seed in crate::registry::TRAIN_SEEDS {
            let path = run_dir_in(models, model, protocol, task, seed).join("learning_curve.csv");
            let Ok(text) = std::fs::read_to_string(&path) else {
                continue;
            };
            curves.push(crane_ppo::LearningCurve::from_csv(&text, &path)?);
        }
        if curves.is_empty() {
            continue;
        }
        let label = format!("{label}, {} seeds", curves.len());
        let band = |f: fn(&crane_ppo::CurveRow) -> f64| Band {
            label: label.clone(),
            points: band_points(&curves, f),
        };
        out.push((band(|r| r.mean_return), band(|r| r.success_rate)));
    }
    Ok(out)
}

/// At each step logged by every curve: (step, mean, first quartile, third quartile)
/// of `f` over the curves.
fn band_points(
    curves: &[crane_ppo::LearningCurve],
    f: fn(&crane_ppo::CurveRow) -> f64,
) -> Vec<(f64, f64, f64, f64)> {
    let n = curves.iter().map(|c| c.rows.len()).min().unwrap_or(0);
    (0..n)
        .filter(|&i| {
            curves
                .iter()
                .all(|c| c.rows[i].steps == curves[0].rows[i].steps)
        })
        .map(|i| {
            let mut v: Vec<f64> = curves.iter().map(|c| f(&c.rows[i])).collect();
            v.sort_by(f64::total_cmp);
            (
                curves[0].rows[i].steps as f64,
                stats::mean(&v),
                stats::quantile_sorted(&v, 0.25),
                stats::quantile_sorted(&v, 0.75),
            )
        })
        .collect()
}

/// The return and the success curve of one training run, labelled `name`.
fn curve_pair(name: &str, c: &crane_ppo::LearningCurve) -> (Curve, Curve) {
    let series = |f: fn(&crane_ppo::CurveRow) -> f64| -> Curve {
        Curve {
            group: name.to_string(),
            label: name.to_string(),
            points: c.rows.iter().map(|r| (r.steps as f64, f(r))).collect(),
        }
    };
    (series(|r| r.mean_return), series(|r| r.success_rate))
}

/// Adds the learning-curve figures of `curves` (returns and success) under `stem`.
pub fn add_curve_plots(
    files: &mut PendingFiles,
    out: &Path,
    stem: &str,
    curves: &[(Curve, Curve)],
) -> Result<(), BenchError> {
    let ret: Vec<Curve> = curves.iter().map(|(r, _)| r.clone()).collect();
    let ok: Vec<Curve> = curves.iter().map(|(_, o)| o.clone()).collect();
    let figures = [
        (
            "return",
            &ret,
            "Episode return during training (last 100 episodes)",
            "mean return",
        ),
        (
            "success",
            &ok,
            "Training success at the curriculum's tolerance",
            "success rate",
        ),
    ];
    for (suffix, curves, title, y_desc) in figures {
        for (p, b) in plots::render(
            out,
            &format!("{stem}_{suffix}"),
            (1000, 600),
            &|a| plots::learning_curves(a, curves, title, y_desc),
            &|a| plots::learning_curves(a, curves, title, y_desc),
        )? {
            files.add(p, b);
        }
    }
    Ok(())
}

/// Plots one training run's learning curve (`train-ppo` calls this after training):
/// writes `learning_curve_return.{png,svg}` and `learning_curve_success.{png,svg}` into
/// `run_dir`.
pub fn plot_run_curve(run_dir: &Path) -> Result<(), BenchError> {
    let path = run_dir.join("learning_curve.csv");
    let text = std::fs::read_to_string(&path).map_err(|source| BenchError::ReadCurve {
        path: path.clone(),
        source,
    })?;
    let c = crane_ppo::LearningCurve::from_csv(&text, &path)?;
    let name = run_dir
        .file_name()
        .map_or("run".into(), |n| n.to_string_lossy().into_owned());
    let mut files = PendingFiles::default();
    add_curve_plots(
        &mut files,
        run_dir,
        "learning_curve",
        &[curve_pair(&name, &c)],
    )?;
    commit(files, run_dir)?;
    Ok(())
}

/// Adds Figure 3 (returns and success, the mean over seeds with the interquartile
/// band per model and protocol) under `stem`.
fn add_band_plots(
    files: &mut PendingFiles,
    out: &Path,
    stem: &str,
    bands: &[(Band, Band)],
) -> Result<(), BenchError> {
    let ret: Vec<Band> = bands.iter().map(|(r, _)| r.clone()).collect();
    let ok: Vec<Band> = bands.iter().map(|(_, o)| o.clone()).collect();
    let figures = [
        (
            "return",
            &ret,
            "Episode return during training (last 100 episodes): mean over seeds, interquartile band",
            "mean return",
        ),
        (
            "success",
            &ok,
            "Training success at the curriculum's tolerance: mean over seeds, interquartile band",
            "success rate",
        ),
    ];
    for (suffix, bands, title, y_desc) in figures {
        for (p, b) in plots::render(
            out,
            &format!("{stem}_{suffix}"),
            (1100, 650),
            &|a| plots::band_curves(a, bands, title, y_desc),
            &|a| plots::band_curves(a, bands, title, y_desc),
        )? {
            files.add(p, b);
        }
    }
    Ok(())
}

/// Runs Table 3 with `registry`'s [`TABLE_PLANNERS`] (each must be registered, every
/// seed of a PPO model able to run here and every planner buildable for every task,
/// checked before any episode) and writes its files into `plan.out` (all or, on an
/// error, none). The policies trained with the paper's lidar (`ppo-model2lidar`) run
/// in a second batch on the same tasks and targets with `lidar.sees = "everything"`.
pub fn write_table3(plan: &TablePlan, registry: &Registry) -> Result<TableReport, BenchError> {
    let t0 = Instant::now();
    let names: Vec<String> = TABLE_PLANNERS.iter().map(|s| s.to_string()).collect();
    let (lidar_entries, entries): (Vec<PlannerEntry>, Vec<PlannerEntry>) = registry
        .select(Some(&names))?
        .into_iter()
        .partition(|e| e.lidar() == Some(LidarSees::Everything));
    let sees_everything = [FieldSet::new("lidar.sees", "everything".into())];
    let mut scenarios = Vec::new();
    let mut lidar_scenarios = Vec::new();
    for t in EVALUATION_SETS {
        scenarios.push(Arc::new(Scenario::by_name(t)?));
        lidar_scenarios.push(Arc::new(Scenario::resolve_with(t, &sees_everything)?));
    }
    preflight(&scenarios, &entries)?;
    preflight(&lidar_scenarios, &lidar_entries)?;
    let sweep = Sweep {
        episodes: plan.episodes,
        seed: None,
        threads: plan.threads,
        timings: plan.timings,
        progress: plan.progress,
        // The paper's criterion; the set-down rate is reported beside it.
        criterion: Criterion::Reach,
        traces: crate::trace::Traces::Off,
    };
    let (mut records, runs) = run_all(&scenarios, &entries, &sweep)?;
    let mut lidar_runs = Runs::new();
    if !lidar_entries.is_empty() {
        let (more, r) = run_all(&lidar_scenarios, &lidar_entries, &sweep)?;
        records.extend(more);
        lidar_runs = r;
    }
    let entries: Vec<PlannerEntry> = entries.into_iter().chain(lidar_entries.clone()).collect();
    let wall_s = t0.elapsed().as_secs_f64();
    let summaries = Summary::all(&records);
    let tasks: Vec<String> = EVALUATION_SETS.iter().map(|s| s.to_string()).collect();
    let rows = table_rows(&records, &summaries, &entries, &tasks);
    // The figures pool each PPO model's seeds under its name.
    let pooled = pooled_by_model(&records, &entries);
    // The success plot shows the table's mean over seeds and its bootstrap interval.
    let mut pooled_summaries = Summary::all(&pooled);
    for sum in &mut pooled_summaries {
        if let Some(r) = rows
            .iter()
            .find(|r| r.planner == sum.planner && r.task == sum.scenario)
        {
            sum.success_rate = stats::mean(&r.success_rates());
            (sum.success_ci_low, sum.success_ci_high) = r.success_interval();
        }
    }
    let out = &plan.out;
    let mut files = PendingFiles::default();
    files.add(
        out.join("table3.csv"),
        csv("table3.csv", table3_csv(&rows))?,
    );
    files.add(
        out.join("table3_seeds.csv"),
        csv("table3_seeds.csv", table3_seeds_csv(&rows))?,
    );
    let markdown = table3_md(&rows, &tasks);
    files.add(out.join("table3.md"), markdown.clone().into_bytes());
    add_tables(&mut files, out, &records, &summaries)?;
    let meta = TableMeta {
        tool: "paper-table3".into(),
        git_revision: git_revision(),
        versions: crate::meta::versions(),
        planners: entries.iter().map(|e| e.name.to_string()).collect(),
        models_dir: models_dir().display().to_string(),
        bootstrap: BootstrapMeta {
            resamples: stats::BOOTSTRAP_RESAMPLES,
            seed: stats::BOOTSTRAP_SEED,
        },
        scenarios: ScenarioMeta::of_runs(&runs, &entries),
        lidar_sees_everything: LidarBatchMeta {
            planners: lidar_entries.iter().map(|e| e.name.to_string()).collect(),
            scenarios: ScenarioMeta::of_runs(&lidar_runs, &lidar_entries),
        },
        threads: plan.threads.get(),
        wall_time_s: if plan.timings { wall_s } else { 0.0 },
        machine: Machine::here(),
    };
    files.add(out.join("meta.json"), crate::meta::json_bytes(&meta)?);
    add_figures(&mut files, out, &runs, &pooled, &pooled_summaries)?;
    add_band_plots(
        &mut files,
        out,
        "fig3_learning_curve",
        &curve_bands(&models_dir())?,
    )?;
    let written = commit(files, out)?;
    Ok(TableReport {
        markdown,
        wall_s,
        written,
    })
}

/// The rows of the table: per planner of [`TABLE_PLANNERS`] and task, the runs of its
/// seeds (of the entries that ran).
fn table_rows(
    records: &[EpisodeRecord],
    summaries: &[Summary],
    entries: &[PlannerEntry],
    tasks: &[String],
) -> Vec<Row> {
    let mut rows = Vec::new();
    for planner in TABLE_PLANNERS {
        let members: Vec<&PlannerEntry> = entries.iter().filter(|e| e.group() == planner).collect();
        let Some(first) = members.first() else {
            continue;
        };
        let protocol = first.ppo().map_or("none", |(m, _)| m.protocol.name());
        for t in tasks {
            let mut seeds = Vec::new();
            let mut mine: Vec<&EpisodeRecord> = Vec::new();
            for e in &members {
                let Some(summary) = summaries
                    .iter()
                    .find(|s| s.planner == e.name && &s.scenario == t)
                else {
                    continue;
                };
                let recs: Vec<&EpisodeRecord> = records
                    .iter()
                    .filter(|r| r.planner == e.name && &r.scenario == t)
                    .collect();
                seeds.push(SeedRun {
                    seed: e.ppo().map(|(_, k)| k),
                    summary: summary.clone(),
                    reached: recs.iter().map(|r| r.reached).collect(),
                    set_down: recs.iter().map(|r| r.set_down).collect(),
                });
                mine.extend(recs);
            }
            if seeds.is_empty() {
                continue;
            }
            rows.push(Row {
                planner: planner.to_string(),
                protocol: protocol.to_string(),
                task: t.clone(),
                seeds,
                pooled: Summary::of(&mine),
            });
        }
    }
    rows
}

fn add_figures(
    files: &mut PendingFiles,
    out: &Path,
    runs: &Runs,
    records: &[EpisodeRecord],
    summaries: &[Summary],
) -> Result<(), BenchError> {
    let paper: Vec<(String, String, f64)> = TABLE_PLANNERS
        .iter()
        .flat_map(|p| {
            EVALUATION_SETS
                .iter()
                .filter_map(|t| Some((p.to_string(), t.to_string(), paper_value(p, t)?)))
        })
        .collect();
    let title = "Success rate (reached): mean over seeds, 95 % stratified bootstrap interval";
    add_plots(files, out, runs, records, summaries, false, (title, &paper))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn summary(planner: &str, task: &str, rate: f64, time: f64) -> Summary {
        Summary {
            scenario: task.into(),
            planner: planner.into(),
            episodes: 4,
            successes: (rate * 4.0) as u32,
            success_rate: rate,
            success_ci_low: 0.0,
            success_ci_high: 1.0,
            time_s: [time, time, time],
            time_ratio_median: f64::NAN,
            reach_rate: [rate, 0.0, 1.0],
            set_down_rate: [rate / 2.0, 0.0, 1.0],
            place_time_ratio_median: f64::NAN,
            max_swing_deg: [1.0, 1.0, 1.0],
            plan_ms_mean: 0.0,
            act_us_mean: 0.0,
            envelope_exceeded_rate: f64::NAN,
            residual_swing_deg_median: f64::NAN,
            ..Summary::default()
        }
    }

    fn run(seed: u64, hits: usize) -> SeedRun {
        let reached: Vec<bool> = (0..4).map(|i| i < hits).collect();
        SeedRun {
            seed: Some(seed),
            summary: summary(
                &format!("ppo-model1-s{seed}"),
                "loading_fence",
                hits as f64 / 4.0,
                12.0,
            ),
            set_down: reached.iter().map(|_| false).collect(),
            reached,
        }
    }

    #[test]
    fn rows_carry_every_seed_the_mean_the_iqm_and_the_paper_value() {
        let seeds = vec![run(0, 4), run(1, 2), run(2, 3), run(3, 1), run(4, 4)];
        let rows = vec![Row {
            planner: "ppo-model1".into(),
            protocol: "paper".into(),
            task: "loading_fence".into(),
            pooled: summary("ppo-model1", "loading_fence", 0.7, 12.0),
            seeds,
        }];
        let text = String::from_utf8(table3_csv(&rows).unwrap()).unwrap();
        let mut lines = text.lines();
        assert_eq!(
            lines.next().unwrap(),
            "planner,protocol,task,seeds,episodes,success_rate,success_rate_iqm,\
             success_ci_low,success_ci_high,success_rate_min,success_rate_max,set_down_rate,\
             set_down_ci_low,set_down_ci_high,time_s_median,max_swing_deg_median,\
             paper_success_rate"
        );
        let row: Vec<&str> = lines.next().unwrap().split(',').collect();
        // Rates 1, 0.5, 0.75, 0.25, 1: mean 0.7; IQM of 0.5, 0.75, 1 = 0.75.
        assert_eq!(
            &row[..7],
            [
                "ppo-model1",
                "paper",
                "loading_fence",
                "5",
                "4",
                "0.7000",
                "0.7500"
            ]
        );
        assert_eq!(&row[9..11], ["0.25", "1.00"]);
        assert_eq!(row[16], "0.99");
        let seeds = String::from_utf8(table3_seeds_csv(&rows).unwrap()).unwrap();
        assert_eq!(seeds.lines().count(), 6);
        assert!(
            seeds.contains("ppo-model1,paper,loading_fence,3,4,0.25,0.12,12.00,1.000"),
            "{seeds}"
        );
        let md = table3_md(&rows, &["loading_fence".to_string()]);
        assert!(md.contains("| ppo-model1 | paper | 5 | 70.0 ["), "{md}");
        assert!(md.contains("| 100 / 50 / 75 / 25 / 100 |"), "{md}");
        assert!(md.contains("| paper, model1 | | 1 | 99 |"), "{md}");
    }
}
