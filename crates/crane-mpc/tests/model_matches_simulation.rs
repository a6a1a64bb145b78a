//! The linear swing model against the rapier simulation: the rope angle it predicts
//! over 2 s of a given tip motion matches the simulated one.
//!
//! Tolerance: over the 2 s, the largest difference of the rope angle is under 15 % of
//! the rope's peak swing and under 0.35 deg (the peak is about 2.2 deg). The rope's fast
//! second mode (0.6 s across, from the hook between rope and sling) and the rope links'
//! own modes are what the two-body model leaves out; they show as a ripple of about
//! 0.2 deg.

#![allow(clippy::print_stderr)]

use std::sync::Arc;

use crane_core::{Action, DVec3, Observation, Scenario, Task};
use crane_mpc::kin::{joint_speeds, targets_for_speeds, tip_velocity};
use crane_mpc::{Plane, SwingModel};
use crane_sim::{Env, SimConfig};

/// Lifts the payload off the bed by 1 m slowly and lets the swing settle.
fn lifted(s: &Arc<Scenario>) -> (Env, Observation) {
    let mut env = Env::new(Task::sample(Arc::clone(s), 0), SimConfig::default()).expect("env");
    let mut obs = env.observe();
    let top = obs.tip_pos + DVec3::Z;
    let mut r = obs.tip_pos;
    for _ in 0..120 {
        r += (top - r).clamp_length_max(0.02);
        let st = env.step(Action::TipTarget(r));
        assert!(st.terminated.is_none(), "{:?}", st.terminated);
        obs = st.obs;
    }
    (env, obs)
}

/// Drives the tip along `dir` with +0.3 m/s^2 for 1 s then -0.3 m/s^2 for 1 s (joint
/// targets from the planned tip velocity, as the MPC does) and returns the largest
/// difference between the simulated and the predicted rope angle in `plane`, and the
/// simulated peak (rad).
fn compare(s: &Arc<Scenario>, plane: Plane, dir: DVec3) -> (f64, f64) {
    let model = SwingModel::from_scenario(s);
    let dt = s.limits.control_period_s;
    let sub = s.limits.physics_substeps;
    let disc = model.discretise(plane, dt);
    let axis = match plane {
        Plane::Along => 0,
        Plane::Across => 1,
    };
    let (mut env, mut obs) = lifted(s);
    let mut x = model.observe(&obs)[axis].to_array();
    let along_dir = DVec3::new(model.yaw_rad.cos(), model.yaw_rad.sin(), 0.0);
    let across_dir = DVec3::new(-model.yaw_rad.sin(), model.yaw_rad.cos(), 0.0);
    let comp = |v: DVec3| {
        if axis == 0 {
            v.dot(along_dir)
        } else {
            v.dot(across_dir)
        }
    };
    let mut v_plan = tip_velocity(&s.crane, &obs.joints, obs.joint_vel);
    let mut v_prev = comp(v_plan);
    let (mut worst, mut peak) = (0.0f64, 0.0f64);
    for k in 0..20 {
        let a = if k < 10 { 0.3 } else { -0.3 };
        v_plan += dir * (a * dt);
        let want = joint_speeds(&s.crane, &obs.joints, v_plan);
        let t = targets_for_speeds(
            &s.crane,
            &obs.joints,
            obs.joint_vel,
            want,
            sub,
            dt / f64::from(sub),
        );
        let st = env.step(Action::TipTarget(s.crane.tip(&t)));
        assert!(st.terminated.is_none(), "{:?}", st.terminated);
        obs = st.obs;
        // The model is driven by the tip's measured velocity change over the step.
        let v = comp(tip_velocity(&s.crane, &obs.joints, obs.joint_vel));
        x = disc.step(x, (v - v_prev) / dt);
        v_prev = v;
        let sim = model.observe(&obs)[axis].rope_rad;
        worst = worst.max((sim - x[0]).abs());
        peak = peak.max(sim.abs());
    }
    (worst, peak)
}

fn check(plane: Plane, dir: DVec3) {
    let s = Arc::new(Scenario::by_name("unloading_free").expect("scenario"));
    let (worst, peak) = compare(&s, plane, dir);
    let (w, p) = (worst.to_degrees(), peak.to_degrees());
    eprintln!("{plane:?}: peak {p:.3} deg, largest model error {w:.3} deg");
    assert!(
        p > 1.5,
        "the tip motion must swing the load: peak {p:.3} deg"
    );
    assert!(
        w < 0.35 && w < 0.15 * p,
        "model error {w:.3} deg of peak {p:.3} deg"
    );
}

#[test]
fn the_model_predicts_the_swing_along_the_payload_axis() {
    // The shipped payloads lie along x (yaw 0).
    check(Plane::Along, DVec3::X);
}

#[test]
fn the_model_predicts_the_swing_across_the_payload_axis() {
    check(Plane::Across, DVec3::Y);
}

#[test]
fn the_payload_frame_has_two_different_slow_periods() {
    // Pitching the long column is slower than rolling it: a single pendulum per axis
    // would get one of them wrong.
    let s = Scenario::by_name("unloading_free").expect("scenario");
    let m = SwingModel::from_scenario(&s);
    let [along_slow, along_fast] = m.along.periods_s();
    let [across_slow, across_fast] = m.across.periods_s();
    eprintln!(
        "periods along {along_slow:.3} / {along_fast:.3} s, across {across_slow:.3} / {across_fast:.3} s"
    );
    // Across: the rope_physics test's free-swing period of the simulation is 3.993 s.
    assert!((across_slow - 3.993).abs() < 0.05, "{across_slow}");
    assert!(across_fast < 1.0);
    assert!((along_slow - across_slow).abs() > 0.2);
}
