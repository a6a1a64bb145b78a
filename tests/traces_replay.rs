//! `bench-planners --traces` and `bench-planners replay`: what the trace files hold
//! against episodes.csv, which episodes are traced, byte-identical reruns, and the
//! replay page's contents and errors. (The page in a browser: scripts/ci/browser.sh.)

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Output;

mod common;
use common::{run, tmp};

/// Rows of a CSV file as column -> value maps.
fn rows(path: &Path) -> Vec<BTreeMap<String, String>> {
    let mut r = csv::Reader::from_path(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let h: Vec<String> = r
        .headers()
        .expect("header")
        .iter()
        .map(String::from)
        .collect();
    r.records()
        .map(|x| {
            let x = x.expect("row");
            h.iter().cloned().zip(x.iter().map(String::from)).collect()
        })
        .collect()
}

/// Every file under `d/traces/`, its path relative to `d` and its bytes, sorted.
fn trace_files(d: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut v: Vec<(PathBuf, Vec<u8>)> = Vec::new();
    let mut stack = vec![d.join("traces")];
    while let Some(p) = stack.pop() {
        for e in std::fs::read_dir(&p).expect("dir").flatten() {
            let q = e.path();
            if q.is_dir() {
                stack.push(q);
            } else {
                let bytes = std::fs::read(&q).expect("read");
                v.push((q.strip_prefix(d).expect("in").into(), bytes));
            }
        }
    }
    v.sort();
    v
}

fn f(m: &BTreeMap<String, String>, k: &str) -> f64 {
    m[k].parse().unwrap_or_else(|_| panic!("{k} = `{}`", m[k]))
}

/// Two planners on unloading_fence: `direct-track` collides with the fence, `rrt-mpc`
/// goes over it and places the column (tested in tests/bench_planners.rs).
fn traced(out: &Path, traces: &str, episodes: &str) -> Output {
    let o = out.to_string_lossy().to_string();
    run(&[
        "--scenario",
        "unloading_fence",
        "--planners",
        "direct-track,rrt-mpc",
        "--episodes",
        episodes,
        "--traces",
        traces,
        "--no-plots",
        "--no-timings",
        "--quiet",
        "--threads",
        "2",
        "--out",
        &o,
    ])
}

#[test]
fn traces_hold_every_control_step_and_agree_with_the_episode_table() {
    let out = tmp("agree");
    let o = traced(&out, "2", "3");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let eps = rows(&out.join("episodes.csv"));
    let index = rows(&out.join("traces").join("index.csv"));
    // The first two episodes of each planner, in the table's order.
    let keys: Vec<(String, String)> = index
        .iter()
        .map(|r| (r["planner"].clone(), r["episode"].clone()))
        .collect();
    let want: Vec<(String, String)> = ["direct-track", "rrt-mpc"]
        .iter()
        .flat_map(|p| ["0", "1"].map(|e| (p.to_string(), e.to_string())))
        .collect();
    assert_eq!(keys, want);
    let mut rested = 0;
    for ix in &index {
        let ep = eps
            .iter()
            .find(|e| e["planner"] == ix["planner"] && e["episode"] == ix["episode"])
            .expect("the traced episode is in episodes.csv");
        for k in [
            "seed",
            "outcome",
            "detail",
            "target_x_m",
            "target_y_m",
            "reached",
            "placed",
            "set_down",
        ] {
            assert_eq!(ix[k], ep[k], "{k}");
        }
        let trace = rows(&out.join("traces").join(&ix["trace_file"]));
        assert_eq!(trace.len().to_string(), ix["rows"]);
        let steps: usize = ep["steps"].parse().expect("steps");
        let lift: Vec<_> = trace.iter().filter(|r| r["phase"] == "lift").collect();
        // A row per control step of the lift, and the state it ended in.
        assert!(
            lift.len() == steps + 1 || (ep["reached"] == "1" && lift.len() == steps),
            "{} lift rows for {steps} steps",
            lift.len()
        );
        let first = &trace[0];
        assert_eq!(f(first, "time_s"), 0.0);
        // The rope's three links (3 m): their top ends 1 m apart, the first at the tip.
        for r in &trace {
            let at = |p: &str| {
                [
                    f(r, &format!("{p}_x_m")),
                    f(r, &format!("{p}_y_m")),
                    f(r, &format!("{p}_z_m")),
                ]
            };
            let d = |a: [f64; 3], b: [f64; 3]| {
                ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
            };
            assert!(
                d(at("rope1"), at("tip")) < 0.03,
                "the rope hangs from the tip"
            );
            assert!((d(at("rope1"), at("rope2")) - 1.0).abs() < 0.03);
            assert!((d(at("rope2"), at("rope3")) - 1.0).abs() < 0.03);
            assert!(!r.contains_key("rope4_x_m"));
        }
        assert!(
            (f(first, "payload_z_m") - 1.35).abs() < 1e-3,
            "starts on the bed"
        );
        for r in &trace {
            let q = [
                r["payload_qw"].as_str(),
                &r["payload_qx"],
                &r["payload_qy"],
                &r["payload_qz"],
            ]
            .map(|x| x.parse::<f64>().expect("q"));
            let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
            assert!((n - 1.0).abs() < 1e-4, "unit quaternion: {n}");
            let sw = f(r, "swing_deg");
            let (sx, sy) = (f(r, "swing_x_deg"), f(r, "swing_y_deg"));
            assert!(sw + 1e-3 >= sx.abs().max(sy.abs()), "{sw} {sx} {sy}");
        }
        let last = trace.last().expect("rows");
        // The largest swing is the lift's, up to the first reach (a slack rope after the
        // touchdown has no swing to speak of).
        let max_swing = lift.iter().map(|r| f(r, "swing_deg")).fold(0.0, f64::max);
        assert!(max_swing <= f(ep, "max_swing_deg") + 1e-3);
        if ep["outcome"] == "collision" {
            assert_eq!(last["event"], "collision");
            assert_eq!(last["collision_with"], "fence");
            assert_eq!(
                format!("{} hit {}", last["collision_by"], last["collision_with"]),
                ep["detail"]
            );
            // The contact is on the part that hit, here the column: within its half
            // length and radius of its centre at the end.
            let c = [
                f(ix, "contact_x_m"),
                f(ix, "contact_y_m"),
                f(ix, "contact_z_m"),
            ];
            let p = [
                f(last, "payload_x_m"),
                f(last, "payload_y_m"),
                f(last, "payload_z_m"),
            ];
            let d = ((c[0] - p[0]).powi(2) + (c[1] - p[1]).powi(2) + (c[2] - p[2]).powi(2)).sqrt();
            assert!(
                d < 2.5 + 0.15 + 0.05,
                "contact {d} m from the column's centre"
            );
            assert!(ix["plan_file"].is_empty(), "direct-track plans no path");
            assert!((f(last, "time_s") - f(ep, "time_s")).abs() < 0.006);
        } else {
            assert_eq!(ep["outcome"], "reached");
            assert!(trace.iter().any(|r| r["event"] == "reached"));
            assert_eq!(
                last["event"],
                if ep["set_down"] == "1" {
                    "set_down"
                } else {
                    "not_set_down"
                }
            );
            assert!(ix["contact_x_m"].is_empty());
            if ep["set_down"] == "1" {
                // At rest at the end: the support carries the load (the sling pulls
                // under a tenth of its weight) and it has stood still for the last
                // second (10 control steps).
                assert!(f(last, "sling_tension") < 0.1, "{last:?}");
                let before = &trace[trace.len() - 11];
                let moved = ["x", "y", "z"].map(|a| {
                    f(last, &format!("payload_{a}_m")) - f(before, &format!("payload_{a}_m"))
                });
                let speed = moved.iter().map(|d| d * d).sum::<f64>().sqrt() / 1.0;
                assert!(speed < 0.1, "{speed} m/s over the last second");
                rested += 1;
            }
            assert!((f(last, "distance_m") - f(ep, "final_error_m")).abs() < 1e-4);
            let plan = rows(&out.join("traces").join(&ix["plan_file"]));
            assert!(plan.len() >= 2, "rrt-mpc's waypoints");
            let p0 = &plan[0];
            let t0 = &trace[0];
            for a in ["x", "y", "z"] {
                let (w, t) = (f(p0, &format!("tip_{a}_m")), f(t0, &format!("tip_{a}_m")));
                assert!(
                    (w - t).abs() < 0.05,
                    "the plan starts at the tip: {a} {w} {t}"
                );
            }
        }
    }
    assert!(rested >= 1, "no traced episode was set down");
    let scene: serde_json::Value = serde_json::from_slice(
        &std::fs::read(out.join("traces/unloading_fence/scene.json")).expect("scene.json"),
    )
    .expect("json");
    let names: Vec<&str> = scene["items"]
        .as_array()
        .expect("items")
        .iter()
        .map(|i| i["name"].as_str().expect("name"))
        .collect();
    assert!(
        names.contains(&"fence") && names.contains(&"truck"),
        "{names:?}"
    );
    let links: Vec<&str> = scene["crane"]["links"]
        .as_array()
        .expect("links")
        .iter()
        .map(|l| l["link"].as_str().expect("link"))
        .collect();
    assert_eq!(links, ["column", "boom", "extension"]);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn the_selection_decides_which_episodes_are_traced_and_reruns_are_byte_identical() {
    let out = tmp("select");
    assert!(traced(&out, "failures", "3").status.success());
    let eps = rows(&out.join("episodes.csv"));
    let index = rows(&out.join("traces").join("index.csv"));
    let failed = eps.iter().filter(|e| e["success"] == "0").count();
    assert!(failed > 0);
    assert_eq!(index.len(), failed);
    assert!(index.iter().all(|r| r["success"] == "0"));
    let again = tmp("select-again");
    assert!(traced(&again, "failures", "3").status.success());
    assert!(
        trace_files(&out) == trace_files(&again),
        "the same traces, byte for byte"
    );
    // A rerun into the same directory that traces less leaves no stale trace behind.
    assert!(traced(&out, "1", "3").status.success());
    let files = trace_files(&out);
    assert!(
        files
            .iter()
            .all(|(p, _)| !p.to_string_lossy().contains("e002")),
        "{files:?}"
    );
    assert_eq!(rows(&out.join("traces").join("index.csv")).len(), 2);
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&again);
}

#[test]
fn replay_writes_one_self_contained_page_of_the_traced_episodes() {
    let out = tmp("replay");
    assert!(traced(&out, "all", "2").status.success());
    let page = out.join("page.html");
    let o = run(&[
        "replay",
        &out.to_string_lossy(),
        "--out",
        &page.to_string_lossy(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(said.contains("4 episodes of 2 planners"), "{said}");
    let html = std::fs::read_to_string(&page).expect("page");
    assert!(html.starts_with("<!DOCTYPE html>"));
    // No address to fetch: scripts and styles are inline, three.js and its licence in.
    for bad in ["src=\"http", "href=\"http", "<script src", "<link "] {
        assert!(!html.contains(bad), "{bad}");
    }
    assert!(html.contains("Copyright 2010-2024 Three.js Authors") && html.contains("MIT License"));
    assert!(html.contains("id=\"three-core\"") && html.contains("window.replay"));
    let start = html.find("id=\"replay-data\">").expect("data") + "id=\"replay-data\">".len();
    let end = start + html[start..].find("</script>").expect("end");
    let data: serde_json::Value = serde_json::from_str(&html[start..end]).expect("json");
    let eps = data["episodes"].as_array().expect("episodes");
    assert_eq!(eps.len(), 4);
    for e in eps {
        let rows = e["rows"].as_u64().expect("rows") as usize;
        let cols = e["columns"].as_array().expect("columns").len();
        let b64 = e["data"].as_str().expect("data");
        assert_eq!(
            b64.len(),
            (rows * cols * 4).div_ceil(3) * 4,
            "f32 per value"
        );
    }
    assert!(data["scenes"]["unloading_fence"]["items"].is_array());
    // A selection.
    let o = run(&[
        "replay",
        &out.to_string_lossy(),
        "--planners",
        "rrt-mpc",
        "--episodes",
        "1",
    ]);
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stdout).contains("1 episodes of 1 planners"));
    assert!(out.join("replay.html").is_file(), "the default page");
    // Errors: no traces, nothing selected.
    let empty = tmp("replay-empty");
    std::fs::create_dir_all(&empty).expect("dir");
    let o = run(&["replay", &empty.to_string_lossy()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("run bench-planners with --traces"));
    let o = run(&["replay", &out.to_string_lossy(), "--planners", "nope"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("none of its 4 traced episodes"));
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&empty);
}

#[test]
fn bad_trace_requests_are_refused() {
    let out = tmp("bad");
    let o = traced(&out, "0", "2");
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("at least 1"));
    let o = traced(&out, "most", "2");
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("`all`, `failures` or a number"));
    assert!(!out.exists(), "nothing written");
}

#[test]
fn the_shards_of_a_traced_run_merge_into_the_whole_runs_traces() {
    let whole = tmp("whole");
    assert!(traced(&whole, "2", "3").status.success());
    let mut dirs = Vec::new();
    for i in 0..2 {
        let d = tmp(&format!("shard{i}"));
        let o = d.to_string_lossy().to_string();
        let shard = format!("{i}/2");
        let r = run(&[
            "--scenario",
            "unloading_fence",
            "--planners",
            "direct-track,rrt-mpc",
            "--episodes",
            "3",
            "--traces",
            "2",
            "--no-plots",
            "--no-timings",
            "--quiet",
            "--shard",
            &shard,
            "--out",
            &o,
        ]);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        assert!(d.join("traces/index.csv").is_file());
        dirs.push(o);
    }
    let merged = tmp("merged");
    let m = merged.to_string_lossy().to_string();
    let r = run(&["merge", &dirs[0], &dirs[1], "--out", &m]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let (a, b) = (trace_files(&whole), trace_files(&merged));
    assert_eq!(
        a.iter().map(|x| &x.0).collect::<Vec<_>>(),
        b.iter().map(|x| &x.0).collect::<Vec<_>>()
    );
    assert!(
        a == b,
        "the merged traces are the whole run's, byte for byte"
    );
    assert_eq!(
        std::fs::read(whole.join("episodes.csv")).expect("whole"),
        std::fs::read(merged.join("episodes.csv")).expect("merged")
    );
    for d in dirs.iter().map(PathBuf::from).chain([whole, merged]) {
        let _ = std::fs::remove_dir_all(d);
    }
}
