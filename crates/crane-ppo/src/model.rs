//! The actor-critic: a tanh MLP actor giving the Gaussian mean, a state-independent log
//! standard deviation, and a separate tanh MLP critic; orthogonal initialisation drawn from
//! an explicit seed (CleanRL's `layer_init`: gain sqrt(2) on hidden layers, 0.01 on the
//! actor's output, 1 on the critic's, zero biases).

use burn::module::{Module, ModuleMapper, Param, ParamId};
use burn::nn::Linear;
use burn::tensor::{Device, Tensor, TensorData, activation};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A multilayer perceptron with tanh between its layers and a linear output.
#[derive(Module, Debug)]
pub struct Mlp {
    /// The layers, input first.
    pub layers: Vec<Linear>,
}

impl Mlp {
    /// `[batch, in]` -> `[batch, out]`.
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        let n = self.layers.len();
        let mut x = x;
        for (i, layer) in self.layers.iter().enumerate() {
            x = layer.forward(x);
            if i + 1 < n {
                x = activation::tanh(x);
            }
        }
        x
    }
}

/// The policy and value networks.
#[derive(Module, Debug)]
pub struct ActorCritic {
    /// Observation -> mean of the Gaussian policy (before clipping to [-1, 1]).
    pub actor: Mlp,
    /// Observation -> state value.
    pub critic: Mlp,
    /// Log standard deviation of each action component, independent of the state.
    pub log_std: Param<Tensor<1>>,
}

/// A standard normal draw (Box-Muller).
pub(crate) fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// A `[rows, cols]` matrix with orthonormal columns (rows >= cols) or rows (rows < cols),
/// times `gain`, row-major: a QR of a Gaussian matrix by modified Gram-Schmidt.
pub fn orthogonal(rows: usize, cols: usize, gain: f64, rng: &mut ChaCha8Rng) -> Vec<f32> {
    let (k, n) = (rows.min(cols), rows.max(cols));
    let mut vecs: Vec<Vec<f64>> = (0..k)
        .map(|_| (0..n).map(|_| normal(rng)).collect())
        .collect();
    for i in 0..k {
        for j in 0..i {
            let dot: f64 = vecs[i].iter().zip(&vecs[j]).map(|(a, b)| a * b).sum();
            let vj = vecs[j].clone();
            for (a, b) in vecs[i].iter_mut().zip(&vj) {
                *a -= dot * b;
            }
        }
        let norm = vecs[i].iter().map(|a| a * a).sum::<f64>().sqrt().max(1e-12);
        for a in &mut vecs[i] {
            *a /= norm;
        }
    }
    let mut out = vec![0.0f32; rows * cols];
    for r in 0..rows {
        for c in 0..cols {
            // The orthonormal vectors run along the longer dimension.
            let v = if rows >= cols { vecs[c][r] } else { vecs[r][c] };
            out[r * cols + c] = (v * gain) as f32;
        }
    }
    out
}

fn linear(d_in: usize, d_out: usize, gain: f64, rng: &mut ChaCha8Rng, device: &Device) -> Linear {
    // burn's Linear computes x W + b with W of shape [d_in, d_out].
    let w = orthogonal(d_in, d_out, gain, rng);
    Linear {
        weight: Param::from_tensor(Tensor::from_data(TensorData::new(w, [d_in, d_out]), device)),
        bias: Some(Param::from_tensor(Tensor::zeros([d_out], device))),
    }
}

fn mlp(
    d_in: usize,
    hidden: &[usize],
    d_out: usize,
    out_gain: f64,
    rng: &mut ChaCha8Rng,
    device: &Device,
) -> Mlp {
    let mut layers = Vec::with_capacity(hidden.len() + 1);
    let mut prev = d_in;
    for &h in hidden {
        layers.push(linear(prev, h, std::f64::consts::SQRT_2, rng, device));
        prev = h;
    }
    layers.push(linear(prev, d_out, out_gain, rng, device));
    Mlp { layers }
}

/// Numbers the parameters 1, 2, ... in the module's order. burn draws a random id for
/// every new parameter; the ids are written with the weights and key the optimiser's
/// state, so with random ids two runs of the same seed write different checkpoint bytes.
struct SequentialIds(u64);

impl ModuleMapper for SequentialIds {
    fn map_float<const D: usize>(&mut self, mut param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        param.id = ParamId::from(self.0);
        self.0 += 1;
        param
    }
}

impl ActorCritic {
    /// A freshly initialised network for `obs_dim` inputs and `act_dim` actions, drawn from `seed`.
    pub fn new(
        obs_dim: usize,
        act_dim: usize,
        hidden: &[usize],
        init_log_std: f64,
        seed: u64,
        device: &Device,
    ) -> ActorCritic {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let actor = mlp(obs_dim, hidden, act_dim, 0.01, &mut rng, device);
        let critic = mlp(obs_dim, hidden, 1, 1.0, &mut rng, device);
        let log_std = Param::from_tensor(Tensor::full([act_dim], init_log_std, device));
        ActorCritic {
            actor,
            critic,
            log_std,
        }
        .map(&mut SequentialIds(1))
    }

    /// Mean action `[batch, act_dim]` for normalised observations `[batch, obs_dim]`.
    pub fn mean(&self, obs: Tensor<2>) -> Tensor<2> {
        self.actor.forward(obs)
    }

    /// State values `[batch]` for normalised observations `[batch, obs_dim]`.
    pub fn value(&self, obs: Tensor<2>) -> Tensor<1> {
        let v = self.critic.forward(obs);
        let b = v.dims()[0];
        v.reshape([b])
    }

    /// Log-probability `[batch]` of raw (unclipped) actions `[batch, act_dim]` under the
    /// policy at `obs`, and the policy's entropy (a scalar, `[1]`: the log std does not
    /// depend on the state).
    pub fn log_prob_entropy(&self, obs: Tensor<2>, actions: Tensor<2>) -> (Tensor<1>, Tensor<1>) {
        let mean = self.mean(obs);
        let [b, a] = mean.dims();
        let log_std = self.log_std.val();
        let log_std_b = log_std.clone().reshape([1, a]).expand([b, a]);
        let z = (actions - mean) / log_std_b.clone().exp();
        let half_log_2pi = 0.5 * (std::f64::consts::TAU).ln();
        let logp = (z.square().mul_scalar(-0.5) - log_std_b).sub_scalar(half_log_2pi);
        let logp = logp.sum_dim(1).reshape([b]);
        let entropy = log_std.sum().add_scalar(a as f64 * (0.5 + half_log_2pi));
        (logp, entropy)
    }

    /// All parameter values in traversal order (actor, critic, log std), for comparisons.
    pub fn parameters(&self) -> Vec<f32> {
        struct Collect(Vec<f32>);
        impl burn::module::ModuleVisitor for Collect {
            fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
                self.0.extend(values(param.val().inner()));
            }
        }
        let mut c = Collect(Vec::new());
        self.visit(&mut c);
        c.0
    }

    /// This network with each component of its log std at most its cap in `max` (one cap
    /// for every component, or one per component; an infinite one leaves it as it is): a
    /// cap on the exploration noise. The parameter keeps its identity, and so the
    /// optimiser's state for it, and whether it takes gradients.
    pub fn cap_log_std(mut self, max: &[f64]) -> ActorCritic {
        let a = self.act_dim();
        assert!(
            max.len() == 1 || max.len() == a,
            "{} log std caps for {a} actions",
            max.len()
        );
        let cap = |k: usize| max[k.min(max.len() - 1)] as f32;
        self.log_std = self.log_std.map(|t| {
            let (shape, device, grad) = (t.shape(), t.device(), t.is_require_grad());
            let v = values(t)
                .into_iter()
                .enumerate()
                .map(|(k, x)| x.min(cap(k)))
                .collect::<Vec<_>>();
            let t = Tensor::from_data(TensorData::new(v, shape), &device);
            if grad { t.require_grad() } else { t }
        });
        self
    }

    /// This network moved towards `other`, a network of the same shape: every parameter
    /// becomes `decay * self + (1 - decay) * other` (one step of an exponential moving
    /// average of the weights, in f32 as the weights are, parameter by parameter in the
    /// order [`ActorCritic::parameters`] lists them).
    pub fn blend(self, other: &ActorCritic, decay: f64) -> ActorCritic {
        struct Blend {
            other: Vec<f32>,
            at: usize,
            decay: f32,
        }
        impl burn::module::ModuleMapper for Blend {
            fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
                let (d, at) = (self.decay, self.at);
                let mut taken = 0;
                let other = &self.other;
                let param = param.map(|t| {
                    let (shape, device) = (t.shape(), t.device());
                    let mut v = values(t);
                    taken = v.len();
                    for (x, y) in v.iter_mut().zip(&other[at..at + taken]) {
                        *x = d * *x + (1.0 - d) * *y;
                    }
                    Tensor::from_data(TensorData::new(v, shape), &device)
                });
                self.at += taken;
                param
            }
        }
        let other = other.parameters();
        let n = other.len();
        let mut blend = Blend {
            other,
            at: 0,
            decay: decay as f32,
        };
        let out = self.map(&mut blend);
        assert_eq!(blend.at, n, "blend of networks of different shapes");
        out
    }

    /// Number of action components.
    pub fn act_dim(&self) -> usize {
        self.log_std.val().dims()[0]
    }

    /// Number of observation components.
    pub fn obs_dim(&self) -> usize {
        self.actor.layers[0].weight.val().dims()[0]
    }
}

/// Reads a float tensor's values.
pub(crate) fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data()
        .try_into_vec::<f32>()
        .expect("float tensors of this crate hold f32")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orthogonal_columns_are_orthonormal_times_gain() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (r, c) = (10, 4);
        let w = orthogonal(r, c, 2.0, &mut rng);
        for i in 0..c {
            for j in 0..c {
                let dot: f64 = (0..r)
                    .map(|k| f64::from(w[k * c + i]) * f64::from(w[k * c + j]))
                    .sum();
                let want = if i == j { 4.0 } else { 0.0 };
                assert!((dot - want).abs() < 1e-4, "{i} {j} {dot}");
            }
        }
        // Wide matrices have orthonormal rows.
        let w = orthogonal(3, 8, 1.0, &mut rng);
        for i in 0..3 {
            for j in 0..3 {
                let dot: f64 = (0..8)
                    .map(|k| f64::from(w[i * 8 + k]) * f64::from(w[j * 8 + k]))
                    .sum();
                assert!((dot - if i == j { 1.0 } else { 0.0 }).abs() < 1e-4);
            }
        }
    }

    #[test]
    fn a_blend_is_the_weighted_mean_of_every_parameter() {
        let device = Device::flex();
        let a = ActorCritic::new(3, 2, &[8, 4], -0.5, 1, &device);
        let b = ActorCritic::new(3, 2, &[8, 4], -1.0, 2, &device);
        let (pa, pb) = (a.parameters(), b.parameters());
        assert_ne!(pa, pb);
        let c = a.clone().blend(&b, 0.75);
        let pc = c.parameters();
        assert_eq!(pc.len(), pa.len());
        for ((x, y), z) in pa.iter().zip(&pb).zip(&pc) {
            assert_eq!(z.to_bits(), (0.75 * x + 0.25 * y).to_bits());
        }
        // The blend acts as a network of the same shape.
        let obs = Tensor::<2>::from_data(TensorData::new(vec![0.1f32, -0.2, 0.3], [1, 3]), &device);
        assert_eq!(values(c.mean(obs)).len(), 2);
        assert_eq!((c.obs_dim(), c.act_dim()), (3, 2));
    }

    #[test]
    fn log_prob_matches_the_gaussian_density() {
        let device = Device::flex();
        let net = ActorCritic::new(3, 2, &[8], -0.5, 1, &device);
        let obs = Tensor::<2>::from_data(TensorData::new(vec![0.1f32, -0.2, 0.3], [1, 3]), &device);
        let mean = values(net.mean(obs.clone()));
        let a = [0.4f32, -0.7];
        let act = Tensor::<2>::from_data(TensorData::new(a.to_vec(), [1, 2]), &device);
        let (lp, ent) = net.log_prob_entropy(obs, act);
        let std = (-0.5f64).exp();
        let want: f64 = (0..2)
            .map(|k| {
                let z = (f64::from(a[k]) - f64::from(mean[k])) / std;
                -0.5 * z * z - std.ln() - 0.5 * std::f64::consts::TAU.ln()
            })
            .sum();
        assert!((f64::from(values(lp)[0]) - want).abs() < 1e-5);
        let want_ent = 2.0 * (0.5 + 0.5 * std::f64::consts::TAU.ln() + std.ln());
        assert!((f64::from(values(ent)[0]) - want_ent).abs() < 1e-5);
    }
}

/// One dense layer's weights in plain memory: `w` is `[d_in, d_out]` row-major, as burn's.
#[derive(Debug, Clone, PartialEq)]
struct Dense {
    w: Vec<f32>,
    b: Vec<f32>,
    d_in: usize,
    d_out: usize,
}

impl Dense {
    fn of(layer: &Linear) -> Dense {
        let w = layer.weight.val().inner();
        let [d_in, d_out] = w.dims();
        let b = layer
            .bias
            .as_ref()
            .map_or_else(|| vec![0.0; d_out], |b| values(b.val().inner()));
        Dense {
            w: values(w),
            b,
            d_in,
            d_out,
        }
    }

    fn forward(&self, x: &[f32], out: &mut Vec<f32>, tanh: bool) {
        out.clear();
        out.extend_from_slice(&self.b);
        for (i, &xi) in x.iter().enumerate().take(self.d_in) {
            let row = &self.w[i * self.d_out..(i + 1) * self.d_out];
            for (o, &w) in out.iter_mut().zip(row) {
                *o += xi * w;
            }
        }
        if tanh {
            for o in out.iter_mut() {
                *o = o.tanh();
            }
        }
    }
}

/// A copy of an [`ActorCritic`]'s weights for inference one observation at a time in
/// plain Rust: no tensor dispatch, so a forward pass costs microseconds. It computes the
/// same function as the burn network (to float rounding: the sums run in another order).
#[derive(Debug, Clone, PartialEq)]
pub struct FastNet {
    actor: Vec<Dense>,
    critic: Vec<Dense>,
    /// Log standard deviation of each action component.
    pub log_std: Vec<f32>,
    a: Vec<f32>,
    b: Vec<f32>,
}

impl FastNet {
    /// Copies the weights of `net`.
    pub fn new(net: &ActorCritic) -> FastNet {
        FastNet {
            actor: net.actor.layers.iter().map(Dense::of).collect(),
            critic: net.critic.layers.iter().map(Dense::of).collect(),
            log_std: values(net.log_std.val().inner()),
            a: Vec::new(),
            b: Vec::new(),
        }
    }

    fn run(layers: &[Dense], x: &[f32], a: &mut Vec<f32>, b: &mut Vec<f32>) {
        a.clear();
        a.extend_from_slice(x);
        let n = layers.len();
        for (i, l) in layers.iter().enumerate() {
            l.forward(a, b, i + 1 < n);
            std::mem::swap(a, b);
        }
    }

    /// The Gaussian's mean for one normalised observation, into `out`.
    pub fn mean(&mut self, obs: &[f32], out: &mut [f32]) {
        FastNet::run(&self.actor, obs, &mut self.a, &mut self.b);
        out.copy_from_slice(&self.a[..out.len()]);
    }

    /// The state value of one normalised observation.
    pub fn value(&mut self, obs: &[f32]) -> f32 {
        FastNet::run(&self.critic, obs, &mut self.a, &mut self.b);
        self.a[0]
    }

    /// Number of observation components.
    pub fn obs_dim(&self) -> usize {
        self.actor.first().map_or(0, |l| l.d_in)
    }

    /// Number of action components.
    pub fn act_dim(&self) -> usize {
        self.log_std.len()
    }
}

#[cfg(test)]
mod fast_tests {
    use super::*;

    #[test]
    fn the_plain_forward_matches_the_burn_network() {
        let device = Device::flex();
        let net = ActorCritic::new(5, 3, &[64, 64], -0.3, 9, &device);
        let mut fast = FastNet::new(&net);
        let obs: Vec<f32> = (0..20).map(|i| ((i * 13) % 7) as f32 * 0.6 - 1.8).collect();
        let x = Tensor::<2>::from_data(TensorData::new(obs.clone(), [4, 5]), &device);
        let mean = values(net.mean(x.clone()));
        let v = values(net.value(x));
        for r in 0..4 {
            let mut m = [0.0f32; 3];
            fast.mean(&obs[r * 5..(r + 1) * 5], &mut m);
            for k in 0..3 {
                assert!((m[k] - mean[r * 3 + k]).abs() < 1e-5, "{m:?} {mean:?}");
            }
            let fv = fast.value(&obs[r * 5..(r + 1) * 5]);
            assert!((fv - v[r]).abs() < 1e-5 * (1.0 + v[r].abs()));
        }
        assert_eq!(fast.log_std, vec![-0.3f32; 3]);
    }

    #[test]
    fn a_cap_on_the_log_std_keeps_the_parameter_and_its_gradient() {
        let device = Device::flex().autodiff();
        let net = ActorCritic::new(5, 3, &[8], -1.0, 9, &device);
        let id = net.log_std.id;
        let before = net.parameters();
        let capped = net.clone().cap_log_std(&[-2.0]);
        let some = net.clone().cap_log_std(&[-2.0, f64::INFINITY, -0.5]);
        assert_eq!(values(some.log_std.val().inner()), [-2.0f32, -1.0, -1.0]);
        assert_eq!(capped.log_std.id, id);
        assert_eq!(values(capped.log_std.val().inner()), vec![-2.0f32; 3]);
        // Only the log std changed (it comes last in the parameter list).
        let after = capped.parameters();
        assert_eq!(after[..after.len() - 3], before[..before.len() - 3]);
        // A cap above the std leaves it as it is.
        assert_eq!(
            values(net.clone().cap_log_std(&[0.0]).log_std.val().inner()),
            [-1.0f32; 3]
        );
        // The capped parameter still takes gradients.
        let obs = Tensor::<2>::from_data(TensorData::new(vec![0.5f32; 10], [2, 5]), &device);
        let act = Tensor::<2>::from_data(TensorData::new(vec![0.3f32; 6], [2, 3]), &device);
        let (logp, _) = capped.log_prob_entropy(obs, act);
        let grads = logp.sum().backward();
        let g = capped
            .log_std
            .val()
            .grad(&grads)
            .expect("a gradient for the log std");
        assert!(values(g).iter().all(|x| x.abs() > 0.0));
    }
}
