//! A lower bound on the transport time of a task that no planner can beat on the crane.
//!
//! # Derivation
//! An episode succeeds at the first control step at which the payload centre is within
//! the reach tolerance `tol` of the target `T`. Where can the boom tip be at that moment?
//! The hook centre hangs at most `a` (rope length plus the hook's radius, 1 % more for the
//! rope's stretch) from the tip, and the rope leans at most `theta_thr` from the vertical
//! (a larger swing ends the episode); the payload centre is at most `b` (the hook's radius,
//! the sling and the payload's radius) from the hook centre, in any direction. So the tip
//! lies within `rho = tol + a sin(theta_thr) + b` of `T` horizontally, and between
//! `T.z - tol + a cos(theta_thr) - b` and `T.z + tol + a + b` in height. This region holds
//! every pose from which the payload can be at the target, a payload that leads or trails
//! its tip on a swing included.
//!
//! Each joint must travel at least from its start position (the tip over the payload at
//! rest, turned towards the target as the environment starts it) to the nearest of its
//! values over that region:
//! - slew: the region's bearings from the slew axis are those of `T` within
//!   `asin(rho / d)`, `d` the horizontal distance of `T` from the axis (every bearing when
//!   `rho >= d`);
//! - luff and telescope: in the boom's vertical plane the tip is at distance
//!   `reach = tip_offset + telescope` from the luff pivot at angle `luff`; over the region
//!   (radius from the axis within `d -+ rho`, height as above, a rectangle in that plane)
//!   the reach lies between the rectangle's nearest and farthest points from the pivot,
//!   and the angle between its corners' angles.
//!
//! A joint starts at rest and is limited to its URDF velocity `v` and acceleration `a`; it
//! need not stop at the target. The actuators integrate the velocity before the position
//! (semi-implicit Euler, substep `dt`), so after `n` substeps a joint has covered at most
//! `dt * sum_k min(k a dt, v)`, slightly more than the continuous `a t^2 / 2`; the bound
//! uses that exact sum. The transport time is at least the slowest joint's minimum time.
//! It does not depend on the planner, and the lift-off and set-down heights enter through
//! the region's heights and the start pose.

use glamx::DVec3;

use crate::crane::JointLimit;
use crate::episode::Task;
use crate::scenario::Scenario;

/// Stretch of the rope allowed for in the hook's distance from the tip.
const ROPE_STRETCH: f64 = 1.01;

/// The lower bound of a task and each joint's part of it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeBound {
    /// The bound: the largest of `joint_s` (s).
    pub time_s: f64,
    /// The least travel of each joint `[slew rad, luff rad, telescope m]`.
    pub travel: [f64; 3],
    /// Each joint's minimum time for its travel (s).
    pub joint_s: [f64; 3],
}

/// The least time (s) in which a joint starting at rest covers `distance` under `lim`,
/// integrated as the actuators do in substeps of `dt`: the first `n dt` with
/// `dt * sum_{k=1..n} min(k a dt, v) >= distance`.
pub fn joint_min_time(distance: f64, lim: &JointLimit, dt: f64) -> f64 {
    if !(distance > 0.0) {
        return 0.0;
    }
    let (v, a) = (lim.velocity, lim.acceleration);
    // Substeps until the speed limit is reached, and the distance covered by then.
    let k_max = (v / (a * dt) + 1e-9).floor();
    let ramp = dt * a * dt * k_max * (k_max + 1.0) / 2.0;
    let n = if distance <= ramp {
        // k_max (k_max + 1) / 2 >= distance / (a dt^2): the least such n.
        let c = distance / (a * dt * dt);
        let mut n = ((-1.0 + (1.0 + 8.0 * c).sqrt()) / 2.0).ceil().max(1.0);
        while n > 1.0 && (n - 1.0) * n / 2.0 >= c {
            n -= 1.0;
        }
        while n * (n + 1.0) / 2.0 < c {
            n += 1.0;
        }
        n
    } else {
        k_max + ((distance - ramp) / (v * dt)).ceil()
    };
    n * dt
}

/// Distance from `x` to the interval `[lo, hi]` (0 inside it).
fn outside(x: f64, lo: f64, hi: f64) -> f64 {
    (lo - x).max(x - hi).max(0.0)
}

/// The transport-time lower bound of `task` (see the module docs).
pub fn transport_time_lower_bound(task: &Task) -> TimeBound {
    let s: &Scenario = &task.scenario;
    let c = &s.crane;
    let t = task.target;
    let q0 = s.start_joints(t);
    let thr = s.limits.theta_thr_rad();
    let tol = s.limits.reach_tol_m;
    let a = ROPE_STRETCH * (s.rope.length_m + s.hook.radius_m);
    let b = s.hook.radius_m + s.hook.sling_m + s.payload.radius_m;
    let rho = tol + a * thr.sin() + b;
    let (z_lo, z_hi) = (t.z - tol + a * thr.cos() - b, t.z + tol + a + b);

    // Slew.
    let p = t - c.slew_origin;
    let d = p.x.hypot(p.y);
    let slew = if rho >= d {
        0.0
    } else {
        let bearing = p.y.atan2(p.x);
        let diff = (bearing - q0.slew_rad).rem_euclid(std::f64::consts::TAU);
        let diff = diff.min(std::f64::consts::TAU - diff);
        (diff - (rho / d).asin()).max(0.0)
    };

    // Luff and telescope, in the boom's vertical plane about the luff pivot.
    let (u_lo, u_hi) = (
        (d - rho).max(0.0) - c.luff_origin.x,
        d + rho - c.luff_origin.x,
    );
    let base = c.slew_origin.z + c.luff_origin.z;
    let (w_lo, w_hi) = (z_lo - base, z_hi - base);
    let corners = [(u_lo, w_lo), (u_lo, w_hi), (u_hi, w_lo), (u_hi, w_hi)];
    let nearest = DVec3::new(outside(0.0, u_lo, u_hi), outside(0.0, w_lo, w_hi), 0.0).length();
    let farthest = corners.iter().map(|(u, w)| u.hypot(*w)).fold(0.0, f64::max);
    let reach0 = c.tip_offset_m + q0.boom_m;
    let telescope = outside(reach0, nearest, farthest);
    // The corners' angles bound the rectangle's unless it holds the pivot or reaches
    // behind it across the horizontal (where atan2 wraps): then no bound on the luff.
    let wraps = nearest == 0.0 || (u_lo < 0.0 && w_lo < 0.0 && w_hi > 0.0);
    let luff = if wraps {
        0.0
    } else {
        let angles = corners.map(|(u, w)| w.atan2(u));
        let lo = angles.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = angles.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        outside(q0.luff_rad, lo, hi)
    };

    let travel = [slew, luff, telescope];
    let dt = s.limits.control_period_s / f64::from(s.limits.physics_substeps);
    let limits = c.limits();
    let joint_s = [0, 1, 2].map(|k| joint_min_time(travel[k], &limits[k], dt));
    TimeBound {
        time_s: joint_s.iter().copied().fold(0.0, f64::max),
        travel,
        joint_s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lim(v: f64, a: f64) -> JointLimit {
        JointLimit {
            lower: -10.0,
            upper: 10.0,
            velocity: v,
            acceleration: a,
        }
    }

    #[test]
    fn a_joint_covers_at_most_the_discrete_ramp_then_the_speed_limit() {
        let dt = 0.1;
        let l = lim(0.4, 0.4);
        // Speeds 0.04, 0.08, ... reach 0.4 after 10 substeps; by then 0.1 * 0.04 * 55 = 0.22.
        assert!((joint_min_time(0.22, &l, dt) - 1.0).abs() < 1e-12);
        assert!((joint_min_time(0.2201, &l, dt) - 1.1).abs() < 1e-12);
        // Then 0.04 per substep: 0.22 + 0.04 * 20 = 1.02 m in 30 substeps.
        assert!((joint_min_time(1.02, &l, dt) - 3.0).abs() < 1e-12);
        assert!((joint_min_time(1.0201, &l, dt) - 3.1).abs() < 1e-12);
        // 0.004 after one substep, 0.012 after two.
        assert!((joint_min_time(0.004, &l, dt) - 0.1).abs() < 1e-12);
        assert!((joint_min_time(0.005, &l, dt) - 0.2).abs() < 1e-12);
        assert_eq!(joint_min_time(0.0, &l, dt), 0.0);
        // Never below the continuous bound less one substep.
        for d in [0.01, 0.1, 0.5, 2.0, 7.0] {
            let cont = if d < 0.2 {
                (2.0 * d / 0.4_f64).sqrt()
            } else {
                d / 0.4 + 0.5
            };
            let t = joint_min_time(d, &l, dt);
            assert!(t >= cont - dt && t <= cont + dt, "{d}: {t} vs {cont}");
        }
    }
}
