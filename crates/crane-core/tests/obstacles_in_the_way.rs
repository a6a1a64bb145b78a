//! The fence and the desk stand in the way of the straight path from the start to most
//! targets, and the free scenes have nothing in the way.

use std::sync::Arc;

use crane_core::{Scenario, SceneKind, Task};

/// Share of 100 seeded targets whose straight start-to-target payload sweep (sampled
/// every 5 cm) intersects an obstacle.
fn blocked_share(name: &str) -> f64 {
    let s = Arc::new(Scenario::by_name(name).expect("scenario"));
    let shape = s.payload.shape();
    let mut blocked = 0;
    for seed in 0..100 {
        let task = Task::sample(Arc::clone(&s), seed);
        let (a, b) = (s.payload.start, task.target);
        let n = ((b - a).length() / 0.05).ceil() as usize;
        let hit = (0..=n).any(|i| {
            let p = a.lerp(b, i as f64 / n as f64);
            let pose = s.payload.pose_at(p, s.payload.yaw_rad);
            s.scene.of_kind(SceneKind::Obstacle).any(|o| {
                parry3d::query::intersection_test(&o.pose, o.shape.as_ref(), &pose, shape.as_ref())
                    .map(|r| r.intersecting)
                    .unwrap_or(false)
            })
        });
        blocked += usize::from(hit);
    }
    blocked as f64 / 100.0
}

#[test]
fn the_fence_blocks_the_straight_path_to_most_targets() {
    for name in ["loading_fence", "unloading_fence"] {
        let share = blocked_share(name);
        assert!(
            share > 0.9,
            "{name}: only {share} of straight paths blocked"
        );
    }
}

#[test]
fn the_desk_blocks_the_straight_path_to_most_targets() {
    let share = blocked_share("loading_lidar");
    assert!(
        share > 0.5,
        "loading_lidar: only {share} of straight paths blocked"
    );
}

#[test]
fn free_scenes_have_no_obstacles() {
    for name in ["loading_free", "unloading_free"] {
        assert_eq!(blocked_share(name), 0.0, "{name}");
    }
}
