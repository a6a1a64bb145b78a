//! Validity of states and motions: the load's envelope against the scene with parry,
//! the tip against the reach. [`ValidityChecker`] holds what is built once per
//! scenario; [`SpaceInformation`] wraps it for one search and counts the checks.
//!
//! - A state (tip position) is valid when it is within the reach and no part of the
//!   load's swing envelope intersects any scene item (`intersection_test`).
//! - A motion (straight edge) is valid when it stays within the reach
//!   ([`crate::space::ReachModel::segment_inside`]) and no part of the envelope, swept
//!   along the edge, touches any item: the load only translates with the tip, so
//!   parry's linear shape cast (`cast_shapes`) is an exact swept test. Nothing is
//!   sampled: an obstacle of any thickness is found.
//! - Candidates come from the scene's BVH, queried with the part's (swept) box; the
//!   unbounded ground half-space is always tested.
//! - The crane's column, boom and extension at the state's inverse-kinematics pose must
//!   keep the boom safety distance from obstacles and environment, at states and along
//!   edges ([`crate::boom`]).

use crane_core::Scenario;
use glamx::{DVec3, Vec3};
use parry3d::bounding_volume::BoundingVolume;
use parry3d::query::{self, ShapeCastOptions};
use parry3d::shape::HalfSpace;
use rand_chacha::ChaCha8Rng;

use crate::boom::{BoomContact, BoomModel};
use crate::load::{LoadError, LoadModel, LoadPart};
use crate::scene::{Obstacle, SceneIndex};
use crate::space::{JointSpace, TipSpace};

/// Why a validity checker could not be built for a scenario.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SetupError {
    /// The load's envelope could not be built.
    #[error("load envelope: {0}")]
    Load(#[from] LoadError),
    /// parry has no query for a pair of shapes of the load and the scene.
    #[error("parry does not support the query between the load's {part} and `{item}`")]
    Unsupported {
        /// The load part.
        part: &'static str,
        /// The scene item.
        item: String,
    },
}

/// What is built once per scenario: the indexed scene, the load's envelope and exact
/// shapes, and the state space.
#[derive(Debug, Clone)]
pub struct ValidityChecker {
    /// The scene with its BVH.
    pub scene: SceneIndex,
    /// The swing envelope extended downwards by the downward margin and dilated by the
    /// safety distance: what states and motions avoid.
    pub envelope: LoadModel,
    /// The swing envelope dilated by the safety distance, without the downward margin:
    /// what the goal state avoids (the payload hovers over its support there).
    pub swing: LoadModel,
    /// The exact load dilated by the safety distance: what the final descent to the
    /// goal avoids.
    pub guarded: LoadModel,
    /// The load as the simulation builds it: for the lift off the start surface and for
    /// clearance.
    pub exact: LoadModel,
    /// The crane's moving parts, checked against obstacles, environment and the load;
    /// `None` when the crane is not checked.
    pub boom: Option<BoomModel>,
    /// The reach and the sampling box.
    pub space: TipSpace,
    /// Edges may leave the reach by less than this (m).
    pub reach_tolerance_m: f64,
}

fn cast_options() -> ShapeCastOptions {
    ShapeCastOptions {
        max_time_of_impact: 1.0,
        target_distance: 0.0,
        stop_at_penetration: true,
        compute_impact_geometry_on_penetration: false,
    }
}

impl ValidityChecker {
    /// Builds the checker for `scenario` with a swing margin, a downward margin, the
    /// load's and the crane's safety distances (m).
    pub fn new(
        scenario: &Scenario,
        margins: Margins,
        reach_tolerance_m: f64,
    ) -> Result<ValidityChecker, SetupError> {
        let Margins {
            swing_m: swing_margin_m,
            below_m,
            safety_m,
            boom_safety_m,
        } = margins;
        let scene = SceneIndex::new(&scenario.scene);
        let envelope = LoadModel::envelope(scenario, swing_margin_m, below_m, safety_m)?;
        let swing = LoadModel::envelope(scenario, swing_margin_m, 0.0, safety_m)?;
        let guarded = LoadModel::envelope(scenario, 0.0, 0.0, safety_m)?;
        let exact = LoadModel::exact(scenario);
        let boom = boom_safety_m.map(|m| BoomModel::new(&scenario.crane, &scene, &guarded, m));
        let floor = ground_height(&scene) + envelope.bottom_depth_m;
        let space = TipSpace::new(&scenario.crane, floor);
        let checker = ValidityChecker {
            scene,
            envelope,
            swing,
            guarded,
            exact,
            boom,
            space,
            reach_tolerance_m,
        };
        checker.probe_support()?;
        Ok(checker)
    }

    /// Checks that parry's default dispatcher has intersection, distance and shape-cast
    /// queries for every pair of load part and item (the pairs its dispatch supports:
    /// support-map shapes against support maps, half-spaces and composite shapes such
    /// as triangle meshes), so that an unsupported pair is an error now rather than a
    /// wrong answer later.
    fn probe_support(&self) -> Result<(), SetupError> {
        for model in [&self.envelope, &self.swing, &self.guarded, &self.exact] {
            for part in &model.parts {
                for o in &self.scene.obstacles {
                    let item = o.shape.as_ref();
                    let item_ok = item.as_support_map().is_some()
                        || item.as_shape::<HalfSpace>().is_some()
                        || item.as_composite_shape().is_some();
                    if part.shape.as_support_map().is_none() || !item_ok {
                        return Err(SetupError::Unsupported {
                            part: part.name,
                            item: o.name.clone(),
                        });
                    }
                }
            }
        }
        Ok(())
    }

    /// The first item (by the BVH's order) that `model` at `tip` intersects, the item
    /// `skip` excepted.
    pub fn collision_at(&self, model: &LoadModel, tip: DVec3, skip: Option<u32>) -> Option<u32> {
        model
            .parts
            .iter()
            .find_map(|part| self.part_collision(part, tip, skip))
    }

    fn part_collision(&self, part: &LoadPart, tip: DVec3, skip: Option<u32>) -> Option<u32> {
        let pose = part.pose_at(tip);
        let aabb = part.aabb_at(tip);
        let mut hit = None;
        self.scene.any_candidate(&aabb, |id| {
            if Some(id) == skip {
                return false;
            }
            let o = &self.scene.obstacles[id as usize];
            let touching =
                query::intersection_test(&pose, part.shape.as_ref(), &o.pose, o.shape.as_ref())
                    .map_or(true, |r| r.intersecting);
            if touching {
                hit = Some(id);
            }
            touching
        });
        hit
    }

    /// The first item that `model` touches as the tip moves straight from `a` to `b`
    /// (an exact swept test), the item `skip` excepted.
    pub fn swept_collision(
        &self,
        model: &LoadModel,
        a: DVec3,
        b: DVec3,
        skip: Option<u32>,
    ) -> Option<u32> {
        model
            .parts
            .iter()
            .find_map(|part| self.part_swept_collision(part, a, b, skip))
    }

    fn part_swept_collision(
        &self,
        part: &LoadPart,
        a: DVec3,
        b: DVec3,
        skip: Option<u32>,
    ) -> Option<u32> {
        let pose = part.pose_at(a);
        let vel = (b - a).as_vec3();
        let aabb = part.swept_aabb(a, b);
        let mut hit = None;
        self.scene.any_candidate(&aabb, |id| {
            if Some(id) == skip {
                return false;
            }
            let o = &self.scene.obstacles[id as usize];
            let touching = query::cast_shapes(
                &pose,
                vel,
                part.shape.as_ref(),
                &o.pose,
                Vec3::ZERO,
                o.shape.as_ref(),
                cast_options(),
            )
            .map_or(true, |h| h.is_some());
            if touching {
                hit = Some(id);
            }
            touching
        });
        hit
    }

    /// Whether the tip at `tip` is a valid state: within the reach, the envelope (swing
    /// and downward margins) clear, the crane's structure clear.
    pub fn state_valid(&self, tip: DVec3) -> bool {
        self.space.reach.contains(tip)
            && self.collision_at(&self.envelope, tip, None).is_none()
            && self.boom_contact_at(tip).is_none()
    }

    /// Whether the straight motion from `a` to `b` is valid: within the reach all along,
    /// the envelope swept along it clear of everything, the crane's structure clear.
    pub fn motion_valid(&self, a: DVec3, b: DVec3) -> bool {
        self.space
            .reach
            .segment_inside(a, b, self.reach_tolerance_m)
            && self.swept_collision(&self.envelope, a, b, None).is_none()
            && self.boom_contact(a, b).is_none()
    }

    /// Where the crane's structure comes within its safety distance of an item as the
    /// tip moves straight from `a` to `b`.
    pub fn boom_contact(&self, a: DVec3, b: DVec3) -> Option<BoomContact> {
        self.boom.as_ref()?.swept_contact(&self.scene, a, b)
    }

    /// Whether the joint-space state `x` of `js` is valid: within the joint limits, the
    /// envelope at its tip clear, the crane's structure clear.
    pub fn joint_state_valid(&self, js: &JointSpace, x: DVec3) -> bool {
        if !js.in_box(x) {
            return false;
        }
        let q = js.joints(x);
        self.collision_at(&self.envelope, js.tip(x), None).is_none()
            && self
                .boom
                .as_ref()
                .is_none_or(|b| b.contact_at_joints(&self.scene, &q).is_none())
    }

    /// Whether the joint-space edge from `a` to `b` of `js` is valid: the envelope swept
    /// along its chords clear of everything, the crane's structure clear as the joints
    /// move (the box is convex: the edge stays within the joint limits).
    pub fn joint_motion_valid(&self, js: &JointSpace, a: DVec3, b: DVec3) -> bool {
        let n = js.chords(a, b);
        let mut from = js.tip(a);
        for k in 1..=n {
            let to = js.tip(a.lerp(b, k as f64 / n as f64));
            if self
                .swept_collision(&self.envelope, from, to, None)
                .is_some()
            {
                return false;
            }
            from = to;
        }
        let Some(boom) = self.boom.as_ref() else {
            return true;
        };
        let (qa, qb) = (js.joints(a), js.joints(b));
        let length = js.tip_length_bound(&qa, &qb);
        boom.swept_contact_joints(&self.scene, &qa, &qb, length)
            .is_none()
    }

    /// Where the crane's structure is within its safety distance of an item with the tip
    /// at `tip`.
    pub fn boom_contact_at(&self, tip: DVec3) -> Option<BoomContact> {
        self.boom.as_ref()?.contact_at(&self.scene, tip)
    }

    /// Distance from `model` at `tip` to the nearest item, `skip` excepted; items
    /// farther than `bound_m` may be reported as `bound_m` (m).
    pub fn clearance(&self, model: &LoadModel, tip: DVec3, skip: Option<u32>, bound_m: f64) -> f64 {
        let mut best = bound_m;
        for part in &model.parts {
            let pose = part.pose_at(tip);
            let probe = part.aabb_at(tip).loosened(best.min(1.0e5) as f32);
            self.scene.any_candidate(&probe, |id| {
                if Some(id) != skip {
                    let o: &Obstacle = &self.scene.obstacles[id as usize];
                    if let Ok(d) =
                        query::distance(&pose, part.shape.as_ref(), &o.pose, o.shape.as_ref())
                    {
                        best = best.min(f64::from(d.distance));
                    }
                }
                false
            });
        }
        best
    }

    /// How far `model` at `tip` reaches into item `id`: the largest penetration depth
    /// over its parts, 0 where they only touch (m).
    pub fn depth(&self, model: &LoadModel, tip: DVec3, id: u32) -> f64 {
        let o = &self.scene.obstacles[id as usize];
        model
            .parts
            .iter()
            .filter_map(|part| {
                let pose = part.pose_at(tip);
                query::contact(&pose, part.shape.as_ref(), &o.pose, o.shape.as_ref(), 0.0)
                    .ok()
                    .flatten()
                    .map(|c| f64::from(-c.dist).max(0.0))
            })
            .fold(0.0, f64::max)
    }

    /// The name of item `id`.
    pub fn name(&self, id: u32) -> &str {
        &self.scene.obstacles[id as usize].name
    }
}

/// Height of the highest upward-facing half-space (the ground plane), or minus infinity.
fn ground_height(scene: &SceneIndex) -> f64 {
    scene
        .unbounded()
        .iter()
        .filter_map(|&id| {
            let o = &scene.obstacles[id as usize];
            let hs = o.shape.as_shape::<HalfSpace>()?;
            let n = o.pose.rotation * hs.normal;
            (n.z > 0.999).then(|| f64::from(o.pose.translation.z))
        })
        .fold(f64::NEG_INFINITY, f64::max)
}

/// The distances a [`ValidityChecker`] keeps (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Margins {
    /// Sideways inflation of the load for its swing, at the payload's depth.
    pub swing_m: f64,
    /// Downward extension of the hook and payload.
    pub below_m: f64,
    /// Distance kept between the inflated load and every item.
    pub safety_m: f64,
    /// Distance kept between the crane's structure and obstacles, environment and the
    /// load; `None` to leave the crane unchecked.
    pub boom_safety_m: Option<f64>,
}

/// The coordinates a search runs in.
#[derive(Debug, Clone, Copy)]
pub enum Coordinates<'a> {
    /// Boom-tip positions ([`TipSpace`]).
    Tip,
    /// Scaled joint positions ([`JointSpace`]).
    Joint(&'a JointSpace),
}

/// A [`ValidityChecker`] for one search in its coordinates, counting the checks made.
#[derive(Debug)]
pub struct SpaceInformation<'a> {
    /// The checker.
    pub checker: &'a ValidityChecker,
    /// What the search's states are.
    pub coords: Coordinates<'a>,
    /// State validity checks made.
    pub state_checks: u64,
    /// Motion validity checks made.
    pub motion_checks: u64,
}

impl<'a> SpaceInformation<'a> {
    /// Wraps `checker` for states in `coords`, with zeroed counters.
    pub fn new(checker: &'a ValidityChecker, coords: Coordinates<'a>) -> SpaceInformation<'a> {
        SpaceInformation {
            checker,
            coords,
            state_checks: 0,
            motion_checks: 0,
        }
    }

    /// Whether state `x` is valid, counted.
    pub fn state_valid(&mut self, x: DVec3) -> bool {
        self.state_checks += 1;
        match self.coords {
            Coordinates::Tip => self.checker.state_valid(x),
            Coordinates::Joint(js) => self.checker.joint_state_valid(js, x),
        }
    }

    /// Whether the straight motion from `a` to `b` is valid, counted.
    pub fn motion_valid(&mut self, a: DVec3, b: DVec3) -> bool {
        self.motion_checks += 1;
        match self.coords {
            Coordinates::Tip => self.checker.motion_valid(a, b),
            Coordinates::Joint(js) => self.checker.joint_motion_valid(js, a, b),
        }
    }

    /// A uniform draw from the space, or `None` after repeated rejections.
    pub fn sample_uniform(&self, rng: &mut ChaCha8Rng) -> Option<DVec3> {
        match self.coords {
            Coordinates::Tip => self.checker.space.sample_uniform(rng),
            Coordinates::Joint(js) => js.sample_uniform(rng),
        }
    }

    /// Whether `x` lies within the space's bounds (the informed set's draws are kept
    /// where it does).
    pub fn within_bounds(&self, x: DVec3) -> bool {
        match self.coords {
            Coordinates::Tip => {
                let space = &self.checker.space;
                space.in_box(x) && space.reach.contains(x)
            }
            Coordinates::Joint(js) => js.in_box(x) && js.tip(x).z >= js.floor_z_m,
        }
    }

    /// The tip at state `x`.
    pub fn tip(&self, x: DVec3) -> DVec3 {
        match self.coords {
            Coordinates::Tip => x,
            Coordinates::Joint(js) => js.tip(x),
        }
    }

    /// Appends the tip waypoints of the edge from `a` to `b`, `b`'s included and `a`'s
    /// not: `b` itself for a tip edge, the chords' ends for a joint edge.
    pub fn edge_tips(&self, a: DVec3, b: DVec3, out: &mut Vec<DVec3>) {
        match self.coords {
            Coordinates::Tip => out.push(b),
            Coordinates::Joint(js) => js.edge_tips(a, b, out),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn checker() -> ValidityChecker {
        let s = Scenario::by_name("loading_fence").expect("scenario");
        let margin = s.rope.length_m * s.limits.theta_thr_rad().sin();
        let margins = Margins {
            swing_m: margin,
            below_m: 0.3,
            safety_m: 0.02,
            boom_safety_m: Some(0.1),
        };
        ValidityChecker::new(&s, margins, 1e-3).expect("checker")
    }

    /// The swept test finds every contact that states sampled every 5 mm along the edge
    /// find, here among the beams of the timber structure (a triangle mesh).
    #[test]
    fn the_swept_test_misses_nothing_that_dense_sampling_finds() {
        let c = checker();
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        let (mut both, mut free) = (0, 0);
        let draw = |rng: &mut ChaCha8Rng| {
            DVec3::new(
                rng.random_range(2.0..9.0),
                rng.random_range(6.0..13.0),
                rng.random_range(4.5..11.0),
            )
        };
        for _ in 0..300 {
            let (a, b) = (draw(&mut rng), draw(&mut rng));
            let swept = c.swept_collision(&c.exact, a, b, None);
            let n = (a.distance(b) / 0.005).ceil() as usize;
            let sampled = (0..=n)
                .find_map(|k| c.collision_at(&c.exact, a.lerp(b, k as f64 / n as f64), None));
            if let Some(id) = sampled {
                assert!(
                    swept.is_some(),
                    "{a} -> {b}: sampling hits `{}`",
                    c.name(id)
                );
                both += 1;
            } else if swept.is_none() {
                free += 1;
            }
        }
        assert!(both > 20 && free > 20, "both {both}, free {free}");
    }

    #[test]
    fn mesh_items_are_checked() {
        let c = checker();
        let timber = c.scene.find("timber_structure").expect("timber");
        // The hook ball centred on the mesh's highest vertex (the top of a post).
        let o = &c.scene.obstacles[timber as usize];
        let mesh = o.shape.as_trimesh().expect("a triangle mesh");
        let top = mesh
            .vertices()
            .iter()
            .map(|v| o.pose.transform_point(*v))
            .max_by(|a, b| a.z.total_cmp(&b.z))
            .expect("vertices")
            .as_dvec3();
        let hook_depth = -c.exact.parts[1].offset.z;
        let tip = top + DVec3::Z * hook_depth;
        assert_eq!(c.collision_at(&c.exact, tip, None), Some(timber));
        assert_eq!(c.collision_at(&c.exact, tip + DVec3::Z * 1.5, None), None);
        // The terrain rises into mounds beyond 15 m from the origin: the payload's bottom
        // 5 cm below a mound's top vertex is in it, 5 cm above the flat part is clear.
        let ground = c.scene.find("scanned_ground").expect("terrain");
        let o = &c.scene.obstacles[ground as usize];
        let mesh = o.shape.as_trimesh().expect("a triangle mesh");
        let mound = mesh
            .vertices()
            .iter()
            .map(|v| o.pose.transform_point(*v).as_dvec3())
            .filter(|v| v.x.hypot(v.y) < 17.0)
            .max_by(|a, b| a.z.total_cmp(&b.z))
            .expect("vertices");
        assert!(mound.z > 0.3, "{mound}");
        let low = DVec3::new(mound.x, mound.y, mound.z + c.exact.bottom_depth_m - 0.05);
        assert_eq!(c.collision_at(&c.exact, low, None), Some(ground));
        let flat = DVec3::new(0.0, -10.0, c.exact.bottom_depth_m + 0.05);
        assert_eq!(c.collision_at(&c.exact, flat, None), None);
    }

    #[test]
    fn the_start_surface_can_be_exempted() {
        let c = checker();
        let s = Scenario::by_name("loading_fence").expect("scenario");
        let rest = s.tip_for(s.payload.start);
        let ground = c.scene.find("ground");
        assert_eq!(
            c.swept_collision(&c.exact, rest, rest + DVec3::Z * 0.1, None),
            ground
        );
        assert_eq!(
            c.swept_collision(&c.exact, rest, rest + DVec3::Z * 0.1, ground),
            None
        );
    }
}
