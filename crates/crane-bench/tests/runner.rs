//! The runner with test-only controllers: paired seeds, thread-count independence,
//! a panicking planner recorded as an error while the run goes on.

use std::num::{NonZeroU32, NonZeroUsize};
use std::sync::Arc;

use crane_bench::registry::{ControllerConfig, PlannerConfig, PlannerPair};
use crane_bench::{
    BenchError, BenchPlan, BuildError, EntryKind, PlannerEntry, RecordOutcome, RunConfig,
    Unavailable, run_benchmark, run_scenario,
};
use crane_core::{Action, Budget, Controller, CtrlError, DVec3, Observation, Plan, Scenario, Task};

/// Lifts the payload 1 m and holds: deterministic, never reaches.
struct Lift {
    start: DVec3,
}

impl Controller for Lift {
    fn reset(&mut self, task: &Task, _: Option<&Plan>) -> Result<(), CtrlError> {
        self.start = task.scenario.tip_for(task.scenario.payload.start);
        Ok(())
    }
    fn act(&mut self, obs: &Observation) -> Action {
        let goal = self.start + DVec3::Z;
        Action::TipDelta((goal - obs.tip_pos) * 0.2)
    }
}

/// Panics on the third step of episodes whose target has x > -4.3.
struct Flaky {
    steps: u32,
    bad: bool,
}

impl Controller for Flaky {
    fn reset(&mut self, task: &Task, _: Option<&Plan>) -> Result<(), CtrlError> {
        self.steps = 0;
        self.bad = task.target.x > -4.3;
        Ok(())
    }
    fn act(&mut self, _: &Observation) -> Action {
        self.steps += 1;
        assert!(!(self.bad && self.steps == 3), "flaky controller failed");
        Action::TipDelta(DVec3::ZERO)
    }
}

/// The record of a test controller's (settings-free) configuration.
fn custom(name: &str) -> PlannerConfig {
    PlannerConfig {
        path_planner: None,
        controller: ControllerConfig::Custom {
            name: name.into(),
            settings: serde_json::Value::Null,
        },
    }
}

fn lift(_: &Scenario) -> Result<PlannerPair, BuildError> {
    Ok(PlannerPair {
        planner: None,
        budget: Budget::default(),
        controller: Box::new(Lift { start: DVec3::ZERO }),
        config: custom("lift 1 m"),
    })
}

fn flaky(_: &Scenario) -> Result<PlannerPair, BuildError> {
    Ok(PlannerPair {
        planner: None,
        budget: Budget::default(),
        controller: Box::new(Flaky {
            steps: 0,
            bad: false,
        }),
        config: custom("flaky"),
    })
}

fn ok() -> Result<(), Unavailable> {
    Ok(())
}

fn entries() -> Vec<PlannerEntry> {
    vec![
        PlannerEntry {
            name: "lift",
            description: "test",
            kind: EntryKind::Classical {
                build: lift,
                available: ok,
            },
        },
        PlannerEntry {
            name: "flaky",
            description: "test",
            kind: EntryKind::Classical {
                build: flaky,
                available: ok,
            },
        },
    ]
}

fn scenario() -> Arc<Scenario> {
    let mut s = Scenario::by_name("loading_free").expect("scenario");
    s.limits.max_steps = 30;
    Arc::new(s)
}

fn cfg(threads: usize) -> RunConfig {
    RunConfig {
        episodes: 6,
        seed: 42,
        threads,
        timings: false,
        criterion: crane_bench::Criterion::Reach,
        traces: crane_bench::trace::Traces::Off,
    }
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let s = scenario();
    let e = entries();
    let one = run_scenario(&s, &e, &cfg(1), &|_| {});
    let two = run_scenario(&s, &e, &cfg(2), &|_| {});
    assert_eq!(one.len(), 12);
    // Byte for byte as written (records hold NaN where a value does not apply).
    let csv = |r: &[crane_bench::EpisodeRecord]| crane_bench::output::episodes_csv(r).unwrap();
    assert_eq!(csv(&one), csv(&two));
}

#[test]
fn every_planner_sees_the_same_targets() {
    let s = scenario();
    let recs = run_scenario(&s, &entries(), &cfg(2), &|_| {});
    assert_eq!(recs.len(), 12, "6 episodes of each of 2 planners");
    let (a, b) = recs.split_at(6);
    assert!(a.iter().all(|r| r.planner == "lift"), "{a:?}");
    assert!(b.iter().all(|r| r.planner == "flaky"), "{b:?}");
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        assert_eq!(x.episode, k as u32);
        assert_eq!((x.episode, x.seed, x.target), (y.episode, y.seed, y.target));
    }
    // Different episodes are different targets.
    for (i, x) in a.iter().enumerate() {
        assert!(
            a[..i]
                .iter()
                .all(|y| y.target != x.target && y.seed != x.seed)
        );
    }
}

#[test]
fn a_panic_is_recorded_as_that_episodes_error_and_the_run_goes_on() {
    let s = scenario();
    let recs = run_scenario(&s, &entries(), &cfg(2), &|_| {});
    let flaky: Vec<_> = recs.iter().filter(|r| r.planner == "flaky").collect();
    let errors = flaky
        .iter()
        .filter(|r| r.outcome == RecordOutcome::Error)
        .count();
    let bad = flaky.iter().filter(|r| r.target.x > -4.3).count();
    assert!(
        bad > 0 && bad < 6,
        "the seeds give both kinds of target: {bad}"
    );
    assert_eq!(errors, bad);
    for r in flaky.iter().filter(|r| r.outcome == RecordOutcome::Error) {
        assert!(r.detail.contains("flaky controller failed"), "{}", r.detail);
    }
    for r in flaky.iter().filter(|r| r.outcome != RecordOutcome::Error) {
        assert_eq!(r.outcome, RecordOutcome::Timeout);
        assert_eq!(r.metrics.steps, 30);
    }
    assert!(
        recs.iter()
            .filter(|r| r.planner == "lift")
            .all(|r| r.outcome == RecordOutcome::Timeout)
    );
}

#[test]
fn a_panicking_planner_shows_as_error_in_the_csv_and_the_run_completes() {
    let out = std::env::temp_dir().join(format!("crane-bench-flaky-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let registry = crane_bench::Registry { entries: entries() };
    let plan = BenchPlan {
        scenarios: vec![Arc::new(
            Scenario::by_name("loading_free").expect("scenario"),
        )],
        planners: registry.select(None).expect("planners"),
        episodes: NonZeroU32::new(4),
        seed: Some(42),
        out: out.clone(),
        threads: NonZeroUsize::new(2).expect("2"),
        timings: true,
        plots: false,
        progress: false,
        criterion: crane_bench::Criterion::Reach,
        sweep: None,
        shard: crane_bench::shard::Shard::WHOLE,
        request: None,
        family: None,
        traces: crane_bench::trace::Traces::Off,
    };
    let report = run_benchmark(&plan).expect("run");
    assert_eq!(report.written.len(), 3, "{:?}", report.written);
    let text = std::fs::read_to_string(out.join("episodes.csv")).expect("episodes.csv");
    let rows: Vec<&str> = text.lines().skip(1).collect();
    assert_eq!(rows.len(), 8);
    assert!(
        rows.iter()
            .any(|r| r.starts_with("loading_free,flaky,") && r.contains(",error,0,"))
    );
    assert!(rows.iter().any(|r| r.contains("flaky controller failed")));
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_choice_of_planners_is_checked_against_the_registry() {
    fn missing() -> Result<(), Unavailable> {
        Err(Unavailable::MissingModel {
            files: vec!["/nowhere/model.ppo".into()],
        })
    }
    let mut registry = crane_bench::Registry { entries: entries() };
    registry.entries.push(PlannerEntry {
        name: "absent",
        description: "test",
        kind: EntryKind::Classical {
            build: lift,
            available: missing,
        },
    });
    let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    let chosen = registry.select(Some(&names(&["flaky", "lift"]))).unwrap();
    assert_eq!(
        chosen.iter().map(|e| e.name).collect::<Vec<_>>(),
        ["flaky", "lift"]
    );
    // Without a choice, every entry that can run here.
    let all = registry.select(None).unwrap();
    assert_eq!(
        all.iter().map(|e| e.name).collect::<Vec<_>>(),
        ["lift", "flaky"]
    );
    let err = registry
        .select(Some(&names(&["lift", "nope"])))
        .unwrap_err();
    assert!(matches!(err, BenchError::UnknownPlanner { .. }), "{err}");
    assert_eq!(
        err.to_string(),
        "unknown planner `nope` (registered: lift, flaky, absent)"
    );
    let err = registry.select(Some(&names(&["absent"]))).unwrap_err();
    assert!(
        err.to_string()
            .starts_with("planner `absent` cannot run: no model file /nowhere/model.ppo"),
        "{err}"
    );
    let err = registry.select(Some(&[])).unwrap_err();
    assert!(matches!(err, BenchError::NoPlanner), "{err}");
}
