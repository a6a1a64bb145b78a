//! The state spaces: boom-tip positions within the crane's reach (the set its inverse
//! kinematics accepts without clipping), with a distance-to-the-boundary bound that
//! checks straight edges without sampling gaps, and uniform sampling ([`TipSpace`]);
//! or the joints themselves, scaled by their speed limits, where straight edges are what
//! the actuators do and the joint limits are the space's box ([`JointSpace`]).

use std::f64::consts::{FRAC_PI_2, TAU};

use crane_core::{CraneSpec, JointLimit, JointPos};
use glamx::DVec3;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

/// Rejection-sampling tries before a sampler gives up on a draw.
const MAX_TRIES: usize = 1000;

/// The crane's reach in boom-tip space.
///
/// With the tip relative to the slew origin at horizontal distance `rho` and height `z`,
/// the boom's plane coordinates are `u = rho - luff_x`, `w = z - luff_z`; the tip is
/// reachable when `atan2(w, u)` is within the luff limits and `hypot(u, w)` minus the
/// tip offset within the telescope limits (and the bearing within the slew limits).
/// The map from the tip to `(u, w)` is 1-Lipschitz, so the distance from `(u, w)` to the
/// boundary of that annulus sector bounds from below the distance from the tip to the
/// boundary of the reach: [`Self::margin`].
#[derive(Debug, Clone)]
pub struct ReachModel {
    crane: CraneSpec,
    /// Boom length range from the luff pivot to the tip (m).
    reach_lo: f64,
    reach_hi: f64,
    luff: JointLimit,
    /// Whether the slew range covers a full turn (every bearing reachable).
    full_turn: bool,
}

impl ReachModel {
    /// The reach of `crane`.
    pub fn new(crane: &CraneSpec) -> ReachModel {
        ReachModel {
            crane: crane.clone(),
            reach_lo: crane.tip_offset_m + crane.telescope.lower,
            reach_hi: crane.tip_offset_m + crane.telescope.upper,
            luff: crane.luff,
            full_turn: crane.slew.upper - crane.slew.lower >= TAU,
        }
    }

    /// A lower bound on the distance from `tip` to the boundary of the reach, positive
    /// inside, negative outside (m).
    pub fn margin(&self, tip: DVec3) -> f64 {
        let q = tip - self.crane.slew_origin;
        let rho = q.x.hypot(q.y);
        let u = rho - self.crane.luff_origin.x;
        let w = q.z - self.crane.luff_origin.z;
        let reach = u.hypot(w);
        let phi = w.atan2(u);
        let radial = (reach - self.reach_lo).min(self.reach_hi - reach);
        let luff = angular(reach, phi - self.luff.lower).min(angular(reach, self.luff.upper - phi));
        let m = radial.min(luff);
        if self.full_turn {
            m
        } else {
            m.min(self.bearing_margin(q, rho))
        }
    }

    /// Distance bound to the slew limits' half-planes (m).
    fn bearing_margin(&self, q: DVec3, rho: f64) -> f64 {
        let bearing = q.y.atan2(q.x);
        let slew = &self.crane.slew;
        (-2..=2)
            .map(|k| bearing + f64::from(k) * TAU)
            .filter(|a| *a >= slew.lower && *a <= slew.upper)
            .map(|a| angular(rho, (a - slew.lower).min(slew.upper - a)))
            .fold(-1.0, f64::max)
    }

    /// Whether `tip` is within the reach.
    pub fn contains(&self, tip: DVec3) -> bool {
        self.margin(tip) >= 0.0
    }

    /// Whether the straight edge from `a` to `b` stays within the reach. It advances
    /// along the edge by the margin of each point (which no boundary is nearer than),
    /// and by at least `tolerance_m`: the edge may leave the reach by less than that.
    pub fn segment_inside(&self, a: DVec3, b: DVec3, tolerance_m: f64) -> bool {
        let d = b - a;
        let len = d.length();
        let mut s = 0.0;
        loop {
            let p = if len > 0.0 { a + d * (s / len) } else { a };
            let m = self.margin(p);
            if m < 0.0 {
                return false;
            }
            if s >= len {
                return true;
            }
            s = (s + m.max(tolerance_m)).min(len);
        }
    }

    /// A box holding the whole reach: (lowest corner, highest corner) (m).
    pub fn bounding_box(&self) -> (DVec3, DVec3) {
        let c = &self.crane;
        let r = c.luff_origin.x.abs() + self.reach_hi;
        let base = c.slew_origin.z + c.luff_origin.z;
        let lo_angle = self.luff.lower.max(-FRAC_PI_2);
        let hi_angle = self.luff.upper.min(FRAC_PI_2);
        let z_lo = base
            + self.reach_hi * lo_angle.sin().min(0.0)
            + self.reach_lo * lo_angle.sin().max(0.0);
        let z_hi = base + self.reach_hi * hi_angle.sin().max(0.0);
        (
            DVec3::new(c.slew_origin.x - r, c.slew_origin.y - r, z_lo),
            DVec3::new(c.slew_origin.x + r, c.slew_origin.y + r, z_hi),
        )
    }
}

/// `radius * sin(angle)` for angles up to a right angle, the distance to a ray at that
/// angle; negative when the angle is negative (outside).
fn angular(radius: f64, angle: f64) -> f64 {
    if angle < 0.0 {
        angle * radius.max(1e-9)
    } else {
        radius * angle.min(FRAC_PI_2).sin()
    }
}

/// The state space: tips within the reach and above a floor.
#[derive(Debug, Clone)]
pub struct TipSpace {
    /// The crane's reach.
    pub reach: ReachModel,
    /// Lowest corner of the sampling box (m).
    pub lo: DVec3,
    /// Highest corner of the sampling box (m).
    pub hi: DVec3,
}

impl TipSpace {
    /// The reach of `crane`, sampled no lower than `floor_z_m` (the lowest tip that
    /// keeps the load above the ground).
    pub fn new(crane: &CraneSpec, floor_z_m: f64) -> TipSpace {
        let reach = ReachModel::new(crane);
        let (mut lo, hi) = reach.bounding_box();
        lo.z = lo.z.max(floor_z_m).min(hi.z);
        TipSpace { reach, lo, hi }
    }

    /// Euclidean distance between two tips (m): the path-length objective.
    pub fn distance(a: DVec3, b: DVec3) -> f64 {
        a.distance(b)
    }

    /// The point at most `range_m` from `from` on the way to `to`.
    pub fn steer(from: DVec3, to: DVec3, range_m: f64) -> DVec3 {
        let d = to - from;
        let len = d.length();
        if len <= range_m {
            to
        } else {
            from + d * (range_m / len)
        }
    }

    /// A uniform draw from the reach within the sampling box, or `None` after
    /// 1000 rejections.
    pub fn sample_uniform(&self, rng: &mut ChaCha8Rng) -> Option<DVec3> {
        (0..MAX_TRIES)
            .map(|_| in_box(self.lo, self.hi, rng))
            .find(|p| self.reach.contains(*p))
    }

    /// Whether `p` is within the sampling box.
    pub fn in_box(&self, p: DVec3) -> bool {
        p.cmpge(self.lo).all() && p.cmple(self.hi).all()
    }
}

/// The joint space: a state is `(slew / v_slew, luff / v_luff, telescope / v_tele)`,
/// each joint divided by its speed limit (s), so that a straight edge is the joints
/// moving in proportion and its longest coordinate difference is the time it takes at
/// full speed (the Euclidean length, the path cost, is within a factor of sqrt 3 of that
/// time). The box of the joint limits is the whole space, so edges between states stay
/// within the limits.
///
/// Edges are straight in the joints and curved at the tip. The load's checks, which
/// sweep the load along straight tip segments, see an edge as the chords between tips at
/// `n` evenly spaced joint positions, with `n` chosen from a bound on the tip curve's
/// second derivative so that no point of the curve is farther than `chord_tol_m` from
/// its chord ([`Self::chords`]); the checker adds that tolerance to the load's safety
/// distance.
#[derive(Debug, Clone)]
pub struct JointSpace {
    crane: CraneSpec,
    /// Seconds per unit of each joint at its speed limit (s/rad, s/rad, s/m).
    scale: DVec3,
    /// Lowest corner: the lower joint limits, scaled.
    pub lo: DVec3,
    /// Highest corner: the upper joint limits, scaled.
    pub hi: DVec3,
    /// The lowest tip that sampling keeps (m).
    pub floor_z_m: f64,
    /// The largest distance of an edge's tip curve from its chords (m).
    pub chord_tol_m: f64,
}

impl JointSpace {
    /// The joint space of `crane`, sampled where the tip is no lower than `floor_z_m`,
    /// edges resolved into chords within `chord_tol_m` of the tip curve.
    pub fn new(crane: &CraneSpec, floor_z_m: f64, chord_tol_m: f64) -> JointSpace {
        let [s, l, t] = crane.limits();
        let scale = DVec3::new(1.0 / s.velocity, 1.0 / l.velocity, 1.0 / t.velocity);
        JointSpace {
            crane: crane.clone(),
            scale,
            lo: DVec3::new(s.lower, l.lower, t.lower) * scale,
            hi: DVec3::new(s.upper, l.upper, t.upper) * scale,
            floor_z_m,
            chord_tol_m,
        }
    }

    /// The state of joints `q`.
    pub fn state(&self, q: &JointPos) -> DVec3 {
        DVec3::new(q.slew_rad, q.luff_rad, q.boom_m) * self.scale
    }

    /// The state whose tip is `tip`, by inverse kinematics with the slew nearest to
    /// `slew_ref`.
    pub fn state_at_tip(&self, tip: DVec3, slew_ref: f64) -> DVec3 {
        self.state(&self.crane.ik(tip, slew_ref).joints)
    }

    /// The joints of state `x`.
    pub fn joints(&self, x: DVec3) -> JointPos {
        let q = x / self.scale;
        JointPos {
            slew_rad: q.x,
            luff_rad: q.y,
            boom_m: q.z,
        }
    }

    /// The tip at state `x`.
    pub fn tip(&self, x: DVec3) -> DVec3 {
        self.crane.tip(&self.joints(x))
    }

    /// Whether `x` is within the joint limits.
    pub fn in_box(&self, x: DVec3) -> bool {
        x.cmpge(self.lo).all() && x.cmple(self.hi).all()
    }

    /// A uniform draw from the box whose tip is above the floor, or `None` after 1000
    /// rejections.
    pub fn sample_uniform(&self, rng: &mut ChaCha8Rng) -> Option<DVec3> {
        (0..MAX_TRIES)
            .map(|_| in_box(self.lo, self.hi, rng))
            .find(|x| self.tip(*x).z >= self.floor_z_m)
    }

    /// Largest boom length from the luff pivot to the tip, and largest horizontal
    /// distance of the tip from the slew axis, over the edge from `a` to `b` (m).
    fn radii(&self, a: &JointPos, b: &JointPos) -> (f64, f64) {
        let r = self.crane.tip_offset_m + a.boom_m.max(b.boom_m);
        (r, self.crane.luff_origin.x.abs() + r)
    }

    /// A bound on the tip's speed along the edge from `a` to `b` per unit of the edge's
    /// parameter, so on the length of its tip curve (m): with `R` the boom length and
    /// `U` the tip's distance from the slew axis, `|p'| <= U |ds| + R |dl| + |dt|`.
    pub fn tip_length_bound(&self, a: &JointPos, b: &JointPos) -> f64 {
        let (r, u) = self.radii(a, b);
        let (ds, dl, dt) = deltas(a, b);
        u * ds + r * dl + dt
    }

    /// A bound on the tip curve's second derivative along the edge from `a` to `b` per
    /// unit of the edge's parameter squared (m). In the boom's plane the tip is
    /// `(u, w) = (x0 + r cos l, z0 + r sin l)` with `r` and `l` linear in the parameter,
    /// so `|(u'', w'')| <= 2 |dt| |dl| + R dl^2` and `|(u', w')| <= |dt| + R |dl|`;
    /// slewing at the constant rate `ds` adds the centripetal `U ds^2` and the Coriolis
    /// `2 |u'| |ds|`.
    pub fn curvature_bound(&self, a: &JointPos, b: &JointPos) -> f64 {
        let (r, u) = self.radii(a, b);
        let (ds, dl, dt) = deltas(a, b);
        2.0 * dt * dl + r * dl * dl + u * ds * ds + 2.0 * (dt + r * dl) * ds
    }

    /// The number of chords that keep the edge's tip curve within `chord_tol_m` of
    /// them: a curve with second derivative at most `M` is within `M h^2 / 8` of the
    /// chord over a parameter interval `h`.
    pub fn chords(&self, a: DVec3, b: DVec3) -> usize {
        let m = self.curvature_bound(&self.joints(a), &self.joints(b));
        ((m / (8.0 * self.chord_tol_m)).sqrt().ceil() as usize).max(1)
    }

    /// Appends the tips of the edge from `a` to `b` at the chords' ends, `b`'s included
    /// and `a`'s not.
    pub fn edge_tips(&self, a: DVec3, b: DVec3, out: &mut Vec<DVec3>) {
        let n = self.chords(a, b);
        out.extend((1..=n).map(|k| self.tip(a.lerp(b, k as f64 / n as f64))));
    }
}

/// A uniform draw from the box with corners `lo` and `hi`.
fn in_box(lo: DVec3, hi: DVec3, rng: &mut ChaCha8Rng) -> DVec3 {
    DVec3::new(
        rng.random_range(lo.x..=hi.x),
        rng.random_range(lo.y..=hi.y),
        rng.random_range(lo.z..=hi.z),
    )
}

/// Absolute joint differences (slew, luff, telescope) between `a` and `b`.
fn deltas(a: &JointPos, b: &JointPos) -> (f64, f64, f64) {
    (
        (b.slew_rad - a.slew_rad).abs(),
        (b.luff_rad - a.luff_rad).abs(),
        (b.boom_m - a.boom_m).abs(),
    )
}

/// Uniform draws from the informed set: the prolate spheroid with foci `start` and
/// `goal` of the points whose distances to both sum to less than `cost`.
#[derive(Debug, Clone, Copy)]
pub struct InformedSet {
    centre: DVec3,
    axes: [DVec3; 3],
    /// The focal distance (m).
    pub c_min: f64,
}

impl InformedSet {
    /// The spheroid's frame for foci `start` and `goal`.
    pub fn new(start: DVec3, goal: DVec3) -> InformedSet {
        let d = goal - start;
        let c_min = d.length();
        let e1 = if c_min > 1e-12 { d / c_min } else { DVec3::X };
        let helper = if e1.x.abs() < 0.9 { DVec3::X } else { DVec3::Y };
        let e2 = e1.cross(helper).normalize();
        let e3 = e1.cross(e2);
        InformedSet {
            centre: (start + goal) * 0.5,
            axes: [e1, e2, e3],
            c_min,
        }
    }

    /// A uniform draw from the spheroid for path cost `cost_m` (in the space's metric)
    /// that `accept` (the space's bounds) accepts, or `None` after repeated rejections.
    pub fn sample(
        &self,
        cost_m: f64,
        accept: impl Fn(DVec3) -> bool,
        rng: &mut ChaCha8Rng,
    ) -> Option<DVec3> {
        let a = 0.5 * cost_m;
        let b = 0.5 * (cost_m * cost_m - self.c_min * self.c_min).max(0.0).sqrt();
        (0..MAX_TRIES)
            .map(|_| {
                let u = unit_ball(rng);
                self.centre
                    + self.axes[0] * (a * u.x)
                    + self.axes[1] * (b * u.y)
                    + self.axes[2] * (b * u.z)
            })
            .find(|p| accept(*p))
    }
}

/// A uniform draw from the unit ball.
fn unit_ball(rng: &mut ChaCha8Rng) -> DVec3 {
    loop {
        let v = DVec3::new(
            rng.random_range(-1.0..=1.0),
            rng.random_range(-1.0..=1.0),
            rng.random_range(-1.0..=1.0),
        );
        if v.length_squared() <= 1.0 {
            return v;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crane_core::Scenario;
    use rand::SeedableRng;

    fn crane() -> CraneSpec {
        Scenario::by_name("loading_fence").expect("scenario").crane
    }

    #[test]
    fn the_margin_agrees_with_the_inverse_kinematics() {
        let c = crane();
        let reach = ReachModel::new(&c);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (lo, hi) = reach.bounding_box();
        let (mut inside, mut outside) = (0, 0);
        for _ in 0..20_000 {
            let p = DVec3::new(
                rng.random_range(lo.x - 1.0..hi.x + 1.0),
                rng.random_range(lo.y - 1.0..hi.y + 1.0),
                rng.random_range(lo.z - 1.0..hi.z + 1.0),
            );
            let m = reach.margin(p);
            if m.abs() < 1e-6 {
                continue;
            }
            assert_eq!(m > 0.0, c.reachable(p), "{p}: margin {m}");
            if m > 0.0 {
                inside += 1;
            } else {
                outside += 1;
            }
        }
        assert!(inside > 1000 && outside > 1000);
    }

    #[test]
    fn no_boundary_is_nearer_than_the_margin() {
        let c = crane();
        let reach = ReachModel::new(&c);
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let space = TipSpace::new(&c, 0.0);
        for _ in 0..2000 {
            let p = space.sample_uniform(&mut rng).expect("sample");
            let m = reach.margin(p);
            for _ in 0..20 {
                let dir = unit_ball(&mut rng).normalize_or_zero();
                let q = p + dir * (0.999 * m);
                assert!(c.reachable(q), "{q} within {m} of {p} is outside");
            }
        }
    }

    #[test]
    fn an_edge_through_the_inner_boundary_leaves_the_reach() {
        let c = crane();
        let reach = ReachModel::new(&c);
        // Both ends reachable on either side of the slew axis, the middle over it.
        let a = DVec3::new(6.0, 0.0, 6.0);
        let b = DVec3::new(-6.0, 0.5, 6.0);
        assert!(c.reachable(a) && c.reachable(b));
        assert!(!reach.segment_inside(a, b, 1e-3));
        let d = DVec3::new(0.0, 6.0, 6.0);
        assert!(reach.segment_inside(a, a.lerp(d, 0.3), 1e-3));
    }

    #[test]
    fn informed_draws_lie_in_the_spheroid() {
        let c = crane();
        let space = TipSpace::new(&c, 0.0);
        let (s, g) = (DVec3::new(-3.0, 7.0, 4.3), DVec3::new(-4.3, 0.0, 5.7));
        let set = InformedSet::new(s, g);
        let cost = 1.3 * set.c_min;
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for _ in 0..1000 {
            let inside = |p: DVec3| space.in_box(p) && space.reach.contains(p);
            let p = set.sample(cost, inside, &mut rng).expect("sample");
            assert!(p.distance(s) + p.distance(g) <= cost + 1e-9);
        }
    }
}
