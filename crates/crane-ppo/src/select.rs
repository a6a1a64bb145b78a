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
use std::sync::Arc;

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

/// Runs `policy` on the validation targets, target `i` of every scene before target
/// `i + 1`, and stops as soon as its successes, with every target left counted as a
/// success, could no longer give a (total, lowest scene) pair above `beat`.
fn validate_against(
    policy: Policy,
    scenes: &[Arc<Scenario>],
    episodes: u32,
    beat: Option<(u32, u32)>,
) -> Result<Tally, PpoError> {
    let mut ctrl = PpoController::new(policy)?;
    let mut envs = scenes
        .iter()
        .map(|s| {
            Env::new(
                Task::sample(Arc::clone(s), VALIDATION_SEED),
                SimConfig::default(),
            )
        })
        .collect::<Result<Vec<_>, _>>()?;
    let mut ok = vec![0u32; scenes.len()];
    let mut done = vec![0u32; scenes.len()];
    'targets: for i in 0..episodes {
        for (k, s) in scenes.iter().enumerate() {
            let task = Task::sample(Arc::clone(s), VALIDATION_SEED + u64::from(i));
            let r = run_task(
                &mut envs[k],
                &mut ctrl as &mut dyn Controller,
                task,
                None,
                RunOptions::default(),
            );
            ok[k] += u32::from(r.outcome.is_success());
            done[k] += 1;
            if beat.is_some_and(|b| !can_beat(&ok, &done, episodes, b)) {
                break 'targets;
            }
        }
    }
    let targets = done.iter().copied().min().unwrap_or(0);
    let success = ok
        .iter()
        .zip(&done)
        .map(|(&o, &d)| {
            if d == 0 {
                0.0
            } else {
                f64::from(o) / f64::from(d)
            }
        })
        .collect();
    Ok(Tally {
        validation: Validation { success },
        targets,
        successes: ok,
    })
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
    successes: Vec<u32>,
}

impl Candidate {
    /// The choice's key: total successes, the lowest scene's successes, steps.
    fn key(&self) -> (u32, u32, u64) {
        let total = self.successes.iter().sum();
        let lowest = self.successes.iter().copied().min().unwrap_or(0);
        (total, lowest, self.steps)
    }
}

/// Validates the checkpoints in `paths` and returns them (in input order) with the index
/// of the best: the most successes over the scenes' `episodes` validation targets each
/// (the highest mean success), then the most in its lowest scene, then the later
/// checkpoint.
///
/// Candidates are validated newest first, `threads` at a time. Each wave runs against
/// the best complete candidate of the waves before it: a candidate is stopped once even
/// success on every target it has left would not lift it above that one (ties go to the
/// later checkpoint, which that one is). Stopping never changes the choice, only the
/// work: the same checkpoint is chosen as by validating every candidate in full, and the
/// same thread count stops the same candidates at the same targets.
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
    let mut found: Vec<Option<Candidate>> = vec![None; paths.len()];
    let mut best: Option<usize> = None;
    let newest_first: Vec<usize> = (0..paths.len()).rev().collect();
    for wave in newest_first.chunks(threads.max(1)) {
        let beat = best.and_then(|b| found[b].as_ref()).map(|c| {
            let (total, lowest, _) = c.key();
            (total, lowest)
        });
        let results: Vec<Result<Candidate, PpoError>> = std::thread::scope(|s| {
            let handles: Vec<_> = wave[1..]
                .iter()
                .map(|&i| s.spawn(move || candidate(&paths[i], scenes, episodes, beat)))
                .collect();
            let mut out = vec![candidate(&paths[wave[0]], scenes, episodes, beat)];
            out.extend(handles.into_iter().map(|h| {
                h.join()
                    .unwrap_or(Err(PpoError::ThreadFailed { task: "validation" }))
            }));
            out
        });
        for (&i, r) in wave.iter().zip(results) {
            let c = r?;
            let complete = c.targets == episodes;
            let better = best
                .and_then(|b| found[b].as_ref())
                .is_none_or(|b| c.key() > b.key());
            if complete && better {
                best = Some(i);
            }
            found[i] = Some(c);
        }
    }
    let cands: Vec<Candidate> = found.into_iter().flatten().collect();
    let best = best.ok_or_else(|| PpoError::Config {
        field: "validation".into(),
        problem: "no candidate completed its validation".into(),
    })?;
    Ok((cands, best))
}

fn candidate(
    path: &Path,
    scenes: &[Arc<Scenario>],
    episodes: u32,
    beat: Option<(u32, u32)>,
) -> Result<Candidate, PpoError> {
    let ckpt = Checkpoint::load(path)?;
    let steps = ckpt.meta.progress.steps_done;
    let policy = Policy::from_checkpoint(ckpt)?;
    let t = validate_against(policy, scenes, episodes, beat)?;
    Ok(Candidate {
        path: path.to_path_buf(),
        steps,
        validation: t.validation,
        targets: t.targets,
        successes: t.successes,
    })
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

    #[test]
    fn mean_and_min_over_scenes() {
        let x = v(&[0.5, 1.0, 0.0]);
        assert!((x.mean() - 0.5).abs() < 1e-12);
        assert_eq!(x.min(), 0.0);
        assert_eq!(v(&[]).mean(), 0.0);
    }
}
