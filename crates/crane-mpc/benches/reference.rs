//! Time to parameterise a reference path: `Reference::new` on the direct path of 20
//! targets of each evaluation scenario, with the time-optimal timing (the default) and
//! the conservative one. A path planner's waypoints are parameterised the same way (the
//! cost grows with the path's length over `sample_m`).
//!
//! `cargo bench -p crane-mpc --bench reference` prints per scenario and timing:
//! `reference_ms scenario=<name> timing=<t> nodes_median=<n> median=<ms> max=<ms>`.
#![allow(clippy::print_stdout, missing_docs)]

use std::sync::Arc;
use std::time::Instant;

use crane_core::{Scenario, Task};
use crane_mpc::{Reference, ReferenceConfig, Timing, direct_path};

const TARGETS: u64 = 20;
/// Repetitions per path; the fastest is kept (the others carry preemptions).
const REPEATS: usize = 5;

fn main() {
    for name in [
        "loading_free",
        "loading_fence",
        "unloading_free",
        "unloading_fence",
    ] {
        let s = Arc::new(Scenario::by_name(name).unwrap_or_else(|e| panic!("{name}: {e}")));
        for timing in [Timing::TimeOptimal, Timing::Conservative] {
            let cfg = ReferenceConfig {
                timing,
                ..ReferenceConfig::from_scenario(&s).unwrap_or_else(|e| panic!("{e}"))
            };
            let mut ms = Vec::new();
            let mut nodes = Vec::new();
            for seed in 0..TARGETS {
                let task = Task::sample(Arc::clone(&s), seed);
                let plan = direct_path(&task, &cfg);
                let mut best = f64::INFINITY;
                for _ in 0..REPEATS {
                    let t0 = Instant::now();
                    let r =
                        Reference::new(&s, &plan.waypoints, &cfg).unwrap_or_else(|e| panic!("{e}"));
                    best = best.min(t0.elapsed().as_secs_f64() * 1e3);
                    nodes.push(r.nodes().len());
                }
                ms.push(best);
            }
            ms.sort_by(f64::total_cmp);
            nodes.sort_unstable();
            println!(
                "reference_ms scenario={name} timing={} nodes_median={} median={:.3} max={:.3}",
                match timing {
                    Timing::TimeOptimal => "time-optimal",
                    Timing::Conservative => "conservative",
                },
                nodes[nodes.len() / 2],
                ms[ms.len() / 2],
                ms[ms.len() - 1]
            );
        }
    }
}
