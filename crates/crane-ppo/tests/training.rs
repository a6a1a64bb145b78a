//! Training behaviour: PPO learns the point-mass task, a flipped gradient would not,
//! checkpoints round-trip bit for bit and refuse the wrong layout or version, and a seed
//! fixes the learning curve.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crane_core::{Action, Controller, Outcome, Scenario, Task};
use crane_ppo::{
    Checkpoint, CraneEnv, LayoutInfo, ObsLayout, PointMass, Policy, PpoConfig, PpoController,
    PpoEnv, PpoError, Provenance, Recipe, RunOptions, TrainedTask, Trainer, train,
};

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("crane-ppo-test-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn point_layout() -> LayoutInfo {
    LayoutInfo {
        name: "point_mass".into(),
        len: 4,
    }
}

fn toy_config(seed: u64, threads: usize) -> PpoConfig {
    PpoConfig {
        seed,
        n_envs: 8,
        n_steps: 1024,
        n_epochs: 10,
        minibatch_size: 64,
        threads,
        ..PpoConfig::default()
    }
}

fn toy_trainer(cfg: PpoConfig) -> Trainer<PointMass> {
    let envs = vec![PointMass::default(); cfg.n_envs];
    Trainer::new(cfg, envs, point_layout(), Provenance::default()).unwrap()
}

/// Deterministic success rate of `policy` on 100 seeded point-mass episodes.
fn eval_success(policy: &mut Policy) -> f64 {
    let mut wins = 0;
    for seed in 0..100u64 {
        let mut env = PointMass::default();
        let mut obs = [0.0f32; 4];
        env.reset(1_000_000 + seed, &mut obs);
        loop {
            let a = policy.act(&obs).unwrap();
            let st = env.step(&a, &mut obs);
            if st.ended() {
                wins += usize::from(st.success);
                break;
            }
        }
    }
    wins as f64 / 100.0
}

/// The same 100 episodes under uniformly random actions, for comparison.
fn random_success() -> f64 {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let mut wins = 0;
    for seed in 0..100u64 {
        let mut env = PointMass::default();
        let mut obs = [0.0f32; 4];
        env.reset(1_000_000 + seed, &mut obs);
        loop {
            let a = [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)];
            let st = env.step(&a, &mut obs);
            if st.ended() {
                wins += usize::from(st.success);
                break;
            }
        }
    }
    wins as f64 / 100.0
}

/// 40 iterations of 1024 steps (41k steps): the deterministic policy reaches at least
/// 90 % of 100 held-out targets, where random actions reach under 20 %.
#[test]
fn ppo_learns_the_point_mass_task() {
    let mut t = toy_trainer(toy_config(1, 2));
    let mut first = None;
    let mut last = None;
    for _ in 0..40 {
        let it = t.iterate(40 * 1024).unwrap();
        if first.is_none() && it.mean_return.is_finite() {
            first = Some(it.mean_return);
        }
        last = Some(it);
    }
    let last = last.unwrap();
    let rnd = random_success();
    let learned = eval_success(&mut t.policy());
    assert!(rnd < 0.2, "random actions succeed {rnd}");
    assert!(learned >= 0.9, "learned policy succeeds only {learned}");
    assert!(last.mean_return > first.unwrap(), "return did not improve");
    assert!(
        last.success_rate > 0.8,
        "training success {}",
        last.success_rate
    );
}

/// The plain gradient learns the toy task as burn's does, and its runs are the same bit
/// for bit on 1 and 3 threads (its minibatch shards are fixed, summed in order).
#[test]
fn the_plain_gradient_learns_and_does_not_depend_on_the_thread_count() {
    let run = |threads: usize, iterations: usize| {
        let mut t = toy_trainer(PpoConfig {
            gradient: crane_ppo::Gradient::Plain,
            ..toy_config(1, threads)
        });
        let losses: Vec<u64> = (0..iterations)
            .map(|_| t.iterate(40 * 1024).unwrap().policy_loss.to_bits())
            .collect();
        let w: Vec<u32> = t.model().parameters().iter().map(|x| x.to_bits()).collect();
        (t, losses, w)
    };
    let (t, a, _) = run(2, 40);
    let learned = eval_success(&mut t.policy());
    assert!(learned >= 0.9, "learned policy succeeds only {learned}");
    let (_, b, wb) = run(1, 3);
    let (_, c, wc) = run(3, 3);
    assert_eq!(b, a[..3]);
    assert_eq!(c, b);
    assert!(wb == wc, "weights differ between 1 and 3 threads");
}

/// One gradient step on a minibatch where action A has a positive advantage and action B
/// a negative one must raise log p(A) and lower log p(B); a flipped sign does the opposite.
#[test]
fn an_update_moves_probability_towards_positive_advantages() {
    let mut t = toy_trainer(toy_config(2, 1));
    let obs = [0.3f32, -0.2, 0.5, 0.1].repeat(2);
    let acts = [0.6f32, 0.4, -0.6, -0.4];
    let old = t.log_prob(&obs, &acts);
    for _ in 0..5 {
        let mb = crane_ppo::Minibatch {
            obs: &obs,
            actions: &acts,
            old_logp: &old,
            advantages: &[1.0, -1.0],
            returns: &[0.0, 0.0],
        };
        t.learn(&mb, 1e-3).unwrap();
    }
    let new = t.log_prob(&obs, &acts);
    assert!(new[0] > old[0] + 1e-3, "log p(A) {} -> {}", old[0], new[0]);
    assert!(new[1] < old[1] - 1e-3, "log p(B) {} -> {}", old[1], new[1]);
}

#[test]
fn the_same_seed_gives_the_same_learning_curve_and_weights() {
    let run = |threads: usize| {
        let mut t = toy_trainer(PpoConfig {
            n_steps: 512,
            ..toy_config(3, threads)
        });
        let curve: Vec<(u64, u64, u64, u64)> = (0..5)
            .map(|_| {
                let it = t.iterate(5 * 512).unwrap();
                (
                    it.steps_done,
                    it.mean_return.to_bits(),
                    it.success_rate.to_bits(),
                    it.policy_loss.to_bits(),
                )
            })
            .collect();
        let w: Vec<u32> = t.model().parameters().iter().map(|x| x.to_bits()).collect();
        (curve, w)
    };
    let (a, wa) = run(1);
    let (b, wb) = run(1);
    assert_eq!(a, b);
    assert!(wa == wb, "weights differ between two single-threaded runs");
    // Environments are stepped on threads but every draw is per environment: the thread
    // count does not change the run.
    let (c, wc) = run(2);
    assert_eq!(a, c);
    assert!(wa == wc, "weights differ between 1 and 2 threads");
    // Another seed gives another run.
    let mut t = toy_trainer(PpoConfig {
        n_steps: 512,
        ..toy_config(4, 1)
    });
    let it = t.iterate(512).unwrap();
    assert_ne!(it.policy_loss.to_bits(), a[0].3);
}

#[test]
fn save_and_load_give_bit_identical_actions() {
    let mut t = toy_trainer(toy_config(5, 2));
    for _ in 0..3 {
        t.iterate(3 * 1024).unwrap();
    }
    let dir = tmp("roundtrip");
    let path = dir.join("m.ppo");
    t.checkpoint().unwrap().save(&path).unwrap();
    let mut live = t.policy();
    let mut loaded = Policy::load(&path, Some(&point_layout())).unwrap();
    assert_eq!(loaded.obs_norm(), live.obs_norm());
    assert_eq!(loaded.config(), live.config());
    let obs: Vec<f32> = (0..64)
        .map(|i| ((i * 37) % 23) as f32 / 11.5 - 1.0)
        .collect();
    let a = live.act(&obs).unwrap();
    let b = loaded.act(&obs).unwrap();
    assert_eq!(a.len(), 32);
    assert!(
        a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()),
        "{a:?} vs {b:?}"
    );
    // The policy-only checkpoint acts the same too.
    let p2 = dir.join("policy.ppo");
    live.to_checkpoint(Default::default())
        .unwrap()
        .save(&p2)
        .unwrap();
    let c = Policy::load(&p2, None).unwrap().act(&obs).unwrap();
    assert!(a.iter().zip(&c).all(|(x, y)| x.to_bits() == y.to_bits()));
    // Resuming continues from the saved state.
    let ckpt = Checkpoint::load(&path).unwrap();
    let mut r = Trainer::resume(ckpt, vec![PointMass::default(); 8], &mut |_, _| {}).unwrap();
    assert_eq!(r.steps_done(), 3 * 1024);
    let mut rp = r.policy();
    let d = rp.act(&obs).unwrap();
    assert!(a.iter().zip(&d).all(|(x, y)| x.to_bits() == y.to_bits()));
    r.iterate(4 * 1024).unwrap();
    assert_eq!(r.steps_done(), 4 * 1024);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_policy_acts_with_the_moving_average_of_the_weights() {
    let cfg = PpoConfig {
        n_steps: 512,
        policy_average: Some(0.8),
        ..toy_config(7, 1)
    };
    let mut t = toy_trainer(cfg);
    assert!(t.averaged().is_none());
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<u32>>();
    // The step as the trainer takes it, in f32.
    let (d, e) = (0.8f32, 1.0 - 0.8f32);
    let mut want: Option<Vec<f32>> = None;
    for _ in 0..3 {
        t.iterate(6 * 512).unwrap();
        let w = t.model().parameters();
        want = Some(match want {
            None => w,
            Some(a) => a.iter().zip(&w).map(|(x, y)| d * x + e * y).collect(),
        });
        let got = t.averaged().unwrap().parameters();
        assert_eq!(bits(&got), bits(want.as_ref().unwrap()));
    }
    assert_ne!(
        bits(&t.averaged().unwrap().parameters()),
        bits(&t.model().parameters())
    );
    // The policy is the averaged network, not the weights being trained.
    let obs: Vec<f32> = (0..64)
        .map(|i| ((i * 37) % 23) as f32 / 11.5 - 1.0)
        .collect();
    let mut live = t.policy();
    let a = live.act(&obs).unwrap();
    let mut without = t.checkpoint().unwrap();
    without.averaged = None;
    let mut weights = Policy::from_checkpoint(without).unwrap();
    assert_ne!(bits(&a), bits(&weights.act(&obs).unwrap()));
    // A checkpoint keeps both: the policy acts as the average, and a resumed
    // run continues the average from where it was.
    let dir = tmp("average");
    let path = dir.join("m.ppo");
    t.checkpoint().unwrap().save(&path).unwrap();
    let ckpt = Checkpoint::load(&path).unwrap();
    assert_eq!(ckpt.meta.format_version, crane_ppo::FORMAT_VERSION);
    assert!(ckpt.averaged.is_some() && ckpt.optimizer.is_some());
    let b = Policy::load(&path, Some(&point_layout()))
        .unwrap()
        .act(&obs)
        .unwrap();
    assert_eq!(bits(&a), bits(&b));
    let mut r =
        Trainer::resume(ckpt.clone(), vec![PointMass::default(); 8], &mut |_, _| {}).unwrap();
    let before = r.averaged().unwrap().parameters();
    assert_eq!(bits(&before), bits(&t.averaged().unwrap().parameters()));
    assert_eq!(bits(&r.model().parameters()), bits(&t.model().parameters()));
    r.iterate(7 * 512).unwrap();
    let w = r.model().parameters();
    let step: Vec<f32> = before.iter().zip(&w).map(|(x, y)| d * x + e * y).collect();
    assert_eq!(bits(&r.averaged().unwrap().parameters()), bits(&step));
    // A run that averages cannot resume from a checkpoint without the average.
    let mut lost = ckpt;
    lost.averaged = None;
    let e = Trainer::resume(lost, vec![PointMass::default(); 8], &mut |_, _| {})
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("policy_average"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_version_1_checkpoint_is_read_as_one_without_averaged_weights() {
    let mut t = toy_trainer(toy_config(8, 1));
    t.iterate(1024).unwrap();
    let dir = tmp("version1");
    let (v1, v2) = (dir.join("v1.ppo"), dir.join("v2.ppo"));
    let mut ckpt = t.checkpoint().unwrap();
    assert!(ckpt.averaged.is_none());
    ckpt.run_state = None;
    ckpt.meta.format_version = 3;
    ckpt.save(&v2).unwrap();
    ckpt.meta.format_version = 1;
    ckpt.save(&v1).unwrap();
    // Version 1 ends after the optimiser: 8 bytes fewer, the empty fourth section's length.
    let (n1, n2) = (
        std::fs::metadata(&v1).unwrap().len(),
        std::fs::metadata(&v2).unwrap().len(),
    );
    assert_eq!(n2, n1 + 8);
    let back = Checkpoint::load(&v1).unwrap();
    assert_eq!(back, ckpt);
    let obs = [0.3f32, -0.2, 0.1, 0.5];
    let a = Policy::load(&v1, None).unwrap().act(&obs).unwrap();
    let b = t.policy().act(&obs).unwrap();
    assert_eq!(a, b);
    // Without a run state (files before version 4) a run cannot be resumed exactly.
    let e = Trainer::resume(back, vec![PointMass::default(); 8], &mut |_, _| {})
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("no run state"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A run checkpointed after 3 iterations and resumed from the file goes on exactly as
/// the uninterrupted run: the same statistics and the same weights, bit for bit, at every
/// later iteration (the episodes in flight replayed, every generator where it was).
#[test]
fn a_resumed_run_goes_on_exactly_as_the_uninterrupted_one() {
    let cfg = PpoConfig {
        n_steps: 256,
        ..toy_config(9, 2)
    };
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<u32>>();
    let mut a = toy_trainer(cfg.clone());
    for _ in 0..3 {
        a.iterate(8 * 256).unwrap();
    }
    let dir = tmp("exact");
    let path = dir.join("m.ppo");
    a.checkpoint().unwrap().save(&path).unwrap();
    let mut b = Trainer::resume(
        Checkpoint::load(&path).unwrap(),
        vec![PointMass::default(); 8],
        &mut |_, _| {},
    )
    .unwrap();
    for _ in 0..5 {
        let (x, y) = (a.iterate(8 * 256).unwrap(), b.iterate(8 * 256).unwrap());
        assert_eq!(x.steps_done, y.steps_done);
        assert_eq!(x.episodes, y.episodes);
        assert_eq!(x.mean_return.to_bits(), y.mean_return.to_bits());
        assert_eq!(bits(&a.model().parameters()), bits(&b.model().parameters()));
    }
    let (ca, cb) = (a.checkpoint().unwrap(), b.checkpoint().unwrap());
    assert_eq!(ca.meta, cb.meta);
    assert_eq!(ca.run_state, cb.run_state);
    assert!(ca.weights == cb.weights, "weights");
    assert!(ca.optimizer == cb.optimizer, "optimizer");
    assert_eq!(ca.to_bytes().unwrap(), cb.to_bytes().unwrap());
    // A saved observation that the replay does not reach is refused.
    let mut ckpt = Checkpoint::load(&path).unwrap();
    let st = ckpt.run_state.as_mut().unwrap();
    st.slots[0].obs = crane_ppo::resume::hex_f32(&[9.0, 9.0, 9.0, 9.0]);
    let e = Trainer::resume(ckpt, vec![PointMass::default(); 8], &mut |_, _| {})
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("does not arrive at the saved observation"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_checkpoint_of_another_layout_or_version_is_refused() {
    let t = toy_trainer(toy_config(6, 1));
    let dir = tmp("refuse");
    let path = dir.join("m.ppo");
    let ckpt = t.checkpoint().unwrap();
    ckpt.save(&path).unwrap();

    let other = LayoutInfo {
        name: "extended".into(),
        len: 54,
    };
    let e = Policy::load(&path, Some(&other)).unwrap_err();
    assert!(matches!(e, PpoError::LayoutMismatch { .. }), "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains("point_mass (4 values)") && msg.contains("extended (54 values)"),
        "{msg}"
    );

    let mut old = ckpt.clone();
    old.meta.format_version = 99;
    let vpath = dir.join("v99.ppo");
    old.save(&vpath).unwrap();
    let e = Policy::load(&vpath, None).unwrap_err();
    assert!(
        matches!(e, PpoError::FormatVersion { found: 99, .. }),
        "{e}"
    );
    assert!(e.to_string().contains("format version 99"), "{e}");

    let junk = dir.join("junk.ppo");
    std::fs::write(&junk, b"not a checkpoint at all").unwrap();
    let e = Policy::load(&junk, None).unwrap_err();
    assert!(e.to_string().contains("not a crane-ppo checkpoint"), "{e}");

    let mut bytes = std::fs::read(&path).unwrap();
    bytes.truncate(bytes.len() - 10);
    let cut = dir.join("cut.ppo");
    std::fs::write(&cut, &bytes).unwrap();
    let e = Policy::load(&cut, None).unwrap_err();
    assert!(e.to_string().contains("truncated"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The crane environment through both layouts, and a policy as a `Controller`.
#[test]
fn the_crane_env_and_controller_work_together() {
    let s = Arc::new(Scenario::by_name("loading_free").unwrap());
    assert_eq!(ObsLayout::Paper.len(&s), 10);
    let ext = ObsLayout::Extended.len(&s);
    assert_eq!(ext, 17 + s.lidar.directions().len());
    let mut env = CraneEnv::new(Arc::clone(&s), ObsLayout::Extended).unwrap();
    let mut obs = vec![0.0; ext];
    env.reset(11, &mut obs);
    let st = env.step(&[0.0, 0.0, 1.0], &mut obs);
    assert!(st.reward.is_finite() && !st.ended());
    assert!(obs.iter().all(|x| x.is_finite()));
    assert_eq!(obs[9], 1.0, "step count");

    let cfg = PpoConfig {
        n_envs: 1,
        n_steps: 64,
        minibatch_size: 32,
        n_epochs: 1,
        threads: 1,
        ..PpoConfig::default()
    };
    let envs = CraneEnv::many(&s, ObsLayout::Paper, 1).unwrap();
    let mut t = Trainer::new(
        cfg,
        envs,
        ObsLayout::Paper.info(&s),
        Provenance {
            env: Some(crane_ppo::EnvInfo::of_mix(
                std::slice::from_ref(&s),
                ObsLayout::Paper,
            )),
            recipe: None,
        },
    )
    .unwrap();
    t.iterate(64).unwrap();
    let dir = tmp("crane");
    let path = dir.join("m.ppo");
    t.policy()
        .to_checkpoint(Default::default())
        .unwrap()
        .save(&path)
        .unwrap();
    let mut c = PpoController::load(&path).unwrap();
    assert_eq!(c.layout(), ObsLayout::Paper);
    let task = Task::sample(Arc::clone(&s), 3);
    c.reset(&task, None).unwrap();
    let sim = crane_sim::Env::new(task.clone(), crane_sim::SimConfig::default()).unwrap();
    let o = sim.observe();
    let a1 = c.act(&o);
    let a2 = c.act(&o);
    assert_eq!(a1, a2, "acting is deterministic");
    let Action::TipDelta(d) = a1 else {
        panic!("expected a tip increment")
    };
    let m = s.limits.max_tip_step_m;
    assert!(d.x.abs() <= m && d.y.abs() <= m && d.z.abs() <= m);
    assert_eq!(c.stats().decisions, 2);
    assert_eq!(c.stats().fallbacks, 0);
    // The checkpoint's env description names the scenario and the reward.
    let info = c.policy().provenance().env.clone().unwrap();
    assert_eq!(info.scenario, "loading_free");
    assert_eq!(info.p5, s.reward.p5);
    assert_eq!(info.p4_on_swing_limit, s.reward.p4_on_swing_limit);
    assert_eq!(info.p4_on_side_pull, s.reward.p4_on_side_pull);
    assert_eq!(info.task, Some(TrainedTask::Loading));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A curriculum stage's reach tolerance applies from the next episode on.
#[test]
fn a_stage_reach_tolerance_applies_at_reset() {
    let s = Arc::new(Scenario::by_name("loading_free").unwrap());
    let mut env = CraneEnv::new(Arc::clone(&s), ObsLayout::Paper).unwrap();
    let mut obs = [0.0f32; 10];
    env.reset(1, &mut obs);
    env.set_reach_tol(1.5);
    assert_eq!(
        env.reach_tol(),
        s.limits.reach_tol_m,
        "not before the next episode"
    );
    env.reset(2, &mut obs);
    assert_eq!(env.reach_tol(), 1.5);
}

/// The swing term switched off: while it is off the reward is exactly that of the scene
/// with `p2 = 0`, from the next episode on, and it differs once the rope leans.
#[test]
fn the_swing_term_can_be_switched_off_at_reset() {
    let s = Arc::new(Scenario::by_name("loading_free").unwrap());
    let mut no_p2 = (*s).clone();
    no_p2.reward.p2 = 0.0;
    let no_p2 = Arc::new(no_p2);
    let mut env = CraneEnv::new(Arc::clone(&s), ObsLayout::Paper).unwrap();
    let mut plain = CraneEnv::new(Arc::clone(&s), ObsLayout::Paper).unwrap();
    let mut zero = CraneEnv::new(no_p2, ObsLayout::Paper).unwrap();
    let mut obs = [0.0f32; 10];
    let run = |e: &mut CraneEnv, obs: &mut [f32]| -> Vec<f32> {
        e.reset(7, obs);
        // Up and sideways: the rope leans, so r2 is not 0 in the scene's own reward.
        (0..20)
            .map(|_| e.step(&[0.6, -0.4, 0.8], obs).reward)
            .collect()
    };
    env.set_swing_term(false);
    let full = run(&mut plain, &mut obs);
    let without = run(&mut zero, &mut obs);
    assert_ne!(
        full, without,
        "the swing term must change the reward of this motion"
    );
    assert_eq!(run(&mut env, &mut obs), without, "swing term off = p2 of 0");
    env.set_swing_term(true);
    assert_eq!(
        run(&mut env, &mut obs),
        full,
        "swing term on again = the scene's p2"
    );
}

/// One episode (seed 3) of `unloading_tripods`: lift the column 0.36 m off the bed (its
/// underside at about 1.55 m), then slowly towards the targets at y = 6..9 past the
/// tripods at y = 4 (2.3 m to the top); the step rewards and how it ended (none if it
/// had not after 200 steps).
fn low_lift_past_the_tripods(e: &mut CraneEnv, obs: &mut [f32]) -> (Vec<f32>, Option<Outcome>) {
    e.reset(3, obs);
    let mut rewards = Vec::new();
    for k in 0..200 {
        let a = if k < 12 {
            [0.0, 0.0, 0.12]
        } else {
            [0.0, 0.2, 0.0]
        };
        let st = e.step(&a, obs);
        rewards.push(st.reward);
        if st.terminated || st.truncated {
            return (rewards, e.last_outcome().cloned());
        }
    }
    (rewards, None)
}

/// A curriculum over obstacle height: an environment set to a lower scale builds the next
/// episode with lower obstacles (a low lift that touches a full-height tripod clears the
/// scaled ones), and back; scales that do not fit the stages are refused.
#[test]
fn the_obstacle_heights_are_scaled_by_the_curriculum_at_reset() {
    let s = Arc::new(Scenario::by_name("unloading_tripods").unwrap());
    let mut env = CraneEnv::new(Arc::clone(&s), ObsLayout::Paper).unwrap();
    let mut obs = [0.0f32; 10];
    let run = |e: &mut CraneEnv, obs: &mut [f32]| low_lift_past_the_tripods(e, obs).1;
    let tripod = |o: &Option<Outcome>| matches!(o, Some(Outcome::Collision { with, .. }) if with.starts_with("tripod"));
    let full = run(&mut env, &mut obs);
    assert!(
        tripod(&full),
        "the full-height tripods are in the way: {full:?}"
    );
    assert_eq!(env.obstacle_scale(), 1.0);
    env.set_obstacle_scale(0.3);
    assert_eq!(env.obstacle_scale(), 1.0, "not before the next episode");
    let low = run(&mut env, &mut obs);
    assert_eq!(env.obstacle_scale(), 0.3);
    assert!(
        !tripod(&low),
        "tripods of 0.69 m are not in the way: {low:?}"
    );
    env.set_obstacle_scale(1.0);
    assert_eq!(run(&mut env, &mut obs), full, "the scenes as given again");

    let c = crane_ppo::Curriculum {
        stages: [0.5, 0.8, 1.0]
            .iter()
            .zip([Some(2.0), Some(1.0), None])
            .map(|(&obstacle_scale, tol)| crane_ppo::Stage {
                obstacle_scale,
                ..crane_ppo::Stage::at(tol)
            })
            .collect(),
        ..crane_ppo::Curriculum::over(&[2.0, 1.0])
    };
    c.validate(std::slice::from_ref(&s)).unwrap();
    assert_eq!(
        [0, 1, 2, 3].map(|k| c.stage(k).obstacle_scale),
        [0.5, 0.8, 1.0, 1.0]
    );
}

/// A reward term set by a curriculum stage holds from the next episode on: the episode
/// that ends on a tripod costs the stage's p4 instead of the scene's, every other step's
/// reward stays the same, with no terms the scene's reward is back, and a wrong sign is
/// refused.
#[test]
fn a_stage_reward_term_holds_from_the_next_episode() {
    let s = Arc::new(Scenario::by_name("unloading_tripods").unwrap());
    let mut env = CraneEnv::new(Arc::clone(&s), ObsLayout::Paper).unwrap();
    let mut obs = [0.0f32; 10];
    // It ends on a tripod of the scene as given.
    let run = low_lift_past_the_tripods;
    let (given, end) = run(&mut env, &mut obs);
    assert!(
        matches!(&end, Some(Outcome::Collision { with, .. }) if with.starts_with("tripod")),
        "{end:?}"
    );
    assert_eq!(s.reward.p4, -50.0, "the scene's collision penalty");
    let heavy_p4 = crane_ppo::RewardOverrides {
        p4: Some(-200.0),
        ..Default::default()
    };
    env.set_stage_reward(&heavy_p4).unwrap();
    assert_eq!(env.reward().p4, -50.0, "not before the next episode");
    let (heavy, end2) = run(&mut env, &mut obs);
    assert_eq!(env.reward().p4, -200.0);
    assert_eq!(end2, end, "the same motion ends the same way");
    let n = given.len();
    assert_eq!(heavy.len(), n);
    assert_eq!(
        heavy[..n - 1],
        given[..n - 1],
        "only the collision step changes"
    );
    assert!(
        (heavy[n - 1] - (given[n - 1] - 150.0)).abs() < 1e-3,
        "the collision costs 200, not 50: {} vs {}",
        heavy[n - 1],
        given[n - 1]
    );
    env.set_stage_reward(&Default::default()).unwrap();
    assert_eq!(run(&mut env, &mut obs).0, given, "the scene's reward again");

    // A term of the wrong sign is refused and the reward stays.
    let bad = crane_ppo::RewardOverrides {
        p4: Some(200.0),
        ..Default::default()
    };
    assert_eq!(env.set_stage_reward(&bad).unwrap_err().term, "reward.p4");
    assert_eq!(run(&mut env, &mut obs).0, given);
}

/// A tiny recipe on `scenes` (two environments, 64-step rollouts, one epoch, no model
/// selection unless `extra` asks for it) with the TOML `extra` appended.
fn tiny_recipe(scenes: &[&str], steps: u64, extra: &str) -> Recipe {
    let names: Vec<String> = scenes.iter().map(|s| format!("\"{s}\"")).collect();
    let selection = if extra.contains("validation_episodes") {
        ""
    } else {
        "validation_episodes = 0\n"
    };
    let text = format!(
        "scenes = [{}]\nlayout = \"paper\"\nsteps = {steps}\ncheckpoint_every = 128\n\
         {selection}{extra}\n[ppo]\nn_envs = 2\nn_steps = 64\nminibatch_size = 32\n\
         n_epochs = 1\ninit_log_std = -1.0\n",
        names.join(", ")
    );
    Recipe::from_toml(&text, Path::new("tiny.toml")).unwrap()
}

/// One curriculum stage at 2 m that ends after 64 steps, then the final stage (whose
/// table the caller may continue).
const ONE_STAGE: &str = "[curriculum]\nmax_stage_steps = 64\n[[curriculum.stage]]\n\
                         reach_tol_m = 2.0\n[[curriculum.stage]]\n";

fn opts(out: &Path) -> RunOptions {
    RunOptions {
        seed: 0,
        out: out.to_path_buf(),
        threads: 1,
        resume: None,
        stop_at: None,
        force: false,
    }
}

/// Trains `recipe` quietly.
fn run(recipe: &Recipe, o: &RunOptions) -> Result<crane_ppo::RunSummary, PpoError> {
    train(&recipe.resolve(None)?, o, &mut |_| {})
}

fn run_record(out: &Path) -> crane_ppo::RunRecord {
    toml::from_str(&std::fs::read_to_string(out.join("run.toml")).unwrap()).unwrap()
}

/// A run end to end: the output files, the reward and the recipe in the checkpoint and in
/// run.toml, the refusal to overwrite a model, a stop before the recipe's steps, and a
/// resume that continues the step count and the curve and refuses another recipe or seed.
#[test]
fn a_recipe_run_writes_its_outputs_and_resumes() {
    let dir = tmp("run");
    let out = dir.join("run");
    let recipe = tiny_recipe(
        &["loading_free"],
        192,
        "validation_episodes = 3\n[reward]\np5 = 321.0\np4_on_side_pull = false\n",
    );
    // A stop beyond the recipe's steps is refused before training.
    let e = run(
        &recipe,
        &RunOptions {
            stop_at: Some(256),
            ..opts(&out)
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("steps"), "{e}");
    assert!(!out.join("model.ppo").exists());
    let first = RunOptions {
        stop_at: Some(128),
        ..opts(&out)
    };
    let sum = run(&recipe, &first).unwrap();
    assert_eq!(sum.record.steps_this_run, 128);
    assert!(sum.record.train_steps_per_s > 0.0);
    // The checkpoint records the reward it was trained with, not the file's (loading_free
    // has p5 = 500 and the side-pull penalty on), and the recipe.
    let m = Checkpoint::load(&out.join("model.ppo")).unwrap();
    let env = m.meta.env.clone().unwrap();
    assert_eq!((env.p5, env.p4_on_side_pull), (321.0, false));
    assert_eq!(m.meta.recipe.as_ref(), Some(&recipe));
    for f in [
        "model.ppo",
        "learning_curve.csv",
        "run.toml",
        "checkpoints/step_128.ppo",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let rec = run_record(&out);
    assert_eq!((rec.seed, rec.stopped_at), (0, Some(128)));
    let curve_128 = std::fs::read_to_string(out.join("learning_curve.csv")).unwrap();
    assert_eq!(rec.recipe, recipe);
    let e = run(&recipe, &first).unwrap_err().to_string();
    assert!(e.contains("already holds a model"), "{e}");

    let ckpt = out.join("checkpoints/step_128.ppo");
    let resume = RunOptions {
        resume: Some(ckpt.clone()),
        ..opts(&out)
    };
    // Another recipe or another seed is refused.
    let other = tiny_recipe(&["loading_free"], 192, "validation_episodes = 3\n");
    let e = run(&other, &resume).unwrap_err().to_string();
    assert!(e.contains("another recipe"), "{e}");
    let e = run(
        &recipe,
        &RunOptions {
            seed: 1,
            ..resume.clone()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("seed 0"), "{e}");
    let sum = run(&recipe, &resume).unwrap();
    assert_eq!(sum.record.steps_this_run, 64);
    let m = Checkpoint::load(&out.join("model.ppo")).unwrap();
    assert_eq!(m.meta.progress.steps_done, 192);
    let curve = std::fs::read_to_string(out.join("learning_curve.csv")).unwrap();
    assert!(curve.starts_with(&curve_128), "{curve_128} then {curve}");
    assert!(curve.lines().last().unwrap().starts_with("192,"), "{curve}");
    // The model was chosen among both checkpoints on validation targets; two untrained
    // policies tie (no success), and a tie goes to the later one.
    let sel = run_record(&out).selection.unwrap();
    let steps: Vec<u64> = sel.candidates.iter().map(|c| c.steps).collect();
    assert_eq!(steps, [128, 192]);
    assert_eq!((sel.chosen_steps, sel.validation_episodes), (192, 3));
    // A paper-layout checkpoint is refused for an extended-layout run.
    let mut wrong = recipe.clone();
    wrong.layout = ObsLayout::Extended;
    let e = run(&wrong, &resume).unwrap_err();
    assert!(matches!(e, PpoError::LayoutMismatch { .. }), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A final stage below the scenes' tolerance: a run that reaches that stage trains at it
/// and records it.
#[test]
fn the_final_stage_can_ask_for_a_margin_below_the_scenes_tolerance() {
    let s = Scenario::by_name("unloading_free").unwrap();
    assert_eq!(s.limits.reach_tol_m, 0.3);
    let dir = tmp("final-tol");
    let out = dir.join("run");
    let recipe = tiny_recipe(
        &["unloading_free"],
        128,
        &format!("{ONE_STAGE}reach_tol_m = 0.25\n"),
    );
    run(&recipe, &opts(&out)).unwrap();
    let stages = run_record(&out).stages;
    assert_eq!(stages.len(), 1, "{stages:?}");
    assert_eq!((stages[0].stage, stages[0].reach_tol_m), (1, 0.25));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A stage's cap on the log std: a tiny run whose policy's std is held at the cap in that
/// stage, x and y capped and z as learned.
#[test]
fn a_log_std_cap_holds_the_exploration_noise_in_its_stage() {
    let dir = tmp("log-std-cap");
    let std_of = |out: &Path| {
        let p =
            crane_ppo::Policy::from_checkpoint(Checkpoint::load(&out.join("model.ppo")).unwrap())
                .unwrap();
        crane_ppo::model::FastNet::new(p.network()).log_std
    };
    let free = dir.join("free");
    run(
        &tiny_recipe(&["unloading_free"], 256, ONE_STAGE),
        &opts(&free),
    )
    .unwrap();
    // The recipe's initial log std is -1; a few tiny updates move it by little.
    assert!(
        std_of(&free).iter().all(|l| *l > -1.1),
        "{:?}",
        std_of(&free)
    );
    let capped = dir.join("capped");
    let recipe = tiny_recipe(
        &["unloading_free"],
        256,
        &format!("{ONE_STAGE}log_std_cap = [-2.5, -2.5, inf]\n"),
    );
    run(&recipe, &opts(&capped)).unwrap();
    // Capped before each of the rollouts of stage 1; the last update moves it by little.
    let l = std_of(&capped);
    assert!(l[..2].iter().all(|l| (-2.52..=-2.48).contains(l)), "{l:?}");
    assert!(l[2] > -1.1, "{l:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A scenario mix: each episode seed picks one scenario, the same one every time, and
/// both appear; scenarios with different lidars cannot be mixed under `extended`.
#[test]
fn a_scenario_mix_draws_each_episode_from_its_seed() {
    let load = Arc::new(Scenario::by_name("loading_free").unwrap());
    let unload = Arc::new(Scenario::by_name("unloading_free").unwrap());
    let mix = [Arc::clone(&load), Arc::clone(&unload)];
    let mut a = CraneEnv::mix(&mix, ObsLayout::Paper).unwrap();
    let mut b = CraneEnv::mix(&mix, ObsLayout::Paper).unwrap();
    let (mut oa, mut ob) = (vec![0.0; 10], vec![0.0; 10]);
    let mut loading = 0;
    for seed in 0..40u64 {
        a.reset(seed, &mut oa);
        b.reset(seed, &mut ob);
        assert_eq!(oa, ob, "seed {seed}");
        let name = a.scenario().name.clone();
        assert!(name == "loading_free" || name == "unloading_free");
        // The observation is the picked scenario's: the payload starts where it says.
        let start = a.scenario().payload.start;
        assert!((f64::from(oa[1]) - start.y).abs() < 0.3, "{name}: {oa:?}");
        loading += usize::from(name == "loading_free");
    }
    assert!((10..=30).contains(&loading), "{loading} of 40 loading");

    let mut other = (*unload).clone();
    other.lidar.azimuths += 1;
    let e = CraneEnv::mix(&[load, Arc::new(other)], ObsLayout::Extended)
        .err()
        .expect("different lidars");
    assert!(e.to_string().contains("same lidar"), "{e}");
}

/// Episode shares of a mix: with weights each seed picks its scene in proportion to them
/// (a zero weight never), the same scene for the same seed; without them uniformly as
/// before; the shares are read, checked and fitted to the mix before training.
#[test]
fn scene_weights_set_the_episode_shares_of_a_mix() {
    let names = ["unloading_lidar", "unloading_tripods", "unloading_free"];
    let mix: Vec<Arc<Scenario>> = names
        .iter()
        .map(|n| Arc::new(Scenario::by_name(n).unwrap()))
        .collect();
    let shares = |weights: Option<&[f64]>| {
        let mut env = CraneEnv::mix(&mix, ObsLayout::Paper).unwrap();
        env.set_scene_weights(weights);
        let mut obs = vec![0.0; 10];
        let mut count = [0usize; 3];
        let mut picks = Vec::new();
        for seed in 0..600u64 {
            env.reset(seed, &mut obs);
            let i = names
                .iter()
                .position(|n| *n == env.scenario().name)
                .unwrap();
            count[i] += 1;
            picks.push(i);
        }
        (count, picks)
    };
    let (uniform, picks) = shares(None);
    assert!(
        uniform.iter().all(|&c| (150..=250).contains(&c)),
        "{uniform:?}"
    );
    let (weighted, wpicks) = shares(Some(&[1.0, 1.0, 2.0]));
    assert!((100..=200).contains(&weighted[0]), "{weighted:?}");
    assert!((100..=200).contains(&weighted[1]), "{weighted:?}");
    assert!((255..=345).contains(&weighted[2]), "{weighted:?}");
    assert_ne!(picks, wpicks);
    assert_eq!(
        shares(Some(&[1.0, 1.0, 2.0])).1,
        wpicks,
        "a function of the seed"
    );
    let (only, _) = shares(Some(&[0.0, 3.0, 0.0]));
    assert_eq!(only, [0, 600, 0]);

    // Checked against the mix before training.
    let out = tmp("scene-weights").join("run");
    let r = tiny_recipe(
        &["unloading_free", "unloading_lidar"],
        64,
        "[curriculum]\n[[curriculum.stage]]\nscene_weights = [1.0, 2.0, 3.0]\n",
    );
    let e = run(&r, &opts(&out)).unwrap_err().to_string();
    assert!(e.contains("3 weights for 2 scenes"), "{e}");
    assert!(!out.join("model.ppo").exists());
}

/// A checkpoint records the task kind it was trained for, `mixed` for a mix of both.
#[test]
fn the_environment_description_records_the_task() {
    let scene = |n: &str| Arc::new(Scenario::by_name(n).unwrap());
    let task = |names: &[&str]| {
        let mix: Vec<_> = names.iter().map(|n| scene(n)).collect();
        crane_ppo::EnvInfo::of_mix(&mix, ObsLayout::Paper)
            .task
            .map(|t| t.name().to_string())
    };
    assert_eq!(task(&["unloading_free"]).as_deref(), Some("unloading"));
    assert_eq!(
        task(&["loading_lidar", "loading_free"]).as_deref(),
        Some("loading")
    );
    assert_eq!(
        task(&["loading_free", "unloading_free"]).as_deref(),
        Some("mixed")
    );
}

/// Training-scene randomisation: with an obstacle shift every episode moves the scene's
/// obstacles together by an offset drawn from its seed (within the bound, horizontal,
/// the same for the same seed, the target unchanged), never within the clearance of the
/// payload at its start or target (a bound large enough to reach them keeps those
/// episodes as given), the crane meets the obstacles where they moved to, and 0 is the
/// scene as given again.
#[test]
fn the_obstacles_move_with_each_episode_under_an_obstacle_shift() {
    use crane_core::SceneKind;
    use crane_ppo::SHIFT_CLEARANCE_M;
    let s = Arc::new(Scenario::by_name("unloading_tripods").unwrap());
    let centres = |e: &CraneEnv| {
        e.scenario()
            .scene
            .of_kind(SceneKind::Obstacle)
            .map(|i| i.pose.translation)
            .collect::<Vec<_>>()
    };
    let mut env = CraneEnv::new(Arc::clone(&s), ObsLayout::Paper).unwrap();
    let mut obs = [0.0f32; 10];
    let given = centres(&env);
    let mut targets = Vec::new();
    for seed in 0..8 {
        env.reset(seed, &mut obs);
        targets.push(obs[3..6].to_vec());
    }
    env.set_obstacle_shift(1.0);
    let mut offsets = Vec::new();
    for seed in 0..8 {
        env.reset(seed, &mut obs);
        assert_eq!(obs[3..6], targets[seed as usize], "the target stays");
        let d = env.obstacle_offset();
        assert!(d.x.abs() <= 1.0 && d.y.abs() <= 1.0 && d.z == 0.0, "{d}");
        let moved = centres(&env);
        for (m, g) in moved.iter().zip(&given) {
            assert!((*m - *g - d.as_vec3()).length() < 1e-5, "{m} = {g} + {d}");
        }
        offsets.push(d);
    }
    assert!(offsets.windows(2).all(|w| w[0] != w[1]), "{offsets:?}");
    env.reset(3, &mut obs);
    assert_eq!(
        env.obstacle_offset(),
        offsets[3],
        "the same seed, the same offset"
    );

    // The low lift into the tripods ends on them where the scene has them; moved 1 m
    // towards the truck they are met earlier, moved away later.
    let ends = |e: &mut CraneEnv, obs: &mut [f32]| {
        let (r, end) = low_lift_past_the_tripods(e, obs);
        assert!(
            matches!(&end, Some(Outcome::Collision { with, .. }) if with.starts_with("tripod")),
            "{end:?}"
        );
        r.len()
    };
    env.set_obstacle_shift(0.0);
    let at_given = ends(&mut env, &mut obs);
    assert_eq!(env.obstacle_offset(), crane_core::DVec3::ZERO);
    env.set_obstacle_shift(1.0);
    let at_shift = ends(&mut env, &mut obs);
    let dy = env.obstacle_offset().y;
    assert!(dy.abs() > 0.2, "seed 3 moves them in y: {dy}");
    assert_eq!(
        at_shift < at_given,
        dy < 0.0,
        "{at_shift} vs {at_given} steps, dy {dy}"
    );

    // A bound of 6 m would put the tripods on the truck's payload or the target for some
    // seeds: those episodes keep the scene as given, the others keep their clearance.
    env.set_obstacle_shift(6.0);
    let pad = s.payload.padded_shape(SHIFT_CLEARANCE_M);
    let (mut kept, mut moved) = (0, 0);
    for seed in 0..60 {
        env.reset(seed, &mut obs);
        let target = Task::sample(Arc::clone(&s), seed).target;
        if env.obstacle_offset() == crane_core::DVec3::ZERO {
            kept += 1;
            continue;
        }
        moved += 1;
        let sc = env.scenario();
        for c in [s.payload.start, target] {
            let pose = s.payload.pose_at(c, s.payload.yaw_rad);
            let hits: Vec<_> = sc
                .scene
                .intersecting(pad.as_ref(), &pose)
                .into_iter()
                .filter(|n| n.starts_with("tripod"))
                .collect();
            assert!(hits.is_empty(), "seed {seed}: {hits:?} at {c}");
        }
    }
    assert!(kept > 0 && moved > 0, "{kept} kept, {moved} moved");
}

#[test]
fn the_near_targets_stage_draws_the_target_nearest_to_an_obstacle() {
    use crane_ppo::near_target_seed;
    let s = Arc::new(Scenario::by_name("unloading_tripods").unwrap());
    let p = &s.payload;
    let shape = p.shape();
    let gap = |t: &[f32]| {
        let c = crane_core::DVec3::new(f64::from(t[0]), f64::from(t[1]), f64::from(t[2]));
        s.scene
            .obstacle_distance(shape.as_ref(), &p.pose_at(c, p.yaw_rad))
            .unwrap()
    };
    let mut env = CraneEnv::new(Arc::clone(&s), ObsLayout::Paper).unwrap();
    let mut obs = [0.0f32; 10];
    let mut one = Vec::new();
    for seed in 0..40 {
        env.reset(seed, &mut obs);
        one.push(obs[3..6].to_vec());
    }
    env.set_target_draws(3);
    let (mut changed, mut sum_one, mut sum_three) = (0, 0.0, 0.0);
    for seed in 0..40u64 {
        env.reset(seed, &mut obs);
        let t = obs[3..6].to_vec();
        let own = &one[seed as usize];
        let expect = Task::sample(Arc::clone(&s), near_target_seed(&s, seed, 3)).target;
        assert_eq!(expect.as_vec3().to_array()[..], t[..], "seed {seed}");
        assert!(
            gap(&t) <= gap(own),
            "seed {seed}: {t:?} is further than {own:?}"
        );
        changed += usize::from(t != *own);
        sum_one += gap(own);
        sum_three += gap(&t);
    }
    assert!(changed > 10, "only {changed} of 40 targets changed");
    assert!(
        sum_three < 0.8 * sum_one,
        "mean gap {} vs {}",
        sum_three / 40.0,
        sum_one / 40.0
    );
    env.set_target_draws(1);
    env.reset(7, &mut obs);
    assert_eq!(obs[3..6], one[7], "back to the seed's own target");

    // A scene without obstacles draws as before.
    let free = Arc::new(Scenario::by_name("unloading_free").unwrap());
    for seed in 0..10 {
        assert_eq!(near_target_seed(&free, seed, 3), seed);
    }
}

/// The same recipe and seed write the same model file, byte for byte (the network's
/// parameter ids are numbered, not drawn).
#[test]
fn the_same_recipe_and_seed_write_the_same_model_bytes() {
    let dir = tmp("same-bytes");
    let recipe = tiny_recipe(&["loading_free"], 128, "");
    let model = |name: &str| {
        let out = dir.join(name);
        run(&recipe, &opts(&out)).unwrap();
        std::fs::read(out.join("model.ppo")).unwrap()
    };
    let (a, b) = (model("a"), model("b"));
    assert!(
        a == b,
        "two runs of one recipe and seed wrote different model.ppo files"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
