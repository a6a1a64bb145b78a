//! The small environment interface the trainer is generic over, and a toy task (a point
//! mass that must reach a target) that the tests and examples train on.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// What one step of a [`PpoEnv`] reports.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EnvStep {
    /// Reward of the step.
    pub reward: f32,
    /// The episode ended by itself (goal, failure): no value bootstrap.
    pub terminated: bool,
    /// The episode hit its time limit: the value is bootstrapped.
    pub truncated: bool,
    /// The episode ended in success (only meaningful when it ended).
    pub success: bool,
}

impl EnvStep {
    /// Whether the episode is over.
    pub fn ended(&self) -> bool {
        self.terminated || self.truncated
    }
}

/// An episodic task with a fixed-length observation vector and continuous actions in
/// `[-1, 1]^act_dim`. Every draw an environment makes comes from the seed given to `reset`.
pub trait PpoEnv: Send {
    /// Length of the observation vector.
    fn obs_dim(&self) -> usize;
    /// Number of action components.
    fn act_dim(&self) -> usize;
    /// Starts an episode drawn with `seed` and writes its first observation into `obs`.
    fn reset(&mut self, seed: u64, obs: &mut [f32]);
    /// Applies `action` (each component in `[-1, 1]`) and writes the observation after it
    /// into `obs` (the final observation when the episode ends).
    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> EnvStep;
    /// The least scale of each observation component, in its own units, for the
    /// normaliser's floor (`[ppo] input_floor`); empty where the environment gives none.
    fn input_floor(&self) -> Vec<f64> {
        Vec::new()
    }
}

/// A point in the plane that must be driven within `tolerance` of a target.
///
/// The start and target are uniform in `[-1, 1]^2`; an action moves the point by
/// `speed * action` (per axis); the observation is the position and the offset to the
/// target; the reward is `10 * (progress towards the target)` per step and `+1` on
/// reaching it, which terminates; `max_steps` truncates.
#[derive(Debug, Clone)]
pub struct PointMass {
    pos: [f32; 2],
    target: [f32; 2],
    steps: u32,
    /// Step limit of an episode (default: 50).
    pub max_steps: u32,
    /// Largest move per step and axis (default: 0.1).
    pub speed: f32,
    /// Reach radius (default: 0.1).
    pub tolerance: f32,
}

impl Default for PointMass {
    fn default() -> Self {
        PointMass {
            pos: [0.0; 2],
            target: [0.0; 2],
            steps: 0,
            max_steps: 50,
            speed: 0.1,
            tolerance: 0.1,
        }
    }
}

impl PointMass {
    fn dist(&self) -> f32 {
        let dx = self.target[0] - self.pos[0];
        let dy = self.target[1] - self.pos[1];
        (dx * dx + dy * dy).sqrt()
    }

    fn observe(&self, obs: &mut [f32]) {
        obs[0] = self.pos[0];
        obs[1] = self.pos[1];
        obs[2] = self.target[0] - self.pos[0];
        obs[3] = self.target[1] - self.pos[1];
    }
}

impl PpoEnv for PointMass {
    fn obs_dim(&self) -> usize {
        4
    }

    fn act_dim(&self) -> usize {
        2
    }

    fn reset(&mut self, seed: u64, obs: &mut [f32]) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        loop {
            self.pos = [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)];
            self.target = [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)];
            if self.dist() > 2.0 * self.tolerance {
                break;
            }
        }
        self.steps = 0;
        self.observe(obs);
    }

    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> EnvStep {
        let before = self.dist();
        for (p, a) in self.pos.iter_mut().zip(action) {
            *p = (*p + self.speed * a.clamp(-1.0, 1.0)).clamp(-1.5, 1.5);
        }
        self.steps += 1;
        let after = self.dist();
        let reached = after < self.tolerance;
        self.observe(obs);
        EnvStep {
            reward: 10.0 * (before - after) + if reached { 1.0 } else { 0.0 },
            terminated: reached,
            truncated: !reached && self.steps >= self.max_steps,
            success: reached,
        }
    }
}
