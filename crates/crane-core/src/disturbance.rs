//! Disturbances of an episode, each a scenario section that is off by default: wind on
//! the hanging load (`[wind]`), noise on what planners observe (`[noise]`) and actuator
//! imperfections (`[actuators]`). With every field at its default an episode is bit for
//! bit the same as without the section. Each draws from its own stream of the episode's
//! seed ([`stream_seed`]), so turning one on does not change the draws of another.
//!
//! What they model and how the simulation applies them is in `docs/disturbances.md`.

use serde::{Deserialize, Serialize};

use crate::scenario::MAX_DURATION_S;

/// The longest actuator delay, in control periods, the value the check has always used:
/// 50, 5 s at the shipped 0.1 s period, longer than a swing period of the hanging load
/// (about 4 s) and an eighth of the shipped 40 s episode.
pub const MAX_DELAY_STEPS: u32 = 50;

/// Wind: a horizontal air velocity, its mean plus gusts from an Ornstein-Uhlenbeck
/// process per horizontal axis, acting on the payload and the hook by quadratic drag.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct WindSpec {
    /// Mean air velocity, x and y (m/s).
    pub mean_m_s: [f64; 2],
    /// Stationary standard deviation of each horizontal gust component (m/s).
    pub gust_std_m_s: f64,
    /// Correlation time of the gusts (s).
    pub gust_tau_s: f64,
    /// Air density (kg/m^3).
    pub air_density_kg_m3: f64,
    /// Drag coefficient of the payload on its projected area (a cylinder in cross-flow).
    pub payload_drag_coef: f64,
    /// Drag coefficient of the hook ball on its cross-section.
    pub hook_drag_coef: f64,
}

impl Default for WindSpec {
    fn default() -> Self {
        WindSpec {
            mean_m_s: [0.0, 0.0],
            gust_std_m_s: 0.0,
            gust_tau_s: 3.0,
            air_density_kg_m3: 1.225,
            payload_drag_coef: 1.2,
            hook_drag_coef: 0.5,
        }
    }
}

impl WindSpec {
    /// Whether the wind blows at all.
    pub fn is_on(&self) -> bool {
        self.mean_m_s != [0.0, 0.0] || self.gust_std_m_s > 0.0
    }
}

/// Noise on the observation planners get (zero-mean Gaussian, standard deviations), and
/// errors of the lidar's warning bit. Outcomes and metrics use the true state.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseSpec {
    /// On each swing-angle component, x and y (rad); the hook's observed position and
    /// velocity follow the observed swing.
    pub swing_rad: f64,
    /// On each swing-rate component (rad/s).
    pub swing_rate_rad_s: f64,
    /// On each coordinate of the payload's position (m).
    pub payload_pos_m: f64,
    /// On each coordinate of the payload's velocity (m/s).
    pub payload_vel_m_s: f64,
    /// On each lidar range that hits something (m); a ray that hits nothing stays at
    /// the range.
    pub lidar_m: f64,
    /// Probability per step that the warning is on when no ray hits within range.
    pub warning_false_positive: f64,
    /// Probability per step that the warning is off when a ray hits within range.
    pub warning_false_negative: f64,
}

impl NoiseSpec {
    /// Whether any observation is noisy.
    pub fn is_on(&self) -> bool {
        *self != NoiseSpec::default()
    }

    /// Whether the swing or the payload's state is observed with noise: what a swing
    /// estimator has to filter.
    pub fn swing_is_noisy(&self) -> bool {
        self.swing_rad > 0.0
            || self.swing_rate_rad_s > 0.0
            || self.payload_pos_m > 0.0
            || self.payload_vel_m_s > 0.0
    }
}

/// Actuator imperfections: a command that takes effect late, and joints that move at
/// other speeds than their nominal limits (which is what planners are told).
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActuatorSpec {
    /// Control periods between a command and the actuators acting on it.
    pub delay_steps: u32,
    /// Relative error of every joint's speed limit: the joints move at most at
    /// `(1 + speed_error)` times their nominal speed (`-0.3`: 30 % slower).
    pub speed_error: f64,
}

impl ActuatorSpec {
    /// Whether the actuators differ from their nominal model.
    pub fn is_on(&self) -> bool {
        *self != ActuatorSpec::default()
    }
}

/// The three disturbance sections of a scenario.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Disturbances {
    /// `[wind]`.
    pub wind: WindSpec,
    /// `[noise]`.
    pub noise: NoiseSpec,
    /// `[actuators]`.
    pub actuators: ActuatorSpec,
}

impl Disturbances {
    /// Whether any disturbance is on.
    pub fn is_on(&self) -> bool {
        self.wind.is_on() || self.noise.is_on() || self.actuators.is_on()
    }

    /// Checks the values; an error is `(field, problem)`.
    pub fn check(&self) -> Result<(), (String, String)> {
        let bad = |f: &str, p: &str| Err((f.to_string(), p.to_string()));
        let w = &self.wind;
        if w.mean_m_s.iter().any(|v| !v.is_finite() || v.abs() > 60.0) {
            return bad("wind.mean_m_s", "each component must be within +-60 m/s");
        }
        let nonneg = [
            ("wind.gust_std_m_s", w.gust_std_m_s),
            ("wind.payload_drag_coef", w.payload_drag_coef),
            ("wind.hook_drag_coef", w.hook_drag_coef),
            ("noise.swing_rad", self.noise.swing_rad),
            ("noise.swing_rate_rad_s", self.noise.swing_rate_rad_s),
            ("noise.payload_pos_m", self.noise.payload_pos_m),
            ("noise.payload_vel_m_s", self.noise.payload_vel_m_s),
            ("noise.lidar_m", self.noise.lidar_m),
        ];
        for (f, v) in nonneg {
            if !(v >= 0.0 && v.is_finite()) {
                return bad(f, "must be a finite number, not negative");
            }
        }
        if !(w.gust_tau_s > 0.0 && w.gust_tau_s.is_finite()) {
            return bad("wind.gust_tau_s", "must be a positive number");
        }
        if w.gust_tau_s > MAX_DURATION_S {
            return Err((
                "wind.gust_tau_s".to_string(),
                format!("must be at most {MAX_DURATION_S} s"),
            ));
        }
        if !(w.air_density_kg_m3 > 0.0 && w.air_density_kg_m3 < 10.0) {
            return bad("wind.air_density_kg_m3", "must be in (0, 10) kg/m^3");
        }
        for (f, p) in [
            (
                "noise.warning_false_positive",
                self.noise.warning_false_positive,
            ),
            (
                "noise.warning_false_negative",
                self.noise.warning_false_negative,
            ),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return bad(f, "must be a probability in [0, 1]");
            }
        }
        if self.actuators.delay_steps > MAX_DELAY_STEPS {
            return Err((
                "actuators.delay_steps".to_string(),
                format!("must be at most {MAX_DELAY_STEPS} control periods"),
            ));
        }
        if !(self.actuators.speed_error > -0.9 && self.actuators.speed_error <= 2.0) {
            return bad("actuators.speed_error", "must be in (-0.9, 2]");
        }
        Ok(())
    }
}

/// The default table of an optional section (`wind`, `noise`, `actuators`), so that a
/// field of a section a file leaves out can still be set (`wind.mean_m_s.1=8`).
pub fn default_section(name: &str) -> Option<toml::Table> {
    let table = |v: Result<toml::Value, toml::ser::Error>| match v {
        Ok(toml::Value::Table(t)) => Some(t),
        _ => None,
    };
    match name {
        "wind" => table(toml::Value::try_from(WindSpec::default())),
        "noise" => table(toml::Value::try_from(NoiseSpec::default())),
        "actuators" => table(toml::Value::try_from(ActuatorSpec::default())),
        _ => None,
    }
}

/// A disturbance's random stream: the seed it draws from in the episode of `seed`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// Wind gusts.
    Wind,
    /// Observation noise.
    Noise,
}

/// The seed of `stream` in the episode of `episode_seed` (a SplitMix64 mix, so that
/// streams and nearby episode seeds do not overlap).
pub fn stream_seed(episode_seed: u64, stream: Stream) -> u64 {
    let tag: u64 = match stream {
        Stream::Wind => 0x7769_6e64,
        Stream::Noise => 0x6e6f_6973,
    };
    let mut z = episode_seed ^ tag.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}
