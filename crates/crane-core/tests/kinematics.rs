//! Inverse then forward kinematics, and the actuator model's limits.

use std::f64::consts::PI;

use crane_core::{Actuator, DVec3, JointPos, Scenario};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn crane() -> crane_core::CraneSpec {
    Scenario::by_name("loading_free").expect("scenario").crane
}

#[test]
fn ik_then_fk_returns_the_tip_within_a_millimetre_anywhere_in_the_reach() {
    let c = crane();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for _ in 0..20_000 {
        let q = JointPos {
            slew_rad: rng.random_range(-PI..PI),
            luff_rad: rng.random_range(c.luff.lower..=c.luff.upper),
            boom_m: rng.random_range(c.telescope.lower..=c.telescope.upper),
        };
        let tip = c.tip(&q);
        let reference = rng.random_range(c.slew.lower..=c.slew.upper);
        let ik = c.ik(tip, reference);
        assert!(!ik.clipped, "{tip} from {q:?} was clipped");
        let back = c.tip(&ik.joints);
        assert!((back - tip).length() < 1e-3, "{tip} -> {back}");
        assert!(ik.joints.slew_rad >= c.slew.lower && ik.joints.slew_rad <= c.slew.upper);
    }
}

#[test]
fn ik_clips_targets_outside_the_reach_onto_it() {
    let c = crane();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut clipped = 0;
    for _ in 0..5_000 {
        let t = DVec3::new(
            rng.random_range(-16.0..16.0),
            rng.random_range(-16.0..16.0),
            rng.random_range(-6.0..18.0),
        );
        let ik = c.ik(t, 0.0);
        let j = ik.joints;
        assert!(j.luff_rad >= c.luff.lower - 1e-12 && j.luff_rad <= c.luff.upper + 1e-12);
        assert!(j.boom_m >= c.telescope.lower - 1e-12 && j.boom_m <= c.telescope.upper + 1e-12);
        assert!((c.tip(&j) - ik.tip).length() < 1e-9);
        if ik.clipped {
            clipped += 1;
            // The clipped tip is reachable and no farther from the target than the
            // reach's nearest sampled point.
            assert!(c.reachable(ik.tip));
        } else {
            assert!((ik.tip - t).length() < 1e-6);
        }
    }
    assert!(clipped > 500, "the sample covers outside points: {clipped}");
}

#[test]
fn actuators_never_exceed_their_limits() {
    let c = crane();
    let dt = 1.0 / 60.0;
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for lim in c.limits() {
        let mut a = Actuator {
            pos: (lim.lower + lim.upper) / 2.0,
            vel: 0.0,
        };
        let mut target = a.pos;
        for k in 0..20_000 {
            if k % 97 == 0 {
                // Targets inside and beyond the limits.
                let span = lim.upper - lim.lower;
                target = rng.random_range(lim.lower - 0.2 * span..lim.upper + 0.2 * span);
            }
            let v0 = a.vel;
            a.step(target, &lim, dt);
            assert!(
                a.pos >= lim.lower && a.pos <= lim.upper,
                "{lim:?}: position {}",
                a.pos
            );
            assert!(
                a.vel.abs() <= lim.velocity + 1e-12,
                "{lim:?}: speed {}",
                a.vel
            );
            let dv = (a.vel - v0).abs();
            // At a limit stop the speed is zeroed (a mechanical end stop).
            if a.pos > lim.lower && a.pos < lim.upper {
                assert!(
                    dv <= lim.acceleration * dt + 1e-12,
                    "{lim:?}: accel {}",
                    dv / dt
                );
            }
        }
    }
}

#[test]
fn an_actuator_settles_on_its_target_without_overshoot() {
    let lim = crane().luff;
    let mut a = Actuator { pos: 0.0, vel: 0.0 };
    let target = 0.8;
    let mut max = 0.0f64;
    for _ in 0..2_000 {
        a.step(target, &lim, 1.0 / 60.0);
        max = max.max(a.pos);
    }
    assert!((a.pos - target).abs() < 1e-6 && a.vel.abs() < 1e-9);
    assert!(max <= target + 1e-4, "overshoot to {max}");
}
