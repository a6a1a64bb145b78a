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

use crate::PpoError;
use crate::crane::PpoController;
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
    let mut ctrl = PpoController::new(policy)?;
    let mut success = Vec::with_capacity(scenes.len());
    for s in scenes {
        let mut env = Env::new(
            Task::sample(Arc::clone(s), VALIDATION_SEED),
            SimConfig::default(),
        )
        .map_err(|e| PpoError::Env(e.to_string()))?;
        let mut ok = 0u32;
        for i in 0..episodes {
            let task = Task::sample(Arc::clone(s), VALIDATION_SEED + u64::from(i));
            let r = run_task(
                &mut env,
                &mut ctrl as &mut dyn Controller,
                task,
                None,
                RunOptions::default(),
            );
            ok += u32::from(r.outcome.is_success());
        }
        success.push(if episodes == 0 {
            0.0
        } else {
            f64::from(ok) / f64::from(episodes)
        });
    }
    Ok(Validation { success })
}

/// The checkpoints `step_<N>.ppo` in `dir` with `N <= max_steps`, in step order.
pub fn checkpoints_in(dir: &Path, max_steps: u64) -> Result<Vec<PathBuf>, PpoError> {
    let mut found: Vec<(u64, PathBuf)> = std::fs::read_dir(dir)
        .map_err(|source| PpoError::Io {
            path: dir.to_path_buf(),
            source,
        })?
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            let step: u64 = name
                .strip_prefix("step_")?
                .strip_suffix(".ppo")?
                .parse()
                .ok()?;
            (step <= max_steps).then(|| (step, e.path()))
        })
        .collect();
    found.sort();
    Ok(found.into_iter().map(|(_, p)| p).collect())
}

/// One candidate's result.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    /// The checkpoint file.
    pub path: PathBuf,
    /// Training steps behind it.
    pub steps: u64,
    /// Its validation.
    pub validation: Validation,
}

/// Validates every checkpoint in `paths` on `threads` threads (results in input order)
/// and returns them with the index of the best: highest mean success, then highest
/// lowest-scene success, then the later checkpoint.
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
    let next = std::sync::atomic::AtomicUsize::new(0);
    let results: std::sync::Mutex<Vec<Option<Result<Candidate, PpoError>>>> =
        std::sync::Mutex::new((0..paths.len()).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..threads.clamp(1, paths.len()) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    if i >= paths.len() {
                        break;
                    }
                    let r = candidate(&paths[i], scenes, episodes);
                    if let Ok(mut v) = results.lock() {
                        v[i] = Some(r);
                    }
                }
            });
        }
    });
    let cands = results
        .into_inner()
        .unwrap_or_else(|e| e.into_inner())
        .into_iter()
        .map(|r| r.unwrap_or_else(|| Err(PpoError::Env("validation thread failed".into()))))
        .collect::<Result<Vec<_>, _>>()?;
    let mut best = 0;
    for (i, c) in cands.iter().enumerate() {
        let b = &cands[best].validation;
        let v = &c.validation;
        let key = (v.mean(), v.min(), c.steps);
        let bkey = (b.mean(), b.min(), cands[best].steps);
        if key.partial_cmp(&bkey) == Some(std::cmp::Ordering::Greater) {
            best = i;
        }
    }
    Ok((cands, best))
}

fn candidate(path: &Path, scenes: &[Arc<Scenario>], episodes: u32) -> Result<Candidate, PpoError> {
    let ckpt = crate::checkpoint::Checkpoint::load(path)?;
    let steps = ckpt.meta.progress.steps_done;
    let policy = Policy::from_checkpoint(ckpt)?;
    Ok(Candidate {
        path: path.to_path_buf(),
        steps,
        validation: validate(policy, scenes, episodes)?,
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

    #[test]
    fn mean_and_min_over_scenes() {
        let x = v(&[0.5, 1.0, 0.0]);
        assert!((x.mean() - 0.5).abs() < 1e-12);
        assert_eq!(x.min(), 0.0);
        assert_eq!(v(&[]).mean(), 0.0);
    }
}
