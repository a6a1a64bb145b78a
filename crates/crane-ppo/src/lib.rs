//! PPO on burn for the loader crane: a Gaussian policy with a tanh MLP actor and a
//! state-independent log std, a tanh MLP critic, rollouts of several environments stepped
//! on threads, GAE with a value bootstrap on truncation, the clipped objective with value
//! loss and entropy bonus, Adam with global gradient-norm clipping, observation
//! normalisation saved with the weights, and checkpoints.
//!
//! # Use
//! - Train: [`train()`] runs a [`Recipe`] (a typed TOML file: scenes, layout, PPO settings,
//!   reward terms, curriculum) with a seed; `train-ppo --recipe FILE --seed S --out DIR` is
//!   its command line. [`Trainer`] is the PPO loop over any [`PpoEnv`] ([`CraneEnv`] for
//!   the crane, [`PointMass`] as a toy).
//! - Act: [`PpoController::load`] reads a checkpoint and implements
//!   `crane_core::Controller` (the deterministic mean action as a boom-tip increment).
//!
//! # Choices
//! - Actions are the Gaussian sample clipped to `[-1, 1]` and scaled by the scenario's
//!   `max_tip_step_m` (the SB3/CleanRL convention; the log-probability is that of the
//!   unclipped sample), rather than tanh-squashed.
//! - Backend: burn's flex (pure-Rust CPU) with autodiff for the update; the rollout's
//!   forward passes use a copy of the network without autodiff.
//! - The normaliser is updated with each step's observations in environment order, and
//!   rewards are scaled by the running std of the discounted return (both as SB3's
//!   `VecNormalize` and CleanRL); advantages are normalised per minibatch.
//! - Gradient clipping is by the global norm over all parameters (PyTorch's
//!   `clip_grad_norm_`), implemented here since burn's clips each tensor on its own.
//! - The rollout's forward passes and [`Policy::act`] run on [`FastNet`], a plain-Rust
//!   copy of the weights (a few microseconds per observation, where a burn forward pass
//!   of batch 1 costs tens); the update runs on burn with autodiff. A test checks that
//!   both compute the same function. With `gradient = "plain"` the update's gradient is
//!   hand-written backpropagation instead ([`grad`]: the same loss to float rounding,
//!   about twice as fast, minibatch shards on the run's threads); Adam and the
//!   checkpoints stay burn's.
//! - Every draw comes from a generator per purpose and environment seeded from
//!   `PpoConfig::seed`; the environments' threads share nothing and the plain
//!   gradient's shards are fixed, so a run is the same bit for bit whatever `threads` is
//!   (tested for both gradients).
//! - Training on the crane uses a reach-tolerance [`Curriculum`] of the recipe, whose
//!   stages may also scale the obstacles, change reward terms, cap the exploration noise,
//!   draw targets near obstacles and weight the scenes. The experiments behind the
//!   committed recipes are in `docs/experiments.md`; training speed in `docs/benchmarks.md`.

pub mod checkpoint;
pub mod config;
pub mod controller;
pub mod crane;
pub mod curve;
pub mod env;
pub mod error;
pub mod grad;
pub mod layout;
pub mod loss;
pub mod model;
pub mod norm;
pub mod policy;
pub mod recipe;
pub mod resume;
pub mod select;
pub mod stages;
pub mod train;
pub mod trainer;

pub use checkpoint::{
    Checkpoint, CheckpointMeta, FORMAT_VERSION, Found, Progress, Provenance, last_checkpoint,
};
pub use config::{Gradient, PpoConfig};
pub use controller::PpoController;
pub use crane::{CraneEnv, SHIFT_CLEARANCE_M, near_target_seed};
pub use curve::{CurveRow, LearningCurve};
pub use env::{EnvStep, PointMass, PpoEnv};
pub use error::{PpoError, RewardTermError};
pub use layout::{EnvInfo, LayoutInfo, ObsLayout, TIP_ACTION_DIM, TrainedTask, mix_len};
pub use model::{ActorCritic, FastNet};
pub use norm::{RewardScaler, RunningNorm};
pub use policy::Policy;
pub use recipe::{Curriculum, LoadedRecipe, PpoSettings, Recipe, RewardOverrides, Stage};
pub use select::{CandidateRecord, Selection};
pub use stages::{StageEnd, StageRecord, StageTracker};
pub use train::{RunOptions, RunRecord, RunSummary, TrainEvent, train};
pub use trainer::{EpisodeStats, IterationStats, Minibatch, Trainer, UpdateStats};
