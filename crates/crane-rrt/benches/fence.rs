//! Time to first solution and path length over the best known, on the fence scenes.
//!
//! `cargo bench -p crane-rrt --bench fence` prints, for each fence scenario and budget
//! (0.05, 0.2 and 1 s of wall time) over 20 seeded targets (`Task::sample` seeds
//! 0..20), one line:
//! `rrt scenario=<name> budget_s=<b> solved=<k>/<n> first_solution_ms_median=<x>
//! first_solution_ms_max=<y> cost_ratio_median=<r> cost_ratio_max=<s>`.
//! The cost ratio is the returned path's length over the best length known for that
//! target: the shortest of every run here and of a long reference run (another planner
//! seed, `CRANE_RRT_BENCH_REF_S` seconds, default 3). `CRANE_RRT_BENCH_SEEDS` changes the
//! number of targets (default 20).

#![allow(clippy::print_stdout)]

use std::sync::Arc;
use std::time::Duration;

use crane_core::{Budget, Scenario, Task};
use crane_rrt::{RrtConfig, RrtOutcome, RrtSolution, RrtStar};

const BUDGETS_S: [f64; 3] = [0.05, 0.2, 1.0];
const SCENES: [&str; 2] = ["loading_fence", "unloading_fence"];

fn env_or<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn budget(seconds: f64) -> Budget {
    Budget {
        max_time: Duration::from_secs_f64(seconds),
        max_iterations: u64::MAX,
    }
}

/// One run: (first solution in ms, path length in m), when solved.
fn run(planner: &mut RrtStar, task: &Task, seconds: f64) -> Option<(f64, f64)> {
    let sol: RrtSolution = planner.solve(task, &budget(seconds)).expect("solve");
    (sol.outcome == RrtOutcome::Exact).then(|| {
        let first = sol.stats.first_solution_s.unwrap_or(f64::NAN) * 1e3;
        (first, sol.length_m)
    })
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn max(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::NAN, f64::max)
}

fn main() {
    let seeds: u64 = env_or("CRANE_RRT_BENCH_SEEDS", 20);
    let reference_s: f64 = env_or("CRANE_RRT_BENCH_REF_S", 3.0);
    println!(
        "# crane-rrt fence bench: {seeds} targets, budgets {BUDGETS_S:?} s, reference {reference_s} s, default RrtConfig"
    );
    for name in SCENES {
        let scenario = Arc::new(Scenario::by_name(name).expect("scenario"));
        let mut planner = RrtStar::from_scenario(&scenario).expect("planner");
        let reference_cfg = RrtConfig {
            seed: 1,
            ..planner.config().clone()
        };
        let mut reference = RrtStar::new(reference_cfg).expect("planner");
        // runs[b][seed]
        let mut runs: Vec<Vec<Option<(f64, f64)>>> = vec![Vec::new(); BUDGETS_S.len()];
        let mut best = Vec::new();
        for seed in 0..seeds {
            let task = Task::sample(Arc::clone(&scenario), seed);
            let mut shortest =
                run(&mut reference, &task, reference_s).map_or(f64::INFINITY, |r| r.1);
            for (b, &s) in BUDGETS_S.iter().enumerate() {
                let r = run(&mut planner, &task, s);
                if let Some((_, len)) = r {
                    shortest = shortest.min(len);
                }
                runs[b].push(r);
            }
            best.push(shortest);
        }
        for (b, &s) in BUDGETS_S.iter().enumerate() {
            let solved: Vec<(usize, (f64, f64))> = runs[b]
                .iter()
                .enumerate()
                .filter_map(|(i, r)| r.map(|r| (i, r)))
                .collect();
            let mut first: Vec<f64> = solved.iter().map(|(_, r)| r.0).collect();
            let mut ratio: Vec<f64> = solved.iter().map(|(i, r)| r.1 / best[*i]).collect();
            println!(
                "rrt scenario={name} budget_s={s} solved={}/{seeds} first_solution_ms_median={:.3} first_solution_ms_max={:.3} cost_ratio_median={:.4} cost_ratio_max={:.4}",
                solved.len(),
                median(&mut first),
                max(&first),
                median(&mut ratio),
                max(&ratio),
            );
        }
    }
}
