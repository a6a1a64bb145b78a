//! The boom is in the planner's world too: a beam overhanging the crane at 3.6-4.8 m,
//! 1.5 m from the slew axis between the truck bed and the target region (the height the
//! boom passes at as the crane slews from the bed to the target, far above the payload's
//! path), ends every direct lift in a collision of the boom with the beam; RRT* plans
//! around it (its path keeps the crane's structure clear of the beam at every point, at
//! the inverse-kinematics pose of the tip) and rrt-mpc lifts without a collision.

use std::sync::Arc;

use crane_bench::run::episode_task;
use crane_bench::{Criterion, Registry, RunConfig, run_scenario};
use crane_core::geometry::{link_collider, pose3};
use crane_core::{Budget, LinkFrame, Scenario};
use crane_rrt::{RrtOutcome, RrtStar};

fn with_beam() -> Arc<Scenario> {
    let base = Scenario::shipped_dir().join("unloading_free.toml");
    let text = std::fs::read_to_string(&base).expect("scenario");
    let bearing = 140f64.to_radians();
    let (x, y) = (1.5 * bearing.cos(), 1.5 * bearing.sin());
    let beam = format!(
        "\n[[obstacles]]\nname = \"beam\"\nshape = \"box\"\n\
         center = [{x:.3}, {y:.3}, 4.2]\nsize = [0.4, 0.4, 1.2]\n"
    );
    let path = Scenario::shipped_dir().join("unloading_free_beam.toml");
    Arc::new(Scenario::from_toml(&format!("{text}{beam}"), &path).expect("scenario with a beam"))
}

const EPISODES: u32 = 3;

/// The distance from the crane's column, boom and extension, with the tip at `tip`, to
/// the item called `name` (m), computed from the URDF's shapes without the planner.
fn crane_distance(s: &Scenario, tip: glamx::DVec3, name: &str) -> f64 {
    let item = s.scene.items.iter().find(|i| i.name == name).expect("item");
    let q = s.crane.ik(tip, 0.0).joints;
    let poses = s.crane.poses(&q);
    s.crane
        .shapes
        .iter()
        .filter(|l| l.frame != LinkFrame::Truck)
        .map(|l| {
            let (shape, local) = link_collider(l);
            let pose = pose3(&poses.frame(l.frame)) * local;
            parry3d::query::distance(&pose, shape.as_ref(), &item.pose, item.shape.as_ref())
                .map_or(0.0, |d| f64::from(d.distance))
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn the_direct_lift_hits_the_beam_with_its_boom_and_rrt_star_plans_around_it() {
    let s = with_beam();
    let registry = Registry::builtin();
    let entries: Vec<_> = ["direct-mpc", "rrt-mpc"]
        .iter()
        .map(|n| *registry.get(n).expect("registered"))
        .collect();
    let cfg = RunConfig {
        episodes: EPISODES,
        seed: s.seed,
        threads: 2,
        timings: false,
        criterion: Criterion::Reach,
        traces: crane_bench::trace::Traces::Off,
    };
    for r in run_scenario(&s, &entries, &cfg, &|_| {}) {
        let what = format!(
            "{} episode {}: {:?} {}",
            r.planner, r.episode, r.outcome, r.detail
        );
        if r.planner == "direct-mpc" {
            assert_eq!(r.outcome.label(), "collision", "{what}");
            assert!(
                ["boom hit beam", "extension hit beam"].contains(&r.detail.as_str()),
                "{what}"
            );
        } else {
            assert!(r.reached, "{what}");
        }
    }

    let mut rrt = RrtStar::from_scenario(&s).expect("config");
    for e in 0..EPISODES {
        let task = episode_task(&s, s.seed, e);
        let sol = rrt.solve(&task, &Budget::default()).expect("solve");
        assert_eq!(sol.outcome, RrtOutcome::Exact, "episode {e}");
        let mut nearest = f64::INFINITY;
        for w in sol.waypoints.windows(2) {
            let n = (w[0].distance(w[1]) / 0.02).ceil().max(1.0) as usize;
            for k in 0..=n {
                let tip = w[0].lerp(w[1], k as f64 / n as f64);
                nearest = nearest.min(crane_distance(&s, tip, "beam"));
            }
        }
        assert!(
            nearest > 0.05,
            "episode {e}: the crane passes {nearest:.3} m from the beam"
        );
    }
}
