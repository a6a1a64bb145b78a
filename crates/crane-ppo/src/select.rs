//! Model selection on held-out validation targets: the deterministic policy of every
//! checkpoint is run on targets of the *training* scenes drawn with validation seeds
//! (never the scenes' evaluation seeds, [`crane_core::Task::episode_seed`]), and the best
//! checkpoint becomes the model.
//!
//! Why: the deterministic policy's success varies a lot from checkpoint to checkpoint of
//! one run (docs/experiments.md: 50-100 % between 500k and 1M steps), while the training
//! statistics, taken with exploration noise and at the curriculum's tolerance, do not
//! show it. Keeping the final policy would pick a point of that oscillation at random.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use crane_core::{Controller, Scenario, Task};
use crane_sim::{Env, RunOptions, SimConfig, run_task};

use serde::{Deserialize, Serialize};

use crate::checkpoint::{Checkpoint, checkpoints_in};
use crate::controller::PpoController;
use crate::error::PpoError;
use crate::policy::Policy;

/// The first validation seed: target `i` of a scene is `Task::sample(scene, VALIDATION_SEED
/// + i)`.
pub const VALIDATION_SEED: u64 = 0x5EED_0000;

/// Success of one policy on the validation targets of each scene.
#[derive(Debug, Clone, PartialEq)]
pub struct Validation {
    /// Success rate per scene, in the order of the scenes given.
    pub success: Vec<f64>,
}

impl Validation {
    /// Mean success over the scenes.
    pub fn mean(&self) -> f64 {
        if self.success.is_empty() {
            0.0
        } else {
            self.success.iter().sum::<f64>() / self.success.len() as f64
        }
    }

    /// The lowest success over the scenes.
    pub fn min(&self) -> f64 {
        self.success.iter().copied().fold(f64::INFINITY, f64::min)
    }
}

/// Runs `policy` deterministically on `episodes` validation targets of each scene.
pub fn validate(
    policy: Policy,
    scenes: &[Arc<Scenario>],
    episodes: u32,
) -> Result<Validation, PpoError> {
    Ok(validate_against(policy, scenes, episodes, None)?.validation)
}

/// A validation, and how many targets of each scene it ran (fewer than asked when it
/// was stopped).
#[derive(Debug, Clone, PartialEq)]
pub struct Tally {
    /// Success rate per scene over the targets run.
    pub validation: Validation,
    /// Targets run per scene.
    pub targets: u32,
    /// Successes per scene.
    pub successes: Vec<u32>,
}

/// Whether a candidate with `ok[k]` successes in the first `done[k]` of `episodes`
/// targets of each scene `k` can still end with (total, lowest scene) successes above
/// `beat`: only if it does with every target left a success, since that outcome is at
/// least as high in both.
fn can_beat(ok: &[u32], done: &[u32], episodes: u32, beat: (u32, u32)) -> bool {
    let most = |k: usize| ok[k] + (episodes - done[k]);
    let total = (0..ok.len()).map(most).sum::<u32>();
    let lowest = (0..ok.len()).map(most).min().unwrap_or(0);
    (total, lowest) > beat
}

/// The counts of one candidate's validation: successes and targets run per scene.
#[derive(Debug, Clone, PartialEq)]
struct Count {
    ok: Vec<u32>,
    done: Vec<u32>,
}

impl Count {
    fn tally(&self) -> Tally {
        let success = self
            .ok
            .iter()
            .zip(&self.done)
            .map(|(&o, &d)| {
                if d == 0 {
                    0.0
                } else {
                    f64::from(o) / f64::from(d)
                }
            })
            .collect();
        Tally {
            validation: Validation { success },
            targets: self.done.iter().copied().min().unwrap_or(0),
            successes: self.ok.clone(),
        }
    }
}

/// Where the workers of one candidate stand: outcomes by episode index, and the count
/// over the longest run of them from the first.
struct Progress {
    outcome: Vec<Option<bool>>,
    counted: usize,
    count: Count,
    stopped: bool,
}

/// A worker's state maker and episode player, shared by the workers of a candidate.
type MakeWorker<'a, W> = &'a (dyn Fn() -> Result<W, PpoError> + Sync);
type PlayEpisode<'a, W> = &'a (dyn Fn(&mut W, usize, u32) -> bool + Sync);

/// Runs one candidate's validation episodes, episode `j` being target `j / scenes` of
/// scene `j % scenes` (target `i` of every scene before target `i + 1`), on `threads`
/// workers that each take the next episode not yet taken. Outcomes are counted in
/// episode order, and the count stops at the first episode after which its successes,
/// with every episode left counted as a success, could no longer give a (total, lowest
/// scene) pair above `beat`. So the count does not depend on the threads or their
/// timing; a worker may have run up to `threads - 1` episodes past the stop in vain.
///
/// `worker` makes one worker's state (its controller and environments), `run` plays
/// episode (scene, target) with it and says whether it succeeded.
fn count_episodes<W>(
    scenes: usize,
    episodes: u32,
    threads: usize,
    beat: Option<(u32, u32)>,
    worker: MakeWorker<'_, W>,
    run: PlayEpisode<'_, W>,
) -> Result<Count, PpoError> {
    let total = scenes * episodes as usize;
    let next = AtomicUsize::new(0);
    let failed = || PpoError::ThreadFailed { task: "validation" };
    let progress = Mutex::new(Progress {
        outcome: vec![None; total],
        counted: 0,
        count: Count {
            ok: vec![0; scenes],
            done: vec![0; scenes],
        },
        stopped: false,
    });
    let work = || -> Result<(), PpoError> {
        let mut state = None;
        loop {
            if progress.lock().map_err(|_| failed())?.stopped {
                return Ok(());
            }
            let j = next.fetch_add(1, Ordering::Relaxed);
            if j >= total {
                return Ok(());
            }
            let w = match &mut state {
                Some(w) => w,
                None => state.insert(worker()?),
            };
            let success = run(w, j % scenes, (j / scenes) as u32);
            let mut p = progress.lock().map_err(|_| failed())?;
            p.outcome[j] = Some(success);
            while !p.stopped && p.counted < total {
                let Some(s) = p.outcome[p.counted] else { break };
                let k = p.counted % scenes;
                p.count.ok[k] += u32::from(s);
                p.count.done[k] += 1;
                p.counted += 1;
                if beat.is_some_and(|b| !can_beat(&p.count.ok, &p.count.done, episodes, b)) {
                    p.stopped = true;
                }
            }
        }
    };
    let threads = threads.clamp(1, total.max(1));
    std::thread::scope(|s| {
        let handles: Vec<_> = (1..threads).map(|_| s.spawn(work)).collect();
        let mine = work();
        for h in handles {
            h.join().unwrap_or_else(|_| Err(failed()))?;
        }
        mine
    })?;
    Ok(progress.into_inner().map_err(|_| failed())?.count)
}

/// A validation worker: a controller for the policy and an environment per scene.
struct Validator {
    ctrl: PpoController,
    envs: Vec<Env>,
}

impl Validator {
    fn new(policy: Policy, scenes: &[Arc<Scenario>]) -> Result<Validator, PpoError> {
        let envs = scenes
            .iter()
            .map(|s| {
                Env::new(
                    Task::sample(Arc::clone(s), VALIDATION_SEED),
                    SimConfig::default(),
                )
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Validator {
            ctrl: PpoController::new(policy)?,
            envs,
        })
    }

    fn run(&mut self, scenes: &[Arc<Scenario>], k: usize, target: u32) -> bool {
        let task = Task::sample(Arc::clone(&scenes[k]), VALIDATION_SEED + u64::from(target));
        run_task(
            &mut self.envs[k],
            &mut self.ctrl as &mut dyn Controller,
            task,
            None,
            RunOptions::default(),
        )
        .outcome
        .is_success()
    }
}

/// Runs `policy` on the validation targets on one thread, stopped against `beat` as
/// [`count_episodes`] says.
fn validate_against(
    policy: Policy,
    scenes: &[Arc<Scenario>],
    episodes: u32,
    beat: Option<(u32, u32)>,
) -> Result<Tally, PpoError> {
    let cell = Mutex::new(Some(policy));
    let worker = || {
        let policy = cell.lock().ok().and_then(|mut p| p.take());
        Validator::new(
            policy.ok_or(PpoError::ThreadFailed { task: "validation" })?,
            scenes,
        )
    };
    let run = |v: &mut Validator, k: usize, i: u32| v.run(scenes, k, i);
    Ok(count_episodes(scenes.len(), episodes, 1, beat, &worker, &run)?.tally())
}

/// One candidate's result.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    /// The checkpoint file.
    pub path: PathBuf,
    /// Training steps behind it.
    pub steps: u64,
    /// Its validation (over the targets it ran).
    pub validation: Validation,
    /// Validation targets it ran per scene: all of them, or fewer where it was stopped
    /// because it could no longer be chosen.
    pub targets: u32,
}

/// The choice's key: total successes, the lowest scene's successes, steps.
fn key(successes: &[u32], steps: u64) -> (u32, u32, u64) {
    let total = successes.iter().sum();
    let lowest = successes.iter().copied().min().unwrap_or(0);
    (total, lowest, steps)
}

/// The choice over candidates `0..steps.len()` (their training steps given), each
/// validated by [`count_episodes`] with `worker(c)` and `run`: newest first, one
/// candidate at a time on all `threads`, each against the best complete candidate
/// before it. Returns every candidate's count and the index of the best.
fn choose<W>(
    steps: &[u64],
    scenes: usize,
    episodes: u32,
    threads: usize,
    worker: &(dyn Fn(usize) -> Result<W, PpoError> + Sync),
    run: PlayEpisode<'_, W>,
) -> Result<(Vec<Count>, usize), PpoError> {
    let mut found: Vec<Option<Count>> = vec![None; steps.len()];
    let mut best: Option<(usize, (u32, u32, u64))> = None;
    for c in (0..steps.len()).rev() {
        let beat = best.map(|(_, (total, lowest, _))| (total, lowest));
        let count = count_episodes(scenes, episodes, threads, beat, &|| worker(c), run)?;
        let complete = count.done.iter().all(|&d| d == episodes);
        let k = key(&count.ok, steps[c]);
        if complete && best.is_none_or(|(_, b)| k > b) {
            best = Some((c, k));
        }
        found[c] = Some(count);
    }
    let counts: Vec<Count> = found.into_iter().flatten().collect();
    let (best, _) = best.ok_or_else(|| PpoError::Config {
        field: "validation".into(),
        problem: "no candidate completed its validation".into(),
    })?;
    Ok((counts, best))
}

/// Validates the checkpoints in `paths` and returns them (in input order) with the index
/// of the best: the most successes over the scenes' `episodes` validation targets each
/// (the highest mean success), then the most in its lowest scene, then the later
/// checkpoint.
///
/// Candidates are validated newest first, one at a time with its episodes spread over
/// `threads` workers. Each runs against the best complete candidate before it: it is
/// stopped once even success on every target it has left would not lift it above that
/// one (ties go to the later checkpoint, which that one is). Stopping never changes the
/// choice, only the work: the same checkpoint is chosen as by validating every
/// candidate in full, and every thread count stops the same candidates at the same
/// targets, so the record is the same too.
pub fn select(
    paths: &[PathBuf],
    scenes: &[Arc<Scenario>],
    episodes: u32,
    threads: usize,
) -> Result<(Vec<Candidate>, usize), PpoError> {
    if paths.is_empty() {
        return Err(PpoError::Config {
            field: "validation".into(),
            problem: "no checkpoint to select from".into(),
        });
    }
    let steps = paths
        .iter()
        .map(|p| Ok(Checkpoint::load(p)?.meta.progress.steps_done))
        .collect::<Result<Vec<u64>, PpoError>>()?;
    let worker = |c: usize| {
        let policy = Policy::from_checkpoint(Checkpoint::load(&paths[c])?)?;
        Validator::new(policy, scenes)
    };
    let run = |v: &mut Validator, k: usize, i: u32| v.run(scenes, k, i);
    let (counts, best) = choose(&steps, scenes.len(), episodes, threads, &worker, &run)?;
    let cands = counts
        .iter()
        .zip(paths.iter().zip(&steps))
        .map(|(count, (path, &steps))| {
            let t = count.tally();
            Candidate {
                path: path.clone(),
                steps,
                validation: t.validation,
                targets: t.targets,
            }
        })
        .collect();
    Ok((cands, best))
}

/// One checkpoint's validation in the model selection.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CandidateRecord {
    /// Training steps behind the checkpoint.
    pub steps: u64,
    /// Validation success per training scene, in the recipe's order (over the targets
    /// it ran).
    pub success: Vec<f64>,
    /// Validation targets per scene it ran before it was stopped, because it could no
    /// longer be chosen (none: all of them).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stopped_after: Option<u32>,
}

/// The model selection of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Selection {
    /// Steps of the chosen checkpoint.
    pub chosen_steps: u64,
    /// Mean validation success of the chosen checkpoint over the scenes.
    pub chosen_success: f64,
    /// Wall time of the selection (s).
    pub wall_s: f64,
    /// Validation targets per scene.
    pub validation_episodes: u32,
    /// The first validation seed (hexadecimal).
    pub validation_seed: String,
    /// The scenes validated on.
    pub scenes: Vec<String>,
    /// Every checkpoint's validation.
    pub candidates: Vec<CandidateRecord>,
}

/// Validates the checkpoints of `ckpt_dir` up to `max_steps` on `episodes` validation
/// targets of each scene of `scenes`, on `threads` threads ([`select`]), writes the best
/// as the model `model_path` (its policy alone: no optimiser or run state), and returns
/// the record of the choice. `starting` is told how many checkpoints are validated.
pub fn select_model(
    ckpt_dir: &Path,
    max_steps: u64,
    scenes: &[Arc<Scenario>],
    episodes: u32,
    threads: usize,
    model_path: &Path,
    starting: &mut dyn FnMut(usize),
) -> Result<Selection, PpoError> {
    let t0 = std::time::Instant::now();
    let paths = checkpoints_in(ckpt_dir, max_steps)?;
    starting(paths.len());
    let (cands, best) = select(&paths, scenes, episodes, threads)?;
    let chosen = &cands[best];
    let ckpt = Checkpoint::load(&chosen.path)?;
    let progress = ckpt.meta.progress.clone();
    Policy::from_checkpoint(ckpt)?
        .to_checkpoint(progress)?
        .save(model_path)?;
    Ok(Selection {
        chosen_steps: chosen.steps,
        chosen_success: chosen.validation.mean(),
        wall_s: t0.elapsed().as_secs_f64(),
        validation_episodes: episodes,
        validation_seed: format!("{VALIDATION_SEED:#x}"),
        scenes: scenes.iter().map(|s| s.name.clone()).collect(),
        candidates: cands
            .iter()
            .map(|c| CandidateRecord {
                steps: c.steps,
                success: c.validation.success.clone(),
                stopped_after: (c.targets < episodes).then_some(c.targets),
            })
            .collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(s: &[f64]) -> Validation {
        Validation {
            success: s.to_vec(),
        }
    }

    /// The stopping rule against every way the targets left could turn out: a candidate
    /// is stopped exactly when no outcome of them lifts its (total, lowest scene) pair
    /// above the best one's.
    #[test]
    fn a_candidate_is_stopped_only_when_no_outcome_could_win() {
        let episodes = 3u32;
        let mut cases = 0;
        // Two scenes: successes and targets run so far in each, and the pair to beat.
        for d0 in 0..=episodes {
            for d1 in 0..=episodes {
                for o0 in 0..=d0 {
                    for o1 in 0..=d1 {
                        for bt in 0..=2 * episodes {
                            for bm in 0..=episodes.min(bt) {
                                let beat = (bt, bm);
                                let mut wins = false;
                                for r0 in 0..=episodes - d0 {
                                    for r1 in 0..=episodes - d1 {
                                        let (a, b) = (o0 + r0, o1 + r1);
                                        wins |= (a + b, a.min(b)) > beat;
                                    }
                                }
                                let got = can_beat(&[o0, o1], &[d0, d1], episodes, beat);
                                assert_eq!(got, wins, "{o0}/{d0} {o1}/{d1} against {beat:?}");
                                cases += 1;
                            }
                        }
                    }
                }
            }
        }
        assert!(cases > 1000);
    }

    /// Random outcome tables: the stopped, parallel choice is the choice over full
    /// validations, and every thread count gives the same counts.
    #[test]
    fn the_choice_and_counts_are_those_of_full_validation_on_any_thread_count() {
        let mut state = 0x2545_F491_4F6C_DD1Du64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let mut stopped = 0;
        for case in 0..200 {
            let (n, scenes, episodes) = (1 + case % 6, 1 + case % 3, 1 + (case % 5) as u32);
            // Outcome of candidate c on (scene k, target i); success rates rise with c.
            let table: Vec<Vec<bool>> = (0..n)
                .map(|c| {
                    (0..scenes * episodes as usize)
                        .map(|_| next() % (n as u64 + 1) <= c as u64)
                        .collect()
                })
                .collect();
            let steps: Vec<u64> = (0..n as u64).map(|c| 100 * (c + 1)).collect();
            let full = (0..n)
                .max_by_key(|&c| {
                    let mut ok = vec![0u32; scenes];
                    for (j, &s) in table[c].iter().enumerate() {
                        ok[j % scenes] += u32::from(s);
                    }
                    key(&ok, steps[c])
                })
                .unwrap();
            let run = |c: &mut usize, k: usize, i: u32| table[*c][i as usize * scenes + k];
            let mut first = None;
            for threads in 1..=4 {
                let (counts, best) =
                    choose(&steps, scenes, episodes, threads, &|c| Ok(c), &run).unwrap();
                assert_eq!(best, full, "case {case}, {threads} threads");
                match &first {
                    None => first = Some(counts),
                    Some(f) => assert_eq!(&counts, f, "case {case}, {threads} threads"),
                }
            }
            let counts = first.unwrap();
            stopped += counts
                .iter()
                .filter(|c| c.done.iter().any(|&d| d < episodes))
                .count();
        }
        // The tables do stop candidates, so the stopping is exercised.
        assert!(stopped > 50, "{stopped}");
    }

    #[test]
    fn mean_and_min_over_scenes() {
        let x = v(&[0.5, 1.0, 0.0]);
        assert!((x.mean() - 0.5).abs() < 1e-12);
        assert_eq!(x.min(), 0.0);
        assert_eq!(v(&[]).mean(), 0.0);
    }
}
