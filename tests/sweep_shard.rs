//! End-to-end tests of `bench-planners --sweep`, `--set`, `--shard` and `merge`: a sweep's
//! table and figures, bad sweeps refused before any work, and a run split into three
//! shards and merged giving the whole run's files byte for byte.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Output;

mod common;
use common::{run, tmp};

fn ok(o: &Output) {
    assert!(
        o.status.success(),
        "exit {:?}\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stderr)
    );
}

fn refused(args: &[&str], out: &Path, says: &str) {
    let o = run(args);
    assert_eq!(o.status.code(), Some(2), "{args:?}");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains(says), "{args:?}: {err}");
    assert!(!out.exists(), "{args:?} wrote {}", out.display());
}

/// Every file under `dir` (relative path -> bytes).
fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    for e in std::fs::read_dir(dir).expect("dir").flatten() {
        let p = e.path();
        if p.is_file() {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            out.insert(name, std::fs::read(&p).unwrap());
        }
    }
    out
}

fn csv_rows(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut r = csv::Reader::from_path(path).expect("csv");
    let header = r.headers().unwrap().iter().map(String::from).collect();
    let rows = r
        .records()
        .map(|x| x.unwrap().iter().map(String::from).collect())
        .collect();
    (header, rows)
}

#[test]
fn a_grid_sweep_writes_a_row_per_cell_and_planner_and_its_figures() {
    let out = tmp("grid");
    let o = run(&[
        "--scenario",
        "unloading_fence",
        "--sweep",
        "rope.length_m=3:3.5:0.5",
        "--sweep",
        "payload.mass_kg=150,250",
        "--planners",
        "direct-track,rrt-mpc",
        "--episodes",
        "2",
        "--no-timings",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    ok(&o);
    let (header, rows) = csv_rows(&out.join("sweep.csv"));
    assert_eq!(
        header[..5],
        [
            "scenario",
            "rope.length_m",
            "payload.mass_kg",
            "planner",
            "episodes"
        ]
    );
    assert!(header.iter().any(|h| h == "placement_ci_low"));
    assert!(header.iter().any(|h| h == "time_ratio_median"));
    // 2 x 2 cells x 2 planners, the first field varying slowest.
    let cells: Vec<(String, String, String)> = rows
        .iter()
        .map(|r| (r[1].clone(), r[2].clone(), r[3].clone()))
        .collect();
    let want: Vec<(String, String, String)> = [
        ("3.0", "150"),
        ("3.0", "250"),
        ("3.5", "150"),
        ("3.5", "250"),
    ]
    .iter()
    .flat_map(|(l, m)| {
        ["direct-track", "rrt-mpc"].map(|p| (l.to_string(), m.to_string(), p.to_string()))
    })
    .collect();
    assert_eq!(cells, want);
    assert!(
        rows.iter()
            .all(|r| r[0] == "unloading_fence" && r[4] == "2")
    );
    // The episodes of each cell are under the cell's name; the targets are the same in
    // every cell (the target region is not swept).
    let (eh, erows) = csv_rows(&out.join("episodes.csv"));
    let col = |n: &str| eh.iter().position(|h| h == n).unwrap();
    let targets = |cell: &str| -> Vec<String> {
        erows
            .iter()
            .filter(|r| r[col("scenario")] == cell && r[col("planner")] == "rrt-mpc")
            .map(|r| format!("{} {}", r[col("target_x_m")], r[col("target_y_m")]))
            .collect()
    };
    let first = targets("unloading_fence[rope.length_m=3.0 payload.mass_kg=150]");
    assert_eq!(first.len(), 2);
    assert_eq!(
        first,
        targets("unloading_fence[rope.length_m=3.5 payload.mass_kg=250]")
    );
    for f in [
        "sweep_rope_length_m_success.png",
        "sweep_rope_length_m_time.svg",
        "sweep_payload_mass_kg_swing.png",
        "summary.csv",
        "meta.json",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("meta.json")).unwrap()).unwrap();
    assert_eq!(
        meta["request"]["sweep"],
        serde_json::json!(["rope.length_m=3:3.5:0.5", "payload.mass_kg=150,250"])
    );
    assert_eq!(
        meta["scenarios"][0]["overrides"],
        serde_json::json!(["rope.length_m=3.0", "payload.mass_kg=150"])
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn bad_sweeps_and_settings_are_refused_before_any_work() {
    let out = tmp("bad");
    let o = out.to_str().unwrap();
    let base = [
        "--scenario",
        "unloading_fence",
        "--planners",
        "rrt-mpc",
        "--out",
        o,
    ];
    let with = |extra: &[&'static str]| -> Vec<&str> {
        base.iter().copied().chain(extra.iter().copied()).collect()
    };
    refused(&with(&["--sweep", "rope.lenght_m=3,4"]), &out, "lenght_m");
    refused(&with(&["--sweep", "nope.x=1,2"]), &out, "no `nope`");
    refused(
        &with(&["--sweep", "obstacles.wall.size.2=1,2"]),
        &out,
        "no `wall`",
    );
    refused(
        &with(&["--sweep", "rope.length_m=3,-1"]),
        &out,
        "rope.length_m",
    );
    refused(
        &with(&["--sweep", "rope.length_m=4:3:0.5"]),
        &out,
        "START <= STOP",
    );
    refused(
        &with(&[
            "--sweep",
            "rope.length_m=3:4:0.01",
            "--sweep",
            "payload.mass_kg=1:100:1",
        ]),
        &out,
        "more than 10000",
    );
    refused(
        &with(&["--set", "payload.mass_kg=-5"]),
        &out,
        "payload.mass_kg",
    );
    refused(&with(&["--shard", "3/3"]), &out, "0 <= I < N");
}

#[test]
fn three_shards_merged_give_the_whole_runs_files() {
    let whole = tmp("whole");
    let args = |out: &Path, shard: Option<&str>| -> Vec<String> {
        let mut v: Vec<String> = [
            "--scenario",
            "unloading_fence",
            "--planners",
            "direct-track,rrt-mpc,direct-mpc",
            "--episodes",
            "3",
            "--no-timings",
            "--quiet",
            "--threads",
            "2",
            "--out",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        v.push(out.display().to_string());
        if let Some(s) = shard {
            v.extend(["--shard".to_string(), s.to_string()]);
        }
        v
    };
    let call = |v: Vec<String>| {
        let refs: Vec<&str> = v.iter().map(String::as_str).collect();
        run(&refs)
    };
    ok(&call(args(&whole, None)));
    let shards: Vec<PathBuf> = (0..3).map(|i| tmp(&format!("shard{i}"))).collect();
    for (i, d) in shards.iter().enumerate() {
        ok(&call(args(d, Some(&format!("{i}/3")))));
        assert!(d.join("records.bin").is_file());
    }
    // The shards are disjoint and cover the run: 9 episodes.
    let rows: usize = shards
        .iter()
        .map(|d| csv_rows(&d.join("episodes.csv")).1.len())
        .sum();
    assert_eq!(rows, 9);
    let merged = tmp("merged");
    let mut m = vec!["merge".to_string()];
    // In any order.
    m.extend([2, 0, 1].map(|i| shards[i].display().to_string()));
    m.extend(["--out".to_string(), merged.display().to_string()]);
    ok(&call(m));
    let (a, b) = (files(&whole), files(&merged));
    let names = |f: &BTreeMap<String, Vec<u8>>| f.keys().cloned().collect::<Vec<_>>();
    assert_eq!(names(&a), names(&b));
    assert!(a.contains_key("paths_unloading_fence_top.png"));
    for (name, bytes) in &a {
        if name == "meta.json" {
            continue;
        }
        assert!(
            bytes == &b[name],
            "{name} differs between the whole run and the merge"
        );
    }
    // meta.json: the same request and configurations, and the shards it came from.
    let meta = |f: &BTreeMap<String, Vec<u8>>| -> serde_json::Value {
        serde_json::from_slice(&f["meta.json"]).unwrap()
    };
    let (ma, mb) = (meta(&a), meta(&b));
    for key in [
        "request",
        "planners",
        "scenarios",
        "git_revision",
        "versions",
    ] {
        assert_eq!(ma[key], mb[key], "meta.json `{key}`");
    }
    assert_eq!(mb["merged_from"].as_array().map(Vec::len), Some(3));

    // A missing shard, one given twice, and a shard of another request are refused.
    let merge_args = |dirs: &[&PathBuf], out: &Path| -> Vec<String> {
        let mut v = vec!["merge".to_string()];
        v.extend(dirs.iter().map(|d| d.display().to_string()));
        v.extend(["--out".to_string(), out.display().to_string()]);
        v
    };
    let bad = tmp("bad-merge");
    let refuse = |v: Vec<String>, says: &str| {
        let o = call(v);
        assert_eq!(o.status.code(), Some(2));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(says), "{err}");
        assert!(!bad.exists());
    };
    refuse(
        merge_args(&[&shards[0], &shards[1]], &bad),
        "shard 2/3 is missing",
    );
    refuse(
        merge_args(&[&shards[0], &shards[1], &shards[1]], &bad),
        "given twice",
    );
    let other = tmp("other");
    let mut v = args(&other, Some("2/3"));
    let i = v.iter().position(|a| a == "3").unwrap();
    v[i] = "4".into();
    ok(&call(v));
    refuse(
        merge_args(&[&shards[0], &shards[1], &other], &bad),
        "differs",
    );
    refuse(merge_args(&[&whole], &bad), "not a shard");
    for d in shards.iter().chain([&whole, &merged, &other]) {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn a_scene_family_runs_every_planner_on_its_drawn_scenes() {
    let out = tmp("family");
    let family =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/families/unloading_clutter.toml");
    let spec = format!("family:{}", family.display());
    let o = run(&[
        "--scenario",
        &spec,
        "--scenes",
        "3",
        "--episodes",
        "2",
        "--planners",
        "direct-track,rrt-mpc",
        "--no-timings",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    ok(&o);
    let (header, rows) = csv_rows(&out.join("family_summary.csv"));
    assert_eq!(header[..4], ["family", "planner", "scenes", "episodes"]);
    assert_eq!(rows.len(), 2);
    for r in &rows {
        assert_eq!(
            (r[0].as_str(), r[2].as_str(), r[3].as_str()),
            ("unloading_clutter", "3", "6")
        );
    }
    // Per scene in summary.csv: 3 scenes x 2 planners.
    let (_, per_scene) = csv_rows(&out.join("summary.csv"));
    let scenes: std::collections::BTreeSet<&str> =
        per_scene.iter().map(|r| r[0].as_str()).collect();
    assert_eq!(
        scenes.into_iter().collect::<Vec<_>>(),
        [
            "unloading_clutter#0",
            "unloading_clutter#1",
            "unloading_clutter#2"
        ]
    );
    assert!(out.join("paths_unloading_clutter_0_top.png").is_file());
    // --scenes without a family, and a family with a sweep, are refused.
    let bad = tmp("family-bad");
    let b = bad.to_str().unwrap();
    refused(
        &["--scenario", "unloading_fence", "--scenes", "3", "--out", b],
        &bad,
        "--scenes",
    );
    refused(
        &[
            "--scenario",
            &spec,
            "--sweep",
            "rope.length_m=3,3.5",
            "--out",
            b,
        ],
        &bad,
        "family",
    );
    refused(
        &["--scenario", "family:/nowhere.toml", "--out", b],
        &bad,
        "nowhere",
    );
    let _ = std::fs::remove_dir_all(&out);
}
