//! The configurations read from a scenario's `[planners.*]` tables: defaults when
//! absent, values when given, unknown fields and bad values rejected with the field
//! named.

use crane_core::Scenario;
use crane_mpc::{ConfigError, MpcConfig, ReferenceConfig, TrackConfig, direct_mpc, tracker};

/// `loading_free` with `extra` appended to its TOML.
fn scenario_with(extra: &str) -> Result<Scenario, String> {
    let path = Scenario::shipped_dir().join("loading_free.toml");
    let text = std::fs::read_to_string(&path).map_err(|e| e.to_string())?;
    Scenario::from_toml(&format!("{text}\n{extra}\n"), &path).map_err(|e| e.to_string())
}

#[test]
fn absent_tables_give_the_defaults() {
    let s = scenario_with("").expect("scenario");
    assert_eq!(MpcConfig::from_scenario(&s), Ok(MpcConfig::default()));
    assert_eq!(TrackConfig::from_scenario(&s), Ok(TrackConfig::default()));
    assert!(direct_mpc(MpcConfig::default()).is_ok());
    assert!(tracker(TrackConfig::default()).is_ok());
}

#[test]
fn given_fields_are_read_and_the_rest_default() {
    let s = scenario_with(
        "[planners.mpc]\nhorizon = 24\nknots = 6\nw_swing = 500.0\ntheta_max_deg = 12.0\n\
         [planners.track]\ngain = 0.8\n\
         [planners.reference]\nclearance_m = 0.7\nmax_speed_m_s = 0.6\n",
    )
    .expect("scenario");
    let m = MpcConfig::from_scenario(&s).expect("mpc");
    assert_eq!(m.horizon, 24);
    assert_eq!(m.knots, 6);
    assert_eq!(m.w_swing, 500.0);
    assert_eq!(m.theta_max_deg, Some(12.0));
    assert_eq!(m.w_position, MpcConfig::default().w_position);
    // Both controllers get the shared reference table.
    let t = TrackConfig::from_scenario(&s).expect("track");
    assert_eq!(t.gain, 0.8);
    for r in [&m.reference, &t.reference] {
        assert_eq!(r.clearance_m, 0.7);
        assert_eq!(r.max_speed_m_s, 0.6);
        assert_eq!(r.sample_m, ReferenceConfig::default().sample_m);
    }
}

#[test]
fn unknown_fields_are_rejected_by_name() {
    let s = scenario_with("[planners.mpc]\nhorizn = 24\n").expect("scenario");
    match MpcConfig::from_scenario(&s) {
        Err(ConfigError::Parse { table, message }) => {
            assert_eq!(table, "planners.mpc");
            assert!(message.contains("horizn"), "{message}");
        }
        other => panic!("expected a parse error, got {other:?}"),
    }
    let s = scenario_with("[planners.reference]\nclearance = 1.0\n").expect("scenario");
    let e = TrackConfig::from_scenario(&s).expect_err("unknown field");
    assert!(e.to_string().contains("clearance"), "{e}");
    let s = scenario_with("[planners.mpc]\nhorizon = \"long\"\n").expect("scenario");
    let e = MpcConfig::from_scenario(&s).expect_err("wrong type");
    assert!(e.to_string().contains("planners.mpc"), "{e}");
}

#[test]
fn bad_values_are_rejected_with_the_field_named() {
    for (table, field) in [
        ("mpc", "horizon = 1"),
        ("mpc", "knots = 0"),
        ("mpc", "w_swing = -1.0"),
        ("mpc", "speed_fraction = 1.5"),
        ("mpc", "theta_max_deg = 95.0"),
        ("mpc", "tolerance = 0.0"),
        ("track", "gain = 0.0"),
        ("reference", "max_accel_m_s2 = nan"),
        ("reference", "clearance_m = -0.1"),
    ] {
        let s = scenario_with(&format!("[planners.{table}]\n{field}\n")).expect("scenario");
        let name = field.split(' ').next().unwrap_or_default();
        let e = if table == "track" {
            TrackConfig::from_scenario(&s).map(|_| ())
        } else {
            MpcConfig::from_scenario(&s).map(|_| ())
        }
        .expect_err(field);
        match &e {
            ConfigError::Invalid { field: f, .. } => {
                assert_eq!(f, &format!("planners.{table}.{name}"), "{e}")
            }
            other => panic!("{field}: expected Invalid, got {other:?}"),
        }
    }
    let zero_effort = MpcConfig {
        w_accel: 0.0,
        w_jerk: 0.0,
        ..MpcConfig::default()
    };
    assert!(direct_mpc(zero_effort).is_err());
}
