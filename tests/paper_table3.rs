//! End-to-end test of `paper-table3` on the committed models: the table's columns, its
//! four tasks and eight planners (six PPO models over their training seeds),
//! and every number of `table3.csv`, `table3_seeds.csv` and the per-seed cells of
//! `table3.md` recomputed from the `episodes.csv` the same run wrote (the mean over
//! seeds from each seed's own episodes, the medians over all of them), the paper's
//! numbers beside them, and the figures (two targets per task, so it stays quick). The
//! check is also run on the committed results/paper/, and on tables broken on purpose,
//! which it must refuse.

use std::path::Path;
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_paper-table3");

const TASKS: [&str; 4] = [
    "loading_free",
    "loading_fence",
    "unloading_free",
    "unloading_fence",
];

const PLANNERS: [&str; 8] = [
    "ppo-model1",
    "ppo-model2",
    "ppo-model2lidar",
    "ppo-extended",
    "ppo-model1-pertask",
    "ppo-model2-pertask",
    "rrt-mpc",
    "direct-mpc",
];

/// A CSV file: its header and its rows.
#[derive(Debug, Clone)]
struct Table {
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Table {
    fn read(path: &Path) -> Table {
        Self::parse(&std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path:?}: {e}")))
    }

    fn parse(text: &str) -> Table {
        let mut r = csv::Reader::from_reader(text.as_bytes());
        let header = r.headers().unwrap().iter().map(String::from).collect();
        let rows = r
            .records()
            .map(|x| x.unwrap().iter().map(String::from).collect())
            .collect();
        Table { header, rows }
    }

    fn col(&self, name: &str) -> usize {
        self.header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name} in {:?}", self.header))
    }

    fn cell<'a>(&self, row: &'a [String], name: &str) -> &'a str {
        &row[self.col(name)]
    }
}

/// The success rate and the medians of time and largest swing over the successful
/// episodes of some planners (a model's seeds, pooled) on one task, from `episodes.csv`.
#[derive(Debug, Clone, Copy)]
struct Recomputed {
    episodes: usize,
    rate: f64,
    set_down: f64,
    time_median: Option<f64>,
    swing_median: Option<f64>,
}

fn median(mut xs: Vec<f64>) -> Option<f64> {
    if xs.is_empty() {
        return None;
    }
    xs.sort_by(f64::total_cmp);
    let n = xs.len();
    Some(if n % 2 == 1 {
        xs[n / 2]
    } else {
        (xs[n / 2 - 1] + xs[n / 2]) / 2.0
    })
}

fn recompute(episodes: &Table, planners: &[String], task: &str) -> Option<Recomputed> {
    let mine: Vec<&Vec<String>> = episodes
        .rows
        .iter()
        .filter(|r| {
            planners.iter().any(|p| p == episodes.cell(r, "planner"))
                && episodes.cell(r, "scenario") == task
        })
        .collect();
    if mine.is_empty() {
        return None;
    }
    let ok: Vec<&&Vec<String>> = mine
        .iter()
        .filter(|r| episodes.cell(r, "success") == "1")
        .collect();
    let set_down = mine
        .iter()
        .filter(|r| episodes.cell(r, "set_down") == "1")
        .count();
    let values = |name: &str| -> Vec<f64> {
        ok.iter()
            .map(|r| episodes.cell(r, name).parse().unwrap())
            .collect()
    };
    Some(Recomputed {
        episodes: mine.len(),
        rate: ok.len() as f64 / mine.len() as f64,
        set_down: set_down as f64 / mine.len() as f64,
        time_median: median(values("time_s")),
        swing_median: median(values("max_swing_deg")),
    })
}

/// The runs behind a row of the table in `episodes.csv`: a PPO model's seeds
/// (`<planner>-s<k>`, in seed order), else the planner itself.
fn members(episodes: &Table, planner: &str) -> Vec<String> {
    let prefix = format!("{planner}-s");
    let mut names: Vec<(u64, String)> = Vec::new();
    for r in &episodes.rows {
        let p = episodes.cell(r, "planner");
        if let Some(k) = p.strip_prefix(&prefix).and_then(|k| k.parse::<u64>().ok())
            && !names.iter().any(|n| n.1 == p)
        {
            names.push((k, p.to_string()));
        }
    }
    names.sort();
    if names.is_empty() {
        vec![planner.to_string()]
    } else {
        names.into_iter().map(|n| n.1).collect()
    }
}

/// A table cell `text` that must hold `want` written with `decimals` decimals (empty
/// for none); `slack` covers the rounding of the episodes' own columns.
fn same_number(text: &str, want: Option<f64>, decimals: usize, slack: f64) -> bool {
    match (text.parse::<f64>(), want) {
        (Ok(x), Some(w)) => (x - w).abs() <= 0.5 * 10f64.powi(-(decimals as i32)) + slack,
        (Err(_), None) => text.is_empty(),
        _ => false,
    }
}

/// The interquartile mean: a quarter (rounded down) dropped at each end.
fn iqm(xs: &[f64]) -> f64 {
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    let cut = v.len() / 4;
    let mid = &v[cut..v.len() - cut];
    mid.iter().sum::<f64>() / mid.len() as f64
}

/// Checks every row of `table` (table3.csv) against `episodes` (the episodes.csv of
/// the same run), `seeds` (table3_seeds.csv) and the per-seed success rows of `md`
/// (table3.md): `seeds` counts the model's seeds; the success rate is the mean over
/// the seeds' own rates, and equals the mean of the model's rows of table3_seeds.csv;
/// the interquartile mean, the min and max are over the seeds; the interval holds the
/// mean; the medians are over the pooled successful episodes. Returns every
/// disagreement found.
fn check_against_episodes(
    table: &Table,
    episodes: &Table,
    seeds: &Table,
    md: &str,
) -> Result<(), Vec<String>> {
    let mut problems = Vec::new();
    let mut md_rows: Vec<(String, Vec<String>)> = Vec::new();
    for row in &table.rows {
        let (planner, task) = (table.cell(row, "planner"), table.cell(row, "task"));
        let at = format!("{planner} {task}");
        let names = members(episodes, planner);
        let Some(pooled) = recompute(episodes, &names, task) else {
            problems.push(format!("{at}: no episodes"));
            continue;
        };
        let runs: Vec<Recomputed> = names
            .iter()
            .filter_map(|p| recompute(episodes, std::slice::from_ref(p), task))
            .collect();
        let rates: Vec<f64> = runs.iter().map(|r| r.rate).collect();
        let mean = rates.iter().sum::<f64>() / rates.len() as f64;
        let set_down = runs.iter().map(|r| r.set_down).sum::<f64>() / runs.len() as f64;
        let mut expect = |column: &str, ok: bool, want: String| {
            if !ok {
                problems.push(format!(
                    "{at}: {column} is `{}`, the episodes give {want}",
                    table.cell(row, column)
                ));
            }
        };
        let cell = |c: &str| table.cell(row, c);
        let per_seed = runs[0].episodes;
        expect(
            "episodes",
            cell("episodes") == per_seed.to_string(),
            per_seed.to_string(),
        );
        expect(
            "seeds",
            cell("seeds") == runs.len().to_string(),
            runs.len().to_string(),
        );
        expect(
            "success_rate",
            cell("success_rate") == format!("{mean:.4}"),
            format!("{mean:.4}"),
        );
        let q = iqm(&rates);
        expect(
            "success_rate_iqm",
            cell("success_rate_iqm") == format!("{q:.4}"),
            format!("{q:.4}"),
        );
        expect(
            "set_down_rate",
            cell("set_down_rate") == format!("{set_down:.4}"),
            format!("{set_down:.4}"),
        );
        let lo = rates.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = rates.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        for (column, want) in [("success_rate_min", lo), ("success_rate_max", hi)] {
            let w = format!("{want:.2}");
            expect(column, cell(column) == w, w.clone());
        }
        let ci: Vec<f64> = ["success_ci_low", "success_ci_high"]
            .iter()
            .map(|c| cell(c).parse().unwrap_or(f64::NAN))
            .collect();
        expect(
            "success_ci_low",
            ci[0] <= mean + 1e-4 && mean <= ci[1] + 1e-4 && ci[0] >= 0.0 && ci[1] <= 1.0,
            format!("an interval holding {mean:.4}"),
        );
        expect(
            "time_s_median",
            same_number(cell("time_s_median"), pooled.time_median, 2, 0.005),
            format!("{:?}", pooled.time_median),
        );
        expect(
            "max_swing_deg_median",
            same_number(cell("max_swing_deg_median"), pooled.swing_median, 3, 5e-5),
            format!("{:?}", pooled.swing_median),
        );
        // table3_seeds.csv: a row per PPO seed with its rate; their mean is the table's.
        if planner.starts_with("ppo-") {
            let mine: Vec<f64> = seeds
                .rows
                .iter()
                .filter(|r| seeds.cell(r, "planner") == planner && seeds.cell(r, "task") == task)
                .map(|r| seeds.cell(r, "success_rate").parse().unwrap())
                .collect();
            let seeds_mean = mine.iter().sum::<f64>() / mine.len().max(1) as f64;
            expect(
                "success_rate",
                mine.len() == runs.len() && (seeds_mean - mean).abs() < 1e-9,
                format!(
                    "the mean {seeds_mean} of {} rows of table3_seeds.csv",
                    mine.len()
                ),
            );
        }
        let cell_md = rates
            .iter()
            .map(|x| format!("{:.0}", 100.0 * x))
            .collect::<Vec<_>>()
            .join(" / ");
        match md_rows.iter_mut().find(|(p, _)| p == planner) {
            Some((_, cells)) => cells.push(cell_md),
            None => md_rows.push((planner.to_string(), vec![cell_md])),
        }
    }
    for (planner, cells) in md_rows {
        let protocol = table
            .rows
            .iter()
            .find(|r| table.cell(r, "planner") == planner)
            .map(|r| table.cell(r, "protocol").to_string())
            .unwrap_or_default();
        let n = cells[0].split(" / ").count();
        let line = format!("| {planner} | {protocol} | {n} | {} |", cells.join(" | "));
        if !md.lines().any(|l| l == line) {
            problems.push(format!("table3.md has no per-seed row `{line}`"));
        }
    }
    if problems.is_empty() {
        Ok(())
    } else {
        Err(problems)
    }
}

/// The training seeds of PPO row `planner` with model files in results/models: all
/// five for the paper's protocol (the loading runs); for the per-task protocol the seeds
/// trained so far for both tasks (an entry runs where both of its policies exist).
fn trained_seeds(planner: &str) -> usize {
    let model = planner
        .trim_start_matches("ppo-")
        .trim_end_matches("-pertask");
    let tasks: &[&str] = if planner.ends_with("-pertask") {
        &["loading", "unloading"]
    } else {
        &["loading"]
    };
    let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("results/models");
    let n = (0..5)
        .filter(|k| {
            tasks.iter().all(|t| {
                models
                    .join(format!("{model}_{t}/seed{k}/model.ppo"))
                    .is_file()
            })
        })
        .count();
    if !planner.ends_with("-pertask") {
        assert_eq!(n, 5, "{planner}: the paper's protocol has all five seeds");
    }
    n
}

#[test]
fn the_table_has_every_planner_and_task_and_agrees_with_its_episodes() {
    let out = std::env::temp_dir().join(format!("paper-table3-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let o = Command::new(BIN)
        .args(["--episodes", "2", "--no-timings", "--quiet", "--out"])
        .arg(&out)
        .output()
        .expect("run paper-table3");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let table = Table::read(&out.join("table3.csv"));
    assert_eq!(
        &table.header[..6],
        [
            "planner",
            "protocol",
            "task",
            "seeds",
            "episodes",
            "success_rate"
        ]
    );
    assert_eq!(table.rows.len(), TASKS.len() * PLANNERS.len());
    for p in PLANNERS {
        for t in TASKS {
            let row = table
                .rows
                .iter()
                .find(|r| r[0] == p && r[2] == t)
                .unwrap_or_else(|| panic!("no row {p} {t}"));
            assert_eq!(table.cell(row, "episodes"), "2");
            let (seeds, protocol) = (table.cell(row, "seeds"), table.cell(row, "protocol"));
            if p.starts_with("ppo-") {
                let want = if p.ends_with("-pertask") {
                    "per-task"
                } else {
                    "paper"
                };
                assert_eq!(protocol, want, "{p} {t}");
                assert_eq!(seeds, trained_seeds(p).to_string(), "{p} {t}");
            } else {
                assert_eq!((seeds, protocol), ("1", "none"), "{p} {t}");
            }
            let paper = table.cell(row, "paper_success_rate");
            assert_eq!(
                paper.is_empty(),
                !(p == "ppo-model1" || p == "ppo-model2" || p == "ppo-model2lidar"),
                "{p} {t}: `{paper}`"
            );
        }
    }
    let paper = table
        .rows
        .iter()
        .find(|r| r[0] == "ppo-model2" && r[2] == "unloading_fence")
        .unwrap();
    assert_eq!(table.cell(paper, "paper_success_rate"), "0.47");
    // Model #2 trained and run with the paper's lidar is compared with the paper's #2.
    let lidar = table
        .rows
        .iter()
        .find(|r| r[0] == "ppo-model2lidar" && r[2] == "loading_fence")
        .unwrap();
    assert_eq!(table.cell(lidar, "paper_success_rate"), "0.54");

    let episodes = Table::read(&out.join("episodes.csv"));
    let seeds = Table::read(&out.join("table3_seeds.csv"));
    assert_eq!(
        seeds.header[..7],
        [
            "planner",
            "protocol",
            "task",
            "seed",
            "episodes",
            "success_rate",
            "set_down_rate"
        ]
    );
    let ppo = PLANNERS.iter().filter(|p| p.starts_with("ppo-"));
    let runs: usize = ppo.map(|p| trained_seeds(p)).sum();
    assert_eq!(seeds.rows.len(), runs * TASKS.len());
    // Every trained seed of every model and the classical planners ran 2 episodes of
    // every task.
    let mut names: Vec<&str> = episodes
        .rows
        .iter()
        .map(|r| episodes.cell(r, "planner"))
        .collect();
    names.sort_unstable();
    names.dedup();
    assert_eq!(names.len(), runs + 2, "{names:?}");
    assert_eq!(episodes.rows.len(), names.len() * TASKS.len() * 2);
    let md = std::fs::read_to_string(out.join("table3.md")).unwrap();
    if let Err(problems) = check_against_episodes(&table, &episodes, &seeds, &md) {
        panic!(
            "table3 disagrees with episodes.csv:\n{}",
            problems.join("\n")
        );
    }
    assert!(
        md.contains("| paper, model1 | | 1 | 100 | 99 | 100 | 98 |"),
        "{md}"
    );
    for f in [
        "success.png",
        "time.svg",
        "max_swing.png",
        "paths_loading_fence_top.png",
        "fig3_learning_curve_return.png",
        "fig3_learning_curve_success.svg",
        "episodes.csv",
        "meta.json",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    // Figure 3 names every model and protocol in its legend.
    let fig = std::fs::read_to_string(out.join("fig3_learning_curve_success.svg")).unwrap();
    for label in [
        "#1, loading",
        "#2, loading",
        "#2, paper lidar, loading",
        "extended, loading",
        "#1, unloading",
        "#2, unloading",
    ] {
        assert!(fig.contains(label), "{label} not in Figure 3's legend");
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn the_committed_table_agrees_with_its_episodes() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("results/paper");
    let table = Table::read(&dir.join("table3.csv"));
    let episodes = Table::read(&dir.join("episodes.csv"));
    let seeds = Table::read(&dir.join("table3_seeds.csv"));
    let md = std::fs::read_to_string(dir.join("table3.md")).unwrap();
    assert_eq!(table.rows.len(), TASKS.len() * PLANNERS.len());
    if let Err(problems) = check_against_episodes(&table, &episodes, &seeds, &md) {
        panic!(
            "results/paper/table3 disagrees with its episodes.csv:\n{}",
            problems.join("\n")
        );
    }
}

/// A run of one model with three training seeds on one task, 4 episodes each: seed 0
/// reaches 3, seed 1 reaches 2, seed 2 all 4 (times 10-13 s).
fn small_run() -> (Table, Table, Table, String) {
    let mut episodes =
        String::from("scenario,planner,episode,success,set_down,time_s,max_swing_deg\n");
    for (planner, reached) in [("ppo-m-s0", 3), ("ppo-m-s1", 2), ("ppo-m-s2", 4)] {
        for e in 0..4 {
            let ok = u8::from(e < reached);
            let time = 10.0 + e as f64;
            let swing = 2.0 + 0.25 * e as f64;
            episodes.push_str(&format!(
                "loading_fence,{planner},{e},{ok},0,{time:.2},{swing:.4}\n"
            ));
        }
    }
    let table = "planner,protocol,task,seeds,episodes,success_rate,success_rate_iqm,\
                 success_ci_low,success_ci_high,success_rate_min,success_rate_max,\
                 set_down_rate,set_down_ci_low,set_down_ci_high,time_s_median,\
                 max_swing_deg_median,paper_success_rate\n\
                 ppo-m,paper,loading_fence,3,4,0.7500,0.7500,0.5000,1.0000,0.50,1.00,\
                 0.0000,0.0000,0.0000,11.00,2.250,\n";
    let seeds = "planner,protocol,task,seed,episodes,success_rate,set_down_rate\n\
                 ppo-m,paper,loading_fence,0,4,0.75,0.00\n\
                 ppo-m,paper,loading_fence,1,4,0.50,0.00\n\
                 ppo-m,paper,loading_fence,2,4,1.00,0.00\n";
    let md = "| planner | protocol | seeds | loading_fence |\n|---|---|---|---|\n\
              | ppo-m | paper | 3 | 75 / 50 / 100 |\n"
        .to_string();
    (
        Table::parse(table),
        Table::parse(&episodes),
        Table::parse(seeds),
        md,
    )
}

#[test]
fn the_check_refuses_a_table_that_disagrees_with_its_episodes() {
    let (table, episodes, seeds, md) = small_run();
    assert_eq!(
        check_against_episodes(&table, &episodes, &seeds, &md),
        Ok(())
    );
    let broken = |column: &str, value: &str| {
        let mut t = table.clone();
        let c = t.col(column);
        t.rows[0][c] = value.to_string();
        check_against_episodes(&t, &episodes, &seeds, &md).unwrap_err()
    };
    // The best seed's rate instead of the mean over seeds.
    let p = broken("success_rate", "1.0000");
    assert!(
        p[0].contains("success_rate is `1.0000`, the episodes give 0.7500"),
        "{p:?}"
    );
    let p = broken("success_rate_max", "0.75");
    assert!(p[0].contains("success_rate_max is `0.75`"), "{p:?}");
    let p = broken("success_rate_iqm", "0.5000");
    assert!(p[0].contains("success_rate_iqm"), "{p:?}");
    let p = broken("seeds", "2");
    assert!(p[0].contains("seeds is `2`"), "{p:?}");
    let p = broken("success_ci_high", "0.7000");
    assert!(p[0].contains("success_ci_low"), "{p:?}");
    let p = broken("max_swing_deg_median", "2.500");
    assert!(p[0].contains("max_swing_deg_median"), "{p:?}");
    // A seed left out of table3_seeds.csv.
    let mut fewer = seeds.clone();
    fewer.rows.pop();
    let p = check_against_episodes(&table, &episodes, &fewer, &md).unwrap_err();
    assert!(p[0].contains("table3_seeds.csv"), "{p:?}");
    // A seed's episode flipped: the mean and the per-seed row no longer match.
    let mut flipped = episodes.clone();
    let s = flipped.col("success");
    let row = flipped
        .rows
        .iter_mut()
        .find(|r| r[1] == "ppo-m-s1" && r[s] == "0")
        .unwrap();
    row[s] = "1".into();
    let p = check_against_episodes(&table, &flipped, &seeds, &md).unwrap_err();
    assert!(p.iter().any(|x| x.contains("success_rate_min")), "{p:?}");
    // The Markdown row with another seed's rate.
    let p = check_against_episodes(&table, &episodes, &seeds, &md.replace("75 / 50", "75 / 25"))
        .unwrap_err();
    assert!(p[0].contains("table3.md has no per-seed row"), "{p:?}");
}

#[test]
fn help_explains_the_outputs_and_bad_arguments_are_refused_with_code_2() {
    let o = Command::new(BIN).arg("--help").output().expect("run");
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout);
    for needle in [
        "--out <OUT>",
        "[default: results/paper]",
        "--episodes <EPISODES>",
        "--threads <THREADS>",
        "--no-timings",
        "--quiet",
        "table3.csv",
        "table3.md",
        "Exit status",
    ] {
        assert!(text.contains(needle), "`{needle}` not in:\n{text}");
    }
    let out = std::env::temp_dir().join(format!("paper-table3-bad-{}", std::process::id()));
    for bad in [["--episodes", "0"], ["--threads", "0"], ["--episodes", "x"]] {
        let o = Command::new(BIN)
            .args(bad)
            .arg("--out")
            .arg(&out)
            .output()
            .expect("run");
        assert_eq!(o.status.code(), Some(2), "{bad:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(bad[0]), "{bad:?}: {err}");
        assert!(!out.exists(), "{bad:?} wrote {}", out.display());
    }
}

/// A truncated model file stops the table before any episode with exit code 2 and a
/// message naming it; nothing is written.
#[test]
fn a_truncated_model_is_refused_with_code_2_before_any_episode() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("results/models");
    let models = std::env::temp_dir().join(format!("paper-table3-models-{}", std::process::id()));
    let out = std::env::temp_dir().join(format!("paper-table3-trunc-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&models);
    // Every committed policy, one of them cut short.
    for recipe in std::fs::read_dir(&root).unwrap().flatten() {
        for run in std::fs::read_dir(recipe.path())
            .into_iter()
            .flatten()
            .flatten()
        {
            let from = run.path().join("model.ppo");
            if !from.is_file() {
                continue;
            }
            let dir = models.join(recipe.file_name()).join(run.file_name());
            std::fs::create_dir_all(&dir).unwrap();
            std::fs::copy(&from, dir.join("model.ppo")).unwrap();
        }
    }
    let victim = models.join("model2_loading/seed3/model.ppo");
    let bytes = std::fs::read(&victim).unwrap();
    std::fs::write(&victim, &bytes[..bytes.len() / 2]).unwrap();
    let o = Command::new(BIN)
        .env("CRANE_MODELS", &models)
        .args(["--episodes", "1", "--quiet", "--out"])
        .arg(&out)
        .output()
        .expect("run");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains(&victim.display().to_string()), "{err}");
    assert!(!out.exists(), "wrote {}", out.display());
    let _ = std::fs::remove_dir_all(&models);
}
