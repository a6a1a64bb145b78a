//! What a policy reads and was trained on: the observation layouts, the action's
//! components, and the description of the training environment that checkpoints record.

use std::str::FromStr;
use std::sync::Arc;

use crane_core::{Observation, PAPER_OBS_LEN, Scenario};
use serde::{Deserialize, Serialize};

use crate::error::PpoError;

/// Which observation vector the policy reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObsLayout {
    /// The paper's Table 1 (10 values): payload position, target position, distance,
    /// lidar warning bit, rope angle (rad), step count.
    Paper,
    /// The paper's 10 values, then the swing components and rates (x rad, y rad,
    /// x rad/s, y rad/s), the payload velocity (m/s, 3) and the lidar ranges (m, one per
    /// ray of the scenario's lidar).
    Extended,
}

/// Values of the extended layout before the lidar ranges.
const EXTENDED_FIXED: usize = PAPER_OBS_LEN + 4 + 3;

impl ObsLayout {
    /// The name used on the command line and in checkpoints.
    pub fn name(self) -> &'static str {
        match self {
            ObsLayout::Paper => "paper",
            ObsLayout::Extended => "extended",
        }
    }

    /// Length of the vector for `scenario` (the extended layout depends on its lidar).
    pub fn len(self, scenario: &Scenario) -> usize {
        match self {
            ObsLayout::Paper => PAPER_OBS_LEN,
            ObsLayout::Extended => EXTENDED_FIXED + scenario.lidar.directions().len(),
        }
    }

    /// Name and length for `scenario`, as checkpoints record them.
    pub fn info(self, scenario: &Scenario) -> LayoutInfo {
        LayoutInfo {
            name: self.name().to_string(),
            len: self.len(scenario),
        }
    }

    /// The least scale of each component of a vector `len` long (its units), the floor
    /// of the normaliser's standard deviations (`[ppo] input_floor`): 1 m for positions
    /// and the distance (the scale of a target region: an 8 m step is then 8, not the
    /// clip, where training saw a constant height), 0.5 for the warning bit, 0.05 rad
    /// (about 3 degrees) for angles, 0.1 rad/s and 0.1 m/s for rates and velocities, 40
    /// for the step count (4 s at the shipped control rate), 0.5 m for lidar ranges.
    pub fn input_floor(self, len: usize) -> Vec<f64> {
        // Table 1: payload position, target position, distance, warning, rope angle, step.
        let paper = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.5, 0.05, 40.0];
        let mut out: Vec<f64> = paper.to_vec();
        if self == ObsLayout::Extended {
            out.extend([0.05, 0.05, 0.1, 0.1, 0.1, 0.1, 0.1]);
        }
        out.resize(len, 0.5);
        out.truncate(len);
        out
    }

    /// Writes the vector of `obs` into `out` (its length must be [`Self::len`]).
    pub fn write(self, obs: &Observation, out: &mut [f32]) {
        out[..PAPER_OBS_LEN].copy_from_slice(&obs.paper_vector());
        if self == ObsLayout::Extended {
            let s = &obs.swing;
            let v = obs.payload_vel.as_vec3();
            let fixed = [
                s.x_rad as f32,
                s.y_rad as f32,
                s.x_rate as f32,
                s.y_rate as f32,
                v.x,
                v.y,
                v.z,
            ];
            out[PAPER_OBS_LEN..EXTENDED_FIXED].copy_from_slice(&fixed);
            let rest = &mut out[EXTENDED_FIXED..];
            for (o, r) in rest.iter_mut().zip(obs.lidar_m.iter()) {
                *o = *r;
            }
        }
    }

    /// The vector of `obs`.
    pub fn vector(self, obs: &Observation, scenario: &Scenario) -> Vec<f32> {
        let mut out = vec![0.0; self.len(scenario)];
        self.write(obs, &mut out);
        out
    }
}

impl FromStr for ObsLayout {
    type Err = PpoError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "paper" => Ok(ObsLayout::Paper),
            "extended" => Ok(ObsLayout::Extended),
            other => Err(PpoError::Config {
                field: "layout".into(),
                problem: format!("`{other}` is not a layout (paper, extended)"),
            }),
        }
    }
}

/// Which observation vector a policy reads: a name and a length.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LayoutInfo {
    /// Name of the layout (`paper`, `extended`, or a test task's name).
    pub name: String,
    /// Number of components.
    pub len: usize,
}

/// Components of the crane's action: the boom tip's increment in x, y and z.
pub const TIP_ACTION_DIM: usize = 3;

/// The observation length of `layout` over a scenario mix, or why the mix is unusable.
pub fn mix_len(scenarios: &[Arc<Scenario>], layout: ObsLayout) -> Result<usize, PpoError> {
    let Some(first) = scenarios.first() else {
        return Err(PpoError::Config {
            field: "scenario".into(),
            problem: "at least one scenario is needed".into(),
        });
    };
    let len = layout.len(first);
    for s in &scenarios[1..] {
        if layout.len(s) != len {
            return Err(PpoError::Config {
                field: "scenario".into(),
                problem: format!(
                    "`{}` gives {} observation values of layout `{}`, `{}` gives {len}: \
                     a mix needs the same lidar",
                    s.name,
                    layout.len(s),
                    layout.name(),
                    first.name
                ),
            });
        }
    }
    Ok(len)
}

/// What a checkpoint records about the crane environment a policy was trained on: the
/// first training scene's reward, limits and task, and the names of every scene of the
/// mix. The full training setup is the checkpoint's recipe.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvInfo {
    /// The first training scene.
    pub scenario: String,
    /// Every training scene, when there are several.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub scenarios: Vec<String>,
    /// The observation layout.
    pub layout: ObsLayout,
    /// The task the policy was trained for (none: written before the task was recorded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub task: Option<TrainedTask>,
    /// The reward terms trained with (the first scene's, recipe terms applied).
    pub p1: f64,
    /// See [`RewardSpec::p2`].
    pub p2: f64,
    /// See [`RewardSpec::p3`].
    pub p3: f64,
    /// See [`RewardSpec::p4`].
    pub p4: f64,
    /// See [`RewardSpec::p5`].
    pub p5: f64,
    /// See [`RewardSpec::p4_on_swing_limit`].
    #[serde(default)]
    pub p4_on_swing_limit: bool,
    /// See [`RewardSpec::p4_on_side_pull`].
    #[serde(default)]
    pub p4_on_side_pull: bool,
    /// `limits.max_steps` of the first scene.
    pub max_steps: u32,
    /// `limits.theta_thr_deg` of the first scene.
    pub theta_thr_deg: f64,
    /// `limits.reach_tol_m` of the first scene.
    pub reach_tol_m: f64,
    /// `limits.control_period_s` of the first scene.
    pub control_period_s: f64,
    /// `limits.max_tip_step_m` of the first scene.
    pub max_tip_step_m: f64,
    /// What the hook lidar saw in training (`[lidar] sees` of the first scene; files
    /// that do not record it were trained with `obstacles`).
    #[serde(default)]
    pub lidar_sees: crane_core::LidarSees,
    /// Format 1-2 files only: the scene files' paths on the training machine.
    #[serde(default, skip_serializing)]
    pub source: Option<String>,
    /// Format 1-2 files only: the scene files' paths on the training machine.
    #[serde(default, skip_serializing)]
    pub sources: Vec<String>,
    /// Format 1-2 files only: the curriculum in the form of those versions (read and not
    /// interpreted; format 3 files hold the recipe instead).
    #[serde(default, skip_serializing)]
    pub curriculum: Option<toml::Value>,
}

/// The task kind a policy was trained for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrainedTask {
    /// Loading scenes only.
    Loading,
    /// Unloading scenes only.
    Unloading,
    /// A mix of loading and unloading scenes.
    Mixed,
}

impl TrainedTask {
    /// Whether a policy of this task may run a scenario of task kind `kind`.
    pub fn serves(self, kind: crane_core::TaskKind) -> bool {
        match self {
            TrainedTask::Mixed => true,
            TrainedTask::Loading => kind == crane_core::TaskKind::Loading,
            TrainedTask::Unloading => kind == crane_core::TaskKind::Unloading,
        }
    }

    /// The name as checkpoints write it.
    pub fn name(self) -> &'static str {
        match self {
            TrainedTask::Loading => "loading",
            TrainedTask::Unloading => "unloading",
            TrainedTask::Mixed => "mixed",
        }
    }
}

impl EnvInfo {
    /// The description of a training mix read through `layout` (at least one scene).
    pub fn of_mix(scenarios: &[Arc<Scenario>], layout: ObsLayout) -> EnvInfo {
        let first = &scenarios[0];
        let kind = |k: crane_core::TaskKind| match k {
            crane_core::TaskKind::Loading => TrainedTask::Loading,
            crane_core::TaskKind::Unloading => TrainedTask::Unloading,
        };
        let task = if scenarios.iter().all(|s| s.task == first.task) {
            kind(first.task)
        } else {
            TrainedTask::Mixed
        };
        let r = &first.reward;
        let l = &first.limits;
        EnvInfo {
            scenario: first.name.clone(),
            scenarios: if scenarios.len() > 1 {
                scenarios.iter().map(|s| s.name.clone()).collect()
            } else {
                Vec::new()
            },
            layout,
            task: Some(task),
            p1: r.p1,
            p2: r.p2,
            p3: r.p3,
            p4: r.p4,
            p5: r.p5,
            p4_on_swing_limit: r.p4_on_swing_limit,
            p4_on_side_pull: r.p4_on_side_pull,
            max_steps: l.max_steps,
            theta_thr_deg: l.theta_thr_deg,
            reach_tol_m: l.reach_tol_m,
            control_period_s: l.control_period_s,
            max_tip_step_m: l.max_tip_step_m,
            lidar_sees: first.lidar.sees,
            source: None,
            sources: Vec::new(),
            curriculum: None,
        }
    }

    /// The training scenes' names (one or several).
    pub fn scene_names(&self) -> Vec<String> {
        if self.scenarios.is_empty() {
            vec![self.scenario.clone()]
        } else {
            self.scenarios.clone()
        }
    }
}
