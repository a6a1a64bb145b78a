//! The transport-time lower bound against a case worked out by hand.

use std::sync::Arc;

use crane_core::{
    Actuator, DVec3, JointLimit, Scenario, Task, joint_min_time, placement_time_lower_bound,
    set_down_time_lower_bound, time_reference, transport_time_lower_bound,
};

/// A target at the start's height and distance from the slew axis, turned 90 degrees
/// about it: luff and telescope need not move, and the slew must turn 90 degrees less the
/// bearing the region around the target spans.
#[test]
fn a_pure_slew_costs_the_turn_less_the_region_at_the_slew_limits() {
    let s = Arc::new(Scenario::by_name("loading_free").unwrap());
    let o = s.crane.slew_origin;
    let start = s.payload.start;
    let r = start - o;
    let d = r.x.hypot(r.y);
    let turned = DVec3::new(o.x - r.y, o.y + r.x, start.z);
    let task = Task {
        scenario: Arc::clone(&s),
        target: turned,
        seed: 0,
    };
    let b = transport_time_lower_bound(&task);
    // By hand: the tip may be up to tol + a sin(20 deg) + b from the target horizontally,
    // a = 1.01 * (3 m rope + 0.15 m hook radius), b = 0.15 + 0.6 + 0.15 m.
    let rho = 0.3 + 1.01 * 3.15 * 20f64.to_radians().sin() + 0.9;
    assert!((rho - 2.288).abs() < 1e-3, "{rho}");
    let turn = std::f64::consts::FRAC_PI_2 - (rho / d).asin();
    assert!(
        (b.travel[0] - turn).abs() < 1e-9,
        "{:?} vs {turn}",
        b.travel
    );
    assert_eq!(b.travel[1], 0.0, "the luff need not move");
    assert_eq!(b.travel[2], 0.0, "the telescope need not move");
    // The slew at 15 deg/s and 15 deg/s^2 in substeps of 1/60 s: the ramp reaches the
    // speed limit after 60 substeps (1 s), 0.25 * 61/60 rad... by hand:
    let (v, a, dt) = (15f64.to_radians(), 15f64.to_radians(), 1.0 / 60.0);
    let ramp = dt * a * dt * 60.0 * 61.0 / 2.0;
    let n = 60.0 + ((turn - ramp) / (v * dt)).ceil();
    assert!(turn > ramp);
    assert!(
        (b.time_s - n * dt).abs() < 1e-9,
        "{} vs {}",
        b.time_s,
        n * dt
    );
    assert_eq!(b.joint_s[0], b.time_s);
    assert_eq!(
        joint_min_time(turn, &s.crane.slew, dt),
        b.time_s,
        "the slew decides"
    );
}

/// A target at the start: nothing must move, the bound is 0; the shipped evaluation sets'
/// bounds are positive and below the 40 s episode.
#[test]
fn the_bound_is_zero_at_the_start_and_positive_for_the_shipped_sets() {
    let s = Arc::new(Scenario::by_name("loading_free").unwrap());
    let here = Task {
        scenario: Arc::clone(&s),
        target: s.payload.start,
        seed: 0,
    };
    assert_eq!(transport_time_lower_bound(&here).time_s, 0.0);
    for name in [
        "loading_free",
        "loading_fence",
        "unloading_free",
        "unloading_fence",
    ] {
        let s = Arc::new(Scenario::by_name(name).unwrap());
        for seed in 0..20 {
            let b = transport_time_lower_bound(&Task::sample(Arc::clone(&s), seed));
            assert!(b.time_s > 1.0 && b.time_s < 40.0, "{name} {seed}: {b:?}");
        }
    }
}

/// `loading_free` with 1000 physics substeps per 0.1 s control period: the bound's
/// substep sums then differ from the continuous-time profiles by at most a substep,
/// 0.1 ms, and the hand-worked continuous times below hold to 1e-3 s.
fn fine_loading_free() -> Arc<Scenario> {
    let set = crane_core::FieldSet::parse("limits.physics_substeps=1000").unwrap();
    let s = Scenario::resolve_with("loading_free", &[set]).unwrap();
    assert_eq!(
        s.limits.control_period_s / f64::from(s.limits.physics_substeps),
        1e-4
    );
    Arc::new(s)
}

/// The numbers of `loading_free` and its crane that the hand-worked cases use, read off
/// the files (scenarios/loading_free.toml, scenarios/assets/copma510.urdf).
fn check_the_hand_numbers(s: &Scenario) {
    let c = &s.crane;
    // URDF: slew at z = 1 on the axis x = y = 0; the luff pivot 0.2 m out and 2 m up
    // from it; the tip 0.15 m beyond the telescope.
    assert_eq!(c.slew_origin, DVec3::new(0.0, 0.0, 1.0));
    assert_eq!(c.luff_origin, DVec3::new(0.2, 0.0, 2.0));
    assert_eq!(c.tip_offset_m, 0.15);
    assert_eq!((c.slew.velocity, c.slew.acceleration), (0.2618, 0.2618));
    assert_eq!((c.telescope.velocity, c.telescope.acceleration), (0.4, 0.4));
    // Scenario: payload centre at (-3, 7, 0.15), radius 0.15; rope 3 m, hook ball radius
    // 0.15 m, sling 0.6 m; reach tolerance 0.3 m, swing limit 20 degrees.
    assert_eq!(s.payload.start, DVec3::new(-3.0, 7.0, 0.15));
    assert_eq!(s.payload.radius_m, 0.15);
    assert_eq!(s.rope.length_m, 3.0);
    assert_eq!((s.hook.radius_m, s.hook.sling_m), (0.15, 0.6));
    assert_eq!(s.limits.reach_tol_m, 0.3);
    assert_eq!(s.limits.theta_thr_deg, 20.0);
}

/// rho, how far the tip may be from the target horizontally when the payload reaches it
/// (bound.rs module docs): tol + a sin(theta_thr) + b with a = 1.01 (rope + hook radius)
/// = 1.01 * 3.15 = 3.1815 m, b = hook radius + sling + payload radius = 0.9 m:
/// 0.3 + 3.1815 * 0.342020 + 0.9 = 0.3 + 1.088137 + 0.9 = 2.288137 m (to the 1e-9 m kept here).
const RHO: f64 = 2.288_137_086;

/// The least time (s) in which a joint starting at rest covers `d` at speed <= `v` and
/// acceleration <= `a`, not stopping at the end (continuous time): ramp up for `v / a`
/// seconds covering `v^2 / 2a`, then cruise; or, for a shorter distance, ramp only.
fn ramp_then_cruise_s(d: f64, v: f64, a: f64) -> f64 {
    if d >= v * v / (2.0 * a) {
        d / v + v / (2.0 * a)
    } else {
        (2.0 * d / a).sqrt()
    }
}

/// The target at the start's radius and height turned `turn_rad` about the slew axis
/// beyond the bearings the tip's slack region spans, asin(rho / d).
fn turned_target(s: &Scenario, turn_rad: f64) -> DVec3 {
    let r = s.payload.start - s.crane.slew_origin;
    let d = r.x.hypot(r.y);
    let phi = (RHO / d).asin() + turn_rad;
    let (sp, cp) = phi.sin_cos();
    DVec3::new(
        s.crane.slew_origin.x + r.x * cp - r.y * sp,
        s.crane.slew_origin.y + r.x * sp + r.y * cp,
        s.payload.start.z,
    )
}

/// The target on the start's bearing and at its height, `extra_m` farther out than the
/// telescope reaches at the start plus the slack: only the telescope must move, by
/// `extra_m`.
fn pushed_out_target(s: &Scenario, extra_m: f64) -> DVec3 {
    let r = s.payload.start - s.crane.slew_origin;
    let d = r.x.hypot(r.y);
    // The start tip hangs 3 + 2 * 0.15 + 0.6 + 0.15 = 4.05 m over the payload: at height
    // 0.15 + 4.05 = 4.2 m, radius d. From the luff pivot (radius 0.2 m, height 1 + 2 = 3
    // m) that is (d - 0.2, 1.2).
    let reach0 = (d - 0.2).hypot(4.2 - 3.0);
    let out = 0.2 + reach0 + RHO + extra_m;
    DVec3::new(
        s.crane.slew_origin.x + r.x * out / d,
        s.crane.slew_origin.y + r.y * out / d,
        s.payload.start.z,
    )
}

fn bound_at(s: &Arc<Scenario>, target: DVec3) -> crane_core::TimeBound {
    transport_time_lower_bound(&Task {
        scenario: Arc::clone(s),
        target,
        seed: 0,
    })
}

/// Hand-worked: a telescope-only move of 1 m, a slew-only turn of 60 degrees, and a
/// slew-only turn of 5 degrees, each to 1e-3 s.
#[test]
fn hand_worked_single_joint_moves() {
    let s = fine_loading_free();
    check_the_hand_numbers(&s);
    let r = s.payload.start - s.crane.slew_origin;
    let d = r.x.hypot(r.y);
    // d = sqrt(3^2 + 7^2) = sqrt(58) = 7.615773 m.
    assert!((d - 7.615773).abs() < 1e-6, "{d}");
    assert!((RHO - (0.3 + 1.01 * 3.15 * 20f64.to_radians().sin() + 0.9)).abs() < 1e-9);

    // Telescope. reach0 = hypot(7.615773 - 0.2, 1.2) = hypot(7.415773, 1.2) = 7.512236 m.
    // The target is at radius 0.2 + 7.512236 + 2.288137 + 1 = 11.000373 m, height 0.15.
    // Over the region the tip's radius from the pivot is at least 11.000373 - 2.288137
    // - 0.2 = 8.512236 m, and its height from the pivot spans
    //   0.15 - 0.3 + 3.1815 cos(20 deg) - 0.9 - 3 = -1.060368 m
    //   to 0.15 + 0.3 + 3.1815 + 0.9 - 3 = 1.5315 m,
    // across the pivot's height: the nearest reach is 8.512236 m, 1 m more than now.
    // The boom's angle now, atan(1.2 / 7.415773) = 0.16043 rad, lies between the
    // region's, atan(-1.060368 / 8.512236) = -0.12393 and atan(1.5315 / 8.512236) =
    // 0.17801 rad: the luff need not move; the bearing is the start's: nor the slew.
    // Telescope at 0.4 m/s and 0.4 m/s^2: 1 s of ramp covers 0.2 m, the 0.8 m left
    // take 2 s at 0.4 m/s: 3.000 s.
    let b = bound_at(&s, pushed_out_target(&s, 1.0));
    assert_eq!(b.travel[0], 0.0, "{b:?}");
    assert_eq!(b.travel[1], 0.0, "{b:?}");
    assert!((b.travel[2] - 1.0).abs() < 1e-9, "{b:?}");
    assert!((b.time_s - 3.0).abs() < 1e-3, "{b:?}");
    assert_eq!(b.joint_s[2], b.time_s);

    // Slew, 60 degrees = 1.047198 rad beyond the region's asin(2.288137 / 7.615773) =
    // 0.305161 rad, at 0.2618 rad/s and 0.2618 rad/s^2: 1 s of ramp covers 0.1309 rad,
    // the 0.916298 rad left take 3.49999 s: 4.49999 s.
    let b = bound_at(&s, turned_target(&s, 60f64.to_radians()));
    assert!(
        (b.travel[0] - std::f64::consts::FRAC_PI_3).abs() < 1e-6,
        "{b:?}"
    );
    assert_eq!((b.travel[1], b.travel[2]), (0.0, 0.0), "{b:?}");
    assert!((b.time_s - 4.5).abs() < 1e-3, "{b:?}");

    // Slew, 5 degrees = 0.087266 rad, less than the 0.1309 rad of the ramp: ramp only,
    // 0.2618 t^2 / 2 = 0.087266, t = sqrt(0.666667) = 0.816 s.
    let b = bound_at(&s, turned_target(&s, 5f64.to_radians()));
    assert!((b.time_s - 0.8165).abs() < 1e-3, "{b:?}");
}

/// The bound equals the continuous ramp-and-cruise time of the one joint that must move,
/// over a range of distances (to a substep): a bound raised or lowered by 10 % fails.
#[test]
fn single_joint_bounds_equal_the_ramp_and_cruise_time() {
    for fine in [true, false] {
        let s = if fine {
            fine_loading_free()
        } else {
            Arc::new(Scenario::by_name("loading_free").unwrap())
        };
        let dt = s.limits.control_period_s / f64::from(s.limits.physics_substeps);
        let slew = (s.crane.slew.velocity, s.crane.slew.acceleration);
        let tele = (s.crane.telescope.velocity, s.crane.telescope.acceleration);
        for deg in [1.0, 3.0, 7.5, 20.0, 45.0, 90.0, 140.0] {
            let want = ramp_then_cruise_s(f64::to_radians(deg), slew.0, slew.1);
            let got = bound_at(&s, turned_target(&s, f64::to_radians(deg))).time_s;
            assert!(
                (got - want).abs() <= dt + 1e-9,
                "slew {deg} deg: {got} vs {want}"
            );
            assert!(1.1 * got > want + dt && 0.9 * got < want - dt, "{deg}");
        }
        for m in [0.05, 0.15, 0.5, 1.0, 2.0] {
            let want = ramp_then_cruise_s(m, tele.0, tele.1);
            let got = bound_at(&s, pushed_out_target(&s, m)).time_s;
            assert!(
                (got - want).abs() <= dt + 1e-9,
                "telescope {m} m: {got} vs {want}"
            );
        }
    }
}

/// A joint moving from `from` to `to` from rest to rest as fast as its limits allow: at
/// full acceleration to full speed, then braking at full deceleration.
struct RestToRest {
    from: f64,
    to: f64,
    v: f64,
    a: f64,
}

impl RestToRest {
    fn distance(&self) -> f64 {
        (self.to - self.from).abs()
    }

    /// The peak speed and the time spent speeding up.
    fn peak(&self) -> (f64, f64) {
        let vp = self.v.min((self.distance() * self.a).sqrt());
        (vp, vp / self.a)
    }

    fn duration(&self) -> f64 {
        let (vp, ta) = self.peak();
        if vp == 0.0 {
            0.0
        } else {
            2.0 * ta + (self.distance() - vp * ta) / vp
        }
    }

    fn position(&self, t: f64) -> f64 {
        let (vp, ta) = self.peak();
        let total = self.duration();
        let t = t.clamp(0.0, total);
        let covered = if t <= ta {
            0.5 * self.a * t * t
        } else if t <= total - ta {
            0.5 * vp * ta + vp * (t - ta)
        } else {
            self.distance() - 0.5 * self.a * (total - t) * (total - t)
        };
        self.from + (self.to - self.from).signum() * covered
    }
}

/// The slowest joint's rest-to-rest time from joints `q0` to `q1` under `lims`.
fn slowest_rest_to_rest(q0: [f64; 3], q1: [f64; 3], lims: &[crane_core::JointLimit; 3]) -> f64 {
    (0..3)
        .map(|k| {
            RestToRest {
                from: q0[k],
                to: q1[k],
                v: lims[k].velocity,
                a: lims[k].acceleration,
            }
            .duration()
        })
        .fold(0.0, f64::max)
}

/// No planner can beat a concrete feasible move: for targets across every shipped
/// scenario, the joints moved rest to rest (checked against their speed, acceleration
/// and position limits) put the payload, hanging straight, on the target; the bound is
/// no longer than that move (to the substep it rounds to).
#[test]
fn the_bound_is_at_most_a_feasible_rest_to_rest_move() {
    for name in Scenario::shipped_names() {
        let s = Arc::new(Scenario::by_name(&name).unwrap());
        let dt = s.limits.control_period_s / f64::from(s.limits.physics_substeps);
        let c = &s.crane;
        let lims = c.limits();
        for seed in 0..20 {
            let task = Task::sample(Arc::clone(&s), seed);
            let q0 = s.start_joints(task.target);
            let ik = c.ik(s.tip_for(task.target), q0.slew_rad);
            assert!(!ik.clipped, "{name} {seed}: target out of reach");
            let q1 = ik.joints;
            let moves = [
                (q0.slew_rad, q1.slew_rad),
                (q0.luff_rad, q1.luff_rad),
                (q0.boom_m, q1.boom_m),
            ]
            .iter()
            .zip(&lims)
            .map(|(&(from, to), l)| RestToRest {
                from,
                to,
                v: l.velocity,
                a: l.acceleration,
            })
            .collect::<Vec<_>>();
            let total = moves.iter().map(RestToRest::duration).fold(0.0, f64::max);
            // Check the move: positions within the limits, speed and acceleration
            // (finite differences over 1 ms) within theirs, at rest at both ends.
            let h = 1e-3;
            for (m, l) in moves.iter().zip(&lims) {
                assert!(m.from >= l.lower - 1e-9 && m.from <= l.upper + 1e-9);
                assert!(m.to >= l.lower - 1e-9 && m.to <= l.upper + 1e-9);
                let steps = (total / h).ceil() as usize + 2;
                let p: Vec<f64> = (0..=steps).map(|k| m.position(k as f64 * h)).collect();
                for k in 1..p.len() {
                    let vel = (p[k] - p[k - 1]) / h;
                    assert!(vel.abs() <= l.velocity * (1.0 + 1e-9), "{name} {seed}");
                    if k >= 2 {
                        let acc = (p[k] - 2.0 * p[k - 1] + p[k - 2]) / (h * h);
                        assert!(acc.abs() <= l.acceleration * (1.0 + 1e-6), "{name} {seed}");
                    }
                }
                assert_eq!(m.position(0.0), m.from);
                assert!((m.position(total) - m.to).abs() < 1e-12);
            }
            // At its end the tip is over the target at the hang of a straight rope.
            let end = crane_core::JointPos {
                slew_rad: moves[0].position(total),
                luff_rad: moves[1].position(total),
                boom_m: moves[2].position(total),
            };
            let hanging = c.tip(&end) - DVec3::Z * s.hang_m();
            assert!(
                (hanging - task.target).length() < 1e-3,
                "{name} {seed}: {hanging} vs {}",
                task.target
            );
            let b = transport_time_lower_bound(&task);
            assert!(
                b.time_s <= total + dt + 1e-9,
                "{name} {seed}: bound {} s, a feasible move {total} s",
                b.time_s
            );
        }
    }
}

// ------------------------------------------------------------------ settled endings

/// loading_free with 1000 physics substeps (as [`fine_loading_free`]) and `sets`.
fn fine_with(sets: &[&str]) -> Arc<Scenario> {
    let all: Vec<_> = std::iter::once("limits.physics_substeps=1000")
        .chain(sets.iter().copied())
        .map(|s| crane_core::FieldSet::parse(s).unwrap())
        .collect();
    let s = Scenario::resolve_with("loading_free", &all).unwrap();
    check_the_hand_numbers(&s);
    // `[success]` and the column: placement tolerance 0.3 m, residual swing 2 degrees;
    // the column 5 m long.
    assert_eq!(s.success.placement_tol_m, 0.3);
    assert_eq!(s.success.max_residual_swing_deg, 2.0);
    assert_eq!(s.payload.length_m, 5.0);
    Arc::new(s)
}

/// How far the tip may be from over the target horizontally at the end of a placement
/// (bound.rs module docs, "The load below the tip"): tol + a0 sin(2 deg) + b0 + e, a0 =
/// 3 + 0.15 = 3.15 m (rope and hook radius), b0 = 0.15 + 0.6 + 0.15 = 0.9 m (hook
/// radius, sling, payload radius), e = 1 % of a0 = 0.0315 m: 0.3 + 3.15 * 0.0348995 +
/// 0.9 + 0.0315 = 0.3 + 0.1099334 + 0.9315 = 1.3414334 m.
const RHO_PLACE: f64 = 1.341_433_4;

/// How far the tip may be from over the resting centre horizontally at the end of a
/// set-down: the ending's own condition (`SuccessSpec::rests`), w = tol + L sin(2 deg)
/// (`SuccessSpec::tip_over_load_m`), the rope L = 3 m: 0.3 + 3 * 0.0348995 = 0.3 +
/// 0.1046985 = 0.4046985 m.
const RHO_END: f64 = 0.404_698_5;

/// The same at the touchdown, with the swing limit: 0.3 + 3.15 * sin(20 deg) + 0.9315 =
/// 0.3 + 3.15 * 0.3420201 + 0.9315 = 0.3 + 1.0773635 + 0.9315 = 2.3088635 m.
const RHO_TOUCH: f64 = 2.308_863_5;

/// The start on loading_free: the tip 4.05 m over the payload at (-3, 7, 0.15), at
/// radius d = sqrt(58) = 7.615773 m and height 4.2 m; from the luff pivot (radius 0.2 m,
/// height 3 m) at (u, w) = (7.415773, 1.2): reach hypot = 7.512236 m, angle atan(1.2 /
/// 7.415773) = 0.160427 rad.
const START_D: f64 = 7.615_773;
const START_REACH: f64 = 7.512_236;
const START_LUFF: f64 = 0.160_427;

fn unit_bearing(s: &Scenario) -> DVec3 {
    let r = s.payload.start - s.crane.slew_origin;
    DVec3::new(r.x, r.y, 0.0).normalize()
}

/// Hand-worked: a set-down 90 degrees clockwise about the slew axis from the start, at the
/// start's radius, the column resting on the ground there (the target region is that one
/// point, 0.25 m above it). Only the slew must move, and more than for the reach: the end
/// window spans asin(0.4047 / 7.6158) of bearing, not asin(2.29 / 7.6158). Turned 90
/// degrees the other way the end window lies just past the slew's limit, and the slew
/// must go the long way round.
#[test]
fn hand_worked_set_down_a_pure_slew() {
    let s = fine_with(&[
        "target.center=[7.0, 3.0, 0.4]",
        "target.half_extents=[0.0, 0.0]",
        "target.support=ground",
    ]);
    assert!((RHO_END - (0.3 + 3.0 * 2f64.to_radians().sin())).abs() < 1e-7);
    assert!((RHO_END - s.success.tip_over_load_m(s.rope.length_m)).abs() < 1e-7);
    assert!((RHO_TOUCH - (0.3 + 3.15 * 20f64.to_radians().sin() + 0.9315)).abs() < 1e-7);
    // URDF: the slew's limits +- 3.4907 rad (200 degrees).
    assert_eq!((s.crane.slew.lower, s.crane.slew.upper), (-3.4907, 3.4907));
    // The start (-3, 7) turned 90 degrees clockwise about the axis x = y = 0: (7, 3).
    let task = Task {
        scenario: Arc::clone(&s),
        target: DVec3::new(7.0, 3.0, 0.4),
        seed: 0,
    };
    let rest = DVec3::new(7.0, 3.0, 0.15);
    let b = set_down_time_lower_bound(&task, rest);
    // Slew: the start's bearing atan2(7, -3) = 1.975688 rad (113.2 degrees), the rest's
    // atan2(3, 7) = 0.404892 rad (23.2 degrees). The touchdown window's bearings are
    // 0.404892 +- asin(2.3088635 / 7.615773) = +- 0.308016 rad, 0.096876 to 0.712908;
    // the end window's 0.404892 +- asin(0.4046985 / 7.615773) = +- asin(0.0531395) = +-
    // 0.053165 rad, 0.351727 to 0.458056, inside the touchdown's and the slew's limits
    // (their equivalents a turn away, beyond 6.6 and below -5.8 rad, are outside them).
    // The shortest path runs straight down from 1.975688 to 0.458056 through the
    // touchdown's bearings: 1.570796 - 0.053165 = 1.517632 rad.
    assert!((b.travel[0] - 1.517_632).abs() < 1e-6, "{b:?}");
    // Luff and telescope: the start's (u, w) = (7.415773, 1.2) lies in both windows'
    // rectangles in the boom's plane, so its reach and angle are in their spans:
    // - end: radius 7.615773 -+ 0.404698, u from 7.011075 to 7.820471; heights from 0.15
    //   - 0.3 - 0.9 - 0.0315 = -1.0815 to 0.15 + 0.3 + 3.15 + 0.9 + 0.0315 = 4.5315, w
    //   from -4.0815 to 1.5315;
    // - touchdown: radius 7.615773 -+ 2.308864, u from 5.106910 to 9.724637; heights
    //   over the ground's top 0 from -0.9315 + (3 - 0.15) cos(20 deg) = -0.9315 + 2.85 *
    //   0.9396926 = 1.746624 to hypot(2.5, 0.15) + 0.9 + 3.15 + 0.0315 = 2.504496 +
    //   4.0815 = 6.585996, w from -1.253376 to 3.585996.
    assert_eq!((b.travel[1], b.travel[2]), (0.0, 0.0), "{b:?}");
    // The slew at 0.2618 rad/s and 0.2618 rad/s^2: 1 s of ramp covers 0.1309 rad, the
    // 1.386732 rad left take 1.386732 / 0.2618 = 5.296913 s: 6.296913 s.
    assert!((b.time_s - 6.296_913).abs() < 1e-3, "{b:?}");
    assert_eq!(b.joint_s[0], b.time_s);
    // The reach bound of the same task, for comparison: 90 degrees less asin(2.288137 /
    // 7.615773) = 0.305161 rad, 1.265635 rad, 1 + (1.265635 - 0.1309) / 0.2618 = 5.3343 s.
    let reach = transport_time_lower_bound(&task);
    assert!((reach.time_s - 5.334_3).abs() < 1e-3, "{reach:?}");

    // The start turned 90 degrees anticlockwise: (-7, -3), bearing atan2(-3, -7) =
    // -2.736700 rad. The end window's bearings -2.736700 +- 0.053165, -2.789865 to
    // -2.683536, are 3.493320 to 3.599649 a turn up: all above the slew's 3.4907, so
    // the short way (up from 1.975688, 1.517632 rad) is barred, and the slew goes down to
    // -2.683536 (the touchdown's bearings, -3.044717 to -2.428685, on the way): 1.975688
    // + 2.683536 = 4.659224 rad; 1 + (4.659224 - 0.1309) / 0.2618 = 1 + 17.296885 =
    // 18.296885 s.
    let s = fine_with(&[
        "target.center=[-7.0, -3.0, 0.4]",
        "target.half_extents=[0.0, 0.0]",
        "target.support=ground",
    ]);
    let task = Task {
        scenario: Arc::clone(&s),
        target: DVec3::new(-7.0, -3.0, 0.4),
        seed: 0,
    };
    let b = set_down_time_lower_bound(&task, DVec3::new(-7.0, -3.0, 0.15));
    assert!((b.travel[0] - 4.659_224).abs() < 1e-6, "{b:?}");
    assert_eq!((b.travel[1], b.travel[2]), (0.0, 0.0), "{b:?}");
    assert!((b.time_s - 18.296_885).abs() < 1e-3, "{b:?}");
}

/// Hand-worked, made up to make the two windows of a set-down pull one joint opposite
/// ways: the target region a point on the start's bearing 4.1 m from the axis, the
/// column set down 10 m out on that bearing (a rest no target is above). The telescope
/// must pull in for the touchdown and then run out to the end, the sum of both moves,
/// more than either alone.
#[test]
fn hand_worked_set_down_through_the_touchdown_window() {
    let probe = fine_with(&[]);
    let u = unit_bearing(&probe);
    let c = u * 4.1 + DVec3::Z * 0.4;
    let s = fine_with(&[
        &format!("target.center=[{}, {}, 0.4]", c.x, c.y),
        "target.half_extents=[0.0, 0.0]",
        "target.support=ground",
    ]);
    let task = Task {
        scenario: Arc::clone(&s),
        target: c,
        seed: 0,
    };
    let rest = u * 10.0 + DVec3::Z * 0.15;
    let b = set_down_time_lower_bound(&task, rest);
    // The slew need not move: both windows are on the start's bearing.
    assert_eq!(b.travel[0], 0.0, "{b:?}");
    // Touchdown: u from 4.1 - 2.308864 - 0.2 = 1.591136 to 4.1 + 2.308864 - 0.2 =
    // 6.208864, w from -1.253376 to 3.585996 (as in the pure slew): its reach is at most
    // the corner's, hypot(6.208864, 3.585996) = 7.170032 m, 0.342204 m in from the
    // start's 7.512236; its angles from atan2(-1.253376, 6.208864) = -0.199192 to
    // atan2(3.585996, 1.591136) = 1.153187 rad hold the start's 0.160427.
    // End: the tip within 0.404698 m of the rest horizontally, u from 10 - 0.404698 - 0.2
    // = 9.395302 to 10 + 0.404698 - 0.2 = 10.204698, w from -4.0815 to 1.5315 (across
    // the pivot's height): its reach is at least 9.395302 m, 2.225270 m out from the
    // touchdown's farthest; its angles from atan2(-4.0815, 9.395302) = -0.409822 to
    // atan2(1.5315, 9.395302) = 0.161586 rad hold the start's too: the luff need not
    // move.
    assert_eq!(b.travel[1], 0.0, "{b:?}");
    const { assert!(START_LUFF < 0.161_586) };
    let end_near = 10.0 - RHO_END - 0.2;
    assert!((end_near - 9.395_302).abs() < 1e-6);
    let td_far = 6.208_864f64.hypot(3.585_996);
    assert!((td_far - 7.170_032).abs() < 1e-6);
    // 0.342204 m in, then 2.225270 m out: 2.567474 m.
    let path = (START_REACH - td_far) + (end_near - td_far);
    assert!((path - 2.567_474).abs() < 1e-5);
    assert!((b.travel[2] - path).abs() < 1e-5, "{b:?}");
    // 1 s of ramp covers 0.2 m, the 2.367474 m left take 5.918685 s: 6.918685 s; to
    // either window alone the telescope would take at most 1 + (1.883066 - 0.2) / 0.4 =
    // 5.207664 s (the end's, 9.395302 - 7.512236 = 1.883066 m out).
    assert!((b.time_s - 6.918_685).abs() < 1e-3, "{b:?}");
    assert_eq!(b.joint_s[2], b.time_s);
}

/// Hand-worked placements: the telescope 1 m out beyond the end window, and the slew 60
/// degrees beyond it, each to 1e-3 s.
#[test]
fn hand_worked_placements() {
    let s = fine_with(&[]);
    assert!((RHO_PLACE - (0.3 + 3.15 * 2f64.to_radians().sin() + 0.9 + 0.0315)).abs() < 1e-7);
    let u = unit_bearing(&s);
    // A target at the start's height 0.15 m and bearing, at radius 0.2 + 7.512236 +
    // 1.341433 + 1 = 10.053669 m: the end window's nearest radius 8.712236 m, its u
    // 8.512236 m; its heights from 0.15 - 0.3 - 0.9315 + 2.85 cos(2 deg) = -1.0815 +
    // 2.85 * 0.9993908 = -1.0815 + 2.848264 = 1.766764 to 4.5315, w from -1.233236 to
    // 1.5315, across the pivot's height: the reach at least 8.512236 m, 1 m more than at
    // the start. Its angles from atan2(-1.233236, 8.512236) = -0.143877 to atan2(1.5315,
    // 8.512236) = 0.178013 rad hold the start's 0.160427: the luff need not move, nor the
    // slew. The telescope: 1 s of ramp covers 0.2 m, 0.8 m more at 0.4 m/s: 3.000 s.
    let out = 0.2 + START_REACH + RHO_PLACE + 1.0;
    let target = s.crane.slew_origin + u * out + DVec3::Z * (0.15 - s.crane.slew_origin.z);
    assert!((target.z - 0.15).abs() < 1e-12);
    let b = placement_time_lower_bound(&Task {
        scenario: Arc::clone(&s),
        target,
        seed: 0,
    });
    assert_eq!((b.travel[0], b.travel[1]), (0.0, 0.0), "{b:?}");
    assert!((b.travel[2] - 1.0).abs() < 1e-5, "{b:?}");
    assert!((b.time_s - 3.0).abs() < 1e-3, "{b:?}");

    // The start's radius and height, turned 60 degrees beyond asin(1.3414334 /
    // 7.615773) = 0.177063 rad about the axis (the other way than the 90 degrees above):
    // 1 s of ramp covers 0.1309 rad, the 0.916298 rad left of 1.047198 take 3.5 s: 4.5 s.
    let phi = -(RHO_PLACE / START_D).asin() - 60f64.to_radians();
    let r = s.payload.start - s.crane.slew_origin;
    let (sp, cp) = phi.sin_cos();
    let target = DVec3::new(
        s.crane.slew_origin.x + r.x * cp - r.y * sp,
        s.crane.slew_origin.y + r.x * sp + r.y * cp,
        s.payload.start.z,
    );
    let b = placement_time_lower_bound(&Task {
        scenario: Arc::clone(&s),
        target,
        seed: 0,
    });
    assert!((b.travel[0] - 60f64.to_radians()).abs() < 1e-5, "{b:?}");
    assert_eq!((b.travel[1], b.travel[2]), (0.0, 0.0), "{b:?}");
    assert!((b.time_s - 4.5).abs() < 1e-3, "{b:?}");
}

/// Hand-worked: the reference of a set-down 90 degrees the short way about the axis at
/// the start's radius and height is the slew's rest-to-rest time for a quarter turn:
/// 1.570796 rad at 0.2618 rad/s and 0.2618 rad/s^2, 1 s speeding up (0.1309 rad), 1 s
/// braking (0.1309 rad), 1.308996 rad at full speed in 4.999985 s: 6.999985 s. And on
/// sampled tasks it equals the slowest of three independently written rest-to-rest
/// moves between the start joints and the inverse kinematics of the tip over the end.
#[test]
fn the_reference_is_the_slowest_rest_to_rest_move() {
    let s = fine_with(&[]);
    // The start (-3, 7) turned 90 degrees clockwise about the axis: (7, 3).
    let end = DVec3::new(7.0, 3.0, 0.15);
    let task = Task {
        scenario: Arc::clone(&s),
        target: end,
        seed: 0,
    };
    let t = time_reference(&task, end);
    let by_hand = 2.0 * 1.0 + (std::f64::consts::FRAC_PI_2 - 2.0 * 0.1309) / 0.2618;
    assert!((by_hand - 6.999_985).abs() < 1e-6);
    assert!((t - by_hand).abs() < 1e-3, "{t} vs {by_hand}");
    let slew = RestToRest {
        from: 0.0,
        to: std::f64::consts::FRAC_PI_2,
        v: 0.2618,
        a: 0.2618,
    };
    assert!((slew.duration() - by_hand).abs() < 1e-9);

    for name in SHIPPED {
        let s = Arc::new(Scenario::by_name(name).unwrap());
        let lims = s.crane.limits();
        for seed in 0..20 {
            let task = Task::sample(Arc::clone(&s), seed);
            let rest = task.target - DVec3::Z * 0.25;
            let q0 = s.start_joints(task.target).to_array();
            let ik = s.crane.ik(rest + DVec3::Z * s.hang_m(), q0[0]);
            assert!(!ik.clipped, "{name} {seed}");
            let q1 = ik.joints.to_array();
            let want = slowest_rest_to_rest(q0, q1, &lims);
            let got = time_reference(&task, rest);
            assert!((got - want).abs() < 1e-9, "{name} {seed}: {got} vs {want}");
        }
    }
}

/// Moves the joints from `from` to `to` as the actuators do (`Actuator::step` towards the
/// target in substeps of `dt`, from rest): the time until every joint is on its target
/// and at rest.
fn actuated(from: [f64; 3], to: [f64; 3], lims: &[JointLimit; 3], dt: f64) -> f64 {
    let mut j = from.map(|pos| Actuator { pos, vel: 0.0 });
    let mut n = 0u32;
    while (0..3).any(|k| (j[k].pos - to[k]).abs() > 1e-9 || j[k].vel.abs() > 1e-9) {
        for k in 0..3 {
            j[k].step(to[k], &lims[k], dt);
        }
        n += 1;
        assert!(n < 10_000_000, "the actuators do not settle");
    }
    f64::from(n) * dt
}

const SHIPPED: [&str; 4] = [
    "loading_free",
    "loading_fence",
    "unloading_free",
    "unloading_fence",
];

/// The column's resting centre below a shipped target: the targets are 0.25 m above the
/// support (scenarios/*.toml).
fn rest_below(task: &Task) -> DVec3 {
    task.target - DVec3::Z * 0.25
}

/// No planner can beat a set-down that a plain joint motion makes: over sampled targets
/// of the shipped scenarios, the joints move rest to rest, as the actuators integrate
/// them, until the payload hanging straight below the tip touches down at rest on the
/// support at a point within the placement tolerance of its resting centre (17 such
/// points tried, the quickest kept), then lower the tip 5 cm more (more than the loaded
/// rope stretches, so the support takes the load). The end is a set-down: the payload
/// rests within the tolerance of its resting centre, touched down over the target region
/// at no speed, the rope vertical, all still. The bound is no longer than that (the swing
/// that such a motion excites and the path's clearance aside, as in the reach test).
///
/// Such set-downs take 1.1 to 1.4 times the bound (printed with `--nocapture`): they
/// stop, which the bound does not count, and they end with the tip at a straight rope's
/// height above the rest, where the bound's windows also hold other heights (the rope
/// slack, the payload up to b0 to the side of its hook: bound.rs module docs), which no
/// such straight set-down uses.
#[test]
#[allow(clippy::print_stdout)] // what it measures, for `--nocapture`
fn the_set_down_bound_is_at_most_a_constructed_set_down() {
    for name in SHIPPED {
        let s = Arc::new(Scenario::by_name(name).unwrap());
        let c = &s.crane;
        let lims = c.limits();
        let dt = s.limits.control_period_s / f64::from(s.limits.physics_substeps);
        let tol = s.success.placement_tol_m;
        let mut ratios = Vec::new();
        for seed in 0..30 {
            let task = Task::sample(Arc::clone(&s), seed);
            let rest = rest_below(&task);
            let q0 = s.start_joints(task.target).to_array();
            let mut best = f64::INFINITY;
            for k in 0..=16 {
                let at = if k == 16 {
                    rest
                } else {
                    let phi = f64::from(k) * std::f64::consts::TAU / 16.0;
                    rest + DVec3::new(phi.cos(), phi.sin(), 0.0) * (0.999 * tol)
                };
                assert!((at - rest).length() <= tol);
                let touch = c.ik(s.tip_for(at), q0[0]);
                let lowered = c.ik(s.tip_for(at) - DVec3::Z * 0.05, touch.joints.slew_rad);
                if touch.clipped || lowered.clipped {
                    continue; // out of the reach (near the crane, the telescope all in)
                }
                let (q1, q2) = (touch.joints.to_array(), lowered.joints.to_array());
                let t = actuated(q0, q1, &lims, dt) + actuated(q1, q2, &lims, dt);
                best = best.min(t);
            }
            assert!(best.is_finite(), "{name} {seed}: no set-down in reach");
            let b = set_down_time_lower_bound(&task, rest);
            assert!(
                b.time_s <= best + 1e-9,
                "{name} {seed}: bound {b:?}, a set-down in {best} s"
            );
            ratios.push(best / b.time_s);
        }
        ratios.sort_by(f64::total_cmp);
        println!(
            "{name}: constructed set-down / bound from {:.2} to {:.2}, median {:.2}",
            ratios[0],
            ratios[ratios.len() - 1],
            ratios[ratios.len() / 2]
        );
    }
}

/// Distance from `p` to the rectangle `center +- half` horizontally (0 inside).
fn off_rectangle(p: DVec3, center: DVec3, half: [f64; 2]) -> f64 {
    let dx = ((p.x - center.x).abs() - half[0]).max(0.0);
    let dy = ((p.y - center.y).abs() - half[1]).max(0.0);
    dx.hypot(dy)
}

/// The set-down bound gives nothing away within its own windows but the stopping: over
/// sampled targets of the shipped scenarios, the joints move rest to rest, as the
/// actuators integrate them, to the quickest of some 5,000 poses that put the tip in
/// both the touchdown window and the end window (written here from the module docs'
/// formulas), so the motion enters the one and ends in the other. The bound is never
/// longer, and for a quarter of the targets or more such a motion is within 10 % of it
/// (the unloading ones: their bounds are longer, so the stop weighs less): a bound 10 %
/// longer fails here.
///
/// The windows also hold ends that no physical set-down reaches quickly (the payload off
/// to the side of its hook, higher than its support), see the test above for those.
#[test]
#[allow(clippy::print_stdout)] // what it measures, for `--nocapture`
fn the_set_down_bound_is_tight_to_its_windows() {
    let (mut close, mut total) = (0, 0);
    for name in SHIPPED {
        let s = Arc::new(Scenario::by_name(name).unwrap());
        let c = &s.crane;
        let lims = c.limits();
        let dt = s.limits.control_period_s / f64::from(s.limits.physics_substeps);
        let tol = s.success.placement_tol_m;
        let (rope, rh) = (s.rope.length_m, s.hook.radius_m);
        let a0 = rope + rh;
        let b0 = rh + s.hook.sling_m + s.payload.radius_m;
        let e = 0.01 * a0;
        let swing = s.success.max_residual_swing_deg.to_radians();
        let thr = s.limits.theta_thr_rad();
        // The end: the tip horizontally within tol + L sin(swing) of the rest, the
        // set-down's own condition (`SuccessSpec::rests`).
        let rho_end = tol + rope * swing.sin();
        assert!((rho_end - s.success.tip_over_load_m(rope)).abs() < 1e-12);
        let rho_touch = tol + a0 * thr.sin() + b0 + e;
        let (r, h) = (s.payload.radius_m, s.payload.length_m / 2.0);
        let mut here = 0;
        for seed in 0..40 {
            let task = Task::sample(Arc::clone(&s), seed);
            let rest = rest_below(&task);
            let top = rest.z - r;
            let z_lo = (rest.z - tol - b0 - e).max(top - b0 - e + (rope - rh) * thr.cos());
            let z_hi = (rest.z + tol + a0 + b0 + e).min(top + h.hypot(r) + b0 + a0 + e);
            let q0 = s.start_joints(task.target).to_array();
            let mut best = (f64::INFINITY, q0);
            for i in 0..=8 {
                for j in 0..64 {
                    for k in 0..=8 {
                        let rho = rho_end * (f64::from(i) / 8.0).min(0.999);
                        let phi = f64::from(j) * std::f64::consts::TAU / 64.0;
                        let z = z_lo + (z_hi - z_lo) * (0.001 + 0.998 * f64::from(k) / 8.0);
                        let tip = DVec3::new(rest.x + rho * phi.cos(), rest.y + rho * phi.sin(), z);
                        assert!((tip - DVec3::new(rest.x, rest.y, tip.z)).length() <= rho_end);
                        assert!(
                            off_rectangle(tip, s.target.center, s.target.half_extents) <= rho_touch
                        );
                        let ik = c.ik(tip, q0[0]);
                        if ik.clipped {
                            continue;
                        }
                        let q1 = ik.joints.to_array();
                        let t = slowest_rest_to_rest(q0, q1, &lims);
                        if t < best.0 {
                            best = (t, q1);
                        }
                    }
                }
            }
            let t = actuated(q0, best.1, &lims, dt);
            let b = set_down_time_lower_bound(&task, rest);
            assert!(
                b.time_s <= t + 1e-9,
                "{name} {seed}: bound {b:?}, a move into its windows in {t} s"
            );
            total += 1;
            if t <= 1.1 * b.time_s {
                close += 1;
                here += 1;
            }
        }
        println!("{name}: a move into the windows within 10 % of the bound: {here} of 40");
    }
    println!("a move into the windows within 10 % of the bound: {close} of {total}");
    assert!(
        4 * close >= total,
        "within 10 % of the bound: {close} of {total}"
    );
}

/// The reference is no bound but not below the bounds: on sampled targets of the shipped
/// scenarios it is at least the set-down bound (end = rest) and the placement bound (end
/// = the target).
#[test]
fn the_reference_is_at_least_the_bounds() {
    for name in SHIPPED {
        let s = Arc::new(Scenario::by_name(name).unwrap());
        for seed in 0..100 {
            let task = Task::sample(Arc::clone(&s), seed);
            let rest = rest_below(&task);
            let set_down = set_down_time_lower_bound(&task, rest);
            assert!(
                time_reference(&task, rest) >= set_down.time_s,
                "{name} {seed}: {set_down:?}"
            );
            let placement = placement_time_lower_bound(&task);
            assert!(
                time_reference(&task, task.target) >= placement.time_s,
                "{name} {seed}: {placement:?}"
            );
        }
    }
}

/// The medians over the 100 first sampled targets of each shipped scenario (printed with
/// `--nocapture`). On every one the settled endings' bounds are at least the reach bound
/// (their end windows lie within its window horizontally, and the heights where they do
/// not do not bind here) and below the 40 s episode.
#[test]
#[allow(clippy::print_stdout)] // what it measures, for `--nocapture`
fn medians_of_the_shipped_sets() {
    for name in SHIPPED {
        let s = Arc::new(Scenario::by_name(name).unwrap());
        let mut cols: [Vec<f64>; 4] = Default::default();
        for seed in 0..100 {
            let task = Task::sample(Arc::clone(&s), seed);
            let rest = rest_below(&task);
            let row = [
                transport_time_lower_bound(&task).time_s,
                set_down_time_lower_bound(&task, rest).time_s,
                placement_time_lower_bound(&task).time_s,
                time_reference(&task, rest),
            ];
            assert!(
                row[1] >= row[0] && row[2] >= row[0],
                "{name} {seed}: {row:?}"
            );
            assert!(row[1] < 40.0 && row[2] < 40.0, "{name} {seed}: {row:?}");
            for (col, x) in cols.iter_mut().zip(row) {
                col.push(x);
            }
        }
        let [reach, set_down, placement, reference] = cols.map(|mut c| {
            c.sort_by(f64::total_cmp);
            0.5 * (c[49] + c[50])
        });
        println!(
            "{name}: medians (s) reach bound {reach:.2}, set-down bound {set_down:.2}, \
             placement bound {placement:.2}, time_reference {reference:.2}"
        );
    }
}
