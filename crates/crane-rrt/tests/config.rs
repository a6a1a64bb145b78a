//! `[planners.rrt]` in a scenario: defaults, overrides, unknown fields and bad values
//! rejected with the field named.

use crane_core::Scenario;
use crane_rrt::{ConfigError, RrtConfig, RrtStar};

fn with_table(text: &str) -> Scenario {
    let mut s = Scenario::by_name("loading_fence").expect("scenario");
    let table: toml::Table = toml::from_str(text).expect("toml");
    s.planners.insert("rrt".into(), toml::Value::Table(table));
    s
}

#[test]
fn no_table_gives_the_defaults() {
    let s = Scenario::by_name("loading_fence").expect("scenario");
    assert_eq!(
        RrtConfig::from_scenario(&s).expect("config"),
        RrtConfig::default()
    );
    let margin = RrtConfig::default().swing_margin_for(&s).expect("margin");
    let expected = 3.0 * 20f64.to_radians().sin();
    assert!((margin - expected).abs() < 1e-12, "{margin}");
    let resolved = RrtConfig::default().resolved(&s).expect("resolved");
    assert_eq!(resolved.swing_margin_m, Some(margin));
}

#[test]
fn a_table_overrides_fields() {
    let s =
        with_table("range_m = 2.5\ngoal_bias = 0.1\nswing_margin_m = 0.4\nseed = 9\nbelow_m = 0.5");
    let cfg = RrtConfig::from_scenario(&s).expect("config");
    assert_eq!(cfg.below_m, 0.5);
    assert_eq!(cfg.range_m, 2.5);
    assert_eq!(cfg.goal_bias, 0.1);
    assert_eq!(cfg.swing_margin_m, Some(0.4));
    assert_eq!(cfg.seed, 9);
    assert_eq!(cfg.lift_m, RrtConfig::default().lift_m);
    assert!(RrtStar::from_scenario(&s).is_ok());
}

#[test]
fn an_unknown_field_is_named() {
    let s = with_table("rnage_m = 2.5");
    match RrtConfig::from_scenario(&s) {
        Err(ConfigError::Parse(msg)) => assert!(msg.contains("rnage_m"), "{msg}"),
        other => panic!("expected a parse error, got {other:?}"),
    }
}

#[test]
fn a_wrong_type_is_named() {
    let s = with_table("range_m = \"far\"");
    let err = RrtConfig::from_scenario(&s).expect_err("error");
    assert!(err.to_string().contains("range_m"), "{err}");
}

#[test]
fn bad_values_are_named() {
    let cases = [
        ("range_m = 0.0", "range_m"),
        ("goal_bias = 1.0", "goal_bias"),
        ("swing_margin_m = -0.5", "swing_margin_m"),
        ("swing_margin_m = 3.0", "swing_margin_m"),
        ("lift_m = -1.0", "lift_m"),
        ("lift_m = 0.3", "lift_m"),
        ("safety_m = 0.2\nlift_m = 0.45", "lift_m"),
        ("below_m = -0.1", "below_m"),
        ("below_m = inf", "below_m"),
        ("reach_tolerance_m = 0.0", "reach_tolerance_m"),
        ("clearance_step_m = nan", "clearance_step_m"),
    ];
    for (text, field) in cases {
        let s = with_table(text);
        match RrtConfig::from_scenario(&s) {
            Err(ConfigError::Invalid { field: f, .. }) => assert_eq!(f, field, "{text}"),
            other => panic!("{text}: expected an invalid {field}, got {other:?}"),
        }
    }
}

#[test]
fn the_defaults_keep_a_vertical_margin_and_derive_the_lift() {
    let cfg = RrtConfig::default();
    assert_eq!(cfg.below_m, 0.3);
    assert_eq!(cfg.lift_m, None);
    let s = with_table("lift_m = 0.35");
    assert_eq!(
        RrtConfig::from_scenario(&s).expect("config").lift_m,
        Some(0.35)
    );
    let s = with_table("below_m = 0.0\nlift_m = 0.1");
    assert!(
        RrtConfig::from_scenario(&s).is_ok(),
        "no margin, the old lift"
    );
}

#[test]
fn a_standalone_table_parses_too() {
    let cfg = RrtConfig::from_toml_str("informed = false\nshortcut_attempts = 10").expect("config");
    assert!(!cfg.informed);
    assert_eq!(cfg.shortcut_attempts, 10);
    assert!(RrtConfig::from_toml_str("informed = 1").is_err());
}
