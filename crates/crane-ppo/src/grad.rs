//! The PPO loss and its gradient for the actor-critic of [`crate::model`], in plain Rust.
//!
//! burn's autodiff builds a graph of some sixty tensor operations per minibatch, each with
//! its own allocation and dispatch; for networks of a few thousand weights and minibatches
//! of 64 rows that overhead, not the arithmetic, is the update's cost. This module computes
//! the same loss (`policy + vf_coef * value - ent_coef * entropy`, [`crate::loss::ppo_loss`]
//! over [`crate::model::ActorCritic::log_prob_entropy`] and `value`) and its exact gradient
//! by hand-written backpropagation through the tanh layers, in f32 as burn does; the
//! optimiser (burn's Adam) and the weights stay burn's.
//!
//! A minibatch is cut into [`SHARDS`] row ranges whose gradients are computed on their own
//! (on threads when the run has them) and summed in shard order, so the result is the same
//! bit for bit whatever the thread count. It differs from burn's autodiff result in the
//! last bits (the sums run in another order); `the_plain_gradient_is_burns` checks the two
//! agree to float rounding.

use std::ops::Range;

use crate::model::{ActorCritic, values};

/// Row ranges a minibatch's gradient is computed in (fixed, so that the sums, and so the
/// bytes, do not depend on the thread count).
pub const SHARDS: usize = 4;

/// One dense layer: `w` is `[d_in, d_out]` row-major (as burn's `Linear`), `wt` its
/// transpose.
#[derive(Debug, Clone)]
struct Layer {
    w: Vec<f32>,
    wt: Vec<f32>,
    b: Vec<f32>,
    d_in: usize,
    d_out: usize,
}

impl Layer {
    fn of(layer: &burn::nn::Linear) -> Layer {
        let w = layer.weight.val().inner();
        let [d_in, d_out] = w.dims();
        let w = values(w);
        let mut wt = vec![0.0; w.len()];
        for i in 0..d_in {
            for j in 0..d_out {
                wt[j * d_in + i] = w[i * d_out + j];
            }
        }
        let b = layer
            .bias
            .as_ref()
            .map_or_else(|| vec![0.0; d_out], |b| values(b.val().inner()));
        Layer {
            w,
            wt,
            b,
            d_in,
            d_out,
        }
    }

    /// Weights and biases.
    fn len(&self) -> usize {
        self.d_in * self.d_out + self.d_out
    }
}

/// A copy of an [`ActorCritic`]'s parameters for the plain-Rust loss and gradient.
#[derive(Debug, Clone)]
pub struct PlainNet {
    actor: Vec<Layer>,
    critic: Vec<Layer>,
    log_std: Vec<f32>,
}

/// The loss's coefficients.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coefs {
    /// PPO clip range epsilon.
    pub clip: f64,
    /// Weight of the value loss.
    pub vf: f64,
    /// Weight of the entropy bonus.
    pub ent: f64,
}

/// A minibatch's loss terms and gradient.
#[derive(Debug, Clone, PartialEq)]
pub struct LossGrad {
    /// The clipped surrogate, negated (as [`crate::loss::PpoLoss::policy`]).
    pub policy: f64,
    /// `0.5 * mean((V - R)^2)`.
    pub value: f64,
    /// The policy's entropy.
    pub entropy: f64,
    /// The new log-probability of each row's action.
    pub new_logp: Vec<f32>,
    /// The gradient of the total loss, in the order of [`ActorCritic::parameters`]: the
    /// actor's layers (weights, then bias), the critic's, the log std.
    pub grad: Vec<f32>,
}

/// The rows of one minibatch (as [`crate::trainer::Minibatch`]).
#[derive(Debug, Clone, Copy)]
pub struct Rows<'a> {
    /// Normalised observations `[rows * obs_dim]`.
    pub obs: &'a [f32],
    /// Raw actions `[rows * act_dim]`.
    pub actions: &'a [f32],
    /// Log-probabilities under the rollout policy.
    pub old_logp: &'a [f32],
    /// Advantages (normalised as wanted).
    pub advantages: &'a [f32],
    /// Value targets.
    pub returns: &'a [f32],
}

/// One shard's sums: the policy and value terms summed over its rows (not yet divided by
/// the minibatch's rows), its rows' new log-probabilities and its gradient.
struct Part {
    policy: f64,
    value: f64,
    new_logp: Vec<f32>,
    grad: Vec<f32>,
}

const HALF_LOG_2PI: f32 = 0.918_938_5;

impl PlainNet {
    /// Copies the parameters of `net`.
    pub fn new(net: &ActorCritic) -> PlainNet {
        PlainNet {
            actor: net.actor.layers.iter().map(Layer::of).collect(),
            critic: net.critic.layers.iter().map(Layer::of).collect(),
            log_std: values(net.log_std.val().inner()),
        }
    }

    /// Number of parameters.
    pub fn len(&self) -> usize {
        let n: usize = self.actor.iter().chain(&self.critic).map(Layer::len).sum();
        n + self.log_std.len()
    }

    /// Whether the network has no parameters (never, for a built one).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn obs_dim(&self) -> usize {
        self.actor[0].d_in
    }

    fn act_dim(&self) -> usize {
        self.log_std.len()
    }

    /// The loss of `mb` and its gradient, its [`SHARDS`] shards computed on up to
    /// `threads` threads and summed in order.
    pub fn loss_grad(&self, mb: &Rows<'_>, c: Coefs, threads: usize) -> LossGrad {
        let rows = mb.old_logp.len();
        let per = rows.div_ceil(SHARDS).max(1);
        let ranges: Vec<Range<usize>> = (0..SHARDS)
            .map(|s| (s * per).min(rows)..((s + 1) * per).min(rows))
            .collect();
        let parts: Vec<Part> = if threads <= 1 {
            ranges
                .iter()
                .map(|r| self.part(mb, r.clone(), rows, c))
                .collect()
        } else {
            let workers = threads.min(SHARDS);
            let per_worker = SHARDS.div_ceil(workers);
            std::thread::scope(|s| {
                let handles: Vec<_> = ranges
                    .chunks(per_worker)
                    .skip(1)
                    .map(|rs| {
                        s.spawn(move || {
                            rs.iter()
                                .map(|r| self.part(mb, r.clone(), rows, c))
                                .collect::<Vec<_>>()
                        })
                    })
                    .collect();
                let mut all: Vec<Part> = ranges[..per_worker.min(SHARDS)]
                    .iter()
                    .map(|r| self.part(mb, r.clone(), rows, c))
                    .collect();
                for h in handles {
                    all.extend(h.join().expect("a gradient shard panicked"));
                }
                all
            })
        };
        let mut grad = vec![0.0f32; self.len()];
        let (mut policy, mut value) = (0.0, 0.0);
        let mut new_logp = Vec::with_capacity(rows);
        for p in parts {
            for (g, x) in grad.iter_mut().zip(&p.grad) {
                *g += x;
            }
            policy += p.policy;
            value += p.value;
            new_logp.extend(p.new_logp);
        }
        // The entropy's gradient with respect to each log std is 1.
        let a = self.act_dim();
        let n = grad.len();
        for g in &mut grad[n - a..] {
            *g -= c.ent as f32;
        }
        let n_rows = rows.max(1) as f64;
        let entropy = self.log_std.iter().map(|&l| f64::from(l)).sum::<f64>()
            + a as f64 * (0.5 + f64::from(HALF_LOG_2PI));
        LossGrad {
            policy: policy / n_rows,
            value: 0.5 * value / n_rows,
            entropy,
            new_logp,
            grad,
        }
    }

    /// The sums and gradient of the rows `range` of a minibatch of `total` rows.
    fn part(&self, mb: &Rows<'_>, range: Range<usize>, total: usize, c: Coefs) -> Part {
        let (d, a) = (self.obs_dim(), self.act_dim());
        let rows = range.len();
        let x = &mb.obs[range.start * d..range.end * d];
        let actor = forward(&self.actor, x, rows);
        let critic = forward(&self.critic, x, rows);
        let mean = &actor[actor.len() - 1];
        let v = &critic[critic.len() - 1];
        let inv_n = 1.0 / total as f32;
        let (clip, vf) = (c.clip as f32, c.vf as f32);
        let std: Vec<f32> = self.log_std.iter().map(|l| l.exp()).collect();
        let mut g_mean = vec![0.0f32; rows * a];
        let mut g_v = vec![0.0f32; rows];
        let mut g_log_std = vec![0.0f32; a];
        let mut new_logp = Vec::with_capacity(rows);
        let mut z = vec![0.0f32; a];
        let (mut policy, mut value) = (0.0f64, 0.0f64);
        for r in 0..rows {
            let i = range.start + r;
            let mut logp = 0.0f32;
            for k in 0..a {
                z[k] = (mb.actions[i * a + k] - mean[r * a + k]) / std[k];
                logp += -0.5 * z[k] * z[k] - self.log_std[k] - HALF_LOG_2PI;
            }
            new_logp.push(logp);
            let ratio = (logp - mb.old_logp[i]).exp();
            let adv = mb.advantages[i];
            let unclipped = -adv * ratio;
            let clipped = -adv * ratio.clamp(1.0 - clip, 1.0 + clip);
            policy += f64::from(unclipped.max(clipped));
            // d max(...) / d ratio: -A where the unclipped term is the larger (inside the
            // clip range the two are equal and the clipped one passes the gradient too).
            let g_ratio = if unclipped >= clipped { -adv } else { 0.0 };
            let g_logp = g_ratio * ratio * inv_n;
            for k in 0..a {
                g_mean[r * a + k] = g_logp * z[k] / std[k];
                g_log_std[k] += g_logp * (z[k] * z[k] - 1.0);
            }
            let dv = v[r] - mb.returns[i];
            value += f64::from(dv * dv);
            g_v[r] = vf * dv * inv_n;
        }
        let mut grad = vec![0.0f32; self.len()];
        let actor_len: usize = self.actor.iter().map(Layer::len).sum();
        let critic_len: usize = self.critic.iter().map(Layer::len).sum();
        let (ga, rest) = grad.split_at_mut(actor_len);
        let (gc, gl) = rest.split_at_mut(critic_len);
        backward(&self.actor, &actor, rows, g_mean, ga);
        backward(&self.critic, &critic, rows, g_v, gc);
        gl.copy_from_slice(&g_log_std);
        Part {
            policy,
            value,
            new_logp,
            grad,
        }
    }
}

/// Every layer's output for `rows` rows of `x` (the first entry is `x`): tanh after every
/// layer but the last.
fn forward(layers: &[Layer], x: &[f32], rows: usize) -> Vec<Vec<f32>> {
    let mut acts = Vec::with_capacity(layers.len() + 1);
    acts.push(x.to_vec());
    let n = layers.len();
    for (l, layer) in layers.iter().enumerate() {
        let h = &acts[l];
        let mut out = vec![0.0f32; rows * layer.d_out];
        for r in 0..rows {
            let o = &mut out[r * layer.d_out..(r + 1) * layer.d_out];
            o.copy_from_slice(&layer.b);
            let hr = &h[r * layer.d_in..(r + 1) * layer.d_in];
            for (i, &hi) in hr.iter().enumerate() {
                let w = &layer.w[i * layer.d_out..(i + 1) * layer.d_out];
                for (oj, &wj) in o.iter_mut().zip(w) {
                    *oj += hi * wj;
                }
            }
            if l + 1 < n {
                for oj in o.iter_mut() {
                    *oj = oj.tanh();
                }
            }
        }
        acts.push(out);
    }
    acts
}

/// Backpropagates `g_out` (the loss's gradient with respect to the last layer's output)
/// through `layers`, whose activations `forward` gave, into `grad` (each layer's weights
/// then bias, input layer first).
fn backward(layers: &[Layer], acts: &[Vec<f32>], rows: usize, g_out: Vec<f32>, grad: &mut [f32]) {
    let mut offsets = Vec::with_capacity(layers.len());
    let mut at = 0;
    for l in layers {
        offsets.push(at);
        at += l.len();
    }
    let mut g = g_out;
    for l in (0..layers.len()).rev() {
        let layer = &layers[l];
        let (d_in, d_out) = (layer.d_in, layer.d_out);
        let h = &acts[l];
        let (gw, gb) = grad[offsets[l]..offsets[l] + layer.len()].split_at_mut(d_in * d_out);
        for r in 0..rows {
            let gr = &g[r * d_out..(r + 1) * d_out];
            for (b, &x) in gb.iter_mut().zip(gr) {
                *b += x;
            }
            let hr = &h[r * d_in..(r + 1) * d_in];
            for (i, &hi) in hr.iter().enumerate() {
                let row = &mut gw[i * d_out..(i + 1) * d_out];
                for (w, &x) in row.iter_mut().zip(gr) {
                    *w += hi * x;
                }
            }
        }
        if l == 0 {
            break;
        }
        // The gradient with respect to this layer's input, through the tanh before it.
        let mut g_in = vec![0.0f32; rows * d_in];
        for r in 0..rows {
            let gi = &mut g_in[r * d_in..(r + 1) * d_in];
            for (j, &x) in g[r * d_out..(r + 1) * d_out].iter().enumerate() {
                let wt = &layer.wt[j * d_in..(j + 1) * d_in];
                for (o, &w) in gi.iter_mut().zip(wt) {
                    *o += x * w;
                }
            }
            for (o, &y) in gi.iter_mut().zip(&h[r * d_in..(r + 1) * d_in]) {
                *o *= 1.0 - y * y;
            }
        }
        g = g_in;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::loss::ppo_loss;
    use burn::optim::GradientsParams;
    use burn::tensor::{Device, Tensor, TensorData};
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    struct Batch {
        obs: Vec<f32>,
        act: Vec<f32>,
        old: Vec<f32>,
        adv: Vec<f32>,
        ret: Vec<f32>,
    }

    fn batch(rows: usize, d: usize, a: usize, seed: u64) -> Batch {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut u = |s: f32| (rng.random::<f32>() * 2.0 - 1.0) * s;
        Batch {
            obs: (0..rows * d).map(|_| u(2.0)).collect(),
            act: (0..rows * a).map(|_| u(1.5)).collect(),
            // Old log-probabilities spread so that some ratios fall outside the clip range.
            old: (0..rows).map(|_| u(1.0) - 2.5).collect(),
            adv: (0..rows).map(|_| u(1.0)).collect(),
            ret: (0..rows).map(|_| u(3.0)).collect(),
        }
    }

    fn rows(b: &Batch) -> Rows<'_> {
        Rows {
            obs: &b.obs,
            actions: &b.act,
            old_logp: &b.old,
            advantages: &b.adv,
            returns: &b.ret,
        }
    }

    /// burn's loss and gradient of the same minibatch, in parameter order.
    fn burn_loss_grad(net: &ActorCritic, b: &Batch, c: Coefs) -> (f64, f64, Vec<f32>) {
        let dev = Device::flex().autodiff();
        let rows = b.old.len();
        let (d, a) = (net.obs_dim(), net.act_dim());
        let t2 = |v: &[f32], cols| {
            Tensor::<2>::from_data(TensorData::new(v.to_vec(), [rows, cols]), &dev)
        };
        let t1 = |v: &[f32]| Tensor::<1>::from_data(TensorData::new(v.to_vec(), [rows]), &dev);
        let obs = t2(&b.obs, d);
        let (logp, ent) = net.log_prob_entropy(obs.clone(), t2(&b.act, a));
        let v = net.value(obs);
        let loss = ppo_loss(
            logp,
            t1(&b.old),
            t1(&b.adv),
            v,
            t1(&b.ret),
            ent,
            c.clip,
            c.vf,
            c.ent,
        );
        let policy = f64::from(values(loss.policy.clone().inner())[0]);
        let value = f64::from(values(loss.value.clone().inner())[0]);
        let grads = GradientsParams::from_grads(loss.total.backward(), net);
        struct Collect<'a>(&'a GradientsParams, Vec<f32>);
        impl burn::module::ModuleVisitor for Collect<'_> {
            fn visit_float<const D: usize>(&mut self, p: &burn::module::Param<Tensor<D>>) {
                let g = self
                    .0
                    .get::<D>(p.id)
                    .expect("a gradient for every parameter");
                self.1.extend(values(g));
            }
        }
        let mut col = Collect(&grads, Vec::new());
        burn::module::Module::visit(net, &mut col);
        (policy, value, col.1)
    }

    #[test]
    fn the_plain_gradient_is_burns() {
        let dev = Device::flex().autodiff();
        let c = Coefs {
            clip: 0.2,
            vf: 0.5,
            ent: 0.01,
        };
        for (hidden, n_rows, seed) in [
            (vec![64, 64], 64, 1),
            (vec![16], 13, 2),
            (vec![8, 12, 6], 5, 3),
        ] {
            let net = ActorCritic::new(10, 3, &hidden, -0.4, seed, &dev);
            let b = batch(n_rows, 10, 3, seed + 10);
            let (policy, value, want) = burn_loss_grad(&net, &b, c);
            let plain = PlainNet::new(&net);
            let got = plain.loss_grad(&rows(&b), c, 1);
            assert_eq!(got.grad.len(), want.len());
            assert_eq!(plain.len(), net.parameters().len());
            assert!(
                (got.policy - policy).abs() < 1e-5,
                "{} {policy}",
                got.policy
            );
            assert!(
                (got.value - value).abs() < 1e-4 * (1.0 + value),
                "{} {value}",
                got.value
            );
            let scale = want.iter().fold(0.0f32, |m, g| m.max(g.abs()));
            assert!(scale > 0.0);
            for (i, (g, w)) in got.grad.iter().zip(&want).enumerate() {
                assert!(
                    (g - w).abs() <= 1e-5 * scale + 1e-6 * w.abs(),
                    "{hidden:?} parameter {i}: {g} vs {w}"
                );
            }
        }
    }

    #[test]
    fn the_gradient_does_not_depend_on_the_thread_count() {
        let dev = Device::flex();
        let net = ActorCritic::new(7, 2, &[32, 32], -0.2, 4, &dev);
        let b = batch(64, 7, 2, 5);
        let c = Coefs {
            clip: 0.2,
            vf: 0.5,
            ent: 0.0,
        };
        let plain = PlainNet::new(&net);
        let one = plain.loss_grad(&rows(&b), c, 1);
        for threads in [2, 3, 4, 8] {
            let many = plain.loss_grad(&rows(&b), c, threads);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&many.grad), bits(&one.grad), "{threads} threads");
            assert_eq!(bits(&many.new_logp), bits(&one.new_logp));
            assert_eq!(many.policy.to_bits(), one.policy.to_bits());
        }
    }
}
