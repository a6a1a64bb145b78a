//! Running mean and variance (Chan et al.'s parallel update, as SB3's `RunningMeanStd`):
//! the observation normaliser that is saved with the weights, and the return statistics
//! that scale rewards.

use serde::{Deserialize, Serialize};

/// Added to the variance before the square root.
const VAR_EPS: f64 = 1e-8;

/// Per-component running mean and variance of a stream of vectors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunningNorm {
    /// Mean of each component.
    pub mean: Vec<f64>,
    /// Variance of each component (population variance).
    pub var: Vec<f64>,
    /// Number of vectors seen (starts at 1e-4, as SB3, so the first batch dominates).
    pub count: f64,
    /// Normalised values are clipped to +-this.
    pub clip: f64,
    /// The least standard deviation each component is divided by (empty: none): a
    /// component that hardly varies in training (a target height) is not blown up to the
    /// clip by a value outside the training distribution.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub std_floor: Vec<f64>,
}

impl RunningNorm {
    /// A normaliser of `dim` components, mean 0 and variance 1 until updated.
    pub fn new(dim: usize, clip: f64) -> RunningNorm {
        RunningNorm {
            mean: vec![0.0; dim],
            var: vec![1.0; dim],
            count: 1e-4,
            clip,
            std_floor: Vec::new(),
        }
    }

    /// With `floor` as the least standard deviation of each component (empty: none).
    pub fn with_floor(mut self, floor: Vec<f64>) -> RunningNorm {
        self.std_floor = floor;
        self
    }

    /// The standard deviation component `k` is divided by.
    fn scale(&self, k: usize) -> f64 {
        let sd = (self.var[k] + VAR_EPS).sqrt();
        self.std_floor.get(k).map_or(sd, |f| sd.max(*f))
    }

    /// Number of components.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Folds a batch of `rows` vectors, stored row after row in `batch`, into the statistics.
    pub fn update(&mut self, batch: &[f32]) {
        let d = self.dim();
        if d == 0 || batch.is_empty() {
            return;
        }
        let n = batch.len() / d;
        let nf = n as f64;
        for k in 0..d {
            let mut m = 0.0;
            for r in 0..n {
                m += f64::from(batch[r * d + k]);
            }
            m /= nf;
            let mut v = 0.0;
            for r in 0..n {
                let e = f64::from(batch[r * d + k]) - m;
                v += e * e;
            }
            v /= nf;
            let delta = m - self.mean[k];
            let tot = self.count + nf;
            let new_mean = self.mean[k] + delta * nf / tot;
            let m2 = self.var[k] * self.count + v * nf + delta * delta * self.count * nf / tot;
            self.mean[k] = new_mean;
            self.var[k] = m2 / tot;
        }
        self.count += nf;
    }

    /// Normalises `x` (one or more vectors, row after row) into `out`.
    pub fn normalize_into(&self, x: &[f32], out: &mut [f32]) {
        let d = self.dim();
        for (i, (o, &v)) in out.iter_mut().zip(x).enumerate() {
            let k = i % d;
            let z = (f64::from(v) - self.mean[k]) / self.scale(k);
            *o = z.clamp(-self.clip, self.clip) as f32;
        }
    }

    /// `x` normalised, as a new vector.
    pub fn normalize(&self, x: &[f32]) -> Vec<f32> {
        let mut out = vec![0.0; x.len()];
        self.normalize_into(x, &mut out);
        out
    }

    /// Whether every statistic is finite and every variance non-negative.
    pub fn is_sane(&self) -> bool {
        self.mean.len() == self.var.len()
            && self.mean.iter().all(|m| m.is_finite())
            && self.var.iter().all(|v| v.is_finite() && *v >= 0.0)
            && self.count.is_finite()
            && self.count > 0.0
            && (self.std_floor.is_empty() || self.std_floor.len() == self.mean.len())
            && self.std_floor.iter().all(|f| f.is_finite() && *f > 0.0)
    }
}

/// Scales rewards by the running standard deviation of each environment's discounted
/// return (CleanRL's `NormalizeReward`, SB3's `VecNormalize(norm_reward=True)`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RewardScaler {
    /// Statistics of the discounted returns (one component).
    pub stats: RunningNorm,
    /// Discounted return of each environment's current episode.
    pub returns: Vec<f64>,
    /// The discount factor.
    pub gamma: f64,
}

impl RewardScaler {
    /// A scaler for `n_envs` environments.
    pub fn new(n_envs: usize, gamma: f64, clip: f64) -> RewardScaler {
        RewardScaler {
            stats: RunningNorm::new(1, clip),
            returns: vec![0.0; n_envs],
            gamma,
        }
    }

    /// Scales one step's rewards (one per environment) in place; `ended[e]` resets that
    /// environment's running return after the step.
    pub fn scale(&mut self, rewards: &mut [f32], ended: &[bool]) {
        let mut rets = Vec::with_capacity(rewards.len());
        for (ret, r) in self.returns.iter_mut().zip(rewards.iter()) {
            *ret = *ret * self.gamma + f64::from(*r);
            rets.push(*ret as f32);
        }
        self.stats.update(&rets);
        let std = (self.stats.var[0] + VAR_EPS).sqrt();
        let clip = self.stats.clip;
        for r in rewards.iter_mut() {
            *r = (f64::from(*r) / std).clamp(-clip, clip) as f32;
        }
        for (ret, &end) in self.returns.iter_mut().zip(ended) {
            if end {
                *ret = 0.0;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn batched_updates_match_the_plain_mean_and_variance() {
        let data: Vec<f32> = (0..40).map(|i| ((i * 7) % 13) as f32 * 0.5 - 2.0).collect();
        let mut n = RunningNorm::new(2, 10.0);
        for chunk in data.chunks(6) {
            n.update(chunk);
        }
        for k in 0..2 {
            let xs: Vec<f64> = data
                .iter()
                .skip(k)
                .step_by(2)
                .map(|&x| f64::from(x))
                .collect();
            let m = xs.iter().sum::<f64>() / xs.len() as f64;
            let v = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / xs.len() as f64;
            assert!((n.mean[k] - m).abs() < 1e-4, "{} vs {m}", n.mean[k]);
            assert!((n.var[k] - v).abs() < 1e-3, "{} vs {v}", n.var[k]);
        }
    }

    #[test]
    fn normalised_values_are_clipped() {
        let mut n = RunningNorm::new(1, 3.0);
        n.update(&[0.0, 1.0, 0.0, 1.0]);
        let z = n.normalize(&[100.0, -100.0, 0.5]);
        assert_eq!(z[0], 3.0);
        assert_eq!(z[1], -3.0);
        assert!(z[2].abs() < 1e-3);
    }
}
