//! Time per control decision of the MPC: one `Controller::act` (state estimate, QP
//! update and solve, command shaping; the solver build at reset excluded), at horizons
//! N = 10, 20, 30 (the default) and 40 with the default 8 knots, over closed-loop
//! episodes of `direct-mpc` on `loading_free` and `unloading_free` (4 targets each).
//!
//! `cargo bench -p crane-mpc --bench decision` prints, per horizon:
//! `mpc_decision_ms horizon=<N> median=<ms> p95=<ms>`, then the decision count, the
//! mean solver iterations and the fallbacks. Wall-clock times: on a shared machine the
//! 95th percentile carries the other processes' preemptions.
#![allow(clippy::print_stdout, missing_docs)]

use std::sync::Arc;
use std::time::Instant;

use crane_core::{Controller, Scenario, Task};
use crane_mpc::{MpcConfig, direct_mpc};
use crane_sim::{Env, SimConfig};

/// Episodes per scenario and horizon.
const EPISODES: u64 = 4;

fn percentile(sorted: &[f64], p: f64) -> f64 {
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

fn main() {
    let scenarios: Vec<Arc<Scenario>> = ["loading_free", "unloading_free"]
        .iter()
        .map(|n| Arc::new(Scenario::by_name(n).unwrap_or_else(|e| panic!("{n}: {e}"))))
        .collect();
    for horizon in [10usize, 20, 30, 40] {
        let mut ms = Vec::new();
        let mut iters = 0u64;
        let mut fallbacks = 0u64;
        for s in &scenarios {
            let mut cfg = MpcConfig::from_scenario(s).unwrap_or_else(|e| panic!("{e}"));
            cfg.horizon = horizon;
            let mut ctrl = direct_mpc(cfg).unwrap_or_else(|e| panic!("{e}"));
            let mut env = Env::new(Task::sample(Arc::clone(s), 0), SimConfig::default())
                .unwrap_or_else(|e| panic!("{e}"));
            for seed in 0..EPISODES {
                let task = Task::sample(Arc::clone(s), seed);
                let mut obs = env.reset_to(task.clone()).unwrap_or_else(|e| panic!("{e}"));
                ctrl.reset(&task, None).unwrap_or_else(|e| panic!("{e}"));
                loop {
                    let t0 = Instant::now();
                    let action = ctrl.act(&obs);
                    ms.push(t0.elapsed().as_secs_f64() * 1e3);
                    iters += u64::from(ctrl.qp().map_or(0, |q| q.iterations()));
                    let st = env.step(action);
                    obs = st.obs;
                    if st.terminated.is_some() || st.truncated {
                        break;
                    }
                }
                fallbacks += ctrl.stats().fallbacks;
            }
        }
        let n = ms.len();
        ms.sort_by(f64::total_cmp);
        println!(
            "mpc_decision_ms horizon={horizon} median={:.4} p95={:.4}",
            percentile(&ms, 0.5),
            percentile(&ms, 0.95)
        );
        println!(
            "  ({n} decisions, {:.1} solver iterations each on average, {fallbacks} fallbacks)",
            iters as f64 / n as f64
        );
    }
}
