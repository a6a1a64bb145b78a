//! The transport-time lower bound against a case worked out by hand.

use std::sync::Arc;

use crane_core::{DVec3, Scenario, Task, joint_min_time, transport_time_lower_bound};

/// A target at the start's height and distance from the slew axis, turned 90 degrees
/// about it: luff and telescope need not move, and the slew must turn 90 degrees less the
/// bearing the region around the target spans.
#[test]
fn a_pure_slew_costs_the_turn_less_the_region_at_the_slew_limits() {
    let s = Arc::new(Scenario::by_name("loading_free").unwrap());
    let o = s.crane.slew_origin;
    let start = s.payload.start;
    let r = start - o;
    let d = r.x.hypot(r.y);
    let turned = DVec3::new(o.x - r.y, o.y + r.x, start.z);
    let task = Task {
        scenario: Arc::clone(&s),
        target: turned,
        seed: 0,
    };
    let b = transport_time_lower_bound(&task);
    // By hand: the tip may be up to tol + a sin(20 deg) + b from the target horizontally,
    // a = 1.01 * (3 m rope + 0.15 m hook radius), b = 0.15 + 0.6 + 0.15 m.
    let rho = 0.3 + 1.01 * 3.15 * 20f64.to_radians().sin() + 0.9;
    assert!((rho - 2.288).abs() < 1e-3, "{rho}");
    let turn = std::f64::consts::FRAC_PI_2 - (rho / d).asin();
    assert!(
        (b.travel[0] - turn).abs() < 1e-9,
        "{:?} vs {turn}",
        b.travel
    );
    assert_eq!(b.travel[1], 0.0, "the luff need not move");
    assert_eq!(b.travel[2], 0.0, "the telescope need not move");
    // The slew at 15 deg/s and 15 deg/s^2 in substeps of 1/60 s: the ramp reaches the
    // speed limit after 60 substeps (1 s), 0.25 * 61/60 rad... by hand:
    let (v, a, dt) = (15f64.to_radians(), 15f64.to_radians(), 1.0 / 60.0);
    let ramp = dt * a * dt * 60.0 * 61.0 / 2.0;
    let n = 60.0 + ((turn - ramp) / (v * dt)).ceil();
    assert!(turn > ramp);
    assert!(
        (b.time_s - n * dt).abs() < 1e-9,
        "{} vs {}",
        b.time_s,
        n * dt
    );
    assert_eq!(b.joint_s[0], b.time_s);
    assert_eq!(
        joint_min_time(turn, &s.crane.slew, dt),
        b.time_s,
        "the slew decides"
    );
}

/// A target at the start: nothing must move, the bound is 0; the shipped evaluation sets'
/// bounds are positive and below the 40 s episode.
#[test]
fn the_bound_is_zero_at_the_start_and_positive_for_the_shipped_sets() {
    let s = Arc::new(Scenario::by_name("loading_free").unwrap());
    let here = Task {
        scenario: Arc::clone(&s),
        target: s.payload.start,
        seed: 0,
    };
    assert_eq!(transport_time_lower_bound(&here).time_s, 0.0);
    for name in [
        "loading_free",
        "loading_fence",
        "unloading_free",
        "unloading_fence",
    ] {
        let s = Arc::new(Scenario::by_name(name).unwrap());
        for seed in 0..20 {
            let b = transport_time_lower_bound(&Task::sample(Arc::clone(&s), seed));
            assert!(b.time_s > 1.0 && b.time_s < 40.0, "{name} {seed}: {b:?}");
        }
    }
}
