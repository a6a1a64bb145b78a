//! A short demonstration of the simulation: the operator's direct lift (straight up to a
//! clearance height, straight across, straight down) driven by a scripted tip reference
//! on one scenario and target; prints the outcome, the time and the swing.
// A command line prints its results and errors.
#![allow(clippy::print_stdout, clippy::print_stderr)]

use std::process::ExitCode;
use std::sync::Arc;

use clap::Parser;
use crane_core::{Action, DVec3, Scenario, Task};
use crane_sim::{Env, SimConfig};

/// Runs one scripted lift on a scenario and prints how it went.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    /// Scenario: a shipped name (see `bench-planners --list`) or a path to a .toml file.
    #[arg(long, default_value = "unloading_free")]
    scenario: String,
    /// Seed of the target drawn from the scenario's target region.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Clearance of the payload's bottom over the truck bed on the way across (m).
    #[arg(long, default_value_t = 0.5)]
    clearance_m: f64,
    /// Speed of the tip reference along the path (m/s).
    #[arg(long, default_value_t = 0.5)]
    speed_m_s: f64,
}

fn main() -> ExitCode {
    let args = Args::parse();
    if !(args.speed_m_s > 0.0 && args.clearance_m >= 0.0) {
        eprintln!("error: --speed-m-s must be positive and --clearance-m not negative");
        return ExitCode::from(2);
    }
    let scenario = match Scenario::resolve(&args.scenario) {
        Ok(s) => Arc::new(s),
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let task = Task::sample(Arc::clone(&scenario), args.seed);
    let mut env = match Env::new(task, SimConfig::default()) {
        Ok(e) => e,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let s = &scenario;
    let obs = env.observe();
    // Waypoints of the tip: up, across, down.
    let bed_top = 1.2 + s.payload.radius_m + args.clearance_m;
    let high = obs.payload_pos.z.max(obs.target.z).max(bed_top);
    let up = s.tip_for(DVec3::new(obs.payload_pos.x, obs.payload_pos.y, high));
    let across = s.tip_for(DVec3::new(obs.target.x, obs.target.y, high));
    let down = s.tip_for(obs.target);
    println!(
        "scenario {} seed {}: payload {:.2} -> target {:.2}",
        s.name, args.seed, obs.payload_pos, obs.target
    );
    let dt = s.limits.control_period_s;
    let mut reference = obs.tip_cmd;
    let mut max_swing: f64 = 0.0;
    let mut last = None;
    'path: for goal in [up, across, down] {
        loop {
            let d = goal - reference;
            let step = args.speed_m_s * dt;
            reference = if d.length() <= step {
                goal
            } else {
                reference + d.normalize() * step
            };
            let st = env.step(Action::TipTarget(reference));
            max_swing = max_swing.max(st.info.max_swing_rad);
            let end = st.terminated.is_some() || st.truncated;
            let at_goal = reference == goal;
            last = Some(st);
            if end {
                break 'path;
            }
            if at_goal {
                break;
            }
        }
    }
    // Hold the last waypoint until the episode ends.
    while last
        .as_ref()
        .is_some_and(|st| st.terminated.is_none() && !st.truncated)
    {
        let st = env.step(Action::TipTarget(down));
        max_swing = max_swing.max(st.info.max_swing_rad);
        last = Some(st);
    }
    let Some(st) = last else {
        return ExitCode::FAILURE;
    };
    let outcome = st
        .terminated
        .map_or_else(|| "timeout".to_string(), |o| o.to_string());
    println!(
        "outcome {outcome}: {:.1} s, {} steps, max swing {:.2} deg, residual swing {:.2} deg, final error {:.3} m",
        st.obs.time_s,
        st.obs.step,
        max_swing.to_degrees(),
        st.obs.swing.angle_rad.to_degrees(),
        st.obs.distance_m
    );
    ExitCode::SUCCESS
}
