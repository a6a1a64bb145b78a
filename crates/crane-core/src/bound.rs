//! Lower bounds, from the joints' limits, on the time of a task that no planner can beat
//! on the crane: until the payload first reaches the target
//! ([`transport_time_lower_bound`]), until it is placed
//! ([`placement_time_lower_bound`]) and until it is set down
//! ([`set_down_time_lower_bound`]); and a reference time that is no bound
//! ([`time_reference`]).
//!
//! # Derivation (the reach)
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
//!
//! # The settled endings
//! After the first reach a lift ends in one of two ways (`SuccessSpec`). A *placement*
//! holds the payload in the air: at the end its centre is within `tol =
//! success.placement_tol_m` of the target `T`, the swing (the angle of the line from the
//! tip to the hook's centre from the downward vertical) is at most `s =
//! success.max_residual_swing_deg` and the payload is still. A *set-down* lowers it onto
//! its support: it touches down while its centre is over the target region (within `tol`
//! of the region's rectangle), and at the end it rests there with its centre within `tol`
//! of its resting centre `rest` below the target, the payload still, and the boom tip
//! over it: horizontally within `w = tol + L sin s` of `rest` (0.41 m on the shipped
//! scenes), where a settled hanging load would leave it; that condition, the ending's
//! own, is the set-down's end window. The bounds are on the time from the start to the first instant
//! at which the ending's conditions hold (after the touchdown, for the set-down); the
//! settle window that follows is not counted. They use only where those conditions put
//! the load, not its speed or the sling's pull.
//!
//! ## The load below the tip
//! The hook's centre is at most `a0 = L + r_h` (the rope's length and the hook's radius)
//! from the tip, the payload's centre at most `b0 = r_h + sling + r_p` from the hook's
//! centre, in any direction: the hook is a ball that turns freely between its two joints
//! and the sling a rigid arm on a spherical joint. The chain's joints open under load, all
//! together by at most `e`, 1 % of `a0` (the simulation's limit on the rope's stretch; it
//! measures 0.5 % of `L` on the rope's joints under its acceptance profile, crane-sim's
//! docs). With the swing at most `s`, the hook's centre is horizontally within `(a0 + e')
//! sin s` of the tip, `e'` what the rope's joints open, so where the payload's centre is
//! within `tol` of a point `E`, the tip is horizontally within `tol + a0 sin s + b0 + e`
//! of `E` (1.34 m on the shipped scenes) and at most `tol + a0 + b0 + e` above it; with
//! the swing under 90 degrees the hook is below the tip, so the tip is at most
//! `tol + b0 + e` below `E`.
//!
//! The payload may lie up to `b0` to the side of its hook: the ending's conditions bound
//! the rope's swing, not the sling's, so the narrower window `tol + a0 sin s` (0.41 m),
//! the payload right under its hook, is not a bound. Two states meet the conditions
//! outside it. A column resting on a flat support is in equilibrium rolled to any angle
//! about its axis; a pull on the rope after the touchdown rolls it a quarter turn, and
//! then its sling point is `sling + r_p` (0.75 m) to the side, at the height of its
//! centre, and the rope carrying the hook alone hangs straight down above that point: the
//! sling pulls nothing, the swing is 0, the column is still. In the air, the light hook
//! (30 kg between the rope and the 200 kg payload) has a fast swing of its own in which
//! the payload hardly moves; where it cancels the rope's lean in the slow swing of the
//! whole load, the rope is vertical while the sling leans, and around a turning point of
//! the slow swing the payload's speed, its displacement over the last second, is about 0.
//!
//! ## Windows
//! Each ending confines the tip to windows: horizontally within a distance of a point or
//! of a rectangle, between two heights.
//! - Placement, at the end: within `tol + a0 sin s + b0 + e` of `T` horizontally, at most
//!   `T.z + tol + a0 + b0 + e` high. Here the bound assumes that the rope carries the
//!   load in the air: taut, its links in line, its end at least `L` from the tip (the
//!   joints open, not close, under the pull), and the hook's centre within `r_h` of that
//!   end; so the tip is at least `(L - r_h) cos s` above the hook's centre, at least
//!   `T.z - tol - b0 - e + (L - r_h) cos s` high. That floor binds only where the start
//!   is below it, not on the shipped scenes.
//! - Set-down, at the end: horizontally within `w` of `rest`, the ending's condition on
//!   the tip; in height as the placement's about `rest`, but the rope may be slack (the
//!   support carries the load and the tip is lowered after the touchdown until it does),
//!   so the tip is only above the hook: at least `rest.z - tol - b0 - e` high.
//! - Set-down, at the touchdown: here the bound assumes that the support's top is flat
//!   and level at `top = rest.z - r_p` over the target region (the truck bed's floor and
//!   the ground of the shipped scenes), and that the rope still carries the payload at
//!   its first contact (taut as above). The payload's centre is then over the support and
//!   not inside it, at least `top` high, and at most `hypot(length / 2, r_p)` above the
//!   contact point (the farthest point of a column from its centre), which is at most
//!   `top` high; its centre is within `tol` of the region's rectangle. So the tip is
//!   horizontally within `tol + a0 sin(theta_thr) + b0 + e` of the rectangle, at least
//!   `top - b0 - e + (L - r_h) cos(theta_thr)` and at most
//!   `top + hypot(length / 2, r_p) + b0 + a0 + e` high. The touchdown window binds a joint
//!   only where the start is below it or far to its side, not on the shipped scenes,
//!   where the end window decides.
//!
//! A window's joint values: the slew's are the window's bearings from the slew axis
//! (every bearing where the window holds the axis; else, the window being convex, those
//! of the discs about the rectangle's corners); the luff's and the telescope's, as for
//! the reach, those over the rectangle in the boom's plane spanned by the window's
//! least and greatest distances from the axis and its heights (the tip ahead of the
//! slew axis, as the pivot ahead of it and the luff's range up to 75 degrees put it).
//! Every pose with the tip in the window has its joints in these spans.
//!
//! ## Joint paths
//! A joint starts at rest, at its start value, and its path enters its span of the
//! touchdown window (for the set-down) and ends in its span of the end window, both cut
//! to the joint's limits (it cannot end outside them, and the slew cannot pass them), so
//! it is at least as long as the shortest such path (`visit`; for the slew, over the
//! spans' equivalents a turn apart). Its speed after `k` substeps is at most `min(k a dt,
//! v)` whichever way it moves, so covering a path of that length takes at least
//! [`joint_min_time`] of it, the stops and turns of the path aside. The bound is the
//! slowest joint's. A joint's time is thus at least its time to either window, and more
//! where the two lie on opposite sides of its start.
//!
//! The touchdown's speed limit is left out: it bounds the speed of the payload's contact
//! point, not the tip's, and the two differ by the swing's motion, which the conditions do
//! not bound (a swinging load passes a turning point at rest while its tip moves on), so
//! it puts no rigorous limit on the joints' speeds or on when they may arrive.

use glamx::DVec3;

use crate::crane::{CraneSpec, JointLimit, JointPos};
use crate::episode::Task;
use crate::scenario::Scenario;

/// Stretch of the rope allowed for in the hook's distance from the tip.
const ROPE_STRETCH: f64 = 1.01;

/// The lower bound of a task and each joint's part of it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeBound {
    /// The bound: the largest of `joint_s` (s).
    pub time_s: f64,
    /// The least travel of each joint `[slew rad, luff rad, telescope m]` (for the
    /// set-down, the length of its path through the touchdown's window to the end's).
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

/// The transport-time lower bound of `task` (see the module docs). It is the bound of the
/// reach criterion, loose by design: at the first reach the rope may lean up to
/// `theta_thr`, so the tip may be up to `rho` (2.29 m on the shipped scenes) from over the
/// target.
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

// ------------------------------------------------------------------ settled endings

/// The lengths of the load below the boom tip, from a scenario.
struct Chain {
    /// Rope plus the hook's radius: the farthest the hook's centre is from the tip with
    /// the rope unstretched (m).
    a0: f64,
    /// The hook's radius, the sling and the payload's radius: the farthest the payload's
    /// centre is from the hook's centre with the sling joint closed (m).
    b0: f64,
    /// What the joints of the chain may open, all together: 1 % of `a0` (m).
    e: f64,
    /// The least distance from the tip to the hook's centre while the rope is taut: the
    /// rope's end at least its length from the tip, the hook's centre within its radius
    /// of that end (m).
    taut: f64,
}

impl Chain {
    fn of(s: &Scenario) -> Chain {
        let a0 = s.rope.length_m + s.hook.radius_m;
        Chain {
            a0,
            b0: s.hook.radius_m + s.hook.sling_m + s.payload.radius_m,
            e: (ROPE_STRETCH - 1.0) * a0,
            taut: (s.rope.length_m - s.hook.radius_m).max(0.0),
        }
    }
}

/// Boom-tip positions: horizontally within `radius` of the rectangle centred on
/// `center` (its x, y) with half extents `half` (a point where they are 0), at heights
/// from `z_lo` to `z_hi`.
#[derive(Debug, Clone, Copy)]
struct TipWindow {
    center: DVec3,
    half: [f64; 2],
    radius: f64,
    z_lo: f64,
    z_hi: f64,
}

/// An interval of a joint's values, `(-inf, inf)` where the window does not bound it.
type Span = (f64, f64);

const ANY: Span = (f64::NEG_INFINITY, f64::INFINITY);

/// `x` wrapped into `(-pi, pi]`.
fn wrap_pi(x: f64) -> f64 {
    let t = x.rem_euclid(std::f64::consts::TAU);
    if t > std::f64::consts::PI {
        t - std::f64::consts::TAU
    } else {
        t
    }
}

/// The values of each joint `[slew (a bearing, rad), luff (rad), telescope (m)]` over
/// the poses that put the tip in `w` (see the module docs, "Windows").
fn joint_spans(c: &CraneSpec, w: &TipWindow) -> [Span; 3] {
    // Horizontally, about the slew axis.
    let p = w.center - c.slew_origin;
    let [hx, hy] = w.half;
    let corners = [(-hx, -hy), (-hx, hy), (hx, -hy), (hx, hy)].map(|(dx, dy)| (p.x + dx, p.y + dy));
    let near = outside(0.0, p.x - hx, p.x + hx).hypot(outside(0.0, p.y - hy, p.y + hy));
    let far = corners.iter().map(|(x, y)| x.hypot(*y)).fold(0.0, f64::max);
    let slew = if near <= w.radius {
        ANY
    } else {
        // The window is convex and leaves out the axis: its bearings are those of the
        // discs about the rectangle's corners, within half a turn of the centre's.
        let mid = p.y.atan2(p.x);
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (x, y) in corners {
            let rel = wrap_pi(y.atan2(x) - mid);
            let spread = (w.radius / x.hypot(y)).asin();
            lo = lo.min(rel - spread);
            hi = hi.max(rel + spread);
        }
        (mid + lo, mid + hi)
    };

    // In the boom's vertical plane about the luff pivot: a rectangle of (u, w).
    let (u_lo, u_hi) = (
        (near - w.radius).max(0.0) - c.luff_origin.x,
        far + w.radius - c.luff_origin.x,
    );
    let base = c.slew_origin.z + c.luff_origin.z;
    let (w_lo, w_hi) = (w.z_lo - base, w.z_hi - base);
    let plane = [(u_lo, w_lo), (u_lo, w_hi), (u_hi, w_lo), (u_hi, w_hi)];
    let nearest = outside(0.0, u_lo, u_hi).hypot(outside(0.0, w_lo, w_hi));
    let farthest = plane.iter().map(|(u, w)| u.hypot(*w)).fold(0.0, f64::max);
    let telescope = (nearest - c.tip_offset_m, farthest - c.tip_offset_m);
    let wraps = nearest == 0.0 || (u_lo < 0.0 && w_lo < 0.0 && w_hi > 0.0);
    let luff = if wraps {
        ANY
    } else {
        let angles = plane.map(|(u, w)| w.atan2(u));
        (
            angles.iter().copied().fold(f64::INFINITY, f64::min),
            angles.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        )
    };
    [slew, luff, telescope]
}

/// The shortest path of a joint from `q0` that enters `first` and then `then`: the least
/// `|x - q0| + dist(x, then)` over `x` in `first`.
fn visit(q0: f64, first: Span, then: Span) -> f64 {
    // A convex piecewise linear function of x, kinked at q0 and the ends of `then`: its
    // least value over `first` is at one of those kinks or an end of `first`, which
    // clamping the kinks into `first` gives.
    [q0, then.0, then.1]
        .iter()
        .map(|k| {
            let x = k.clamp(first.0, first.1);
            (x - q0).abs() + outside(x, then.0, then.1)
        })
        .fold(f64::INFINITY, f64::min)
}

/// A span cut to a joint's limits (the joint cannot end outside them); left whole where
/// none of it is within them (a window the joint cannot reach at all).
fn within(span: Span, lim: &JointLimit) -> Span {
    let cut = (span.0.max(lim.lower), span.1.min(lim.upper));
    if cut.0 <= cut.1 { cut } else { span }
}

/// [`visit`] for the slew, whose spans are bearings: the least over their equivalents a
/// turn or two apart, each cut to the slew's limits and left out where wholly outside
/// them (the slew cannot pass its limits, so it reaches a bearing through an equivalent
/// within them); the limits aside where no pair is left (no valid task).
fn visit_slew(q0: f64, first: Span, then: Span, lim: &JointLimit) -> f64 {
    let least = |cut: bool| {
        let turns = move |s: Span| {
            (-2..=2).filter_map(move |k| {
                let d = f64::from(k) * std::f64::consts::TAU;
                let t = (s.0 + d, s.1 + d);
                let t = if cut {
                    (t.0.max(lim.lower), t.1.min(lim.upper))
                } else {
                    t
                };
                (t.0 <= t.1).then_some(t)
            })
        };
        turns(first)
            .flat_map(|a| turns(then).map(move |b| visit(q0, a, b)))
            .fold(f64::INFINITY, f64::min)
    };
    let cut = least(true);
    if cut.is_finite() { cut } else { least(false) }
}

/// The bound of joint paths from `q0` that put the tip in `first` (where given) and later
/// in `then`: each joint's least travel through its spans of the two, in that order.
fn through_windows(
    s: &Scenario,
    q0: JointPos,
    first: Option<&TipWindow>,
    then: &TipWindow,
) -> TimeBound {
    let limits = s.crane.limits();
    let a = first.map_or([ANY; 3], |w| joint_spans(&s.crane, w));
    let b = joint_spans(&s.crane, then);
    let q = q0.to_array();
    let travel = [
        visit_slew(q[0], a[0], b[0], &limits[0]),
        visit(q[1], within(a[1], &limits[1]), within(b[1], &limits[1])),
        visit(q[2], within(a[2], &limits[2]), within(b[2], &limits[2])),
    ];
    let dt = s.limits.control_period_s / f64::from(s.limits.physics_substeps);
    let joint_s = [0, 1, 2].map(|k| joint_min_time(travel[k], &limits[k], dt));
    TimeBound {
        time_s: joint_s.iter().copied().fold(0.0, f64::max),
        travel,
        joint_s,
    }
}

/// The boom tip at the end of a settled ending: the payload's centre within `tol` of
/// `end` (`end.z +- tol` its height), the swing at most `swing`; `taut`: the rope then
/// carries the load (a placement), else it may be slack (a set-down).
fn settled_window(ch: &Chain, end: DVec3, tol: f64, swing: f64, taut: bool) -> TipWindow {
    let z_lo = if taut {
        end.z - tol - ch.b0 - ch.e + ch.taut * swing.cos()
    } else {
        end.z - tol - ch.b0 - ch.e
    };
    TipWindow {
        center: end,
        half: [0.0, 0.0],
        radius: tol + ch.a0 * swing.sin() + ch.b0 + ch.e,
        z_lo,
        z_hi: end.z + tol + ch.a0 + ch.b0 + ch.e,
    }
}

/// A lower bound on the time from the start until the payload of `task` is set down:
/// touched down on its support over the target region, then resting with its centre
/// within `success.placement_tol_m` of `rest` (its resting centre below the target, the
/// support's top plus its radius high) and the tip over it, horizontally within
/// `SuccessSpec::tip_over_load_m`. It is the slowest joint's least time, at its URDF
/// limits from rest without stopping, along its shortest path through its values over
/// the touchdown's window of tip positions and then the end's. It assumes the support's
/// top flat and level at `rest.z - payload.radius_m` over the target region and the rope
/// taut at the first contact (module docs, "The settled endings"). `travel` holds the
/// joints' path lengths.
pub fn set_down_time_lower_bound(task: &Task, rest: DVec3) -> TimeBound {
    let s: &Scenario = &task.scenario;
    let ch = Chain::of(s);
    let tol = s.success.placement_tol_m;
    let thr = s.limits.theta_thr_rad();
    let (r, h) = (s.payload.radius_m, 0.5 * s.payload.length_m);
    let top = rest.z - r;
    let touchdown = TipWindow {
        center: s.target.center,
        half: s.target.half_extents,
        radius: tol + ch.a0 * thr.sin() + ch.b0 + ch.e,
        z_lo: top - ch.b0 - ch.e + ch.taut * thr.cos(),
        z_hi: top + h.hypot(r) + ch.b0 + ch.a0 + ch.e,
    };
    // At the end the tip is over the load by the set-down's own condition
    // (`SuccessSpec::tip_over_load_m`).
    let end = TipWindow {
        radius: s.success.tip_over_load_m(s.rope.length_m),
        ..settled_window(&ch, rest, tol, 0.0, false)
    };
    through_windows(s, s.start_joints(task.target), Some(&touchdown), &end)
}

/// A lower bound on the time from the start until the payload of `task` is placed: in
/// the air with its centre within `success.placement_tol_m` of the target and the swing
/// at most `success.max_residual_swing_deg`. It is the slowest joint's least time, at its
/// URDF limits from rest without stopping, to its values over the window of tip
/// positions that such an end allows. It assumes the rope taut at the end (module docs,
/// "The settled endings").
pub fn placement_time_lower_bound(task: &Task) -> TimeBound {
    let s: &Scenario = &task.scenario;
    let swing = s.success.max_residual_swing_deg.to_radians();
    let end = settled_window(
        &Chain::of(s),
        task.target,
        s.success.placement_tol_m,
        swing,
        true,
    );
    through_windows(s, s.start_joints(task.target), None, &end)
}

/// The least time (s) in which a joint moves `distance` from rest to rest under speed
/// limit `v` and acceleration limit `a`, in continuous time: full acceleration, a cruise
/// at `v` if there is room for one, full braking.
fn rest_to_rest_s(distance: f64, v: f64, a: f64) -> f64 {
    if !(distance > 0.0) {
        0.0
    } else if distance >= v * v / a {
        distance / v + v / a
    } else {
        2.0 * (distance / a).sqrt()
    }
}

/// A reference time for moving the load of `task` to `end`, NOT a lower bound: the
/// slowest joint's rest-to-rest time (continuous time, at the URDF speed and
/// acceleration limits) from the start joints (`Scenario::start_joints`) to the joints
/// that put the tip right over `end` at the height where the payload's centre hangs at
/// `end` on a straight vertical rope (`Scenario::tip_for`, `CraneSpec::ik`; clipped to
/// the reach where that tip is out of it). A planner can beat it: its joints need not
/// stop together or at all, and it may end anywhere within the ending's tolerances
/// rather than right over `end`. Its end pose lies in the windows of the placement bound
/// for `end = task.target` and of the set-down bound for `end = rest` below a target of
/// the region, and a joint's rest-to-rest time is at least its time without stopping, so
/// those bounds are at most this reference plus one physics substep (the bound's
/// rounding up to a substep).
pub fn time_reference(task: &Task, end: DVec3) -> f64 {
    let s: &Scenario = &task.scenario;
    let q0 = s.start_joints(task.target);
    let q1 = s.crane.ik(s.tip_for(end), q0.slew_rad).joints;
    let (q0, q1) = (q0.to_array(), q1.to_array());
    s.crane
        .limits()
        .iter()
        .enumerate()
        .map(|(k, l)| rest_to_rest_s((q1[k] - q0[k]).abs(), l.velocity, l.acceleration))
        .fold(0.0, f64::max)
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
