//! The replay page (`bench-planners replay DIR`): one self-contained HTML file built
//! from a run's `traces/` ([`crate::trace`]) that plays the traced episodes in 3D.
//!
//! The page carries everything it shows: three.js (vendored under
//! `crates/crane-bench/assets/three/` with its licence, see the README there), the
//! page's own script and style, each scene's geometry and the traces, as base64
//! `f32` columns. It opens from a file with no network access.
//!
//! The page shows the truck, the crane's links moving with the traced joints (forward
//! kinematics from the URDF's joint origins), rope, hook, column, obstacles and
//! environment meshes, the target region and the planned path; it plays an episode
//! (play, pause, scrub, speed), draws the swing angle under the 3D view with a cursor at
//! the current time, switches between the planners traced on the same target, and marks
//! where a collision touched. `window.replay` is its test hook (see `replay.js`).

use std::path::{Path, PathBuf};

use crate::error::BenchError;
use crate::trace::{IndexRow, Phase, REACHED_EVENT, TRACE_COLUMNS, base64_le, rope_columns, slug};

/// three.js's core module, from the npm package `three` (see assets/three/README.md).
const THREE_CORE: &str = include_str!("../assets/three/three.core.min.js");
/// three.js's WebGL module, which imports the core by a relative path.
const THREE_MODULE: &str = include_str!("../assets/three/three.module.min.js");
/// three.js's licence, carried in the page beside the library.
const THREE_LICENSE: &str = include_str!("../assets/three/LICENSE");
/// The page's script.
const APP_JS: &str = include_str!("../assets/replay/replay.js");
/// The page's style.
const APP_CSS: &str = include_str!("../assets/replay/replay.css");
/// The version of three.js carried.
pub const THREE_VERSION: &str = "0.171.0";

/// The columns of a trace the page reads, in the order of its rows: the numeric ones
/// of [`TRACE_COLUMNS`] it draws, then `settling` (1 in the window after the first
/// reach, placement or set-down); the rope
/// links' columns follow them.
pub fn page_columns() -> Vec<&'static str> {
    TRACE_COLUMNS
        .iter()
        .copied()
        .filter(|c| {
            !matches!(
                *c,
                "step" | "phase" | "distance_m" | "sling_tension" | "event"
            ) && !c.starts_with("collision_")
        })
        .chain(["settling"])
        .collect()
}

/// Which traced episodes a page shows: all of them by default.
#[derive(Debug, Clone, Default)]
pub struct ReplaySelection {
    /// Episode numbers to keep.
    pub episodes: Option<Vec<u32>>,
    /// Planner names to keep.
    pub planners: Option<Vec<String>>,
    /// Scenario names to keep.
    pub scenarios: Option<Vec<String>>,
}

/// What a replay page holds.
#[derive(Debug, Clone)]
pub struct ReplayReport {
    /// The page written.
    pub path: PathBuf,
    /// Its size (bytes).
    pub bytes: usize,
    /// The episodes in it.
    pub episodes: usize,
    /// The planners in it.
    pub planners: usize,
}

fn bad(path: &Path, problem: impl Into<String>) -> BenchError {
    BenchError::Replay {
        path: path.to_path_buf(),
        problem: problem.into(),
    }
}

fn read_csv(path: &Path) -> Result<(Vec<String>, Vec<Vec<String>>), BenchError> {
    let mut r = ::csv::Reader::from_path(path).map_err(|e| bad(path, e.to_string()))?;
    let header: Vec<String> = r
        .headers()
        .map_err(|e| bad(path, e.to_string()))?
        .iter()
        .map(str::to_string)
        .collect();
    let mut rows = Vec::new();
    for rec in r.records() {
        let rec = rec.map_err(|e| bad(path, e.to_string()))?;
        rows.push(rec.iter().map(str::to_string).collect());
    }
    Ok((header, rows))
}

fn column(path: &Path, header: &[String], name: &str) -> Result<usize, BenchError> {
    header
        .iter()
        .position(|h| h == name)
        .ok_or_else(|| bad(path, format!("no column `{name}`")))
}

/// A number of a CSV cell; empty is NaN.
fn number(path: &Path, cell: &str, what: &str) -> Result<f64, BenchError> {
    if cell.is_empty() {
        return Ok(f64::NAN);
    }
    cell.parse()
        .map_err(|_| bad(path, format!("`{cell}` in column `{what}` is not a number")))
}

/// One traced episode as the page gets it.
fn episode_json(dir: &Path, row: &IndexRow) -> Result<(String, serde_json::Value), BenchError> {
    let scenario = row.scenario.clone();
    let file = dir.join(&row.trace_file);
    let (header, rows) = read_csv(&file)?;
    let links = (1..)
        .take_while(|k| header.iter().any(|h| *h == rope_columns(*k)[0]))
        .count();
    let rope: Vec<String> = (1..=links).flat_map(rope_columns).collect();
    let mut names: Vec<&str> = page_columns();
    names.extend(rope.iter().map(String::as_str));
    let mut cols = Vec::new();
    for &c in &names {
        cols.push(match c {
            "settling" => column(&file, &header, "phase")?,
            c => column(&file, &header, c)?,
        });
    }
    let mut values: Vec<f32> = Vec::with_capacity(rows.len() * cols.len());
    for r in &rows {
        for (name, &k) in names.iter().zip(&cols) {
            let cell = r.get(k).map_or("", String::as_str);
            let v = if *name == "settling" {
                let phase: Phase = cell.parse().map_err(|e: String| bad(&file, e))?;
                f64::from(u8::from(phase != Phase::Lift))
            } else {
                number(&file, cell, name)?
            };
            values.push(v as f32);
        }
    }
    if rows.is_empty() {
        return Err(bad(&file, "the trace has no rows"));
    }
    let ev = column(&file, &header, "event")?;
    let reached_at = rows
        .iter()
        .position(|r| r.get(ev).is_some_and(|e| e == REACHED_EVENT));
    let plan = match row.plan_file.as_str() {
        "" => serde_json::Value::Null,
        p => {
            let pf = dir.join(p);
            let (h, wp) = read_csv(&pf)?;
            let ks = [
                column(&pf, &h, "tip_x_m")?,
                column(&pf, &h, "tip_y_m")?,
                column(&pf, &h, "tip_z_m")?,
            ];
            let mut pts = Vec::new();
            for w in &wp {
                let mut p = [0.0; 3];
                for (x, &k) in p.iter_mut().zip(&ks) {
                    *x = number(&pf, w.get(k).map_or("", String::as_str), "tip")?;
                }
                pts.push(p);
            }
            serde_json::json!(pts)
        }
    };
    let contact = row.contact.to_array();
    let last = &rows[rows.len() - 1];
    let cw = column(&file, &header, "collision_with")?;
    let cb = column(&file, &header, "collision_by")?;
    let collision = if contact.iter().all(|c| c.is_finite()) {
        serde_json::json!({
            "point": contact,
            "with": last.get(cw).cloned().unwrap_or_default(),
            "by": last.get(cb).cloned().unwrap_or_default(),
        })
    } else {
        serde_json::Value::Null
    };
    let (model, train_seed) = match crate::registry::ppo_entry(&row.planner) {
        Some((m, seed)) => (m.entry, Some(seed)),
        None => (row.planner.as_str(), None),
    };
    Ok((
        scenario.clone(),
        serde_json::json!({
            "scenario": scenario,
            "planner": row.planner,
            "model": model,
            "train_seed": train_seed,
            "episode": row.episode,
            "seed": row.seed.to_string(),
            "target": row.target.to_array(),
            "outcome": row.outcome.label(),
            "success": row.success,
            "reached": row.reached,
            "placed": row.placed,
            "set_down": row.set_down,
            "detail": row.detail,
            "collision": collision,
            "reached_index": reached_at,
            "rows": rows.len(),
            "columns": names,
            "rope_links": links,
            "data": base64_le(&values, f32::to_le_bytes),
            "plan": plan,
            "trace_file": row.trace_file,
        }),
    ))
}

/// JSON that may sit inside a `<script>` element: `<` escaped, so no `</script>` or
/// `<!--` can end or change it.
fn script_safe(json: &str) -> String {
    json.replace('<', "\\u003c")
}

/// Builds the page of `run_dir`'s traces (`run_dir/traces/`) for the episodes `sel`
/// keeps and writes it to `out` (atomically).
pub fn write_replay(
    run_dir: &Path,
    sel: &ReplaySelection,
    out: &Path,
) -> Result<ReplayReport, BenchError> {
    let dir = run_dir.join("traces");
    let index = dir.join("index.csv");
    if !index.is_file() {
        return Err(bad(
            &index,
            "no traces here: run bench-planners with --traces (all, failures or N) into this directory first",
        ));
    }
    let bytes = std::fs::read(&index).map_err(|e| bad(&index, e.to_string()))?;
    let rows: Vec<IndexRow> =
        crate::table::read_table(&bytes).map_err(|e| bad(&index, e.to_string()))?;
    let mut episodes = Vec::new();
    let mut scenes = serde_json::Map::new();
    let mut planners = std::collections::BTreeSet::new();
    for row in &rows {
        let keep = |list: &Option<Vec<String>>, value: &str| {
            list.as_ref().is_none_or(|l| l.iter().any(|x| x == value))
        };
        let ep_ok = sel
            .episodes
            .as_ref()
            .is_none_or(|l| l.contains(&row.episode));
        if !(ep_ok && keep(&sel.planners, &row.planner) && keep(&sel.scenarios, &row.scenario)) {
            continue;
        }
        let (scenario, ep) = episode_json(&dir, row)?;
        planners.insert(row.planner.clone());
        if !scenes.contains_key(&scenario) {
            let p = dir.join(slug(&scenario)).join("scene.json");
            let text = std::fs::read_to_string(&p).map_err(|e| bad(&p, e.to_string()))?;
            let v: serde_json::Value =
                serde_json::from_str(&text).map_err(|e| bad(&p, e.to_string()))?;
            scenes.insert(scenario, v);
        }
        episodes.push(ep);
    }
    if episodes.is_empty() {
        return Err(bad(
            &index,
            format!(
                "none of its {} traced episodes is selected (--episodes, --planners, --scenario)",
                rows.len()
            ),
        ));
    }
    let n = episodes.len();
    let data = serde_json::json!({
        "title": format!("Crane lift replay: {}", run_dir.display()),
        "source": run_dir.display().to_string(),
        "git_revision": crate::output::git_revision(),
        "three_version": THREE_VERSION,
        "scenes": scenes,
        "episodes": episodes,
    });
    let data = script_safe(&serde_json::to_string(&data)?);
    let page = page(&data).into_bytes();
    let bytes = page.len();
    let mut files = crate::output::PendingFiles::default();
    files.add(out.to_path_buf(), page);
    files.commit().map_err(|source| BenchError::Write {
        dir: out.parent().unwrap_or(Path::new(".")).to_path_buf(),
        source,
    })?;
    Ok(ReplayReport {
        path: out.to_path_buf(),
        bytes,
        episodes: n,
        planners: planners.len(),
    })
}

/// The HTML around the data: style, three.js as inert text the script turns into
/// modules, the data, the script.
fn page(data: &str) -> String {
    let mut s = String::with_capacity(
        THREE_CORE.len() + THREE_MODULE.len() + data.len() + APP_JS.len() + 8192,
    );
    s.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
    s.push_str("<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n");
    s.push_str("<title>Crane lift replay</title>\n<style>\n");
    s.push_str(APP_CSS);
    s.push_str("</style>\n</head>\n<body>\n");
    s.push_str(BODY);
    // The library's code as text (type text/plain is never run): the script makes a
    // module of each from a blob URL.
    s.push_str("<script type=\"text/plain\" id=\"three-license\">\n");
    s.push_str(THREE_LICENSE);
    s.push_str("</script>\n<script type=\"text/plain\" id=\"three-core\">");
    s.push_str(THREE_CORE);
    s.push_str("</script>\n<script type=\"text/plain\" id=\"three-module\">");
    s.push_str(THREE_MODULE);
    s.push_str("</script>\n<script type=\"application/json\" id=\"replay-data\">");
    s.push_str(data);
    s.push_str("</script>\n<script type=\"module\">\n");
    s.push_str(APP_JS);
    s.push_str("</script>\n</body>\n</html>\n");
    s
}

/// The page's layout: controls above the 3D view, the swing plot below.
const BODY: &str = r#"<header id="bar">
  <label>Target <select id="target"></select></label>
  <label>Planner <select id="planner"></select></label>
  <label id="seed-label">Seed <select id="seed"></select></label>
  <button id="play" type="button">Play</button>
  <label>Speed <select id="speed">
    <option value="0.25">0.25x</option><option value="0.5">0.5x</option>
    <option value="1" selected>1x</option><option value="2">2x</option>
    <option value="4">4x</option><option value="8">8x</option>
  </select></label>
  <input id="scrub" type="range" min="0" max="1" step="0.001" value="0">
  <span id="clock">0.0 s</span>
</header>
<div id="status"></div>
<div id="view"></div>
<canvas id="swing" height="170"></canvas>
<footer id="legend"></footer>
"#;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_library_cannot_end_its_script_element() {
        for src in [THREE_CORE, THREE_MODULE, THREE_LICENSE, APP_JS] {
            assert!(!src.to_ascii_lowercase().contains("</script"));
        }
        assert!(THREE_MODULE.contains("\"./three.core.min.js\""));
        assert_eq!(
            script_safe("{\"a\":\"</script>\"}"),
            "{\"a\":\"\\u003c/script>\"}"
        );
    }
}
