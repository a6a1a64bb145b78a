//! Helpers shared by the simulation tests.
#![allow(dead_code)]

use std::sync::Arc;

use crane_core::{Action, DVec3, Scenario, Task};
use crane_sim::{Env, SimConfig, Step};

/// A shipped scenario, shared.
pub fn scenario(name: &str) -> Arc<Scenario> {
    Arc::new(Scenario::by_name(name).unwrap_or_else(|e| panic!("{name}: {e}")))
}

/// An environment on `name` with the default physics and the target of `seed`.
pub fn env(name: &str, seed: u64) -> Env {
    Env::new(Task::sample(scenario(name), seed), SimConfig::default()).expect("env")
}

/// Sends `TipTarget(target)` for up to `steps` control steps; returns the steps taken
/// (stopping at the first terminal step).
pub fn hold(env: &mut Env, target: DVec3, steps: u32, log: &mut Vec<Step>) -> Option<Step> {
    for _ in 0..steps {
        let st = env.step(Action::TipTarget(target));
        let end = st.terminated.is_some() || st.truncated;
        log.push(st.clone());
        if end {
            return Some(st);
        }
    }
    None
}

/// Moves a tip reference along the straight line to `goal` at `speed` (m/s) and sends it
/// as `TipTarget` each step, then holds it for `settle` steps.
pub fn drive_line(
    env: &mut Env,
    goal: DVec3,
    speed: f64,
    settle: u32,
    log: &mut Vec<Step>,
) -> Option<Step> {
    let dt = env.scenario().limits.control_period_s;
    let mut r = env.observe().tip_cmd;
    loop {
        let d = goal - r;
        let stepl = speed * dt;
        if d.length() <= stepl {
            break;
        }
        r += d.normalize() * stepl;
        let st = env.step(Action::TipTarget(r));
        let end = st.terminated.is_some() || st.truncated;
        log.push(st.clone());
        if end {
            return Some(st);
        }
    }
    hold(env, goal, settle, log)
}
