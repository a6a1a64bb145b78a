//! The search tree: states, parents, costs from the root and children, with the
//! re-parenting that rewiring needs (costs of the whole subtree follow).

use glamx::DVec3;

use crate::nn::KdTree;

/// Marks the root's parent.
pub const NO_PARENT: u32 = u32::MAX;

/// The RRT* tree. Node ids are insertion indices, shared with the k-d tree.
#[derive(Debug, Clone, Default)]
pub struct Tree {
    /// Tip positions (m).
    pub pos: Vec<DVec3>,
    /// Parent of each node ([`NO_PARENT`] for the root).
    pub parent: Vec<u32>,
    /// Path length from the path's start to each node (m).
    pub cost: Vec<f64>,
    /// Children of each node.
    pub children: Vec<Vec<u32>>,
    /// The nodes' positions for nearest-neighbour queries.
    pub kd: KdTree,
}

impl Tree {
    /// A tree holding only `root` at cost `root_cost_m`.
    pub fn new(root: DVec3, root_cost_m: f64) -> Tree {
        let mut t = Tree::default();
        t.add(root, NO_PARENT, root_cost_m);
        t
    }

    /// The number of nodes.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// Whether the tree is empty.
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Adds a node at `p` under `parent` with cost `cost_m`; returns its id.
    pub fn add(&mut self, p: DVec3, parent: u32, cost_m: f64) -> u32 {
        let id = self.kd.insert(p);
        self.pos.push(p);
        self.parent.push(parent);
        self.cost.push(cost_m);
        self.children.push(Vec::new());
        if parent != NO_PARENT {
            self.children[parent as usize].push(id);
        }
        id
    }

    /// Moves `node` under `new_parent` with cost `cost_m`; the costs of its descendants
    /// change by the same amount.
    pub fn reparent(&mut self, node: u32, new_parent: u32, cost_m: f64) {
        let old = self.parent[node as usize];
        if old != NO_PARENT {
            let siblings = &mut self.children[old as usize];
            if let Some(i) = siblings.iter().position(|&c| c == node) {
                siblings.swap_remove(i);
            }
        }
        self.parent[node as usize] = new_parent;
        self.children[new_parent as usize].push(node);
        let delta = cost_m - self.cost[node as usize];
        let mut stack = vec![node];
        while let Some(n) = stack.pop() {
            self.cost[n as usize] += delta;
            stack.extend_from_slice(&self.children[n as usize]);
        }
    }

    /// Whether `a` is `b` or one of its ancestors.
    pub fn is_ancestor(&self, a: u32, mut b: u32) -> bool {
        while b != NO_PARENT {
            if a == b {
                return true;
            }
            b = self.parent[b as usize];
        }
        false
    }

    /// The positions from the root to `node`.
    pub fn path_to(&self, node: u32) -> Vec<DVec3> {
        let mut path = Vec::new();
        let mut n = node;
        while n != NO_PARENT {
            path.push(self.pos[n as usize]);
            n = self.parent[n as usize];
        }
        path.reverse();
        path
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reparenting_moves_the_subtree_costs() {
        let mut t = Tree::new(DVec3::ZERO, 0.0);
        let a = t.add(DVec3::X, 0, 1.0);
        let b = t.add(DVec3::new(1.0, 1.0, 0.0), a, 2.0);
        let c = t.add(DVec3::new(1.0, 2.0, 0.0), b, 3.0);
        let d = t.add(DVec3::Y, 0, 1.0);
        t.reparent(b, d, 1.5);
        assert_eq!(t.parent[b as usize], d);
        assert!(t.children[a as usize].is_empty());
        assert!((t.cost[c as usize] - 2.5).abs() < 1e-12);
        assert!(t.is_ancestor(d, c) && !t.is_ancestor(a, c));
        assert_eq!(t.path_to(c).len(), 4);
    }
}
