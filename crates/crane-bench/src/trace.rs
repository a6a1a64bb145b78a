//! Episode traces (`bench-planners --traces`): per traced episode a CSV of every
//! control step, the planned path where the planner made one, an index of the traced
//! episodes and, per scenario, the scene's geometry, all under `<out>/traces/`. The
//! replay page ([`crate::replay`]) is built from these files alone.
//!
//! # Layout
//! - `traces/index.csv`: one row per traced episode ([`INDEX_COLUMNS`]): its ids, how
//!   it ended, where a collision touched, and its files' paths relative to `traces/`.
//! - `traces/<scenario>/<planner>/e<episode>.csv`: one row per control step
//!   ([`TRACE_COLUMNS`]), from the reset to the end (the placement window included),
//!   the true state at the control rate.
//! - `traces/<scenario>/<planner>/e<episode>_plan.csv`: the planner's boom-tip
//!   waypoints ([`PLAN_COLUMNS`]), for planners that plan a path.
//! - `traces/<scenario>/scene.json`: the scene ([`scene_json`]): the crane's links from
//!   its URDF with the kinematic parameters, every static item as a triangle mesh, the
//!   payload, hook and rope sizes and the target region.
//!
//! CSV is chosen over Arrow or Parquet: a trace is a few hundred rows, readable by every
//! tool without a library, and adds no dependency to the build.

use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::Arc;

use crane_core::crane::LinkGeometry;
use crane_core::{DQuat, DVec3, LinkFrame, Scenario, SceneKind};
use crane_sim::TraceRow;

use crate::mesh::{Mesh, shape_mesh};
use crate::metrics::{EpisodeRecord, RecordOutcome};
use crate::output::{PendingFiles, csv, csv_bytes, num};

/// Which episodes' traces a run writes (`--traces`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Traces {
    /// None (the default).
    #[default]
    Off,
    /// Every episode.
    All,
    /// The episodes that are not successes under the run's criterion.
    Failures,
    /// Episodes 0 to N-1 of every planner and scenario: the same targets for every
    /// planner.
    First(u32),
}

impl FromStr for Traces {
    type Err = String;
    fn from_str(s: &str) -> Result<Traces, String> {
        match s {
            "all" => Ok(Traces::All),
            "failures" => Ok(Traces::Failures),
            "off" | "none" => Ok(Traces::Off),
            n => match n.parse::<u32>() {
                Ok(0) => Err("--traces N: N must be at least 1".into()),
                Ok(n) => Ok(Traces::First(n)),
                Err(_) => Err(format!(
                    "`{s}` is not a trace selection: `all`, `failures` or a number of episodes"
                )),
            },
        }
    }
}

impl std::fmt::Display for Traces {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Traces::Off => f.write_str("off"),
            Traces::All => f.write_str("all"),
            Traces::Failures => f.write_str("failures"),
            Traces::First(n) => write!(f, "{n}"),
        }
    }
}

impl Traces {
    /// Whether a run records full traces at all.
    pub fn is_on(self) -> bool {
        self != Traces::Off
    }

    /// Whether episode `e` may be traced, before it is known how it ends: only these
    /// episodes record their rows.
    pub fn may_keep(self, e: u32) -> bool {
        self.keeps(e, false)
    }

    /// Whether episode `e`, a success or not, is traced.
    pub fn keeps(self, e: u32, success: bool) -> bool {
        match self {
            Traces::Off => false,
            Traces::All => true,
            Traces::Failures => !success,
            Traces::First(n) => e < n,
        }
    }
}

/// An episode's full trace as the harness keeps it until it is written.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeTrace {
    /// One row per control step.
    pub rows: Vec<TraceRow>,
    /// The planned boom-tip waypoints (m), for planners that plan.
    pub plan: Option<Vec<DVec3>>,
    /// Where a collision touched (world, m), on the part that touched.
    pub contact: Option<DVec3>,
    /// What the collision touched and the part that touched it, in the lift or in the
    /// placement window.
    pub collision: Option<(String, String)>,
}

impl EpisodeTrace {
    /// Takes the full trace out of an episode's summary; `plan` is the planner's plan.
    pub fn take(s: &mut crane_sim::EpisodeSummary, plan: Option<&crane_core::Plan>) -> Self {
        let ended = s.placement.as_ref().and_then(|p| p.ended_by.as_ref());
        let collision = match (&s.outcome, ended) {
            (crane_core::Outcome::Collision { with, by }, _)
            | (_, Some(crane_core::Outcome::Collision { with, by })) => {
                Some((with.clone(), by.clone()))
            }
            _ => None,
        };
        EpisodeTrace {
            rows: std::mem::take(&mut s.rows),
            plan: plan.map(|p| p.waypoints.clone()),
            contact: s.contact_point,
            collision,
        }
    }
}

/// The part of an episode a trace row is in: the `phase` column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// From the reset to the first reach (or the end).
    Lift,
    /// The placement window after the first reach (the hover ending).
    Placement,
    /// The set-down window after the first reach (the set-down ending).
    SetDown,
}

impl Phase {
    /// The name in the `phase` column.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Lift => "lift",
            Phase::Placement => "placement",
            Phase::SetDown => "set_down",
        }
    }

    /// The window after the first reach that `rec` ran: the set-down's where its
    /// resting error was measured, the placement's otherwise.
    pub fn window_of(rec: &EpisodeRecord) -> Phase {
        if rec.set_down_error_m.is_nan() {
            Phase::Placement
        } else {
            Phase::SetDown
        }
    }
}

impl FromStr for Phase {
    type Err = String;
    fn from_str(s: &str) -> Result<Phase, String> {
        [Phase::Lift, Phase::Placement, Phase::SetDown]
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| format!("`{s}` is not a phase (lift, placement, set_down)"))
    }
}

/// The `event` of the row at the first reach (the state the placement window starts
/// from).
pub const REACHED_EVENT: &str = "reached";

/// Column names of a trace file, in order.
pub const TRACE_COLUMNS: [&str; 28] = [
    "time_s",
    "step",
    "phase",
    "slew_rad",
    "luff_rad",
    "boom_m",
    "tip_x_m",
    "tip_y_m",
    "tip_z_m",
    "hook_x_m",
    "hook_y_m",
    "hook_z_m",
    "payload_x_m",
    "payload_y_m",
    "payload_z_m",
    "payload_qw",
    "payload_qx",
    "payload_qy",
    "payload_qz",
    "swing_deg",
    "swing_x_deg",
    "swing_y_deg",
    "warning",
    "distance_m",
    "sling_tension",
    "event",
    "collision_with",
    "collision_by",
];

/// Column names of a plan file.
pub const PLAN_COLUMNS: [&str; 4] = ["waypoint", "tip_x_m", "tip_y_m", "tip_z_m"];

/// One row of `traces/index.csv`: a traced episode, its columns the fields in order.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct IndexRow {
    /// Scenario name.
    pub scenario: String,
    /// Planner name.
    pub planner: String,
    /// Episode number.
    pub episode: u32,
    /// The target's seed.
    pub seed: u64,
    /// Target of the payload centre (m).
    #[serde(with = "crate::table::target")]
    pub target: DVec3,
    /// How the episode ended.
    pub outcome: RecordOutcome,
    /// A success under the run's criterion.
    #[serde(with = "crane_core::cells::flag")]
    pub success: bool,
    /// The payload reached the target.
    #[serde(with = "crane_core::cells::flag")]
    pub reached: bool,
    /// The payload was placed.
    #[serde(with = "crane_core::cells::flag")]
    pub placed: bool,
    /// The payload was set down.
    #[serde(with = "crane_core::cells::flag")]
    pub set_down: bool,
    /// What was hit, or the error.
    pub detail: String,
    /// Where a collision touched (m; NaN, empty cells, when none did).
    #[serde(with = "crate::table::contact")]
    pub contact: DVec3,
    /// Rows of the trace file.
    pub rows: u64,
    /// The trace file, relative to `traces/`.
    pub trace_file: String,
    /// The plan file, relative to `traces/` (empty for planners that do not plan).
    pub plan_file: String,
}

/// A name as a path component: ASCII letters, digits, `-`, `_` and `.` kept, anything
/// else `_` (cell and scene names hold `[`, `=`, `#`, ...).
pub fn slug(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.is_empty() || s.chars().all(|c| c == '.') {
        "_".into()
    } else {
        s
    }
}

/// The trace file of an episode (`suffix` ""), or its plan (`"_plan"`), relative to
/// `traces/`.
pub fn trace_path(scenario: &str, planner: &str, episode: u32, suffix: &str) -> PathBuf {
    Path::new(&slug(scenario))
        .join(slug(planner))
        .join(format!("e{episode:03}{suffix}.csv"))
}

/// A relative path with `/` separators, as the index writes it.
fn rel(p: &Path) -> String {
    p.components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect::<Vec<_>>()
        .join("/")
}

/// What ended the episode at its last row, and what a reach marks: the `event` column.
fn events(rec: &EpisodeRecord, rows: &[TraceRow]) -> Vec<&'static str> {
    let mut ev = vec![""; rows.len()];
    if let Some(i) = rows.iter().position(|r| r.settling) {
        // The row before the window's first is the state at the first reach.
        ev[i.saturating_sub(1)] = REACHED_EVENT;
    }
    if let Some(last) = ev.last_mut() {
        if rec.reached && rows.iter().any(|r| r.settling) {
            *last = match (Phase::window_of(rec), rec.placed, rec.set_down) {
                (Phase::SetDown, _, true) => "set_down",
                (Phase::SetDown, _, false) => "not_set_down",
                (_, true, _) => "placed",
                (_, false, _) => "not_placed",
            };
        } else {
            *last = rec.outcome.label();
        }
    }
    ev
}

/// A point's three coordinates with `d` decimals.
fn xyz(p: DVec3, d: usize) -> [String; 3] {
    [num(p.x, d), num(p.y, d), num(p.z, d)]
}

/// The bytes of an episode's trace file.
pub fn trace_csv(rec: &EpisodeRecord, t: &EpisodeTrace) -> std::io::Result<Vec<u8>> {
    let ev = events(rec, &t.rows);
    let (with, by) = t.collision.clone().unwrap_or_default();
    let n = t.rows.len();
    let links = t.rows.first().map_or(0, |r| r.rope.len());
    let header: Vec<String> = TRACE_COLUMNS
        .iter()
        .map(|c| (*c).to_string())
        .chain((1..=links).flat_map(rope_columns))
        .collect();
    let header: Vec<&str> = header.iter().map(String::as_str).collect();
    csv_bytes(
        &header,
        t.rows.iter().zip(ev).enumerate().map(|(i, (r, e))| {
            let q = r.payload_rot;
            let last = i + 1 == n;
            let mut row = vec![
                num(r.time_s, 3),
                r.step.to_string(),
                if r.settling {
                    Phase::window_of(rec)
                } else {
                    Phase::Lift
                }
                .name()
                .to_string(),
                num(r.joints.slew_rad, 6),
                num(r.joints.luff_rad, 6),
                num(r.joints.boom_m, 5),
            ];
            row.extend(
                [r.tip, r.hook, r.payload]
                    .into_iter()
                    .flat_map(|p| xyz(p, 5)),
            );
            row.extend([q.w, q.x, q.y, q.z].map(|c| num(c, 6)));
            row.extend([
                num(r.swing_deg, 4),
                num(r.swing_xy_deg[0], 4),
                num(r.swing_xy_deg[1], 4),
                u8::from(r.warning).to_string(),
                num(r.distance_m, 5),
                num(r.sling_tension, 4),
                e.to_string(),
                if last { with.clone() } else { String::new() },
                if last { by.clone() } else { String::new() },
            ]);
            row.extend(r.rope.iter().flat_map(|p| xyz(*p, 5)));
            row
        }),
    )
}

/// The columns of rope link `k` (from 1 at the tip) in a trace file: its top end.
pub fn rope_columns(k: usize) -> [String; 3] {
    ["x", "y", "z"].map(|a| format!("rope{k}_{a}_m"))
}

/// The bytes of a plan file.
pub fn plan_csv(waypoints: &[DVec3]) -> std::io::Result<Vec<u8>> {
    csv_bytes(
        &PLAN_COLUMNS,
        waypoints
            .iter()
            .enumerate()
            .map(|(i, w)| std::iter::once(i.to_string()).chain(xyz(*w, 5)).collect()),
    )
}

/// Two scenarios whose names give the same trace folder ([`slug`]), as a message.
pub fn folder_clash(scenarios: &[Arc<Scenario>]) -> Option<String> {
    let mut folders: std::collections::BTreeMap<String, &str> = Default::default();
    for s in scenarios {
        if let Some(other) = folders.insert(slug(&s.name), &s.name)
            && other != s.name
        {
            return Some(format!(
                "scenarios `{other}` and `{}` would share the trace folder `{}`",
                s.name,
                slug(&s.name)
            ));
        }
    }
    None
}

/// Queues the traces of `traced` (records with the trace taken out of each), their
/// index and each of `scenarios`' scene under `out/traces/`.
pub fn add_traces(
    files: &mut PendingFiles,
    out: &Path,
    traced: &[(EpisodeRecord, EpisodeTrace)],
    scenarios: &[Arc<Scenario>],
) -> Result<(), crate::BenchError> {
    let dir = out.join("traces");
    if let Some(problem) = folder_clash(scenarios) {
        return Err(crate::BenchError::Request {
            what: "--traces".into(),
            problem,
        });
    }
    let mut index = Vec::new();
    for (rec, t) in traced {
        let tp = trace_path(&rec.scenario, &rec.planner, rec.episode, "");
        let pp = trace_path(&rec.scenario, &rec.planner, rec.episode, "_plan");
        files.add(dir.join(&tp), csv("a trace file", trace_csv(rec, t))?);
        let plan_file = match &t.plan {
            Some(w) => {
                files.add(dir.join(&pp), csv("a plan file", plan_csv(w))?);
                rel(&pp)
            }
            None => String::new(),
        };
        index.push(IndexRow {
            scenario: rec.scenario.clone(),
            planner: rec.planner.clone(),
            episode: rec.episode,
            seed: rec.seed,
            target: rec.target,
            outcome: rec.outcome,
            success: rec.success(),
            reached: rec.reached,
            placed: rec.placed,
            set_down: rec.set_down,
            detail: rec.detail.clone(),
            contact: t.contact.unwrap_or(DVec3::NAN),
            rows: t.rows.len() as u64,
            trace_file: rel(&tp),
            plan_file,
        });
    }
    files.add(
        dir.join("index.csv"),
        csv(
            "traces/index.csv",
            crate::table::table_bytes(&index).map_err(std::io::Error::other),
        )?,
    );
    for s in scenarios {
        let p = dir.join(slug(&s.name)).join("scene.json");
        files.add(p, serde_json::to_vec(&scene_json(s))?);
    }
    Ok(())
}

/// Where an episode stands in a run: scenario, planner, episode.
pub type RunOrder = (usize, usize, u32);

/// Shards' traces that do not merge.
#[derive(Debug, thiserror::Error)]
pub enum MergeTracesError {
    /// A file could not be read.
    #[error("{}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A shard's index does not read as one.
    #[error("{}: {source}", path.display())]
    Index {
        /// The index.
        path: PathBuf,
        /// Why.
        source: crate::table::TableError,
    },
    /// An index row names an episode that is not of this run.
    #[error("{}: {scenario} / {planner} is not of this run", path.display())]
    Foreign {
        /// The index.
        path: PathBuf,
        /// The row's scenario.
        scenario: String,
        /// The row's planner.
        planner: String,
    },
    /// An index row names a file outside `traces/`.
    #[error("{}: `{file}` is not a path inside traces/", path.display())]
    Outside {
        /// The index.
        path: PathBuf,
        /// The file it names.
        file: String,
    },
    /// Two shards traced the same episode.
    #[error("an episode is traced by two shards")]
    Twice,
}

/// The traces of a sharded run's shards (each wrote its own episodes' under
/// `<shard>/traces/`) as the whole run writes them under `out/traces/`: every trace,
/// plan and scene file as it is, and one index in the whole run's order, which `order`
/// gives for an index row's scenario, planner and episode (`None`: not of this run).
pub fn merge_traces(
    dirs: &[PathBuf],
    out: &Path,
    order: &dyn Fn(&str, &str, u32) -> Option<RunOrder>,
) -> Result<Vec<(PathBuf, Vec<u8>)>, MergeTracesError> {
    let mut rows: Vec<(RunOrder, IndexRow)> = Vec::new();
    let mut files: std::collections::BTreeMap<PathBuf, Vec<u8>> = Default::default();
    let read =
        |p: PathBuf| std::fs::read(&p).map_err(|source| MergeTracesError::Read { path: p, source });
    let safe = |rel: &str| {
        Path::new(rel)
            .components()
            .all(|c| matches!(c, std::path::Component::Normal(_)))
    };
    for d in dirs {
        let dir = d.join("traces");
        let index = dir.join("index.csv");
        let shard: Vec<IndexRow> =
            crate::table::read_table(&read(index.clone())?).map_err(|source| {
                MergeTracesError::Index {
                    path: index.clone(),
                    source,
                }
            })?;
        for row in shard {
            let key = order(&row.scenario, &row.planner, row.episode).ok_or_else(|| {
                MergeTracesError::Foreign {
                    path: index.clone(),
                    scenario: row.scenario.clone(),
                    planner: row.planner.clone(),
                }
            })?;
            for rel in [&row.trace_file, &row.plan_file] {
                if rel.is_empty() {
                    continue;
                }
                if !safe(rel) {
                    return Err(MergeTracesError::Outside {
                        path: index.clone(),
                        file: rel.clone(),
                    });
                }
                files.insert(PathBuf::from(rel), read(dir.join(rel))?);
            }
            let scene = Path::new(&slug(&row.scenario)).join("scene.json");
            if let std::collections::btree_map::Entry::Vacant(slot) = files.entry(scene) {
                let bytes = read(dir.join(slot.key()))?;
                slot.insert(bytes);
            }
            rows.push((key, row));
        }
    }
    rows.sort_by_key(|(k, _)| *k);
    if rows.windows(2).any(|w| w[0].0 == w[1].0) {
        return Err(MergeTracesError::Twice);
    }
    let rows: Vec<IndexRow> = rows.into_iter().map(|(_, r)| r).collect();
    let index = crate::table::table_bytes(&rows).map_err(|source| MergeTracesError::Index {
        path: out.join("traces").join("index.csv"),
        source,
    })?;
    let dir = out.join("traces");
    let mut all: Vec<(PathBuf, Vec<u8>)> = vec![(dir.join("index.csv"), index)];
    all.extend(files.into_iter().map(|(rel, b)| (dir.join(rel), b)));
    Ok(all)
}

/// Removes the files under `out/traces/` that a run did not write (a previous run's
/// episodes), then the folders left empty.
pub fn prune(out: &Path, written: &[PathBuf]) -> std::io::Result<()> {
    fn walk(dir: &Path, keep: &std::collections::HashSet<PathBuf>) -> std::io::Result<bool> {
        let mut empty = true;
        for entry in std::fs::read_dir(dir)? {
            let p = entry?.path();
            if p.is_dir() {
                if walk(&p, keep)? {
                    std::fs::remove_dir(&p)?;
                } else {
                    empty = false;
                }
            } else if keep.contains(&p) {
                empty = false;
            } else {
                std::fs::remove_file(&p)?;
            }
        }
        Ok(empty)
    }
    let dir = out.join("traces");
    if !dir.is_dir() {
        return Ok(());
    }
    let keep = written.iter().cloned().collect();
    walk(&dir, &keep).map(|_| ())
}

fn kind_name(k: SceneKind) -> &'static str {
    match k {
        SceneKind::Obstacle => "obstacle",
        SceneKind::Environment => "environment",
        SceneKind::Truck => "truck",
        SceneKind::Ground => "ground",
    }
}

fn frame_name(f: LinkFrame) -> &'static str {
    match f {
        LinkFrame::Truck => "truck",
        LinkFrame::Column => "column",
        LinkFrame::Boom => "boom",
        LinkFrame::Extension => "extension",
    }
}

fn v3(v: DVec3) -> [f64; 3] {
    v.to_array()
}

fn quat(q: DQuat) -> [f64; 4] {
    [q.x, q.y, q.z, q.w]
}

/// Little-endian bytes of `values`, base64: how the page carries numbers compactly.
pub fn base64_le<T: Copy>(values: &[T], bytes: impl Fn(T) -> [u8; 4]) -> String {
    let mut raw = Vec::with_capacity(values.len() * 4);
    for v in values {
        raw.extend_from_slice(&bytes(*v));
    }
    base64(&raw)
}

/// Standard base64 with padding.
pub fn base64(raw: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(raw.len().div_ceil(3) * 4);
    for chunk in raw.chunks(3) {
        let b = [
            chunk[0],
            chunk.get(1).copied().unwrap_or(0),
            chunk.get(2).copied().unwrap_or(0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        s.push(char::from(A[(n >> 18) as usize & 63]));
        s.push(char::from(A[(n >> 12) as usize & 63]));
        s.push(if chunk.len() > 1 {
            char::from(A[(n >> 6) as usize & 63])
        } else {
            '='
        });
        s.push(if chunk.len() > 2 {
            char::from(A[n as usize & 63])
        } else {
            '='
        });
    }
    s
}

/// A mesh as JSON: `positions` (f32) and `indices` (u32), little-endian, base64.
fn mesh_json((v, i): &Mesh) -> serde_json::Value {
    let flat: Vec<f32> = v.iter().flatten().copied().collect();
    let idx: Vec<u32> = i.iter().flatten().copied().collect();
    serde_json::json!({
        "positions": base64_le(&flat, f32::to_le_bytes),
        "indices": base64_le(&idx, u32::to_le_bytes),
    })
}

/// The scene of a scenario as the replay page draws it: the crane's collision
/// elements per moving frame (as read from its URDF) with the kinematic parameters
/// that move them, every static item as a mesh in its pose (the half-space ground as
/// `"plane"`), the payload, hook and rope sizes, and the target region.
pub fn scene_json(s: &Scenario) -> serde_json::Value {
    let c = &s.crane;
    let links: Vec<serde_json::Value> = c
        .shapes
        .iter()
        .filter(|l| l.frame != LinkFrame::Truck)
        .map(|l| {
            let geometry = match l.shape {
                LinkGeometry::Cuboid { half_extents } => {
                    serde_json::json!({"type": "box", "half_extents": v3(half_extents)})
                }
                LinkGeometry::Cylinder {
                    radius,
                    half_height,
                } => serde_json::json!({"type": "cylinder", "radius": radius, "half_height": half_height}),
                LinkGeometry::Capsule {
                    radius,
                    half_height,
                } => serde_json::json!({"type": "capsule", "radius": radius, "half_height": half_height}),
                LinkGeometry::Sphere { radius } => {
                    serde_json::json!({"type": "sphere", "radius": radius})
                }
            };
            serde_json::json!({
                "link": l.link,
                "frame": frame_name(l.frame),
                "position": v3(l.pose.pos),
                "quaternion": quat(l.pose.rot),
                "geometry": geometry,
            })
        })
        .collect();
    let items: Vec<serde_json::Value> = s
        .scene
        .items
        .iter()
        .map(|it| {
            let t = it.pose.translation;
            let r = it.pose.rotation;
            let mut j = serde_json::json!({
                "name": it.name,
                "kind": kind_name(it.kind),
                "position": [t.x, t.y, t.z],
                "quaternion": [r.x, r.y, r.z, r.w],
            });
            match shape_mesh(it.shape.as_ref()) {
                Some(m) => j["mesh"] = mesh_json(&m),
                None => j["plane"] = serde_json::Value::Bool(true),
            }
            j
        })
        .collect();
    let tr = &s.target;
    serde_json::json!({
        "scenario": s.name,
        "description": s.description,
        "crane": {
            "name": c.name,
            "slew_origin": v3(c.slew_origin),
            "luff_origin": v3(c.luff_origin),
            "telescope_origin_m": c.telescope_origin_m,
            "tip_offset_m": c.tip_offset_m,
            "links": links,
        },
        "payload": {"length_m": s.payload.length_m, "radius_m": s.payload.radius_m},
        "hook": {"radius_m": s.hook.radius_m},
        "rope": {"radius_m": s.rope.radius_m},
        "target": {
            "center": v3(tr.center),
            "half_extents": [tr.half_extents[0], tr.half_extents[1]],
            "reach_tol_m": s.limits.reach_tol_m,
        },
        "limits": {
            "theta_thr_deg": s.limits.theta_thr_rad().to_degrees(),
            "control_period_s": s.limits.control_period_s,
        },
        "items": items,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn selections_parse_and_keep() {
        assert_eq!("all".parse(), Ok(Traces::All));
        assert_eq!("failures".parse(), Ok(Traces::Failures));
        assert_eq!("5".parse(), Ok(Traces::First(5)));
        assert!("0".parse::<Traces>().is_err());
        assert!("some".parse::<Traces>().unwrap_err().contains("`some`"));
        assert!(Traces::First(2).keeps(1, true) && !Traces::First(2).keeps(2, false));
        assert!(Traces::Failures.keeps(7, false) && !Traces::Failures.keeps(7, true));
        assert!(!Traces::Off.keeps(0, false));
    }

    #[test]
    fn base64_matches_the_standard() {
        assert_eq!(base64(b""), "");
        assert_eq!(base64(b"f"), "Zg==");
        assert_eq!(base64(b"fo"), "Zm8=");
        assert_eq!(base64(b"foo"), "Zm9v");
        assert_eq!(base64(b"foobar"), "Zm9vYmFy");
    }

    #[test]
    fn scenarios_sharing_a_trace_folder_are_found() {
        let base = Scenario::by_name("loading_free").expect("scenario");
        let named = |n: &str| {
            let mut s = base.clone();
            s.name = n.into();
            Arc::new(s)
        };
        assert_eq!(folder_clash(&[named("a#1"), named("a#2")]), None);
        let clash = folder_clash(&[named("a#1"), named("a[1"), named("a#1")]);
        assert_eq!(
            clash.as_deref(),
            Some("scenarios `a#1` and `a[1` would share the trace folder `a_1`")
        );
    }

    #[test]
    fn slugs_are_path_components() {
        assert_eq!(slug("unloading_fence"), "unloading_fence");
        assert_eq!(slug("fam#3"), "fam_3");
        assert_eq!(slug("a[rope.length_m=2]"), "a_rope.length_m_2_");
        assert_eq!(slug(".."), "_");
    }
}
