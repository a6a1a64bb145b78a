//! On the fence scenes, 100 seeded targets each: the scene is solvable within the
//! crane's reach (an operator's path is clear), the planner finds a path to every
//! target, and every path is clear when re-checked at 1 cm steps by the independent
//! checker of `common`, hanging straight and swung by theta_thr in 8 directions, also
//! lowered by the downward margin; its lift and final descent are vertical and checked
//! with the load hanging straight.
//! (About 8 s for both scenes, in a dev or a release build, on two cores.)

mod common;

use std::sync::Arc;
use std::time::Duration;

use crane_core::{Budget, DVec3, Scenario, Task};
use crane_rrt::{RrtConfig, RrtOutcome, RrtStar};

use common::{Checker, length, operator_path};

const TARGETS: u64 = 100;

/// Lift and descent of the operator's path (m): more than the downward margin, so
/// that the payload lowered by it clears the start surface and the bed.
const OPERATOR_LIFT_M: f64 = 0.4;

/// Iterations per plan: enough for a first solution with a wide margin; the time limit
/// is far away so that the run is deterministic.
fn budget() -> Budget {
    Budget {
        max_time: Duration::from_secs(30),
        max_iterations: 3000,
    }
}

fn scene_is_solved_for_every_target(name: &str) {
    let scenario = Arc::new(Scenario::by_name(name).expect("scenario"));
    let checker = Checker::new(Arc::clone(&scenario));
    let theta = checker.default_swing();
    let mut planner = RrtStar::from_scenario(&scenario).expect("planner");
    let below = planner.config().below_m;
    assert_eq!(below, RrtConfig::default().below_m);
    let mut failures = Vec::new();
    for seed in 0..TARGETS {
        let task = Task::sample(Arc::clone(&scenario), seed);
        // Solvable within the reach: the operator's path over the fence is clear.
        let witness = operator_path(
            &scenario,
            task.target,
            OPERATOR_LIFT_M,
            6.6,
            OPERATOR_LIFT_M,
        );
        if let Err(e) = checker.check_path(&witness, theta, below) {
            failures.push(format!("seed {seed}: the operator's path is blocked: {e}"));
        }
        let sol = planner.solve(&task, &budget()).expect("solve");
        if sol.outcome != RrtOutcome::Exact {
            failures.push(format!("seed {seed}: {:?}", sol.outcome));
            continue;
        }
        let w = &sol.waypoints;
        assert_eq!(
            w[0],
            scenario.tip_for(scenario.payload.start),
            "starts at rest"
        );
        assert_eq!(
            w[w.len() - 1],
            scenario.tip_for(task.target),
            "ends at the goal"
        );
        let descent = w[w.len() - 1] - w[w.len() - 2];
        assert!(
            descent.x == 0.0 && descent.y == 0.0 && descent.z < 0.0,
            "seed {seed}: the path ends with a vertical descent, not {descent}"
        );
        assert!((length(w) - sol.length_m).abs() < 1e-9);
        let straight = w[0].distance(w[w.len() - 1]);
        assert!(
            sol.length_m > straight,
            "seed {seed}: shorter than a straight line"
        );
        if let Err(e) = checker.check_path(w, theta, below) {
            failures.push(format!("seed {seed}: {e}"));
        }
        let clearance = sol.min_clearance_m.expect("clearance");
        assert!(clearance > 0.0, "seed {seed}: clearance {clearance}");
    }
    assert!(failures.is_empty(), "{name}:\n{}", failures.join("\n"));
}

#[test]
fn loading_fence_every_target_gets_a_clear_path() {
    scene_is_solved_for_every_target("loading_fence");
}

#[test]
fn unloading_fence_every_target_gets_a_clear_path() {
    scene_is_solved_for_every_target("unloading_fence");
}

/// The re-checker is not vacuous: a path through the fence is caught, and so is one
/// that passes beside the fence, clear when the load hangs straight but not when it
/// swings by theta_thr towards the fence, and one over the fence whose payload clears
/// it by less than the downward margin.
#[test]
fn the_independent_checker_catches_the_fence_the_swing_and_the_margin() {
    let scenario = Arc::new(Scenario::by_name("loading_fence").expect("scenario"));
    let checker = Checker::new(Arc::clone(&scenario));
    let task = Task::sample(Arc::clone(&scenario), 0);
    let lift = OPERATOR_LIFT_M;
    let through = operator_path(&scenario, task.target, lift, 5.0, lift);
    assert!(
        checker.check_path(&through, 0.0, 0.0).is_err(),
        "through the fence"
    );
    let rest = scenario.tip_for(scenario.payload.start);
    let beside = vec![
        rest,
        rest + DVec3::Z * 0.1,
        DVec3::new(rest.x, 4.4, 5.0),
        DVec3::new(-1.0, 4.4, 5.0),
    ];
    assert!(
        checker.check_path(&beside, 0.0, 0.0).is_ok(),
        "beside, hanging straight"
    );
    let swung = checker.check_path(&beside, checker.default_swing(), 0.0);
    assert!(swung.is_err_and(|e| e.contains("fence")), "beside, swung");
    let over = operator_path(&scenario, task.target, lift, 6.6, lift);
    assert!(
        checker
            .check_path(&over, checker.default_swing(), 0.3)
            .is_ok()
    );
    // The payload's bottom 0.1 m over the fence's top (2 m): clear hanging straight,
    // not when lowered by 0.3 m.
    let bottom = scenario.hang_m() + scenario.payload.radius_m;
    let skim = operator_path(&scenario, task.target, lift, 2.1 + bottom, lift);
    assert!(checker.check_path(&skim, 0.0, 0.0).is_ok(), "skimming");
    let lowered = checker.check_path(&skim, 0.0, 0.3);
    assert!(
        lowered.is_err_and(|e| e.contains("lowered") && e.contains("fence")),
        "skimming, lowered"
    );
}
