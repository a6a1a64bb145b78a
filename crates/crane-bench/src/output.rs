//! Tidy CSV, `meta.json` and atomic file writing.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::metrics::{EpisodeRecord, Summary};

/// Column names of `episodes.csv`, in order (DESIGN.md, then the extras).
pub const EPISODE_COLUMNS: [&str; 31] = [
    "scenario",
    "planner",
    "episode",
    "seed",
    "target_x_m",
    "target_y_m",
    "target_z_m",
    "outcome",
    "success",
    "time_s",
    "steps",
    "path_m",
    "max_swing_deg",
    "rms_swing_deg",
    "residual_swing_deg",
    "final_error_m",
    "min_clearance_m",
    "plan_ms",
    "act_us_mean",
    "act_us_max",
    "fallbacks",
    "detail",
    "time_lb_s",
    "time_ratio",
    "reached",
    "placed",
    "settle_error_m",
    "payload_speed_m_s",
    "place_time_s",
    "place_time_ratio",
    "envelope_exceeded_steps",
];

/// Column names of `summary.csv`, in order.
pub const SUMMARY_COLUMNS: [&str; 25] = [
    "scenario",
    "planner",
    "episodes",
    "successes",
    "success_rate",
    "success_ci_low",
    "success_ci_high",
    "time_s_median",
    "time_s_q1",
    "time_s_q3",
    "max_swing_deg_median",
    "max_swing_deg_q1",
    "max_swing_deg_q3",
    "plan_ms_mean",
    "act_us_mean",
    "time_ratio_median",
    "reach_rate",
    "reach_ci_low",
    "reach_ci_high",
    "placement_rate",
    "placement_ci_low",
    "placement_ci_high",
    "place_time_ratio_median",
    "envelope_exceeded_rate",
    "residual_swing_deg_median",
];

/// A number with `d` decimals; empty for NaN and infinities.
pub fn num(x: f64, d: usize) -> String {
    if x.is_finite() {
        let s = format!("{x:.d$}");
        // No "-0.000".
        if s.trim_start_matches('-')
            .chars()
            .all(|c| c == '0' || c == '.')
        {
            s.trim_start_matches('-').to_string()
        } else {
            s
        }
    } else {
        String::new()
    }
}

/// The bytes of a CSV table: `header`, then `rows`.
pub(crate) fn csv_bytes(
    header: &[&str],
    rows: impl Iterator<Item = Vec<String>>,
) -> std::io::Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(header).map_err(std::io::Error::other)?;
    for r in rows {
        w.write_record(&r).map_err(std::io::Error::other)?;
    }
    w.into_inner()
        .map_err(|e| std::io::Error::other(e.to_string()))
}

/// The bytes of `episodes.csv`.
pub fn episodes_csv(records: &[EpisodeRecord]) -> std::io::Result<Vec<u8>> {
    csv_bytes(
        &EPISODE_COLUMNS,
        records.iter().map(|r| {
            vec![
                r.scenario.clone(),
                r.planner.clone(),
                r.episode.to_string(),
                r.seed.to_string(),
                num(r.target.x, 4),
                num(r.target.y, 4),
                num(r.target.z, 4),
                r.outcome.label().to_string(),
                u8::from(r.success()).to_string(),
                num(r.time_s, 2),
                r.steps.to_string(),
                num(r.path_m, 4),
                num(r.max_swing_deg, 4),
                num(r.rms_swing_deg, 4),
                num(r.residual_swing_deg, 4),
                num(r.final_error_m, 4),
                num(r.min_clearance_m, 4),
                num(r.plan_ms, 3),
                num(r.act_us_mean, 2),
                num(r.act_us_max, 2),
                r.fallbacks.to_string(),
                r.detail.clone(),
                num(r.time_lb_s, 2),
                num(r.time_ratio(), 3),
                u8::from(r.reached).to_string(),
                u8::from(r.placed).to_string(),
                num(r.settle_error_m, 4),
                num(r.payload_speed_m_s, 4),
                num(r.place_time_s, 2),
                num(r.place_time_ratio(), 3),
                r.envelope_exceeded_steps
                    .map_or_else(String::new, |n| n.to_string()),
            ]
        }),
    )
}

/// The bytes of `summary.csv`.
pub fn summary_csv(summaries: &[Summary]) -> std::io::Result<Vec<u8>> {
    csv_bytes(
        &SUMMARY_COLUMNS,
        summaries.iter().map(|s| {
            vec![
                s.scenario.clone(),
                s.planner.clone(),
                s.episodes.to_string(),
                s.successes.to_string(),
                num(s.success_rate, 4),
                num(s.success_ci_low, 4),
                num(s.success_ci_high, 4),
                num(s.time_s[0], 3),
                num(s.time_s[1], 3),
                num(s.time_s[2], 3),
                num(s.max_swing_deg[0], 4),
                num(s.max_swing_deg[1], 4),
                num(s.max_swing_deg[2], 4),
                num(s.plan_ms_mean, 3),
                num(s.act_us_mean, 2),
                num(s.time_ratio_median, 3),
                num(s.reach_rate[0], 4),
                num(s.reach_rate[1], 4),
                num(s.reach_rate[2], 4),
                num(s.placement_rate[0], 4),
                num(s.placement_rate[1], 4),
                num(s.placement_rate[2], 4),
                num(s.place_time_ratio_median, 3),
                num(s.envelope_exceeded_rate, 4),
                num(s.residual_swing_deg_median, 4),
            ]
        }),
    )
}

/// Files to write, collected first and then written together.
#[derive(Debug, Default)]
pub struct PendingFiles {
    files: Vec<(PathBuf, Vec<u8>)>,
}

impl PendingFiles {
    /// Queues `bytes` for `path`.
    pub fn add(&mut self, path: PathBuf, bytes: Vec<u8>) {
        self.files.push((path, bytes));
    }

    /// Writes every file to a temporary name beside it, then renames them all into
    /// place: an error before the renames leaves every existing file untouched.
    pub fn commit(self) -> std::io::Result<Vec<PathBuf>> {
        let mut temps = Vec::new();
        for (path, bytes) in &self.files {
            if let Some(dir) = path.parent() {
                std::fs::create_dir_all(dir)?;
            }
            let tmp = temp_name(path);
            let result = std::fs::File::create(&tmp).and_then(|mut f| {
                f.write_all(bytes)?;
                f.sync_all()
            });
            if let Err(e) = result {
                for t in &temps {
                    let _ = std::fs::remove_file(t);
                }
                let _ = std::fs::remove_file(&tmp);
                return Err(e);
            }
            temps.push(tmp);
        }
        let mut written = Vec::new();
        for ((path, _), tmp) in self.files.iter().zip(&temps) {
            std::fs::rename(tmp, path)?;
            written.push(path.clone());
        }
        Ok(written)
    }
}

fn temp_name(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
}

/// Facts about this machine for `meta.json`.
pub fn machine() -> serde_json::Value {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into());
    let host = std::fs::read_to_string("/etc/hostname")
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|_| "unknown".into());
    serde_json::json!({
        "host": host,
        "cpu": cpu,
        "cores": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
        "os": std::env::consts::OS,
        "arch": std::env::consts::ARCH,
    })
}

/// The git revision of the working tree, with `-dirty` when it has changes.
pub fn git_revision() -> String {
    let run = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    match run(&["rev-parse", "HEAD"]) {
        Some(rev) => {
            let dirty = run(&["status", "--porcelain", "--untracked-files=no"])
                .is_some_and(|s| !s.is_empty());
            if dirty { format!("{rev}-dirty") } else { rev }
        }
        None => "unknown".into(),
    }
}

/// Versions of this crate and the key dependencies.
pub fn versions() -> serde_json::Value {
    let mut map = serde_json::Map::new();
    map.insert("crane-planners".into(), env!("CARGO_PKG_VERSION").into());
    for kv in env!("CRANE_DEP_VERSIONS")
        .split(';')
        .filter(|s| !s.is_empty())
    {
        if let Some((k, v)) = kv.split_once('=') {
            map.insert(k.into(), v.into());
        }
    }
    serde_json::Value::Object(map)
}
