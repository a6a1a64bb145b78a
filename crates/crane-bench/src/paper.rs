//! The paper's Table 3 (Xiao et al., section 3.2) with this workspace's planners: the
//! four evaluation tasks (loading and unloading, without and with the fence), 100
//! seeded targets each, for PPO models #1 and #2 (seed 0, with the range over their
//! training seeds), the extended-state model, `rrt-mpc` and `direct-mpc`.
//!
//! [`write_table3`] writes into [`TablePlan::out`] (`results/paper/` for
//! `paper-table3`): `table3.csv` (one row per planner and task), `table3.md` (the same
//! beside the paper's numbers), `episodes.csv` and `summary.csv` of every run behind
//! it, `meta.json`, and the figures: success rates, time and swing box plots, the lift
//! paths of each task (Figures 6 and 7) and the learning curves of the models
//! (Figure 3).

use std::num::{NonZeroU32, NonZeroUsize};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use crane_core::{Scenario, TaskKind};

use crate::bench::{
    EVALUATION_SETS, Runs, Sweep, add_plots, add_tables, commit, csv, run_all, scenarios_meta,
};
use crate::error::BenchError;
use crate::metrics::{Criterion, EpisodeRecord, Summary};
use crate::output::{PendingFiles, git_revision, machine, num, versions};
use crate::plots::{self, Curve};
use crate::registry::{PlannerEntry, Registry, models_dir};

/// The planners of the table, in row order.
pub const TABLE_PLANNERS: [&str; 5] = [
    "ppo-model1",
    "ppo-model2",
    "ppo-extended",
    "rrt-mpc",
    "direct-mpc",
];

/// The paper's Table 3 (success rate over 100 targets, tasks in [`EVALUATION_SETS`]
/// order).
pub const PAPER_TABLE3: [(&str, [f64; 4]); 2] = [
    ("ppo-model1", [1.00, 0.99, 1.00, 0.98]),
    ("ppo-model2", [1.00, 0.54, 0.98, 0.47]),
];

/// Column names of `table3.csv`.
pub const TABLE3_COLUMNS: [&str; 15] = [
    "planner",
    "task",
    "episodes",
    "success_rate",
    "time_s_median",
    "max_swing_deg_median",
    "seeds",
    "success_rate_min",
    "success_rate_max",
    "time_s_median_min",
    "time_s_median_max",
    "max_swing_deg_median_min",
    "max_swing_deg_median_max",
    "paper_success_rate",
    "placement_rate",
];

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

/// One row of `table3.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Planner name (the registered, seed-0 model for PPO).
    pub planner: String,
    /// Task (evaluation scenario) name.
    pub task: String,
    /// Summary of the registered planner.
    pub main: Summary,
    /// Summaries of every training seed (the registered one first); one for others.
    pub seeds: Vec<Summary>,
}

/// The registered model's seed variants: `ppo-model1` -> `ppo-model1-seed1`, ...
fn variants<'a>(planner: &str, all: &'a [PlannerEntry]) -> Vec<&'a PlannerEntry> {
    let prefix = format!("{planner}-seed");
    all.iter().filter(|e| e.name.starts_with(&prefix)).collect()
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
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(TABLE3_COLUMNS)
        .map_err(std::io::Error::other)?;
    for r in rows {
        let (s_lo, s_hi) = range(r.seeds.iter().map(|s| s.success_rate));
        let (t_lo, t_hi) = range(r.seeds.iter().map(|s| s.time_s[0]));
        let (w_lo, w_hi) = range(r.seeds.iter().map(|s| s.max_swing_deg[0]));
        let paper = paper_value(&r.planner, &r.task).map_or(String::new(), |v| num(v, 2));
        w.write_record([
            r.planner.clone(),
            r.task.clone(),
            r.main.episodes.to_string(),
            num(r.main.success_rate, 2),
            num(r.main.time_s[0], 2),
            num(r.main.max_swing_deg[0], 3),
            r.seeds.len().to_string(),
            num(s_lo, 2),
            num(s_hi, 2),
            num(t_lo, 2),
            num(t_hi, 2),
            num(w_lo, 3),
            num(w_hi, 3),
            paper,
            num(r.main.placement_rate[0], 2),
        ])
        .map_err(std::io::Error::other)?;
    }
    w.into_inner()
        .map_err(|e| std::io::Error::other(e.to_string()))
}

fn paper_value(planner: &str, task: &str) -> Option<f64> {
    let t = EVALUATION_SETS.iter().position(|x| *x == task)?;
    PAPER_TABLE3
        .iter()
        .find(|(p, _)| *p == planner)
        .map(|(_, v)| v[t])
}

fn pct(x: f64) -> String {
    if x.is_finite() {
        format!("{:.0}", 100.0 * x)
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

/// A cell "value [lo-hi]" (the range only with several seeds).
fn cell(main: f64, seeds: &[f64], show: &dyn Fn(f64) -> String) -> String {
    let v = show(main);
    if seeds.len() < 2 {
        return v;
    }
    let (lo, hi) = range(seeds.iter().copied());
    if lo.is_nan() {
        return v;
    }
    format!("{v} [{}-{}]", show(lo), show(hi))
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
    let mut s = String::new();
    s.push_str("# Table 3, reproduced\n\n");
    s.push_str(
        "Made by `cargo run --release --bin paper-table3` (see README.md). Each task is a \
         fixed scenario file with 100 seeded random targets, the same targets for every \
         planner. PPO models: the registered model (training seed 0), with the range over \
         the training seeds in brackets where several were trained. `paper` rows: \
         Xiao et al., Table 3. Success is the paper's criterion: the payload centre comes \
         within the reach tolerance of the target; the placement rate (reached, then within \
         the scenario's placement limits at the end of its placement window) is given \
         beside it.\n\n",
    );
    let header = |s: &mut String, title: &str| {
        s.push_str(&format!("## {title}\n\n| planner |"));
        for t in tasks {
            s.push_str(&format!(" {t} |"));
        }
        s.push_str("\n|---|");
        for _ in tasks {
            s.push_str("---|");
        }
        s.push('\n');
    };
    header(&mut s, "Success rate (%)");
    for p in &planners {
        s.push_str(&format!("| {p} |"));
        for t in tasks {
            let c = find(p, t).map_or("-".into(), |r| {
                let seeds: Vec<f64> = r.seeds.iter().map(|x| x.success_rate).collect();
                cell(r.main.success_rate, &seeds, &pct)
            });
            s.push_str(&format!(" {c} |"));
        }
        s.push('\n');
        if let Some((_, v)) = PAPER_TABLE3.iter().find(|(n, _)| n == p) {
            s.push_str(&format!("| paper, {} |", p.trim_start_matches("ppo-")));
            for t in tasks {
                let i = EVALUATION_SETS.iter().position(|x| x == t);
                s.push_str(&format!(" {} |", i.map_or("-".into(), |i| pct(v[i]))));
            }
            s.push('\n');
        }
    }
    let metric = |s: &mut String, title: &str, f: fn(&Summary) -> f64, d: usize| {
        s.push('\n');
        header(s, title);
        for p in &planners {
            s.push_str(&format!("| {p} |"));
            for t in tasks {
                let c = find(p, t).map_or("-".into(), |r| {
                    let seeds: Vec<f64> = r.seeds.iter().map(f).collect();
                    cell(f(&r.main), &seeds, &|x| fixed(x, d))
                });
                s.push_str(&format!(" {c} |"));
            }
            s.push('\n');
        }
    };
    metric(
        &mut s,
        "Placement rate (%): reached, then placed at the end of the placement window",
        |x| 100.0 * x.placement_rate[0],
        0,
    );
    metric(
        &mut s,
        "Median time to target over successful episodes (s)",
        |x| x.time_s[0],
        1,
    );
    metric(
        &mut s,
        "Median of the largest swing over successful episodes (deg)",
        |x| x.max_swing_deg[0],
        2,
    );
    s.push_str(
        "\nThe paper reports success rates only; its time and swing are shown for single \
         episodes (Figures 4-7).\n",
    );
    s
}

/// Reads the learning curves of the models in `dir` (`<model>/learning_curve.csv` and
/// its seed variants `<model>_seed<k>/`), labelled `#1 seed 0`, ...
fn curves(dir: &Path) -> Vec<(Curve, Curve)> {
    let mut out = Vec::new();
    for (model, label) in [
        ("model1", "#1 (desk and free scenes)"),
        ("model2", "#2 (free scenes)"),
        ("extended", "extended"),
    ] {
        for k in 0..10 {
            let sub = if k == 0 {
                model.to_string()
            } else {
                format!("{model}_seed{k}")
            };
            // One policy for both tasks, or one per task (`<model>/<task>/`).
            let runs = [("", dir.join(&sub))]
                .into_iter()
                .chain(TaskKind::ALL.map(|t| (t.name(), dir.join(&sub).join(t.name()))));
            for (task, run) in runs {
                let path = run.join("learning_curve.csv");
                let Ok(text) = std::fs::read_to_string(&path) else {
                    continue;
                };
                let Ok(c) = crane_ppo::LearningCurve::from_csv(&text, &path) else {
                    continue;
                };
                let name = if task.is_empty() {
                    format!("{label} seed {k}")
                } else {
                    format!("{label} seed {k}, {task}")
                };
                out.push(curve_pair(&name, &c));
            }
        }
    }
    out
}

/// The return and the success curve of one training run, labelled `name`.
fn curve_pair(name: &str, c: &crane_ppo::LearningCurve) -> (Curve, Curve) {
    let series = |f: fn(&crane_ppo::CurveRow) -> f64| -> Curve {
        (
            name.to_string(),
            c.rows.iter().map(|r| (r.steps as f64, f(r))).collect(),
        )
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

/// Runs Table 3 with `registry`'s [`TABLE_PLANNERS`] (each must be registered and able
/// to run here) and the seed variants of [`Registry::seed_variants`] that can run, and
/// writes its files into `plan.out` (all or, on an error, none).
pub fn write_table3(plan: &TablePlan, registry: &Registry) -> Result<TableReport, BenchError> {
    let t0 = Instant::now();
    let mut main: Vec<PlannerEntry> = Vec::new();
    for name in TABLE_PLANNERS {
        main.push(registry.require(name)?);
    }
    let seeds = Registry::seed_variants();
    let extra: Vec<PlannerEntry> = seeds
        .entries
        .iter()
        .filter(|e| (e.available)().is_ok())
        .copied()
        .collect();
    let entries: Vec<PlannerEntry> = main.iter().chain(extra.iter()).copied().collect();
    let mut scenarios = Vec::new();
    for t in EVALUATION_SETS {
        scenarios.push(Arc::new(Scenario::by_name(t)?));
    }
    let (records, runs) = run_all(
        &scenarios,
        &entries,
        &Sweep {
            episodes: plan.episodes,
            seed: None,
            threads: plan.threads,
            timings: plan.timings,
            progress: plan.progress,
            // The paper's criterion; the placement rate is reported beside it.
            criterion: Criterion::Reach,
        },
    )?;
    let wall_s = t0.elapsed().as_secs_f64();
    let summaries = Summary::all(&records);
    let get = |p: &str, t: &str| {
        summaries
            .iter()
            .find(|s| s.planner == p && s.scenario == t)
            .cloned()
    };
    let tasks: Vec<String> = EVALUATION_SETS.iter().map(|s| s.to_string()).collect();
    let mut rows = Vec::new();
    for e in &main {
        for t in &tasks {
            let Some(m) = get(e.name, t) else { continue };
            let mut seeds = vec![m.clone()];
            for v in variants(e.name, &extra) {
                seeds.extend(get(v.name, t));
            }
            rows.push(Row {
                planner: e.name.to_string(),
                task: t.clone(),
                main: m,
                seeds,
            });
        }
    }
    let out = &plan.out;
    let mut files = PendingFiles::default();
    files.add(
        out.join("table3.csv"),
        csv("table3.csv", table3_csv(&rows))?,
    );
    let markdown = table3_md(&rows, &tasks);
    files.add(out.join("table3.md"), markdown.clone().into_bytes());
    add_tables(&mut files, out, &records, &summaries)?;
    let doc = serde_json::json!({
        "tool": "paper-table3",
        "git_revision": git_revision(),
        "versions": versions(),
        "planners": entries.iter().map(|e| e.name).collect::<Vec<_>>(),
        "models_dir": models_dir().display().to_string(),
        "scenarios": scenarios_meta(&runs, &entries)?,
        "threads": plan.threads.get(),
        "wall_time_s": if plan.timings { wall_s } else { 0.0 },
        "machine": machine(),
    });
    files.add(out.join("meta.json"), serde_json::to_vec_pretty(&doc)?);
    add_figures(&mut files, out, &runs, &records, &summaries)?;
    add_curve_plots(
        &mut files,
        out,
        "fig3_learning_curve",
        &curves(&models_dir()),
    )?;
    let written = commit(files, out)?;
    Ok(TableReport {
        markdown,
        wall_s,
        written,
    })
}

fn add_figures(
    files: &mut PendingFiles,
    out: &Path,
    runs: &Runs,
    records: &[EpisodeRecord],
    summaries: &[Summary],
) -> Result<(), BenchError> {
    // The seed variants are in the table's ranges, not in the figures.
    let main: Vec<EpisodeRecord> = records
        .iter()
        .filter(|r| TABLE_PLANNERS.contains(&r.planner.as_str()))
        .cloned()
        .collect();
    let sums: Vec<Summary> = summaries
        .iter()
        .filter(|s| TABLE_PLANNERS.contains(&s.planner.as_str()))
        .cloned()
        .collect();
    add_plots(files, out, runs, &main, &sums, false)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn summary(planner: &str, task: &str, rate: f64, time: f64) -> Summary {
        Summary {
            scenario: task.into(),
            planner: planner.into(),
            episodes: 100,
            successes: (rate * 100.0) as u32,
            success_rate: rate,
            success_ci_low: 0.0,
            success_ci_high: 1.0,
            time_s: [time, time, time],
            time_ratio_median: f64::NAN,
            reach_rate: [rate, 0.0, 1.0],
            placement_rate: [0.0, 0.0, 1.0],
            place_time_ratio_median: f64::NAN,
            max_swing_deg: [1.0, 1.0, 1.0],
            plan_ms_mean: 0.0,
            act_us_mean: 0.0,
            envelope_exceeded_rate: f64::NAN,
            residual_swing_deg_median: f64::NAN,
        }
    }

    #[test]
    fn rows_carry_the_seed_range_and_the_paper_value() {
        let m = summary("ppo-model1", "loading_fence", 0.97, 12.0);
        let rows = vec![Row {
            planner: "ppo-model1".into(),
            task: "loading_fence".into(),
            main: m.clone(),
            seeds: vec![
                m,
                summary("x", "loading_fence", 0.91, 14.0),
                summary("y", "loading_fence", 1.0, 11.5),
            ],
        }];
        let text = String::from_utf8(table3_csv(&rows).unwrap()).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next().unwrap(), TABLE3_COLUMNS.join(","));
        assert_eq!(
            lines.next().unwrap(),
            "ppo-model1,loading_fence,100,0.97,12.00,1.000,3,0.91,1.00,11.50,14.00,1.000,1.000,0.99,0.00"
        );
        let md = table3_md(&rows, &["loading_fence".to_string()]);
        assert!(md.contains("| ppo-model1 | 97 [91-100] |"), "{md}");
        assert!(md.contains("| paper, model1 | 99 |"), "{md}");
    }
}
