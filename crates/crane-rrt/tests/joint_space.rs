//! RRT* in joint space: the chords that the load's checks sweep stay within their
//! tolerance of the tip's curve, a joint edge's crane check finds what dense sampling
//! finds, and a planned path keeps its clearances when checked again at the tip.

use std::sync::Arc;
use std::time::Duration;

use crane_core::{Budget, DVec3, JointPos, Scenario, Task};
use crane_rrt::space::JointSpace;
use crane_rrt::{
    BoomModel, LoadModel, Margins, RrtConfig, RrtOutcome, RrtStar, SearchSpace, ValidityChecker,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn scenario(name: &str) -> Arc<Scenario> {
    Arc::new(Scenario::by_name(name).expect("scenario"))
}

fn random_joints(s: &Scenario, rng: &mut ChaCha8Rng) -> JointPos {
    let c = &s.crane;
    JointPos {
        slew_rad: rng.random_range(c.slew.lower..=c.slew.upper),
        luff_rad: rng.random_range(c.luff.lower..=c.luff.upper),
        boom_m: rng.random_range(c.telescope.lower..=c.telescope.upper),
    }
}

/// Distance from `p` to the segment from `a` to `b`.
fn to_segment(p: DVec3, a: DVec3, b: DVec3) -> f64 {
    let d = b - a;
    let t = if d.length_squared() > 0.0 {
        ((p - a).dot(d) / d.length_squared()).clamp(0.0, 1.0)
    } else {
        0.0
    };
    p.distance(a + d * t)
}

/// On random edges across the whole joint box (slews of up to 400 degrees), every
/// point of the tip's curve, sampled 50 times per chord, is within the tolerance of its
/// chord, and the bound is not so loose that one chord would always do.
#[test]
fn chords_stay_within_their_tolerance_of_the_tip_curve() {
    let s = scenario("unloading_fence");
    let js = JointSpace::new(&s.crane, 0.0, 0.01);
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let (mut worst, mut most) = (0.0_f64, 0);
    for _ in 0..300 {
        let (a, b) = (
            js.state(&random_joints(&s, &mut rng)),
            js.state(&random_joints(&s, &mut rng)),
        );
        let n = js.chords(a, b);
        most = most.max(n);
        for k in 0..n {
            let (t0, t1) = (k as f64 / n as f64, (k + 1) as f64 / n as f64);
            let (p0, p1) = (js.tip(a.lerp(b, t0)), js.tip(a.lerp(b, t1)));
            for j in 0..=50 {
                let t = t0 + (t1 - t0) * f64::from(j) / 50.0;
                worst = worst.max(to_segment(js.tip(a.lerp(b, t)), p0, p1));
            }
        }
    }
    assert!(worst <= 0.01, "a curve point {worst} m from its chord");
    assert!(
        worst > 0.002 && most > 10,
        "worst {worst} m, chords up to {most}"
    );
}

/// A joint edge's conservative advancement finds a crane contact wherever joints
/// sampled 400 times along it find one (the timber structure and the fence of the
/// unloading scene, and the hanging load).
#[test]
fn the_joint_edge_crane_check_misses_nothing_that_sampling_finds() {
    let s = scenario("unloading_fence");
    let checker = ValidityChecker::new(
        &s,
        Margins {
            swing_m: 0.26,
            below_m: 0.3,
            safety_m: 0.02,
            boom_safety_m: Some(0.1),
        },
        1e-3,
    )
    .expect("checker");
    let guarded = LoadModel::envelope(&s, 0.0, 0.0, 0.02).expect("load");
    let boom = BoomModel::new(&s.crane, &checker.scene, &guarded, 0.1);
    let js = JointSpace::new(&s.crane, 0.0, 0.01);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let (mut both, mut clear) = (0, 0);
    for _ in 0..200 {
        let (qa, qb) = (random_joints(&s, &mut rng), random_joints(&s, &mut rng));
        let (a, b) = (js.state(&qa), js.state(&qb));
        let length = js.tip_length_bound(&qa, &qb);
        let swept = boom.swept_contact_joints(&checker.scene, &qa, &qb, length);
        let sampled = (0..=400).find_map(|k| {
            let q = js.joints(a.lerp(b, f64::from(k) / 400.0));
            boom.contact_at_joints(&checker.scene, &q)
        });
        match (sampled, swept) {
            (Some(c), None) => panic!("{qa:?} -> {qb:?}: sampling finds {} at {}", c.link, c.tip),
            (Some(_), Some(_)) => both += 1,
            (None, None) => clear += 1,
            (None, Some(_)) => {}
        }
    }
    assert!(both > 10 && clear > 10, "both {both}, clear {clear}");
}

/// Planned in joint space, the path is exact, the same for the same seed, and every
/// piece of it passes the tip-space checks (the load's envelope swept along it and the
/// crane at the tip's inverse kinematics), so the chords are a path a tip tracker may
/// follow.
#[test]
fn a_joint_space_path_passes_the_tip_space_checks() {
    let s = scenario("loading_fence");
    let cfg = RrtConfig {
        space: SearchSpace::Joint,
        swing_margin_m: Some(0.26),
        ..RrtConfig::default()
    };
    let tip_checker = ValidityChecker::new(
        &s,
        Margins {
            swing_m: 0.26,
            below_m: cfg.below_m,
            safety_m: cfg.safety_m,
            boom_safety_m: Some(cfg.boom_safety_m),
        },
        cfg.reach_tolerance_m,
    )
    .expect("checker");
    let budget = Budget {
        max_time: Duration::from_secs(60),
        max_iterations: 1500,
    };
    let mut planner = RrtStar::new(cfg).expect("planner");
    for seed in [3, 8] {
        let task = Task::sample(Arc::clone(&s), seed);
        let sol = planner.solve(&task, &budget).expect("solve");
        let again = planner.solve(&task, &budget).expect("solve");
        assert_eq!(sol.outcome, RrtOutcome::Exact, "seed {seed}");
        assert_eq!(sol.waypoints, again.waypoints, "seed {seed}");
        let w = &sol.waypoints;
        assert!(w.len() > 6, "seed {seed}: {} waypoints", w.len());
        // The lift and the descent are checked with the exact load; the search's part,
        // between them, with the envelope.
        for (i, e) in w.windows(2).enumerate().skip(1).take(w.len() - 3) {
            assert!(
                tip_checker.motion_valid(e[0], e[1]),
                "seed {seed}: piece {i} {} -> {}",
                e[0],
                e[1]
            );
        }
    }
}
