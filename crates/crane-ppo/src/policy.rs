//! A trained policy for acting: the network (and a plain-Rust copy that runs the forward
//! passes), the observation normaliser
//! and the layout it reads, loaded from or saved to a checkpoint.

use std::path::Path;

use burn::tensor::Device;

use crate::checkpoint::{Checkpoint, CheckpointMeta, FORMAT_VERSION, Progress, Provenance};
use crate::config::PpoConfig;
use crate::error::PpoError;
use crate::layout::LayoutInfo;
use crate::model::{ActorCritic, FastNet};
use crate::norm::RunningNorm;

/// A policy ready to act (deterministically, with the Gaussian's mean).
#[derive(Debug, Clone)]
pub struct Policy {
    net: ActorCritic,
    fast: FastNet,
    obs_norm: RunningNorm,
    layout: LayoutInfo,
    config: PpoConfig,
    provenance: Provenance,
    scratch: Vec<f32>,
}

impl Policy {
    /// A policy from its parts (the network is moved to the plain flex device).
    pub fn new(
        net: ActorCritic,
        obs_norm: RunningNorm,
        layout: LayoutInfo,
        config: PpoConfig,
        provenance: Provenance,
    ) -> Policy {
        let fast = FastNet::new(&net);
        Policy {
            fast,
            net,
            obs_norm,
            layout,
            config,
            provenance,
            scratch: Vec::new(),
        }
    }

    /// Loads the policy of a checkpoint file, refusing another format version and, when
    /// `layout` is given, a policy that reads another observation layout.
    pub fn load(path: &Path, layout: Option<&LayoutInfo>) -> Result<Policy, PpoError> {
        let ckpt = Checkpoint::load(path)?;
        if let Some(l) = layout {
            ckpt.expect_layout(l, path)?;
        }
        Policy::from_checkpoint(ckpt)
    }

    /// The policy of an in-memory checkpoint: its averaged weights where it has them
    /// (a run with [`PpoConfig::policy_average`]), else its weights.
    pub fn from_checkpoint(ckpt: Checkpoint) -> Result<Policy, PpoError> {
        let m = ckpt.meta;
        let device = Device::flex();
        let weights = ckpt.averaged.unwrap_or(ckpt.weights);
        let net = ActorCritic::from_bytes(m.layout.len, m.act_dim, &m.config, weights, &device)?;
        let provenance = m.provenance();
        Ok(Policy::new(net, m.obs_norm, m.layout, m.config, provenance))
    }

    /// A checkpoint holding only this policy (no optimiser state; the network it acts with
    /// as the weights), e.g. for a final model.
    pub fn to_checkpoint(&self, progress: Progress) -> Result<Checkpoint, PpoError> {
        Ok(Checkpoint {
            meta: CheckpointMeta {
                format_version: FORMAT_VERSION,
                layout: self.layout.clone(),
                act_dim: self.act_dim(),
                config: self.config.clone(),
                obs_norm: self.obs_norm.clone(),
                reward_scaler: None,
                progress,
                env: self.provenance.env.clone(),
                recipe: self.provenance.recipe.clone(),
            },
            weights: self.net.clone().to_bytes()?,
            optimizer: None,
            averaged: None,
            run_state: None,
        })
    }

    /// The observation layout the policy reads.
    pub fn layout(&self) -> &LayoutInfo {
        &self.layout
    }

    /// The configuration it was trained with.
    pub fn config(&self) -> &PpoConfig {
        &self.config
    }

    /// How the policy was trained (environment and recipe), from its checkpoint.
    pub fn provenance(&self) -> &Provenance {
        &self.provenance
    }

    /// The observation normaliser.
    pub fn obs_norm(&self) -> &RunningNorm {
        &self.obs_norm
    }

    /// Number of action components.
    pub fn act_dim(&self) -> usize {
        self.fast.act_dim()
    }

    fn normalize(&mut self, obs: &[f32]) -> Result<usize, PpoError> {
        let d = self.layout.len;
        if obs.is_empty() || !obs.len().is_multiple_of(d) {
            return Err(PpoError::ObsLength {
                given: obs.len(),
                layout: self.layout.name.clone(),
                expected: d,
            });
        }
        self.scratch.resize(obs.len(), 0.0);
        self.obs_norm.normalize_into(obs, &mut self.scratch);
        Ok(obs.len() / d)
    }

    /// The deterministic action for raw observations (one or more, row after row): the
    /// Gaussian's mean clipped to `[-1, 1]`.
    pub fn act(&mut self, obs: &[f32]) -> Result<Vec<f32>, PpoError> {
        let rows = self.normalize(obs)?;
        let (d, a) = (self.layout.len, self.act_dim());
        let mut out = vec![0.0; rows * a];
        for r in 0..rows {
            self.fast.mean(
                &self.scratch[r * d..(r + 1) * d],
                &mut out[r * a..(r + 1) * a],
            );
        }
        for m in &mut out {
            *m = m.clamp(-1.0, 1.0);
        }
        Ok(out)
    }

    /// The critic's value of raw observations (one per row).
    pub fn value(&mut self, obs: &[f32]) -> Result<Vec<f32>, PpoError> {
        let rows = self.normalize(obs)?;
        let d = self.layout.len;
        Ok((0..rows)
            .map(|r| self.fast.value(&self.scratch[r * d..(r + 1) * d]))
            .collect())
    }

    /// The network (burn).
    pub fn network(&self) -> &ActorCritic {
        &self.net
    }
}
