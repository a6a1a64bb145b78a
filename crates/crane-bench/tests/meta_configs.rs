//! The resolved configs in a run's `meta.json` read back, with serde, as the configs
//! the scenario builds.

use std::num::{NonZeroU32, NonZeroUsize};
use std::sync::Arc;

use crane_bench::registry::{ControllerConfig, PathPlannerConfig, PlannerConfig, RRT_BUDGET};
use crane_bench::{BenchPlan, Registry, run_benchmark};
use crane_core::Scenario;
use crane_mpc::{MpcConfig, TrackConfig};
use crane_rrt::RrtConfig;

/// `loading_fence` with a non-default value in each planner table, so that a record
/// that fell back to the defaults would not compare equal.
fn tuned_fence() -> Scenario {
    let mut s = Scenario::by_name("loading_fence").expect("scenario");
    s.planners = toml::from_str(
        "[mpc]\nhorizon = 24\nw_jerk = 3.5\n[track]\ngain = 0.7\n\
         [reference]\nclearance_m = 0.6\nmax_speed_m_s = 0.65\n\
         [rrt]\nrange_m = 2.75\nshortcut_attempts = 300\n",
    )
    .expect("tables");
    s
}

#[test]
fn meta_json_holds_the_configs_the_scenario_builds() {
    let s = tuned_fence();
    let mpc = MpcConfig::from_scenario(&s).expect("mpc");
    let track = TrackConfig::from_scenario(&s).expect("track");
    let rrt = RrtConfig::from_scenario(&s)
        .and_then(|c| c.resolved(&s))
        .expect("rrt");
    assert_eq!((mpc.horizon, track.gain, rrt.range_m), (24, 0.7, 2.75));
    assert_eq!(mpc.reference, track.reference);
    assert_eq!(mpc.reference.clearance_m, 0.6);
    assert!(rrt.swing_margin_m.is_some(), "resolved for the scenario");
    let rope_m = s.rope.length_m;

    let out = std::env::temp_dir().join(format!("crane-bench-meta-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let registry = Registry::builtin();
    let names: Vec<String> = ["direct-track", "direct-mpc", "rrt-mpc"]
        .map(String::from)
        .to_vec();
    let plan = BenchPlan {
        scenarios: vec![Arc::new(s)],
        planners: registry.select(Some(&names)).expect("planners"),
        episodes: NonZeroU32::new(1),
        seed: None,
        out: out.clone(),
        threads: NonZeroUsize::new(2).expect("2"),
        timings: false,
        plots: false,
        progress: false,
        criterion: crane_bench::Criterion::Reach,
        sweep: None,
        shard: crane_bench::shard::Shard::WHOLE,
        request: None,
        family: None,
        traces: crane_bench::trace::Traces::Off,
    };
    run_benchmark(&plan).expect("run");
    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("meta.json")).expect("meta.json"))
            .expect("json");
    let configs = &meta["scenarios"][0]["planner_configs"];
    let read = |name: &str| -> PlannerConfig {
        serde_json::from_value(configs[name].clone())
            .unwrap_or_else(|e| panic!("{name}: {e}: {}", configs[name]))
    };

    let c = read("direct-track");
    assert_eq!(c.path_planner, None);
    assert_eq!(c.controller.track(), Some(track));
    let c = read("direct-mpc");
    assert_eq!(c.path_planner, None);
    assert_eq!(c.controller.mpc(), Some(mpc.clone()));
    let c = read("rrt-mpc");
    // Paired with the MPC, RRT*'s swing margin is the rope's reach at the MPC's cone.
    let cone = mpc.theta_max_deg.expect("the MPC's cone").to_radians();
    assert_eq!(c.controller.mpc(), Some(mpc));
    assert_eq!(
        c.path_planner,
        Some(PathPlannerConfig::RrtStar {
            rrt: RrtConfig {
                swing_margin_m: Some(rope_m * cone.sin()),
                ..rrt
            },
            budget: RRT_BUDGET
        })
    );
    // The records are JSON objects tagged by kind, not debug strings.
    assert_eq!(configs["direct-mpc"]["controller"]["kind"], "mpc");
    assert_eq!(configs["direct-mpc"]["controller"]["mpc"]["horizon"], 24);
    assert!(matches!(c.controller, ControllerConfig::Mpc { .. }));
    let _ = std::fs::remove_dir_all(&out);
}
