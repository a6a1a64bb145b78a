//! End-to-end test of `paper-table3` on the committed models: the table's columns, its
//! four tasks and five planners, the seed ranges of models #1 and #2, the paper's
//! numbers beside them, and the figures (two targets per task, so it stays quick).

use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_paper-table3");

#[test]
fn the_table_has_every_planner_and_task_with_seed_ranges() {
    let out = std::env::temp_dir().join(format!("paper-table3-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let o = Command::new(BIN)
        .args(["--episodes", "2", "--no-timings", "--quiet", "--out"])
        .arg(&out)
        .output()
        .expect("run paper-table3");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let mut r = csv::Reader::from_path(out.join("table3.csv")).expect("table3.csv");
    let header: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    assert_eq!(
        &header[..6],
        [
            "planner",
            "task",
            "episodes",
            "success_rate",
            "time_s_median",
            "max_swing_deg_median"
        ]
    );
    let rows: Vec<Vec<String>> = r
        .records()
        .map(|x| x.unwrap().iter().map(String::from).collect())
        .collect();
    let tasks = [
        "loading_free",
        "loading_fence",
        "unloading_free",
        "unloading_fence",
    ];
    let planners = [
        "ppo-model1",
        "ppo-model2",
        "ppo-extended",
        "rrt-mpc",
        "direct-mpc",
    ];
    assert_eq!(rows.len(), tasks.len() * planners.len());
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    for p in planners {
        for t in tasks {
            let row = rows
                .iter()
                .find(|r| r[0] == p && r[1] == t)
                .unwrap_or_else(|| panic!("no row {p} {t}"));
            assert_eq!(row[2], "2");
            let rate: f64 = row[3].parse().unwrap();
            assert!((0.0..=1.0).contains(&rate), "{p} {t}: {rate}");
            let seeds: usize = row[col("seeds")].parse().unwrap();
            if p == "ppo-model1" || p == "ppo-model2" {
                assert_eq!(seeds, 3, "{p} {t}: three training seeds");
                let lo: f64 = row[col("success_rate_min")].parse().unwrap();
                let hi: f64 = row[col("success_rate_max")].parse().unwrap();
                assert!(lo <= rate && rate <= hi, "{p} {t}: {lo} {rate} {hi}");
                assert!(!row[col("paper_success_rate")].is_empty());
            }
        }
    }
    let paper = rows
        .iter()
        .find(|r| r[0] == "ppo-model2" && r[1] == "unloading_fence")
        .unwrap();
    assert_eq!(paper[col("paper_success_rate")], "0.47");

    let md = std::fs::read_to_string(out.join("table3.md")).unwrap();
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
