//! Nearest-neighbour queries over the tree's states: an incremental k-d tree. Points
//! are inserted in sampling order (random), which keeps it balanced in expectation.

use glamx::DVec3;

const NONE: u32 = u32::MAX;

#[derive(Debug, Clone, Copy)]
struct Node {
    p: [f64; 3],
    left: u32,
    right: u32,
}

/// An incremental 3-d tree; a point's id is its insertion index.
#[derive(Debug, Clone, Default)]
pub struct KdTree {
    nodes: Vec<Node>,
}

fn dist2(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
}

impl KdTree {
    /// An empty tree with room for `n` points.
    pub fn with_capacity(n: usize) -> KdTree {
        KdTree {
            nodes: Vec::with_capacity(n),
        }
    }

    /// The number of points.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Whether the tree holds no point.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Inserts `p`; returns its id.
    pub fn insert(&mut self, p: DVec3) -> u32 {
        let id = self.nodes.len() as u32;
        let p = p.to_array();
        self.nodes.push(Node {
            p,
            left: NONE,
            right: NONE,
        });
        if id == 0 {
            return id;
        }
        let mut cur = 0usize;
        let mut axis = 0;
        loop {
            let go_left = p[axis] < self.nodes[cur].p[axis];
            let next = if go_left {
                self.nodes[cur].left
            } else {
                self.nodes[cur].right
            };
            if next == NONE {
                if go_left {
                    self.nodes[cur].left = id;
                } else {
                    self.nodes[cur].right = id;
                }
                return id;
            }
            cur = next as usize;
            axis = (axis + 1) % 3;
        }
    }

    /// The nearest point to `q` other than `skip`, with its squared distance.
    pub fn nearest(&self, q: DVec3, skip: Option<u32>) -> Option<(u32, f64)> {
        let mut best = (NONE, f64::INFINITY);
        if !self.nodes.is_empty() {
            self.nearest_rec(0, 0, &q.to_array(), skip.unwrap_or(NONE), &mut best);
        }
        (best.0 != NONE).then_some(best)
    }

    fn nearest_rec(&self, id: u32, axis: usize, q: &[f64; 3], skip: u32, best: &mut (u32, f64)) {
        let n = &self.nodes[id as usize];
        if id != skip {
            let d = dist2(&n.p, q);
            if d < best.1 {
                *best = (id, d);
            }
        }
        let diff = q[axis] - n.p[axis];
        let (near, far) = if diff < 0.0 {
            (n.left, n.right)
        } else {
            (n.right, n.left)
        };
        let next = (axis + 1) % 3;
        if near != NONE {
            self.nearest_rec(near, next, q, skip, best);
        }
        if far != NONE && diff * diff < best.1 {
            self.nearest_rec(far, next, q, skip, best);
        }
    }

    /// The `k` nearest points to `q`, as (squared distance, id) sorted nearest first,
    /// written into `out`.
    pub fn k_nearest(&self, q: DVec3, k: usize, out: &mut Vec<(f64, u32)>) {
        out.clear();
        if k == 0 || self.nodes.is_empty() {
            return;
        }
        self.k_rec(0, 0, &q.to_array(), k, out);
    }

    fn k_rec(&self, id: u32, axis: usize, q: &[f64; 3], k: usize, out: &mut Vec<(f64, u32)>) {
        let n = &self.nodes[id as usize];
        let d = dist2(&n.p, q);
        if out.len() < k || d < out[out.len() - 1].0 {
            if out.len() == k {
                out.pop();
            }
            let at = out.partition_point(|e| e.0 <= d);
            out.insert(at, (d, id));
        }
        let diff = q[axis] - n.p[axis];
        let (near, far) = if diff < 0.0 {
            (n.left, n.right)
        } else {
            (n.right, n.left)
        };
        let next = (axis + 1) % 3;
        if near != NONE {
            self.k_rec(near, next, q, k, out);
        }
        if far != NONE && (out.len() < k || diff * diff < out[out.len() - 1].0) {
            self.k_rec(far, next, q, k, out);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn point(rng: &mut ChaCha8Rng) -> DVec3 {
        DVec3::new(
            rng.random_range(-10.0..10.0),
            rng.random_range(-10.0..10.0),
            rng.random_range(0.0..5.0),
        )
    }

    #[test]
    fn queries_match_a_brute_force_search() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let points: Vec<DVec3> = (0..2000).map(|_| point(&mut rng)).collect();
        let mut tree = KdTree::with_capacity(points.len());
        for p in &points {
            tree.insert(*p);
        }
        let mut out = Vec::new();
        for _ in 0..200 {
            let q = point(&mut rng);
            let mut brute: Vec<(f64, u32)> = points
                .iter()
                .enumerate()
                .map(|(i, p)| (p.distance_squared(q), i as u32))
                .collect();
            brute.sort_by(|a, b| a.0.total_cmp(&b.0));
            let (id, d) = tree.nearest(q, None).expect("nearest");
            assert_eq!((id, d), (brute[0].1, brute[0].0));
            let (id2, _) = tree.nearest(q, Some(brute[0].1)).expect("second");
            assert_eq!(id2, brute[1].1);
            tree.k_nearest(q, 17, &mut out);
            let ids: Vec<u32> = out.iter().map(|e| e.1).collect();
            let want: Vec<u32> = brute[..17].iter().map(|e| e.1).collect();
            assert_eq!(ids, want);
        }
    }
}
