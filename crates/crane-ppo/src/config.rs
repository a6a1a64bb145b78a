//! The training configuration: PPO hyperparameters with the common defaults
//! (CleanRL's `ppo_continuous_action.py`, stable-baselines3), validated before any work.

use serde::{Deserialize, Serialize};

use crate::error::PpoError;

// Upper bounds on the sizes of a run, far above any sensible setting, so that a typo (an
// extra digit or two, a number in the wrong field) is refused by name before it
// allocates memory or runs for days.

/// Most environments a run may step (`n_envs`).
pub const MAX_ENVS: usize = 4096;
/// Most environment steps a rollout may hold (`n_steps`; about 100 bytes each).
pub const MAX_ROLLOUT_STEPS: usize = 10_000_000;
/// Most optimisation passes over a rollout (`n_epochs`).
pub const MAX_EPOCHS: usize = 1000;
/// Most hidden layers of each network (`hidden`).
pub const MAX_LAYERS: usize = 16;
/// Widest hidden layer (`hidden`).
pub const MAX_WIDTH: usize = 4096;
/// Most threads a run may use (`threads`).
pub const MAX_THREADS: usize = 1024;

/// PPO hyperparameters, the network shape and the seed. Written into every checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PpoConfig {
    /// Master seed: network init, action noise, episode seeds, minibatch order (default: 0).
    pub seed: u64,
    /// Environments stepped in parallel; each contributes `n_steps / n_envs` steps to a
    /// rollout (default: 8).
    pub n_envs: usize,
    /// Environment steps per rollout, summed over the environments (default: 2048).
    pub n_steps: usize,
    /// Optimisation passes over each rollout (default: 10).
    pub n_epochs: usize,
    /// Samples per minibatch (default: 64).
    pub minibatch_size: usize,
    /// Adam learning rate (default: 3e-4).
    pub learning_rate: f64,
    /// Anneal the learning rate linearly to 0 over the run (default: false).
    pub anneal_lr: bool,
    /// Discount factor (default: 0.99).
    pub gamma: f64,
    /// GAE lambda (default: 0.95).
    pub gae_lambda: f64,
    /// PPO clip range epsilon (default: 0.2).
    pub clip_coef: f64,
    /// Weight of the value loss (default: 0.5).
    pub vf_coef: f64,
    /// Weight of the entropy bonus (default: 0.0).
    pub ent_coef: f64,
    /// Global gradient-norm limit (default: 0.5).
    pub max_grad_norm: f64,
    /// Normalise advantages per minibatch (default: true).
    pub norm_adv: bool,
    /// Scale rewards by the running std of the discounted return, as CleanRL's
    /// `NormalizeReward` wrapper and SB3's `VecNormalize` do (default: true).
    pub norm_reward: bool,
    /// Normalised observations and scaled rewards are clipped to +-this (default: 10).
    pub clip_obs: f64,
    /// Floor the observation normaliser's standard deviations at the environment's
    /// least scales (the crane's: `ObsLayout::input_floor`), so that a state outside
    /// the training distribution stays in range instead of at the clip (default: false,
    /// as the committed models were trained).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub input_floor: bool,
    /// Stop an update's epochs early when the approximate KL exceeds this (default: none).
    pub target_kl: Option<f64>,
    /// Initial log standard deviation of the Gaussian policy (default: 0.0).
    pub init_log_std: f64,
    /// Hidden layer widths of the actor and of the critic (default: [64, 64]).
    pub hidden: Vec<usize>,
    /// Threads that step the environments (default: 2).
    pub threads: usize,
    /// Keep an exponential moving average of the weights, `avg = d * avg + (1 - d) *
    /// weights` after every update, and act with it: the policy of the checkpoints and of
    /// the model (default: none, the weights as trained). Polyak averaging of the
    /// iterates smooths the step-to-step noise of the updates that an annealed learning
    /// rate removes only at the very end of a run (docs/experiments.md).
    pub policy_average: Option<f64>,
    /// How the update computes the loss's gradient (default: `burn`). Runs written
    /// before the choice existed used burn's.
    #[serde(default, skip_serializing_if = "Gradient::is_burn")]
    pub gradient: Gradient,
}

/// How an update computes the gradient of the PPO loss; the optimiser (burn's Adam) and
/// the weights are burn's either way.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Gradient {
    /// burn's autodiff over the loss's tensor graph: the reference.
    #[default]
    Burn,
    /// Hand-written backpropagation ([`crate::grad`]): the same loss and gradient to
    /// float rounding, without a tensor graph per minibatch, its minibatch shards on the
    /// run's threads. The same seed gives the same bytes whatever the thread count.
    Plain,
}

impl Gradient {
    /// Whether this is [`Gradient::Burn`].
    pub fn is_burn(&self) -> bool {
        *self == Gradient::Burn
    }
}

impl Default for PpoConfig {
    fn default() -> Self {
        PpoConfig {
            seed: 0,
            n_envs: 8,
            n_steps: 2048,
            n_epochs: 10,
            minibatch_size: 64,
            learning_rate: 3e-4,
            anneal_lr: false,
            gamma: 0.99,
            gae_lambda: 0.95,
            clip_coef: 0.2,
            vf_coef: 0.5,
            ent_coef: 0.0,
            max_grad_norm: 0.5,
            norm_adv: true,
            norm_reward: true,
            clip_obs: 10.0,
            input_floor: false,
            target_kl: None,
            init_log_std: 0.0,
            hidden: vec![64, 64],
            threads: 2,
            policy_average: None,
            gradient: Gradient::Burn,
        }
    }
}

impl PpoConfig {
    /// Steps each environment contributes to a rollout.
    pub fn steps_per_env(&self) -> usize {
        self.n_steps / self.n_envs.max(1)
    }

    /// Checks every setting; the error names the field.
    pub fn validate(&self) -> Result<(), PpoError> {
        let bad = |field: &str, why: &str| {
            Err(PpoError::Config {
                field: field.to_string(),
                problem: why.to_string(),
            })
        };
        if self.n_envs == 0 {
            return bad("n_envs", "must be at least 1");
        }
        if self.n_envs > MAX_ENVS {
            return bad("n_envs", &format!("must be at most {MAX_ENVS}"));
        }
        if self.n_steps == 0 || !self.n_steps.is_multiple_of(self.n_envs) {
            return bad("n_steps", "must be a positive multiple of n_envs");
        }
        if self.n_steps > MAX_ROLLOUT_STEPS {
            return bad("n_steps", &format!("must be at most {MAX_ROLLOUT_STEPS}"));
        }
        if self.n_epochs == 0 {
            return bad("n_epochs", "must be at least 1");
        }
        if self.n_epochs > MAX_EPOCHS {
            return bad("n_epochs", &format!("must be at most {MAX_EPOCHS}"));
        }
        if self.minibatch_size == 0 || self.minibatch_size > self.n_steps {
            return bad("minibatch_size", "must be in 1..=n_steps");
        }
        if !(self.learning_rate > 0.0) || !self.learning_rate.is_finite() {
            return bad("learning_rate", "must be positive and finite");
        }
        if !(self.gamma > 0.0 && self.gamma <= 1.0) {
            return bad("gamma", "must be in (0, 1]");
        }
        if !(self.gae_lambda >= 0.0 && self.gae_lambda <= 1.0) {
            return bad("gae_lambda", "must be in [0, 1]");
        }
        if !(self.clip_coef > 0.0 && self.clip_coef < 1.0) {
            return bad("clip_coef", "must be in (0, 1)");
        }
        if !(self.vf_coef >= 0.0) || !self.vf_coef.is_finite() {
            return bad("vf_coef", "must be >= 0 and finite");
        }
        if !(self.ent_coef >= 0.0) || !self.ent_coef.is_finite() {
            return bad("ent_coef", "must be >= 0 and finite");
        }
        if !(self.max_grad_norm > 0.0) {
            return bad("max_grad_norm", "must be positive");
        }
        if !(self.clip_obs > 0.0) {
            return bad("clip_obs", "must be positive");
        }
        if let Some(kl) = self.target_kl
            && !(kl > 0.0)
        {
            return bad("target_kl", "must be positive when set");
        }
        if !self.init_log_std.is_finite() {
            return bad("init_log_std", "must be finite");
        }
        if self.hidden.is_empty() || self.hidden.contains(&0) {
            return bad("hidden", "needs at least one layer, each of width >= 1");
        }
        if self.hidden.len() > MAX_LAYERS || self.hidden.iter().any(|&w| w > MAX_WIDTH) {
            return bad(
                "hidden",
                &format!("at most {MAX_LAYERS} layers, each at most {MAX_WIDTH} wide"),
            );
        }
        if self.threads == 0 {
            return bad("threads", "must be at least 1");
        }
        if self.threads > MAX_THREADS {
            return bad("threads", &format!("must be at most {MAX_THREADS}"));
        }
        if let Some(d) = self.policy_average
            && !(d > 0.0 && d < 1.0)
        {
            return bad("policy_average", "must be in (0, 1) when set");
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_common_ppo_defaults_and_valid() {
        let c = PpoConfig::default();
        assert_eq!((c.n_steps, c.n_epochs, c.minibatch_size), (2048, 10, 64));
        assert_eq!(
            (c.learning_rate, c.gamma, c.gae_lambda, c.clip_coef),
            (3e-4, 0.99, 0.95, 0.2)
        );
        c.validate().unwrap();
    }

    #[test]
    fn bad_settings_name_the_field() {
        let c = PpoConfig {
            n_steps: 2047,
            ..PpoConfig::default()
        };
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("n_steps"), "{e}");
        let c = PpoConfig {
            clip_coef: 0.0,
            ..PpoConfig::default()
        };
        assert!(c.validate().unwrap_err().to_string().contains("clip_coef"));
        for d in [0.0, 1.0, f64::NAN] {
            let c = PpoConfig {
                policy_average: Some(d),
                ..PpoConfig::default()
            };
            let e = c.validate().unwrap_err().to_string();
            assert!(e.contains("policy_average"), "{e}");
        }
    }
}
