//! Placement and set-down: after reaching, the planner goes on for the placement window
//! (the hover ending) or lowers the load onto its support (the set-down ending); a
//! payload held still at the target is placed and one lowered onto the bed is set down,
//! one pulled away after reaching is neither, and the success criterion picks the
//! ending and which rate the summary calls `success_rate`.

use std::sync::Arc;

use crane_bench::registry::{ControllerConfig, PlannerConfig, PlannerPair};
use crane_bench::{
    BuildError, Criterion, PlannerEntry, Registry, RunConfig, Summary, run_scenario,
};
use crane_core::{Action, Budget, Controller, CtrlError, DVec3, Observation, Plan, Scenario, Task};

/// The direct MPC until the payload is within the reach tolerance (0.3 m: the reach
/// ends the episode's first phase there), then a pull of the boom tip up and sideways:
/// it reaches, then leaves.
struct ReachThenPull {
    inner: Box<dyn Controller>,
    pulling: bool,
}

impl Controller for ReachThenPull {
    fn reset(&mut self, task: &Task, plan: Option<&Plan>) -> Result<(), CtrlError> {
        self.pulling = false;
        self.inner.reset(task, plan)
    }
    fn act(&mut self, obs: &Observation) -> Action {
        self.pulling |= obs.distance_m < REACH_TOL_M;
        if self.pulling {
            Action::TipDelta(DVec3::new(0.05, 0.0, 0.05))
        } else {
            self.inner.act(obs)
        }
    }
}

/// `limits.reach_tol_m` of the shipped sets.
const REACH_TOL_M: f64 = 0.3;

fn pull(s: &Scenario) -> Result<PlannerPair, BuildError> {
    let direct = Registry::builtin();
    let e = direct
        .entries
        .iter()
        .find(|e| e.name == "direct-mpc")
        .unwrap();
    let inner = e.build(s)?;
    Ok(PlannerPair {
        planner: None,
        budget: Budget::default(),
        controller: Box::new(ReachThenPull {
            inner: inner.controller,
            pulling: false,
        }),
        config: PlannerConfig {
            path_planner: None,
            controller: ControllerConfig::Custom {
                name: "reach-then-pull".into(),
                settings: serde_json::Value::Null,
            },
        },
    })
}

#[test]
fn a_payload_held_at_the_target_is_placed_and_one_pulled_away_is_not() {
    let s = Arc::new(Scenario::by_name("loading_free").unwrap());
    assert_eq!(s.limits.reach_tol_m, REACH_TOL_M);
    let registry = Registry::builtin();
    let direct = *registry
        .entries
        .iter()
        .find(|e| e.name == "direct-mpc")
        .unwrap();
    let puller = PlannerEntry::classical(
        "reach-then-pull",
        "reaches with the direct MPC, then pulls the tip away",
        pull,
    );
    for criterion in [Criterion::Place, Criterion::SetDown, Criterion::Reach] {
        let cfg = RunConfig {
            episodes: 3,
            seed: s.seed,
            threads: 2,
            timings: false,
            criterion,
            traces: crane_bench::trace::Traces::Off,
        };
        let hover = criterion == Criterion::Place;
        let records = run_scenario(&s, &[direct, puller], &cfg, &|_| {});
        for r in &records {
            let what = format!(
                "{criterion:?} {} episode {}: {:?} {}",
                r.planner, r.episode, r.outcome, r.detail
            );
            assert!(r.reached, "{what}");
            if hover {
                // The hover ending: the placement window, no set-down.
                assert!(r.settle_error_m.is_finite() && r.payload_speed_m_s.is_finite());
                assert!(!r.set_down && r.set_down_error_m.is_nan(), "{what}");
                if r.planner == "direct-mpc" {
                    assert!(r.placed, "{what}");
                    assert!(r.settle_error_m <= s.success.placement_tol_m);
                    assert!(r.metrics.residual_swing_deg <= s.success.max_residual_swing_deg);
                    assert!(r.payload_speed_m_s <= s.success.max_payload_speed_m_s);
                    assert!(
                        r.place_time_s >= r.metrics.time_s && r.detail.is_empty(),
                        "{what}"
                    );
                } else {
                    assert!(!r.placed, "{what}");
                    assert!(r.settle_error_m > s.success.placement_tol_m, "{what}");
                    assert!(r.place_time_s.is_nan() && !r.detail.is_empty(), "{what}");
                }
            } else {
                // The set-down ending: the direct MPC lowers the load onto the bed; the
                // puller never touches down.
                assert!(!r.placed && r.settle_error_m.is_nan(), "{what}");
                if r.planner == "direct-mpc" {
                    assert!(r.set_down, "{what}");
                    assert!(r.set_down_error_m <= s.success.placement_tol_m, "{what}");
                    assert!(
                        r.touchdown_speed_m_s <= s.success.max_touchdown_speed_m_s,
                        "{what}"
                    );
                    assert!(
                        r.set_down_time_s >= r.touchdown_time_s
                            && r.touchdown_time_s > r.metrics.time_s
                            && r.detail.is_empty(),
                        "{what}"
                    );
                } else {
                    assert!(!r.set_down && r.touchdown_time_s.is_nan(), "{what}");
                    assert!(r.detail.contains("no touchdown"), "{what}");
                }
            }
            assert_eq!(
                r.success(),
                match criterion {
                    Criterion::Place => r.placed,
                    Criterion::SetDown => r.set_down,
                    Criterion::Reach => r.reached,
                }
            );
        }
        let sums = Summary::all(&records);
        let pulled = sums
            .iter()
            .find(|x| x.planner == "reach-then-pull")
            .unwrap();
        assert_eq!(pulled.reach_rate[0], 1.0);
        assert_eq!(pulled.placement_rate[0], 0.0);
        assert_eq!(pulled.set_down_rate[0], 0.0);
        let want = match criterion {
            Criterion::Place | Criterion::SetDown => 0.0,
            Criterion::Reach => 1.0,
        };
        assert_eq!(pulled.success_rate, want, "{criterion:?}");
        let direct = sums.iter().find(|x| x.planner == "direct-mpc").unwrap();
        assert_eq!(direct.success_rate, 1.0, "{criterion:?}");
    }
}
