//! The planner's settings: [`RrtConfig`], with a default for every field, validation
//! that names the field, and reading from a scenario's `[planners.rrt]` table.

use crane_core::Scenario;
use serde::{Deserialize, Serialize};

/// Settings of the RRT* planner. Every field has a default; a `[planners.rrt]` table
/// in a scenario may set any of them (unknown fields are rejected).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RrtConfig {
    /// What the search's states are: `"tip"`, boom-tip positions, edges straight at the
    /// tip, the path length the cost; or `"joint"`, the joints scaled by their speed
    /// limits ([`crate::space::JointSpace`]), edges straight in the joints, the cost
    /// about the time at full joint speed (default: "tip").
    pub space: SearchSpace,
    /// Steering range in tip space: the longest edge the tree grows towards a sample (m)
    /// (default: 3.0).
    pub range_m: f64,
    /// Steering range in joint space, in the scaled joints (s): the longest edge the
    /// tree grows towards a sample (default: 4.0).
    pub joint_range_s: f64,
    /// In joint space, the largest distance of an edge's tip curve from the chords its
    /// load checks sweep along; added to `safety_m` there (m) (default: 0.01).
    pub chord_tol_m: f64,
    /// Probability of sampling the goal instead of a random state, in [0, 1)
    /// (default: 0.05).
    pub goal_bias: f64,
    /// Swing margin: the sideways displacement of the hook allowed for swing (m). The
    /// load is inflated sideways in proportion to depth below the tip, so that the
    /// payload's inflation is this times its depth over the rope length; must be below
    /// the rope length. `None` takes it from the scenario: rope length times
    /// sin(theta_thr), about 1.03 m for a 3 m rope and 20 deg (default: None).
    pub swing_margin_m: Option<f64>,
    /// Downward margin: how far the load's lowest parts (hook and payload) are extended
    /// straight down for every state and motion check, so that the planned path keeps
    /// this vertical clearance (beyond `safety_m`) for a load that in execution hangs
    /// lower than the rigid model says (rope stretch, the column pitching on its sling,
    /// the tracker's vertical error). It does not apply to the lift off the start
    /// surface nor to the final descent onto the goal, which are checked with the
    /// exact load. Non-negative (m) (default: 0.3).
    pub below_m: f64,
    /// Distance kept between the (inflated) load and every obstacle (m) (default: 0.02).
    pub safety_m: f64,
    /// Distance kept between the crane's column, boom and extension and every obstacle
    /// and environment item, for the tracker's joint errors (m) (default: 0.1).
    pub boom_safety_m: f64,
    /// Check the crane's column, boom and extension against the scene and the load at
    /// every state and edge; off, only the load is planned for (a problem about the load
    /// alone, or a scene that the crane stands inside) (default: true).
    pub check_crane: bool,
    /// Height of the vertical lift off the start surface that begins every path; on it
    /// the resting payload may touch its start surface, and at its top the load with
    /// its margins must be clear, so it must exceed `below_m + safety_m` (m). `None`
    /// derives it per task: the lowest height on a 1 cm grid above `below_m + safety_m`
    /// where the load with its margins is clear (0.33 m with the defaults on a flat
    /// surface) (default: None).
    pub lift_m: Option<f64>,
    /// Steps shorter than this are not resolved when an edge is checked against the
    /// crane's reach: an edge may leave the reach by less than this (m) (default: 0.001).
    pub reach_tolerance_m: f64,
    /// After the first solution, sample only the informed set (the prolate spheroid of
    /// states that could shorten the path) (default: true).
    pub informed: bool,
    /// Random shortcut attempts on the final path (default: 400).
    pub shortcut_attempts: u32,
    /// Spacing of the samples at which the final path's clearance is measured; the
    /// reported value is within half of this of the true minimum (m) (default: 0.05).
    pub clearance_step_m: f64,
    /// Seed of the planner's random draws, mixed with the task's seed (default: 0).
    pub seed: u64,
}

impl Default for RrtConfig {
    fn default() -> Self {
        RrtConfig {
            space: SearchSpace::Tip,
            range_m: 3.0,
            joint_range_s: 4.0,
            chord_tol_m: 0.01,
            goal_bias: 0.05,
            swing_margin_m: None,
            below_m: 0.3,
            safety_m: 0.02,
            boom_safety_m: 0.1,
            check_crane: true,
            lift_m: None,
            reach_tolerance_m: 0.001,
            informed: true,
            shortcut_attempts: 400,
            clearance_step_m: 0.05,
            seed: 0,
        }
    }
}

/// The coordinates RRT* searches in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SearchSpace {
    /// Boom-tip positions.
    Tip,
    /// Joint positions scaled by the joints' speed limits.
    Joint,
}

/// A `[planners.rrt]` table or an [`RrtConfig`] that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// The table does not parse: unknown field or wrong type (the message names it).
    #[error("planners.rrt: {0}")]
    Parse(String),
    /// A field parsed but its value is not acceptable.
    #[error("planners.rrt.{field}: {problem}")]
    Invalid {
        /// The field at fault.
        field: &'static str,
        /// What is wrong with it.
        problem: String,
    },
}

fn invalid(field: &'static str, problem: impl Into<String>) -> ConfigError {
    ConfigError::Invalid {
        field,
        problem: problem.into(),
    }
}

fn positive(field: &'static str, x: f64) -> Result<(), ConfigError> {
    if x > 0.0 && x.is_finite() {
        Ok(())
    } else {
        Err(invalid(
            field,
            format!("must be a positive number, found {x}"),
        ))
    }
}

impl RrtConfig {
    /// Checks every field on its own (see [`Self::swing_margin_for`] for the check
    /// against a scenario).
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("range_m", self.range_m)?;
        positive("joint_range_s", self.joint_range_s)?;
        positive("chord_tol_m", self.chord_tol_m)?;
        if !(self.goal_bias >= 0.0 && self.goal_bias < 1.0) {
            return Err(invalid(
                "goal_bias",
                format!("must be in [0, 1), found {}", self.goal_bias),
            ));
        }
        let margin = self.swing_margin_m.unwrap_or(0.0);
        if !(margin >= 0.0 && margin.is_finite()) {
            return Err(invalid(
                "swing_margin_m",
                format!("must be a non-negative number, found {margin}"),
            ));
        }
        if !(self.safety_m >= 0.0 && self.safety_m.is_finite()) {
            return Err(invalid(
                "safety_m",
                format!("must be a non-negative number, found {}", self.safety_m),
            ));
        }
        if !(self.boom_safety_m >= 0.0 && self.boom_safety_m.is_finite()) {
            return Err(invalid(
                "boom_safety_m",
                format!(
                    "must be a non-negative number, found {}",
                    self.boom_safety_m
                ),
            ));
        }
        if !(self.below_m >= 0.0 && self.below_m.is_finite()) {
            return Err(invalid(
                "below_m",
                format!("must be a non-negative number, found {}", self.below_m),
            ));
        }
        if let Some(lift) = self.lift_m {
            positive("lift_m", lift)?;
            let bound = self.below_m + self.safety_m;
            if !(lift > bound) {
                return Err(invalid(
                    "lift_m",
                    format!(
                        "must exceed below_m + safety_m ({bound}) so that the lifted load with its margins is clear of its start surface, found {lift}"
                    ),
                ));
            }
        }
        positive("reach_tolerance_m", self.reach_tolerance_m)?;
        positive("clearance_step_m", self.clearance_step_m)?;
        Ok(())
    }

    /// Reads `[planners.rrt]` of `scenario` (the defaults where it is absent) and
    /// validates it, also against the scenario.
    pub fn from_scenario(scenario: &Scenario) -> Result<RrtConfig, ConfigError> {
        let cfg = match scenario.planners.get("rrt") {
            None => RrtConfig::default(),
            Some(value) => Self::from_value(value)?,
        };
        cfg.validate()?;
        cfg.swing_margin_for(scenario)?;
        Ok(cfg)
    }

    /// Deserializes a TOML value; on error, names the first key that fails alone.
    fn from_value(value: &toml::Value) -> Result<RrtConfig, ConfigError> {
        value.clone().try_into::<RrtConfig>().map_err(|e| {
            let culprit = value.as_table().and_then(|t| {
                t.iter()
                    .find(|(k, v)| {
                        let mut one = toml::Table::new();
                        one.insert((*k).clone(), (*v).clone());
                        toml::Value::Table(one).try_into::<RrtConfig>().is_err()
                    })
                    .map(|(k, _)| k.clone())
            });
            ConfigError::Parse(match culprit {
                Some(k) => format!("field `{k}`: {}", e.message()),
                None => e.message().to_string(),
            })
        })
    }

    /// Parses and validates the text of a TOML table with these fields.
    pub fn from_toml_str(text: &str) -> Result<RrtConfig, ConfigError> {
        let cfg: RrtConfig =
            toml::from_str(text).map_err(|e| ConfigError::Parse(e.message().to_string()))?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// This config with the scenario-dependent defaults filled in (the swing margin),
    /// as a run used it: what to record beside the results. A derived lift (`lift_m =
    /// None`) stays `None`: it is found per task.
    pub fn resolved(&self, scenario: &Scenario) -> Result<RrtConfig, ConfigError> {
        Ok(RrtConfig {
            swing_margin_m: Some(self.swing_margin_for(scenario)?),
            ..self.clone()
        })
    }

    /// The swing margin for `scenario` (m): the configured one, or rope length times
    /// sin(theta_thr); it must be below the rope length.
    pub fn swing_margin_for(&self, scenario: &Scenario) -> Result<f64, ConfigError> {
        let rope = scenario.rope.length_m;
        let m = self
            .swing_margin_m
            .unwrap_or_else(|| rope * scenario.limits.theta_thr_rad().sin());
        if m < rope {
            Ok(m)
        } else {
            Err(invalid(
                "swing_margin_m",
                format!("must be below the rope length {rope} m, found {m}"),
            ))
        }
    }
}
