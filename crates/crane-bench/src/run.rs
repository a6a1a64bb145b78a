//! Paired, parallel runs: every planner on the same seeded targets, episodes spread over
//! threads, results in a fixed order whatever the thread count.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use crane_core::{Outcome, Scenario, Task};
use crane_sim::{Env, EpisodeSummary, RunOptions, SimConfig, run_task};

use crate::error::BuildError;
use crate::metrics::EpisodeRecord;
use crate::registry::{PlannerEntry, PlannerPair};
use crate::trace::{EpisodeTrace, Traces};

/// How to run a scenario.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunConfig {
    /// Episodes (targets) per planner.
    pub episodes: u32,
    /// Base seed of the targets.
    pub seed: u64,
    /// Worker threads.
    pub threads: usize,
    /// Measure wall-clock timings (otherwise they are written as 0).
    pub timings: bool,
    /// Which episodes count as successes.
    pub criterion: crate::metrics::Criterion,
    /// Which episodes keep their full trace ([`EpisodeRecord::full`]).
    pub traces: Traces,
}

/// The target of episode `e`: the same for every planner.
pub fn episode_task(scenario: &Arc<Scenario>, seed: u64, e: u32) -> Task {
    Task::sample(Arc::clone(scenario), Task::episode_seed(seed, e))
}

fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "panic".into()
    }
}

/// What every episode of the harness records: the trace, the clearance and the
/// placement window.
pub const EPISODE_OPTIONS: RunOptions = RunOptions {
    trace: true,
    rows: false,
    clearance: true,
    settle: true,
    swing_envelope_deg: None,
};

/// Runs one episode of a planner pair: plan (if any), then control; with `rows`, the
/// full trace is taken out of the summary.
fn run_one(
    env: &mut Env,
    pair: &mut PlannerPair,
    task: Task,
    (timings, rows): (bool, bool),
) -> (EpisodeSummary, Option<String>, Option<EpisodeTrace>) {
    let opts = RunOptions {
        rows,
        ..EPISODE_OPTIONS
    };
    let (plan, plan_ms) = match pair.planner.as_mut() {
        Some(planner) => {
            let t0 = Instant::now();
            let plan = planner.plan(&task, &pair.budget);
            let ms = t0.elapsed().as_secs_f64() * 1e3;
            match plan {
                Ok(p) => (Some(p), ms),
                Err(why) => {
                    let mut summary = EpisodeSummary::before_start(
                        Outcome::PlanFailed,
                        (task.scenario.payload.start - task.target).length(),
                    );
                    summary.metrics.plan_ms = if timings { ms } else { 0.0 };
                    let detail = format!("plan failed: {why}");
                    return (summary, Some(detail), None);
                }
            }
        }
        None => (None, 0.0),
    };
    let mut s = run_task(env, pair.controller.as_mut(), task, plan.as_ref(), opts);
    if !timings {
        s.metrics.act_us_mean = 0.0;
        s.metrics.act_us_max = 0.0;
    }
    s.metrics.plan_ms = if timings { plan_ms } else { 0.0 };
    let full = rows.then(|| EpisodeTrace::take(&mut s, plan.as_ref()));
    (s, None, full)
}

/// Per-thread state: an env and the planners built for this scenario.
struct Worker<'a> {
    scenario: &'a Arc<Scenario>,
    entries: &'a [PlannerEntry],
    env: Option<Env>,
    pairs: Vec<Option<Result<PlannerPair, BuildError>>>,
}

impl Worker<'_> {
    fn job(&mut self, p: usize, e: u32, cfg: &RunConfig) -> EpisodeRecord {
        let task = episode_task(self.scenario, cfg.seed, e);
        let bounds = Bounds::of(&task);
        let mut rec = self.episode(p, e, cfg, task);
        bounds.set(&mut rec);
        rec
    }

    fn episode(&mut self, p: usize, e: u32, cfg: &RunConfig, task: Task) -> EpisodeRecord {
        let entry = self.entries[p];
        let ids = (
            self.scenario.name.as_str(),
            entry.name,
            e,
            task.seed,
            task.target,
        );
        if self.pairs[p].is_none() {
            self.pairs[p] = Some(entry.build(self.scenario));
        }
        let pair = match self.pairs[p].as_mut() {
            Some(Ok(pair)) => pair,
            Some(Err(why)) => return EpisodeRecord::error(ids, why.to_string()),
            None => unreachable!("built above"),
        };
        let env = match &mut self.env {
            Some(env) => env,
            slot @ None => match Env::new(task.clone(), SimConfig::default()) {
                Ok(env) => slot.insert(env),
                Err(e) => return EpisodeRecord::error(ids, e.to_string()),
            },
        };
        let modes = (cfg.timings, cfg.traces.may_keep(e));
        let result = catch_unwind(AssertUnwindSafe(|| run_one(env, pair, task, modes)));
        match result {
            Ok((summary, why, full)) => {
                let mut r = EpisodeRecord::from_summary(ids, summary, cfg.criterion);
                if let Some(why) = why {
                    r.detail = why;
                }
                if cfg.traces.keeps(e, r.success()) {
                    r.full = full.map(Box::new);
                }
                r
            }
            Err(p_err) => {
                // The env and the planner may be left inconsistent: rebuild both.
                self.env = None;
                self.pairs[p] = None;
                EpisodeRecord::error(ids, format!("panic: {}", panic_message(p_err.as_ref())))
            }
        }
    }
}

/// Episode `e` of `scenario` (the target every registered planner gets as its episode
/// `e`) run by a controller that is not in the registry (a policy from Python, say),
/// recorded under `name` as the harness records its planners' episodes. `env` is any
/// environment of `scenario` (it is reset to the episode's task).
pub fn controller_episode(
    env: &mut Env,
    ctrl: &mut dyn crane_core::Controller,
    name: &str,
    e: u32,
    cfg: &RunConfig,
) -> EpisodeRecord {
    let scenario = Arc::clone(env.scenario());
    let task = episode_task(&scenario, cfg.seed, e);
    let bounds = Bounds::of(&task);
    let ids = (scenario.name.as_str(), name, e, task.seed, task.target);
    let mut s = run_task(env, ctrl, task, None, EPISODE_OPTIONS);
    if !cfg.timings {
        s.metrics.act_us_mean = 0.0;
        s.metrics.act_us_max = 0.0;
    }
    let mut rec = EpisodeRecord::from_summary(ids, s, cfg.criterion);
    bounds.set(&mut rec);
    rec
}

/// A task's time bounds and reference, as its records carry them.
struct Bounds {
    reach_s: f64,
    place_s: f64,
    set_down_s: f64,
    reference_s: f64,
}

impl Bounds {
    fn of(task: &Task) -> Bounds {
        let (rest, _) = task.scenario.rest_for(task.target);
        Bounds {
            reach_s: crane_core::transport_time_lower_bound(task).time_s,
            place_s: crane_core::placement_time_lower_bound(task).time_s,
            set_down_s: crane_core::set_down_time_lower_bound(task, rest).time_s,
            reference_s: crane_core::time_reference(task, rest),
        }
    }

    fn set(&self, rec: &mut EpisodeRecord) {
        rec.set_time_bound(self.reach_s, self.place_s);
        rec.set_cycle_bounds(self.set_down_s, self.reference_s);
    }
}

/// Runs every entry on `cfg.episodes` targets of `scenario`; `progress` is called
/// after each episode with the number done. Records come ordered by planner, then
/// episode.
pub fn run_scenario(
    scenario: &Arc<Scenario>,
    entries: &[PlannerEntry],
    cfg: &RunConfig,
    progress: &(dyn Fn(usize) + Sync),
) -> Vec<EpisodeRecord> {
    run_scenario_jobs(scenario, entries, cfg, &|_| true, progress)
}

/// `scenario` with the lift ending `ending` (`success.ending`): itself when it has it
/// already, a copy otherwise.
pub fn with_ending(scenario: &Arc<Scenario>, ending: crane_core::Ending) -> Arc<Scenario> {
    if scenario.success.ending == ending {
        Arc::clone(scenario)
    } else {
        let mut s = Scenario::clone(scenario);
        s.success.ending = ending;
        Arc::new(s)
    }
}

/// [`run_scenario`] for the jobs `keep` accepts: job `p * episodes + e` is planner `p`'s
/// episode `e` (the order of the records). The episodes end as the run's criterion
/// asks ([`Criterion::ending`](crate::Criterion::ending)).
pub fn run_scenario_jobs(
    scenario: &Arc<Scenario>,
    entries: &[PlannerEntry],
    cfg: &RunConfig,
    keep: &(dyn Fn(usize) -> bool + Sync),
    progress: &(dyn Fn(usize) + Sync),
) -> Vec<EpisodeRecord> {
    let scenario = &with_ending(scenario, cfg.criterion.ending());
    let per = cfg.episodes as usize;
    let n = entries.len();
    // Interleave planners so that progress shows all of them.
    let order: Vec<(usize, usize)> = (0..n * per)
        .map(|j| (j % n, j / n))
        .filter(|&(p, e)| keep(p * per + e))
        .collect();
    let jobs = order.len();
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<EpisodeRecord>>> = Mutex::new(vec![None; n * per]);
    std::thread::scope(|scope| {
        for _ in 0..cfg.threads.max(1).min(jobs.max(1)) {
            scope.spawn(|| {
                let mut w = Worker {
                    scenario,
                    entries,
                    env: None,
                    pairs: (0..entries.len()).map(|_| None).collect(),
                };
                loop {
                    let j = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&(p, e)) = order.get(j) else {
                        break;
                    };
                    let rec = w.job(p, e as u32, cfg);
                    if let Ok(mut r) = results.lock() {
                        r[p * per + e] = Some(rec);
                    }
                    progress(done.fetch_add(1, Ordering::Relaxed) + 1);
                }
            });
        }
    });
    results
        .into_inner()
        .unwrap_or_else(|e| e.into_inner())
        .into_iter()
        .flatten()
        .collect()
}
