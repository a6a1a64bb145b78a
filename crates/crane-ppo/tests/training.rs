//! Training behaviour: PPO learns the point-mass task, a flipped gradient would not,
//! checkpoints round-trip bit for bit and refuse the wrong layout or version, and a seed
//! fixes the learning curve.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crane_core::{Action, Controller, Outcome, Scenario, Task};
use crane_ppo::{
    Checkpoint, CraneEnv, LayoutInfo, ObsLayout, PointMass, Policy, PpoConfig, PpoController,
    PpoEnv, PpoError, Trainer, env_info,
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
    Trainer::new(cfg, envs, point_layout(), toml::Table::new()).unwrap()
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
    let mut r = Trainer::resume(ckpt, vec![PointMass::default(); 8]).unwrap();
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
    // A checkpoint keeps both: version 2, the policy acts as the average, and a resumed
    // run continues the average from where it was.
    let dir = tmp("average");
    let path = dir.join("m.ppo");
    t.checkpoint().unwrap().save(&path).unwrap();
    let ckpt = Checkpoint::load(&path).unwrap();
    assert_eq!(ckpt.meta.format_version, 2);
    assert!(ckpt.averaged.is_some() && ckpt.optimizer.is_some());
    let b = Policy::load(&path, Some(&point_layout()))
        .unwrap()
        .act(&obs)
        .unwrap();
    assert_eq!(bits(&a), bits(&b));
    let mut r = Trainer::resume(ckpt.clone(), vec![PointMass::default(); 8]).unwrap();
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
    let e = Trainer::resume(lost, vec![PointMass::default(); 8])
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
    let r = Trainer::resume(back, vec![PointMass::default(); 8]).unwrap();
    assert!(r.averaged().is_none());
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
        env_info(&s, ObsLayout::Paper),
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
    let mut sim = crane_sim::Env::new(task.clone(), crane_sim::SimConfig::default()).unwrap();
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
    let info = c.policy().env_info();
    assert_eq!(
        info.get("scenario").and_then(|v| v.as_str()),
        Some("loading_free")
    );
    assert!(info.contains_key("p5"));
    assert_eq!(
        info.get("p4_on_swing_limit").and_then(toml::Value::as_bool),
        Some(s.reward.p4_on_swing_limit)
    );
    assert_eq!(
        info.get("p4_on_side_pull").and_then(toml::Value::as_bool),
        Some(s.reward.p4_on_side_pull)
    );
    assert_eq!(info.get("task").and_then(|v| v.as_str()), Some("loading"));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `[planners.ppo.curriculum]` is read and checked, and a stage's tolerance applies from
/// the next episode on.
#[test]
fn the_reach_curriculum_is_read_from_the_scenario_and_applied_at_reset() {
    use crane_ppo::{Curriculum, PpoScenarioConfig};
    let mut s = Scenario::by_name("loading_free").unwrap();
    // The shipped training scene carries the chosen curriculum; without the table none.
    assert!(
        PpoScenarioConfig::from_scenario(&s)
            .unwrap()
            .curriculum
            .is_some()
    );
    s.planners.remove("ppo");
    assert_eq!(
        PpoScenarioConfig::from_scenario(&s).unwrap().curriculum,
        None
    );
    let table: toml::Table =
        "init_log_std = -1.0\nanneal_lr = true\ngamma = 0.995\n[curriculum]\nreach_tol_m = [2.0, 1.0]\nadvance_success = 0.6\n"
            .parse()
            .unwrap();
    s.planners.insert("ppo".into(), table.into());
    let pc = PpoScenarioConfig::from_scenario(&s).unwrap();
    assert_eq!(pc.init_log_std, Some(-1.0));
    assert_eq!(pc.anneal_lr, Some(true));
    assert_eq!(pc.gamma, Some(0.995));
    let c = pc.curriculum.unwrap();
    assert_eq!(
        c,
        Curriculum {
            advance_success: 0.6,
            ..Curriculum::over(vec![2.0, 1.0])
        }
    );
    assert!(
        c.swing_term(0),
        "without swing_from_stage r2 counts from the start"
    );
    assert_eq!(c.tol(1, &s), 1.0);
    assert_eq!(c.tol(2, &s), s.limits.reach_tol_m);
    let rising: toml::Table = "[curriculum]\nreach_tol_m = [1.0, 2.0]\n".parse().unwrap();
    s.planners.insert("ppo".into(), rising.into());
    let e = PpoScenarioConfig::from_scenario(&s)
        .unwrap_err()
        .to_string();
    assert!(e.contains("reach_tol_m") && e.contains("decrease"), "{e}");
    let bad_gamma: toml::Table = "gamma = 1.5\n".parse().unwrap();
    s.planners.insert("ppo".into(), bad_gamma.into());
    let e = PpoScenarioConfig::from_scenario(&s)
        .unwrap_err()
        .to_string();
    assert!(e.contains("gamma"), "{e}");
    let typo: toml::Table = "[curriculum]\nreach_tol = [1.0]\n".parse().unwrap();
    s.planners.insert("ppo".into(), typo.into());
    assert!(PpoScenarioConfig::from_scenario(&s).is_err());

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

/// A curriculum that switches the swing term on at a stage: while it is off the reward is
/// exactly that of the scene with `p2 = 0`, from the next episode on, and it differs once
/// the rope leans; a stage that does not exist is refused.
#[test]
fn the_swing_term_is_switched_by_the_curriculum_at_reset() {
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

    let mut c = crane_ppo::Curriculum {
        swing_from_stage: Some(1),
        ..crane_ppo::Curriculum::over(vec![2.0, 1.0])
    };
    assert!(!c.swing_term(0) && c.swing_term(1) && c.swing_term(2));
    c.validate(&s).unwrap();
    c.swing_from_stage = Some(3);
    let e = c.validate(&s).unwrap_err().to_string();
    assert!(e.contains("swing_from_stage"), "{e}");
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
    let tripod = |o: &Option<Outcome>| matches!(o, Some(Outcome::Collision { with }) if with.starts_with("tripod"));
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

    let mut c = crane_ppo::Curriculum {
        obstacle_scale: Some(vec![0.5, 0.8]),
        ..crane_ppo::Curriculum::over(vec![2.0, 1.0])
    };
    c.validate(&s).unwrap();
    assert_eq!(
        [0, 1, 2, 3].map(|k| c.obstacle_scale(k)),
        [0.5, 0.8, 1.0, 1.0],
        "the scenario's own final stage has the obstacles as given"
    );
    for bad in [vec![0.5], vec![0.5, 1.2], vec![0.0, 1.0]] {
        c.obstacle_scale = Some(bad.clone());
        let e = c.validate(&s).unwrap_err().to_string();
        assert!(e.contains("obstacle_scale"), "{bad:?}: {e}");
    }
}

/// A reward term set by the curriculum holds from the next episode on: the episode that
/// ends on a tripod costs the stage's p4 instead of the scene's, every other step's reward
/// stays the same, and with no terms the scene's reward is back; the curriculum's terms
/// per stage, and its refusals (a stage that does not exist, a wrong sign, bad text).
#[test]
fn a_reward_term_is_set_by_the_curriculum_from_its_stage() {
    use crane_ppo::{Curriculum, StageReward};
    let s = Arc::new(Scenario::by_name("unloading_tripods").unwrap());
    let mut env = CraneEnv::new(Arc::clone(&s), ObsLayout::Paper).unwrap();
    let mut obs = [0.0f32; 10];
    // It ends on a tripod of the scene as given.
    let run = low_lift_past_the_tripods;
    let (given, end) = run(&mut env, &mut obs);
    assert!(
        matches!(&end, Some(Outcome::Collision { with }) if with.starts_with("tripod")),
        "{end:?}"
    );
    assert_eq!(s.reward.p4, -50.0, "the scene's collision penalty");
    env.set_stage_reward(&[("p4".into(), "-200".into())])
        .unwrap();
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
    env.set_stage_reward(&[]).unwrap();
    assert_eq!(run(&mut env, &mut obs).0, given, "the scene's reward again");

    let r: StageReward = "2:p4=-200".parse().unwrap();
    assert_eq!((r.from_stage, &*r.term, &*r.value), (2, "p4", "-200"));
    let mut c = Curriculum {
        stage_reward: vec![r, "1:p5=500".parse().unwrap(), "2:p5=300".parse().unwrap()],
        ..Curriculum::over(vec![2.0, 1.0])
    };
    c.validate(&s).unwrap();
    let t = |k| c.reward_terms(k);
    assert!(t(0).is_empty());
    assert_eq!(t(1), [("p5".to_string(), "500".to_string())]);
    assert_eq!(
        t(2).len(),
        3,
        "all terms from stage 2 on, in order: {:?}",
        t(2)
    );
    for bad in ["3:p4=-200", "1:p4=200", "1:p9=1"] {
        c.stage_reward = vec![bad.parse().unwrap()];
        let e = c.validate(&s).unwrap_err().to_string();
        assert!(e.contains("stage_reward"), "{bad}: {e}");
    }
    for bad in ["p4=-200", "x:p4=-200", "1:p4"] {
        let e = bad.parse::<StageReward>().unwrap_err().to_string();
        assert!(e.contains("STAGE:TERM=VALUE"), "{bad}: {e}");
    }
}

/// `train-ppo`'s arguments for a tiny run on `scenario` (two environments, 64-step
/// rollouts, one epoch), then `extra`, quiet, writing to `out`.
fn tiny_run(scenario: &str, extra: &[&str], out: &Path) -> Vec<String> {
    let base = [
        "train-ppo",
        "--scenario",
        scenario,
        "--n-envs",
        "2",
        "--n-steps",
        "64",
        "--minibatch-size",
        "32",
        "--n-epochs",
        "1",
    ];
    let mut argv: Vec<String> = base.iter().chain(extra).map(|s| s.to_string()).collect();
    argv.extend(["--quiet".into(), "--out".into(), out.display().to_string()]);
    argv
}

/// Options of a tiny run with one curriculum stage before the scenes' own, which ends
/// after 64 steps, and no checkpoint selection.
const ONE_STAGE: [&str; 6] = [
    "--validation-episodes",
    "0",
    "--reach-curriculum",
    "2",
    "--curriculum-max-stage-steps",
    "64",
];

/// `train-ppo` with `argv` fails before training with an error that names `want`, and
/// writes no model to `out`.
fn assert_refused(argv: &[String], want: &str, out: &Path) {
    use clap::Parser;
    let e = crane_ppo::cli::run(&crane_ppo::cli::Args::try_parse_from(argv).unwrap(), None)
        .unwrap_err();
    assert!(e.to_string().contains(want), "{argv:?}: {e}");
    assert!(!out.join("model.ppo").exists());
}

/// `train-ppo`'s code path end to end on a tiny run: the output files, the refusal to
/// overwrite a model, and a resume that continues the step count and the curve.
#[test]
fn the_command_line_writes_its_outputs_and_resumes() {
    use clap::Parser;
    use crane_ppo::cli::{Args, run};
    let dir = tmp("cli");
    let out = dir.join("run");
    let argv = tiny_run(
        "loading_free",
        &["--checkpoint-every", "128", "--validation-episodes", "3"],
        &out,
    );
    let mut first = argv.clone();
    first.extend(["--steps".into(), "128".into()]);
    // A reward term given on the command line that is not TERM=VALUE, or has the wrong
    // sign, is refused before training.
    for bad in ["p5", "p3=0.5"] {
        let mut a = first.clone();
        a.extend(["--reward".into(), bad.into()]);
        assert_refused(&a, "reward", &out);
    }
    // A swing-term stage or obstacle scales without the stages they apply to, or that do not
    // fit them, are refused.
    for (extra, want) in [
        (
            &["--curriculum-swing-from-stage", "1"][..],
            "--reach-curriculum",
        ),
        (
            &[
                "--reach-curriculum",
                "2",
                "--curriculum-swing-from-stage",
                "2",
            ][..],
            "swing_from_stage",
        ),
        (
            &["--curriculum-obstacle-scale", "0.5"][..],
            "--reach-curriculum",
        ),
        (
            &[
                "--reach-curriculum",
                "2",
                "--curriculum-obstacle-scale",
                "0.5,0.8",
            ][..],
            "obstacle_scale",
        ),
        (
            &["--curriculum-reward", "1:p4=-200"][..],
            "--reach-curriculum",
        ),
        (
            &[
                "--reach-curriculum",
                "2",
                "--curriculum-reward",
                "2:p4=-200",
            ][..],
            "stage_reward",
        ),
        (
            &["--reach-curriculum", "2", "--curriculum-reward", "1:p4=200"][..],
            "stage_reward",
        ),
        (
            &["--curriculum-obstacle-shift", "1"][..],
            "--reach-curriculum",
        ),
        (
            &["--reach-curriculum", "2", "--curriculum-obstacle-shift=-1"][..],
            "obstacle_shift_m",
        ),
        (
            &["--curriculum-near-targets", "0:2"][..],
            "--reach-curriculum",
        ),
        (
            &[
                "--reach-curriculum",
                "2",
                "--curriculum-near-targets",
                "2:2",
            ][..],
            "near_targets",
        ),
        (
            &["--reach-curriculum", "2", "--curriculum-near-targets", "2"][..],
            "near_targets",
        ),
        (
            &["--curriculum-final-tol", "0.25"][..],
            "--reach-curriculum",
        ),
        (
            &["--reach-curriculum", "2", "--curriculum-final-tol", "0.5"][..],
            "final_reach_tol_m",
        ),
    ] {
        let mut a = first.clone();
        a.extend(extra.iter().map(|s| s.to_string()));
        assert_refused(&a, want, &out);
    }
    first.extend(["--reward".into(), "p5=321,p4_on_side_pull=false".into()]);
    let args = Args::try_parse_from(&first).unwrap();
    assert_eq!(args.layout, ObsLayout::Paper);
    let sum = run(&args, None).unwrap();
    assert_eq!(sum.steps, 128);
    // The checkpoint records the reward it was trained with, not the file's (loading_free
    // has p5 = 500 and the side-pull penalty on).
    let env = Checkpoint::load(&out.join("model.ppo")).unwrap().meta.env;
    assert_eq!(env["p5"].as_float(), Some(321.0));
    assert_eq!(env["p4_on_side_pull"].as_bool(), Some(false));
    assert!(sum.steps_per_s > 0.0);
    for f in [
        "model.ppo",
        "learning_curve.csv",
        "run.toml",
        "checkpoints/step_128.ppo",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let e = run(&args, None).unwrap_err().to_string();
    assert!(e.contains("already holds a model"), "{e}");

    let mut resume = argv.clone();
    resume.extend([
        "--steps".into(),
        "192".into(),
        "--resume".into(),
        out.join("checkpoints/step_128.ppo").display().to_string(),
    ]);
    // Resuming without the reward the run was trained with is refused.
    let e = run(&Args::try_parse_from(&resume).unwrap(), None).unwrap_err();
    assert!(e.to_string().contains("p5 = 321"), "{e}");
    resume.extend(["--reward".into(), "p5=321,p4_on_side_pull=false".into()]);
    let sum = run(&Args::try_parse_from(&resume).unwrap(), None).unwrap();
    assert_eq!(sum.steps, 64);
    let m = Checkpoint::load(&out.join("model.ppo")).unwrap();
    assert_eq!(m.meta.progress.steps_done, 192);
    // The model was chosen among both checkpoints on validation targets; two untrained
    // policies tie (no success), and a tie goes to the later one.
    let run_toml: toml::Table = std::fs::read_to_string(out.join("run.toml"))
        .unwrap()
        .parse()
        .unwrap();
    let sel = run_toml["selection"].as_table().unwrap();
    let steps: Vec<i64> = sel["candidates"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["steps"].as_integer().unwrap())
        .collect();
    assert_eq!(steps, [128, 192]);
    assert_eq!(sel["chosen_steps"].as_integer(), Some(192));
    assert_eq!(sel["validation_episodes"].as_integer(), Some(3));
    // A paper-layout checkpoint is refused for an extended-layout run.
    let mut wrong = resume.clone();
    wrong.extend(["--layout".into(), "extended".into()]);
    let e = run(&Args::try_parse_from(&wrong).unwrap(), None).unwrap_err();
    assert!(matches!(e, PpoError::LayoutMismatch { .. }), "{e}");
    assert!(Args::try_parse_from(["train-ppo", "--scenario", "x", "--layout", "bogus"]).is_err());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A final stage below the scenes' tolerance: checked against the scene and the stages,
/// it is the tolerance after the last listed stage, and a run that reaches that stage
/// trains at it and records it.
#[test]
fn the_final_stage_can_ask_for_a_margin_below_the_scenes_tolerance() {
    use clap::Parser;
    use crane_ppo::Curriculum;
    use crane_ppo::cli::{Args, run};
    let s = Scenario::by_name("unloading_free").unwrap();
    assert_eq!(s.limits.reach_tol_m, 0.3);
    let mut c = Curriculum {
        final_reach_tol_m: Some(0.25),
        ..Curriculum::over(vec![2.0, 1.0])
    };
    c.validate(&s).unwrap();
    assert_eq!(c.tol(1, &s), 1.0);
    assert_eq!(c.tol(2, &s), 0.25);
    assert_eq!(c.tol(9, &s), 0.25);
    // A stage between the final tolerance and the scene's is allowed with it, not without.
    c.reach_tol_m = vec![2.0, 0.28];
    c.validate(&s).unwrap();
    let e = Curriculum::over(vec![2.0, 0.28])
        .validate(&s)
        .unwrap_err()
        .to_string();
    assert!(e.contains("decrease"), "{e}");
    c.reach_tol_m = vec![2.0, 0.25];
    let e = c.validate(&s).unwrap_err().to_string();
    assert!(e.contains("decrease"), "{e}");
    for bad in [0.0, -0.1, 0.31, f64::NAN, f64::INFINITY] {
        c.final_reach_tol_m = Some(bad);
        let e = c.validate(&s).unwrap_err().to_string();
        assert!(e.contains("final_reach_tol_m"), "{bad}: {e}");
    }

    let dir = tmp("final-tol");
    let out = dir.join("run");
    let a = tiny_run(
        "unloading_free",
        &[
            &["--steps", "128"][..],
            &ONE_STAGE,
            &["--curriculum-final-tol", "0.25"],
        ]
        .concat(),
        &out,
    );
    run(&Args::try_parse_from(&a).unwrap(), None).unwrap();
    let run_toml: toml::Table = std::fs::read_to_string(out.join("run.toml"))
        .unwrap()
        .parse()
        .unwrap();
    let stages = run_toml["curriculum_stages"].as_array().unwrap();
    assert_eq!(stages.len(), 1, "{stages:?}");
    assert_eq!(stages[0]["stage"].as_integer(), Some(1));
    assert_eq!(stages[0]["reach_tol_m"].as_float(), Some(0.25));
    let m = Checkpoint::load(&out.join("model.ppo")).unwrap();
    let rec = m.meta.env["curriculum"]["final_reach_tol_m"].as_float();
    assert_eq!(rec, Some(0.25));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A cap on the log std from a stage on: the stages' caps (a later one wins), the checks
/// and the parse, and a tiny run whose policy's std is held at the cap from that stage on,
/// recorded in its stage row and its checkpoint; without stages the option is refused.
#[test]
fn a_log_std_cap_holds_the_exploration_noise_from_its_stage() {
    use clap::Parser;
    use crane_ppo::cli::{Args, run};
    use crane_ppo::{Curriculum, StageLogStd};
    let s = Scenario::by_name("unloading_free").unwrap();
    let cap = |from_stage, max: &[f64]| StageLogStd {
        from_stage,
        max: max.to_vec(),
    };
    let inf = f64::INFINITY;
    let mut c = Curriculum {
        log_std_cap: vec![cap(1, &[-2.0]), cap(2, &[-3.0]), cap(2, &[-2.5, -2.5, inf])],
        ..Curriculum::over(vec![2.0, 1.0])
    };
    c.validate(&s).unwrap();
    assert_eq!(c.log_std_cap(0), None);
    assert_eq!(c.log_std_cap(1), Some(&[-2.0][..]));
    assert_eq!(c.log_std_cap(2), Some(&[-2.5, -2.5, inf][..]));
    assert_eq!(c.log_std_cap(7), Some(&[-2.5, -2.5, inf][..]));
    c.log_std_cap = vec![cap(3, &[-2.0])];
    let e = c.validate(&s).unwrap_err().to_string();
    assert!(e.contains("stage 3 does not exist"), "{e}");
    for bad in [&[f64::NAN][..], &[-inf], &[-2.0, -2.0], &[]] {
        c.log_std_cap = vec![cap(1, bad)];
        let e = c.validate(&s).unwrap_err().to_string();
        assert!(e.contains("log_std_cap"), "{bad:?}: {e}");
    }
    assert_eq!("4: -1.8".parse::<StageLogStd>().unwrap(), cap(4, &[-1.8]));
    let axes = "4:-1.8/-1.9/inf".parse::<StageLogStd>().unwrap();
    assert_eq!(axes, cap(4, &[-1.8, -1.9, inf]));
    for bad in ["-1.8", "x:-1.8", "4:low", "4:-1.8/"] {
        let e = bad.parse::<StageLogStd>().unwrap_err().to_string();
        assert!(e.contains("STAGE:MAX"), "{bad}: {e}");
    }

    let dir = tmp("log-std-cap");
    let std_of = |out: &Path| {
        let p =
            crane_ppo::Policy::from_checkpoint(Checkpoint::load(&out.join("model.ppo")).unwrap())
                .unwrap();
        crane_ppo::model::FastNet::new(p.network()).log_std
    };
    let stage = [&["--steps", "256"][..], &ONE_STAGE].concat();
    let free = dir.join("free");
    run(
        &Args::try_parse_from(tiny_run("unloading_free", &stage, &free)).unwrap(),
        None,
    )
    .unwrap();
    // The scene's initial log std is -1; a few tiny updates move it by little.
    assert!(
        std_of(&free).iter().all(|l| *l > -1.1),
        "{:?}",
        std_of(&free)
    );
    let capped = dir.join("capped");
    let mut extra = stage.to_vec();
    // The x and y components capped, z as learned.
    extra.extend(["--curriculum-log-std", "1:-2.5/-2.5/inf"]);
    run(
        &Args::try_parse_from(tiny_run("unloading_free", &extra, &capped)).unwrap(),
        None,
    )
    .unwrap();
    // Capped before each of the rollouts of stage 1; the last update moves it by little.
    let l = std_of(&capped);
    assert!(l[..2].iter().all(|l| (-2.52..=-2.48).contains(l)), "{l:?}");
    assert!(l[2] > -1.1, "{l:?}");
    let run_toml: toml::Table = std::fs::read_to_string(capped.join("run.toml"))
        .unwrap()
        .parse()
        .unwrap();
    let stages = run_toml["curriculum_stages"].as_array().unwrap();
    let row = stages[0]["log_std_cap"].as_array().unwrap();
    let row: Vec<f64> = row.iter().map(|v| v.as_float().unwrap()).collect();
    assert_eq!(row, [-2.5, -2.5, inf], "{stages:?}");
    let m = Checkpoint::load(&capped.join("model.ppo")).unwrap();
    let rec = &m.meta.env["curriculum"]["log_std_cap"][0]["max"][1];
    assert_eq!(rec.as_float(), Some(-2.5), "{rec:?}");
    let out = dir.join("refused");
    let a = tiny_run("unloading_free", &["--curriculum-log-std", "0:-2"], &out);
    assert_refused(&a, "--reach-curriculum", &out);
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
    use crane_ppo::{Curriculum, SceneWeights};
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

    let w: SceneWeights = "6:1, 1,2".parse().unwrap();
    assert_eq!(w.from_stage, 6);
    assert_eq!(w.weights, [1.0, 1.0, 2.0]);
    for bad in ["1,1,2", "6:1,x,2", "x:1"] {
        let e = bad.parse::<SceneWeights>().unwrap_err().to_string();
        assert!(e.contains("scene_weights"), "{bad}: {e}");
    }
    let mut c = Curriculum {
        scene_weights: Some(SceneWeights {
            from_stage: 1,
            weights: vec![1.0, 1.0, 2.0],
        }),
        ..Curriculum::over(vec![2.0])
    };
    c.validate_mix(&mix).unwrap();
    assert_eq!(c.scene_weights(0), None);
    assert_eq!(c.scene_weights(1), Some(&[1.0, 1.0, 2.0][..]));
    let e = c.validate_mix(&mix[..2]).unwrap_err().to_string();
    assert!(e.contains("3 weights for 2 scenes"), "{e}");
    for bad in [vec![1.0, -1.0, 2.0], vec![0.0; 3], vec![1.0, f64::NAN, 1.0]] {
        c.scene_weights.as_mut().unwrap().weights = bad.clone();
        let e = c.validate_mix(&mix).unwrap_err().to_string();
        assert!(e.contains("scene_weights"), "{bad:?}: {e}");
    }
    c.scene_weights = Some(SceneWeights {
        from_stage: 2,
        weights: vec![1.0; 3],
    });
    let e = c.validate_mix(&mix).unwrap_err().to_string();
    assert!(e.contains("stage 2 does not exist"), "{e}");

    // On the command line: without stages, or not one weight per scene, refused.
    let dir = tmp("scene-weights");
    let out = dir.join("run");
    for (extra, want) in [
        (
            &["--curriculum-scene-weights", "0:1,2"][..],
            "--reach-curriculum",
        ),
        (
            &[
                "--reach-curriculum",
                "2",
                "--curriculum-scene-weights",
                "1:1,2,3",
            ][..],
            "3 weights for 2 scenes",
        ),
    ] {
        let mut e = vec!["--steps", "64"];
        e.extend(extra);
        let a = tiny_run("unloading_free,unloading_lidar", &e, &out);
        assert_refused(&a, want, &out);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A checkpoint records the task kind it was trained for, `mixed` for a mix of both.
#[test]
fn the_environment_description_records_the_task() {
    let scene = |n: &str| Arc::new(Scenario::by_name(n).unwrap());
    let task = |names: &[&str]| {
        let mix: Vec<_> = names.iter().map(|n| scene(n)).collect();
        let info = crane_ppo::mix_info(&mix, ObsLayout::Paper);
        info.get("task")
            .and_then(|v| v.as_str())
            .map(str::to_string)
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
/// scene as given again; a negative or infinite bound is refused.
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
            matches!(&end, Some(Outcome::Collision { with }) if with.starts_with("tripod")),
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

    let mut c = crane_ppo::Curriculum {
        obstacle_shift_m: Some(1.0),
        ..crane_ppo::Curriculum::over(vec![2.0, 1.0])
    };
    c.validate(&s).unwrap();
    assert_eq!(c.obstacle_shift(), 1.0);
    for bad in [-0.5, f64::INFINITY, f64::NAN] {
        c.obstacle_shift_m = Some(bad);
        let e = c.validate(&s).unwrap_err().to_string();
        assert!(e.contains("obstacle_shift_m"), "{bad}: {e}");
    }
}

#[test]
fn the_near_targets_stage_draws_the_target_nearest_to_an_obstacle() {
    use crane_ppo::{NearTargets, near_target_seed};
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

    let mut c = crane_ppo::Curriculum {
        near_targets: Some("2:3".parse().unwrap()),
        ..crane_ppo::Curriculum::over(vec![2.0, 1.0])
    };
    c.validate(&s).unwrap();
    assert_eq!(
        (c.target_draws(0), c.target_draws(1), c.target_draws(2)),
        (1, 1, 3)
    );
    for bad in [
        NearTargets {
            from_stage: 3,
            draws: 2,
        },
        NearTargets {
            from_stage: 1,
            draws: 0,
        },
    ] {
        c.near_targets = Some(bad);
        let e = c.validate(&s).unwrap_err().to_string();
        assert!(e.contains("near_targets"), "{bad:?}: {e}");
    }
    for bad in ["4", "a:2", "1:-1"] {
        assert!(bad.parse::<NearTargets>().is_err(), "{bad}");
    }
}
