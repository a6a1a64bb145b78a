//! Environment steps per second, single thread, for each scenario with its own rope and
//! with 2, 4, 8 and 16 links. Run: `cargo bench -p crane-sim --bench env_step`.
//!
//! `cargo bench -p crane-sim --bench env_step -- --sweep` instead measures the solver
//! settings behind the defaults: for each (physics steps per control step, solver
//! iterations, PGS sweeps, links) the peak rope stretch while the tip slews at
//! 1 m/s^2 up to 1 m/s and stops, and the env steps per second.
//!
//! The action stream imitates a policy in training: a noisy move that lifts the payload
//! and heads for the target, seeded; episodes are reset (and the reset paid for) when
//! they end. Each configuration is timed three times and the best run is reported,
//! since this machine is shared and noisy.
#![allow(clippy::print_stdout, missing_docs)]

use std::sync::Arc;
use std::time::Instant;

use crane_core::{Action, DVec3, Scenario, Task};
use crane_sim::{Env, SimConfig};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const SCENARIOS: [&str; 5] = [
    "loading_free",
    "loading_lidar",
    "loading_fence",
    "unloading_free",
    "unloading_fence",
];

fn run(s: &Arc<Scenario>, links: Option<u32>, steps: u32) -> f64 {
    let cfg = SimConfig {
        rope_links: links,
        ..SimConfig::default()
    };
    run_with(s, cfg, steps)
}

fn run_with(s: &Arc<Scenario>, cfg: SimConfig, steps: u32) -> f64 {
    let mut env = Env::new(Task::sample(Arc::clone(s), 0), cfg).expect("env");
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut seed = 0;
    let m = s.limits.max_tip_step_m;
    let t0 = Instant::now();
    let mut obs = env.observe();
    for _ in 0..steps {
        let lift = obs.payload_pos.z < obs.target.z + 1.0 && obs.step < 30;
        let goal = if lift {
            obs.tip_pos + DVec3::Z
        } else {
            s.tip_for(obs.target)
        };
        let noise = DVec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        ) * (0.3 * m);
        let st = env.step(Action::TipDelta((goal - obs.tip_pos) * 0.3 + noise));
        obs = if st.terminated.is_some() || st.truncated {
            seed += 1;
            env.reset(seed)
        } else {
            st.obs
        };
    }
    f64::from(steps) / t0.elapsed().as_secs_f64()
}

fn best_of_three(s: &Arc<Scenario>, links: Option<u32>) -> f64 {
    let steps = 3000;
    run(s, links, 300); // warm-up
    (0..3).map(|_| run(s, links, steps)).fold(0.0, f64::max)
}

fn sweep() {
    println!(
        "# solver sweep on unloading_free: peak rope stretch under a 1 m/s^2 slew, env steps/s"
    );
    let base = Scenario::by_name("unloading_free").expect("scenario");
    for (substeps, iters, pgs) in [
        (6, 4, 4),
        (6, 4, 1),
        (6, 8, 1),
        (6, 2, 4),
        (3, 4, 4),
        (3, 8, 4),
        (12, 4, 1),
        (12, 4, 4),
    ] {
        for links in [2u32, 3, 4, 8] {
            let mut s = base.clone();
            s.limits.physics_substeps = substeps;
            let s = Arc::new(s);
            let cfg = SimConfig {
                solver_iterations: iters,
                pgs_iterations: pgs,
                rope_links: Some(links),
                ..SimConfig::default()
            };
            let stretch = crane_sim::probe::peak_stretch_under_slew(&s, &cfg);
            let speed = run_with(&s, cfg, 1500);
            println!(
                "solver_sweep substeps={substeps} iterations={iters} pgs={pgs} links={links} stretch_pct={:.3} env_steps_per_s={speed:.0}",
                stretch * 100.0
            );
        }
    }
}

fn main() {
    if std::env::args().any(|a| a == "--sweep") {
        sweep();
        return;
    }
    println!("# env steps/s, single thread, best of 3 runs of 3000 steps (resets included)");
    for name in SCENARIOS {
        let s = Arc::new(Scenario::by_name(name).expect("scenario"));
        let default_links = s.rope.links;
        let base = best_of_three(&s, None);
        println!(
            "env_steps_per_s scenario={name} links={default_links} default=yes value={base:.0}"
        );
        for links in [2u32, 4, 8, 16] {
            if links == default_links {
                continue;
            }
            let v = best_of_three(&s, Some(links));
            println!(
                "env_steps_per_s scenario={name} links={links} default=no value={v:.0}  # {:.1} us/step, {:.2}x the default's cost",
                1e6 / v,
                base / v
            );
        }
    }
}
