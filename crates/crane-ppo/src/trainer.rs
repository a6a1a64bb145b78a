//! The PPO trainer: rollouts of several environments stepped on threads, GAE, and the
//! clipped-objective update with Adam and global gradient-norm clipping.
//!
//! One iteration ([`Trainer::iterate`]) collects `n_steps` transitions (`n_steps / n_envs`
//! from each environment) with the current policy, then runs `n_epochs` passes of shuffled
//! minibatches over them. The policy's forward pass runs on the calling thread for all
//! environments at once; the environments are then stepped in `threads` chunks in
//! parallel. Every random draw comes from generators seeded from `PpoConfig::seed`, one per
//! environment for its action noise and its episode seeds, so a run does not depend on the
//! thread count or scheduling.

use std::collections::VecDeque;
use std::time::Instant;

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::{Bytes, Device, Tensor, TensorData};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::checkpoint::{Checkpoint, CheckpointMeta, FORMAT_VERSION, Progress, Provenance};
use crate::config::{Gradient, PpoConfig};
use crate::env::{EnvStep, PpoEnv};
use crate::error::PpoError;
use crate::grad::{Coefs, PlainNet, Rows};
use crate::layout::LayoutInfo;
use crate::loss::{GaeInput, clip_grad_norm, gae, ppo_loss};
use crate::model::{ActorCritic, FastNet, normal, values};
use crate::norm::{RewardScaler, RunningNorm};
use crate::policy::Policy;
use crate::resume::{
    RngState, RunState, SlotState, WindowEpisode, hex_f32, hex_f64, hex_u64, unhex_f32, unhex_f64,
    unhex_u64,
};

/// How many finished episodes the running statistics cover (SB3's `ep_rew_mean` window).
pub const STATS_WINDOW: usize = 100;

/// One finished training episode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpisodeStats {
    /// Sum of the environment's (unscaled) rewards.
    pub ret: f64,
    /// Steps taken.
    pub len: u32,
    /// Whether it ended in success.
    pub success: bool,
}

/// What one iteration did and measured.
#[derive(Debug, Clone, PartialEq)]
pub struct IterationStats {
    /// Environment steps done in total after this iteration.
    pub steps_done: u64,
    /// Episodes that ended during this iteration's rollout.
    pub episodes: Vec<EpisodeStats>,
    /// Mean return over the last [`STATS_WINDOW`] episodes (NaN before the first one ends).
    pub mean_return: f64,
    /// Success rate over the last [`STATS_WINDOW`] episodes (NaN before the first one ends).
    pub success_rate: f64,
    /// Mean episode length over the last [`STATS_WINDOW`] episodes.
    pub mean_episode_length: f64,
    /// Mean clipped-surrogate loss over the minibatches.
    pub policy_loss: f64,
    /// Mean value loss.
    pub value_loss: f64,
    /// Policy entropy after the update.
    pub entropy: f64,
    /// Mean approximate KL divergence between the rollout's and the updated policy.
    pub approx_kl: f64,
    /// Fraction of samples whose probability ratio was clipped.
    pub clip_fraction: f64,
    /// Explained variance of the returns by the rollout's values.
    pub explained_variance: f64,
    /// Mean global gradient norm before clipping.
    pub grad_norm: f64,
    /// Standard deviation of each action component after the update.
    pub action_std: Vec<f64>,
    /// Learning rate used.
    pub learning_rate: f64,
    /// Wall time of the rollout (s).
    pub rollout_s: f64,
    /// Of the rollout, the time stepping the environments (s); the rest is the policy's
    /// forward passes, the noise and the bookkeeping.
    pub env_s: f64,
    /// Wall time of the update (s).
    pub update_s: f64,
    /// Of the update, the time in the optimiser's steps (s); the rest is the loss's
    /// forward and backward passes and the minibatches' assembly.
    pub optim_s: f64,
}

/// One environment with its own seed stream and episode counters, and how its episode
/// in flight began (for an exact resume: [`crate::resume`]).
struct Slot<E> {
    env: E,
    seeds: ChaCha8Rng,
    ep_return: f64,
    ep_len: u32,
    /// The seed the episode in flight was reset with.
    reset_seed: u64,
    /// The curriculum stage in force at that reset (none for the episodes reset when the
    /// trainer was built, before a curriculum is applied).
    reset_stage: Option<u32>,
    /// The actions applied since the reset, as the environment received them.
    actions: Vec<f32>,
}

/// What stepping one environment produced.
#[derive(Debug, Clone, Copy, Default)]
struct SlotOut {
    step: EnvStep,
    /// The finished episode, when the step ended one (the env is then reset).
    finished: Option<EpisodeStats>,
}

/// The environments with their generators, the noise and shuffling generators, the
/// current observations and the statistics window: what a new run draws and a resumed run
/// restores.
struct Streams<E> {
    slots: Vec<Slot<E>>,
    noise: Vec<ChaCha8Rng>,
    shuffle: ChaCha8Rng,
    obs_raw: Vec<f32>,
    recent: VecDeque<EpisodeStats>,
}

/// The rollout storage, allocated once: time-major, index `t * n_envs + e`.
struct Buffer {
    obs: Vec<f32>,
    actions: Vec<f32>,
    logp: Vec<f32>,
    values: Vec<f32>,
    next_values: Vec<f32>,
    rewards: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    advantages: Vec<f32>,
    returns: Vec<f32>,
}

impl Buffer {
    fn new(len: usize, obs_dim: usize, act_dim: usize) -> Buffer {
        Buffer {
            obs: vec![0.0; len * obs_dim],
            actions: vec![0.0; len * act_dim],
            logp: vec![0.0; len],
            values: vec![0.0; len],
            next_values: vec![0.0; len],
            rewards: vec![0.0; len],
            terminated: vec![false; len],
            truncated: vec![false; len],
            advantages: vec![0.0; len],
            returns: vec![0.0; len],
        }
    }
}

/// The sampling side of the policy shared by the rollout's workers: the Gaussian's
/// standard deviation per action component.
struct Sampler {
    log_std: Vec<f64>,
    std: Vec<f64>,
    half_log_2pi: f64,
    stage: u32,
}

/// One environment's part of one rollout step: its normalised observation in, its action,
/// log-probability and value, and its next raw observation out.
struct EnvJob<'a, E> {
    slot: &'a mut Slot<E>,
    noise: &'a mut ChaCha8Rng,
    obs_n: &'a [f32],
    action: &'a mut [f32],
    logp: &'a mut f32,
    value: &'a mut f32,
    obs_raw: &'a mut [f32],
    final_obs: &'a mut [f32],
    out: &'a mut SlotOut,
}

impl<E: PpoEnv> EnvJob<'_, E> {
    /// Samples the action from the policy `net` and the environment's noise stream, steps
    /// the environment with it (clamped to [-1, 1]), and resets the environment when the
    /// step ended its episode (the final observation goes to `final_obs`). Returns the
    /// seconds spent stepping and resetting.
    fn run(self, net: &mut FastNet, p: &Sampler, mean: &mut [f32], env_action: &mut [f32]) -> f64 {
        net.mean(self.obs_n, mean);
        *self.value = net.value(self.obs_n);
        let mut lp = 0.0;
        for k in 0..mean.len() {
            let z = normal(self.noise);
            let u = f64::from(mean[k]) + p.std[k] * z;
            let u32_ = u as f32;
            let zz = (f64::from(u32_) - f64::from(mean[k])) / p.std[k];
            lp += -0.5 * zz * zz - p.log_std[k] - p.half_log_2pi;
            self.action[k] = u32_;
            env_action[k] = u32_.clamp(-1.0, 1.0);
        }
        *self.logp = lp as f32;
        let t0 = Instant::now();
        let slot = self.slot;
        let o = self.obs_raw;
        let step = slot.env.step(env_action, o);
        slot.actions.extend_from_slice(env_action);
        slot.ep_return += f64::from(step.reward);
        slot.ep_len += 1;
        let mut finished = None;
        if step.ended() {
            self.final_obs.copy_from_slice(o);
            finished = Some(EpisodeStats {
                ret: slot.ep_return,
                len: slot.ep_len,
                success: step.success,
            });
            slot.ep_return = 0.0;
            slot.ep_len = 0;
            let seed = slot.seeds.random::<u64>();
            slot.env.reset(seed, o);
            slot.reset_seed = seed;
            slot.reset_stage = Some(p.stage);
            slot.actions.clear();
        }
        *self.out = SlotOut { step, finished };
        t0.elapsed().as_secs_f64()
    }
}

/// Runs `jobs` on `threads` workers, each taking the next job left, so an environment
/// that is slow this step (a reset, many contacts) does not hold the others' worker
/// idle. Each job touches only its own environment and noise stream, so the results do
/// not depend on which worker ran it. Returns the wall time of the step split by the
/// first worker's own share of stepping against sampling.
fn run_jobs<E: PpoEnv>(
    jobs: Vec<EnvJob<'_, E>>,
    net: &FastNet,
    p: &Sampler,
    threads: usize,
) -> f64 {
    let act_dim = p.std.len();
    let t0 = Instant::now();
    let queue = std::sync::Mutex::new(jobs.into_iter());
    let work = || {
        let mut net = net.clone();
        let (mut mean, mut act) = (vec![0.0f32; act_dim], vec![0.0f32; act_dim]);
        let (mut env_s, start) = (0.0, Instant::now());
        loop {
            let job = queue.lock().ok().and_then(|mut q| q.next());
            let Some(job) = job else { break };
            env_s += job.run(&mut net, p, &mut mean, &mut act);
        }
        (env_s, start.elapsed().as_secs_f64())
    };
    let (env_s, busy_s) = if threads <= 1 {
        work()
    } else {
        std::thread::scope(|s| {
            let handles: Vec<_> = (1..threads).map(|_| s.spawn(work)).collect();
            let mine = work();
            for h in handles {
                // A worker that panicked re-raises here: the rollout cannot go on.
                if let Err(e) = h.join() {
                    std::panic::resume_unwind(e);
                }
            }
            mine
        })
    };
    let wall = t0.elapsed().as_secs_f64();
    if busy_s > 0.0 {
        wall * env_s / busy_s
    } else {
        0.0
    }
}

/// Derives a generator for stream `stream` of the run seeded `seed`, started at
/// iteration `iteration` (0 for a fresh run, the iteration count on a resume).
fn stream_rng(seed: u64, iteration: u64, stream: u64) -> ChaCha8Rng {
    // SplitMix64 of (seed, iteration): distinct runs and resumes get unrelated keys.
    let mut z = seed.wrapping_add(0x9E37_79B9_7F4A_7C15u64.wrapping_mul(iteration.wrapping_add(1)));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    let mut rng = ChaCha8Rng::seed_from_u64(z ^ (z >> 31));
    rng.set_stream(stream);
    rng
}

/// Seed streams of a run (so that each draw has its own generator).
const STREAM_INIT: u64 = 1;
const STREAM_SHUFFLE: u64 = 2;
const STREAM_NOISE: u64 = 1_000;
const STREAM_EPISODES: u64 = 1_000_000;

/// A PPO run over environments of type `E`.
pub struct Trainer<E: PpoEnv> {
    cfg: PpoConfig,
    layout: LayoutInfo,
    provenance: Provenance,
    slots: Vec<Slot<E>>,
    device: Device,
    model: ActorCritic,
    /// The moving average of the weights (`cfg.policy_average`), after the first update.
    averaged: Option<ActorCritic>,
    optim: ModuleOptimizer,
    obs_norm: RunningNorm,
    rew: Option<RewardScaler>,
    noise: Vec<ChaCha8Rng>,
    shuffle: ChaCha8Rng,
    obs_raw: Vec<f32>,
    obs_n: Vec<f32>,
    final_obs: Vec<f32>,
    outs: Vec<SlotOut>,
    buf: Buffer,
    obs_dim: usize,
    act_dim: usize,
    progress: Progress,
    recent: VecDeque<EpisodeStats>,
    /// The cap on the policy's log std, applied before every rollout (none: as learned).
    log_std_cap: Option<Vec<f64>>,
    /// Time stepping environments and in the optimiser during the current iteration.
    env_s: f64,
    optim_s: f64,
}

impl<E: PpoEnv> Trainer<E> {
    /// A run of `cfg` over `envs` (exactly `cfg.n_envs` of them, all of the same shape),
    /// whose observations follow `layout`. `provenance` describes the environment and the
    /// recipe for the checkpoints; it is stored, not interpreted.
    pub fn new(
        cfg: PpoConfig,
        envs: Vec<E>,
        layout: LayoutInfo,
        provenance: Provenance,
    ) -> Result<Trainer<E>, PpoError> {
        cfg.validate()?;
        let (obs_dim, act_dim) = check_envs(&cfg, &envs, &layout)?;
        let device = Device::flex().autodiff();
        let model = ActorCritic::new(
            obs_dim,
            act_dim,
            &cfg.hidden,
            cfg.init_log_std,
            stream_rng(cfg.seed, 0, STREAM_INIT).random(),
            &device,
        );
        let optim = AdamConfig::new().init();
        let floor = if cfg.input_floor {
            envs.first().map(PpoEnv::input_floor).unwrap_or_default()
        } else {
            Vec::new()
        };
        let obs_norm = RunningNorm::new(obs_dim, cfg.clip_obs).with_floor(floor);
        let rew = cfg
            .norm_reward
            .then(|| RewardScaler::new(cfg.n_envs, cfg.gamma, cfg.clip_obs));
        let progress = Progress::default();
        let streams = Self::fresh(&cfg, envs, obs_dim);
        Ok(Self::assemble(
            cfg, layout, provenance, streams, device, model, None, optim, obs_norm, rew, progress,
        ))
    }

    /// Continues the run saved in `ckpt` exactly where it stopped: the networks, the
    /// optimiser state, the normalisers, the progress, every generator's position and the
    /// statistics window are restored, and each of `envs` is brought back to its episode
    /// in flight by `prepare(env, stage)` (which must put the environment in the
    /// curriculum stage the episode was reset under; not called for an episode reset when
    /// the run was built, before any stage), a reset with the episode's seed and a replay
    /// of its actions; the observation reached must equal the saved one bit for
    /// bit. The caller then applies the current stage for the episodes to come.
    pub fn resume(
        ckpt: Checkpoint,
        envs: Vec<E>,
        prepare: &mut dyn FnMut(&mut E, u32),
    ) -> Result<Trainer<E>, PpoError> {
        let Checkpoint {
            meta,
            weights,
            optimizer,
            averaged,
            run_state,
        } = ckpt;
        let Some(state) = run_state else {
            return Err(PpoError::checkpoint(
                "the checkpoint holds no run state (it was written by an older version) and cannot resume a run",
            ));
        };
        let cfg = meta.config.clone();
        cfg.validate()?;
        let provenance = meta.provenance();
        let (obs_dim, act_dim) = check_envs(&cfg, &envs, &meta.layout)?;
        if obs_dim != meta.obs_norm.dim() || act_dim != meta.act_dim {
            return Err(PpoError::checkpoint(format!(
                "checkpoint is for {} observations and {} actions, the environments have {obs_dim} and {act_dim}",
                meta.obs_norm.dim(),
                meta.act_dim
            )));
        }
        if state.slots.len() != cfg.n_envs {
            return Err(PpoError::checkpoint(format!(
                "the run state has {} environments, the run {}",
                state.slots.len(),
                cfg.n_envs
            )));
        }
        let device = Device::flex().autodiff();
        let model = ActorCritic::from_bytes(obs_dim, act_dim, &cfg, weights, &device)?;
        let averaged = match (cfg.policy_average, averaged) {
            (Some(_), Some(bytes)) => Some(ActorCritic::from_bytes(
                obs_dim,
                act_dim,
                &cfg,
                bytes,
                &Device::flex(),
            )?),
            (Some(_), None) if meta.progress.iterations > 0 => {
                return Err(PpoError::checkpoint(
                    "the run averages its weights (policy_average) but the checkpoint holds no averaged weights",
                ));
            }
            _ => None,
        };
        let mut optim = AdamConfig::new().init();
        if let Some(bytes) = optimizer {
            optim = optim
                .from_bytes(Bytes::from_bytes_vec(bytes))
                .map_err(|e| PpoError::codec("optimizer state", e))?;
        }
        let rew = match (cfg.norm_reward, meta.reward_scaler) {
            (true, Some(r)) if r.returns.len() == cfg.n_envs => Some(r),
            (true, _) => {
                return Err(PpoError::checkpoint(
                    "the run scales its rewards but the checkpoint holds no reward scaler for its environments",
                ));
            }
            (false, _) => None,
        };
        // Each episode in flight: reset as it was, its actions replayed.
        let mut slots = Vec::with_capacity(envs.len());
        let mut noise = Vec::with_capacity(envs.len());
        let mut obs_raw = vec![0.0f32; cfg.n_envs * obs_dim];
        for (e, (mut env, st)) in envs.into_iter().zip(&state.slots).enumerate() {
            let o = &mut obs_raw[e * obs_dim..(e + 1) * obs_dim];
            let reset_seed = unhex_u64(&st.reset_seed)?;
            if let Some(stage) = st.reset_stage {
                prepare(&mut env, stage);
            }
            env.reset(reset_seed, o);
            let actions = unhex_f32(&st.actions)?;
            if !actions.len().is_multiple_of(act_dim) {
                return Err(PpoError::checkpoint(format!(
                    "environment {e}: the replayed actions are not whole steps"
                )));
            }
            for (k, a) in actions.chunks_exact(act_dim).enumerate() {
                if env.step(a, o).ended() {
                    return Err(PpoError::checkpoint(format!(
                        "environment {e}: the replayed episode ended at step {}, before the checkpoint",
                        k + 1
                    )));
                }
            }
            let saved = unhex_f32(&st.obs)?;
            let same = saved.len() == o.len()
                && saved
                    .iter()
                    .zip(o.iter())
                    .all(|(x, y)| x.to_bits() == y.to_bits());
            if !same {
                return Err(PpoError::checkpoint(format!(
                    "environment {e}: the replayed episode does not arrive at the saved observation (a checkpoint of another build of the simulation?)"
                )));
            }
            noise.push(st.noise.rng()?);
            slots.push(Slot {
                env,
                seeds: st.seeds.rng()?,
                ep_return: unhex_f64(&st.ep_return)?,
                ep_len: st.ep_len,
                reset_seed,
                reset_stage: st.reset_stage,
                actions,
            });
        }
        let mut recent = VecDeque::with_capacity(STATS_WINDOW);
        for w in &state.recent {
            recent.push_back(EpisodeStats {
                ret: unhex_f64(&w.ret)?,
                len: w.len,
                success: w.success,
            });
        }
        let streams = Streams {
            slots,
            noise,
            shuffle: state.shuffle.rng()?,
            obs_raw,
            recent,
        };
        Ok(Self::assemble(
            cfg,
            meta.layout,
            provenance,
            streams,
            device,
            model,
            averaged,
            optim,
            meta.obs_norm,
            rew,
            meta.progress,
        ))
    }

    /// The generators, environments and statistics of a new run: each environment reset
    /// with the first seed of its stream.
    fn fresh(cfg: &PpoConfig, envs: Vec<E>, obs_dim: usize) -> Streams<E> {
        let n = cfg.n_envs;
        let mut obs_raw = vec![0.0; n * obs_dim];
        let slots: Vec<Slot<E>> = envs
            .into_iter()
            .enumerate()
            .map(|(e, mut env)| {
                let mut seeds = stream_rng(cfg.seed, 0, STREAM_EPISODES + e as u64);
                let reset_seed = seeds.random::<u64>();
                env.reset(reset_seed, &mut obs_raw[e * obs_dim..(e + 1) * obs_dim]);
                Slot {
                    env,
                    seeds,
                    ep_return: 0.0,
                    ep_len: 0,
                    reset_seed,
                    reset_stage: None,
                    actions: Vec::new(),
                }
            })
            .collect();
        Streams {
            slots,
            noise: (0..n)
                .map(|e| stream_rng(cfg.seed, 0, STREAM_NOISE + e as u64))
                .collect(),
            shuffle: stream_rng(cfg.seed, 0, STREAM_SHUFFLE),
            obs_raw,
            recent: VecDeque::with_capacity(STATS_WINDOW),
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn assemble(
        cfg: PpoConfig,
        layout: LayoutInfo,
        provenance: Provenance,
        streams: Streams<E>,
        device: Device,
        model: ActorCritic,
        averaged: Option<ActorCritic>,
        optim: ModuleOptimizer,
        obs_norm: RunningNorm,
        rew: Option<RewardScaler>,
        progress: Progress,
    ) -> Trainer<E> {
        let n = cfg.n_envs;
        let obs_dim = layout.len;
        let act_dim = model.act_dim();
        let Streams {
            slots,
            noise,
            shuffle,
            obs_raw,
            recent,
        } = streams;
        let mut obs_norm = obs_norm;
        if progress.steps_done == 0 {
            obs_norm.update(&obs_raw);
        }
        let obs_n = obs_norm.normalize(&obs_raw);
        let len = cfg.n_steps;
        Trainer {
            layout,
            provenance,
            slots,
            device,
            model,
            averaged,
            optim,
            obs_norm,
            rew,
            noise,
            shuffle,
            obs_n,
            final_obs: vec![0.0; n * obs_dim],
            outs: vec![SlotOut::default(); n],
            buf: Buffer::new(len, obs_dim, act_dim),
            obs_raw,
            obs_dim,
            act_dim,
            progress,
            recent,
            log_std_cap: None,
            env_s: 0.0,
            optim_s: 0.0,
            cfg,
        }
    }

    /// The run state of this trainer for a checkpoint (the curriculum's part left
    /// empty: the caller fills it).
    pub fn run_state(&self) -> RunState {
        let d = self.obs_dim;
        RunState {
            slots: self
                .slots
                .iter()
                .zip(&self.noise)
                .enumerate()
                .map(|(e, (s, noise))| SlotState {
                    reset_seed: hex_u64(s.reset_seed),
                    reset_stage: s.reset_stage,
                    actions: hex_f32(&s.actions),
                    obs: hex_f32(&self.obs_raw[e * d..(e + 1) * d]),
                    ep_return: hex_f64(s.ep_return),
                    ep_len: s.ep_len,
                    seeds: RngState::of(&s.seeds),
                    noise: RngState::of(noise),
                })
                .collect(),
            shuffle: RngState::of(&self.shuffle),
            recent: self
                .recent
                .iter()
                .map(|e| WindowEpisode {
                    ret: hex_f64(e.ret),
                    len: e.len,
                    success: e.success,
                })
                .collect(),
            stage_window: Vec::new(),
            stage_start: 0,
            stages: Vec::new(),
        }
    }

    /// The configuration.
    pub fn config(&self) -> &PpoConfig {
        &self.cfg
    }

    /// Environment steps done so far (over all environments).
    pub fn steps_done(&self) -> u64 {
        self.progress.steps_done
    }

    /// The environments (for inspection).
    pub fn envs(&self) -> impl Iterator<Item = &E> {
        self.slots.iter().map(|s| &s.env)
    }

    /// The environments, to change them between iterations (a curriculum).
    pub fn envs_mut(&mut self) -> impl Iterator<Item = &mut E> {
        self.slots.iter_mut().map(|s| &mut s.env)
    }

    /// The curriculum stage recorded in the progress (kept in checkpoints).
    pub fn stage(&self) -> u32 {
        self.progress.stage
    }

    /// Records the curriculum stage.
    pub fn set_stage(&mut self, stage: u32) {
        self.progress.stage = stage;
    }

    /// Holds the policy's log std at most `cap` (one value for every action component or
    /// one per component, see [`ActorCritic::cap_log_std`]) before every rollout from the
    /// next on (none: as learned). A curriculum stage's setting: it is not kept in
    /// checkpoints, the stage is, and a resumed run sets it again.
    pub fn set_log_std_cap(&mut self, cap: Option<&[f64]>) {
        self.log_std_cap = cap.map(<[f64]>::to_vec);
    }

    /// Collects one rollout and updates the networks on it. `total_steps` is the run's
    /// length, for learning-rate annealing.
    pub fn iterate(&mut self, total_steps: u64) -> Result<IterationStats, PpoError> {
        let lr = if self.cfg.anneal_lr && total_steps > 0 {
            let frac = 1.0 - self.progress.steps_done as f64 / total_steps as f64;
            self.cfg.learning_rate * frac.max(0.0)
        } else {
            self.cfg.learning_rate
        };
        if let Some(cap) = &self.log_std_cap {
            self.model = self.model.clone().cap_log_std(cap);
        }
        self.env_s = 0.0;
        self.optim_s = 0.0;
        let t0 = Instant::now();
        let episodes = self.rollout()?;
        let rollout_s = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let upd = self.update(lr)?;
        if let Some(decay) = self.cfg.policy_average {
            let now = self.model.valid();
            self.averaged = Some(match self.averaged.take() {
                Some(avg) => avg.blend(&now, decay),
                None => now,
            });
        }
        let update_s = t1.elapsed().as_secs_f64();
        self.progress.steps_done += self.cfg.n_steps as u64;
        self.progress.iterations += 1;
        self.progress.episodes += episodes.len() as u64;
        for ep in &episodes {
            if self.recent.len() == STATS_WINDOW {
                self.recent.pop_front();
            }
            self.recent.push_back(*ep);
        }
        let k = self.recent.len() as f64;
        let (mean_return, success_rate, mean_episode_length) = if self.recent.is_empty() {
            (f64::NAN, f64::NAN, f64::NAN)
        } else {
            (
                self.recent.iter().map(|e| e.ret).sum::<f64>() / k,
                self.recent.iter().filter(|e| e.success).count() as f64 / k,
                self.recent.iter().map(|e| f64::from(e.len)).sum::<f64>() / k,
            )
        };
        let action_std = values(self.model.log_std.val().inner())
            .iter()
            .map(|l| f64::from(*l).exp())
            .collect();
        Ok(IterationStats {
            steps_done: self.progress.steps_done,
            episodes,
            mean_return,
            success_rate,
            mean_episode_length,
            policy_loss: upd.policy_loss,
            value_loss: upd.value_loss,
            entropy: upd.entropy,
            approx_kl: upd.approx_kl,
            clip_fraction: upd.clip_fraction,
            explained_variance: upd.explained_variance,
            grad_norm: upd.grad_norm,
            action_std,
            learning_rate: lr,
            rollout_s,
            env_s: self.env_s,
            update_s,
            optim_s: self.optim_s,
        })
    }

    fn rollout(&mut self) -> Result<Vec<EpisodeStats>, PpoError> {
        let n = self.cfg.n_envs;
        let (d, a) = (self.obs_dim, self.act_dim);
        let steps = self.cfg.steps_per_env();
        // The rollout's forward passes run on a plain copy of the weights.
        let mut net = FastNet::new(&self.model);
        let log_std: Vec<f64> = net.log_std.iter().map(|&l| f64::from(l)).collect();
        let sampler = Sampler {
            std: log_std.iter().map(|l| l.exp()).collect(),
            log_std,
            half_log_2pi: 0.5 * std::f64::consts::TAU.ln(),
            stage: self.progress.stage,
        };
        let mut raw_rewards = vec![0.0f32; n];
        let mut ended = vec![false; n];
        let mut finished = Vec::new();
        let threads = self.cfg.threads.min(n);
        for t in 0..steps {
            let base = t * n;
            self.buf.obs[base * d..(base + n) * d].copy_from_slice(&self.obs_n);
            let jobs: Vec<EnvJob<'_, E>> = self
                .slots
                .iter_mut()
                .zip(self.noise.iter_mut())
                .zip(self.obs_n.chunks(d))
                .zip(self.buf.actions[base * a..(base + n) * a].chunks_mut(a))
                .zip(self.buf.logp[base..base + n].iter_mut())
                .zip(self.buf.values[base..base + n].iter_mut())
                .zip(self.obs_raw.chunks_mut(d))
                .zip(self.final_obs.chunks_mut(d))
                .zip(self.outs.iter_mut())
                .map(
                    |(
                        (((((((slot, noise), obs_n), action), logp), value), obs_raw), final_obs),
                        out,
                    )| {
                        EnvJob {
                            slot,
                            noise,
                            obs_n,
                            action,
                            logp,
                            value,
                            obs_raw,
                            final_obs,
                            out,
                        }
                    },
                )
                .collect();
            self.env_s += run_jobs(jobs, &net, &sampler, threads);
            if self.obs_raw.iter().any(|x| !x.is_finite()) {
                return Err(PpoError::NonFinite {
                    what: "observation",
                });
            }
            for e in 0..n {
                let out = self.outs[e];
                let i = base + e;
                raw_rewards[e] = out.step.reward;
                ended[e] = out.step.ended();
                self.buf.terminated[i] = out.step.terminated;
                self.buf.truncated[i] = out.step.truncated && !out.step.terminated;
                if let Some(ep) = out.finished {
                    finished.push(ep);
                }
            }
            if raw_rewards.iter().any(|r| !r.is_finite()) {
                return Err(PpoError::NonFinite { what: "reward" });
            }
            if let Some(r) = &mut self.rew {
                r.scale(&mut raw_rewards, &ended);
            }
            self.buf.rewards[base..base + n].copy_from_slice(&raw_rewards);
            // The normaliser sees each new observation once, in environment order.
            self.obs_norm.update(&self.obs_raw);
            self.obs_norm.normalize_into(&self.obs_raw, &mut self.obs_n);
            for e in 0..n {
                if self.buf.truncated[base + e] {
                    let x = self.obs_norm.normalize(&self.final_obs[e * d..(e + 1) * d]);
                    self.buf.next_values[base + e] = net.value(&x);
                }
            }
        }
        let last: Vec<f32> = (0..n)
            .map(|e| net.value(&self.obs_n[e * d..(e + 1) * d]))
            .collect();
        for t in 0..steps {
            for (e, &last_e) in last.iter().enumerate() {
                let i = t * n + e;
                if self.buf.truncated[i] {
                    continue;
                }
                self.buf.next_values[i] = if self.buf.terminated[i] {
                    0.0
                } else if t + 1 < steps {
                    self.buf.values[i + n]
                } else {
                    last_e
                };
            }
        }
        let input = GaeInput {
            n_envs: n,
            rewards: &self.buf.rewards,
            values: &self.buf.values,
            next_values: &self.buf.next_values,
            terminated: &self.buf.terminated,
            truncated: &self.buf.truncated,
        };
        gae(
            &input,
            self.cfg.gamma,
            self.cfg.gae_lambda,
            &mut self.buf.advantages,
            &mut self.buf.returns,
        );
        Ok(finished)
    }

    fn update(&mut self, lr: f64) -> Result<UpdateStats, PpoError> {
        let len = self.cfg.n_steps;
        let (d, a) = (self.obs_dim, self.act_dim);
        let mb = self.cfg.minibatch_size;
        let mut idx: Vec<usize> = (0..len).collect();
        let mut sums = UpdateStats::default();
        let mut batches = 0usize;
        let mut obs = Vec::with_capacity(mb * d);
        let mut act = Vec::with_capacity(mb * a);
        let mut old_logp = Vec::with_capacity(mb);
        let mut adv = Vec::with_capacity(mb);
        let mut ret = Vec::with_capacity(mb);
        'epochs: for _ in 0..self.cfg.n_epochs {
            for i in (1..len).rev() {
                let j = self.shuffle.random_range(0..=i);
                idx.swap(i, j);
            }
            let mut epoch_kl = 0.0;
            let mut epoch_batches = 0;
            for batch in idx.chunks(mb) {
                obs.clear();
                act.clear();
                old_logp.clear();
                adv.clear();
                ret.clear();
                for &i in batch {
                    obs.extend_from_slice(&self.buf.obs[i * d..(i + 1) * d]);
                    act.extend_from_slice(&self.buf.actions[i * a..(i + 1) * a]);
                    old_logp.push(self.buf.logp[i]);
                    adv.push(self.buf.advantages[i]);
                    ret.push(self.buf.returns[i]);
                }
                if self.cfg.norm_adv && batch.len() > 1 {
                    normalize_in_place(&mut adv);
                }
                let minibatch = Minibatch {
                    obs: &obs,
                    actions: &act,
                    old_logp: &old_logp,
                    advantages: &adv,
                    returns: &ret,
                };
                let s = self.learn(&minibatch, lr)?;
                sums.policy_loss += s.policy_loss;
                sums.value_loss += s.value_loss;
                sums.approx_kl += s.approx_kl;
                sums.clip_fraction += s.clip_fraction;
                sums.grad_norm += s.grad_norm;
                sums.entropy = s.entropy;
                batches += 1;
                epoch_kl += s.approx_kl;
                epoch_batches += 1;
            }
            if let Some(kl) = self.cfg.target_kl
                && epoch_kl / f64::from(epoch_batches) > kl
            {
                break 'epochs;
            }
        }
        let b = batches.max(1) as f64;
        sums.policy_loss /= b;
        sums.value_loss /= b;
        sums.approx_kl /= b;
        sums.clip_fraction /= b;
        sums.grad_norm /= b;
        sums.explained_variance = explained_variance(&self.buf.values, &self.buf.returns);
        Ok(sums)
    }

    /// One gradient step on a minibatch (advantages already normalised as wanted), its
    /// gradient computed as `cfg.gradient` says.
    pub fn learn(&mut self, mb: &Minibatch<'_>, lr: f64) -> Result<UpdateStats, PpoError> {
        let rows = mb.old_logp.len();
        let (d, a) = (self.obs_dim, self.act_dim);
        if mb.obs.len() != rows * d
            || mb.actions.len() != rows * a
            || mb.advantages.len() != rows
            || mb.returns.len() != rows
        {
            return Err(PpoError::Config {
                field: "minibatch".into(),
                problem: "inconsistent lengths".into(),
            });
        }
        if self.cfg.gradient == Gradient::Plain {
            return self.learn_plain(mb, lr);
        }
        let dev = &self.device;
        let obs = Tensor::<2>::from_data(TensorData::new(mb.obs.to_vec(), [rows, d]), dev);
        let act = Tensor::<2>::from_data(TensorData::new(mb.actions.to_vec(), [rows, a]), dev);
        let old = Tensor::<1>::from_data(TensorData::new(mb.old_logp.to_vec(), [rows]), dev);
        let adv = Tensor::<1>::from_data(TensorData::new(mb.advantages.to_vec(), [rows]), dev);
        let ret = Tensor::<1>::from_data(TensorData::new(mb.returns.to_vec(), [rows]), dev);
        let (logp, entropy) = self.model.log_prob_entropy(obs.clone(), act);
        let v = self.model.value(obs);
        let new_logp = values(logp.clone().inner());
        let loss = ppo_loss(
            logp,
            old,
            adv,
            v,
            ret,
            entropy,
            self.cfg.clip_coef,
            self.cfg.vf_coef,
            self.cfg.ent_coef,
        );
        let policy_loss = f64::from(values(loss.policy.clone().inner())[0]);
        let value_loss = f64::from(values(loss.value.clone().inner())[0]);
        let entropy = f64::from(values(loss.entropy.clone().inner())[0]);
        if !(policy_loss.is_finite() && value_loss.is_finite()) {
            return Err(PpoError::Diverged {
                policy_loss,
                value_loss,
            });
        }
        let grads = loss.total.backward();
        let mut grads = GradientsParams::from_grads(grads, &self.model);
        let grad_norm = clip_grad_norm(&self.model, &mut grads, self.cfg.max_grad_norm);
        let to = Instant::now();
        self.model = self.optim.step(lr, self.model.clone(), grads);
        self.optim_s += to.elapsed().as_secs_f64();
        let mut kl = 0.0;
        let mut clipped = 0usize;
        for (n, o) in new_logp.iter().zip(mb.old_logp) {
            let lr_ = f64::from(n - o);
            kl += lr_.exp_m1() - lr_;
            if (lr_.exp() - 1.0).abs() > self.cfg.clip_coef {
                clipped += 1;
            }
        }
        Ok(UpdateStats {
            policy_loss,
            value_loss,
            entropy,
            approx_kl: kl / rows as f64,
            clip_fraction: clipped as f64 / rows as f64,
            grad_norm,
            explained_variance: f64::NAN,
        })
    }

    /// [`Trainer::learn`] with the gradient of [`crate::grad`].
    fn learn_plain(&mut self, mb: &Minibatch<'_>, lr: f64) -> Result<UpdateStats, PpoError> {
        let rows = mb.old_logp.len();
        let coefs = Coefs {
            clip: self.cfg.clip_coef,
            vf: self.cfg.vf_coef,
            ent: self.cfg.ent_coef,
        };
        let batch = Rows {
            obs: mb.obs,
            actions: mb.actions,
            old_logp: mb.old_logp,
            advantages: mb.advantages,
            returns: mb.returns,
        };
        let lg = PlainNet::new(&self.model).loss_grad(&batch, coefs, self.cfg.threads);
        if !(lg.policy.is_finite() && lg.value.is_finite()) {
            return Err(PpoError::Diverged {
                policy_loss: lg.policy,
                value_loss: lg.value,
            });
        }
        let mut grad = lg.grad;
        let grad_norm = grad
            .iter()
            .map(|&g| f64::from(g) * f64::from(g))
            .sum::<f64>()
            .sqrt();
        let coef = self.cfg.max_grad_norm / (grad_norm + 1e-6);
        if coef < 1.0 {
            let f = coef as f32;
            for g in &mut grad {
                *g *= f;
            }
        }
        let grads = plain_grads(&self.model, &grad);
        let to = Instant::now();
        self.model = self.optim.step(lr, self.model.clone(), grads);
        self.optim_s += to.elapsed().as_secs_f64();
        let mut kl = 0.0;
        let mut clipped = 0usize;
        for (n, o) in lg.new_logp.iter().zip(mb.old_logp) {
            let lr_ = f64::from(n - o);
            kl += lr_.exp_m1() - lr_;
            if (lr_.exp() - 1.0).abs() > self.cfg.clip_coef {
                clipped += 1;
            }
        }
        Ok(UpdateStats {
            policy_loss: lg.policy,
            value_loss: lg.value,
            entropy: lg.entropy,
            approx_kl: kl / rows as f64,
            clip_fraction: clipped as f64 / rows as f64,
            grad_norm,
            explained_variance: f64::NAN,
        })
    }

    /// Log-probabilities of raw `actions` (row after row) at normalised observations `obs`
    /// under the current policy.
    pub fn log_prob(&self, obs: &[f32], actions: &[f32]) -> Vec<f32> {
        let rows = obs.len() / self.obs_dim;
        let net = self.model.valid();
        let dev = self.device.clone().without_autodiff();
        let o = Tensor::<2>::from_data(TensorData::new(obs.to_vec(), [rows, self.obs_dim]), &dev);
        let a = Tensor::<2>::from_data(
            TensorData::new(actions.to_vec(), [rows, self.act_dim]),
            &dev,
        );
        values(net.log_prob_entropy(o, a).0)
    }

    /// The network being trained.
    pub fn model(&self) -> &ActorCritic {
        &self.model
    }

    /// The moving average of the weights, when the run keeps one and has updated once.
    pub fn averaged(&self) -> Option<&ActorCritic> {
        self.averaged.as_ref()
    }

    /// The current policy for acting (a copy without autodiff, with the normaliser): the
    /// averaged weights when the run keeps them, else the weights.
    pub fn policy(&self) -> Policy {
        Policy::new(
            self.averaged.clone().unwrap_or_else(|| self.model.valid()),
            self.obs_norm.clone(),
            self.layout.clone(),
            self.cfg.clone(),
            self.provenance.clone(),
        )
    }

    /// Everything needed to act with the policy and to resume training.
    pub fn checkpoint(&self) -> Result<Checkpoint, PpoError> {
        let weights = self.model.valid().to_bytes()?;
        let optimizer = canonical_record(
            self.optim
                .into_bytes()
                .map_err(|e| PpoError::codec("optimizer state", e))?,
        )?;
        Ok(Checkpoint {
            meta: CheckpointMeta {
                format_version: FORMAT_VERSION,
                layout: self.layout.clone(),
                act_dim: self.act_dim,
                config: self.cfg.clone(),
                obs_norm: self.obs_norm.clone(),
                reward_scaler: self.rew.clone(),
                progress: self.progress.clone(),
                env: self.provenance.env.clone(),
                recipe: self.provenance.recipe.clone(),
            },
            weights,
            optimizer: Some(optimizer),
            averaged: self
                .averaged
                .clone()
                .map(ActorCritic::to_bytes)
                .transpose()?,
            run_state: Some(self.run_state()),
        })
    }
}

/// A burnpack buffer with its tensors in name order (burn writes the optimiser's in
/// hash-map order, so two identical runs would write different bytes).
fn canonical_record(bytes: Bytes) -> Result<Vec<u8>, PpoError> {
    let err = |e: burn_pack::Error| PpoError::codec("optimizer state", e);
    let reader = burn_pack::Reader::from_bytes(bytes).map_err(err)?;
    let scalars = reader.scalars().clone();
    let metadata = reader.metadata().clone();
    let mut parts = reader
        .into_tensors()
        .map_err(err)?
        .into_iter()
        .map(burn_pack::Tensor::into_parts)
        .collect::<Result<Vec<_>, _>>()
        .map_err(err)?;
    parts.sort_by(|a, b| a.0.cmp(&b.0));
    let tensors = parts
        .into_iter()
        .map(|(name, dtype, shape, id, data)| burn_pack::Tensor::new(name, dtype, shape, id, data))
        .collect();
    let mut writer = burn_pack::Writer::new(tensors);
    for (k, v) in &scalars {
        writer = writer.with_scalar(k, *v);
    }
    for (k, v) in &metadata {
        writer = writer.with_metadata(k, v);
    }
    Ok(writer.into_bytes().map_err(err)?.to_vec())
}

fn check_envs<E: PpoEnv>(
    cfg: &PpoConfig,
    envs: &[E],
    layout: &LayoutInfo,
) -> Result<(usize, usize), PpoError> {
    if envs.len() != cfg.n_envs {
        return Err(PpoError::Config {
            field: "n_envs".into(),
            problem: format!(
                "{} environments given for n_envs = {}",
                envs.len(),
                cfg.n_envs
            ),
        });
    }
    let obs_dim = envs[0].obs_dim();
    let act_dim = envs[0].act_dim();
    if envs
        .iter()
        .any(|e| e.obs_dim() != obs_dim || e.act_dim() != act_dim)
    {
        return Err(PpoError::EnvShapes);
    }
    if obs_dim != layout.len {
        return Err(PpoError::ObsLength {
            given: obs_dim,
            layout: layout.name.clone(),
            expected: layout.len,
        });
    }
    if act_dim == 0 {
        return Err(PpoError::NoActions);
    }
    Ok((obs_dim, act_dim))
}

/// A flat gradient in the order of [`ActorCritic::parameters`] as burn's gradients of
/// `model`'s parameters.
fn plain_grads(model: &ActorCritic, flat: &[f32]) -> GradientsParams {
    struct Register<'a> {
        flat: &'a [f32],
        at: usize,
        out: GradientsParams,
        device: Device,
    }
    impl burn::module::ModuleVisitor for Register<'_> {
        fn visit_float<const D: usize>(&mut self, p: &burn::module::Param<Tensor<D>>) {
            let shape = p.val().shape();
            let n = shape.num_elements();
            let v = self.flat[self.at..self.at + n].to_vec();
            let t = Tensor::<D>::from_data(TensorData::new(v, shape), &self.device);
            self.out.register(p.id, t);
            self.at += n;
        }
    }
    let mut r = Register {
        flat,
        at: 0,
        out: GradientsParams::new(),
        device: Device::flex(),
    };
    burn::module::Module::visit(model, &mut r);
    debug_assert_eq!(r.at, flat.len(), "a gradient of another network's shape");
    r.out
}

/// One minibatch for [`Trainer::learn`], row after row.
#[derive(Debug, Clone, Copy)]
pub struct Minibatch<'a> {
    /// Normalised observations `[rows * obs_dim]`.
    pub obs: &'a [f32],
    /// Raw (unclipped) actions `[rows * act_dim]`.
    pub actions: &'a [f32],
    /// Log-probabilities of the actions under the rollout policy.
    pub old_logp: &'a [f32],
    /// Advantages.
    pub advantages: &'a [f32],
    /// Value targets.
    pub returns: &'a [f32],
}

/// What an update measured (means over its minibatches).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct UpdateStats {
    /// Clipped-surrogate loss.
    pub policy_loss: f64,
    /// Value loss.
    pub value_loss: f64,
    /// Policy entropy.
    pub entropy: f64,
    /// Approximate KL divergence, `mean((r - 1) - ln r)`.
    pub approx_kl: f64,
    /// Fraction of clipped ratios.
    pub clip_fraction: f64,
    /// Global gradient norm before clipping.
    pub grad_norm: f64,
    /// Explained variance of the returns by the values (NaN for one minibatch).
    pub explained_variance: f64,
}

fn normalize_in_place(x: &mut [f32]) {
    let n = x.len() as f64;
    let mean = x.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
    // Unbiased, as torch's `std()` used by SB3 and CleanRL.
    let var = x
        .iter()
        .map(|&v| (f64::from(v) - mean).powi(2))
        .sum::<f64>()
        / (n - 1.0);
    let std = var.sqrt() + 1e-8;
    for v in x.iter_mut() {
        *v = ((f64::from(*v) - mean) / std) as f32;
    }
}

/// `1 - Var(returns - values) / Var(returns)`.
pub fn explained_variance(values: &[f32], returns: &[f32]) -> f64 {
    let n = returns.len() as f64;
    let mean = |it: &mut dyn Iterator<Item = f64>| it.sum::<f64>() / n;
    let mr = mean(&mut returns.iter().map(|&r| f64::from(r)));
    let vr = mean(&mut returns.iter().map(|&r| (f64::from(r) - mr).powi(2)));
    let diff: Vec<f64> = returns
        .iter()
        .zip(values)
        .map(|(&r, &v)| f64::from(r) - f64::from(v))
        .collect();
    let md = diff.iter().sum::<f64>() / n;
    let vd = diff.iter().map(|x| (x - md).powi(2)).sum::<f64>() / n;
    if vr == 0.0 { f64::NAN } else { 1.0 - vd / vr }
}

impl ActorCritic {
    /// The weights as burnpack bytes.
    pub fn to_bytes(self) -> Result<Vec<u8>, PpoError> {
        let bytes = self
            .into_record()
            .into_bytes()
            .map_err(|e| PpoError::codec("weights", e))?;
        Ok(bytes.to_vec())
    }

    /// A network of `cfg`'s shape for `obs_dim` inputs and `act_dim` actions on `device`,
    /// with the weights read from burnpack `bytes`.
    pub fn from_bytes(
        obs_dim: usize,
        act_dim: usize,
        cfg: &PpoConfig,
        bytes: Vec<u8>,
        device: &Device,
    ) -> Result<ActorCritic, PpoError> {
        ActorCritic::new(obs_dim, act_dim, &cfg.hidden, cfg.init_log_std, 0, device)
            .load_bytes(bytes)
    }

    /// This network with the weights read from burnpack `bytes` (shapes must match).
    pub fn load_bytes(self, bytes: Vec<u8>) -> Result<ActorCritic, PpoError> {
        let record = burn::store::ModuleRecord::from_bytes(Bytes::from_bytes_vec(bytes))
            .map_err(|e| PpoError::codec("weights", e))?;
        self.try_load_record(record)
            .map_err(|e| PpoError::codec("weights", e))
    }
}
