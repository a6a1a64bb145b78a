//! A scene with a known optimum: a thin load (every part of radius 2 cm) lifted over a
//! single long wall. The wall is a prism along x spanning the whole reach, so the
//! shortest path between a start and a goal at the same x stays in that plane (the
//! projection of any path onto it is valid and no longer), where the tip must pass
//! over the wall's box grown by the load (no swing margin here, the default downward
//! margin). With the downward margin the payload's envelope is its bounding box
//! lengthened downwards by the margin and rounded by the safety distance, so in that
//! plane the grown wall is a rectangle widened by the load's radius, raised by the
//! depth of the envelope's bottom, with corners rounded by the safety distance (without
//! the margin: the payload's round section, corners rounded by the load's radius plus
//! the safety distance). The planner's path is the lift to the lifted start, a path to
//! the pre-goal over the goal, and the final descent; the shortest one is the lift,
//! the upper convex hull of the lifted start, the pre-goal and the two rounded top
//! corners (computed here from 20 000 points per corner arc), and the descent. The
//! margin is kept (not set to 0) so that the test also checks that the planner finds
//! the optimum of the problem it actually solves, with the lift and descent it derives.

#![allow(clippy::print_stdout)]

mod common;

use std::sync::Arc;
use std::time::Duration;

use crane_core::geometry::ground_item;
use crane_core::{Budget, DVec3, Scenario, SceneItem, SceneKind, StartSurface, StaticScene, Task};
use crane_rrt::{ProblemDefinition, RrtConfig, RrtOutcome, RrtSolution, RrtStar};
use glamx::{Pose3, Vec3};
use parry3d::shape::SharedShape;

/// Radius of rope, hook and payload (m).
const R: f64 = 0.02;
/// Safety distance of the planner in this test (m).
const SAFETY: f64 = 0.01;
/// The plane of the start and the goal (m).
const X0: f64 = -7.0;
/// Half thickness and height of the wall (m).
const WALL_T: f64 = 0.1;
const WALL_H: f64 = 2.0;

fn wall_scenario() -> Arc<Scenario> {
    let mut s = Scenario::by_name("loading_free").expect("scenario");
    s.rope.radius_m = R;
    s.hook.radius_m = R;
    s.hook.sling_m = 0.0;
    s.payload.length_m = 0.1;
    s.payload.radius_m = R;
    s.payload.yaw_rad = 0.0;
    s.payload.start = DVec3::new(X0, -3.0, R);
    s.start_surface = StartSurface("ground".into());
    let wall = SceneItem {
        name: "wall".into(),
        kind: SceneKind::Obstacle,
        lidar_visible: true,
        shape: SharedShape::cuboid(20.0, WALL_T as f32, (WALL_H / 2.0) as f32),
        pose: Pose3::from_translation(Vec3::new(-2.0, 0.0, (WALL_H / 2.0) as f32)),
    };
    s.scene = StaticScene {
        items: vec![wall, ground_item()],
    };
    s.planners = toml::Table::new();
    Arc::new(s)
}

fn target() -> DVec3 {
    DVec3::new(X0, 3.0, 0.3)
}

fn config(seed: u64) -> RrtConfig {
    RrtConfig {
        swing_margin_m: Some(0.0),
        safety_m: SAFETY,
        // The wall runs through the crane: the problem is the load's alone.
        check_crane: false,
        seed,
        ..RrtConfig::default()
    }
}

/// (y, z) cross product of `a - o` and `b - o`.
fn cross(o: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
}

fn task(s: &Arc<Scenario>) -> Task {
    Task {
        scenario: Arc::clone(s),
        target: target(),
        seed: 0,
    }
}

/// The planner's problem for the wall scene: the lifted start and the pre-goal.
fn problem(s: &Arc<Scenario>) -> ProblemDefinition {
    let cfg = config(0);
    let mut planner = RrtStar::new(cfg.clone()).expect("planner");
    let checker = planner.checker_for(s).expect("checker");
    ProblemDefinition::new(&task(s), checker, cfg.lift_m).expect("valid problem")
}

/// The shortest path length from the resting start to the goal (m), and the chain from
/// the lifted start to the pre-goal.
fn optimum(s: &Arc<Scenario>) -> (f64, Vec<DVec3>) {
    let below = config(0).below_m;
    // Centres and radius of the grown wall's rounded top corners.
    let (half, top, rho) = if below > 0.0 {
        (WALL_T + R, WALL_H + s.hang_m() + R + below, SAFETY)
    } else {
        (WALL_T, WALL_H + s.hang_m(), R + SAFETY)
    };
    let pd = problem(s);
    assert!(pd.descent_m > 0.0, "the goal hovers within the margin");
    let (start, pre_goal) = (pd.start, pd.pre_goal);
    let mut pts = vec![(start.y, start.z)];
    let n = 20_000;
    for (cy, from, to) in [
        (-half, std::f64::consts::PI, std::f64::consts::FRAC_PI_2),
        (half, std::f64::consts::FRAC_PI_2, 0.0),
    ] {
        for k in 0..=n {
            let a = from + (to - from) * f64::from(k) / f64::from(n);
            pts.push((cy + rho * a.cos(), top + rho * a.sin()));
        }
    }
    pts.push((pre_goal.y, pre_goal.z));
    let mut hull: Vec<(f64, f64)> = Vec::new();
    for p in pts {
        while hull.len() >= 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) >= 0.0 {
            hull.pop();
        }
        hull.push(p);
    }
    let chain: Vec<DVec3> = hull.iter().map(|&(y, z)| DVec3::new(X0, y, z)).collect();
    (pd.lift_m + common::length(&chain) + pd.descent_m, chain)
}

fn solve(planner: &mut RrtStar, s: &Arc<Scenario>, budget: &Budget) -> RrtSolution {
    let sol = planner.solve(&task(s), budget).expect("solve");
    assert_eq!(sol.outcome, RrtOutcome::Exact);
    sol
}

#[test]
fn the_optimum_is_inside_the_reach_and_blocked_straight() {
    let s = wall_scenario();
    let (best, chain) = optimum(&s);
    assert!(chain.len() > 4, "the path wraps both corners");
    // The lift and the descent clear the margin: the envelope's bottom is over the
    // ground at both ends of the chain.
    let pd = problem(&s);
    let below = config(0).below_m;
    let bottom = s.hang_m() + R + below + SAFETY;
    assert!(pd.lift_m > below + SAFETY, "lift {}", pd.lift_m);
    assert!(pd.start.z - bottom > 0.0 && pd.pre_goal.z - bottom > 0.0);
    assert!(pd.start.z - bottom < 0.011 && pd.pre_goal.z - bottom < 0.011);
    for w in chain.windows(2) {
        for k in 0..=100 {
            assert!(s.crane.reachable(w[0].lerp(w[1], f64::from(k) / 100.0)));
        }
    }
    let straight = s.tip_for(s.payload.start).distance(s.tip_for(target()));
    assert!(best > straight + 1.0, "{best} vs straight {straight}");
}

#[test]
fn the_default_budget_comes_within_two_percent_of_the_optimum() {
    let s = wall_scenario();
    let (best, _) = optimum(&s);
    let checker = common::Checker::new(Arc::clone(&s));
    for seed in 0..3 {
        let mut planner = RrtStar::new(config(seed)).expect("planner");
        let sol = solve(&mut planner, &s, &Budget::default());
        let ratio = sol.length_m / best;
        println!(
            "seed {seed}: {:.4} m, optimum {best:.4} m, ratio {ratio:.5}, {} iterations",
            sol.length_m, sol.stats.iterations
        );
        assert!(
            ratio < 1.02,
            "seed {seed}: {} m vs optimum {best} m",
            sol.length_m
        );
        assert!(
            ratio > 1.0 - 1e-4,
            "seed {seed}: {} m beats the optimum {best} m",
            sol.length_m
        );
        checker
            .check_path(&sol.waypoints, 0.0, config(seed).below_m)
            .expect("clear");
    }
}

#[test]
fn more_budget_gives_shorter_paths() {
    let s = wall_scenario();
    let (best, _) = optimum(&s);
    let budgets = [200u64, 2_000, 20_000];
    let seeds = 0..5u64;
    let mut tree = Vec::new();
    let mut final_len = Vec::new();
    for &iters in &budgets {
        let budget = Budget {
            max_time: Duration::from_secs(60),
            max_iterations: iters,
        };
        let (mut t, mut f) = (0.0, 0.0);
        for seed in seeds.clone() {
            let mut planner = RrtStar::new(config(seed)).expect("planner");
            let sol = solve(&mut planner, &s, &budget);
            t += sol.stats.tree_cost_m.expect("tree cost");
            f += sol.length_m;
        }
        let n = seeds.clone().count() as f64;
        tree.push(t / n / best);
        final_len.push(f / n / best);
    }
    println!("budgets {budgets:?}: tree cost / optimum {tree:?}, path / optimum {final_len:?}");
    assert!(
        tree.windows(2).all(|w| w[1] < w[0]),
        "tree cost over the optimum, by budget {budgets:?}: {tree:?}"
    );
    assert!(
        final_len.windows(2).all(|w| w[1] <= w[0] + 1e-4) && final_len[2] < final_len[0],
        "path length over the optimum, by budget {budgets:?}: {final_len:?}"
    );
}
