//! Seeded targets on `loading_free` and `unloading_free` with the set-down ending:
//! `direct-mpc` and `direct-track` lower the load onto its support after reaching the
//! target and leave it at rest there, touching down under the touchdown limit.

#![allow(clippy::print_stderr)]

use std::sync::Arc;

use crane_core::{Controller, Ending, Scenario, Task};
use crane_mpc::{MpcConfig, TrackConfig, direct_mpc, tracker};
use crane_sim::{Env, RunOptions, SimConfig, run_task};

const EPISODES: u64 = 20;

fn set_down_scene(name: &str) -> Arc<Scenario> {
    let mut s = Scenario::by_name(name).expect("scenario");
    s.success.ending = Ending::SetDown;
    Arc::new(s)
}

/// Set-down count, touchdown speeds and cycle times of `ctrl` over the seeds.
fn campaign(
    s: &Arc<Scenario>,
    ctrl: &mut dyn Controller,
    label: &str,
) -> (u32, Vec<f64>, Vec<f64>) {
    let mut env = Env::new(Task::sample(Arc::clone(s), 0), SimConfig::default()).expect("env");
    let (mut ok, mut speeds, mut cycles) = (0, Vec::new(), Vec::new());
    for seed in 0..EPISODES {
        let task = Task::sample(Arc::clone(s), seed);
        let opts = RunOptions {
            settle: true,
            ..RunOptions::default()
        };
        let r = run_task(&mut env, ctrl, task, None, opts);
        let d = r.set_down.as_ref();
        if let Some(t) = d.and_then(|d| d.touchdown) {
            speeds.push(t.speed_m_s);
        }
        if let Some(d) = d.filter(|d| d.set_down) {
            ok += 1;
            cycles.push(d.time_s.unwrap_or(f64::NAN));
        } else {
            eprintln!(
                "{} {label} seed {seed}: {:?} {:?} impact {:?}",
                s.name, r.outcome, d, r.impact
            );
        }
    }
    speeds.sort_by(f64::total_cmp);
    cycles.sort_by(f64::total_cmp);
    eprintln!(
        "{} {label}: set down {ok}/{EPISODES}, touchdown speed median {:.3} max {:.3} m/s, cycle median {:.1} s",
        s.name,
        speeds.get(speeds.len() / 2).copied().unwrap_or(f64::NAN),
        speeds.last().copied().unwrap_or(f64::NAN),
        cycles.get(cycles.len() / 2).copied().unwrap_or(f64::NAN),
    );
    (ok, speeds, cycles)
}

fn both(name: &str) {
    let s = set_down_scene(name);
    let mut mpc = direct_mpc(MpcConfig::from_scenario(&s).expect("mpc config")).expect("mpc");
    let mut trk = tracker(TrackConfig::from_scenario(&s).expect("track config")).expect("track");
    let limit = s.success.max_touchdown_speed_m_s;
    for (ctrl, label) in [
        (&mut mpc as &mut dyn Controller, "direct-mpc"),
        (&mut trk, "direct-track"),
    ] {
        let (ok, speeds, _) = campaign(&s, ctrl, label);
        assert!(ok >= 19, "{name} {label}: {ok}/{EPISODES} set down");
        assert!(
            speeds.iter().all(|&v| v <= limit),
            "{name} {label}: {speeds:?}"
        );
    }
}

#[test]
fn direct_lifts_set_the_column_down_on_the_bed() {
    both("loading_free");
}

#[test]
fn direct_lifts_set_the_column_down_on_the_ground() {
    both("unloading_free");
}
