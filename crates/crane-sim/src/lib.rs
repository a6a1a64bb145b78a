//! rapier3d simulation of a truck-mounted loader crane carrying a timber column on a
//! hoist rope of rigid links, with a lidar on the hook, and a gym-style [`Env`].
//!
//! # Model
//! - The crane (column, boom, telescopic extension) is read from the scenario's URDF
//!   (crane-core) and built as kinematic bodies. Each joint is a position-controlled
//!   hydraulic actuator ([`crane_core::Actuator`]) that tracks its target within the
//!   URDF's speed and acceleration limits; an [`crane_core::Action`] moves the boom-tip
//!   target and inverse kinematics turns it into joint targets.
//! - The rope is a chain of rigid capsule links joined by spherical impulse joints,
//!   hanging from the tip; then a hook (ball) and the payload (cylinder) on a sling,
//!   a spherical joint above the payload's centre so that it hangs level.
//! - Obstacles, environment meshes, the truck and the ground are the parry shapes of
//!   [`crane_core::StaticScene`], inserted as fixed colliders.
//! - Any contact of rope, hook or payload with anything (the start surface excepted until
//!   lift-off), or of the crane's column, boom or extension (the URDF's collision
//!   geometry on kinematic bodies) with an obstacle or the environment, ends the episode
//!   as `Collision { with, by }`: what was hit and the part that hit it.
//!
//! - Disturbances, off unless a scenario's `[wind]`, `[noise]` or `[actuators]` turns
//!   them on ([`disturb`]): wind as quadratic drag on the payload and the hook, noise on
//!   the observation planners get ([`Step::obs`], while outcomes and metrics use the
//!   true [`Step::state`]), and actuators that act late or at other speeds.
//!
//! # Solver settings, as measured
//! Joint type: impulse joints. A multibody rope hanging from a kinematic body does not
//! swing when that body moves, and a long multibody chain dragged over a box blows up;
//! impulse joints to the kinematic tip swing as a pendulum should (test `free_swing_*`).
//!
//! Solver settings: `cargo bench -p crane-sim --bench env_step -- --sweep` measures the
//! peak rope stretch while the lifted payload is slewed at 1 m/s^2 to 1 m/s and stopped
//! (the acceptance profile), and env steps per second, on unloading_free. One run
//! (2-core machine, loaded by other builds, so compare speeds within a row group):
//!
//! | physics steps / control step | solver iterations | PGS sweeps | 2 links | 3 links | 4 links | 8 links |
//! |---|---|---|---|---|---|---|
//! | 6 (1/60 s) | 4 | 4 | 0.25 % | **0.53 %** | 0.98 % | 3.9 % |
//! | 6 | 4 | 1 | 1.0 % | 2.2 % | 3.9 % | 16 % |
//! | 6 | 8 | 1 | 0.25 % | 0.53 % | 0.98 % | 3.9 % |
//! | 6 | 2 | 4 | 0.98 % | 2.1 % | 3.9 % | diverges |
//! | 3 (1/30 s) | 8 | 4 | 0.25 % | 0.53 % | 0.98 % | 3.9 % |
//! | 12 (1/120 s) | 4 | 4 | 0.06 % | 0.13 % | 0.24 % | 0.98 % |
//!
//! The stretch is set by the product of physics steps and solver iterations (each
//! iteration is a substep of rapier's soft-TGS solver) and by the PGS sweeps, against
//! the 200:1 mass ratio of payload to rope link. The default, 3 links at 6 x 4 x 4,
//! keeps the stretch at half the 1 % limit; in the same run it stepped about 10,500
//! env steps/s against 12,300 for 3 x 8 x 4 (same stretch, 1/30 s contact detection) and
//! 6,200 for 12 x 4 x 4. More links need proportionally more substeps: 8 links stay
//! under 1 % only at 12 x 4 x 4 (2,450 steps/s).

pub mod disturb;
mod env;
pub mod probe;
mod runner;
mod world;

pub use env::{Env, SUPPORT_TOP_TOL_M, SimError, Step, StepInfo, Touch};
pub use runner::{
    EpisodeMetrics, EpisodeSummary, Placement, RunOptions, SetDown, TraceRow, TraceSample,
    run_episode, run_task,
};
pub use world::{Contact, CraneWorld, LoadPart};

/// Physics settings of the simulation (not part of the task: they do not change what
/// is simulated, only how accurately and how fast).
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    /// rapier solver iterations per physics step; each is a substep of its soft-TGS
    /// solver (default: 4).
    pub solver_iterations: usize,
    /// Projected Gauss-Seidel sweeps inside each solver iteration (default: 4).
    pub pgs_iterations: usize,
    /// Extra solver iterations for the rope, hook and payload bodies (default: 0).
    pub rope_extra_iterations: usize,
    /// Warm-start the joint impulses from the previous step (default: true).
    pub warmstart_joints: bool,
    /// Softness of the rope joints as (natural frequency Hz, damping ratio); `None`
    /// keeps rapier's joint default (default: None).
    pub joint_softness: Option<(f32, f32)>,
    /// Rope link count overriding the scenario's (default: None, the scenario's).
    pub rope_links: Option<u32>,
    /// A body faster than this ends the episode as diverged (m/s) (default: 40).
    pub max_speed_m_s: f64,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            solver_iterations: 4,
            pgs_iterations: 4,
            rope_extra_iterations: 0,
            warmstart_joints: true,
            joint_softness: None,
            rope_links: None,
            max_speed_m_s: 40.0,
        }
    }
}

impl SimConfig {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), SimError> {
        if self.solver_iterations == 0 {
            return Err(SimError::Config(
                "solver_iterations must be at least 1".into(),
            ));
        }
        if self.pgs_iterations == 0 {
            return Err(SimError::Config("pgs_iterations must be at least 1".into()));
        }
        if self.rope_links == Some(0) {
            return Err(SimError::Config("rope_links must be at least 1".into()));
        }
        if !(self.max_speed_m_s > 0.0) {
            return Err(SimError::Config("max_speed_m_s must be positive".into()));
        }
        Ok(())
    }
}
