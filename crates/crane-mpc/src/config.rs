//! Configurations of the MPC, the plain tracker and the reference they share, with
//! defaults, validation, and reading from a scenario's `[planners.*]` tables.
//!
//! - `[planners.mpc]`: [`MpcConfig`] (the `reference` field excepted);
//! - `[planners.track]`: [`TrackConfig`] (the `reference` field excepted);
//! - `[planners.reference]`: [`ReferenceConfig`], shared by both so that a paired
//!   comparison of `direct-mpc` and `direct-track` follows one reference.
//!
//! Unknown fields are rejected; every error names the field. The configs serialise
//! with the same field names (the `reference` field excepted: it is its own table), so
//! a resolved config written by a run reads back with the same deserialiser.

use crane_core::Scenario;
use serde::{Deserialize, Serialize};

/// Why a configuration was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// The table has an unknown field or a value of the wrong type.
    #[error("`{table}`: {message}")]
    Parse {
        /// The table, e.g. `planners.mpc`.
        table: String,
        /// The parser's message (names the field).
        message: String,
    },
    /// A field has a value outside its range.
    #[error("field `{field}`: {problem}")]
    Invalid {
        /// Dotted path of the field, e.g. `planners.mpc.horizon`.
        field: String,
        /// What is wrong with it.
        problem: String,
    },
}

fn invalid(table: &str, field: &str, problem: impl Into<String>) -> ConfigError {
    ConfigError::Invalid {
        field: format!("{table}.{field}"),
        problem: problem.into(),
    }
}

/// `x` must be finite and in `(lo, hi]`.
fn check_range(table: &str, field: &str, x: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
    if x > lo && x <= hi && x.is_finite() {
        Ok(())
    } else {
        Err(invalid(
            table,
            field,
            format!("must be in ({lo}, {hi}], found {x}"),
        ))
    }
}

/// `x` must be finite and `>= 0`.
fn check_nonneg(table: &str, field: &str, x: f64) -> Result<(), ConfigError> {
    if x >= 0.0 && x.is_finite() {
        Ok(())
    } else {
        Err(invalid(
            table,
            field,
            format!("must be a finite number >= 0, found {x}"),
        ))
    }
}

/// Parses `[planners.<name>]` of `s` into `T`, or `T::default()` when absent.
fn read_table<T: for<'de> Deserialize<'de> + Default>(
    s: &Scenario,
    name: &str,
) -> Result<T, ConfigError> {
    let table = format!("planners.{name}");
    match s.planners.get(name) {
        None => Ok(T::default()),
        Some(toml::Value::Table(t)) => {
            toml::Value::Table(t.clone())
                .try_into()
                .map_err(|e: toml::de::Error| ConfigError::Parse {
                    table,
                    message: e.message().to_string(),
                })
        }
        Some(other) => Err(ConfigError::Parse {
            table,
            message: format!("must be a table, found a {}", other.type_str()),
        }),
    }
}

/// How a reference path is timed (see [`ReferenceConfig::timing`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Timing {
    /// Blended corners, the fastest timing within the joints' limits.
    TimeOptimal,
    /// Straight segments, capped tip speed and acceleration, slow corners.
    Conservative,
}

/// How the reference path is made and time-parameterised (shared by the MPC and the
/// tracker; `[planners.reference]`).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct ReferenceConfig {
    /// How the path is timed: `time-optimal` (corners blended by `blend_m`, the fastest
    /// timing under `joint_speed_fraction` and `joint_accel_fraction` of every joint's
    /// limits, their path-curvature terms included, and the tip's horizontal
    /// acceleration within `max_accel_m_s2`, the swing it asks of the controller) or `conservative` (straight segments,
    /// tip speed and acceleration caps, the joints' limits scaled by `speed_fraction`
    /// and `accel_fraction` along each direction, slow corners) (default:
    /// time-optimal).
    pub timing: Timing,
    /// Largest distance of a blended corner from the path's corner (m) (default: 0.1).
    pub blend_m: f64,
    /// Fraction of each joint's speed limit the time-optimal timing uses (default: 0.9).
    pub joint_speed_fraction: f64,
    /// Fraction of each joint's acceleration limit the time-optimal timing uses
    /// (default: 0.6).
    pub joint_accel_fraction: f64,
    /// Clearance of the payload's bottom over the highest truck part under the direct
    /// path's crossing (m) (default: 0.5).
    pub clearance_m: f64,
    /// Horizontal margin around the payload's footprint when looking for the truck
    /// parts the crossing passes over (m) (default: 0.5).
    pub footprint_margin_m: f64,
    /// Shortest final descent of the direct path onto the target (m): the crossing is at
    /// least this high over the target, so that the payload arrives from above with the
    /// crossing's swing damped (default: 0.5).
    pub final_descent_m: f64,
    /// Fraction of each joint's speed limit the conservative timing uses (default: 0.8).
    pub speed_fraction: f64,
    /// Fraction of each joint's acceleration limit the conservative timing uses
    /// (default: 0.5).
    pub accel_fraction: f64,
    /// Upper bound on the conservative timing's tip speed (m/s) (default: 0.8).
    pub max_speed_m_s: f64,
    /// Upper bound on the tip's acceleration: along the path for the conservative
    /// timing, horizontal for the time-optimal one (m/s^2; 0.25 is a steady lean of
    /// 1.5 degrees) (default: 0.25).
    pub max_accel_m_s2: f64,
    /// Arc-length resolution of the time parameterisation (m) (default: 0.02).
    pub sample_m: f64,
    /// The set-down ending's descent, from over the target straight down: its speed
    /// until `set_down_final_m` above the touchdown (m/s) (default: 0.3).
    pub set_down_approach_m_s: f64,
    /// How far above the touchdown the descent slows to `set_down_speed_m_s` (m)
    /// (default: 0.1).
    pub set_down_final_m: f64,
    /// The descent's speed over its last stretch, through the touchdown (m/s) (default:
    /// 0.08, under half the default touchdown limit of 0.2 m/s, so that the MPC's
    /// sideways corrections and the rope's bounce leave a margin).
    pub set_down_speed_m_s: f64,
    /// The descent's acceleration and deceleration (m/s^2) (default: 0.3).
    pub set_down_accel_m_s2: f64,
    /// How long the tip holds over the target before the descent, for the swing to
    /// settle (s) (default: 1).
    pub set_down_dwell_s: f64,
    /// How far the descent lowers the tip below the tip that holds the payload at rest
    /// on its support, so that the support carries the load and the sling goes slack (m)
    /// (default: 0.2).
    pub set_down_slack_m: f64,
}

impl Default for ReferenceConfig {
    fn default() -> Self {
        ReferenceConfig {
            timing: Timing::TimeOptimal,
            blend_m: 0.1,
            joint_speed_fraction: 0.9,
            joint_accel_fraction: 0.6,
            clearance_m: 0.5,
            footprint_margin_m: 0.5,
            final_descent_m: 0.5,
            speed_fraction: 0.8,
            accel_fraction: 0.5,
            max_speed_m_s: 0.8,
            max_accel_m_s2: 0.25,
            sample_m: 0.02,
            set_down_approach_m_s: 0.3,
            set_down_final_m: 0.1,
            set_down_speed_m_s: 0.08,
            set_down_accel_m_s2: 0.3,
            set_down_dwell_s: 1.0,
            set_down_slack_m: 0.2,
        }
    }
}

impl ReferenceConfig {
    const TABLE: &'static str = "planners.reference";

    /// Reads `[planners.reference]` of `s` (defaults when absent) and validates it.
    pub fn from_scenario(s: &Scenario) -> Result<ReferenceConfig, ConfigError> {
        let c: ReferenceConfig = read_table(s, "reference")?;
        c.validate()?;
        Ok(c)
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let t = Self::TABLE;
        check_nonneg(t, "clearance_m", self.clearance_m)?;
        check_nonneg(t, "footprint_margin_m", self.footprint_margin_m)?;
        check_nonneg(t, "final_descent_m", self.final_descent_m)?;
        check_range(t, "speed_fraction", self.speed_fraction, 0.0, 1.0)?;
        check_range(t, "accel_fraction", self.accel_fraction, 0.0, 1.0)?;
        check_range(t, "max_speed_m_s", self.max_speed_m_s, 0.0, 10.0)?;
        check_range(t, "max_accel_m_s2", self.max_accel_m_s2, 0.0, 10.0)?;
        check_range(t, "sample_m", self.sample_m, 0.0, 0.5)?;
        check_range(
            t,
            "set_down_approach_m_s",
            self.set_down_approach_m_s,
            0.0,
            2.0,
        )?;
        check_nonneg(t, "set_down_final_m", self.set_down_final_m)?;
        check_range(t, "set_down_speed_m_s", self.set_down_speed_m_s, 0.0, 1.0)?;
        check_range(
            t,
            "set_down_accel_m_s2",
            self.set_down_accel_m_s2,
            0.0,
            10.0,
        )?;
        check_range(t, "set_down_slack_m", self.set_down_slack_m, 0.0, 1.0)?;
        check_nonneg(t, "set_down_dwell_s", self.set_down_dwell_s)?;
        check_nonneg(t, "blend_m", self.blend_m)?;
        check_range(
            t,
            "joint_speed_fraction",
            self.joint_speed_fraction,
            0.0,
            1.0,
        )?;
        check_range(
            t,
            "joint_accel_fraction",
            self.joint_accel_fraction,
            0.0,
            1.0,
        )?;
        Ok(())
    }
}

/// The plain tracker's settings (`[planners.track]`).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackConfig {
    /// Proportional gain: the fraction of the tip's error to the reference commanded as
    /// the next tip increment (1/step) (default: 1.0).
    pub gain: f64,
    /// Input shaper applied to the reference: `none`, `zv` or `zvd`
    /// ([`crate::shaping`]) (default: none).
    pub shaper: crate::shaping::ShaperKind,
    /// The reference (from `[planners.reference]`, not from this table; a record of
    /// the resolved config writes it beside this one, not inside).
    #[serde(skip)]
    pub reference: ReferenceConfig,
}

impl Default for TrackConfig {
    fn default() -> Self {
        TrackConfig {
            gain: 1.0,
            shaper: crate::shaping::ShaperKind::None,
            reference: ReferenceConfig::default(),
        }
    }
}

impl TrackConfig {
    const TABLE: &'static str = "planners.track";

    /// Reads `[planners.track]` and `[planners.reference]` of `s` (defaults when
    /// absent) and validates them.
    pub fn from_scenario(s: &Scenario) -> Result<TrackConfig, ConfigError> {
        let mut c: TrackConfig = read_table(s, "track")?;
        c.reference = ReferenceConfig::from_scenario(s)?;
        c.validate()?;
        Ok(c)
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range(Self::TABLE, "gain", self.gain, 0.0, 2.0)?;
        self.reference.validate()
    }
}

/// The MPC's settings (`[planners.mpc]`). Weights are per control step of the horizon;
/// the costs are sums over the horizon of the squared quantities times their weights.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct MpcConfig {
    /// Horizon N: control steps predicted (default: 30, 3 s: the swing's slow periods
    /// are 4.0 and 4.4 s).
    pub horizon: usize,
    /// Decision knots M over the horizon: the tip velocity is decided at M steps (step
    /// 1, then quadratically spaced to step N) and interpolated linearly between them
    /// (move blocking); M >= N decides every step (default: 8).
    pub knots: usize,
    /// Weight of the tip's position error to the reference (1/m^2) (default: 40).
    pub w_position: f64,
    /// Weight of the tip's velocity error to the reference (s^2/m^2) (default: 10).
    pub w_velocity: f64,
    /// Weight of the rope and payload swing angles (1/rad^2) (default: 2000).
    pub w_swing: f64,
    /// Weight of the rope and payload swing rates (s^2/rad^2) (default: 200).
    pub w_swing_rate: f64,
    /// Weight of the tip acceleration, the effort (s^4/m^2) (default: 1).
    pub w_accel: f64,
    /// Weight of the change of tip acceleration between steps (s^4/m^2) (default: 5).
    pub w_jerk: f64,
    /// Multiplier of the tracking and swing weights at the last step (default: 5).
    pub w_terminal: f64,
    /// Fraction of each joint's speed limit the plan may use (default: 0.95).
    pub speed_fraction: f64,
    /// Fraction of each joint's acceleration limit the plan may use (default: 0.8).
    pub accel_fraction: f64,
    /// The swing-angle constraint (deg), the bound the MPC keeps the rope's swing within;
    /// a path planner paired with the MPC sizes its swing envelope by it. `None` uses the
    /// scenario's `theta_thr_deg` (default: 5). 0 is accepted and makes the constraint set
    /// infeasible as soon as the rope swings at all (used to test the fallback).
    pub theta_max_deg: Option<f64>,
    /// Fraction of each joint's acceleration limit used to slow down after a failed
    /// solve (default: 0.5).
    pub fallback_decel_fraction: f64,
    /// Interior-point iteration limit of one solve (default: 50).
    pub max_iter: u32,
    /// Solver tolerance on the duality gap and the feasibility residuals (default: 1e-7).
    pub tolerance: f64,
    /// Process noise of the swing estimator, the Kalman filter that runs when the
    /// scenario's `[noise]` makes the swing or the payload's state noisy: the standard
    /// deviation of a white angular acceleration on each swing angle (rad/s^2)
    /// (default: 0.05, chosen on validation targets: docs/disturbances.md).
    pub estimator_accel_std: f64,
    /// The reference (from `[planners.reference]`, not from this table; a record of
    /// the resolved config writes it beside this one, not inside).
    #[serde(skip)]
    pub reference: ReferenceConfig,
}

impl Default for MpcConfig {
    fn default() -> Self {
        MpcConfig {
            horizon: 30,
            knots: 8,
            w_position: 40.0,
            w_velocity: 10.0,
            w_swing: 2000.0,
            w_swing_rate: 200.0,
            w_accel: 1.0,
            w_jerk: 5.0,
            w_terminal: 5.0,
            speed_fraction: 0.95,
            accel_fraction: 0.8,
            theta_max_deg: Some(5.0),
            fallback_decel_fraction: 0.5,
            max_iter: 50,
            tolerance: 1e-7,
            estimator_accel_std: 0.05,
            reference: ReferenceConfig::default(),
        }
    }
}

impl MpcConfig {
    const TABLE: &'static str = "planners.mpc";

    /// Reads `[planners.mpc]` and `[planners.reference]` of `s` (defaults when absent)
    /// and validates them.
    pub fn from_scenario(s: &Scenario) -> Result<MpcConfig, ConfigError> {
        let mut c: MpcConfig = read_table(s, "mpc")?;
        c.reference = ReferenceConfig::from_scenario(s)?;
        c.validate()?;
        Ok(c)
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let t = Self::TABLE;
        if !(2..=200).contains(&self.horizon) {
            return Err(invalid(
                t,
                "horizon",
                format!("must be 2..=200 steps, found {}", self.horizon),
            ));
        }
        if !(2..=200).contains(&self.knots) {
            return Err(invalid(
                t,
                "knots",
                format!("must be 2..=200, found {}", self.knots),
            ));
        }
        for (field, w) in [
            ("w_position", self.w_position),
            ("w_velocity", self.w_velocity),
            ("w_swing", self.w_swing),
            ("w_swing_rate", self.w_swing_rate),
            ("w_accel", self.w_accel),
            ("w_jerk", self.w_jerk),
            ("w_terminal", self.w_terminal),
        ] {
            check_nonneg(t, field, w)?;
        }
        if !(self.w_accel > 0.0 || self.w_jerk > 0.0) {
            return Err(invalid(
                t,
                "w_accel",
                "w_accel or w_jerk must be positive (the QP needs a strictly convex effort cost)",
            ));
        }
        check_range(t, "speed_fraction", self.speed_fraction, 0.0, 1.0)?;
        check_range(t, "accel_fraction", self.accel_fraction, 0.0, 1.0)?;
        check_range(
            t,
            "fallback_decel_fraction",
            self.fallback_decel_fraction,
            0.0,
            1.0,
        )?;
        if let Some(th) = self.theta_max_deg
            && !(0.0..90.0).contains(&th)
        {
            return Err(invalid(
                t,
                "theta_max_deg",
                format!("must be in [0, 90) degrees, found {th}"),
            ));
        }
        if !(1..=10_000).contains(&self.max_iter) {
            return Err(invalid(
                t,
                "max_iter",
                format!("must be 1..=10000, found {}", self.max_iter),
            ));
        }
        check_range(t, "tolerance", self.tolerance, 0.0, 1e-2)?;
        check_range(t, "estimator_accel_std", self.estimator_accel_std, 0.0, 1e3)?;
        self.reference.validate()
    }
}
