//! End-to-end tests of the `bench-planners` binary: outputs, determinism, bad input.

use std::path::Path;
use std::process::{Command, Output};

mod common;
use common::{BIN, run, tmp};

/// The columns DESIGN.md requires, in order, at the start of episodes.csv.
const DESIGN_EPISODE_COLUMNS: [&str; 20] = [
    "scenario",
    "planner",
    "episode",
    "seed",
    "target_x_m",
    "target_y_m",
    "target_z_m",
    "outcome",
    "success",
    "time_s",
    "steps",
    "path_m",
    "max_swing_deg",
    "rms_swing_deg",
    "residual_swing_deg",
    "final_error_m",
    "min_clearance_m",
    "plan_ms",
    "act_us_mean",
    "act_us_max",
];

const DESIGN_SUMMARY_COLUMNS: [&str; 15] = [
    "scenario",
    "planner",
    "episodes",
    "successes",
    "success_rate",
    "success_ci_low",
    "success_ci_high",
    "time_s_median",
    "time_s_q1",
    "time_s_q3",
    "max_swing_deg_median",
    "max_swing_deg_q1",
    "max_swing_deg_q3",
    "plan_ms_mean",
    "act_us_mean",
];

fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut r = csv::Reader::from_path(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let header = r
        .headers()
        .expect("header")
        .iter()
        .map(String::from)
        .collect();
    let rows = r
        .records()
        .map(|x| x.expect("row").iter().map(String::from).collect())
        .collect();
    (header, rows)
}

fn col(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name}"))
}

fn five_episodes(out: &Path, extra: &[&str]) -> Output {
    let o = out.to_string_lossy().to_string();
    let mut args = vec![
        "--scenario",
        "unloading_fence",
        "--episodes",
        "5",
        "--out",
        &o,
        "--quiet",
    ];
    args.extend_from_slice(extra);
    run(&args)
}

#[test]
fn five_episodes_write_tidy_csv_and_plots() {
    let out = tmp("five");
    let o = five_episodes(&out, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let (h, rows) = read_csv(&out.join("episodes.csv"));
    assert_eq!(
        &h[..20],
        DESIGN_EPISODE_COLUMNS.map(String::from).as_slice()
    );
    let planners: Vec<String> = {
        let mut v: Vec<String> = rows.iter().map(|r| r[1].clone()).collect();
        v.dedup();
        v
    };
    assert!(!planners.is_empty());
    for p in &planners {
        assert_eq!(rows.iter().filter(|r| &r[1] == p).count(), 5, "{p}");
    }
    let outcomes = [
        "reached",
        "collision",
        "swing_limit",
        "timeout",
        "unreachable",
        "plan_failed",
        "sim_diverged",
        "error",
    ];
    for r in &rows {
        assert_eq!(r[0], "unloading_fence");
        assert!(outcomes.contains(&r[col(&h, "outcome")].as_str()), "{r:?}");
        // The default criterion is the set-down; `reached` is the paper's.
        let success = &r[col(&h, "success")];
        assert_eq!(success, &r[col(&h, "set_down")], "{r:?}");
        let reached = r[col(&h, "reached")] == "1";
        assert_eq!(reached, r[col(&h, "outcome")] == "reached", "{r:?}");
        assert!(r[col(&h, "set_down")] == "0" || reached, "{r:?}");
        assert_eq!(r[col(&h, "placed")], "0", "no placement window: {r:?}");
        for name in [
            "time_s",
            "path_m",
            "max_swing_deg",
            "rms_swing_deg",
            "plan_ms",
            "act_us_mean",
        ] {
            let v: f64 = r[col(&h, name)]
                .parse()
                .unwrap_or_else(|_| panic!("{name} in {r:?}"));
            assert!(v >= 0.0 && v.is_finite(), "{name} = {v}");
        }
        let steps: u32 = r[col(&h, "steps")].parse().expect("steps");
        assert!(steps <= 400);
        let swing: f64 = r[col(&h, "max_swing_deg")].parse().expect("swing");
        assert!(swing < 90.0);
    }

    // summary.csv agrees with episodes.csv.
    let (sh, srows) = read_csv(&out.join("summary.csv"));
    assert_eq!(
        &sh[..DESIGN_SUMMARY_COLUMNS.len()],
        DESIGN_SUMMARY_COLUMNS.map(String::from).as_slice()
    );
    // Each successful episode took at least its transport-time lower bound, and its
    // ratio is its time over the bound (to the cells' decimals).
    let ok: Vec<&Vec<String>> = rows
        .iter()
        .filter(|r| r[col(&h, "success")] == "1")
        .collect();
    assert!(
        !ok.is_empty(),
        "no successful episode to check against its bound"
    );
    for r in ok {
        let ratio: f64 = r[col(&h, "time_ratio")].parse().expect("time_ratio");
        let lb: f64 = r[col(&h, "time_lb_s")].parse().expect("time_lb_s");
        let t: f64 = r[col(&h, "time_s")].parse().expect("time_s");
        assert!(lb > 0.0 && t >= lb && ratio >= 1.0, "{r:?}");
        assert!((ratio - t / lb).abs() < 2e-3 * ratio, "{r:?}");
    }
    assert_eq!(srows.len(), planners.len());
    for s in &srows {
        let mine: Vec<&Vec<String>> = rows.iter().filter(|r| r[1] == s[1]).collect();
        let successes = mine.iter().filter(|r| r[col(&h, "success")] == "1").count();
        assert_eq!(s[col(&sh, "episodes")], "5");
        assert_eq!(s[col(&sh, "successes")], successes.to_string());
        let rate: f64 = s[col(&sh, "success_rate")].parse().expect("rate");
        assert!((rate - successes as f64 / 5.0).abs() < 1e-9);
        let lo: f64 = s[col(&sh, "success_ci_low")].parse().expect("lo");
        let hi: f64 = s[col(&sh, "success_ci_high")].parse().expect("hi");
        assert!(lo <= rate && rate <= hi && (0.0..=1.0).contains(&lo) && hi <= 1.0);
    }

    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("meta.json")).expect("meta")).expect("json");
    assert!(meta["git_revision"].is_string());
    assert!(meta["versions"]["rapier3d"].is_string());
    // Each planner's resolved configuration is an object that reads back as a
    // PlannerConfig: RRT* settings and budget for the rrt- entries, the controller's
    // kind from the entry's name; the jrrt- entries search in joint space.
    let configs = &meta["scenarios"][0]["planner_configs"];
    for p in &planners {
        let c: crane_bench::PlannerConfig = serde_json::from_value(configs[p].clone())
            .unwrap_or_else(|e| panic!("{p}: {e}: {}", configs[p]));
        let planned = p.starts_with("rrt-") || p.starts_with("jrrt-");
        assert_eq!(c.path_planner.is_some(), planned, "{p}");
        if planned {
            let space = &configs[p]["path_planner"]["rrt"]["space"];
            let want = if p.starts_with('j') { "joint" } else { "tip" };
            assert_eq!(space, want, "{p}: {}", configs[p]);
        }
        let kind = configs[p]["controller"]["kind"].as_str().expect("kind");
        let want = match p.rsplit('-').next() {
            Some("mpc") => "mpc",
            Some("track" | "zvd") => "track",
            _ => "ppo",
        };
        assert_eq!(kind, want, "{p}");
        if p.ends_with("-zvd") {
            assert_eq!(configs[p]["controller"]["track"]["shaper"], "zvd", "{p}");
        }
    }

    let mut plots = 0;
    for e in std::fs::read_dir(&out).expect("dir").flatten() {
        let p = e.path();
        let bytes = std::fs::read(&p).expect("read");
        match p.extension().and_then(|x| x.to_str()) {
            Some("png") => {
                plots += 1;
                assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "{}", p.display());
                assert!(
                    bytes.len() > 8_000,
                    "{} is {} bytes",
                    p.display(),
                    bytes.len()
                );
            }
            Some("svg") => {
                plots += 1;
                let t = String::from_utf8(bytes).expect("utf8");
                assert!(
                    t.contains("<svg") && t.trim_end().ends_with("</svg>"),
                    "{}",
                    p.display()
                );
                assert!(t.contains("<text"), "{} has no text", p.display());
                assert!(t.len() > 3_000, "{} is {} bytes", p.display(), t.len());
            }
            _ => {}
        }
    }
    // success, time, max_swing, swing trace, paths top, side and 3D: PNG + SVG each.
    assert_eq!(plots, 14);
    for ext in ["png", "svg"] {
        assert!(
            out.join(format!("paths_unloading_fence_3d.{ext}"))
                .is_file()
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn repeated_runs_and_thread_counts_give_identical_csv() {
    let (a, b, c) = (tmp("det-a"), tmp("det-b"), tmp("det-c"));
    for (dir, threads) in [(&a, "2"), (&b, "2"), (&c, "1")] {
        let o = five_episodes(dir, &["--no-timings", "--no-plots", "--threads", threads]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    for f in ["episodes.csv", "summary.csv"] {
        let x = std::fs::read(a.join(f)).expect("a");
        assert_eq!(x, std::fs::read(b.join(f)).expect("b"), "{f}: run twice");
        assert_eq!(
            x,
            std::fs::read(c.join(f)).expect("c"),
            "{f}: 1 vs 2 threads"
        );
    }
    for d in [a, b, c] {
        let _ = std::fs::remove_dir_all(d);
    }
}

fn assert_refused(args: &[&str], needle: &str, out: &Path) {
    let o = run(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(needle), "{args:?}: `{needle}` not in: {err}");
    assert!(!out.join("episodes.csv").exists(), "{args:?} wrote output");
}

#[test]
fn bad_input_is_refused_with_exit_code_2_and_writes_nothing() {
    let out = tmp("bad");
    let o = out.to_string_lossy().to_string();
    assert_refused(
        &["--scenario", "no_such_set", "--out", &o],
        "unknown scenario",
        &out,
    );
    assert_refused(
        &[
            "--scenario",
            "unloading_fence",
            "--planners",
            "nope",
            "--out",
            &o,
        ],
        "unknown planner `nope`",
        &out,
    );
    assert_refused(
        &[
            "--scenario",
            "unloading_fence",
            "--episodes",
            "0",
            "--out",
            &o,
        ],
        "--episodes",
        &out,
    );

    // A malformed scenario file outside the repo: the error names the file and line.
    std::fs::create_dir_all(&out).expect("mkdir");
    let bad = out.join("broken.toml");
    std::fs::write(&bad, "name = \"x\"\ndescription = \"y\"\ntask = = 3\n").expect("write");
    let b = bad.to_string_lossy().to_string();
    assert_refused(&["--scenario", &b, "--out", &o], "broken.toml:3", &out);

    // An output path that is a file is refused and left as it was.
    let file = out.join("a_file");
    std::fs::write(&file, "keep me").expect("write");
    let f = file.to_string_lossy().to_string();
    assert_refused(
        &["--scenario", "unloading_fence", "--out", &f],
        "not a directory",
        &out,
    );
    assert_eq!(std::fs::read_to_string(&file).expect("read"), "keep me");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn help_explains_the_options_the_outputs_and_the_exit_codes() {
    let o = run(&["--help"]);
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout);
    for needle in [
        "--scenario <SCENARIO>",
        "[default: unloading_fence]",
        "--planners <PLANNERS>",
        "--episodes <EPISODES>",
        "--seed <SEED>",
        "--out <OUT>",
        "--threads <THREADS>",
        "--quiet",
        "--no-timings",
        "--no-plots",
        "--list",
        "episodes.csv",
        "summary.csv",
        "meta.json",
        "2 bad input",
    ] {
        assert!(text.contains(needle), "`{needle}` not in:\n{text}");
    }
}

#[test]
fn list_prints_one_line_per_scenario_and_planner() {
    let o = run(&["--list"]);
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout);
    for name in [
        "loading_free",
        "loading_lidar",
        "loading_tripods",
        "loading_fence",
        "unloading_free",
        "unloading_lidar",
        "unloading_tripods",
        "unloading_fence",
    ] {
        assert_eq!(
            text.lines()
                .filter(|l| l.trim_start().starts_with(name))
                .count(),
            1,
            "{name}"
        );
    }
    assert!(text.contains("planners:"));
}

/// Success rate of one planner over 20 episodes of a scenario, read from summary.csv.
/// The share of 20 episodes that reached the target (the paper's criterion).
fn reach_rate(scenario: &str, planner: &str) -> f64 {
    let out = tmp(&format!("rate-{scenario}-{planner}"));
    let o = out.to_string_lossy().to_string();
    let args = [
        "--scenario",
        scenario,
        "--planners",
        planner,
        "--episodes",
        "20",
        "--out",
        &o,
        "--quiet",
        "--no-plots",
    ];
    let r = run(&args);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let (h, rows) = read_csv(&out.join("summary.csv"));
    let _ = std::fs::remove_dir_all(&out);
    rows[0][col(&h, "reach_rate")].parse().expect("rate")
}

#[test]
fn rrt_mpc_clears_the_fence_and_direct_mpc_lifts_the_free_scenes() {
    for s in ["unloading_fence", "loading_fence"] {
        let rate = reach_rate(s, "rrt-mpc");
        assert!(rate >= 0.95, "rrt-mpc on {s}: {rate}");
    }
    for s in ["loading_free", "unloading_free"] {
        let rate = reach_rate(s, "direct-mpc");
        assert!(rate >= 0.98, "direct-mpc on {s}: {rate}");
    }
}

/// A model file that does not load (truncated) or is of another task than the protocol
/// runs on the scenario (an unloading policy where the paper's protocol runs the
/// loading one) stops the run before any episode with exit code 2, naming the file.
#[test]
fn a_broken_or_misplaced_model_is_refused_before_any_episode() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("results/models");
    let models = tmp("models");
    let dir = models.join("model1_loading/seed0");
    std::fs::create_dir_all(&dir).expect("mkdir");
    let file = dir.join("model.ppo");
    let out = tmp("models-out");
    let o = out.to_string_lossy().to_string();
    let refused = |needle: &str| {
        let r = Command::new(BIN)
            .env("CRANE_MODELS", &models)
            .args(["--scenario", "loading_free", "--planners", "ppo-model1-s0"])
            .args(["--episodes", "2", "--quiet", "--out", &o])
            .output()
            .expect("run");
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{err}");
        assert!(err.contains(needle), "`{needle}` not in: {err}");
        assert!(err.contains(&file.display().to_string()), "{err}");
        assert!(!out.join("episodes.csv").exists());
    };
    let good = std::fs::read(root.join("model1_loading/seed0/model.ppo")).expect("model");
    std::fs::write(&file, &good[..good.len() / 3]).expect("write");
    refused("ppo-model1-s0");
    let unloading = std::fs::read(root.join("model1_unloading/seed0/model.ppo")).expect("model");
    std::fs::write(&file, unloading).expect("write");
    refused("trained on unloading scenes");
    // The right file runs.
    std::fs::write(&file, good).expect("write");
    let r = Command::new(BIN)
        .env("CRANE_MODELS", &models)
        .args(["--scenario", "loading_free", "--planners", "ppo-model1-s0"])
        .args(["--episodes", "2", "--quiet", "--no-plots", "--out", &o])
        .output()
        .expect("run");
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let _ = std::fs::remove_dir_all(&models);
    let _ = std::fs::remove_dir_all(&out);
}
