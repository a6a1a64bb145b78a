//! The crane's own structure against the scene: the column, boom and extension (the
//! URDF's collision geometry) at the joint positions that put the tip at a state, as the
//! simulation checks them: against obstacles and environment (not the truck it stands
//! on, nor the ground), and against the hook and the payload hanging straight from the tip
//! (dilated by the load's safety distance; the boom safety distance covers their small
//! swing under the controllers), which a steep luff can bring under the boom.
//!
//! - A state (tip) is clear when, at the inverse-kinematics pose of the tip, every crane
//!   part is more than the boom safety distance from every such item.
//! - A motion (straight tip edge) is checked by conservative advancement: at a pose
//!   whose distance to the scene is `d`, any pose that no point of the crane reaches by
//!   moving more than `d - safety` is clear too. The joints between two poses are taken
//!   as linearly interpolated; a point at distance `r` from the slew axis, `l` from the
//!   luff pivot, on the extension or not, then moves at most
//!   `r |d slew| + l |d luff| + |d telescope|` (the last only on the extension), with
//!   `r` and `l` the largest over the part and both poses; relative to the hanging load,
//!   which translates with the tip, the tip's step is added. Each step goes to the
//!   farthest tip along the edge (halving, at most `MAX_STEP_M` of tip motion) whose
//!   bound is within the allowed distance. Steps are short where the crane is near
//!   something, so the inverse kinematics' departure from linear joints is of second
//!   order there. A joint-space edge ([`crate::space::JointSpace`]) is advanced the
//!   same way with its joints interpolated exactly.
//! - Items that no pose of the crane comes within the safety distance of (the scanned
//!   terrain under and beyond the reach, say) are left out once, when the model is built:
//!   every part at every joint position within the limits lies inside a cylinder about
//!   the slew axis (the radius from each part's box corners, the height range from the
//!   corners' heights over the luff range, sampled finely and widened by the sampling's
//!   error bound), and an item farther than the safety distance from that cylinder is
//!   never checked.

use crane_core::geometry::{link_collider, pose3};
use crane_core::{CraneSpec, JointPos, LinkFrame, SceneKind};
use glamx::{DVec3, Pose3};
use parry3d::bounding_volume::BoundingVolume;
use parry3d::query::{self, ClosestPoints};
use parry3d::shape::SharedShape;

use crate::load::{LoadModel, LoadPart};
use crate::scene::SceneIndex;

/// The longest tip step of the conservative advancement (m).
pub const MAX_STEP_M: f64 = 0.5;

/// A pose whose clearance exceeds the safety distance by less than this is taken as in
/// contact: the advancement would need ever shorter steps to pass it (m).
pub const MIN_GAP_M: f64 = 1e-3;

/// One collision element of a moving crane link.
#[derive(Clone)]
pub struct BoomPart {
    /// The link's name (what a contact reports).
    pub link: String,
    /// The frame it rides on.
    pub frame: LinkFrame,
    /// Its pose in that frame.
    pub local: Pose3,
    /// Its shape.
    pub shape: SharedShape,
    /// Largest distance of a point of the part from its frame's origin (m).
    pub reach_m: f64,
}

impl std::fmt::Debug for BoomPart {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BoomPart")
            .field("link", &self.link)
            .field("frame", &self.frame)
            .field("reach_m", &self.reach_m)
            .finish()
    }
}

/// What a crane part comes too close to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoomItem {
    /// A scene item, by id.
    Scene(u32),
    /// A part of the hanging load (`hook`, `payload`).
    Load(&'static str),
}

/// A crane part that comes too close to a scene item or to the load.
#[derive(Debug, Clone, PartialEq)]
pub struct BoomContact {
    /// The crane link.
    pub link: String,
    /// What it comes close to.
    pub item: BoomItem,
    /// The tip at which it happens (m).
    pub tip: DVec3,
    /// The part's distance to the item there: 0 when they overlap (m).
    pub distance_m: f64,
}

/// The crane's moving parts and the items they must avoid.
#[derive(Debug, Clone)]
pub struct BoomModel {
    crane: CraneSpec,
    /// The crane's moving collision elements.
    pub parts: Vec<BoomPart>,
    /// The hook and the payload relative to the tip, as the crane must avoid them.
    pub load: Vec<LoadPart>,
    /// Distance kept between every part and every item (m).
    pub safety_m: f64,
    /// Per scene item: whether the crane is checked against it (obstacles and
    /// environment that its workspace comes within the safety distance of).
    relevant: Vec<bool>,
}

fn checked(kind: SceneKind) -> bool {
    matches!(kind, SceneKind::Obstacle | SceneKind::Environment)
}

/// A cylinder about the slew axis holding every part of the crane at every joint
/// position within the limits: its pose and shape (see the module docs).
fn workspace(crane: &CraneSpec, parts: &[BoomPart]) -> (Pose3, parry3d::shape::Cylinder) {
    const SAMPLES: usize = 2000;
    let (lo, hi) = (crane.luff.lower, crane.luff.upper);
    let pivot = crane.slew_origin.z + crane.luff_origin.z;
    let pivot_r = crane.luff_origin.x.hypot(crane.luff_origin.y);
    let (mut z_min, mut z_max, mut radius) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64);
    for p in parts {
        let b = p.shape.compute_aabb(&p.local);
        let (mn, mx) = (b.mins.as_dvec3(), b.maxs.as_dvec3());
        let shift = match p.frame {
            LinkFrame::Extension => [
                crane.telescope_origin_m + crane.telescope.lower,
                crane.telescope_origin_m + crane.telescope.upper,
            ],
            _ => [0.0, 0.0],
        };
        let xs = [mn.x + shift[0], mx.x + shift[1]];
        let corners = xs.iter().flat_map(|&x| {
            [mn.y, mx.y]
                .into_iter()
                .flat_map(move |y| [mn.z, mx.z].map(|z| DVec3::new(x, y, z)))
        });
        for c in corners {
            match p.frame {
                LinkFrame::Truck => {}
                LinkFrame::Column => {
                    z_min = z_min.min(crane.slew_origin.z + c.z);
                    z_max = z_max.max(crane.slew_origin.z + c.z);
                    radius = radius.max(c.x.hypot(c.y));
                }
                LinkFrame::Boom | LinkFrame::Extension => {
                    // Height over the pivot at luff l: x sin l + z cos l, whose rate in
                    // l is at most |(x, z)|: samples spaced dl miss at most |(x, z)| dl / 2.
                    let dl = (hi - lo) / SAMPLES as f64;
                    let slack = c.x.hypot(c.z) * dl * 0.5 + 1e-3;
                    for k in 0..=SAMPLES {
                        let l = lo + dl * k as f64;
                        let h = c.x * l.sin() + c.z * l.cos();
                        z_min = z_min.min(pivot + h - slack);
                        z_max = z_max.max(pivot + h + slack);
                    }
                    radius = radius.max(pivot_r + c.length());
                }
            }
        }
    }
    let centre = DVec3::new(
        crane.slew_origin.x,
        crane.slew_origin.y,
        0.5 * (z_min + z_max),
    );
    let pose = pose3(&crane_core::crane::DPose {
        rot: glamx::DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2),
        pos: centre,
    });
    // parry's cylinder is along its local y: turned onto the world's z.
    let shape = parry3d::shape::Cylinder::new((0.5 * (z_max - z_min)) as f32, radius as f32);
    (pose, shape)
}

impl BoomModel {
    /// The moving parts of `crane`, kept `safety_m` from the obstacles and environment
    /// and from the hook and payload of `load`.
    pub fn new(
        crane: &CraneSpec,
        scene: &SceneIndex,
        load: &LoadModel,
        safety_m: f64,
    ) -> BoomModel {
        let parts = crane
            .shapes
            .iter()
            .filter(|s| s.frame != LinkFrame::Truck)
            .map(|s| {
                let (shape, local) = link_collider(s);
                let aabb = shape.compute_local_aabb();
                let reach_m = f64::from(local.translation.length() + aabb.half_extents().length());
                BoomPart {
                    link: s.link.clone(),
                    frame: s.frame,
                    local,
                    shape,
                    reach_m,
                }
            })
            .collect::<Vec<BoomPart>>();
        let workspace = workspace(crane, &parts);
        let relevant = scene
            .obstacles
            .iter()
            .map(|o| {
                checked(o.kind)
                    && !matches!(
                        query::closest_points(
                            &workspace.0,
                            &workspace.1,
                            &o.pose,
                            o.shape.as_ref(),
                            (safety_m + MIN_GAP_M) as f32,
                        ),
                        Ok(ClosestPoints::Disjoint)
                    )
            })
            .collect();
        BoomModel {
            crane: crane.clone(),
            parts,
            relevant,
            load: load
                .parts
                .iter()
                .filter(|p| p.name != "rope")
                .cloned()
                .collect(),
            safety_m,
        }
    }

    /// Whether the crane is checked against scene item `id` (see the module docs).
    pub fn checks_item(&self, id: u32) -> bool {
        self.relevant[id as usize]
    }

    /// The joints that put the tip at `tip`, the slew nearest to `slew_ref`.
    pub fn joints(&self, tip: DVec3, slew_ref: f64) -> JointPos {
        self.crane.ik(tip, slew_ref).joints
    }

    /// The nearest crane part and item at joints `q` and their distance, if nearer than
    /// `bound_m` (m).
    fn nearest(
        &self,
        scene: &SceneIndex,
        q: &JointPos,
        tip: DVec3,
        bound_m: f64,
    ) -> Option<BoomContact> {
        let poses = self.crane.poses(q);
        let mut best: Option<BoomContact> = None;
        for part in &self.parts {
            let pose = pose3(&poses.frame(part.frame)) * part.local;
            let limit = best.as_ref().map_or(bound_m, |b| b.distance_m);
            let probe = part
                .shape
                .compute_aabb(&pose)
                .loosened(limit.clamp(0.0, 1.0e5) as f32);
            let mut consider =
                |item: BoomItem, other: &Pose3, shape: &dyn parry3d::shape::Shape| {
                    // Closest points within the best so far only: a mesh's far
                    // triangles are pruned by its hierarchy.
                    let limit = best.as_ref().map_or(bound_m, |b| b.distance_m);
                    let d = match query::closest_points(
                        &pose,
                        part.shape.as_ref(),
                        other,
                        shape,
                        limit.min(1.0e5) as f32,
                    ) {
                        Ok(ClosestPoints::Intersecting) | Err(_) => 0.0,
                        Ok(ClosestPoints::WithinMargin(p1, p2)) => f64::from(p1.distance(p2)),
                        Ok(ClosestPoints::Disjoint) => f64::INFINITY,
                    };
                    if d < limit {
                        best = Some(BoomContact {
                            link: part.link.clone(),
                            item,
                            tip,
                            distance_m: d,
                        });
                    }
                };
            scene.any_candidate(&probe, |id| {
                let o = &scene.obstacles[id as usize];
                if self.relevant[id as usize] {
                    consider(BoomItem::Scene(id), &o.pose, o.shape.as_ref());
                }
                false
            });
            for l in &self.load {
                if l.aabb_at(tip).intersects(&probe) {
                    consider(BoomItem::Load(l.name), &l.pose_at(tip), l.shape.as_ref());
                }
            }
        }
        best
    }

    /// A part within the safety distance (plus [`MIN_GAP_M`]) of an item with the tip at
    /// `tip`, if any.
    pub fn contact_at(&self, scene: &SceneIndex, tip: DVec3) -> Option<BoomContact> {
        let q = self.joints(tip, 0.0);
        self.nearest(scene, &q, tip, self.safety_m + MIN_GAP_M)
    }

    /// An upper bound on how far any point of the crane moves between joints `a` and
    /// `b` interpolated linearly (m).
    pub fn displacement_bound(&self, a: &JointPos, b: &JointPos) -> f64 {
        let (ds, dl, dt) = (
            (b.slew_rad - a.slew_rad).abs(),
            (b.luff_rad - a.luff_rad).abs(),
            (b.boom_m - a.boom_m).abs(),
        );
        let pivot_r = self.crane.luff_origin.x.hypot(self.crane.luff_origin.y);
        let ext = self.crane.telescope_origin_m + a.boom_m.max(b.boom_m);
        self.parts
            .iter()
            .map(|p| match p.frame {
                LinkFrame::Truck => 0.0,
                LinkFrame::Column => ds * p.reach_m,
                LinkFrame::Boom => ds * (pivot_r + p.reach_m) + dl * p.reach_m,
                LinkFrame::Extension => {
                    let l = ext + p.reach_m;
                    ds * (pivot_r + l) + dl * l + dt
                }
            })
            .fold(0.0, f64::max)
    }

    /// The first contact (closer than the safety distance) as the tip moves straight
    /// from `a` to `b`, by conservative advancement (see the module docs).
    pub fn swept_contact(&self, scene: &SceneIndex, a: DVec3, b: DVec3) -> Option<BoomContact> {
        let q0 = self.joints(a, 0.0);
        self.advance(scene, q0, a.distance(b), |t, slew_ref| {
            let tip = a.lerp(b, t);
            (self.joints(tip, slew_ref), tip)
        })
    }

    /// A part within the safety distance (plus [`MIN_GAP_M`]) of an item at joints `q`,
    /// if any.
    pub fn contact_at_joints(&self, scene: &SceneIndex, q: &JointPos) -> Option<BoomContact> {
        self.nearest(scene, q, self.crane.tip(q), self.safety_m + MIN_GAP_M)
    }

    /// The first contact as the joints move linearly from `a` to `b` (a joint-space
    /// edge), by conservative advancement; `tip_length_m` bounds the length of the tip's
    /// curve (the hanging load's motion).
    pub fn swept_contact_joints(
        &self,
        scene: &SceneIndex,
        a: &JointPos,
        b: &JointPos,
        tip_length_m: f64,
    ) -> Option<BoomContact> {
        let lerp = |t: f64| JointPos {
            slew_rad: a.slew_rad + t * (b.slew_rad - a.slew_rad),
            luff_rad: a.luff_rad + t * (b.luff_rad - a.luff_rad),
            boom_m: a.boom_m + t * (b.boom_m - a.boom_m),
        };
        self.advance(scene, *a, tip_length_m, |t, _| {
            let q = lerp(t);
            (q, self.crane.tip(&q))
        })
    }

    /// Conservative advancement along a motion parameterised over `[0, 1]`: `at(t,
    /// slew_ref)` gives the joints and the tip at `t` (the slew nearest to `slew_ref`),
    /// `q0` the joints at 0, and `length_m` bounds the tip's path length (the load's
    /// motion, with the tip moving at most `dt * length_m` over a parameter step `dt`).
    fn advance(
        &self,
        scene: &SceneIndex,
        q0: JointPos,
        length_m: f64,
        at: impl Fn(f64, f64) -> (JointPos, DVec3),
    ) -> Option<BoomContact> {
        let mut t = 0.0;
        let mut q = q0;
        let mut tip = at(0.0, q0.slew_rad).1;
        let cap = self.safety_m + 2.0 * MAX_STEP_M;
        loop {
            let clear = self.nearest(scene, &q, tip, cap);
            let d = clear.as_ref().map_or(cap, |c| c.distance_m);
            if d <= self.safety_m + MIN_GAP_M {
                return clear;
            }
            if t >= 1.0 {
                return None;
            }
            let allowed = d - self.safety_m;
            let mut dt = if length_m > 0.0 {
                (MAX_STEP_M / length_m).min(1.0 - t)
            } else {
                1.0 - t
            };
            let (q_next, tip_next) = loop {
                let (q_next, tip_next) = at((t + dt).min(1.0), q.slew_rad);
                let moved = self.displacement_bound(&q, &q_next) + dt * length_m;
                if moved <= allowed || dt < 1e-9 {
                    break (q_next, tip_next);
                }
                dt *= 0.5;
            };
            t = (t + dt).min(1.0);
            q = q_next;
            tip = tip_next;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crane_core::Scenario;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Every part at 2000 random joint positions within the limits lies inside the
    /// workspace cylinder; the terrain far under and beyond the reach is left out, the
    /// obstacles and the timber structure are checked.
    #[test]
    fn the_workspace_holds_the_crane_and_leaves_out_only_what_it_cannot_reach() {
        let s = Scenario::by_name("unloading_fence").expect("scenario");
        let scene = SceneIndex::new(&s.scene);
        let load = LoadModel::exact(&s);
        let model = BoomModel::new(&s.crane, &scene, &load, 0.1);
        let (pose, cyl) = workspace(&s.crane, &model.parts);
        let c = &s.crane;
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..2000 {
            let q = JointPos {
                slew_rad: rng.random_range(c.slew.lower..c.slew.upper),
                luff_rad: rng.random_range(c.luff.lower..=c.luff.upper),
                boom_m: rng.random_range(c.telescope.lower..=c.telescope.upper),
            };
            let poses = c.poses(&q);
            for p in &model.parts {
                let world = pose3(&poses.frame(p.frame)) * p.local;
                let inside = query::intersection_test(&world, p.shape.as_ref(), &pose, &cyl)
                    .map(|r| r.intersecting)
                    .unwrap_or(false);
                assert!(inside, "{} at {q:?}", p.link);
                // Contained, not only overlapping: the part's box corners are within.
                let b = p.shape.compute_aabb(&world);
                let local = |v: glamx::Vec3| pose.inverse_transform_point(v);
                for v in [b.mins, b.maxs] {
                    let l = local(v);
                    assert!(
                        l.y.abs() <= cyl.half_height + 1e-3,
                        "{} at {q:?}: {l}",
                        p.link
                    );
                }
            }
        }
        let name = |id: usize| scene.obstacles[id].name.as_str();
        let checked: Vec<&str> = (0..scene.len())
            .filter(|&id| model.checks_item(id as u32))
            .map(name)
            .collect();
        assert!(
            checked.contains(&"fence") && checked.contains(&"timber_structure"),
            "{checked:?}"
        );
        assert!(!checked.contains(&"scanned_ground"), "{checked:?}");
        assert!(
            !checked.contains(&"ground") && !checked.contains(&"bed"),
            "{checked:?}"
        );
    }
}
