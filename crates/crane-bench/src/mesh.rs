//! The scene's drawable meshes: the triangles of every shape the scene and the crane
//! are made of, which the replay page's scene (`crate::trace::scene_json`) and the 3D
//! figures (`crate::plots3d`) both draw.

use crane_core::DVec3;

/// A triangle mesh: vertices (m) and triangles (indices into them).
pub type Mesh = (Vec<[f32; 3]>, Vec<[u32; 3]>);

/// The triangles of a parry shape in its own frame: boxes, cylinders, balls, capsules,
/// cones, convex polyhedra, triangle meshes and height fields, and compounds of them;
/// `None` for the rest (the half-space ground, which is drawn as a plane).
pub fn shape_mesh(shape: &dyn parry3d::shape::Shape) -> Option<Mesh> {
    use parry3d::shape::TypedShape;
    let conv = |(v, i): (Vec<parry3d::math::Vector>, Vec<[u32; 3]>)| {
        (v.into_iter().map(|p| [p.x, p.y, p.z]).collect(), i)
    };
    Some(match shape.as_typed_shape() {
        TypedShape::Cuboid(c) => conv(c.to_trimesh()),
        TypedShape::Cylinder(c) => conv(c.to_trimesh(24)),
        TypedShape::Ball(b) => conv(b.to_trimesh(16, 8)),
        TypedShape::Capsule(c) => conv(c.to_trimesh(16, 8)),
        TypedShape::Cone(c) => conv(c.to_trimesh(24)),
        TypedShape::ConvexPolyhedron(c) => conv(c.to_trimesh()),
        TypedShape::TriMesh(m) => (
            m.vertices().iter().map(|p| [p.x, p.y, p.z]).collect(),
            m.indices().to_vec(),
        ),
        TypedShape::HeightField(h) => conv(h.to_trimesh()),
        TypedShape::Compound(c) => {
            let (mut v, mut idx) = (Vec::new(), Vec::new());
            for (pose, part) in c.shapes() {
                let Some((pv, pi)) = shape_mesh(part.as_ref()) else {
                    continue;
                };
                let base = v.len() as u32;
                v.extend(pv.into_iter().map(|p| {
                    let w = pose.transform_point(parry3d::math::Vector::new(p[0], p[1], p[2]));
                    [w.x, w.y, w.z]
                }));
                idx.extend(pi.into_iter().map(|t| t.map(|k| k + base)));
            }
            (v, idx)
        }
        _ => return None,
    })
}

/// The triangles of `shape` placed at `pose`, in the world (m); `None` where
/// [`shape_mesh`] has none.
pub fn world_triangles(
    shape: &dyn parry3d::shape::Shape,
    pose: &parry3d::math::Pose,
) -> Option<Vec<[DVec3; 3]>> {
    let (v, idx) = shape_mesh(shape)?;
    let w: Vec<DVec3> = v
        .iter()
        .map(|p| {
            pose.transform_point(parry3d::math::Vector::new(p[0], p[1], p[2]))
                .as_dvec3()
        })
        .collect();
    Some(
        idx.iter()
            .map(|t| [w[t[0] as usize], w[t[1] as usize], w[t[2] as usize]])
            .collect(),
    )
}
