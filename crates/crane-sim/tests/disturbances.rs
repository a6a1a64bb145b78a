//! Wind, observation noise and actuator errors (`[wind]`, `[noise]`, `[actuators]`).

mod common;

use std::sync::Arc;

use crane_core::{Action, DVec3, FieldSet, Scenario, Task};
use crane_sim::{Env, SimConfig, Step};

/// A shipped scenario with fields set as `--set` would.
fn with(name: &str, sets: &[&str]) -> Arc<Scenario> {
    let sets: Vec<FieldSet> = sets
        .iter()
        .map(|s| FieldSet::parse(s).expect("field set"))
        .collect();
    let file = Scenario::shipped_dir().join(format!("{name}.toml"));
    Arc::new(Scenario::load_with(&file, &sets).unwrap_or_else(|e| panic!("{sets:?}: {e}")))
}

fn env_of(s: &Arc<Scenario>, seed: u64) -> Env {
    Env::new(Task::sample(Arc::clone(s), seed), SimConfig::default()).expect("env")
}

/// Lifts the payload 1 m off its start and holds the tip there for `hold` steps.
fn lift_and_hold(e: &mut Env, hold: u32) -> Vec<Step> {
    let mut log = Vec::new();
    let up = e.observe().tip_cmd + DVec3::Z * 1.0;
    let end = common::drive_line(e, up, 0.3, hold, &mut log);
    assert!(end.is_none(), "{:?}", end.map(|s| s.terminated));
    log
}

/// A fixed lift-like action sequence: up, across, down.
fn actions(k: u32) -> Action {
    let d = match k {
        0..20 => DVec3::new(0.0, 0.0, 0.05),
        20..80 => DVec3::new(0.0, 0.08, 0.0),
        _ => DVec3::new(0.02, 0.0, -0.01),
    };
    Action::TipDelta(d)
}

#[test]
fn sections_at_their_defaults_change_nothing() {
    let base = common::scenario("loading_fence");
    let explicit = with(
        "loading_fence",
        &[
            "wind.mean_m_s=[0.0, 0.0]",
            "wind.gust_std_m_s=0",
            "noise.swing_rad=0",
            "noise.warning_false_positive=0",
            "actuators.delay_steps=0",
            "actuators.speed_error=0",
        ],
    );
    assert!(!explicit.disturbances.is_on());
    let run = |s: &Arc<Scenario>| {
        let mut e = env_of(s, 5);
        (0..120).map(|k| e.step(actions(k))).collect::<Vec<_>>()
    };
    let (a, b) = (run(&base), run(&explicit));
    assert_eq!(a, b);
    assert!(a.iter().all(|st| st.obs == st.state));
}

#[test]
fn a_steady_wind_leans_the_held_load_by_drag_over_weight() {
    let s = with("loading_free", &["wind.mean_m_s.1=10"]);
    let mut e = env_of(&s, 2);
    let log = lift_and_hold(&mut e, 300);
    // The mean rope angle over the last 20 s (whole swing periods of about 4 s).
    let tail = &log[log.len() - 200..];
    let lean = tail.iter().map(|st| st.state.swing.y_rad).sum::<f64>() / tail.len() as f64;
    // Drag: the column broadside to the wind (its axis is across y here or not: the
    // area from its orientation), the hook ball; weight of payload, hook and rope below
    // the rope's middle.
    let p = &s.payload;
    let w = &s.disturbances.wind;
    let axis = DVec3::new(p.yaw_rad.cos(), p.yaw_rad.sin(), 0.0);
    let c = axis.y.abs();
    let area = 2.0 * p.radius_m * p.length_m * (1.0 - c * c).sqrt()
        + std::f64::consts::PI * p.radius_m * p.radius_m * c;
    let q = 0.5 * w.air_density_kg_m3 * 100.0;
    let drag = q
        * (w.payload_drag_coef * area
            + w.hook_drag_coef * std::f64::consts::PI * s.hook.radius_m.powi(2));
    let rope = s.rope.mass_per_m_kg * s.rope.length_m;
    let weight = 9.81 * (p.mass_kg + s.hook.mass_kg + 0.5 * rope);
    let want = (drag / weight).atan();
    assert!(
        (lean - want).abs() < 0.05 * want,
        "lean {lean:.5} rad, drag/weight {want:.5}"
    );
    // Without wind the held load hangs straight.
    let mut calm = common::env("loading_free", 2);
    let log = lift_and_hold(&mut calm, 300);
    let tail = &log[log.len() - 200..];
    let lean = tail.iter().map(|st| st.state.swing.y_rad).sum::<f64>() / tail.len() as f64;
    assert!(lean.abs() < 0.05 * want, "calm lean {lean}");
}

#[test]
fn gusts_are_seeded_and_move_the_load() {
    let s = with(
        "loading_free",
        &["wind.gust_std_m_s=4", "wind.gust_tau_s=2"],
    );
    let run = |seed: u64| {
        let mut e = env_of(&s, seed);
        lift_and_hold(&mut e, 150)
    };
    let (a, b, c) = (run(3), run(3), run(4));
    assert_eq!(a, b);
    assert_ne!(a, c);
    let max = a
        .iter()
        .map(|st| st.state.swing.angle_rad)
        .fold(0.0, f64::max);
    assert!(max > 0.005, "largest swing {max} rad under 4 m/s gusts");
}

#[test]
fn noise_has_its_standard_deviation_and_the_warning_its_error_rates() {
    let s = with(
        "loading_free",
        &[
            "noise.swing_rad=0.02",
            "noise.swing_rate_rad_s=0.05",
            "noise.payload_pos_m=0.1",
            "noise.payload_vel_m_s=0.04",
            "noise.warning_false_positive=0.2",
        ],
    );
    let mut e = env_of(&s, 7);
    let log = lift_and_hold(&mut e, 350);
    let n = log.len() as f64;
    let rms =
        |f: &dyn Fn(&Step) -> f64| (log.iter().map(|st| f(st).powi(2)).sum::<f64>() / n).sqrt();
    let sw = rms(&|st| st.obs.swing.x_rad - st.state.swing.x_rad);
    let rate = rms(&|st| st.obs.swing.y_rate - st.state.swing.y_rate);
    let pos = rms(&|st| st.obs.payload_pos.z - st.state.payload_pos.z);
    let vel = rms(&|st| st.obs.payload_vel.x - st.state.payload_vel.x);
    for (what, got, want) in [
        ("swing", sw, 0.02),
        ("swing rate", rate, 0.05),
        ("payload position", pos, 0.1),
        ("payload velocity", vel, 0.04),
    ] {
        assert!(
            (got / want - 1.0).abs() < 0.15,
            "{what}: rms {got}, std {want}"
        );
    }
    // The observed hook follows the observed swing: its rope angle is the observed one.
    for st in &log {
        let o = &st.obs;
        let d = o.hook_pos - o.tip_pos;
        assert!((d.x.atan2(-d.z) - o.swing.x_rad).abs() < 1e-9);
        assert!(((o.payload_pos - o.target).length() - o.distance_m).abs() < 1e-12);
    }
    // No obstacle in range in this scene: every warning is a false positive.
    assert!(log.iter().all(|st| !st.state.warning));
    let fp = log.iter().filter(|st| st.obs.warning).count() as f64 / n;
    assert!((fp - 0.2).abs() < 0.06, "false positive rate {fp}");
    // The joints and the tip are observed exactly.
    assert!(
        log.iter()
            .all(|st| st.obs.joints == st.state.joints && st.obs.tip_pos == st.state.tip_pos)
    );
}

#[test]
fn lidar_noise_and_missed_warnings_near_the_fence() {
    let s = with(
        "unloading_fence",
        &["noise.lidar_m=0.05", "noise.warning_false_negative=0.5"],
    );
    let mut e = env_of(&s, 7);
    let mut log = Vec::new();
    let start = e.observe().tip_pos;
    let lift = start + DVec3::Z * 0.35;
    common::drive_line(&mut e, lift, 0.3, 5, &mut log);
    common::drive_line(&mut e, DVec3::new(start.x, 6.5, lift.z), 0.4, 5, &mut log);
    let range = s.lidar.range_m as f32;
    let warned: Vec<&Step> = log.iter().filter(|st| st.state.warning).collect();
    assert!(warned.len() > 10, "{} steps with a warning", warned.len());
    let missed = warned.iter().filter(|st| !st.obs.warning).count() as f64 / warned.len() as f64;
    assert!((missed - 0.5).abs() < 0.25, "missed {missed}");
    let mut diffs = Vec::new();
    for st in &log {
        for (o, t) in st.obs.lidar_m.iter().zip(&st.state.lidar_m) {
            if *t < range {
                diffs.push(f64::from(o - t));
            } else {
                assert_eq!(o, t, "a ray that hits nothing stays at the range");
            }
        }
    }
    let rms = (diffs.iter().map(|d| d * d).sum::<f64>() / diffs.len() as f64).sqrt();
    assert!((rms / 0.05 - 1.0).abs() < 0.2, "lidar noise rms {rms}");
}

#[test]
fn a_delay_shifts_the_joints_by_whole_control_periods() {
    let delayed = with("loading_free", &["actuators.delay_steps=3"]);
    let base = common::scenario("loading_free");
    // Absolute tip targets, so that both runs get the same commands.
    let start = env_of(&base, 1).observe().tip_cmd;
    let target = |k: u32| start + DVec3::new(0.0, 0.02, 0.02) * f64::from(k.min(60));
    let run = |s: &Arc<Scenario>| {
        let mut e = env_of(s, 1);
        (0..80)
            .map(|k| e.step(Action::TipTarget(target(k))).state.joints)
            .collect::<Vec<_>>()
    };
    let (a, b) = (run(&base), run(&delayed));
    let start_joints = base.start_joints(Task::sample(Arc::clone(&base), 1).target);
    assert!(b[..3].iter().all(|q| *q == start_joints));
    for k in 3..80 {
        let (x, y) = (a[k - 3].to_array(), b[k].to_array());
        for i in 0..3 {
            assert!(
                (x[i] - y[i]).abs() < 1e-9,
                "step {k} joint {i}: {} vs {}",
                x[i],
                y[i]
            );
        }
    }
}

#[test]
fn a_speed_error_changes_how_fast_the_joints_move() {
    let slow = with("loading_free", &["actuators.speed_error=-0.4"]);
    let nominal = slow.crane.limits();
    let mut e = env_of(&slow, 1);
    // A far slew: the turntable runs at its (reduced) speed limit.
    let tip = e.observe().tip_pos;
    let far = DVec3::new(-tip.x, -tip.y, tip.z);
    let mut top = 0.0f64;
    for _ in 0..100 {
        let st = e.step(Action::TipTarget(far));
        top = top.max(st.state.joint_vel[0].abs());
    }
    let limit = 0.6 * nominal[0].velocity;
    assert!(top <= limit + 1e-9, "slew at {top} rad/s, limit {limit}");
    assert!(top > 0.99 * limit, "slew reaches {top} of {limit} rad/s");
}

#[test]
fn bad_disturbance_values_are_refused_naming_the_field() {
    let file = Scenario::shipped_dir().join("loading_free.toml");
    for (set, field) in [
        (
            "noise.warning_false_positive=1.5",
            "noise.warning_false_positive",
        ),
        ("noise.swing_rad=-0.1", "noise.swing_rad"),
        ("wind.gust_tau_s=0", "wind.gust_tau_s"),
        ("actuators.speed_error=-1", "actuators.speed_error"),
        ("wind.gusts=3", "gusts"),
    ] {
        let err = Scenario::load_with(&file, &[FieldSet::parse(set).expect("set")])
            .expect_err(set)
            .to_string();
        assert!(err.contains(field), "{set}: {err}");
    }
}
