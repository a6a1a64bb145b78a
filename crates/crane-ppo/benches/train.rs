//! Training speed against the simulator's own, in one run on the same machine:
//! `cargo bench -p crane-ppo --bench train [-- --recipe FILE --steps N --threads T
//! --gradient burn|plain]` (defaults: `recipes/model1_loading.toml`, 65,536 steps, 2
//! threads, the recipe's gradient).
//!
//! It first steps the recipe's training environment ([`CraneEnv`] over its scenes, as
//! training does) on one thread with uniform random actions for as many steps, then trains
//! the recipe for those steps (a checkpoint every quarter of them, then the model
//! selection on the recipe's validation targets), and prints lines a script can read:
//!
//! ```text
//! env_steps_per_s_1thread <steps/s>
//! train_steps_per_s <steps/s, training loop only>
//! ratio <train / env>
//! phase rollout_env_s <s>      environment stepping
//! phase rollout_policy_s <s>   policy forward passes, noise and bookkeeping
//! phase update_grad_s <s>      the loss's forward and backward passes
//! phase update_optim_s <s>     the optimiser's steps
//! phase checkpoint_s <s>
//! phase selection_s <s>
//! selection_share <selection / training loop>
//! wall_s <s, selection included>
//! ```
#![allow(clippy::print_stdout, clippy::print_stderr, missing_docs)]

use std::path::{Path, PathBuf};
use std::time::Instant;

use crane_ppo::{CraneEnv, Gradient, PpoEnv, Recipe, RunOptions, train};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

struct Args {
    recipe: PathBuf,
    steps: u64,
    threads: usize,
    gradient: Option<Gradient>,
}

fn args() -> Args {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut a = Args {
        recipe: root.join("recipes/model1_loading.toml"),
        steps: 65_536,
        threads: 2,
        gradient: None,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().unwrap_or_else(|| panic!("{flag} needs a value"));
        match flag.as_str() {
            "--recipe" => a.recipe = PathBuf::from(value()),
            "--steps" => a.steps = value().parse().expect("--steps N"),
            "--threads" => a.threads = value().parse().expect("--threads T"),
            "--gradient" => {
                a.gradient = Some(match value().as_str() {
                    "burn" => Gradient::Burn,
                    "plain" => Gradient::Plain,
                    other => panic!("--gradient burn|plain, not {other}"),
                });
            }
            // cargo bench passes --bench to every target.
            "--bench" => {}
            other => panic!("unknown argument {other}"),
        }
    }
    a
}

fn main() {
    let a = args();
    let mut loaded = Recipe::load(&a.recipe).unwrap_or_else(|e| panic!("{e}"));
    let r = &mut loaded.recipe;
    r.steps = a.steps;
    r.checkpoint_every = (a.steps / 4).max(1);
    if let Some(g) = a.gradient {
        r.ppo.0.gradient = g;
    }
    eprintln!(
        "recipe {} ({} steps, gradient {:?}, {} threads)",
        a.recipe.display(),
        a.steps,
        r.ppo.0.gradient,
        a.threads
    );

    // The environment alone, one thread, on the training scenes.
    let mut env = CraneEnv::mix(&loaded.scenes, r.layout).unwrap_or_else(|e| panic!("{e}"));
    let (d, n_act) = (env.obs_dim(), env.act_dim());
    let mut obs = vec![0.0f32; d];
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    env.reset(0, &mut obs);
    let mut action = vec![0.0f32; n_act];
    let mut episode = 0;
    let t0 = Instant::now();
    for _ in 0..a.steps {
        for x in &mut action {
            *x = rng.random_range(-1.0..1.0);
        }
        if env.step(&action, &mut obs).ended() {
            episode += 1;
            env.reset(episode, &mut obs);
        }
    }
    let env_rate = a.steps as f64 / t0.elapsed().as_secs_f64();

    let out = std::env::temp_dir().join(format!("crane-bench-train-{}", std::process::id()));
    let opts = RunOptions {
        seed: 0,
        out: out.clone(),
        threads: a.threads,
        resume: None,
        stop_at: None,
        force: true,
    };
    let t1 = Instant::now();
    let run = train(&loaded, &opts, &mut |_| {}).unwrap_or_else(|e| panic!("{e}"));
    let wall = t1.elapsed().as_secs_f64();
    let _ = std::fs::remove_dir_all(&out);
    let rec = &run.record;
    let selection_s = rec.selection.as_ref().map_or(0.0, |s| s.wall_s);
    println!("env_steps_per_s_1thread {env_rate:.1}");
    println!("train_steps_per_s {:.1}", rec.train_steps_per_s);
    println!("ratio {:.3}", rec.train_steps_per_s / env_rate);
    println!("phase rollout_env_s {:.3}", rec.rollout_env_s);
    println!(
        "phase rollout_policy_s {:.3}",
        rec.rollout_s - rec.rollout_env_s
    );
    println!(
        "phase update_grad_s {:.3}",
        rec.update_s - rec.update_optim_s
    );
    println!("phase update_optim_s {:.3}", rec.update_optim_s);
    println!("phase checkpoint_s {:.3}", rec.checkpoint_s);
    println!("phase selection_s {selection_s:.3}");
    println!("selection_share {:.3}", selection_s / rec.wall_s.max(1e-9));
    println!("wall_s {wall:.3}");
}
