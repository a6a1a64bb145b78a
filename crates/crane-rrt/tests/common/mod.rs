//! An independent path checker for the tests: it rebuilds the hanging load from the
//! scenario (rope capsule, hook ball, payload cylinder, as crane-sim builds them),
//! swings it as a rigid pendulum, and tests it against every scene item in a plain
//! loop (no BVH, no shape cast, nothing from crane-rrt) at 1 cm steps.

#![allow(dead_code)]

use std::sync::Arc;

use crane_core::{DVec3, Scenario};
use glamx::{Pose3, Quat};
use parry3d::bounding_volume::{Aabb, BoundingVolume};
use parry3d::query;
use parry3d::shape::{Ball, Capsule, Shape, SharedShape};

/// Step of the re-check along a path (m).
pub const STEP_M: f64 = 0.01;

/// Azimuths at which the load is swung at each step.
const AZIMUTHS: usize = 8;

/// The scene items with their boxes (None for the unbounded ground).
pub struct Checker {
    pub scenario: Arc<Scenario>,
    items: Vec<(String, SharedShape, Pose3, Option<Aabb>)>,
    payload: SharedShape,
}

/// A placed load part.
struct Placed {
    shape: Box<dyn Shape>,
    pose: Pose3,
}

impl Checker {
    pub fn new(scenario: Arc<Scenario>) -> Checker {
        let items = scenario
            .scene
            .items
            .iter()
            .map(|i| {
                let aabb = i.shape.compute_aabb(&i.pose);
                let e = aabb.maxs - aabb.mins;
                let bounded = e.is_finite() && e.max_element() < 1.0e6;
                (
                    i.name.clone(),
                    i.shape.clone(),
                    i.pose,
                    bounded.then_some(aabb),
                )
            })
            .collect();
        let payload = scenario.payload.shape();
        Checker {
            scenario,
            items,
            payload,
        }
    }

    /// The load with the tip at `tip`, rope and sling at angle `theta` towards `phi`.
    fn load(&self, tip: DVec3, theta: f64, phi: f64) -> Vec<Placed> {
        let s = &self.scenario;
        let dir = DVec3::new(
            theta.sin() * phi.cos(),
            theta.sin() * phi.sin(),
            -theta.cos(),
        );
        let r = s.rope.radius_m;
        let a = (tip + dir * r).as_vec3();
        let b = (tip + dir * (s.rope.length_m - r)).as_vec3();
        let hook = tip + dir * (s.rope.length_m + s.hook.radius_m);
        let centre = tip + dir * s.hang_m();
        vec![
            Placed {
                shape: Box::new(Capsule::new(a, b, r as f32)),
                pose: Pose3::IDENTITY,
            },
            Placed {
                shape: Box::new(Ball::new(s.hook.radius_m as f32)),
                pose: Pose3::from_parts(hook.as_vec3(), Quat::IDENTITY),
            },
            Placed {
                shape: self.payload.clone_dyn(),
                pose: s.payload.pose_at(centre, s.payload.yaw_rad),
            },
        ]
    }

    /// The first item the load at `tip` swung by (`theta`, `phi`) intersects, `skip`
    /// excepted.
    pub fn hit(&self, tip: DVec3, theta: f64, phi: f64, skip: Option<&str>) -> Option<String> {
        for part in self.load(tip, theta, phi) {
            let aabb = part.shape.compute_aabb(&part.pose);
            for (name, shape, pose, item_aabb) in &self.items {
                if Some(name.as_str()) == skip {
                    continue;
                }
                if item_aabb.is_some_and(|b| !b.intersects(&aabb)) {
                    continue;
                }
                let hit =
                    query::intersection_test(&part.pose, part.shape.as_ref(), pose, shape.as_ref())
                        .map_or(true, |r| r.intersecting);
                if hit {
                    return Some(name.clone());
                }
            }
        }
        None
    }

    /// Checks a path from the resting start: the first segment is the vertical lift
    /// (start surface allowed, no swing); a last segment that goes straight down is the
    /// final descent onto the goal (hanging straight, everything counts); the rest must
    /// be clear with the load hanging straight and swung by `theta` in every direction,
    /// and so must the load lowered by `below_m` (the downward margin); every point
    /// within the reach.
    pub fn check_path(&self, waypoints: &[DVec3], theta: f64, below_m: f64) -> Result<(), String> {
        let s = &self.scenario;
        if waypoints.len() < 2 {
            return Err("fewer than two waypoints".into());
        }
        let lift = waypoints[1] - waypoints[0];
        if lift.x.abs() > 1e-9 || lift.y.abs() > 1e-9 || lift.z <= 0.0 {
            return Err(format!("the first segment {lift} is not a vertical lift"));
        }
        let segments = waypoints.len() - 1;
        let last = waypoints[segments] - waypoints[segments - 1];
        let descent = segments >= 2 && last.x.abs() < 1e-9 && last.y.abs() < 1e-9 && last.z < 0.0;
        for (k, w) in waypoints.windows(2).enumerate() {
            let n = (w[0].distance(w[1]) / STEP_M).ceil().max(1.0) as usize;
            for i in 0..=n {
                let p = w[0].lerp(w[1], i as f64 / n as f64);
                if !s.crane.reachable(p) {
                    return Err(format!("segment {k}: {p} is outside the reach"));
                }
                if k == 0 {
                    if let Some(hit) = self.hit(p, 0.0, 0.0, Some(&s.start_surface.0)) {
                        return Err(format!("lift: the load at tip {p} hits `{hit}`"));
                    }
                    continue;
                }
                if descent && k + 1 == segments {
                    if let Some(hit) = self.hit(p, 0.0, 0.0, None) {
                        return Err(format!("descent: the load at tip {p} hits `{hit}`"));
                    }
                    continue;
                }
                self.check_point(p, theta)
                    .map_err(|e| format!("segment {k}: {e}"))?;
                if below_m > 0.0 {
                    self.check_point(p - DVec3::Z * below_m, theta)
                        .map_err(|e| format!("segment {k}, lowered by {below_m} m: {e}"))?;
                }
            }
        }
        Ok(())
    }

    fn check_point(&self, p: DVec3, theta: f64) -> Result<(), String> {
        if let Some(hit) = self.hit(p, 0.0, 0.0, None) {
            return Err(format!("the load at tip {p} hits `{hit}`"));
        }
        if theta > 0.0 {
            for j in 0..AZIMUTHS {
                let phi = std::f64::consts::TAU * j as f64 / AZIMUTHS as f64;
                if let Some(hit) = self.hit(p, theta, phi, None) {
                    return Err(format!(
                        "the load at tip {p} swung {:.1} deg towards {:.0} deg hits `{hit}`",
                        theta.to_degrees(),
                        phi.to_degrees()
                    ));
                }
            }
        }
        Ok(())
    }

    /// The swing angle of the default margin (rope length times sin theta_thr).
    pub fn default_swing(&self) -> f64 {
        self.scenario.limits.theta_thr_rad()
    }
}

/// The operator's path: lift by `lift_m`, straight up to `height_m`, across, down to
/// `descent_m` over the goal, the final descent to the goal.
pub fn operator_path(
    s: &Scenario,
    target: DVec3,
    lift_m: f64,
    height_m: f64,
    descent_m: f64,
) -> Vec<DVec3> {
    let rest = s.tip_for(s.payload.start);
    let goal = s.tip_for(target);
    vec![
        rest,
        rest + DVec3::Z * lift_m,
        DVec3::new(rest.x, rest.y, height_m),
        DVec3::new(goal.x, goal.y, height_m),
        goal + DVec3::Z * descent_m,
        goal,
    ]
}

/// Length of a polyline (m).
pub fn length(points: &[DVec3]) -> f64 {
    points.windows(2).map(|w| w[0].distance(w[1])).sum()
}
