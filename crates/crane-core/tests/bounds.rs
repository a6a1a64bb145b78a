//! Every duration, count and size of a scenario or family file has an upper bound, and
//! NaN and infinities are refused: an error names the dotted field.

use std::path::PathBuf;

use crane_core::disturbance::MAX_DELAY_STEPS;
use crane_core::family::MAX_DRAWN_OBSTACLES;
use crane_core::scenario::{
    MAX_COUNT, MAX_DURATION_S, MAX_LENGTH_M, MAX_LIDAR_RAYS, MAX_PHYSICS_SUBSTEPS, MAX_ROPE_LINKS,
};
use crane_core::{Family, FamilyError, FieldSet, Scenario, ScenarioError};

/// A shipped scenario with `sets` applied.
fn with(name: &str, sets: &[&str]) -> Result<Scenario, ScenarioError> {
    let sets: Vec<FieldSet> = sets
        .iter()
        .map(|s| FieldSet::parse(s).expect("FIELD=VALUE"))
        .collect();
    Scenario::resolve_with(name, &sets)
}

/// The field and problem of an `Invalid` error, or a panic naming what came instead.
fn invalid(r: Result<Scenario, ScenarioError>, what: &str) -> (String, String) {
    match r {
        Err(ScenarioError::Invalid { field, problem, .. }) => (field, problem),
        Err(other) => panic!("{what}: not a field's value error: {other}"),
        Ok(_) => panic!("{what}: accepted"),
    }
}

#[test]
fn a_settle_time_of_1e308_is_refused_naming_the_field() {
    let (field, problem) = invalid(
        with("loading_free", &["success.settle_s=1e308"]),
        "settle 1e308",
    );
    assert_eq!(field, "success.settle_s");
    assert!(
        problem.contains(&format!("must be at most {MAX_DURATION_S} s")),
        "{problem}"
    );
    // Shown with its exponent, not as 309 digits.
    assert!(problem.contains("1e308"), "{problem}");
    // The message a user sees names the file and the field.
    let msg = with("loading_free", &["success.settle_s=1e308"])
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("loading_free.toml") && msg.contains("field `success.settle_s`"),
        "{msg}"
    );
    // The bound itself is allowed, NaN and infinities are not.
    let s = with(
        "loading_free",
        &[&format!("success.settle_s={MAX_DURATION_S}")],
    )
    .expect("an hour of settling");
    assert_eq!(s.success.settle_s, MAX_DURATION_S);
    for v in ["nan", "inf", "-inf", "3600.5"] {
        let (field, _) = invalid(with("loading_free", &[&format!("success.settle_s={v}")]), v);
        assert_eq!(field, "success.settle_s", "{v}");
    }
}

/// The same refusal from a file written to disk (no override), as `--scenario x.toml`
/// reads it.
#[test]
fn a_file_with_a_huge_settle_time_is_refused() {
    let shipped = Scenario::shipped_dir().join("unloading_free.toml");
    let text = std::fs::read_to_string(&shipped).expect("shipped");
    assert!(text.contains("settle_s = 5.0\n"));
    // In a temporary directory, its asset paths made absolute (not beside the shipped
    // files, which other tests count).
    let assets = Scenario::shipped_dir().join("assets");
    let edited = text
        .replace("settle_s = 5.0\n", "settle_s = 1e308\n")
        .replace("\"assets/", &format!("\"{}/", assets.display()));
    let file = temp_file(&edited, "settle");
    let r = Scenario::load(&file);
    let (field, problem) = invalid(r, "file");
    assert_eq!(field, "success.settle_s");
    assert!(problem.contains("at most"), "{problem}");
}

#[test]
fn counts_durations_and_sizes_beyond_their_bounds_are_refused() {
    let too_many = MAX_COUNT + 1;
    let cases: Vec<(String, &str)> = vec![
        (format!("episodes={too_many}"), "episodes"),
        ("episodes=0".into(), "episodes"),
        (format!("limits.max_steps={too_many}"), "limits.max_steps"),
        // 40,000 steps of 0.1 s: an episode of 4000 s, over the hour.
        ("limits.max_steps=40000".into(), "limits.max_steps"),
        (
            format!("limits.physics_substeps={}", MAX_PHYSICS_SUBSTEPS + 1),
            "limits.physics_substeps",
        ),
        (
            "limits.control_period_s=1e308".into(),
            "limits.control_period_s",
        ),
        (
            "limits.control_period_s=nan".into(),
            "limits.control_period_s",
        ),
        (format!("rope.links={}", MAX_ROPE_LINKS + 1), "rope.links"),
        ("rope.links=0".into(), "rope.links"),
        // 3000 m: a rope in millimetres.
        ("rope.length_m=3000".into(), "rope.length_m"),
        ("rope.length_m=inf".into(), "rope.length_m"),
        (
            format!("lidar.range_m={}", MAX_LENGTH_M * 2.0),
            "lidar.range_m",
        ),
        // On the shipped 3 rings plus the down ray, 4000 azimuths make 12,001 rays.
        ("lidar.azimuths=4000".into(), "lidar.azimuths"),
        (
            "lidar.elevations_deg=[0.0, nan]".into(),
            "lidar.elevations_deg",
        ),
        (
            "lidar.elevations_deg=[120.0]".into(),
            "lidar.elevations_deg",
        ),
        ("hook.sling_m=inf".into(), "hook.sling_m"),
        ("target.half_extents.0=1e9".into(), "target.half_extents"),
        ("target.center.0=nan".into(), "target.center"),
        ("payload.yaw_deg=inf".into(), "payload.yaw_deg"),
        ("wind.gust_tau_s=1e308".into(), "wind.gust_tau_s"),
        (
            format!("actuators.delay_steps={}", MAX_DELAY_STEPS + 1),
            "actuators.delay_steps",
        ),
    ];
    for (set, field) in &cases {
        let (got, problem) = invalid(with("loading_free", &[set]), set);
        assert_eq!(&got, field, "{set}: {problem}");
    }
    // Below the bounds all is well.
    let s = with(
        "loading_free",
        &[
            &format!("episodes={MAX_COUNT}"),
            // 36,000 steps of 0.1 s: the hour exactly (36000 * 0.1 == 3600.0 in f64).
            "limits.max_steps=36000",
            &format!("rope.links={MAX_ROPE_LINKS}"),
            // 3000 azimuths on 3 rings plus the down ray: 9001 rays.
            "lidar.azimuths=3000",
            "wind.gust_tau_s=3600",
        ],
    )
    .expect("within the bounds");
    assert_eq!(s.episodes, MAX_COUNT);
    assert!(s.lidar.directions().len() as u64 <= MAX_LIDAR_RAYS);
}

/// `text` written to `<tag>.toml` in this process's temporary directory.
fn temp_file(text: &str, tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("crane-bounds-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{tag}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

const FAMILY: &str = r#"
name = "t"
description = "test"
base = "unloading_free"
targets = 2
seed = 1
[obstacles]
count = [1, 2]
kinds = ["box", "fence"]
along = [0.4, 0.6]
across_m = [-1.0, 1.0]
[obstacles.box]
size_min = [0.5, 0.5, 0.5]
size_max = [1.0, 1.0, 1.0]
[obstacles.fence]
length_m = [1.0, 2.0]
height_m = [1.0, 2.0]
"#;

fn family_field(text: &str, tag: &str) -> (String, String) {
    match Family::load(&temp_file(text, tag)) {
        Err(FamilyError::Invalid { field, problem, .. }) => (field, problem),
        Err(other) => panic!("{tag}: not a field's value error: {other}"),
        Ok(_) => panic!("{tag}: accepted"),
    }
}

#[test]
fn family_sizes_beyond_their_bounds_are_refused() {
    Family::load(&temp_file(FAMILY, "ok")).expect("the base family loads");
    let too_crowded = format!("count = [1, {}]", MAX_DRAWN_OBSTACLES + 1);
    let cases = [
        ("targets = 2", "targets = 2000000", "targets"),
        ("targets = 2", "targets = 2\nscenes = 2000000", "scenes"),
        ("count = [1, 2]", too_crowded.as_str(), "obstacles.count"),
        (
            "across_m = [-1.0, 1.0]",
            "across_m = [-1.0, inf]",
            "obstacles.across_m",
        ),
        (
            "across_m = [-1.0, 1.0]",
            "across_m = [-1.0, 1.0]\nclearance_m = 1e308",
            "obstacles.clearance_m",
        ),
        (
            "size_max = [1.0, 1.0, 1.0]",
            "size_max = [1.0, 5000.0, 1.0]",
            "obstacles.box.size_min/size_max",
        ),
        (
            "length_m = [1.0, 2.0]",
            "length_m = [1.0, 2000.0]",
            "obstacles.fence.length_m",
        ),
        (
            "height_m = [1.0, 2.0]",
            "height_m = [1.0, 2.0]\nthickness_m = inf",
            "obstacles.fence.thickness_m",
        ),
    ];
    for (i, (from, to, field)) in cases.iter().enumerate() {
        assert!(FAMILY.contains(from), "{from}");
        let (got, problem) = family_field(&FAMILY.replacen(from, to, 1), &format!("case{i}"));
        assert_eq!(&got, field, "{to}: {problem}");
    }
}
