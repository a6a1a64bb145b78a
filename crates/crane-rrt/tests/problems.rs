//! Same seed, same path; starts and goals in collision or out of reach are reported
//! as invalid without any search; the lift and the final descent clear the downward
//! margin.

use std::sync::Arc;
use std::time::Duration;

use crane_core::{Budget, DVec3, PathPlanner, PlanError, Scenario, SceneItem, SceneKind, Task};
use crane_rrt::{RrtConfig, RrtOutcome, RrtSolution, RrtStar};
use glamx::{Pose3, Vec3};
use parry3d::shape::SharedShape;

fn iterations(n: u64) -> Budget {
    Budget {
        max_time: Duration::from_secs(60),
        max_iterations: n,
    }
}

fn fence() -> Arc<Scenario> {
    Arc::new(Scenario::by_name("loading_fence").expect("scenario"))
}

fn bits(sol: &RrtSolution) -> Vec<[u64; 3]> {
    sol.waypoints
        .iter()
        .map(|p| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()])
        .collect()
}

#[test]
fn the_same_seed_gives_the_same_path() {
    let s = fence();
    let task = Task::sample(Arc::clone(&s), 5);
    let run = |seed: u64| {
        let cfg = RrtConfig {
            seed,
            ..RrtConfig::default()
        };
        let mut planner = RrtStar::new(cfg).expect("planner");
        planner.solve(&task, &iterations(1500)).expect("solve")
    };
    let (a, b, c) = (run(11), run(11), run(12));
    assert_eq!(a.outcome, RrtOutcome::Exact);
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(a.stats.iterations, b.stats.iterations);
    assert_eq!(a.stats.motion_checks, b.stats.motion_checks);
    assert_eq!(a.stats.tree_cost_m, b.stats.tree_cost_m);
    assert_ne!(bits(&a), bits(&c), "another seed, another path");
}

#[test]
fn a_reused_planner_gives_the_same_path_again() {
    let s = fence();
    let task = Task::sample(Arc::clone(&s), 8);
    let mut planner = RrtStar::from_scenario(&s).expect("planner");
    let a = planner.solve(&task, &iterations(800)).expect("solve");
    let other = Task::sample(Arc::clone(&s), 9);
    planner.solve(&other, &iterations(800)).expect("solve");
    let b = planner.solve(&task, &iterations(800)).expect("solve");
    assert_eq!(bits(&a), bits(&b));
}

fn assert_not_searched(sol: &RrtSolution) {
    assert_eq!(sol.stats.iterations, 0);
    assert_eq!(sol.stats.motion_checks, 0);
    assert_eq!(sol.stats.state_checks, 0);
    assert!(sol.waypoints.is_empty());
}

#[test]
fn a_goal_inside_the_fence_is_invalid_and_not_searched() {
    let s = fence();
    let task = Task {
        scenario: Arc::clone(&s),
        target: DVec3::new(-3.5, 3.6, 1.0),
        seed: 0,
    };
    let mut planner = RrtStar::from_scenario(&s).expect("planner");
    let sol = planner.solve(&task, &Budget::default()).expect("solve");
    match &sol.outcome {
        RrtOutcome::InvalidGoal(why) => assert!(why.contains("fence"), "{why}"),
        other => panic!("expected an invalid goal, got {other:?}"),
    }
    assert_not_searched(&sol);
    let err = planner
        .plan(&task, &Budget::default())
        .expect_err("no plan");
    assert!(matches!(err, PlanError::InvalidGoal(_)), "{err}");
}

#[test]
fn a_goal_beside_the_fence_within_the_swing_margin_is_invalid() {
    let s = fence();
    // The payload hangs 0.5 m from the fence: clear when straight, not when swung.
    let task = Task {
        scenario: Arc::clone(&s),
        target: DVec3::new(-3.5, 3.6 + 0.06 + 0.15 + 0.5, 1.0),
        seed: 0,
    };
    let mut planner = RrtStar::from_scenario(&s).expect("planner");
    let sol = planner.solve(&task, &Budget::default()).expect("solve");
    assert!(
        matches!(sol.outcome, RrtOutcome::InvalidGoal(_)),
        "{:?}",
        sol.outcome
    );
    // Without the margin it is a valid goal.
    let cfg = RrtConfig {
        swing_margin_m: Some(0.0),
        ..RrtConfig::default()
    };
    let mut planner = RrtStar::new(cfg).expect("planner");
    let sol = planner.solve(&task, &iterations(3000)).expect("solve");
    assert_eq!(sol.outcome, RrtOutcome::Exact);
}

#[test]
fn a_goal_out_of_reach_is_invalid() {
    let s = fence();
    let task = Task {
        scenario: Arc::clone(&s),
        target: DVec3::new(25.0, 0.0, 1.0),
        seed: 0,
    };
    let mut planner = RrtStar::from_scenario(&s).expect("planner");
    let sol = planner.solve(&task, &Budget::default()).expect("solve");
    match &sol.outcome {
        RrtOutcome::InvalidGoal(why) => assert!(why.contains("reach"), "{why}"),
        other => panic!("expected an invalid goal, got {other:?}"),
    }
    assert_not_searched(&sol);
}

#[test]
fn a_start_under_an_obstacle_is_invalid_and_not_searched() {
    let mut scenario = Scenario::by_name("loading_fence").expect("scenario");
    // A plank 5 cm over the resting payload: the lift runs into it.
    let p = scenario.payload.start;
    scenario.scene.items.insert(
        0,
        SceneItem {
            name: "plank".into(),
            kind: SceneKind::Obstacle,
            lidar_visible: true,
            shape: SharedShape::cuboid(1.0, 1.0, 0.02),
            pose: Pose3::from_translation(Vec3::new(p.x as f32, p.y as f32, (p.z + 0.22) as f32)),
        },
    );
    let s = Arc::new(scenario);
    let task = Task::sample(Arc::clone(&s), 0);
    let mut planner = RrtStar::from_scenario(&s).expect("planner");
    let sol = planner.solve(&task, &Budget::default()).expect("solve");
    match &sol.outcome {
        RrtOutcome::InvalidStart(why) => assert!(why.contains("plank"), "{why}"),
        other => panic!("expected an invalid start, got {other:?}"),
    }
    assert_not_searched(&sol);
    let err = planner
        .plan(&task, &Budget::default())
        .expect_err("no plan");
    assert!(matches!(err, PlanError::InvalidStart(_)), "{err}");
}

#[test]
fn the_resting_start_on_its_surface_is_valid_on_both_fence_scenes() {
    for name in ["loading_fence", "unloading_fence"] {
        let s = Arc::new(Scenario::by_name(name).expect("scenario"));
        let task = Task::sample(Arc::clone(&s), 1);
        let mut planner = RrtStar::from_scenario(&s).expect("planner");
        let sol = planner.solve(&task, &iterations(1)).expect("solve");
        assert!(
            !matches!(
                sol.outcome,
                RrtOutcome::InvalidStart(_) | RrtOutcome::InvalidGoal(_)
            ),
            "{name}: {:?}",
            sol.outcome
        );
        // The derived lift: just over the downward margin plus the safety distance
        // (flat start surfaces).
        let cfg = planner.config();
        let bound = cfg.below_m + cfg.safety_m;
        let lift = sol.waypoints[1] - sol.waypoints[0];
        assert!(lift.x == 0.0 && lift.y == 0.0, "{name}: {lift}");
        assert!(
            lift.z > bound && lift.z < bound + 0.0101,
            "{name}: lift {lift}"
        );
    }
}

#[test]
fn a_configured_lift_is_used() {
    let s = fence();
    let task = Task::sample(Arc::clone(&s), 4);
    let cfg = RrtConfig {
        lift_m: Some(0.5),
        ..RrtConfig::default()
    };
    let mut planner = RrtStar::new(cfg).expect("planner");
    let sol = planner.solve(&task, &iterations(1500)).expect("solve");
    assert_eq!(sol.outcome, RrtOutcome::Exact);
    let lift = sol.waypoints[1] - sol.waypoints[0];
    assert!((lift - DVec3::Z * 0.5).length() < 1e-12, "{lift}");
}

#[test]
fn the_path_ends_with_a_descent_from_where_the_margin_is_clear() {
    for name in ["loading_fence", "unloading_fence"] {
        let s = Arc::new(Scenario::by_name(name).expect("scenario"));
        let task = Task::sample(Arc::clone(&s), 6);
        let mut planner = RrtStar::from_scenario(&s).expect("planner");
        let sol = planner.solve(&task, &iterations(1500)).expect("solve");
        assert_eq!(sol.outcome, RrtOutcome::Exact, "{name}");
        let w = &sol.waypoints;
        let (pre, goal) = (w[w.len() - 2], w[w.len() - 1]);
        assert_eq!(goal, s.tip_for(task.target), "{name}");
        let descent = pre - goal;
        assert!(descent.x == 0.0 && descent.y == 0.0, "{name}: {descent}");
        // The target hovers 0.25 m over its support: the envelope's bottom, the
        // margins below the payload's, clears it just over the pre-goal.
        let checker = planner.checker_for(&s).expect("checker");
        let need = checker.envelope.below_m + checker.envelope.safety_m - 0.25;
        assert!(
            descent.z >= need - 0.011 && descent.z <= need + 0.011,
            "{name}: descent {} m, need {need} m",
            descent.z
        );
        assert!(
            checker.state_valid(pre),
            "{name}: the pre-goal is a valid state"
        );
        assert!(
            !checker.state_valid(goal),
            "{name}: the goal is within the margin"
        );
    }
}

#[test]
fn a_descent_through_an_obstacle_is_an_invalid_goal() {
    let mut scenario = Scenario::by_name("loading_fence").expect("scenario");
    // A small plank 0.4 m over the payload at the target, between it and the hook:
    // clear of the load hanging there, swung or not, but in the way of the descent.
    let target = DVec3::new(-4.3, 0.0, 1.6);
    let z = target.z + scenario.payload.radius_m + 0.42;
    scenario.scene.items.insert(
        0,
        SceneItem {
            name: "plank".into(),
            kind: SceneKind::Obstacle,
            lidar_visible: true,
            shape: SharedShape::cuboid(0.3, 0.3, 0.02),
            pose: Pose3::from_translation(Vec3::new(target.x as f32, target.y as f32, z as f32)),
        },
    );
    let s = Arc::new(scenario);
    let task = Task {
        scenario: Arc::clone(&s),
        target,
        seed: 0,
    };
    let mut planner = RrtStar::from_scenario(&s).expect("planner");
    let sol = planner.solve(&task, &Budget::default()).expect("solve");
    match &sol.outcome {
        RrtOutcome::InvalidGoal(why) => {
            assert!(why.contains("descending") && why.contains("plank"), "{why}")
        }
        other => panic!("expected an invalid goal, got {other:?}"),
    }
    assert_not_searched(&sol);
}

#[test]
fn a_tiny_budget_reports_no_exact_path() {
    let s = fence();
    let task = Task::sample(Arc::clone(&s), 2);
    let mut planner = RrtStar::from_scenario(&s).expect("planner");
    let sol = planner.solve(&task, &iterations(3)).expect("solve");
    assert!(
        matches!(
            sol.outcome,
            RrtOutcome::Approximate { .. } | RrtOutcome::Timeout
        ),
        "{:?}",
        sol.outcome
    );
    assert!(matches!(sol.to_plan(), Err(PlanError::NoPath(_))));
}

#[test]
fn a_plan_starts_at_rest_and_ends_over_the_target() {
    let s = fence();
    let task = Task::sample(Arc::clone(&s), 3);
    let mut planner = RrtStar::from_scenario(&s).expect("planner");
    let plan = planner.plan(&task, &iterations(1500)).expect("plan");
    assert_eq!(plan.waypoints[0], s.tip_for(s.payload.start));
    let n = plan.waypoints.len();
    assert_eq!(plan.waypoints[n - 1], s.tip_for(task.target));
    let descent = plan.waypoints[n - 2] - plan.waypoints[n - 1];
    assert!(descent.x == 0.0 && descent.y == 0.0 && descent.z > 0.0);
    assert!(plan.min_clearance_m.is_some_and(|c| c > 0.0));
    assert!(plan.plan_time_s > 0.0);
}
