//! The static scene of a scenario indexed for queries: one parry [`Bvh`] over the
//! bounded items (obstacles, environment meshes, truck links), and the unbounded ones
//! (the ground half-space) kept apart and always tested.

use crane_core::{SceneKind, StaticScene};
use glamx::Pose3;
use parry3d::bounding_volume::Aabb;
use parry3d::partitioning::{Bvh, BvhBuildStrategy};
use parry3d::shape::SharedShape;

/// Boxes larger than this in any direction are treated as unbounded (m).
const UNBOUNDED_M: f32 = 1.0e6;

/// One static item as the planner queries it.
#[derive(Clone)]
pub struct Obstacle {
    /// The item's name (`fence`, `bed`, `ground`, ...).
    pub name: String,
    /// What kind of item it is.
    pub kind: SceneKind,
    /// Its shape (the very shape the simulation inserts).
    pub shape: SharedShape,
    /// Its pose in the world.
    pub pose: Pose3,
}

impl std::fmt::Debug for Obstacle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Obstacle")
            .field("name", &self.name)
            .field("kind", &self.kind)
            .field("shape", &self.shape.shape_type())
            .finish()
    }
}

/// The scene's items with a bounding volume hierarchy over the bounded ones.
#[derive(Clone)]
pub struct SceneIndex {
    /// All items, in the scene's order; indices are the ids used everywhere.
    pub obstacles: Vec<Obstacle>,
    /// Ids of items without a finite bounding box (half-spaces).
    unbounded: Vec<u32>,
    /// Hierarchy over the bounded items' world boxes; leaf data is the item id.
    bvh: Bvh,
    /// Whether any item is bounded (an empty `Bvh` is not queried).
    has_bounded: bool,
}

impl std::fmt::Debug for SceneIndex {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SceneIndex")
            .field("obstacles", &self.obstacles)
            .field("unbounded", &self.unbounded)
            .finish()
    }
}

fn is_bounded(aabb: &Aabb) -> bool {
    let e = aabb.maxs - aabb.mins;
    e.is_finite() && e.max_element() < UNBOUNDED_M
}

impl SceneIndex {
    /// Indexes every item of `scene`.
    pub fn new(scene: &StaticScene) -> SceneIndex {
        let obstacles: Vec<Obstacle> = scene
            .items
            .iter()
            .map(|i| Obstacle {
                name: i.name.clone(),
                kind: i.kind,
                shape: i.shape.clone(),
                pose: i.pose,
            })
            .collect();
        let mut unbounded = Vec::new();
        let mut leaves = Vec::new();
        for (id, o) in obstacles.iter().enumerate() {
            let aabb = o.shape.compute_aabb(&o.pose);
            if is_bounded(&aabb) {
                leaves.push((id, aabb));
            } else {
                unbounded.push(id as u32);
            }
        }
        let has_bounded = !leaves.is_empty();
        let bvh = Bvh::from_iter(BvhBuildStrategy::Binned, leaves);
        SceneIndex {
            obstacles,
            unbounded,
            bvh,
            has_bounded,
        }
    }

    /// The id of the item called `name`.
    pub fn find(&self, name: &str) -> Option<u32> {
        self.obstacles
            .iter()
            .position(|o| o.name == name)
            .map(|i| i as u32)
    }

    /// Calls `visit` with the id of every item that may intersect `aabb` (unbounded
    /// items first) until it returns `true`; returns whether one did.
    pub fn any_candidate(&self, aabb: &Aabb, mut visit: impl FnMut(u32) -> bool) -> bool {
        if self.unbounded.iter().any(|&id| visit(id)) {
            return true;
        }
        if !self.has_bounded {
            return false;
        }
        self.bvh.intersect_aabb(aabb).any(visit)
    }

    /// Ids of the unbounded items (the ground half-space).
    pub fn unbounded(&self) -> &[u32] {
        &self.unbounded
    }

    /// The number of items.
    pub fn len(&self) -> usize {
        self.obstacles.len()
    }

    /// Whether the scene has no items.
    pub fn is_empty(&self) -> bool {
        self.obstacles.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crane_core::Scenario;
    use parry3d::bounding_volume::BoundingVolume;

    #[test]
    fn the_hierarchy_finds_exactly_the_items_whose_boxes_overlap() {
        let s = Scenario::by_name("loading_fence").expect("scenario");
        let index = SceneIndex::new(&s.scene);
        assert_eq!(index.unbounded().len(), 1, "the ground");
        let probes = [
            Aabb::new(
                glamx::Vec3::new(-4.0, 3.0, 0.5),
                glamx::Vec3::new(-3.0, 4.0, 1.0),
            ),
            Aabb::new(
                glamx::Vec3::new(-5.0, -1.0, 1.0),
                glamx::Vec3::new(-4.0, 1.0, 1.5),
            ),
            Aabb::new(
                glamx::Vec3::new(-2.0, 5.0, 8.0),
                glamx::Vec3::new(-1.0, 6.0, 9.0),
            ),
        ];
        for probe in probes {
            let mut found = Vec::new();
            index.any_candidate(&probe, |id| {
                found.push(id);
                false
            });
            found.sort_unstable();
            let mut expected: Vec<u32> = (0..index.len() as u32)
                .filter(|&id| {
                    let o = &index.obstacles[id as usize];
                    let aabb = o.shape.compute_aabb(&o.pose);
                    !is_bounded(&aabb) || aabb.intersects(&probe)
                })
                .collect();
            expected.sort_unstable();
            assert_eq!(found, expected);
        }
    }
}
