//! A run's way through its curriculum: which stage it is in, the success window of that
//! stage's latest training episodes, and the stages begun so far.

use std::collections::VecDeque;

use crane_core::Scenario;
use serde::{Deserialize, Serialize};

use crate::recipe::Curriculum;

/// How a curriculum stage began.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StageEnd {
    /// The previous stage's success rate reached `advance_success`.
    Success,
    /// The previous stage reached `max_stage_steps`.
    Steps,
}

/// The start of a curriculum stage in a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageRecord {
    /// The stage (0-based; stage 0 starts at step 0 and is not recorded).
    pub stage: u32,
    /// Its reach tolerance in the first training scene (m).
    pub reach_tol_m: f64,
    /// The training step it began at.
    pub from_step: u64,
    /// Why the previous stage ended.
    pub by: StageEnd,
}

/// The curriculum's state in a run: a stage advances when the window of its latest
/// `min_episodes` training episodes is full and at least `advance_success` of them
/// succeeded, or when it has run `max_stage_steps`.
#[derive(Debug, Clone, PartialEq)]
pub struct StageTracker {
    stage: u32,
    window: VecDeque<bool>,
    start: u64,
    begun: Vec<StageRecord>,
}

impl StageTracker {
    /// A run in `stage` since step `start`, with the window and the stages begun so far
    /// (a resumed run's as its checkpoint saved them).
    pub fn new(stage: u32, start: u64, window: Vec<bool>, begun: Vec<StageRecord>) -> Self {
        StageTracker {
            stage,
            window: VecDeque::from(window),
            start,
            begun,
        }
    }

    /// The current stage.
    pub fn stage(&self) -> u32 {
        self.stage
    }

    /// The current stage's window of successes, oldest first.
    pub fn window(&self) -> Vec<bool> {
        self.window.iter().copied().collect()
    }

    /// The step the current stage began at.
    pub fn start(&self) -> u64 {
        self.start
    }

    /// The stages begun so far.
    pub fn begun(&self) -> &[StageRecord] {
        &self.begun
    }

    /// Takes the outcomes of the episodes that ended in an iteration that finished at
    /// `steps_done`; when they complete the stage, moves to the next one and returns its
    /// record (its tolerance is that of `first`, the first training scene).
    pub fn observe(
        &mut self,
        c: &Curriculum,
        successes: impl IntoIterator<Item = bool>,
        steps_done: u64,
        first: &Scenario,
    ) -> Option<StageRecord> {
        if self.stage as usize >= c.last() {
            return None;
        }
        let cap = c.min_episodes as usize;
        for s in successes {
            if self.window.len() == cap {
                self.window.pop_front();
            }
            self.window.push_back(s);
        }
        let wins = self.window.iter().filter(|&&w| w).count();
        let succeeded = self.window.len() == cap && wins as f64 >= c.advance_success * cap as f64;
        let timed_out = c
            .max_stage_steps
            .is_some_and(|m| steps_done >= self.start + m);
        if !(succeeded || timed_out) {
            return None;
        }
        self.stage += 1;
        self.start = steps_done;
        self.window.clear();
        let row = StageRecord {
            stage: self.stage,
            reach_tol_m: c.tol(self.stage as usize, first),
            from_step: steps_done,
            by: if succeeded {
                StageEnd::Success
            } else {
                StageEnd::Steps
            },
        };
        self.begun.push(row.clone());
        Some(row)
    }
}
