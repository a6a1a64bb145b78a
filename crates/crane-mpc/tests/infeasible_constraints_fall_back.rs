//! An infeasible constraint set (a swing limit of 0 while the rope swings) is reported
//! as infeasible, and the controller falls back to decelerating without panicking.

use std::sync::Arc;

use crane_core::{Action, Controller, DVec3, Scenario, Task};
use crane_mpc::kin::tip_velocity;
use crane_mpc::{MpcConfig, SolveStatus, direct_mpc};
use crane_sim::{Env, SimConfig};

#[test]
fn a_zero_swing_limit_is_reported_infeasible_and_the_crane_slows_down() {
    let s = Arc::new(Scenario::by_name("unloading_free").expect("scenario"));
    let task = Task::sample(Arc::clone(&s), 7);
    let mut env = Env::new(task.clone(), SimConfig::default()).expect("env");

    // First a normal controller lifts and moves the payload for 8 s: the rope swings
    // a little and the crane is moving.
    let mut ctrl = direct_mpc(MpcConfig::default()).expect("config");
    ctrl.reset(&task, None).expect("reset");
    let mut obs = env.observe();
    for _ in 0..80 {
        let st = env.step(ctrl.act(&obs));
        assert!(st.terminated.is_none(), "{:?}", st.terminated);
        obs = st.obs;
    }
    assert_eq!(ctrl.stats().fallbacks, 0);
    let speed0 = tip_velocity(&s.crane, &obs.joints, obs.joint_vel).length();
    assert!(speed0 > 0.1, "moving: {speed0} m/s");
    assert!(
        obs.swing.angle_rad > 1e-4,
        "swinging: {} rad",
        obs.swing.angle_rad
    );

    // Then a controller whose swing limit is 0 takes over.
    let cfg = MpcConfig {
        theta_max_deg: Some(0.0),
        ..MpcConfig::default()
    };
    let mut strict = direct_mpc(cfg).expect("theta_max_deg = 0 is a valid setting");
    strict.reset(&task, None).expect("reset");
    let mut speeds = vec![speed0];
    for _ in 0..30 {
        let action = strict.act(&obs);
        assert_eq!(strict.last_status(), Some(SolveStatus::Infeasible));
        let Action::TipTarget(t) = action else {
            panic!("the fallback commands a tip target: {action:?}");
        };
        assert!(t.is_finite());
        let st = env.step(action);
        obs = st.obs;
        speeds.push(tip_velocity(&s.crane, &obs.joints, obs.joint_vel).length());
        if st.terminated.is_some() {
            break;
        }
    }
    let counts = strict.solve_counts();
    let stats = strict.stats();
    assert_eq!(counts.infeasible, stats.decisions);
    assert_eq!(stats.fallbacks, stats.decisions);
    // Decelerating: the tip slows down step after step and comes to rest.
    let last = speeds.last().copied().unwrap_or(f64::NAN);
    assert!(last < 0.01, "tip speed {speeds:?}");
    assert!(
        speeds.windows(2).all(|w| w[1] <= w[0] + 1e-3),
        "not slowing down: {speeds:?}"
    );
    // The crane stays where it stopped.
    let tip = obs.tip_pos;
    for _ in 0..5 {
        let st = env.step(strict.act(&obs));
        obs = st.obs;
    }
    assert!(
        (obs.tip_pos - tip).length() < 0.01,
        "{} moved",
        obs.tip_pos - tip
    );
    assert!(obs.tip_pos.distance(DVec3::ZERO).is_finite());
}

#[test]
fn a_non_finite_observation_falls_back_without_panicking() {
    let s = Arc::new(Scenario::by_name("loading_free").expect("scenario"));
    let task = Task::sample(Arc::clone(&s), 1);
    let env = Env::new(task.clone(), SimConfig::default()).expect("env");
    let mut ctrl = direct_mpc(MpcConfig::default()).expect("config");
    ctrl.reset(&task, None).expect("reset");
    let mut obs = env.observe();
    obs.swing.x_rate = f64::NAN;
    obs.payload_vel = DVec3::splat(f64::INFINITY);
    let _ = ctrl.act(&obs);
    assert_eq!(ctrl.last_status(), Some(SolveStatus::NotSolved));
    assert_eq!(ctrl.stats().fallbacks, 1);
    // Acting before any reset holds the tip and counts a fallback too.
    let mut fresh = direct_mpc(MpcConfig::default()).expect("config");
    let obs = env.observe();
    assert_eq!(fresh.act(&obs), Action::TipTarget(obs.tip_pos));
    assert_eq!(fresh.stats().fallbacks, 1);
}
