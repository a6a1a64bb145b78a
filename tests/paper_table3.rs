//! End-to-end test of `paper-table3` on the committed models: the table's columns, its
//! four tasks and five planners, and every number of `table3.csv` and of the success
//! cells of `table3.md` recomputed from the `episodes.csv` the same run wrote (the
//! headline from the registered model's own episodes, the seed ranges from each
//! training seed's), the paper's numbers beside them, and the figures (two targets per
//! task, so it stays quick). The check is also run on the committed results/paper/,
//! and on tables broken on purpose, which it must refuse.

use std::path::Path;
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_paper-table3");

const TASKS: [&str; 4] = [
    "loading_free",
    "loading_fence",
    "unloading_free",
    "unloading_fence",
];

const PLANNERS: [&str; 5] = [
    "ppo-model1",
    "ppo-model2",
    "ppo-extended",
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
/// episodes of one planner on one task, from `episodes.csv`.
#[derive(Debug, Clone, Copy)]
struct Recomputed {
    episodes: usize,
    rate: f64,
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

fn recompute(episodes: &Table, planner: &str, task: &str) -> Option<Recomputed> {
    let mine: Vec<&Vec<String>> = episodes
        .rows
        .iter()
        .filter(|r| episodes.cell(r, "planner") == planner && episodes.cell(r, "scenario") == task)
        .collect();
    if mine.is_empty() {
        return None;
    }
    let ok: Vec<&&Vec<String>> = mine
        .iter()
        .filter(|r| episodes.cell(r, "success") == "1")
        .collect();
    let values = |name: &str| -> Vec<f64> {
        ok.iter()
            .map(|r| episodes.cell(r, name).parse().unwrap())
            .collect()
    };
    Some(Recomputed {
        episodes: mine.len(),
        rate: ok.len() as f64 / mine.len() as f64,
        time_median: median(values("time_s")),
        swing_median: median(values("max_swing_deg")),
    })
}

/// `planner` and its training seeds in `episodes.csv` (`<planner>-seed<k>`), the
/// registered model first.
fn seed_names(episodes: &Table, planner: &str) -> Vec<String> {
    let prefix = format!("{planner}-seed");
    let mut names = vec![planner.to_string()];
    for r in &episodes.rows {
        let p = episodes.cell(r, "planner");
        if p.starts_with(&prefix) && !names.iter().any(|n| n == p) {
            names.push(p.to_string());
        }
    }
    names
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

fn min_max(xs: impl Iterator<Item = Option<f64>>) -> (Option<f64>, Option<f64>) {
    let v: Vec<f64> = xs.flatten().collect();
    if v.is_empty() {
        return (None, None);
    }
    let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (Some(lo), Some(hi))
}

/// The success cell of `table3.md` for a main rate and the seeds' rates: `rate` in
/// percent, with ` [lo-hi]` when several seeds ran.
fn md_cell(main: f64, seeds: &[f64]) -> String {
    let pct = |x: f64| format!("{:.0}", 100.0 * x);
    if seeds.len() < 2 {
        return pct(main);
    }
    let (lo, hi) = min_max(seeds.iter().map(|&x| Some(x)));
    format!("{} [{}-{}]", pct(main), pct(lo.unwrap()), pct(hi.unwrap()))
}

/// Checks every row of `table` (table3.csv) against `episodes` (the episodes.csv of
/// the same run) and the success rows of `md` (table3.md): the episodes, the headline
/// rate and medians are the registered planner's own; `seeds` counts it and its
/// training seeds; the min/max columns are the min/max over those seeds. Returns every
/// disagreement found.
fn check_against_episodes(table: &Table, episodes: &Table, md: &str) -> Result<(), Vec<String>> {
    let mut problems = Vec::new();
    let mut md_rows: Vec<(String, Vec<String>)> = Vec::new();
    for row in &table.rows {
        let (planner, task) = (table.cell(row, "planner"), table.cell(row, "task"));
        let at = format!("{planner} {task}");
        let Some(main) = recompute(episodes, planner, task) else {
            problems.push(format!("{at}: no episodes"));
            continue;
        };
        let seeds: Vec<Recomputed> = seed_names(episodes, planner)
            .iter()
            .filter_map(|p| recompute(episodes, p, task))
            .collect();
        let mut expect = |column: &str, ok: bool, want: String| {
            if !ok {
                problems.push(format!(
                    "{at}: {column} is `{}`, the episodes give {want}",
                    table.cell(row, column)
                ));
            }
        };
        let cell = |c: &str| table.cell(row, c);
        expect(
            "episodes",
            cell("episodes") == main.episodes.to_string(),
            main.episodes.to_string(),
        );
        expect(
            "success_rate",
            cell("success_rate") == format!("{:.2}", main.rate),
            format!("{:.2}", main.rate),
        );
        expect(
            "time_s_median",
            same_number(cell("time_s_median"), main.time_median, 2, 0.005),
            format!("{:?}", main.time_median),
        );
        expect(
            "max_swing_deg_median",
            same_number(cell("max_swing_deg_median"), main.swing_median, 3, 5e-5),
            format!("{:?}", main.swing_median),
        );
        expect(
            "seeds",
            cell("seeds") == seeds.len().to_string(),
            seeds.len().to_string(),
        );
        let (lo, hi) = min_max(seeds.iter().map(|s| Some(s.rate)));
        for (column, want) in [("success_rate_min", lo), ("success_rate_max", hi)] {
            let w = format!("{:.2}", want.unwrap());
            expect(column, cell(column) == w, w.clone());
        }
        let ranges = [
            (
                "time_s_median",
                2,
                0.005,
                min_max(seeds.iter().map(|s| s.time_median)),
            ),
            (
                "max_swing_deg_median",
                3,
                5e-5,
                min_max(seeds.iter().map(|s| s.swing_median)),
            ),
        ];
        for (stem, d, slack, (lo, hi)) in ranges {
            for (end, want) in [("min", lo), ("max", hi)] {
                let column = format!("{stem}_{end}");
                expect(
                    &column,
                    same_number(cell(&column), want, d, slack),
                    format!("{want:?}"),
                );
            }
        }
        let rates: Vec<f64> = seeds.iter().map(|s| s.rate).collect();
        match md_rows.iter_mut().find(|(p, _)| p == planner) {
            Some((_, cells)) => cells.push(md_cell(main.rate, &rates)),
            None => md_rows.push((planner.to_string(), vec![md_cell(main.rate, &rates)])),
        }
    }
    for (planner, cells) in md_rows {
        let line = format!("| {planner} | {} |", cells.join(" | "));
        if !md.lines().any(|l| l == line) {
            problems.push(format!("table3.md has no success row `{line}`"));
        }
    }
    if problems.is_empty() {
        Ok(())
    } else {
        Err(problems)
    }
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
            "task",
            "episodes",
            "success_rate",
            "time_s_median",
            "max_swing_deg_median"
        ]
    );
    assert_eq!(table.rows.len(), TASKS.len() * PLANNERS.len());
    for p in PLANNERS {
        for t in TASKS {
            let row = table
                .rows
                .iter()
                .find(|r| r[0] == p && r[1] == t)
                .unwrap_or_else(|| panic!("no row {p} {t}"));
            assert_eq!(table.cell(row, "episodes"), "2");
            let seeds = table.cell(row, "seeds");
            match p {
                "ppo-model1" | "ppo-model2" => {
                    assert_eq!(seeds, "3", "{p} {t}: three training seeds")
                }
                // The extended model's seeds are those trained (results/models/).
                "ppo-extended" => assert_ne!(seeds, "0", "{p} {t}"),
                _ => assert_eq!(seeds, "1", "{p} {t}"),
            }
            let paper = table.cell(row, "paper_success_rate");
            assert_eq!(
                paper.is_empty(),
                !(p == "ppo-model1" || p == "ppo-model2"),
                "{p} {t}: `{paper}`"
            );
        }
    }
    let paper = table
        .rows
        .iter()
        .find(|r| r[0] == "ppo-model2" && r[1] == "unloading_fence")
        .unwrap();
    assert_eq!(table.cell(paper, "paper_success_rate"), "0.47");

    let episodes = Table::read(&out.join("episodes.csv"));
    // The planners of the table and every training seed ran 2 episodes of every task.
    let mut names: Vec<&str> = episodes
        .rows
        .iter()
        .map(|r| episodes.cell(r, "planner"))
        .collect();
    names.sort_unstable();
    names.dedup();
    for p in PLANNERS {
        assert!(names.contains(&p), "{p} not in episodes.csv");
    }
    assert_eq!(episodes.rows.len(), names.len() * TASKS.len() * 2);
    let md = std::fs::read_to_string(out.join("table3.md")).unwrap();
    if let Err(problems) = check_against_episodes(&table, &episodes, &md) {
        panic!(
            "table3 disagrees with episodes.csv:\n{}",
            problems.join("\n")
        );
    }
    assert!(
        md.contains("| paper, model1 | 100 | 99 | 100 | 98 |"),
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
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn the_committed_table_agrees_with_its_episodes() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("results/paper");
    let table = Table::read(&dir.join("table3.csv"));
    let episodes = Table::read(&dir.join("episodes.csv"));
    let md = std::fs::read_to_string(dir.join("table3.md")).unwrap();
    assert_eq!(table.rows.len(), TASKS.len() * PLANNERS.len());
    if let Err(problems) = check_against_episodes(&table, &episodes, &md) {
        panic!(
            "results/paper/table3 disagrees with its episodes.csv:\n{}",
            problems.join("\n")
        );
    }
}

/// A run of one planner with two training seeds on one task, 4 episodes each: the
/// registered model reaches 3, seed 1 reaches 2, seed 2 all 4 (times 10-13 s).
fn small_run() -> (Table, Table, String) {
    let mut episodes = String::from("scenario,planner,episode,success,time_s,max_swing_deg\n");
    for (planner, reached) in [("ppo-m", 3), ("ppo-m-seed1", 2), ("ppo-m-seed2", 4)] {
        for e in 0..4 {
            let ok = u8::from(e < reached);
            let time = 10.0 + e as f64;
            let swing = 2.0 + 0.25 * e as f64;
            episodes.push_str(&format!(
                "loading_fence,{planner},{e},{ok},{time:.2},{swing:.4}\n"
            ));
        }
    }
    let table = "planner,task,episodes,success_rate,time_s_median,max_swing_deg_median,seeds,\
                 success_rate_min,success_rate_max,time_s_median_min,time_s_median_max,\
                 max_swing_deg_median_min,max_swing_deg_median_max,paper_success_rate\n\
                 ppo-m,loading_fence,4,0.75,11.00,2.250,3,0.50,1.00,10.50,11.50,2.125,2.375,\n";
    let md = "| planner | loading_fence |\n|---|---|\n| ppo-m | 75 [50-100] |\n".to_string();
    (Table::parse(table), Table::parse(&episodes), md)
}

#[test]
fn the_check_refuses_a_table_that_disagrees_with_its_episodes() {
    let (table, episodes, md) = small_run();
    assert_eq!(check_against_episodes(&table, &episodes, &md), Ok(()));
    let broken = |column: &str, value: &str| {
        let mut t = table.clone();
        let c = t.col(column);
        t.rows[0][c] = value.to_string();
        check_against_episodes(&t, &episodes, &md).unwrap_err()
    };
    // The range the old check accepted: the headline rate lies in [min, max], but the
    // max is not the best seed's.
    let p = broken("success_rate_max", "0.75");
    assert!(p[0].contains("success_rate_max is `0.75`"), "{p:?}");
    // The headline rate of a training seed (inside the range) instead of the
    // registered model's.
    let p = broken("success_rate", "0.50");
    assert!(
        p[0].contains("success_rate is `0.50`, the episodes give 0.75"),
        "{p:?}"
    );
    let p = broken("success_rate_min", "0.75");
    assert!(p[0].contains("success_rate_min"), "{p:?}");
    let p = broken("seeds", "2");
    assert!(p[0].contains("seeds is `2`"), "{p:?}");
    let p = broken("time_s_median_max", "11.00");
    assert!(p[0].contains("time_s_median_max"), "{p:?}");
    let p = broken("max_swing_deg_median", "2.500");
    assert!(p[0].contains("max_swing_deg_median"), "{p:?}");
    // A seed's episode flipped: the range no longer matches the table.
    let mut flipped = episodes.clone();
    let s = flipped.col("success");
    let row = flipped
        .rows
        .iter_mut()
        .find(|r| r[1] == "ppo-m-seed1" && r[s] == "0")
        .unwrap();
    row[s] = "1".into();
    let p = check_against_episodes(&table, &flipped, &md).unwrap_err();
    assert!(p.iter().any(|x| x.contains("success_rate_min")), "{p:?}");
    // The Markdown cell with another range.
    let p =
        check_against_episodes(&table, &episodes, &md.replace("[50-100]", "[75-100]")).unwrap_err();
    assert!(p[0].contains("table3.md has no success row"), "{p:?}");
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
