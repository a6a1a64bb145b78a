//! Given a plan (as RRT* will give), the MPC and the tracker follow its waypoints
//! instead of the direct path; a plan the crane cannot follow is refused at reset.

use std::sync::Arc;

use crane_core::{Controller, CtrlError, DVec3, Outcome, Plan, Scenario, Task};
use crane_mpc::{MpcConfig, TrackConfig, direct_mpc, tracker};
use crane_sim::{Env, RunOptions, SimConfig, run_task};

/// Distance from `p` to the polyline through `w` (m).
fn distance_to_path(p: DVec3, w: &[DVec3]) -> f64 {
    w.windows(2)
        .map(|s| {
            let d = s[1] - s[0];
            let t = ((p - s[0]).dot(d) / d.length_squared().max(1e-12)).clamp(0.0, 1.0);
            (s[0] + d * t - p).length()
        })
        .fold(f64::INFINITY, f64::min)
}

/// A detour: up 2 m, out to a via point 2 m beyond the straight crossing, then over
/// the target and down.
fn detour(s: &Scenario, task: &Task) -> Plan {
    let start = s.tip_for(s.payload.start);
    let goal = s.tip_for(task.target);
    let high = start.z.max(goal.z) + 2.0;
    let mid = (start + goal) * 0.5;
    let outward = DVec3::new(mid.x, mid.y, 0.0).normalize() * 2.0;
    Plan::from_waypoints(vec![
        start,
        DVec3::new(start.x, start.y, high),
        DVec3::new(mid.x + outward.x, mid.y + outward.y, high),
        DVec3::new(goal.x, goal.y, high),
        goal,
    ])
}

#[test]
fn both_controllers_follow_a_given_plan_to_the_target() {
    let s = Arc::new(Scenario::by_name("unloading_free").expect("scenario"));
    let task = Task::sample(Arc::clone(&s), 11);
    let plan = detour(&s, &task);
    let mut env = Env::new(task.clone(), SimConfig::default()).expect("env");
    let opts = RunOptions {
        trace: true,
        rows: false,
        clearance: false,
        settle: false,
        swing_envelope_deg: None,
    };
    let mut mpc = direct_mpc(MpcConfig::default()).expect("mpc");
    let mut trk = tracker(TrackConfig::default()).expect("tracker");
    for ctrl in [&mut mpc as &mut dyn Controller, &mut trk] {
        let run = run_task(&mut env, ctrl, task.clone(), Some(&plan), opts);
        assert_eq!(run.outcome, Outcome::Reached);
        let worst = run
            .trace
            .iter()
            .map(|t| distance_to_path(t.tip, &plan.waypoints))
            .fold(0.0, f64::max);
        // The via point is 2 m off the straight crossing: following the direct path
        // instead would miss the plan by far more.
        assert!(worst < 0.5, "tip left the plan by {worst:.2} m");
        let highest = run.trace.iter().map(|t| t.tip.z).fold(f64::MIN, f64::max);
        assert!(
            highest > plan.waypoints[1].z - 0.1,
            "did not climb: {highest}"
        );
    }
    assert_eq!(mpc.stats().fallbacks, 0);
}

#[test]
fn a_plan_outside_the_reach_is_refused() {
    let s = Arc::new(Scenario::by_name("loading_free").expect("scenario"));
    let task = Task::sample(Arc::clone(&s), 0);
    let start = s.tip_for(s.payload.start);
    let bad = Plan::from_waypoints(vec![start, DVec3::new(30.0, 0.0, 5.0)]);
    let mut mpc = direct_mpc(MpcConfig::default()).expect("mpc");
    assert!(matches!(
        mpc.reset(&task, Some(&bad)),
        Err(CtrlError::Reference(_))
    ));
    let mut trk = tracker(TrackConfig::default()).expect("tracker");
    assert!(matches!(
        trk.reset(&task, Some(&bad)),
        Err(CtrlError::Reference(_))
    ));
    let empty = Plan::default();
    assert!(mpc.reset(&task, Some(&empty)).is_err());
}
