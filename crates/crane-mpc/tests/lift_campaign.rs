//! 100 seeded targets on `loading_free` and `unloading_free`: `direct-mpc` reaches at
//! least 98 % of them without collision, its largest swing stays under theta_thr and
//! its residual swing at arrival under 1 degree; against `direct-track` on the same
//! targets, its peak swing is at least 50 % lower and its time to target at most 25 %
//! longer (means over the targets both reach).
//!
//! About 25 s for both scenarios in a dev build too (the simulation and the solver are
//! dependencies, which the workspace optimises in dev builds), so it runs with the
//! rest of `cargo test`.

#![allow(clippy::print_stderr)]

use std::sync::Arc;

use crane_core::{Outcome, Scenario, Task};
use crane_mpc::{MpcConfig, TrackConfig, direct_mpc, tracker};
use crane_sim::{Env, RunOptions, SimConfig, run_task};

const EPISODES: u64 = 100;

fn campaign(name: &str) {
    let s = Arc::new(Scenario::by_name(name).expect("scenario"));
    let mut mpc = direct_mpc(MpcConfig::from_scenario(&s).expect("mpc config")).expect("mpc");
    let mut trk = tracker(TrackConfig::from_scenario(&s).expect("track config")).expect("track");
    let mut env = Env::new(Task::sample(Arc::clone(&s), 0), SimConfig::default()).expect("env");
    let thr = s.limits.theta_thr_deg;
    let mut reached = 0;
    let mut collisions = Vec::new();
    let mut failures = Vec::new();
    let (mut paired, mut t_mpc, mut t_trk, mut sw_mpc, mut sw_trk) = (0, 0.0, 0.0, 0.0, 0.0);
    let (mut worst_swing, mut worst_residual, mut fallbacks) = (0.0f64, 0.0f64, 0);
    for seed in 0..EPISODES {
        let task = Task::sample(Arc::clone(&s), seed);
        let m = run_task(
            &mut env,
            &mut mpc,
            task.clone(),
            None,
            RunOptions::default(),
        );
        let t = run_task(&mut env, &mut trk, task, None, RunOptions::default());
        fallbacks += m.metrics.fallbacks;
        worst_swing = worst_swing.max(m.metrics.max_swing_deg);
        assert!(
            m.metrics.max_swing_deg < thr,
            "seed {seed}: swing {:.2} deg over theta_thr {thr}",
            m.metrics.max_swing_deg
        );
        match &m.outcome {
            Outcome::Reached => {
                reached += 1;
                worst_residual = worst_residual.max(m.metrics.residual_swing_deg);
                assert!(
                    m.metrics.residual_swing_deg < 1.0,
                    "seed {seed}: residual swing {:.2} deg at arrival",
                    m.metrics.residual_swing_deg
                );
            }
            Outcome::Collision { with, .. } => collisions.push((seed, with.clone())),
            other => failures.push((seed, other.clone())),
        }
        if m.outcome.is_success() && t.outcome.is_success() {
            paired += 1;
            t_mpc += m.metrics.time_s;
            t_trk += t.metrics.time_s;
            sw_mpc += m.metrics.max_swing_deg;
            sw_trk += t.metrics.max_swing_deg;
        }
    }
    let n = f64::from(paired.max(1));
    eprintln!(
        "{name}: direct-mpc reached {reached}/{EPISODES} (fallbacks {fallbacks}, largest swing \
         {worst_swing:.2} deg, largest residual {worst_residual:.2} deg); on {paired} targets \
         both reached: time {:.2} s vs direct-track {:.2} s ({:+.1} %), peak swing {:.2} deg \
         vs {:.2} deg ({:+.1} %)",
        t_mpc / n,
        t_trk / n,
        100.0 * (t_mpc / t_trk - 1.0),
        sw_mpc / n,
        sw_trk / n,
        100.0 * (sw_mpc / sw_trk - 1.0)
    );
    assert!(collisions.is_empty(), "collisions: {collisions:?}");
    assert!(
        reached >= 98,
        "reached {reached}/{EPISODES}; failed: {failures:?}"
    );
    assert!(
        paired >= 90,
        "direct-track reached too few targets to compare: {paired}"
    );
    assert!(
        sw_mpc <= 0.5 * sw_trk,
        "peak swing {sw_mpc} vs {sw_trk} (sums)"
    );
    assert!(t_mpc <= 1.25 * t_trk, "time {t_mpc} vs {t_trk} (sums)");
}

#[test]
fn direct_mpc_on_loading_free_100_targets() {
    campaign("loading_free");
}

#[test]
fn direct_mpc_on_unloading_free_100_targets() {
    campaign("unloading_free");
}
