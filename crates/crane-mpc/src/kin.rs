//! Boom-tip kinematics the controllers need beyond crane-core: the Jacobian of the tip
//! with respect to the joints and its closed-form inverse, and the command shaping that
//! picks joint targets so that the position-controlled actuators reach a planned joint
//! speed at the end of a control period.

use crane_core::{Actuator, CraneSpec, DVec3, JointLimit, JointPos};

/// Geometry of the tip at a joint position, in the slew plane.
#[derive(Debug, Clone, Copy, PartialEq)]
struct SlewPlane {
    /// Unit radial direction (horizontal, from the slew axis).
    radial: DVec3,
    /// Unit tangential direction (horizontal, direction of increasing slew).
    tangential: DVec3,
    /// Horizontal distance of the tip from the slew axis (m).
    radius_m: f64,
    /// Luff pivot to tip (m).
    reach_m: f64,
    /// Luff angle (rad).
    luff_rad: f64,
}

fn slew_plane(crane: &CraneSpec, q: &JointPos) -> SlewPlane {
    let reach_m = crane.tip_offset_m + q.boom_m;
    let (ss, cs) = q.slew_rad.sin_cos();
    SlewPlane {
        radial: DVec3::new(cs, ss, 0.0),
        tangential: DVec3::new(-ss, cs, 0.0),
        radius_m: crane.luff_origin.x + reach_m * q.luff_rad.cos(),
        reach_m,
        luff_rad: q.luff_rad,
    }
}

/// The tip velocity (m/s) of joint speeds `qd` `[slew rad/s, luff rad/s, boom m/s]` at `q`.
pub fn tip_velocity(crane: &CraneSpec, q: &JointPos, qd: [f64; 3]) -> DVec3 {
    let g = slew_plane(crane, q);
    let (sl, cl) = g.luff_rad.sin_cos();
    let v_t = g.radius_m * qd[0];
    let v_r = -g.reach_m * sl * qd[1] + cl * qd[2];
    let v_z = g.reach_m * cl * qd[1] + sl * qd[2];
    g.tangential * v_t + g.radial * v_r + DVec3::Z * v_z
}

/// Rows of the inverse Jacobian at `q`: joint speed `i` is `rows[i] . v` for a tip
/// velocity `v` (world frame, m/s). Exact away from the slew axis (radius > 0).
pub fn inverse_jacobian(crane: &CraneSpec, q: &JointPos) -> [DVec3; 3] {
    let g = slew_plane(crane, q);
    let (sl, cl) = g.luff_rad.sin_cos();
    let radius = g.radius_m.max(0.05);
    [
        g.tangential / radius,
        (g.radial * -sl + DVec3::Z * cl) / g.reach_m,
        g.radial * cl + DVec3::Z * sl,
    ]
}

/// Joint speeds for a tip velocity at `q`.
pub fn joint_speeds(crane: &CraneSpec, q: &JointPos, v: DVec3) -> [f64; 3] {
    let rows = inverse_jacobian(crane, q);
    [rows[0].dot(v), rows[1].dot(v), rows[2].dot(v)]
}

/// Position and speed a joint ends a control period with when its actuator tracks
/// `target` for `substeps` steps of `dt_s` from position `pos` and speed `vel`.
fn end_state(
    pos: f64,
    vel: f64,
    target: f64,
    lim: &JointLimit,
    substeps: u32,
    dt_s: f64,
) -> (f64, f64) {
    let mut a = Actuator { pos, vel };
    for _ in 0..substeps {
        a.step(target, lim, dt_s);
    }
    (a.pos, a.vel)
}

/// The joint target that makes the actuator end the control period as near as it can
/// to the state a constant acceleration from speed `vel` to speed `want` would reach
/// (position `pos + (vel + want) T / 2` and speed `want`, T the period of `substeps`
/// steps of `dt_s`), the distance being `|dp|^2 + (T |dv|)^2`.
///
/// Two candidates, each checked by simulating the actuator over the period:
/// - the target whose end speed is `want`, found by bisection (the end speed grows
///   with the target's distance ahead, except within a joint's stopping distance);
/// - the target whose braking curve passes through the wanted end state (a joint
///   wanted at rest gets a target where it is wanted, and stays there).
pub fn target_for_speed(
    pos: f64,
    vel: f64,
    want: f64,
    lim: &JointLimit,
    substeps: u32,
    dt_s: f64,
) -> f64 {
    let period = dt_s * f64::from(substeps);
    let want_pos = pos + 0.5 * (vel + want) * period;
    let miss = |t: f64| {
        let (p, v) = end_state(pos, vel, t, lim, substeps, dt_s);
        (p - want_pos).powi(2) + (period * (v - want)).powi(2)
    };
    // The braking curve of the actuator (`Actuator::step`): speed
    // sqrt(h^2 + 2 a e) - h at distance e from the target, h = a dt / 2.
    let stop = want * want / (2.0 * lim.acceleration) + 0.5 * want.abs() * dt_s;
    let brake = lim.clamp(want_pos + want.signum() * stop);
    let speed = speed_match(pos, vel, want, lim, substeps, dt_s);
    if miss(brake) <= miss(speed) {
        brake
    } else {
        speed
    }
}

/// The lowest target (within reach of the period) whose end speed is at least `want`,
/// by bisection; the nearest bound where none is.
fn speed_match(pos: f64, vel: f64, want: f64, lim: &JointLimit, substeps: u32, dt_s: f64) -> f64 {
    let period = dt_s * f64::from(substeps);
    // Far enough to reach full speed from standstill and still not brake.
    let span =
        lim.velocity * period + lim.velocity * lim.velocity / lim.acceleration + vel.abs() * period;
    let (mut lo, mut hi) = (lim.clamp(pos - span), lim.clamp(pos + span));
    let f = |t: f64| end_state(pos, vel, t, lim, substeps, dt_s).1;
    if f(hi) <= want {
        return hi;
    }
    if f(lo) >= want {
        return lo;
    }
    // 1e-9 (rad or m) is far below what the actuators resolve.
    while hi - lo > 1e-9 {
        let mid = 0.5 * (lo + hi);
        if f(mid) >= want {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Joint targets that bring each joint from `q`, `qd` to the speeds `want` at the end
/// of one control period of `substeps` actuator steps of `dt_s`.
pub fn targets_for_speeds(
    crane: &CraneSpec,
    q: &JointPos,
    qd: [f64; 3],
    want: [f64; 3],
    substeps: u32,
    dt_s: f64,
) -> JointPos {
    let lims = crane.limits();
    let pos = q.to_array();
    let mut t = [0.0; 3];
    for i in 0..3 {
        let w = want[i].clamp(-lims[i].velocity, lims[i].velocity);
        t[i] = target_for_speed(pos[i], qd[i], w, &lims[i], substeps, dt_s);
    }
    JointPos::from_array(t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crane_core::Scenario;

    #[test]
    fn inverse_jacobian_inverts_the_finite_difference_jacobian() {
        let s = Scenario::by_name("loading_free").expect("scenario");
        let c = &s.crane;
        for q in [
            JointPos::from_array([0.3, 0.4, 6.0]),
            JointPos::from_array([2.5, -0.1, 11.0]),
            JointPos::from_array([-1.9, 1.2, 4.2]),
        ] {
            let qd = [0.1, -0.05, 0.3];
            let h = 1e-6;
            let mut qa = q.to_array();
            for i in 0..3 {
                qa[i] += qd[i] * h;
            }
            let fd = (c.tip(&JointPos::from_array(qa)) - c.tip(&q)) / h;
            let v = tip_velocity(c, &q, qd);
            assert!((fd - v).length() < 1e-5, "{fd} vs {v}");
            let back = joint_speeds(c, &q, v);
            for i in 0..3 {
                assert!((back[i] - qd[i]).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn target_for_speed_reaches_the_wanted_end_speed() {
        let lim = JointLimit {
            lower: -3.0,
            upper: 3.0,
            velocity: 0.26,
            acceleration: 0.26,
        };
        let (n, dt) = (6, 0.1 / 6.0);
        for (vel, want) in [
            (0.0, 0.02),
            (0.1, 0.12),
            (0.2, 0.18),
            (-0.1, -0.08),
            (0.05, 0.03),
            (0.0, 0.0),
        ] {
            let t = target_for_speed(0.0, vel, want, &lim, n, dt);
            let (p, v) = end_state(0.0, vel, t, &lim, n, dt);
            let want_pos = 0.5 * (vel + want) * 0.1;
            assert!((v - want).abs() < 2e-3, "vel {vel} want {want} got {v}");
            assert!(
                (p - want_pos).abs() < 2e-3,
                "vel {vel} want {want} got pos {p}"
            );
        }
        // At rest, told to stay at rest: the target is where the joint is.
        let t = target_for_speed(0.3, 0.0, 0.0, &lim, n, dt);
        assert!((t - 0.3).abs() < 1e-9, "target {t}");
        // Beyond the acceleration limit: as close as possible, at full authority.
        let t = target_for_speed(0.0, 0.0, 0.2, &lim, n, dt);
        let (_, got) = end_state(0.0, 0.0, t, &lim, n, dt);
        assert!((got - 0.026).abs() < 1e-3, "got {got}");
    }
}
