//! The direct path knows nothing of obstacles other than the truck: on a fence scene
//! it crosses at its clearance over the truck and hits the fence, which is higher.

use std::sync::Arc;

use crane_core::{Outcome, Scenario, Task};
use crane_mpc::{MpcConfig, ReferenceConfig, direct_mpc, direct_path};
use crane_sim::{Env, RunOptions, SimConfig, run_task};

#[test]
fn direct_mpc_hits_the_fence_on_unloading_fence() {
    let s = Arc::new(Scenario::by_name("unloading_fence").expect("scenario"));
    let task = Task::sample(Arc::clone(&s), 0);
    // The crossing height is the free scene's: the fence does not raise it.
    let free = Arc::new(Scenario::by_name("unloading_free").expect("scenario"));
    let free_task = Task {
        scenario: free,
        ..task.clone()
    };
    let cfg = ReferenceConfig::default();
    assert_eq!(
        direct_path(&task, &cfg).waypoints,
        direct_path(&free_task, &cfg).waypoints
    );
    let mut env = Env::new(task.clone(), SimConfig::default()).expect("env");
    let mut mpc = direct_mpc(MpcConfig::from_scenario(&s).expect("config")).expect("mpc");
    let run = run_task(&mut env, &mut mpc, task, None, RunOptions::default());
    assert!(
        matches!(&run.outcome, Outcome::Collision { with, .. } if with == "fence"),
        "{:?}",
        run.outcome
    );
}
