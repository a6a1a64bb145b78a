//! Path shortcutting: random shortcuts between points anywhere on the path (not only
//! its vertices), then removal of the vertices whose neighbours see each other.

use glamx::DVec3;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

/// Shortens `path` in place with `attempts` random shortcuts and a final vertex pass;
/// `valid(a, b)` says whether the straight motion from `a` to `b` is valid. The end
/// points never move.
pub fn shortcut(
    path: &mut Vec<DVec3>,
    attempts: u32,
    rng: &mut ChaCha8Rng,
    mut valid: impl FnMut(DVec3, DVec3) -> bool,
) {
    for _ in 0..attempts {
        if path.len() < 3 {
            break;
        }
        try_random_shortcut(path, rng, &mut valid);
    }
    remove_redundant_vertices(path, &mut valid);
}

/// The segment holding arc length `s` and the point there.
fn locate(path: &[DVec3], cumulative: &[f64], s: f64) -> (usize, DVec3) {
    let i = cumulative
        .partition_point(|&c| c <= s)
        .saturating_sub(1)
        .min(path.len() - 2);
    let seg = cumulative[i + 1] - cumulative[i];
    let t = if seg > 0.0 {
        ((s - cumulative[i]) / seg).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (i, path[i].lerp(path[i + 1], t))
}

fn try_random_shortcut(
    path: &mut Vec<DVec3>,
    rng: &mut ChaCha8Rng,
    valid: &mut impl FnMut(DVec3, DVec3) -> bool,
) {
    let mut cumulative = Vec::with_capacity(path.len());
    cumulative.push(0.0);
    for w in path.windows(2) {
        cumulative.push(cumulative[cumulative.len() - 1] + w[0].distance(w[1]));
    }
    let total = cumulative[cumulative.len() - 1];
    if total <= 0.0 {
        return;
    }
    let (mut s1, mut s2) = (rng.random_range(0.0..total), rng.random_range(0.0..total));
    if s1 > s2 {
        std::mem::swap(&mut s1, &mut s2);
    }
    let (i, a) = locate(path, &cumulative, s1);
    let (j, b) = locate(path, &cumulative, s2);
    if i == j {
        return;
    }
    let old = (cumulative[i + 1] - s1) + (cumulative[j] - cumulative[i + 1]) + (s2 - cumulative[j]);
    if a.distance(b) >= old - 1e-9 || !valid(a, b) {
        return;
    }
    let mut next = Vec::with_capacity(path.len());
    next.extend_from_slice(&path[..=i]);
    push_distinct(&mut next, a);
    push_distinct(&mut next, b);
    for p in &path[j + 1..] {
        push_distinct(&mut next, *p);
    }
    *path = next;
}

fn push_distinct(path: &mut Vec<DVec3>, p: DVec3) {
    if path.last().is_none_or(|q| q.distance(p) > 1e-9) {
        path.push(p);
    }
}

/// Drops every vertex whose neighbours are joined by a valid motion.
fn remove_redundant_vertices(path: &mut Vec<DVec3>, valid: &mut impl FnMut(DVec3, DVec3) -> bool) {
    let mut i = 1;
    while i + 1 < path.len() {
        if valid(path[i - 1], path[i + 1]) {
            path.remove(i);
        } else {
            i += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::result::polyline_length as length;
    use rand::SeedableRng;

    /// A path around a square obstacle |x|, |y| < 1 in the plane z = 0.
    fn blocked(a: DVec3, b: DVec3) -> bool {
        // Sampled test is enough for this unit test of the shortcut logic.
        (0..=1000).any(|k| {
            let p = a.lerp(b, f64::from(k) / 1000.0);
            p.x.abs() < 1.0 && p.y.abs() < 1.0
        })
    }

    #[test]
    fn shortcuts_pull_a_detour_tight_without_crossing_the_obstacle() {
        let mut path = vec![
            DVec3::new(-3.0, 0.0, 0.0),
            DVec3::new(-3.0, 3.0, 0.0),
            DVec3::new(0.0, 3.0, 0.0),
            DVec3::new(3.0, 3.0, 0.0),
            DVec3::new(3.0, 0.0, 0.0),
        ];
        let before = length(&path);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        shortcut(&mut path, 300, &mut rng, |a, b| !blocked(a, b));
        let after = length(&path);
        // Optimum: over the corners (-1, 1) and (1, 1).
        let optimum = 2.0 * (2.0f64 * 2.0 + 1.0).sqrt() + 2.0;
        assert!(after < before);
        assert!(after < optimum * 1.01, "{after} vs {optimum}");
        assert!(path.windows(2).all(|w| !blocked(w[0], w[1])));
        assert_eq!(path[0], DVec3::new(-3.0, 0.0, 0.0));
        assert_eq!(path[path.len() - 1], DVec3::new(3.0, 0.0, 0.0));
    }
}
