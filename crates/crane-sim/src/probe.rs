//! Scripted crane motions that probe the rope's physics, shared by the physics tests
//! and the solver-settings sweep of the `env_step` benchmark.

use crane_core::{Actuator, DVec3, JointPos, Scenario};

use crate::SimConfig;
use crate::world::CraneWorld;

/// A world with the payload lifted `lift_m` straight up at 0.2 m/s from its start and
/// left to settle for 6 s; returns it with the joints and the physics step (s).
pub fn lifted_world(s: &Scenario, cfg: &SimConfig, lift_m: f64) -> (CraneWorld, JointPos, f64) {
    let tip0 = s.tip_for(s.payload.start);
    let q0 = s.crane.ik(tip0, std::f64::consts::PI).joints;
    let mut w = CraneWorld::build(s, &q0, cfg);
    let dt = s.limits.control_period_s / f64::from(s.limits.physics_substeps);
    let n = ((lift_m / (0.2 * dt)) as usize).max(1);
    let mut q = q0;
    for k in 0..=n {
        let tip = tip0 + DVec3::Z * (lift_m * k as f64 / n as f64);
        q = s.crane.ik(tip, q.slew_rad).joints;
        w.set_crane_target(&s.crane, &q);
        w.step();
    }
    for _ in 0..(6.0 / dt) as usize {
        w.set_crane_target(&s.crane, &q);
        w.step();
    }
    (w, q, dt)
}

/// A sideways slew of the tip with a trapezoidal speed profile: acceleration `acc_m_s2`
/// at the tip's radius up to `speed_m_s`, then braking at the same rate, then holding
/// still for `hold_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlewProfile {
    /// Tip acceleration (m/s^2).
    pub acc_m_s2: f64,
    /// Top tip speed (m/s).
    pub speed_m_s: f64,
    /// Time held still after stopping (s).
    pub hold_s: f64,
}

impl SlewProfile {
    /// Drives the slew of `w` from joints `q` with physics step `dt`, calling `each`
    /// with the world and the time after every physics step.
    pub fn drive(
        &self,
        s: &Scenario,
        w: &mut CraneWorld,
        q: JointPos,
        dt: f64,
        mut each: impl FnMut(&CraneWorld, f64),
    ) {
        let radius = (s.crane.tip(&q) - s.crane.slew_origin).truncate().length();
        let (alpha, omega) = (self.acc_m_s2 / radius, self.speed_m_s / radius);
        let t_acc = omega / alpha;
        let total = 3.0 * t_acc + self.hold_s;
        let mut a = Actuator {
            pos: q.slew_rad,
            vel: 0.0,
        };
        let mut t = 0.0;
        while t < total {
            let accel = if t < t_acc {
                alpha
            } else if t < 2.0 * t_acc {
                0.0
            } else if t < 3.0 * t_acc {
                -alpha
            } else {
                0.0
            };
            a.vel = if t < 3.0 * t_acc {
                a.vel + accel * dt
            } else {
                0.0
            };
            a.pos += a.vel * dt;
            let qq = JointPos {
                slew_rad: a.pos,
                ..q
            };
            w.set_crane_target(&s.crane, &qq);
            w.step();
            t += dt;
            each(w, t);
        }
    }
}

/// Peak rope stretch (fraction) while the payload, lifted 1 m, is slewed at 1 m/s^2 up
/// to 1 m/s and stopped: the acceptance check of the rope model.
pub fn peak_stretch_under_slew(s: &Scenario, cfg: &SimConfig) -> f64 {
    let (mut w, q, dt) = lifted_world(s, cfg, 1.0);
    let mut peak = w.rope_stretch(s.rope.length_m);
    let profile = SlewProfile {
        acc_m_s2: 1.0,
        speed_m_s: 1.0,
        hold_s: 3.0,
    };
    profile.drive(s, &mut w, q, dt, |w, _| {
        peak = peak.max(w.rope_stretch(s.rope.length_m));
    });
    peak
}
