//! Scenario fields changed before validation: what sweeps and recipes set.

use crane_core::{FieldSet, LidarSees, Scenario, ScenarioError};

fn load(sets: &[&str]) -> Result<Scenario, ScenarioError> {
    let sets: Vec<FieldSet> = sets
        .iter()
        .map(|s| FieldSet::parse(s).expect("FIELD=VALUE"))
        .collect();
    Scenario::resolve_with("unloading_fence", &sets)
}

fn fence_height(s: &Scenario) -> f32 {
    let fence = s
        .scene
        .items
        .iter()
        .find(|i| i.name == "fence")
        .expect("fence");
    let aabb = fence.shape.compute_aabb(&fence.pose);
    aabb.maxs.z - aabb.mins.z
}

#[test]
fn set_fields_change_the_validated_scenario_and_are_recorded() {
    let base = load(&[]).expect("shipped");
    assert!(base.overrides.is_empty());
    let s = load(&[
        "rope.length_m=3.5",
        "payload.mass_kg=250",
        "target.center.1=6.0",
        "obstacles.fence.size.2=3",
        "lidar.sees=everything",
    ])
    .expect("valid changes");
    assert_eq!(s.rope.length_m, 3.5);
    assert_eq!(s.payload.mass_kg, 250.0);
    assert_eq!(s.target.center.y, 6.0);
    assert_eq!(s.target.center.x, base.target.center.x);
    assert!((fence_height(&s) - 3.0).abs() < 1e-5);
    assert!((fence_height(&base) - 2.0).abs() < 1e-5);
    assert_eq!(s.lidar.sees, LidarSees::Everything);
    assert_eq!(base.lidar.sees, LidarSees::Obstacles);
    let shown: Vec<String> = s.overrides.iter().map(ToString::to_string).collect();
    assert_eq!(
        shown,
        [
            "rope.length_m=3.5",
            "payload.mass_kg=250",
            "target.center.1=6.0",
            "obstacles.fence.size.2=3",
            "lidar.sees=everything"
        ]
    );
    // By index as well as by name.
    let by_index = load(&["obstacles.0.size.2=3"]).expect("index");
    assert!((fence_height(&by_index) - 3.0).abs() < 1e-5);
}

#[test]
fn a_field_that_does_not_exist_or_a_bad_value_is_refused_naming_the_field() {
    let msg = |sets: &[&str]| load(sets).expect_err("refused").to_string();
    let m = msg(&["nope.x=1"]);
    assert!(m.contains("`nope.x`") && m.contains("no `nope`"), "{m}");
    let m = msg(&["obstacles.wall.size.2=1"]);
    assert!(m.contains("`obstacles` has no `wall`"), "{m}");
    let m = msg(&["target.center.7=1"]);
    assert!(m.contains("`target.center` has no `7`"), "{m}");
    let m = msg(&["rope.length_m.x=1"]);
    assert!(m.contains("`rope.length_m` has no `x`"), "{m}");
    // A key the format does not know, in a table that exists.
    let m = msg(&["rope.lenght_m=2"]);
    assert!(m.contains("lenght_m"), "{m}");
    // Values the validator refuses, with its message.
    let m = msg(&["rope.length_m=-1"]);
    assert!(m.contains("rope.length_m") && m.contains("positive"), "{m}");
    let m = msg(&["lidar.sees=walls"]);
    assert!(m.contains("walls"), "{m}");
    assert!(FieldSet::parse("rope.length_m").is_err());
    assert!(FieldSet::parse("rope..length_m=1").is_err());
}

#[test]
fn a_partial_table_is_its_leaves() {
    let t: toml::Table = "[lidar]\nsees = \"everything\"\n[rope]\nlength_m = 2.5\n"
        .parse()
        .expect("toml");
    let sets = FieldSet::from_table(&t);
    let shown: Vec<String> = sets.iter().map(ToString::to_string).collect();
    assert_eq!(shown, ["lidar.sees=everything", "rope.length_m=2.5"]);
}

/// A section the file leaves out (a disturbance, a planner's table) can be set field by
/// field; a key no section has, or a planner table no planner reads, is refused.
#[test]
fn sections_a_file_leaves_out_can_be_set_and_typos_are_refused() {
    let base = load(&[]).expect("shipped");
    assert!(!base.disturbances.is_on());
    assert!(base.planners.is_empty());
    let s = load(&[
        "wind.mean_m_s.1=8",
        "noise.swing_rad=0.01",
        "actuators.delay_steps=1",
        "planners.mpc.estimator_accel_std=0.5",
    ])
    .expect("valid changes");
    assert_eq!(s.disturbances.wind.mean_m_s, [0.0, 8.0]);
    assert_eq!(
        s.disturbances.wind.gust_tau_s,
        base.disturbances.wind.gust_tau_s
    );
    assert_eq!(s.disturbances.noise.swing_rad, 0.01);
    assert_eq!(s.disturbances.actuators.delay_steps, 1);
    let mpc = s
        .planners
        .get("mpc")
        .and_then(|t| t.as_table())
        .expect("mpc");
    assert_eq!(
        mpc.get("estimator_accel_std").and_then(|v| v.as_float()),
        Some(0.5)
    );
    for (set, names) in [
        ("noise.swing_deg=1", "swing_deg"),
        ("planners.mcp.w_position=1", "mcp"),
        ("gust.mean_m_s=1", "gust"),
    ] {
        let err = load(&[set]).expect_err(set).to_string();
        assert!(err.contains(names), "{set}: {err}");
    }
}

/// Each way a field change can fail is its own variant, and shows the message the CLI
/// has always printed.
#[test]
fn a_change_that_cannot_be_applied_is_a_typed_error_with_the_old_message() {
    use crane_core::OverrideError;

    let e = FieldSet::parse("rope.length_m").expect_err("no `=`");
    assert_eq!(
        e,
        OverrideError::Malformed {
            spec: "rope.length_m".into()
        }
    );
    assert_eq!(e.to_string(), "`rope.length_m`: expected FIELD=VALUE");
    for path in ["rope..length_m", ".rope", "rope.", ""] {
        let e = FieldSet::parse(&format!("{path}=1")).expect_err(path);
        assert_eq!(e, OverrideError::BadPath { path: path.into() });
        assert_eq!(
            e.to_string(),
            format!("`{path}`: a field path is keys joined by dots")
        );
    }
    // A field set made without parsing is checked when applied.
    let mut t = toml::Table::new();
    let e = FieldSet::new("a..b", toml::Value::Integer(1))
        .apply(&mut t)
        .expect_err("empty key");
    assert!(matches!(e, OverrideError::BadPath { .. }), "{e}");

    for (set, want, shown) in [
        (
            "nope.x=1",
            OverrideError::NoSection { key: "nope".into() },
            "the scenario has no `nope`",
        ),
        (
            "obstacles.wall.size.2=1",
            OverrideError::NoField {
                parent: "obstacles".into(),
                key: "wall".into(),
            },
            "`obstacles` has no `wall`",
        ),
        (
            "target.center.7=1",
            OverrideError::NoField {
                parent: "target.center".into(),
                key: "7".into(),
            },
            "`target.center` has no `7`",
        ),
        (
            "rope.length_m.x=1",
            OverrideError::NotATable {
                parent: "rope.length_m".into(),
                key: "x".into(),
            },
            "`rope.length_m` has no `x`",
        ),
    ] {
        let err = load(&[set]).expect_err(set);
        let msg = err.to_string();
        let ScenarioError::Override { field, source, .. } = err else {
            panic!("{set}: not an override error: {msg}")
        };
        assert_eq!(field, set.split('=').next().unwrap(), "{set}");
        assert_eq!(source, want, "{set}");
        assert_eq!(source.to_string(), shown, "{set}");
        // The whole message: file, field, problem, as before the errors were typed.
        assert!(
            msg.ends_with(&format!(": field `{field}`: {shown}")) && msg.contains(".toml"),
            "{set}: {msg}"
        );
    }
    // A value the validator refuses is the validator's error, not an override's.
    let err = load(&["rope.length_m=-1"]).expect_err("negative");
    assert!(
        matches!(&err, ScenarioError::Invalid { field, .. } if field == "rope.length_m"),
        "{err}"
    );
}

/// `FieldSet::parse` stays usable where a `String` error was: as a clap value parser
/// (`--set`), whose error must convert into a boxed `Error + Send + Sync`, and with
/// `map_err(|e| e.to_string())`.
#[test]
fn the_parse_error_converts_as_clap_and_callers_need() {
    fn boxed<E: Into<Box<dyn std::error::Error + Send + Sync + 'static>>>(e: E) -> String {
        e.into().to_string()
    }
    let e = FieldSet::parse("x").unwrap_err();
    assert_eq!(boxed(e.clone()), e.to_string());
    let as_string: Result<FieldSet, String> = FieldSet::parse("x").map_err(|e| e.to_string());
    assert_eq!(as_string.unwrap_err(), "`x`: expected FIELD=VALUE");
}
