//! The episode vocabulary: a task, the action a planner sends, the observation it gets
//! back and how an episode ends.

use std::sync::Arc;

use glamx::DVec3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::crane::JointPos;
use crate::scenario::Scenario;

/// One episode's problem: a scenario and a target for the payload centre.
#[derive(Debug, Clone)]
pub struct Task {
    /// The validated scenario.
    pub scenario: Arc<Scenario>,
    /// Where the payload centre must go (m).
    pub target: DVec3,
    /// The seed the target was drawn with.
    pub seed: u64,
}

impl Task {
    /// Draws a target uniformly in the scenario's target region with `seed`.
    pub fn sample(scenario: Arc<Scenario>, seed: u64) -> Task {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let r = &scenario.target;
        let u: f64 = rng.random_range(-1.0..=1.0);
        let v: f64 = rng.random_range(-1.0..=1.0);
        let target = r.center + DVec3::new(u * r.half_extents[0], v * r.half_extents[1], 0.0);
        Task {
            scenario,
            target,
            seed,
        }
    }

    /// The seeds of a scenario's evaluation episodes: `episode` -> seed, a pure function
    /// of the scenario's base seed so every planner sees the same targets.
    pub fn episode_seed(base_seed: u64, episode: u32) -> u64 {
        // SplitMix64 step: well-spread seeds from consecutive episode numbers.
        let mut z =
            base_seed.wrapping_add(0x9E37_79B9_7F4A_7C15u64.wrapping_mul(u64::from(episode) + 1));
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
}

/// What a planner asks of the crane for the next control period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    /// Move the boom-tip target by this increment from the current tip (m); each
    /// component is clipped to the scenario's `limits.max_tip_step_m` (the paper's action).
    TipDelta(DVec3),
    /// Set the boom-tip target to this point (m), clipped to the reach.
    TipTarget(DVec3),
}

/// Swing of the rope from the vertical, from the boom tip to the hook.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SwingState {
    /// Angle between the rope and the downward vertical (rad, >= 0).
    pub angle_rad: f64,
    /// Swing component in the x-z plane: atan2(dx, -dz) of hook minus tip (rad).
    pub x_rad: f64,
    /// Swing component in the y-z plane (rad).
    pub y_rad: f64,
    /// Rate of `x_rad` (rad/s).
    pub x_rate: f64,
    /// Rate of `y_rad` (rad/s).
    pub y_rate: f64,
}

impl SwingState {
    /// Swing of the rope from `tip` to `hook` with their velocities.
    pub fn from_rope(tip: DVec3, tip_vel: DVec3, hook: DVec3, hook_vel: DVec3) -> SwingState {
        let d = hook - tip;
        let v = hook_vel - tip_vel;
        let len = d.length().max(1e-9);
        let down = (-d.z / len).clamp(-1.0, 1.0);
        let h = -d.z;
        let rate = |a: f64, da: f64| (h * da - a * (-v.z)) / (a * a + h * h).max(1e-12);
        SwingState {
            angle_rad: down.acos(),
            x_rad: d.x.atan2(h),
            y_rad: d.y.atan2(h),
            x_rate: rate(d.x, v.x),
            y_rate: rate(d.y, v.y),
        }
    }
}

/// Length of the paper's observation vector (Table 1).
pub const PAPER_OBS_LEN: usize = 10;

/// What the environment reports after a reset or a step: the paper's states and the
/// full state that classical planners use.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Observation {
    /// Simulated time since reset (s).
    pub time_s: f64,
    /// Control steps since reset.
    pub step: u32,
    /// Payload centre (m).
    pub payload_pos: DVec3,
    /// Payload centre velocity (m/s).
    pub payload_vel: DVec3,
    /// Hook position (m).
    pub hook_pos: DVec3,
    /// Hook velocity (m/s).
    pub hook_vel: DVec3,
    /// Boom tip position (m).
    pub tip_pos: DVec3,
    /// Boom tip velocity (m/s).
    pub tip_vel: DVec3,
    /// The boom-tip target the actuators are tracking (m).
    pub tip_cmd: DVec3,
    /// The task's target for the payload centre (m).
    pub target: DVec3,
    /// Distance from the payload centre to the target (m).
    pub distance_m: f64,
    /// The lidar's collision warning: an obstacle within its range.
    pub warning: bool,
    /// Rope swing.
    pub swing: SwingState,
    /// Joint positions.
    pub joints: JointPos,
    /// Joint speeds `[slew rad/s, luff rad/s, boom m/s]`.
    pub joint_vel: [f64; 3],
    /// Lidar ranges (m), one per ray, the range limit where nothing was hit.
    pub lidar_m: Vec<f32>,
}

impl Observation {
    /// The paper's state vector (Table 1): payload position (3), target position (3),
    /// distance, collision warning (0/1), rope angle (rad), step count.
    pub fn paper_vector(&self) -> [f32; PAPER_OBS_LEN] {
        let p = self.payload_pos.as_vec3();
        let t = self.target.as_vec3();
        [
            p.x,
            p.y,
            p.z,
            t.x,
            t.y,
            t.z,
            self.distance_m as f32,
            if self.warning { 1.0 } else { 0.0 },
            self.swing.angle_rad as f32,
            self.step as f32,
        ]
    }
}

/// How an episode ended.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum Outcome {
    /// The payload centre came within the reach tolerance of the target.
    Reached,
    /// Rope, hook or payload touched something, or the crane's structure (column, boom,
    /// extension) touched an obstacle or the environment.
    Collision {
        /// Name of what was hit (`fence`, `truck`, `ground`, ...).
        with: String,
        /// The part that hit it (`rope`, `hook`, `payload`, or a crane link: `column`,
        /// `boom`, `extension`).
        by: String,
    },
    /// The swing angle exceeded the scenario's theta_thr.
    SwingLimit,
    /// The step budget N_step ran out.
    Timeout,
    /// The target is outside the crane's reach.
    Unreachable,
    /// The path planner found no path.
    PlanFailed,
    /// The simulation produced NaN or a runaway speed.
    SimDiverged,
}

impl Outcome {
    /// The label used in CSV files.
    pub fn label(&self) -> &'static str {
        match self {
            Outcome::Reached => "reached",
            Outcome::Collision { .. } => "collision",
            Outcome::SwingLimit => "swing_limit",
            Outcome::Timeout => "timeout",
            Outcome::Unreachable => "unreachable",
            Outcome::PlanFailed => "plan_failed",
            Outcome::SimDiverged => "sim_diverged",
        }
    }

    /// Whether the episode succeeded.
    pub fn is_success(&self) -> bool {
        matches!(self, Outcome::Reached)
    }
}

impl std::fmt::Display for Outcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Outcome::Collision { with, by } => write!(f, "collision of the {by} with {with}"),
            other => f.write_str(other.label()),
        }
    }
}
