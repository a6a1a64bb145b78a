//! The transport-time lower bound against a case worked out by hand.

use std::sync::Arc;

use crane_core::{DVec3, Scenario, Task, joint_min_time, transport_time_lower_bound};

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
