//! The hanging load below the boom tip: rope, hook and payload as parry shapes in the
//! tip's frame, either exactly as the simulation builds them or inflated to the
//! envelope of their swing, a downward margin and a safety distance.
//!
//! # The swing envelope
//! The load hangs from the tip as a pendulum: the rope (tip to hook, length `L`), the
//! hook ball (centre at depth `H = L + r_hook`), and the payload on its sling (centre at
//! depth `D = scenario.hang_m()`), level and keeping its heading. With the rope and the
//! sling within the swing angle `theta` of the vertical (`sin theta = margin / L`), a
//! point at depth `h` moves sideways by at most `h sin theta` and *up* by at most
//! `h (1 - cos theta)`; swinging never moves it down. So the swing inflates the load
//! sideways in proportion to depth and upwards a little.
//! - rope: the cone of half-angle `theta` from the tip down to depth `L`, dilated by
//!   the rope radius (a parry round cone);
//! - hook: the cylinder of radius `H sin theta` between depths `H cos theta` and `H`
//!   holding every swung centre, dilated by the hook radius (a round cylinder);
//! - payload: the column's bounding box (its length along the heading, its diameter
//!   across and up) swept by the displacement disc, a 16-gon circumscribing the circle
//!   of radius `D sin theta`, from no rise up to `D (1 - cos theta)` (a convex prism).
//!
//! # The downward margin
//! In execution the load hangs lower than the rigid model says (rope stretch, the long
//! column pitching on its sling, the tracker's vertical error), so the lowest parts,
//! hook and payload, are further swept straight down by `below_m`: the hook's cylinder
//! (a capsule when there is no swing) reaches `below_m` deeper, the payload's prism has
//! its floor `below_m` lower (with no swing and a positive margin the payload is that
//! prism with no sway: the column's bounding box, lengthened downwards). The rope ends
//! on the hook, whose extension covers what lies under it, and is not extended. The
//! envelope then holds the load swung by up to `theta` and lowered by up to `below_m`.
//!
//! Every part is further dilated by the safety distance. The envelope contains the load
//! at every such swing and drop (the module's tests check it on samples). The rope is
//! assumed taut and the sling (which has no collider in the simulation) is ignored.

use crane_core::Scenario;
use crane_core::geometry::z_axis_fix;
use glamx::{DVec3, Pose3, Quat, Vec3};
use parry3d::bounding_volume::Aabb;
use parry3d::shape::SharedShape;

/// Corners of the polygon that circumscribes the payload's displacement disc.
const DISC_SIDES: usize = 16;

/// One rigid part of the hanging load, placed relative to the boom tip.
#[derive(Clone)]
pub struct LoadPart {
    /// What the part is (`rope`, `hook`, `payload`).
    pub name: &'static str,
    /// Its shape.
    pub shape: SharedShape,
    /// Position of the shape's origin relative to the tip (m).
    pub offset: DVec3,
    /// Orientation of the shape in the world.
    pub rotation: Quat,
    /// Bounding box of the part with the tip at the origin (m).
    pub local_aabb: Aabb,
}

impl std::fmt::Debug for LoadPart {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LoadPart")
            .field("name", &self.name)
            .field("shape", &self.shape.shape_type())
            .field("offset", &self.offset)
            .finish()
    }
}

impl LoadPart {
    fn new(name: &'static str, shape: SharedShape, offset: DVec3, rotation: Quat) -> LoadPart {
        let local_aabb = shape.compute_aabb(&Pose3::from_parts(offset.as_vec3(), rotation));
        LoadPart {
            name,
            shape,
            offset,
            rotation,
            local_aabb,
        }
    }

    /// The part's pose with the boom tip at `tip` (m).
    pub fn pose_at(&self, tip: DVec3) -> Pose3 {
        Pose3::from_parts((tip + self.offset).as_vec3(), self.rotation)
    }

    /// The part's bounding box with the boom tip at `tip` (m).
    pub fn aabb_at(&self, tip: DVec3) -> Aabb {
        let t = tip.as_vec3();
        Aabb::new(self.local_aabb.mins + t, self.local_aabb.maxs + t)
    }

    /// The box bounding the part as the tip moves in a straight line from `a` to `b`.
    pub fn swept_aabb(&self, a: DVec3, b: DVec3) -> Aabb {
        let (p, q) = (a.as_vec3(), b.as_vec3());
        Aabb::new(
            self.local_aabb.mins + p.min(q),
            self.local_aabb.maxs + p.max(q),
        )
    }
}

/// Why the load's shapes could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LoadError {
    /// The swing angle is not below 90 degrees (margin not below the rope length).
    #[error("swing margin {margin_m} m is not below the rope length {rope_m} m")]
    Margin {
        /// The swing margin (m).
        margin_m: f64,
        /// The rope length (m).
        rope_m: f64,
    },
    /// The downward margin is negative or not finite.
    #[error("downward margin {below_m} m is not a non-negative number")]
    Below {
        /// The downward margin (m).
        below_m: f64,
    },
    /// parry could not build the payload's convex envelope.
    #[error("the payload's swing envelope is degenerate")]
    Degenerate,
}

/// The hanging load as shapes relative to the boom tip.
#[derive(Debug, Clone)]
pub struct LoadModel {
    /// Rope, hook and payload.
    pub parts: Vec<LoadPart>,
    /// The swing angle the shapes include (rad; 0 for the exact load).
    pub swing_angle_rad: f64,
    /// How far the hook and the payload are extended downwards (m; 0 for the exact
    /// load).
    pub below_m: f64,
    /// The dilation of every part beyond its swing envelope (m).
    pub safety_m: f64,
    /// Depth of the load's lowest point below the tip (m).
    pub bottom_depth_m: f64,
}

/// Dimensions of the load read from a scenario (m).
struct Dims {
    rope_m: f64,
    rope_radius_m: f64,
    hook_radius_m: f64,
    /// Depth of the hook centre below the tip.
    hook_depth_m: f64,
    /// Depth of the payload centre below the tip.
    payload_depth_m: f64,
    payload_half_length_m: f64,
    payload_radius_m: f64,
    yaw_rad: f64,
}

impl Dims {
    fn of(s: &Scenario) -> Dims {
        Dims {
            rope_m: s.rope.length_m,
            rope_radius_m: s.rope.radius_m,
            hook_radius_m: s.hook.radius_m,
            hook_depth_m: s.rope.length_m + s.hook.radius_m,
            payload_depth_m: s.hang_m(),
            payload_half_length_m: 0.5 * s.payload.length_m,
            payload_radius_m: s.payload.radius_m,
            yaw_rad: s.payload.yaw_rad,
        }
    }
}

impl LoadModel {
    /// The load exactly as the simulation builds its colliders: rope capsule, hook ball,
    /// payload cylinder, hanging straight, no margin.
    pub fn exact(scenario: &Scenario) -> LoadModel {
        let d = Dims::of(scenario);
        LoadModel {
            parts: vec![
                rope_part(&d, 0.0, 0.0),
                hook_part(&d, 0.0, 0.0, 0.0),
                payload_exact(&d, 0.0),
            ],
            swing_angle_rad: 0.0,
            below_m: 0.0,
            safety_m: 0.0,
            bottom_depth_m: d.payload_depth_m + d.payload_radius_m,
        }
    }

    /// The envelope of the load swinging so that the hook moves sideways by up to
    /// `swing_margin_m`, its hook and payload extended downwards by `below_m`, dilated
    /// by `safety_m` (all m). With no margins it is the exact load dilated by `safety_m`.
    pub fn envelope(
        scenario: &Scenario,
        swing_margin_m: f64,
        below_m: f64,
        safety_m: f64,
    ) -> Result<LoadModel, LoadError> {
        let rope_m = scenario.rope.length_m;
        if !(swing_margin_m >= 0.0 && swing_margin_m < rope_m) {
            return Err(LoadError::Margin {
                margin_m: swing_margin_m,
                rope_m,
            });
        }
        if !(below_m >= 0.0 && below_m.is_finite()) {
            return Err(LoadError::Below { below_m });
        }
        Self::build(
            scenario,
            (swing_margin_m / rope_m).asin(),
            below_m,
            safety_m,
        )
    }

    fn build(
        scenario: &Scenario,
        theta: f64,
        below_m: f64,
        safety_m: f64,
    ) -> Result<LoadModel, LoadError> {
        let d = Dims::of(scenario);
        let payload = if theta == 0.0 && below_m == 0.0 {
            payload_exact(&d, safety_m)
        } else {
            payload_swung(&d, theta, below_m, safety_m)?
        };
        let parts = vec![
            rope_part(&d, theta, safety_m),
            hook_part(&d, theta, below_m, safety_m),
            payload,
        ];
        Ok(LoadModel {
            parts,
            swing_angle_rad: theta,
            below_m,
            safety_m,
            bottom_depth_m: d.payload_depth_m + d.payload_radius_m + below_m + safety_m,
        })
    }
}

fn rope_part(d: &Dims, theta: f64, safety: f64) -> LoadPart {
    let r = d.rope_radius_m;
    let l = d.rope_m;
    if theta == 0.0 {
        // The simulation's link capsules span exactly from the tip to the hook's top.
        let a = Vec3::new(0.0, 0.0, -r as f32);
        let b = Vec3::new(0.0, 0.0, -(l - r).max(r) as f32);
        let shape = SharedShape::capsule(a, b, (r + safety) as f32);
        return LoadPart::new("rope", shape, DVec3::ZERO, Quat::IDENTITY);
    }
    // parry's cone: apex at +y, base at -y; turned so the apex is at the tip.
    let shape = SharedShape::round_cone(
        (0.5 * l) as f32,
        (l * theta.tan()) as f32,
        (r + safety) as f32,
    );
    LoadPart::new("rope", shape, DVec3::new(0.0, 0.0, -0.5 * l), z_axis_fix())
}

fn hook_part(d: &Dims, theta: f64, below: f64, safety: f64) -> LoadPart {
    let h = d.hook_depth_m;
    let radius = (d.hook_radius_m + safety) as f32;
    if theta == 0.0 {
        if below == 0.0 {
            let shape = SharedShape::ball(radius);
            return LoadPart::new("hook", shape, DVec3::new(0.0, 0.0, -h), Quat::IDENTITY);
        }
        // The ball swept straight down.
        let a = Vec3::new(0.0, 0.0, -h as f32);
        let b = Vec3::new(0.0, 0.0, -(h + below) as f32);
        let shape = SharedShape::capsule(a, b, radius);
        return LoadPart::new("hook", shape, DVec3::ZERO, Quat::IDENTITY);
    }
    let (s, c) = theta.sin_cos();
    let (top, bottom) = (h * c, h + below);
    let shape = SharedShape::round_cylinder((0.5 * (bottom - top)) as f32, (h * s) as f32, radius);
    let centre = DVec3::new(0.0, 0.0, -0.5 * (top + bottom));
    LoadPart::new("hook", shape, centre, z_axis_fix())
}

/// The payload column hanging straight, dilated by `safety`.
fn payload_exact(d: &Dims, safety: f64) -> LoadPart {
    let centre = DVec3::new(0.0, 0.0, -d.payload_depth_m);
    // parry's cylinder axis is y; the column lies along its heading.
    let rot = Quat::from_rotation_z((d.yaw_rad - std::f64::consts::FRAC_PI_2) as f32);
    let (hl, r) = (d.payload_half_length_m as f32, d.payload_radius_m as f32);
    let shape = if safety > 0.0 {
        SharedShape::round_cylinder(hl, r, safety as f32)
    } else {
        SharedShape::cylinder(hl, r)
    };
    LoadPart::new("payload", shape, centre, rot)
}

/// The payload's swing prism, its floor lowered by `below`, dilated by `safety`.
fn payload_swung(d: &Dims, theta: f64, below: f64, safety: f64) -> Result<LoadPart, LoadError> {
    let centre = DVec3::new(0.0, 0.0, -d.payload_depth_m);
    let points = payload_prism_points(d, theta, below);
    let shape = if safety > 0.0 {
        SharedShape::round_convex_hull(&points, safety as f32)
    } else {
        SharedShape::convex_hull(&points)
    }
    .ok_or(LoadError::Degenerate)?;
    Ok(LoadPart::new("payload", shape, centre, Quat::IDENTITY))
}

/// Vertices of the payload's swing prism, relative to the payload centre (world axes):
/// the column's bounding box swept by the displacement disc (a single point with no
/// swing), from `below` under the column up to the swing's rise over it.
fn payload_prism_points(d: &Dims, theta: f64, below: f64) -> Vec<Vec3> {
    let dd = d.payload_depth_m;
    let sway = dd * theta.sin() / (std::f64::consts::PI / DISC_SIDES as f64).cos();
    let rise = dd * (1.0 - theta.cos());
    let sides = if theta > 0.0 { DISC_SIDES } else { 1 };
    let (sy, cy) = d.yaw_rad.sin_cos();
    let (hl, r) = (d.payload_half_length_m, d.payload_radius_m);
    let mut points = Vec::with_capacity(4 * sides * 2);
    for (u, v) in [(hl, r), (hl, -r), (-hl, r), (-hl, -r)] {
        let corner = (u * cy - v * sy, u * sy + v * cy);
        for j in 0..sides {
            let a = std::f64::consts::TAU * j as f64 / DISC_SIDES as f64;
            let x = corner.0 + sway * a.cos();
            let y = corner.1 + sway * a.sin();
            for z in [-r - below, r + rise] {
                points.push(Vec3::new(x as f32, y as f32, z as f32));
            }
        }
    }
    points
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d::query::PointQuery;

    fn scenario() -> Scenario {
        Scenario::by_name("loading_fence").expect("scenario")
    }

    /// Surface points of the exact load swung by `theta` towards azimuth `phi`, with
    /// the tip at the origin: rope and sling at the same angle, payload level.
    fn swung_points(s: &Scenario, theta: f64, phi: f64) -> Vec<Vec3> {
        let exact = LoadModel::exact(s);
        let dir = DVec3::new(
            theta.sin() * phi.cos(),
            theta.sin() * phi.sin(),
            -theta.cos(),
        );
        let mut out = Vec::new();
        for part in &exact.parts {
            // The rope turns about the tip; hook and payload move with their centres.
            let (offset, rot) = if part.name == "rope" {
                let q = glamx::DQuat::from_rotation_arc(DVec3::NEG_Z, dir);
                (DVec3::ZERO, Some(q))
            } else {
                let depth = -part.offset.z;
                (dir * depth - part.offset, None)
            };
            let aabb = part.shape.compute_local_aabb();
            let pose = Pose3::from_parts(part.offset.as_vec3(), part.rotation);
            // Points on the shape's boundary: project a cloud of box points onto it.
            for i in 0..6 {
                for j in 0..6 {
                    for k in 0..6 {
                        let t = Vec3::new(i as f32 / 5.0, j as f32 / 5.0, k as f32 / 5.0);
                        let local = aabb.mins + (aabb.maxs - aabb.mins) * t;
                        let p = part.shape.project_local_point(local, true).point;
                        let world = pose.transform_point(p).as_dvec3();
                        let moved = match rot {
                            Some(q) => q * world,
                            None => world + offset,
                        };
                        out.push(moved.as_vec3());
                    }
                }
            }
        }
        out
    }

    /// Whether `p` is within `tol` of `part` (tip at the origin). parry projects points
    /// on round shapes iteratively (GJK), which may err by millimetres near the
    /// surface; the distance to the inner shape (exact for cones and cylinders) against
    /// the border radius is the exact test.
    fn contains(part: &LoadPart, p: Vec3, tol: f32) -> bool {
        let pose = part.pose_at(DVec3::ZERO);
        let shape = part.shape.as_ref();
        let (d, border) = if let Some(r) = shape.as_round_cone() {
            (
                r.inner_shape.distance_to_point(&pose, p, true),
                r.border_radius,
            )
        } else if let Some(r) = shape.as_round_cylinder() {
            (
                r.inner_shape.distance_to_point(&pose, p, true),
                r.border_radius,
            )
        } else if let Some(r) = shape.as_round_convex_polyhedron() {
            (
                r.inner_shape.distance_to_point(&pose, p, true),
                r.border_radius,
            )
        } else {
            (shape.distance_to_point(&pose, p, true), 0.0)
        };
        d <= border + tol
    }

    /// Whether every sampled swing up to the envelope's angle, lowered by 0, half and
    /// all of its downward margin, is inside the envelope.
    fn holds_every_swing_and_drop(s: &Scenario, env: &LoadModel) {
        let theta_max = env.swing_angle_rad;
        for ti in 0..=4 {
            let theta = theta_max * f64::from(ti) / 4.0;
            for pi in 0..12 {
                let phi = std::f64::consts::TAU * f64::from(pi) / 12.0 + 0.1;
                for p in swung_points(s, theta, phi) {
                    for drop in [0.0, 0.5, 1.0] {
                        let q = p - Vec3::Z * (drop * env.below_m) as f32;
                        let inside = env.parts.iter().any(|part| contains(part, q, 1e-4));
                        assert!(
                            inside,
                            "theta {theta} phi {phi} drop {drop}: {q} outside the envelope"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn the_envelope_holds_every_swing_up_to_the_margin() {
        let s = scenario();
        let margin = s.rope.length_m * s.limits.theta_thr_rad().sin();
        let env = LoadModel::envelope(&s, margin, 0.0, 0.0).expect("envelope");
        holds_every_swing_and_drop(&s, &env);
    }

    #[test]
    fn the_envelope_holds_every_swing_and_drop_within_the_margins() {
        let s = scenario();
        let margin = s.rope.length_m * s.limits.theta_thr_rad().sin();
        for below in [0.3, 0.8] {
            let env = LoadModel::envelope(&s, margin, below, 0.0).expect("envelope");
            holds_every_swing_and_drop(&s, &env);
        }
        // No swing, only the drop: the hook's capsule and the payload's box.
        let env = LoadModel::envelope(&s, 0.0, 0.3, 0.0).expect("envelope");
        holds_every_swing_and_drop(&s, &env);
    }

    #[test]
    fn a_larger_swing_leaves_the_envelope() {
        let s = scenario();
        let margin = 0.5;
        let env = LoadModel::envelope(&s, margin, 0.3, 0.0).expect("envelope");
        // Swung to twice the angle, the payload's far end is outside.
        let points = swung_points(&s, 2.0 * env.swing_angle_rad, 0.3);
        let outside = points
            .iter()
            .any(|p| !env.parts.iter().any(|part| contains(part, *p, 0.0)));
        assert!(outside);
    }

    fn low(m: &LoadModel) -> f32 {
        m.parts
            .iter()
            .map(|p| p.local_aabb.mins.z)
            .fold(f32::INFINITY, f32::min)
    }

    #[test]
    fn the_envelope_reaches_below_the_hanging_load_by_the_downward_margin_only() {
        let s = scenario();
        let exact = LoadModel::exact(&s);
        assert!((f64::from(-low(&exact)) - exact.bottom_depth_m).abs() < 1e-5);
        for below in [0.0, 0.3] {
            for margin in [0.0, 1.0] {
                let env = LoadModel::envelope(&s, margin, below, 0.0).expect("envelope");
                let drop = f64::from(low(&exact) - low(&env));
                assert!((drop - below).abs() < 1e-4, "{margin} {below}: {drop}");
                assert!((f64::from(-low(&env)) - env.bottom_depth_m).abs() < 1e-4);
            }
        }
        // The hook reaches down by the margin too.
        let env = LoadModel::envelope(&s, 1.0, 0.3, 0.0).expect("envelope");
        let hook = |m: &LoadModel| m.parts[1].local_aabb.mins.z;
        assert!((f64::from(hook(&exact) - hook(&env)) - 0.3).abs() < 1e-4);
        // Lowered by more than the margin, the payload's bottom is outside.
        let q = Vec3::new(0.0, 0.0, low(&exact) - 0.31);
        assert!(!env.parts.iter().any(|part| contains(part, q, 0.0)));
    }

    #[test]
    fn bad_margins_are_refused() {
        let s = scenario();
        assert!(LoadModel::envelope(&s, s.rope.length_m, 0.0, 0.0).is_err());
        assert!(LoadModel::envelope(&s, -0.1, 0.0, 0.0).is_err());
        assert!(LoadModel::envelope(&s, 0.5, -0.1, 0.0).is_err());
        assert!(LoadModel::envelope(&s, 0.5, f64::NAN, 0.0).is_err());
    }
}
