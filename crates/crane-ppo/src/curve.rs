//! The learning curve: one row per training iteration, written as CSV atomically.

use std::path::Path;

use crate::checkpoint::write_atomic;
use crate::error::PpoError;

/// The CSV header.
pub const CURVE_HEADER: &str = "steps,mean_return,success_rate,mean_episode_length";

/// One point of the learning curve, over the last 100 finished training episodes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurveRow {
    /// Environment steps done.
    pub steps: u64,
    /// Mean episode return (sum of unscaled rewards).
    pub mean_return: f64,
    /// Fraction of episodes that reached the target.
    pub success_rate: f64,
    /// Mean episode length (control steps).
    pub mean_episode_length: f64,
}

/// The rows so far.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LearningCurve {
    /// Rows in step order.
    pub rows: Vec<CurveRow>,
}

impl LearningCurve {
    /// Adds a row unless it has no finished episode behind it yet (NaN statistics).
    pub fn push(&mut self, row: CurveRow) {
        if row.mean_return.is_finite() && row.success_rate.is_finite() {
            self.rows.push(row);
        }
    }

    /// The CSV text.
    pub fn to_csv(&self) -> String {
        let mut s = String::from(CURVE_HEADER);
        s.push('\n');
        for r in &self.rows {
            s.push_str(&format!(
                "{},{},{},{}\n",
                r.steps, r.mean_return, r.success_rate, r.mean_episode_length
            ));
        }
        s
    }

    /// Parses CSV text written by [`Self::to_csv`].
    pub fn from_csv(text: &str, path: &Path) -> Result<LearningCurve, PpoError> {
        let bad = |line: usize, why: &str| PpoError::CheckpointFile {
            path: path.to_path_buf(),
            problem: format!("learning curve line {line}: {why}"),
        };
        let mut lines = text.lines();
        if lines.next() != Some(CURVE_HEADER) {
            return Err(bad(
                1,
                "header is not `steps,mean_return,success_rate,mean_episode_length`",
            ));
        }
        let mut rows = Vec::new();
        for (i, line) in lines.enumerate() {
            let f: Vec<&str> = line.split(',').collect();
            if f.len() != 4 {
                return Err(bad(i + 2, "expected 4 fields"));
            }
            let num = |k: usize| f[k].parse::<f64>().map_err(|_| bad(i + 2, "not a number"));
            rows.push(CurveRow {
                steps: f[0]
                    .parse()
                    .map_err(|_| bad(i + 2, "steps is not an integer"))?,
                mean_return: num(1)?,
                success_rate: num(2)?,
                mean_episode_length: num(3)?,
            });
        }
        Ok(LearningCurve { rows })
    }

    /// Writes the CSV to `path` atomically.
    pub fn write(&self, path: &Path) -> Result<(), PpoError> {
        write_atomic(path, self.to_csv().as_bytes())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_round_trips_and_skips_rows_without_episodes() {
        let mut c = LearningCurve::default();
        c.push(CurveRow {
            steps: 2048,
            mean_return: f64::NAN,
            success_rate: f64::NAN,
            mean_episode_length: f64::NAN,
        });
        c.push(CurveRow {
            steps: 4096,
            mean_return: -1.25,
            success_rate: 0.5,
            mean_episode_length: 120.0,
        });
        let text = c.to_csv();
        assert_eq!(text, format!("{CURVE_HEADER}\n4096,-1.25,0.5,120\n"));
        let back = LearningCurve::from_csv(&text, Path::new("x.csv")).unwrap();
        assert_eq!(back, c);
    }
}
