//! The static world as parry shapes: obstacles, environment meshes, the truck and the
//! ground. Built once from the scenario; the simulation inserts exactly these shapes as
//! rapier colliders and the planners query exactly these shapes with parry.

use std::path::Path;

use glamx::{DVec3, EulerRot, Pose3, Quat, Vec3};
use parry3d::shape::SharedShape;

use crate::crane::{CraneSpec, DPose, LinkFrame, LinkGeometry, LinkShape};

/// What a static item is, for filtering (the lidar sees obstacles and environment only).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SceneKind {
    /// An obstacle of the task (fence, desk, scanners).
    Obstacle,
    /// Static environment (damaged timber structure, scanned ground).
    Environment,
    /// Part of the truck (chassis, cab, wheels, bed).
    Truck,
    /// The ground plane z = 0.
    Ground,
}

/// One named static shape placed in the world.
#[derive(Clone)]
pub struct SceneItem {
    /// Name reported on collision (`fence`, `truck`, `ground`, ...).
    pub name: String,
    /// What kind of item it is.
    pub kind: SceneKind,
    /// Whether the hook lidar sees it (obstacles and environment, terrain excepted).
    pub lidar_visible: bool,
    /// The shape (shared: cloning is cheap).
    pub shape: SharedShape,
    /// Its pose in the world (f32, the physics precision).
    pub pose: Pose3,
}

impl std::fmt::Debug for SceneItem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SceneItem")
            .field("name", &self.name)
            .field("kind", &self.kind)
            .field("shape", &self.shape.shape_type())
            .field("pose", &self.pose)
            .finish()
    }
}

/// Every static shape of a scenario.
#[derive(Debug, Clone, Default)]
pub struct StaticScene {
    /// The items, in a fixed order (obstacles, environment, truck, ground).
    pub items: Vec<SceneItem>,
}

impl StaticScene {
    /// Scales the heights of the obstacles (kind [`SceneKind::Obstacle`]) by `scale`
    /// about the ground: every height `z` of a box or cylinder becomes `scale * z`, so a
    /// scanner standing on a desk stays on it. Meshes, the environment, the truck and the
    /// ground are left as they are. Boxes and cylinders of a scenario stand upright (a
    /// box turns about z only), so their vertical half extent is the shape's own. Returns
    /// how many items were scaled. For training curricula: a lower obstacle first.
    pub fn scale_obstacle_heights(&mut self, scale: f64) -> usize {
        let s = scale as f32;
        let mut n = 0;
        for item in self
            .items
            .iter_mut()
            .filter(|i| i.kind == SceneKind::Obstacle)
        {
            let shape = if let Some(b) = item.shape.as_cuboid() {
                let h = b.half_extents;
                SharedShape::cuboid(h.x, h.y, h.z * s)
            } else if let Some(c) = item.shape.as_cylinder() {
                z_cylinder(f64::from(c.radius), f64::from(c.half_height * s))
            } else {
                continue;
            };
            item.shape = shape;
            item.pose.translation.z *= s;
            n += 1;
        }
        n
    }

    /// Moves the obstacles (kind [`SceneKind::Obstacle`], meshes included) by `offset`,
    /// all by the same, so that their arrangement stays; the environment, the truck and
    /// the ground stay where they are. Returns how many items moved. For training: the
    /// same obstacles at other places (domain randomisation).
    pub fn shift_obstacles(&mut self, offset: DVec3) -> usize {
        let d = offset.as_vec3();
        let mut n = 0;
        for item in self
            .items
            .iter_mut()
            .filter(|i| i.kind == SceneKind::Obstacle)
        {
            item.pose.translation += d;
            n += 1;
        }
        n
    }

    /// Items of one kind.
    pub fn of_kind(&self, kind: SceneKind) -> impl Iterator<Item = &SceneItem> {
        self.items.iter().filter(move |i| i.kind == kind)
    }

    /// The distance from `shape` at `pose` to the nearest obstacle (kind
    /// [`SceneKind::Obstacle`]), or `None` when the scene has none (m; 0 when touching).
    pub fn obstacle_distance(
        &self,
        shape: &dyn parry3d::shape::Shape,
        pose: &Pose3,
    ) -> Option<f64> {
        self.of_kind(SceneKind::Obstacle)
            .filter_map(|item| {
                parry3d::query::distance(&item.pose, item.shape.as_ref(), pose, shape)
                    .ok()
                    .map(|d| f64::from(d.distance))
            })
            .reduce(f64::min)
    }

    /// The names of all items that intersect `shape` at `pose`.
    pub fn intersecting(&self, shape: &dyn parry3d::shape::Shape, pose: &Pose3) -> Vec<&str> {
        self.items
            .iter()
            .filter(|item| {
                parry3d::query::intersection_test(&item.pose, item.shape.as_ref(), pose, shape)
                    .map(|r| r.intersecting)
                    .unwrap_or(false)
            })
            .map(|i| i.name.as_str())
            .collect()
    }
}

/// f32 pose from an f64 pose.
pub fn pose3(p: &DPose) -> Pose3 {
    Pose3::from_parts(p.pos.as_vec3(), p.rot.as_quat())
}

/// Pose from a position and a yaw about z (rad).
pub fn pose_xyz_yaw(pos: DVec3, yaw_rad: f64) -> Pose3 {
    Pose3::from_parts(pos.as_vec3(), Quat::from_rotation_z(yaw_rad as f32))
}

/// Pose from a position and URDF-style roll, pitch, yaw (rad).
pub fn pose_xyz_rpy(pos: DVec3, rpy: [f64; 3]) -> Pose3 {
    let q = Quat::from_euler(EulerRot::ZYX, rpy[2] as f32, rpy[1] as f32, rpy[0] as f32);
    Pose3::from_parts(pos.as_vec3(), q)
}

/// Rotation taking parry's y-axis cylinders and capsules onto local z.
pub fn z_axis_fix() -> Quat {
    Quat::from_rotation_x(std::f32::consts::FRAC_PI_2)
}

/// A parry cylinder whose axis is the local z axis of `pose` (as in URDF and scenarios).
pub fn z_cylinder(radius: f64, half_height: f64) -> SharedShape {
    SharedShape::cylinder(half_height as f32, radius as f32)
}

/// The parry shape of a crane link element, and the rotation to append to its pose.
pub fn link_shape(g: &LinkGeometry) -> (SharedShape, Quat) {
    match *g {
        LinkGeometry::Cuboid { half_extents: h } => (
            SharedShape::cuboid(h.x as f32, h.y as f32, h.z as f32),
            Quat::IDENTITY,
        ),
        LinkGeometry::Cylinder {
            radius,
            half_height,
        } => (z_cylinder(radius, half_height), z_axis_fix()),
        LinkGeometry::Capsule {
            radius,
            half_height,
        } => (
            SharedShape::capsule_z(half_height as f32, radius as f32),
            Quat::IDENTITY,
        ),
        LinkGeometry::Sphere { radius } => (SharedShape::ball(radius as f32), Quat::IDENTITY),
    }
}

/// The parry shape of a crane link element and its pose in the link's frame (the
/// element's pose with [`link_shape`]'s axis fix appended).
pub fn link_collider(s: &LinkShape) -> (SharedShape, Pose3) {
    let (shape, fix) = link_shape(&s.shape);
    let base = pose3(&s.pose);
    (
        shape,
        Pose3::from_parts(base.translation, base.rotation * fix),
    )
}

/// The truck's fixed collision shapes, one item per URDF link (bed apart from the truck).
pub fn truck_items(crane: &CraneSpec) -> Vec<SceneItem> {
    crane
        .shapes
        .iter()
        .filter(|s| s.frame == LinkFrame::Truck)
        .map(|s| {
            let (shape, pose) = link_collider(s);
            SceneItem {
                name: s.link.clone(),
                kind: SceneKind::Truck,
                lidar_visible: false,
                shape,
                pose,
            }
        })
        .collect()
}

/// The ground plane z = 0 as a half-space.
pub fn ground_item() -> SceneItem {
    SceneItem {
        name: "ground".into(),
        kind: SceneKind::Ground,
        lidar_visible: false,
        shape: SharedShape::halfspace(Vec3::Z),
        pose: Pose3::IDENTITY,
    }
}

/// Error of reading a triangle mesh.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// tobj could not read the file.
    #[error("cannot read OBJ: {0}")]
    Read(String),
    /// The mesh has no triangles or is degenerate.
    #[error("invalid mesh: {0}")]
    Invalid(String),
}

/// Reads a Wavefront OBJ file into one parry triangle mesh (all models merged), scaled.
pub fn load_obj_trimesh(path: &Path, scale: f64) -> Result<SharedShape, MeshError> {
    // A mesh and its BVH are built once per file and scale for the rest of the process
    // (sweeps resolve one scenario many times); the shape is shared, not copied.
    type Loaded = Vec<((std::path::PathBuf, u64), SharedShape)>;
    static LOADED: std::sync::Mutex<Loaded> = std::sync::Mutex::new(Vec::new());
    let key = (path.to_path_buf(), scale.to_bits());
    if let Ok(loaded) = LOADED.lock()
        && let Some((_, shape)) = loaded.iter().find(|(k, _)| *k == key)
    {
        return Ok(shape.clone());
    }
    let shape = read_obj_trimesh(path, scale)?;
    if let Ok(mut loaded) = LOADED.lock() {
        loaded.push((key, shape.clone()));
    }
    Ok(shape)
}

fn read_obj_trimesh(path: &Path, scale: f64) -> Result<SharedShape, MeshError> {
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ..Default::default()
    };
    let (models, _materials) =
        tobj::load_obj(path, &opts).map_err(|e| MeshError::Read(e.to_string()))?;
    let mut vertices = Vec::new();
    let mut indices = Vec::new();
    for m in models {
        let base = vertices.len() as u32;
        for p in m.mesh.positions.chunks_exact(3) {
            vertices.push(Vec3::new(p[0], p[1], p[2]) * scale as f32);
        }
        for t in m.mesh.indices.chunks_exact(3) {
            indices.push([base + t[0], base + t[1], base + t[2]]);
        }
    }
    if indices.is_empty() {
        return Err(MeshError::Invalid("no triangles".into()));
    }
    SharedShape::trimesh(vertices, indices).map_err(|e| MeshError::Invalid(format!("{e:?}")))
}
