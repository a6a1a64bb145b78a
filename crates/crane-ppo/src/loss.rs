//! The pieces of the PPO update that can be checked by hand: generalised advantage
//! estimation with a value bootstrap on truncation, the clipped surrogate objective with the
//! value loss and the entropy bonus, and clipping of the gradients' global norm.

use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::GradientsParams;
use burn::tensor::Tensor;

/// One rollout's per-step data for GAE, time-major: index `t * n_envs + e`.
#[derive(Debug, Clone, Copy)]
pub struct GaeInput<'a> {
    /// Environments stepped side by side.
    pub n_envs: usize,
    /// Reward of each step.
    pub rewards: &'a [f32],
    /// V(s_t) of each step's observation.
    pub values: &'a [f32],
    /// V(s_{t+1}) of the true successor observation: the next step's value inside an
    /// episode, the value of the final observation where the episode was truncated, the
    /// value of the observation after the rollout's last step; ignored where terminated.
    pub next_values: &'a [f32],
    /// The episode ended by itself at this step (no bootstrap).
    pub terminated: &'a [bool],
    /// The episode hit its time limit at this step (bootstrap from `next_values`, but
    /// the advantage does not run on into the next episode).
    pub truncated: &'a [bool],
}

/// Advantages and returns (advantage + value) by GAE(gamma, lambda) into `adv` and `ret`.
///
/// `delta_t = r_t + gamma * V(s_{t+1}) * (1 - terminated_t) - V(s_t)` and
/// `A_t = delta_t + gamma * lambda * (1 - terminated_t - truncated_t) * A_{t+1}`:
/// truncation keeps the bootstrap (unlike OR-ing it into termination) and stops the sum.
pub fn gae(input: &GaeInput<'_>, gamma: f64, lambda: f64, adv: &mut [f32], ret: &mut [f32]) {
    let n = input.n_envs;
    let len = input.rewards.len();
    assert!(
        n > 0 && len.is_multiple_of(n),
        "rollout length must be a multiple of n_envs"
    );
    for v in [
        input.values.len(),
        input.next_values.len(),
        input.terminated.len(),
        input.truncated.len(),
        adv.len(),
        ret.len(),
    ] {
        assert_eq!(v, len, "GAE input lengths differ");
    }
    let steps = len / n;
    for e in 0..n {
        let mut last = 0.0f64;
        for t in (0..steps).rev() {
            let i = t * n + e;
            let term = input.terminated[i];
            let ended = term || input.truncated[i];
            let boot = if term {
                0.0
            } else {
                gamma * f64::from(input.next_values[i])
            };
            let delta = f64::from(input.rewards[i]) + boot - f64::from(input.values[i]);
            last = delta + if ended { 0.0 } else { gamma * lambda * last };
            adv[i] = last as f32;
            ret[i] = (last + f64::from(input.values[i])) as f32;
        }
    }
}

/// The terms of one minibatch's loss, each a `[1]` tensor.
#[derive(Debug, Clone)]
pub struct PpoLoss {
    /// `policy + vf_coef * value - ent_coef * entropy`: what is minimised.
    pub total: Tensor<1>,
    /// The clipped surrogate, negated: `mean(max(-A r, -A clip(r, 1-eps, 1+eps)))`.
    pub policy: Tensor<1>,
    /// `0.5 * mean((V - R)^2)`.
    pub value: Tensor<1>,
    /// Mean entropy of the policy.
    pub entropy: Tensor<1>,
}

/// The PPO loss of a minibatch from the new log-probabilities, the rollout's ones, the
/// advantages, the new values, the returns and the policy's entropy (`[1]`).
#[allow(clippy::too_many_arguments)]
pub fn ppo_loss(
    new_logp: Tensor<1>,
    old_logp: Tensor<1>,
    advantages: Tensor<1>,
    new_values: Tensor<1>,
    returns: Tensor<1>,
    entropy: Tensor<1>,
    clip_coef: f64,
    vf_coef: f64,
    ent_coef: f64,
) -> PpoLoss {
    let ratio = (new_logp - old_logp).exp();
    let unclipped = advantages.clone().neg() * ratio.clone();
    let clipped = advantages.neg() * ratio.clamp(1.0 - clip_coef, 1.0 + clip_coef);
    let policy = unclipped.max_pair(clipped).mean();
    let value = (new_values - returns).square().mean().mul_scalar(0.5);
    let entropy = entropy.mean();
    let total =
        policy.clone() + value.clone().mul_scalar(vf_coef) - entropy.clone().mul_scalar(ent_coef);
    PpoLoss {
        total,
        policy,
        value,
        entropy,
    }
}

/// Sums the squared gradients of a module's float parameters.
struct SquaredNorm<'a> {
    grads: &'a GradientsParams,
    sum: Option<Tensor<1>>,
}

impl ModuleVisitor for SquaredNorm<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if let Some(g) = self.grads.get::<D>(param.id) {
            let s = g.square().sum();
            self.sum = Some(match self.sum.take() {
                Some(acc) => acc + s,
                None => s,
            });
        }
    }
}

/// Multiplies every gradient of a module's float parameters by a factor.
struct Scale<'a> {
    grads: &'a mut GradientsParams,
    factor: f64,
}

impl ModuleVisitor for Scale<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if let Some(g) = self.grads.remove::<D>(param.id) {
            self.grads.register(param.id, g.mul_scalar(self.factor));
        }
    }
}

/// The global L2 norm of `module`'s gradients.
pub fn grad_norm<M: Module>(module: &M, grads: &GradientsParams) -> f64 {
    let mut v = SquaredNorm { grads, sum: None };
    module.visit(&mut v);
    v.sum
        .map_or(0.0, |s| f64::from(s.into_scalar::<f32>()).sqrt())
}

/// Scales all of `module`'s gradients together so that their global L2 norm is at most
/// `max_norm` (PyTorch's `clip_grad_norm_`, which SB3 and CleanRL use; burn's own
/// clipping works per parameter tensor). Returns the norm before clipping.
pub fn clip_grad_norm<M: Module>(module: &M, grads: &mut GradientsParams, max_norm: f64) -> f64 {
    let norm = grad_norm(module, grads);
    let coef = max_norm / (norm + 1e-6);
    if coef < 1.0 {
        module.visit(&mut Scale {
            grads,
            factor: coef,
        });
    }
    norm
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{Device, TensorData};

    fn close(a: &[f32], b: &[f64]) {
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(b) {
            assert!((f64::from(*x) - y).abs() < 1e-5, "{a:?} vs {b:?}");
        }
    }

    /// Two environments, five steps, gamma 0.9, lambda 0.8. Environment 0 terminates at
    /// t = 1 and is truncated at t = 3 (final-observation value 7); environment 1 runs on.
    /// The expected values are worked out by hand in the comments.
    #[test]
    fn gae_matches_hand_computed_values_with_termination_and_truncation() {
        let n = 2;
        // Interleaved time-major: [t0e0, t0e1, t1e0, t1e1, ...].
        let rewards = [1.0, 1.0, 2.0, 1.0, 3.0, 1.0, 4.0, 1.0, 5.0, 1.0];
        let values = [0.5, 0.0, 1.0, 0.0, 1.5, 0.0, 2.0, 0.0, 2.5, 0.0];
        // e0: V(s1) = 1.0; terminated (ignored: 99); V(s3) = 2.0; V(final) = 7.0; last 3.0.
        let next_values = [1.0, 0.0, 99.0, 0.0, 2.0, 0.0, 7.0, 0.0, 3.0, 0.0];
        let terminated = [
            false, false, true, false, false, false, false, false, false, false,
        ];
        let truncated = [
            false, false, false, false, false, false, true, false, false, false,
        ];
        let input = GaeInput {
            n_envs: n,
            rewards: &rewards,
            values: &values,
            next_values: &next_values,
            terminated: &terminated,
            truncated: &truncated,
        };
        let mut adv = [0.0; 10];
        let mut ret = [0.0; 10];
        gae(&input, 0.9, 0.8, &mut adv, &mut ret);
        // e0: t4: 5 + 0.9*3 - 2.5 = 5.2
        //     t3 (truncated): 4 + 0.9*7 - 2 = 8.3, the sum stops here
        //     t2: 3 + 0.9*2 - 1.5 = 3.3, + 0.72 * 8.3 = 9.276
        //     t1 (terminated): 2 - 1 = 1.0
        //     t0: 1 + 0.9*1 - 0.5 = 1.4, + 0.72 * 1.0 = 2.12
        let e0: Vec<f32> = adv.iter().step_by(2).copied().collect();
        close(&e0, &[2.12, 1.0, 9.276, 8.3, 5.2]);
        let r0: Vec<f32> = ret.iter().step_by(2).copied().collect();
        close(&r0, &[2.62, 2.0, 10.776, 10.3, 7.7]);
        // e1: delta = 1 every step; A_t = 1 + 0.72 A_{t+1}.
        let e1: Vec<f32> = adv.iter().skip(1).step_by(2).copied().collect();
        close(&e1, &[2.880_386_56, 2.611_648, 2.2384, 1.72, 1.0]);

        // OR-ing truncation into termination would drop the bootstrap: t3 would be 4 - 2 = 2.
        let or_term: Vec<bool> = terminated
            .iter()
            .zip(&truncated)
            .map(|(a, b)| *a || *b)
            .collect();
        let wrong = GaeInput {
            terminated: &or_term,
            ..input
        };
        gae(&wrong, 0.9, 0.8, &mut adv, &mut ret);
        assert!((adv[6] - 2.0).abs() < 1e-6);
    }

    /// Ratios 1.5, 0.5, 1.1, 0.7 with advantages 1, 1, -2, -1 and eps = 0.2:
    /// per-sample max(-A r, -A clip(r)) = -1.2, -0.5, 2.2, 0.8 -> mean 0.325.
    #[test]
    fn clipped_loss_and_its_gradient_match_hand_computed_values() {
        let dev = Device::flex().autodiff();
        let t1 = |v: Vec<f32>| Tensor::<1>::from_data(TensorData::new(v.clone(), [v.len()]), &dev);
        let ratios = [1.5f32, 0.5, 1.1, 0.7];
        let new_logp = t1(ratios.iter().map(|r| r.ln()).collect()).require_grad();
        let old_logp = t1(vec![0.0; 4]);
        let adv = t1(vec![1.0, 1.0, -2.0, -1.0]);
        let v = t1(vec![1.0, 2.0, 3.0, 4.0]);
        let ret = t1(vec![1.5, 2.0, 2.0, 4.0]);
        let ent = t1(vec![1.4]);
        let loss = ppo_loss(new_logp.clone(), old_logp, adv, v, ret, ent, 0.2, 0.5, 0.01);
        let get = |t: Tensor<1>| f64::from(t.inner().into_scalar::<f32>());
        assert!((get(loss.policy.clone()) - 0.325).abs() < 1e-6);
        // 0.5 * mean(0.25, 0, 1, 0) = 0.15625
        assert!((get(loss.value.clone()) - 0.15625).abs() < 1e-6);
        assert!((get(loss.entropy.clone()) - 1.4).abs() < 1e-6);
        // 0.325 + 0.5 * 0.15625 - 0.01 * 1.4
        assert!((get(loss.total.clone()) - 0.389_125).abs() < 1e-6);
        // d policy / d logp_i = -A_i r_i / 4 where the unclipped term is the max, else 0:
        // sample 0 clipped (r > 1.2, A > 0), 1: -1*0.5/4, 2: 2*1.1/4, 3 clipped (r < 0.8, A < 0).
        let grads = loss.policy.backward();
        let g = new_logp
            .grad(&grads)
            .expect("gradient of the log-probabilities");
        let g = crate::model::values(g);
        close(&g, &[0.0, -0.125, 0.55, 0.0]);
    }

    #[test]
    fn global_norm_clipping_scales_all_gradients_together() {
        use crate::model::ActorCritic;
        let dev = Device::flex().autodiff();
        let net = ActorCritic::new(3, 2, &[4], 0.0, 7, &dev);
        let x = Tensor::<2>::from_data(TensorData::new(vec![1.0f32, -2.0, 3.0], [1, 3]), &dev);
        let loss =
            net.value(x.clone()).sum().mul_scalar(100.0) + net.mean(x).sum().mul_scalar(50.0);
        let mut grads = GradientsParams::from_grads(loss.backward(), &net);
        let before = grad_norm(&net, &grads);
        assert!(before > 1.0, "{before}");
        let reported = clip_grad_norm(&net, &mut grads, 0.5);
        assert!((reported - before).abs() < 1e-9);
        let after = grad_norm(&net, &grads);
        assert!((after - 0.5).abs() < 1e-4, "{after}");
    }
}
