//! No planner beats the transport-time lower bound: every registered planner on a few
//! targets of every evaluation set, each successful episode no faster than its bound;
//! and every episode that did not end placed has a detail that says why.

use std::sync::Arc;

use crane_bench::{Registry, RunConfig, run_scenario};
use crane_core::Scenario;

#[test]
fn no_successful_episode_is_faster_than_its_bound() {
    let registry = Registry::builtin();
    let entries: Vec<_> = registry.available().into_iter().copied().collect();
    assert!(entries.len() >= 4, "the classical planners at least");
    let mut successes = 0;
    for name in crane_bench::bench::EVALUATION_SETS {
        let s = Arc::new(Scenario::by_name(name).unwrap());
        let cfg = RunConfig {
            episodes: 3,
            seed: s.seed,
            threads: 2,
            timings: false,
            criterion: crane_bench::Criterion::Reach,
            traces: crane_bench::trace::Traces::Off,
        };
        for r in run_scenario(&s, &entries, &cfg, &|_| {}) {
            assert!(
                r.time_lb_s > 0.0,
                "{name} {}: bound {}",
                r.planner,
                r.time_lb_s
            );
            if r.success() {
                successes += 1;
                assert!(
                    r.time_s >= r.time_lb_s && r.time_ratio() >= 1.0,
                    "{name} {} episode {}: {} s, bound {} s",
                    r.planner,
                    r.episode,
                    r.time_s,
                    r.time_lb_s
                );
            } else {
                assert!(r.time_ratio().is_nan());
            }
            // Every episode that did not end placed says why.
            if !r.placed {
                assert!(
                    !r.detail.is_empty(),
                    "{name} {}: {:?} without a detail",
                    r.planner,
                    r.outcome
                );
            }
            if r.placed {
                assert!(
                    r.reached && r.place_time_ratio() >= 1.0,
                    "{name} {}: {r:?}",
                    r.planner
                );
            }
        }
    }
    assert!(successes > 30, "only {successes} successful episodes");
}
