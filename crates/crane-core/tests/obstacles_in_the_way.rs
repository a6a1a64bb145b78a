//! The fence and the desk stand in the way of the straight path from the start to most
//! targets, and the free scenes have nothing in the way.

use std::sync::Arc;

use crane_core::{Scenario, SceneKind, Task};

/// Whether the payload at `pose` intersects an obstacle of `s`; a shape pair parry cannot
/// test is a failure, not "clear".
fn hits_an_obstacle(s: &Scenario, pose: &glamx::Pose3) -> bool {
    let shape = s.payload.shape();
    s.scene.of_kind(SceneKind::Obstacle).any(|o| {
        parry3d::query::intersection_test(&o.pose, o.shape.as_ref(), pose, shape.as_ref())
            .unwrap_or_else(|e| panic!("{}: parry cannot test {}: {e:?}", s.name, o.name))
            .intersecting
    })
}

/// For each of 100 seeded targets, whether the straight start-to-target payload sweep
/// (sampled every 5 cm) intersects an obstacle.
fn blocked(name: &str) -> Vec<bool> {
    let s = Arc::new(Scenario::by_name(name).expect("scenario"));
    (0..100)
        .map(|seed| {
            let task = Task::sample(Arc::clone(&s), seed);
            let (a, b) = (s.payload.start, task.target);
            // The ends are clear: the obstacles stand between them, not on them.
            for end in [a, b] {
                assert!(!hits_an_obstacle(
                    &s,
                    &s.payload.pose_at(end, s.payload.yaw_rad)
                ));
            }
            let n = ((b - a).length() / 0.05).ceil() as usize;
            (0..=n).any(|i| {
                let p = a.lerp(b, i as f64 / n as f64);
                hits_an_obstacle(&s, &s.payload.pose_at(p, s.payload.yaw_rad))
            })
        })
        .collect()
}

fn blocked_share(name: &str) -> f64 {
    blocked(name).iter().filter(|&&b| b).count() as f64 / 100.0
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

/// The parry test agrees, pose by pose, with the fence's geometry worked out by hand: the
/// column (yaw 0: 5 m along x, radius r) lies across the fence's whole width (x from -9
/// to 2 m), so it touches the fence when its circular cross-section in the y-z plane comes
/// within r of the fence's rectangle (y within 0.06 m of 3.6, z from 0 to 2). Poses within
/// 5 mm of touching are left out: parry's GJK test of a cylinder against a box is exact
/// to about a millimetre.
#[test]
fn the_fence_sweep_agrees_with_the_geometry_by_hand() {
    for name in ["loading_fence", "unloading_fence"] {
        let s = Arc::new(Scenario::by_name(name).expect("scenario"));
        assert_eq!(s.payload.yaw_rad, 0.0, "{name}");
        let r = s.payload.radius_m;
        let (mut checked, mut touching) = (0, 0);
        for seed in 0..20 {
            let (a, b) = (s.payload.start, Task::sample(Arc::clone(&s), seed).target);
            let n = ((b - a).length() / 0.05).ceil() as usize;
            for i in 0..=n {
                let p = a.lerp(b, i as f64 / n as f64);
                assert!(
                    p.x - 2.5 > -9.0 && p.x + 2.5 < 2.0,
                    "{name}: the column within the fence's width"
                );
                let dy = ((p.y - 3.6).abs() - 0.06).max(0.0);
                let dz = (p.z - 2.0).max(0.0) + (-p.z).max(0.0);
                let gap = dy.hypot(dz) - r;
                if gap.abs() < 5e-3 {
                    continue;
                }
                let parry = hits_an_obstacle(&s, &s.payload.pose_at(p, s.payload.yaw_rad));
                assert_eq!(
                    parry,
                    gap < 0.0,
                    "{name} seed {seed} at {p}: gap {gap:.4} m"
                );
                checked += 1;
                touching += usize::from(parry);
            }
        }
        assert!(
            checked > 1000 && touching > 20,
            "{name}: {checked} poses, {touching} touching"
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

/// Lowest and highest z of every obstacle of `s`, in file order.
fn obstacle_spans(s: &Scenario) -> Vec<(String, f32, f32)> {
    s.scene
        .of_kind(SceneKind::Obstacle)
        .map(|o| {
            let b = o.shape.compute_aabb(&o.pose);
            (o.name.clone(), b.mins.z, b.maxs.z)
        })
        .collect()
}

/// Name and bounding box of every item of `s` that is not an obstacle.
fn fixed_items(s: &Scenario) -> Vec<(String, parry3d::bounding_volume::Aabb)> {
    s.scene
        .items
        .iter()
        .filter(|i| i.kind != SceneKind::Obstacle)
        .map(|i| (i.name.clone(), i.shape.compute_aabb(&i.pose)))
        .collect()
}

#[test]
fn obstacle_heights_scale_about_the_ground() {
    let mut s = Scenario::by_name("unloading_lidar").expect("scenario");
    let before = obstacle_spans(&s);
    let others = fixed_items(&s);
    let probe = parry3d::shape::Ball::new(0.01);
    let at = glamx::Pose3::from_parts(glamx::Vec3::new(-4.3, 4.0, 1.2), glamx::Quat::IDENTITY);
    assert_eq!(s.scene.intersecting(&probe, &at), ["lidar_scanner_1"]);
    assert_eq!(
        s.scene.scale_obstacle_heights(0.6),
        3,
        "desk and two scanners"
    );
    let after = obstacle_spans(&s);
    for ((name, lo, hi), (name2, lo2, hi2)) in before.iter().zip(&after) {
        assert_eq!(name, name2);
        assert!(
            (lo2 - 0.6 * lo).abs() < 1e-5,
            "{name}: bottom {lo} -> {lo2}"
        );
        assert!((hi2 - 0.6 * hi).abs() < 1e-5, "{name}: top {hi} -> {hi2}");
    }
    // The scanners still stand on the desk (desk top = scanner bottom = 0.6 m).
    assert!((after[0].2 - 0.6).abs() < 1e-5 && (after[1].1 - 0.6).abs() < 1e-5);
    assert!(
        (after[1].2 - 0.9).abs() < 1e-5,
        "scanner top 1.5 m -> 0.9 m"
    );
    // Nothing else moved.
    let others_after = fixed_items(&s);
    assert_eq!(others.len(), others_after.len());
    for ((n, a), (n2, b)) in others.iter().zip(&others_after) {
        assert_eq!(n, n2);
        assert_eq!((a.mins, a.maxs), (b.mins, b.maxs), "{n} moved");
    }
    // The point that was inside the taller scanner is free now.
    assert!(s.scene.intersecting(&probe, &at).is_empty());
}

#[test]
fn the_distance_to_the_nearest_obstacle() {
    let s = Scenario::by_name("unloading_lidar").expect("scenario");
    let ball = parry3d::shape::Ball::new(0.05);
    let at = |x: f32, y: f32, z: f32| {
        glamx::Pose3::from_parts(glamx::Vec3::new(x, y, z), glamx::Quat::IDENTITY)
    };
    // 1.5 m above the first scanner's top (z = 1.5): the scanner is the nearest.
    let d = s
        .scene
        .obstacle_distance(&ball, &at(-4.3, 4.0, 3.05))
        .expect("obstacles");
    assert!((d - 1.5).abs() < 1e-4, "{d}");
    // 2 m beside the desk's far side (y = 4.5), at its height.
    let d = s
        .scene
        .obstacle_distance(&ball, &at(-3.5, 6.55, 0.5))
        .expect("obstacles");
    assert!((d - 2.0).abs() < 1e-4, "{d}");
    // Touching is 0, and the truck, the ground and the environment do not count.
    let d = s
        .scene
        .obstacle_distance(&ball, &at(-3.5, 4.0, 0.5))
        .expect("obstacles");
    assert_eq!(d, 0.0);
    let free = Scenario::by_name("unloading_free").expect("scenario");
    assert_eq!(
        free.scene.obstacle_distance(&ball, &at(-3.8, 0.0, 1.35)),
        None
    );
}
