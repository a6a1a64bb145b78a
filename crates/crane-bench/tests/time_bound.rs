//! The harness records each episode's time lower bounds: the reach bound worked out by
//! hand for a pure slew, and no planner beats them: every registered planner on a few
//! targets of every evaluation set, with the set-down ending and with the hover
//! ending, each episode no faster than its bounds, its ratios the times over them; and
//! every episode that did not end as its ending asks has a detail that says why.

use std::sync::Arc;

use crane_bench::{Registry, RunConfig, run_scenario};
use crane_core::{DVec3, Scenario};

/// A target at the start's height and distance from the slew axis, turned 90 degrees
/// about it, as every target of the scenario: the record's bound is the slew's time over
/// the turn less the bearing the tip may stay off the target, worked out by hand.
#[test]
fn the_record_holds_the_hand_worked_bound_of_a_pure_slew() {
    let mut s = Scenario::by_name("loading_free").unwrap();
    let o = s.crane.slew_origin;
    let r = s.payload.start - o;
    let d = r.x.hypot(r.y);
    s.target.center = DVec3::new(o.x - r.y, o.y + r.x, s.payload.start.z);
    s.target.half_extents = [0.0, 0.0];
    s.limits.max_steps = 2;
    let s = Arc::new(s);
    // The tip may end up to tol + a sin(20 deg) + b from the target horizontally,
    // a = 1.01 * (3 m rope + 0.15 m hook radius), b = 0.15 + 0.6 + 0.15 m: 2.288 m.
    let rho = 0.3 + 1.01 * 3.15 * 20f64.to_radians().sin() + 0.9;
    let turn = std::f64::consts::FRAC_PI_2 - (rho / d).asin();
    // The slew at 15 deg/s and 15 deg/s^2 in substeps of 1/60 s: 60 substeps of ramp
    // (61/60 x 0.25 x 15 deg), then whole substeps at full speed.
    let (v, a, dt) = (15f64.to_radians(), 15f64.to_radians(), 1.0 / 60.0);
    let ramp = dt * a * dt * 60.0 * 61.0 / 2.0;
    let by_hand = (60.0 + ((turn - ramp) / (v * dt)).ceil()) * dt;
    assert!(by_hand > 5.0 && by_hand < 8.0, "{by_hand}");
    let registry = Registry::builtin();
    let entry = *registry.get("direct-track").unwrap();
    let cfg = RunConfig {
        episodes: 2,
        seed: 7,
        threads: 1,
        timings: false,
        criterion: crane_bench::Criterion::Reach,
        traces: crane_bench::trace::Traces::Off,
    };
    let records = run_scenario(&s, &[entry], &cfg, &|_| {});
    assert_eq!(records.len(), 2);
    for r in &records {
        assert!(
            (r.time_lb_s - by_hand).abs() < 1e-3,
            "bound {} s, by hand {by_hand} s",
            r.time_lb_s
        );
        assert!(!r.reached && r.time_ratio.is_nan(), "{r:?}");
    }
}

/// Every registered planner on a few targets of every evaluation set under one
/// criterion.
fn records_of(criterion: crane_bench::Criterion) -> Vec<(String, crane_bench::EpisodeRecord)> {
    let registry = Registry::builtin();
    let entries: Vec<_> = registry.available().into_iter().copied().collect();
    assert!(entries.len() >= 4, "the classical planners at least");
    let mut out = Vec::new();
    for name in crane_bench::bench::EVALUATION_SETS {
        let s = Arc::new(Scenario::by_name(name).unwrap());
        let cfg = RunConfig {
            episodes: 3,
            seed: s.seed,
            threads: 2,
            timings: false,
            criterion,
            traces: crane_bench::trace::Traces::Off,
        };
        for r in run_scenario(&s, &entries, &cfg, &|_| {}) {
            out.push((name.to_string(), r));
        }
    }
    out
}

/// With the set-down ending (the default): no episode reaches before its reach bound or
/// sets down before its set-down bound, the ratios are the times over them, and every
/// episode that did not end set down says why.
#[test]
fn no_successful_episode_is_faster_than_its_bounds() {
    let mut set_down = 0;
    for (name, r) in records_of(crane_bench::Criterion::SetDown) {
        assert!(
            r.time_lb_s > 0.0 && r.set_down_lb_s > 0.0 && r.time_ref_s >= r.set_down_lb_s,
            "{name} {}: bounds {} {} {}",
            r.planner,
            r.time_lb_s,
            r.set_down_lb_s,
            r.time_ref_s
        );
        let t = r.metrics.time_s;
        if r.reached {
            assert!(
                t >= r.time_lb_s && r.time_ratio == t / r.time_lb_s,
                "{name} {} episode {}: {t} s, bound {} s, ratio {}",
                r.planner,
                r.episode,
                r.time_lb_s,
                r.time_ratio
            );
        } else {
            assert!(r.time_ratio.is_nan());
        }
        if r.set_down {
            set_down += 1;
            assert!(
                r.success()
                    && r.reached
                    && r.touchdown_time_s <= r.set_down_time_s
                    && r.set_down_time_s >= r.set_down_lb_s
                    && r.set_down_time_ratio == r.set_down_time_s / r.set_down_lb_s
                    && r.time_ref_ratio == r.set_down_time_s / r.time_ref_s,
                "{name} {}: {r:?}",
                r.planner
            );
        } else {
            assert!(r.set_down_time_ratio.is_nan() && !r.success());
            assert!(
                !r.detail.is_empty(),
                "{name} {}: {:?} without a detail",
                r.planner,
                r.outcome
            );
        }
    }
    assert!(set_down > 30, "only {set_down} set-down episodes");
}

/// With the hover ending (`--success place`): no episode is placed before its
/// placement bound, and every episode that did not end placed says why.
#[test]
fn no_placement_is_faster_than_its_bound() {
    let mut placed = 0;
    for (name, r) in records_of(crane_bench::Criterion::Place) {
        assert!(
            r.place_lb_s > 0.0 && !r.set_down,
            "{name} {}: {r:?}",
            r.planner
        );
        if r.placed {
            placed += 1;
            assert!(
                r.reached
                    && r.place_time_s >= r.place_lb_s
                    && r.place_time_ratio == r.place_time_s / r.place_lb_s,
                "{name} {}: {r:?}",
                r.planner
            );
        } else {
            assert!(
                !r.detail.is_empty(),
                "{name} {}: {:?} without a detail",
                r.planner,
                r.outcome
            );
        }
    }
    assert!(placed > 30, "only {placed} placed episodes");
}
