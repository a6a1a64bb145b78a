//! The ZVD shaper is the industrial anti-sway: on the same direct path and tracker, the
//! shaped reference leaves the load swinging less, at its peak and at the end of the
//! placement window, and places the column where the unshaped tracker leaves it swinging.

use std::sync::Arc;

use crane_bench::{Criterion, Registry, RunConfig, run_scenario};
use crane_core::Scenario;

#[test]
fn the_zvd_shaper_swings_less_than_the_same_tracker_unshaped() {
    let s = Arc::new(Scenario::by_name("loading_free").expect("scenario"));
    let registry = Registry::builtin();
    let entries: Vec<_> = ["direct-track", "direct-zvd"]
        .iter()
        .map(|n| *registry.get(n).expect("registered"))
        .collect();
    let cfg = RunConfig {
        episodes: 3,
        seed: s.seed,
        threads: 2,
        timings: false,
        criterion: Criterion::Place,
        traces: crane_bench::trace::Traces::Off,
    };
    let records = run_scenario(&s, &entries, &cfg, &|_| {});
    let (track, zvd) = records.split_at(3);
    for (t, z) in track.iter().zip(zvd) {
        assert_eq!(t.episode, z.episode);
        assert!(t.reached && z.reached, "{t:?} {z:?}");
        assert!(
            z.metrics.max_swing_deg < 0.75 * t.metrics.max_swing_deg,
            "episode {}: peak {} shaped against {}",
            t.episode,
            z.metrics.max_swing_deg,
            t.metrics.max_swing_deg
        );
        assert!(
            z.metrics.residual_swing_deg < t.metrics.residual_swing_deg,
            "episode {}: residual {} shaped against {}",
            t.episode,
            z.metrics.residual_swing_deg,
            t.metrics.residual_swing_deg
        );
    }
    assert!(zvd.iter().filter(|r| r.placed).count() > track.iter().filter(|r| r.placed).count());
}
