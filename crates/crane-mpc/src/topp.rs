//! Time-optimal timing of a tip path under the joints' own limits, after TOPP-RA
//! (Pham and Pham 2018): the path is blended at its corners, sampled densely, mapped to
//! the joints by inverse kinematics, and the fastest speed profile `s_dot(s)` is found
//! under every joint's speed and acceleration limit.
//!
//! Along a path `q(s)` (arc length `s` of the tip), a joint moves at `q' s_dot` and
//! accelerates at `q' s_ddot + q'' s_dot^2`. With `x = s_dot^2` and `u = s_ddot`
//! constant over each interval (`x_{i+1} = x_i + 2 u_i ds_i`), every limit is linear in
//! `(x_i, u_i)`: `(q'_k)^2 x_i <= v_k^2` and `|q'_k u_i + q''_k x_i| <= a_k`. A backward
//! pass computes, for each node, the largest `x` from which the path can still come to
//! rest at its end (the controllable set `[0, K_i]`: a one-dimensional linear
//! programme per node, solved exactly by intersecting half-lines); a forward pass then
//! takes the largest admissible acceleration that stays within the next node's set.
//! The result starts and ends at rest and is time-optimal for the discretised problem.

use crane_core::{CraneSpec, DVec3};

/// Replaces every corner of the polyline `pts` by a quadratic Bezier arc that departs
/// from the corner by at most `blend_m` (and uses at most 45 % of either segment), and
/// samples the result at about `sample_m`. The ends are kept.
pub fn blend_corners(pts: &[DVec3], blend_m: f64, sample_m: f64) -> Vec<DVec3> {
    let mut out = vec![pts[0]];
    let push_line = |out: &mut Vec<DVec3>, b: DVec3| {
        let a = *out.last().unwrap_or(&b);
        let n = ((b - a).length() / sample_m).ceil().max(1.0) as usize;
        for i in 1..=n {
            out.push(a.lerp(b, i as f64 / n as f64));
        }
    };
    for k in 1..pts.len() {
        let b = pts[k];
        if k + 1 == pts.len() {
            push_line(&mut out, b);
            break;
        }
        let (a, c) = (pts[k - 1], pts[k + 1]);
        let (l0, l1) = ((b - a).length(), (c - b).length());
        let (d0, d1) = ((b - a) / l0, (c - b) / l1);
        let half = 0.5 * (d1 - d0).length(); // sin(turn / 2)
        if half < 1e-6 || blend_m <= 0.0 {
            push_line(&mut out, b);
            continue;
        }
        // The arc's midpoint is r sin(turn / 2) / 2 from the corner.
        let r = (2.0 * blend_m / half).min(0.45 * l0).min(0.45 * l1);
        let (p0, p2) = (b - d0 * r, b + d1 * r);
        push_line(&mut out, p0);
        let n = ((2.0 * r) / sample_m).ceil().max(2.0) as usize;
        for i in 1..=n {
            let t = i as f64 / n as f64;
            let m = 1.0 - t;
            out.push(p0 * (m * m) + b * (2.0 * m * t) + p2 * (t * t));
        }
    }
    out.dedup_by(|b, a| (*b - *a).length() < 1e-9);
    out
}

/// A linear function `c0 + c1 x`.
#[derive(Debug, Clone, Copy)]
struct Lin(f64, f64);

impl Lin {
    fn at(self, x: f64) -> f64 {
        self.0 + self.1 * x
    }
}

/// The limits at one node: `x <= x_max`, and `u` within `[max lo_j(x), min hi_j(x)]`.
#[derive(Debug, Clone, Default)]
struct NodeLimits {
    x_max: f64,
    lo: Vec<Lin>,
    hi: Vec<Lin>,
}

impl NodeLimits {
    fn u_range(&self, x: f64) -> (f64, f64) {
        let lo = self
            .lo
            .iter()
            .map(|l| l.at(x))
            .fold(f64::NEG_INFINITY, f64::max);
        let hi = self
            .hi
            .iter()
            .map(|l| l.at(x))
            .fold(f64::INFINITY, f64::min);
        (lo, hi)
    }

    /// The largest `x` in `[0, x_max]` with some `u` in the node's range and with
    /// `extra_lo(x) <= u <= extra_hi(x)`; 0 when only 0 is.
    fn largest_x(&self, extra_lo: Lin, extra_hi: Lin) -> f64 {
        let mut x_hi = self.x_max;
        let los = self.lo.iter().copied().chain([extra_lo]);
        for l in los {
            for h in self.hi.iter().copied().chain([extra_hi]) {
                // l(x) <= h(x):  (l1 - h1) x <= h0 - l0.
                let (a, b) = (l.1 - h.1, h.0 - l.0);
                if a > 1e-15 {
                    x_hi = x_hi.min(b / a);
                }
            }
        }
        x_hi.max(0.0)
    }
}

/// The slew angle at each of `nodes`: the bearings unwrapped along the path, turned by
/// the multiple of a full turn that keeps them all within the slew limits where one
/// does (the nearest to 0 of those), so that the joints follow the path without a jump.
pub fn path_slews(crane: &CraneSpec, nodes: &[DVec3]) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::with_capacity(nodes.len());
    for n in nodes {
        let p = *n - crane.slew_origin;
        let b = p.y.atan2(p.x);
        let b = match out.last() {
            Some(&prev) => b + ((prev - b) / std::f64::consts::TAU).round() * std::f64::consts::TAU,
            None => b,
        };
        out.push(b);
    }
    let (lo, hi) = out
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &b| {
            (l.min(b), h.max(b))
        });
    let turn = [0.0, -1.0, 1.0, -2.0, 2.0]
        .into_iter()
        .map(|k| k * std::f64::consts::TAU)
        .find(|t| lo + t >= crane.slew.lower - 1e-9 && hi + t <= crane.slew.upper + 1e-9)
        .unwrap_or(0.0);
    out.iter_mut().for_each(|b| *b += turn);
    out
}

/// Joint positions along `nodes` (slew as [`path_slews`]), and their first and second
/// derivatives with respect to the arc length.
fn joint_path(crane: &CraneSpec, nodes: &[DVec3]) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let q: Vec<[f64; 3]> = nodes
        .iter()
        .zip(path_slews(crane, nodes))
        .map(|(n, slew)| crane.ik(*n, slew).joints.to_array())
        .collect();
    derivatives(nodes, &q)
}

/// The tip's first and second derivatives with respect to the arc length.
fn path_derivatives(nodes: &[DVec3]) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let p: Vec<[f64; 3]> = nodes.iter().map(|n| n.to_array()).collect();
    derivatives(nodes, &p)
}

/// First and second derivatives of `q` along `nodes` with respect to the arc length
/// (central differences on the uneven grid; one-sided first and no second derivative
/// at the ends).
fn derivatives(nodes: &[DVec3], q: &[[f64; 3]]) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let m = nodes.len();
    let s: Vec<f64> = std::iter::once(0.0)
        .chain(nodes.windows(2).scan(0.0, |acc, w| {
            *acc += (w[1] - w[0]).length();
            Some(*acc)
        }))
        .collect();
    let mut d1 = vec![[0.0; 3]; m];
    let mut d2 = vec![[0.0; 3]; m];
    for i in 0..m {
        let (a, b) = (i.saturating_sub(1), (i + 1).min(m - 1));
        let (a, b) = if a == b { (0, m - 1) } else { (a, b) };
        for k in 0..3 {
            d1[i][k] = (q[b][k] - q[a][k]) / (s[b] - s[a]).max(1e-12);
        }
        if i > 0 && i + 1 < m {
            let (h0, h1) = (s[i] - s[i - 1], s[i + 1] - s[i]);
            for k in 0..3 {
                let g0 = (q[i][k] - q[i - 1][k]) / h0;
                let g1 = (q[i + 1][k] - q[i][k]) / h1;
                d2[i][k] = 2.0 * (g1 - g0) / (h0 + h1);
            }
        }
    }
    (d1, d2)
}

/// The limits a time-optimal timing keeps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToppLimits {
    /// Fraction of each joint's speed limit.
    pub speed_fraction: f64,
    /// Fraction of each joint's acceleration limit.
    pub accel_fraction: f64,
    /// Bound on the magnitude of the tip's horizontal acceleration (m/s^2): a payload
    /// hanging at rest relative to a tip accelerating at `a` leans `atan(a / g)`, so this
    /// is the swing the timing asks of the controller. Each horizontal axis is held to
    /// this over sqrt(2).
    pub horizontal_accel_m_s2: f64,
}

/// The time-optimal speeds `s_dot` (m/s of the tip along the path) at `nodes` under
/// `lim`, at rest at both ends.
pub fn time_optimal_speeds(crane: &CraneSpec, nodes: &[DVec3], lim: &ToppLimits) -> Vec<f64> {
    let m = nodes.len();
    if m < 2 {
        return vec![0.0; m];
    }
    let (d1, d2) = joint_path(crane, nodes);
    let (p1, p2) = path_derivatives(nodes);
    let (speed_fraction, accel_fraction) = (lim.speed_fraction, lim.accel_fraction);
    let a_h = lim.horizontal_accel_m_s2 / std::f64::consts::SQRT_2;
    let limits = crane.limits();
    let ds: Vec<f64> = nodes.windows(2).map(|w| (w[1] - w[0]).length()).collect();
    // -a <= c_u u + c_x x <= a as bounds on u; x <= x_max where u drops out.
    let add = |n: &mut NodeLimits, c_u: f64, c_x: f64, a: f64| {
        if c_u.abs() > 1e-9 {
            let (lo, hi) = (Lin(-a / c_u, -c_x / c_u), Lin(a / c_u, -c_x / c_u));
            let (lo, hi) = if c_u > 0.0 { (lo, hi) } else { (hi, lo) };
            n.lo.push(lo);
            n.hi.push(hi);
        } else if c_x.abs() > 1e-12 {
            n.x_max = n.x_max.min(a / c_x.abs());
        }
    };
    // The limits of interval i on (x_i, u_i): each joint's at node i, and at node i + 1
    // with x_{i+1} = x_i + 2 ds_i u_i (TOPP-RA's interpolation scheme: the acceleration
    // holds at both ends of the interval).
    let lims: Vec<NodeLimits> = (0..m)
        .map(|i| {
            let mut n = NodeLimits {
                x_max: f64::INFINITY,
                ..NodeLimits::default()
            };
            for k in 0..3 {
                let (v, a) = (
                    limits[k].velocity * speed_fraction,
                    limits[k].acceleration * accel_fraction,
                );
                let (qp, qpp) = (d1[i][k], d2[i][k]);
                if qp.abs() > 1e-9 {
                    n.x_max = n.x_max.min((v / qp).powi(2));
                }
                add(&mut n, qp, qpp, a);
                if i + 1 < m {
                    let (qp1, qpp1) = (d1[i + 1][k], d2[i + 1][k]);
                    add(&mut n, qp1 + 2.0 * ds[i] * qpp1, qpp1, a);
                }
            }
            for axis in 0..2 {
                let (pp, ppp) = (p1[i][axis], p2[i][axis]);
                add(&mut n, pp, ppp, a_h);
                if i + 1 < m {
                    let (pp1, ppp1) = (p1[i + 1][axis], p2[i + 1][axis]);
                    add(&mut n, pp1 + 2.0 * ds[i] * ppp1, ppp1, a_h);
                }
            }
            n
        })
        .collect();

    // Backward: K[i], the largest x at node i from which rest at the end is reachable.
    let mut k = vec![0.0; m];
    for i in (0..m - 1).rev() {
        let h = 2.0 * ds[i];
        // 0 <= x + h u <= K[i + 1]:  u >= -x / h,  u <= (K[i + 1] - x) / h.
        k[i] = lims[i].largest_x(Lin(0.0, -1.0 / h), Lin(k[i + 1] / h, -1.0 / h));
    }

    // Forward: the largest admissible acceleration that stays controllable.
    let mut x = vec![0.0; m];
    for i in 0..m - 1 {
        let h = 2.0 * ds[i];
        let (_, hi) = lims[i].u_range(x[i]);
        let u = hi.min((k[i + 1] - x[i]) / h);
        x[i + 1] = (x[i] + h * u).clamp(0.0, k[i + 1]);
    }
    x.iter().map(|v| v.sqrt()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::ReferenceConfig;
    use crate::reference::{Reference, direct_path};
    use crane_core::{Scenario, Task};
    use std::sync::Arc;

    fn scenario(name: &str) -> Arc<Scenario> {
        Arc::new(Scenario::by_name(name).expect("scenario"))
    }

    /// Joint positions of the reference sampled every `dt`.
    fn joints(s: &Scenario, r: &Reference, dt: f64) -> Vec<[f64; 3]> {
        let n = (r.duration_s() / dt).ceil() as usize + 1;
        let tips: Vec<DVec3> = (0..=n).map(|k| r.at(k as f64 * dt).pos).collect();
        tips.iter()
            .zip(path_slews(&s.crane, &tips))
            .map(|(t, slew)| s.crane.ik(*t, slew).joints.to_array())
            .collect()
    }

    #[test]
    fn the_joints_stay_within_their_fractions_of_the_limits() {
        let cfg = ReferenceConfig::default();
        for name in ["loading_free", "unloading_fence"] {
            let s = scenario(name);
            let limits = s.crane.limits();
            for seed in 0..4 {
                let task = Task::sample(Arc::clone(&s), seed);
                let plan = direct_path(&task, &cfg);
                let r = Reference::new(&s, &plan.waypoints, &cfg).expect("reference");
                // Sampled at the control period, as the controllers read it.
                let dt = s.limits.control_period_s;
                let q = joints(&s, &r, dt);
                for k in 0..3 {
                    let v = limits[k].velocity * cfg.joint_speed_fraction;
                    let a = limits[k].acceleration * cfg.joint_accel_fraction;
                    for w in q.windows(3) {
                        let (v0, v1) = ((w[1][k] - w[0][k]) / dt, (w[2][k] - w[1][k]) / dt);
                        assert!(v1.abs() <= v * 1.02 + 1e-6, "{name} {seed} joint {k}: {v1}");
                        let acc = (v1 - v0) / dt;
                        assert!(
                            acc.abs() <= a * 1.05 + 1e-3,
                            "{name} {seed} joint {k}: {acc}"
                        );
                    }
                }
                // The tip's horizontal acceleration, from positions a control period
                // apart.
                let n = (r.duration_s() / dt).ceil() as usize;
                let p: Vec<DVec3> = (0..=n).map(|k| r.at(k as f64 * dt).pos).collect();
                for w in p.windows(3) {
                    let acc = (w[2] - 2.0 * w[1] + w[0]) / (dt * dt);
                    let h = acc.truncate().length();
                    assert!(h <= cfg.max_accel_m_s2 * 1.05 + 1e-3, "{name} {seed}: {h}");
                }
                assert_eq!(r.at(r.duration_s() + 1.0).pos, r.goal());
            }
        }
    }

    /// Along the boom's axis only the telescope moves: without the horizontal bound the
    /// fastest profile is the trapezoid of its (scaled) limits, `D / v + v / a`.
    #[test]
    fn a_telescope_only_path_takes_the_trapezoids_time() {
        let s = scenario("loading_free");
        let cfg = ReferenceConfig {
            max_accel_m_s2: 10.0,
            ..ReferenceConfig::default()
        };
        let q = crane_core::JointPos {
            slew_rad: 2.0,
            luff_rad: 0.4,
            boom_m: 5.0,
        };
        let a_tip = s.crane.tip(&q);
        let b_tip = s.crane.tip(&crane_core::JointPos { boom_m: 9.0, ..q });
        let r = Reference::new(&s, &[a_tip, b_tip], &cfg).expect("reference");
        let lim = s.crane.telescope;
        let (v, a) = (
            lim.velocity * cfg.joint_speed_fraction,
            lim.acceleration * cfg.joint_accel_fraction,
        );
        let want = 4.0 / v + v / a;
        assert!(
            (r.duration_s() - want).abs() < 0.01 * want,
            "{} vs {want}",
            r.duration_s()
        );
    }

    #[test]
    fn corners_are_blended_within_the_distance_and_passed_without_stopping() {
        let s = scenario("loading_free");
        let cfg = ReferenceConfig::default();
        let task = Task::sample(Arc::clone(&s), 1);
        let plan = direct_path(&task, &cfg);
        let w = &plan.waypoints;
        let nodes = blend_corners(w, cfg.blend_m, cfg.sample_m);
        // Every node is within blend_m of the polyline.
        for n in &nodes {
            let d = w
                .windows(2)
                .map(|seg| {
                    let (a, b) = (seg[0], seg[1]);
                    let t = ((*n - a).dot(b - a) / (b - a).length_squared()).clamp(0.0, 1.0);
                    (*n - a.lerp(b, t)).length()
                })
                .fold(f64::INFINITY, f64::min);
            assert!(d <= cfg.blend_m + 1e-9, "{n} is {d} m off the path");
        }
        // The speed near each corner stays well above rest.
        let lim = ToppLimits {
            speed_fraction: 0.9,
            accel_fraction: 0.6,
            horizontal_accel_m_s2: 0.25,
        };
        let speeds = time_optimal_speeds(&s.crane, &nodes, &lim);
        for corner in &w[1..w.len() - 1] {
            let (i, _) = nodes
                .iter()
                .enumerate()
                .min_by(|a, b| {
                    (*a.1 - *corner)
                        .length()
                        .total_cmp(&(*b.1 - *corner).length())
                })
                .expect("nodes");
            assert!(
                speeds[i] > 0.05,
                "speed {} at the corner {corner}",
                speeds[i]
            );
        }
        assert_eq!(speeds[0], 0.0);
        assert_eq!(*speeds.last().expect("speeds"), 0.0);
    }
}
