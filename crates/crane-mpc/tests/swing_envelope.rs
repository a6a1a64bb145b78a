//! The runner holds a plan to the swing envelope it assumed: the steps whose swing passed
//! the plan's `swing_envelope_deg` are counted (none for an envelope the swing never
//! reaches, many for one it always passes), and a plan that assumes none counts nothing.

use std::sync::Arc;

use crane_core::{Plan, Scenario, Task};
use crane_mpc::{TrackConfig, direct_path, tracker};
use crane_sim::{Env, RunOptions, SimConfig, run_task};

#[test]
fn steps_outside_the_plans_swing_envelope_are_counted() {
    let s = Arc::new(Scenario::by_name("loading_free").expect("scenario"));
    let task = Task::sample(Arc::clone(&s), 4);
    let cfg = TrackConfig::default();
    let path = direct_path(&task, &cfg.reference);
    let mut env = Env::new(task.clone(), SimConfig::default()).expect("env");
    let mut trk = tracker(cfg).expect("tracker");
    let run = |env: &mut Env, trk: &mut crane_mpc::Tracker, envelope: Option<f64>| {
        let plan = Plan {
            swing_envelope_deg: envelope,
            ..path.clone()
        };
        run_task(env, trk, task.clone(), Some(&plan), RunOptions::default())
    };
    let none = run(&mut env, &mut trk, None);
    assert_eq!(none.envelope_exceeded_steps, None);
    assert!(
        none.metrics.max_swing_deg > 1.0,
        "the tracker swings: {}",
        none.metrics.max_swing_deg
    );
    let wide = run(&mut env, &mut trk, Some(none.metrics.max_swing_deg + 0.5));
    assert_eq!(wide.envelope_exceeded_steps, Some(0));
    let half = run(&mut env, &mut trk, Some(0.5 * none.metrics.max_swing_deg));
    let tight = run(&mut env, &mut trk, Some(0.05));
    let (h, t) = (
        half.envelope_exceeded_steps.expect("counted"),
        tight.envelope_exceeded_steps.expect("counted"),
    );
    assert!(
        h > 0 && t > h && t <= tight.metrics.steps,
        "half {h}, tight {t} of {}",
        tight.metrics.steps
    );
}
