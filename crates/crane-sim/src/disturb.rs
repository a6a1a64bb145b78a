//! The simulation side of a scenario's disturbances ([`crane_core::disturbance`]): the
//! wind's gust process and drag, and the observation noise. Each has its own random
//! stream of the episode's seed.

use crane_core::disturbance::{NoiseSpec, Stream, WindSpec, stream_seed};
use crane_core::{DVec3, Observation, SwingState};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A standard normal draw (Box-Muller on two uniforms in (0, 1]).
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// The wind of one episode: the mean plus an Ornstein-Uhlenbeck gust per horizontal
/// axis, started from its stationary distribution and advanced by its exact
/// discretisation.
#[derive(Debug, Clone)]
pub struct Wind {
    spec: WindSpec,
    gust: [f64; 2],
    rng: ChaCha8Rng,
}

impl Wind {
    /// The wind of the episode of `seed`.
    pub fn new(spec: &WindSpec, seed: u64) -> Wind {
        let mut rng = ChaCha8Rng::seed_from_u64(stream_seed(seed, Stream::Wind));
        let s = spec.gust_std_m_s;
        let gust = if s > 0.0 {
            [s * normal(&mut rng), s * normal(&mut rng)]
        } else {
            [0.0; 2]
        };
        Wind {
            spec: *spec,
            gust,
            rng,
        }
    }

    /// The air velocity now (m/s, horizontal).
    pub fn velocity(&self) -> DVec3 {
        DVec3::new(
            self.spec.mean_m_s[0] + self.gust[0],
            self.spec.mean_m_s[1] + self.gust[1],
            0.0,
        )
    }

    /// Advances the gusts by `dt` seconds.
    pub fn advance(&mut self, dt: f64) {
        let s = self.spec.gust_std_m_s;
        if s <= 0.0 {
            return;
        }
        let a = (-dt / self.spec.gust_tau_s).exp();
        let b = s * (1.0 - a * a).sqrt();
        for g in &mut self.gust {
            *g = a * *g + b * normal(&mut self.rng);
        }
    }

    /// Quadratic drag `0.5 rho cd A |v| v` of the air at `air` on a body moving at
    /// `vel` with projected area `area` (m^2) across the relative flow.
    fn drag(&self, air: DVec3, vel: DVec3, cd: f64, area: impl Fn(DVec3) -> f64) -> DVec3 {
        let rel = air - vel;
        let speed = rel.length();
        if speed < 1e-9 {
            return DVec3::ZERO;
        }
        0.5 * self.spec.air_density_kg_m3 * cd * area(rel / speed) * speed * rel
    }

    /// The drag on the payload, a cylinder of `length` and `radius` whose axis is
    /// `axis` (unit), moving at `vel`: its projected area across the flow is the side's
    /// `2 r L sin(phi)` plus the ends' `pi r^2 |cos(phi)|`, `phi` between axis and flow.
    pub fn payload_force(&self, vel: DVec3, axis: DVec3, length: f64, radius: f64) -> DVec3 {
        self.drag(self.velocity(), vel, self.spec.payload_drag_coef, |u| {
            let c = axis.dot(u).abs().min(1.0);
            let s = (1.0 - c * c).sqrt();
            2.0 * radius * length * s + std::f64::consts::PI * radius * radius * c
        })
    }

    /// The drag on the hook, a ball of `radius`, moving at `vel`.
    pub fn hook_force(&self, vel: DVec3, radius: f64) -> DVec3 {
        self.drag(self.velocity(), vel, self.spec.hook_drag_coef, |_| {
            std::f64::consts::PI * radius * radius
        })
    }
}

/// The observation noise of one episode.
#[derive(Debug, Clone)]
pub struct ObsNoise {
    spec: NoiseSpec,
    rng: ChaCha8Rng,
}

impl ObsNoise {
    /// The noise of the episode of `seed`.
    pub fn new(spec: &NoiseSpec, seed: u64) -> ObsNoise {
        ObsNoise {
            spec: *spec,
            rng: ChaCha8Rng::seed_from_u64(stream_seed(seed, Stream::Noise)),
        }
    }

    fn gauss(&mut self, std: f64) -> f64 {
        if std > 0.0 {
            std * normal(&mut self.rng)
        } else {
            0.0
        }
    }

    fn gauss3(&mut self, std: f64) -> DVec3 {
        DVec3::new(self.gauss(std), self.gauss(std), self.gauss(std))
    }

    /// The observation a planner gets of the true `state`, with a lidar of `range`
    /// metres. The swing components and rates get their noise, and the hook's position
    /// and velocity are those of the observed swing (at the true rope length), so that
    /// no field gives the true swing away; the payload's position and velocity get
    /// theirs and the distance to the target follows; lidar ranges that hit get theirs,
    /// and the warning bit its false positives and negatives. Draws happen in a fixed
    /// order whatever the values, so one field's noise level does not change another's
    /// draws.
    pub fn observe(&mut self, state: &Observation, range: f32) -> Observation {
        let mut obs = state.clone();
        let sp = self.spec;
        let mut sw = state.swing;
        sw.x_rad += self.gauss(sp.swing_rad);
        sw.y_rad += self.gauss(sp.swing_rad);
        sw.x_rate += self.gauss(sp.swing_rate_rad_s);
        sw.y_rate += self.gauss(sp.swing_rate_rad_s);
        if sp.swing_rad > 0.0 || sp.swing_rate_rad_s > 0.0 {
            let len = (state.hook_pos - state.tip_pos).length();
            let (pos, vel) = hook_from_swing(state.tip_pos, state.tip_vel, &sw, len);
            obs.hook_pos = pos;
            obs.hook_vel = vel;
            let (tx, ty) = (sw.x_rad.tan(), sw.y_rad.tan());
            sw.angle_rad = (tx * tx + ty * ty).sqrt().atan();
        }
        obs.swing = sw;
        obs.payload_pos += self.gauss3(sp.payload_pos_m);
        obs.payload_vel += self.gauss3(sp.payload_vel_m_s);
        obs.distance_m = (obs.payload_pos - obs.target).length();
        for d in &mut obs.lidar_m {
            let n = self.gauss(sp.lidar_m) as f32;
            if *d < range {
                *d = (*d + n).clamp(0.0, range.next_down());
            }
        }
        let seen = obs.lidar_m.iter().any(|&d| d < range);
        let u: f64 = self.rng.random();
        obs.warning = if seen {
            u >= sp.warning_false_negative
        } else {
            u < sp.warning_false_positive
        };
        obs
    }
}

/// The hook's position and velocity for a rope of `len` metres from the tip (at `tip`,
/// moving at `tip_vel`) at the swing `sw`: the inverse of [`SwingState::from_rope`].
pub fn hook_from_swing(tip: DVec3, tip_vel: DVec3, sw: &SwingState, len: f64) -> (DVec3, DVec3) {
    let (tx, ty) = (sw.x_rad.tan(), sw.y_rad.tan());
    let h = len / (1.0 + tx * tx + ty * ty).sqrt();
    let (dx, dy) = (h * tx, h * ty);
    // d/dt (h tan x) with h's own change left out (second order in the angles), then
    // the vertical rate that keeps the length.
    let vx = h * sw.x_rate / sw.x_rad.cos().powi(2);
    let vy = h * sw.y_rate / sw.y_rad.cos().powi(2);
    let vz = (dx * vx + dy * vy) / h.max(1e-9);
    (
        tip + DVec3::new(dx, dy, -h),
        tip_vel + DVec3::new(vx, vy, vz),
    )
}
