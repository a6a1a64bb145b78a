//! Scene families: scenarios drawn from a seed, for measuring how planners hold up on
//! sites they were not tuned or trained on.
//!
//! A family file (TOML, unknown fields refused) names a base scenario and how to draw
//! obstacles into it: how many, of which kinds (boxes, cylinders, fences across the
//! way, meshes from `scenarios/assets`), their size ranges, and where: between the
//! payload's start and the target region, at a fraction `along` of the way from one to
//! the other and `across_m` to the side. Scene `k` is drawn from its own seed (the
//! family's seed and `k`), so scene `k` is the same whatever the number of scenes asked
//! for. A drawn scene is kept only when it validates as a scenario (the start and every
//! target reachable, the payload clear of every obstacle at the start and at the
//! targets) and its obstacles stay `clearance_m` away from the payload at the start and
//! anywhere in the target region, from the truck and the environment, from each other
//! and from the crane's slew axis; otherwise it is drawn again from the next draw of its
//! generator, up to [`MAX_DRAWS`] times.
//!
//! ```toml
//! name = "unloading_clutter"
//! description = "Unloading among scattered boxes, posts and fences"
//! base = "unloading_free"
//! targets = 4
//! seed = 7100
//! [obstacles]
//! count = [2, 4]
//! kinds = ["box", "cylinder", "fence"]
//! along = [0.3, 0.7]
//! across_m = [-2.5, 2.5]
//! [obstacles.box]
//! size_min = [0.4, 0.4, 0.5]
//! size_max = [1.5, 1.5, 2.5]
//! ```

use std::path::{Path, PathBuf};

use glamx::DVec3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;

use crate::episode::Task;
use crate::error::ScenarioError;
use crate::geometry::SceneKind;
use crate::scenario::{MAX_COUNT, MAX_LENGTH_M, Scenario};

/// Draws per scene before a family is refused as too crowded.
pub const MAX_DRAWS: u32 = 200;

/// The most obstacles a family draws into one scene, the value the check has always
/// used: 50, ten times the shipped families' most (5) between the truck and the target
/// region, a few metres across. Every drawn obstacle is checked against every other
/// scene item at each draw.
pub const MAX_DRAWN_OBSTACLES: u32 = 50;

/// A family file that cannot be read or drawn from.
#[derive(Debug, thiserror::Error)]
pub enum FamilyError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The family file.
        file: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// Malformed TOML, an unknown or missing field, a wrong type.
    #[error("{file}: {message}")]
    Parse {
        /// The family file.
        file: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// A field's value is not acceptable.
    #[error("{file}: field `{field}`: {problem}")]
    Invalid {
        /// The family file.
        file: PathBuf,
        /// The field.
        field: String,
        /// What is wrong.
        problem: String,
    },
    /// The base scenario does not load.
    #[error("{file}: base scenario: {source}")]
    Base {
        /// The family file.
        file: PathBuf,
        /// Why.
        source: Box<ScenarioError>,
    },
    /// No valid scene was drawn within [`MAX_DRAWS`] draws.
    #[error(
        "{file}: scene {scene}: no valid scene in {MAX_DRAWS} draws (last: {last}); loosen the ranges or the clearance"
    )]
    Crowded {
        /// The family file.
        file: PathBuf,
        /// The scene.
        scene: u32,
        /// Why the last draw was refused.
        last: Box<DrawError>,
    },
}

/// Why one draw of a scene was refused (and drawn again, see [`Family::scene`]).
#[derive(Debug, thiserror::Error)]
pub enum DrawError {
    /// A kind was drawn whose `[obstacles.<kind>]` table is missing (the family's check
    /// refuses such a file, so this is a bug, not a draw to retry).
    #[error("no [obstacles.{kind}]")]
    NoKindTable {
        /// The kind's name in the file (`box`, `cylinder`, `fence`, `mesh`).
        kind: &'static str,
    },
    /// The base scenario's `obstacles` is not an array, so no obstacle can be added.
    #[error("the base scenario's `obstacles` is not an array of tables")]
    ObstaclesNotAnArray,
    /// The drawn scene's table could not be written as TOML.
    #[error("{0}")]
    Serialize(#[from] toml::ser::Error),
    /// The drawn scene is not a valid scenario (an obstacle over the start, a target
    /// inside an obstacle, ...).
    #[error(transparent)]
    Scenario(Box<ScenarioError>),
    /// A drawn obstacle comes closer than the clearance to the payload at the start or
    /// anywhere over the target region.
    #[error("`{item}` is within {clearance_m} m of {what}")]
    NearPayload {
        /// The drawn obstacle (`drawn_<i>`).
        item: String,
        /// The family's `obstacles.clearance_m`.
        clearance_m: f64,
        /// What it is too close to.
        what: PayloadPlace,
    },
    /// A drawn obstacle stands within the clearance of the slew axis, where the
    /// turntable and column are.
    #[error("`{item}` stands on the crane")]
    OnCrane {
        /// The drawn obstacle.
        item: String,
    },
    /// A drawn obstacle comes closer than the clearance to another obstacle, the truck or
    /// an environment item.
    #[error("`{item}` is within {clearance_m} m of `{other}`")]
    NearItem {
        /// The drawn obstacle.
        item: String,
        /// The family's `obstacles.clearance_m`.
        clearance_m: f64,
        /// The scene item it is too close to.
        other: String,
    },
}

/// Where the payload is that a drawn obstacle must keep clear of.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PayloadPlace {
    /// The payload at rest at its start.
    Start,
    /// The payload at any corner of the target region.
    TargetRegion,
}

impl std::fmt::Display for PayloadPlace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            PayloadPlace::Start => "the payload at the start",
            PayloadPlace::TargetRegion => "the target region",
        })
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct FamilyFile {
    name: String,
    description: String,
    base: String,
    #[serde(default = "fifty")]
    scenes: u32,
    targets: u32,
    seed: u64,
    obstacles: DrawFile,
}

fn fifty() -> u32 {
    50
}

fn default_clearance() -> f64 {
    0.5
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct DrawFile {
    count: [u32; 2],
    kinds: Vec<Kind>,
    along: [f64; 2],
    across_m: [f64; 2],
    #[serde(default = "default_clearance")]
    clearance_m: f64,
    #[serde(default, rename = "box")]
    box_: Option<BoxDraw>,
    #[serde(default)]
    cylinder: Option<CylinderDraw>,
    #[serde(default)]
    fence: Option<FenceDraw>,
    #[serde(default)]
    mesh: Option<MeshDraw>,
}

/// The kinds of obstacle a family draws.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// A box standing on the ground, turned about z.
    Box,
    /// A vertical cylinder (a post, a column).
    Cylinder,
    /// A thin wall across the way from the start to the target.
    Fence,
    /// A mesh from the assets, scaled and turned.
    Mesh,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct BoxDraw {
    size_min: [f64; 3],
    size_max: [f64; 3],
    #[serde(default = "full_turn")]
    yaw_deg: [f64; 2],
}

fn full_turn() -> [f64; 2] {
    [0.0, 180.0]
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct CylinderDraw {
    radius_m: [f64; 2],
    height_m: [f64; 2],
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct FenceDraw {
    length_m: [f64; 2],
    height_m: [f64; 2],
    #[serde(default = "fence_thickness")]
    thickness_m: f64,
}

fn fence_thickness() -> f64 {
    0.12
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct MeshDraw {
    files: Vec<PathBuf>,
    scale: [f64; 2],
    #[serde(default = "full_turn")]
    yaw_deg: [f64; 2],
}

/// A validated family: where it came from, its base scenario's text and its draw.
#[derive(Debug, Clone)]
pub struct Family {
    /// Its name.
    pub name: String,
    /// One line on what it draws.
    pub description: String,
    /// The family file.
    pub source: PathBuf,
    /// Scenes an evaluation draws unless told otherwise.
    pub scenes: u32,
    /// Targets per scene.
    pub targets: u32,
    /// The base seed of the scenes.
    pub seed: u64,
    base: Scenario,
    base_text: toml::Table,
    draw: DrawFile,
}

impl Family {
    /// Reads and checks a family file (the base scenario is resolved as a shipped name,
    /// or as a path relative to the family file; mesh files relative to it too).
    pub fn load(path: &Path) -> Result<Family, FamilyError> {
        let text = std::fs::read_to_string(path).map_err(|source| FamilyError::Io {
            file: path.to_path_buf(),
            source,
        })?;
        let f: FamilyFile = toml::from_str(&text).map_err(|e| FamilyError::Parse {
            file: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let base_path = if f.base.ends_with(".toml") || f.base.contains('/') {
            dir.join(&f.base)
        } else {
            Scenario::shipped_dir().join(format!("{}.toml", f.base))
        };
        let base_err = |source| FamilyError::Base {
            file: path.to_path_buf(),
            source: Box::new(source),
        };
        let base = Scenario::load(&base_path).map_err(base_err)?;
        let base_text: toml::Table = std::fs::read_to_string(&base_path)
            .map_err(|source| FamilyError::Io {
                file: base_path.clone(),
                source,
            })?
            .parse()
            .map_err(|e: toml::de::Error| FamilyError::Parse {
                file: base_path.clone(),
                message: e.to_string(),
            })?;
        let mut draw = f.obstacles;
        if let Some(m) = &mut draw.mesh {
            for file in &mut m.files {
                if file.is_relative() {
                    *file = dir.join(&*file);
                }
            }
        }
        let family = Family {
            name: f.name,
            description: f.description,
            source: path.to_path_buf(),
            scenes: f.scenes,
            targets: f.targets,
            seed: f.seed,
            base,
            base_text: absolute_assets(base_text, &base_path),
            draw,
        };
        family.check()?;
        Ok(family)
    }

    fn check(&self) -> Result<(), FamilyError> {
        let bad = |field: &str, problem: String| FamilyError::Invalid {
            file: self.source.clone(),
            field: field.into(),
            problem,
        };
        let range = |field: &str, r: [f64; 2], lo: f64, hi: f64| {
            if r[0].is_finite() && r[1].is_finite() && r[0] <= r[1] && r[0] >= lo && r[1] <= hi {
                Ok(())
            } else {
                let top = if hi.is_finite() {
                    format!(" <= {hi}")
                } else {
                    String::new()
                };
                Err(bad(
                    field,
                    format!("{r:?} must be [low, high] with {lo} <= low <= high{top}"),
                ))
            }
        };
        let count = |field: &str, n: u32| {
            if n == 0 {
                Err(bad(field, "must be at least 1".into()))
            } else if n > MAX_COUNT {
                Err(bad(
                    field,
                    format!("must be at most {MAX_COUNT}, found {n}"),
                ))
            } else {
                Ok(())
            }
        };
        let d = &self.draw;
        count("targets", self.targets)?;
        count("scenes", self.scenes)?;
        if d.count[0] > d.count[1] || d.count[1] > MAX_DRAWN_OBSTACLES {
            return Err(bad(
                "obstacles.count",
                format!(
                    "{:?} must be [low, high] with low <= high <= {MAX_DRAWN_OBSTACLES}",
                    d.count
                ),
            ));
        }
        if d.kinds.is_empty() {
            return Err(bad("obstacles.kinds", "name at least one kind".into()));
        }
        range("obstacles.along", d.along, 0.0, f64::INFINITY)?;
        if d.along[1] > 1.0 {
            return Err(bad(
                "obstacles.along",
                "fractions of the way are at most 1".into(),
            ));
        }
        range(
            "obstacles.across_m",
            d.across_m,
            -MAX_LENGTH_M,
            MAX_LENGTH_M,
        )?;
        if !(d.clearance_m >= 0.0 && d.clearance_m.is_finite()) {
            return Err(bad(
                "obstacles.clearance_m",
                "must be a non-negative number".into(),
            ));
        }
        if d.clearance_m > MAX_LENGTH_M {
            return Err(bad(
                "obstacles.clearance_m",
                format!("must be at most {MAX_LENGTH_M} m"),
            ));
        }
        for k in &d.kinds {
            let (name, present) = match k {
                Kind::Box => ("box", d.box_.is_some()),
                Kind::Cylinder => ("cylinder", d.cylinder.is_some()),
                Kind::Fence => ("fence", d.fence.is_some()),
                Kind::Mesh => ("mesh", d.mesh.is_some()),
            };
            if !present {
                return Err(bad(
                    "obstacles.kinds",
                    format!("`{name}` is drawn but [obstacles.{name}] is missing"),
                ));
            }
        }
        if let Some(b) = &d.box_ {
            for i in 0..3 {
                range(
                    "obstacles.box.size_min/size_max",
                    [b.size_min[i], b.size_max[i]],
                    0.01,
                    MAX_LENGTH_M,
                )?;
            }
            range("obstacles.box.yaw_deg", b.yaw_deg, -360.0, f64::INFINITY)?;
        }
        if let Some(c) = &d.cylinder {
            range(
                "obstacles.cylinder.radius_m",
                c.radius_m,
                0.01,
                MAX_LENGTH_M,
            )?;
            range(
                "obstacles.cylinder.height_m",
                c.height_m,
                0.01,
                MAX_LENGTH_M,
            )?;
        }
        if let Some(f) = &d.fence {
            range("obstacles.fence.length_m", f.length_m, 0.01, MAX_LENGTH_M)?;
            range("obstacles.fence.height_m", f.height_m, 0.01, MAX_LENGTH_M)?;
            if !(f.thickness_m > 0.0) {
                return Err(bad(
                    "obstacles.fence.thickness_m",
                    "must be positive".into(),
                ));
            }
            if !(f.thickness_m <= MAX_LENGTH_M) {
                return Err(bad(
                    "obstacles.fence.thickness_m",
                    format!("must be at most {MAX_LENGTH_M} m"),
                ));
            }
        }
        if let Some(m) = &d.mesh {
            if m.files.is_empty() {
                return Err(bad("obstacles.mesh.files", "name at least one file".into()));
            }
            for f in &m.files {
                if !f.is_file() {
                    return Err(bad(
                        "obstacles.mesh.files",
                        format!("{} does not exist", f.display()),
                    ));
                }
            }
            range("obstacles.mesh.scale", m.scale, 1e-3, f64::INFINITY)?;
            range("obstacles.mesh.yaw_deg", m.yaw_deg, -360.0, f64::INFINITY)?;
        }
        Ok(())
    }

    /// The base scenario.
    pub fn base(&self) -> &Scenario {
        &self.base
    }

    /// Scene `k`: the base scenario with its drawn obstacles, named `<family>#<k>`,
    /// with the family's targets per scene as its episodes and the family's seed as its
    /// targets' seed (every scene runs the same targets).
    pub fn scene(&self, k: u32) -> Result<Scenario, FamilyError> {
        let mut rng = ChaCha8Rng::seed_from_u64(Task::episode_seed(self.seed ^ SCENE_SALT, k));
        let mut last = match self.try_draw(k, &mut rng) {
            Ok(s) => return Ok(s),
            Err(why) => why,
        };
        for _ in 1..MAX_DRAWS {
            match self.try_draw(k, &mut rng) {
                Ok(s) => return Ok(s),
                Err(why) => last = why,
            }
        }
        Err(FamilyError::Crowded {
            file: self.source.clone(),
            scene: k,
            last: Box::new(last),
        })
    }

    /// Scenes `0..n` (see [`Self::scene`]).
    pub fn draw_scenes(&self, n: u32) -> Result<Vec<Scenario>, FamilyError> {
        (0..n).map(|k| self.scene(k)).collect()
    }

    fn try_draw(&self, k: u32, rng: &mut ChaCha8Rng) -> Result<Scenario, DrawError> {
        let d = &self.draw;
        let start = self.base.payload.start;
        let goal = self.base.target.center;
        let way = DVec3::new(goal.x - start.x, goal.y - start.y, 0.0);
        let dir = way.normalize_or_zero();
        let side = DVec3::new(-dir.y, dir.x, 0.0);
        let heading_deg = dir.y.atan2(dir.x).to_degrees();
        let n = rng.random_range(d.count[0]..=d.count[1]);
        let mut drawn: Vec<(String, toml::Table)> = Vec::new();
        let pick = |rng: &mut ChaCha8Rng, r: [f64; 2]| {
            if r[0] == r[1] {
                r[0]
            } else {
                rng.random_range(r[0]..=r[1])
            }
        };
        for i in 0..n {
            let kind = d.kinds[rng.random_range(0..d.kinds.len())];
            let a = pick(rng, d.along);
            let c = pick(rng, d.across_m);
            let at = start + way * a + side * c;
            let name = format!("drawn_{i}");
            let mut t = toml::Table::new();
            t.insert("name".into(), name.clone().into());
            let arr = |v: [f64; 3]| {
                toml::Value::Array(v.iter().map(|x| toml::Value::Float(*x)).collect())
            };
            match kind {
                Kind::Box => {
                    let b = d
                        .box_
                        .as_ref()
                        .ok_or(DrawError::NoKindTable { kind: "box" })?;
                    let size: [f64; 3] =
                        std::array::from_fn(|j| pick(rng, [b.size_min[j], b.size_max[j]]));
                    let yaw = pick(rng, b.yaw_deg);
                    t.insert("shape".into(), "box".into());
                    t.insert("center".into(), arr([at.x, at.y, size[2] / 2.0]));
                    t.insert("size".into(), arr(size));
                    t.insert("yaw_deg".into(), toml::Value::Float(yaw));
                }
                Kind::Cylinder => {
                    let cy = d
                        .cylinder
                        .as_ref()
                        .ok_or(DrawError::NoKindTable { kind: "cylinder" })?;
                    let r = pick(rng, cy.radius_m);
                    let h = pick(rng, cy.height_m);
                    t.insert("shape".into(), "cylinder".into());
                    t.insert("center".into(), arr([at.x, at.y, h / 2.0]));
                    t.insert("radius".into(), toml::Value::Float(r));
                    t.insert("height".into(), toml::Value::Float(h));
                }
                Kind::Fence => {
                    let f = d
                        .fence
                        .as_ref()
                        .ok_or(DrawError::NoKindTable { kind: "fence" })?;
                    let len = pick(rng, f.length_m);
                    let h = pick(rng, f.height_m);
                    // Its length across the way: the box's x along `side`.
                    t.insert("shape".into(), "box".into());
                    t.insert("center".into(), arr([at.x, at.y, h / 2.0]));
                    t.insert("size".into(), arr([len, f.thickness_m, h]));
                    t.insert("yaw_deg".into(), toml::Value::Float(heading_deg + 90.0));
                }
                Kind::Mesh => {
                    let m = d
                        .mesh
                        .as_ref()
                        .ok_or(DrawError::NoKindTable { kind: "mesh" })?;
                    let file = &m.files[rng.random_range(0..m.files.len())];
                    let scale = pick(rng, m.scale);
                    let yaw = pick(rng, m.yaw_deg);
                    t.insert("shape".into(), "mesh".into());
                    t.insert("file".into(), file.display().to_string().into());
                    t.insert("position".into(), arr([at.x, at.y, 0.0]));
                    t.insert("yaw_deg".into(), toml::Value::Float(yaw));
                    t.insert("scale".into(), toml::Value::Float(scale));
                }
            }
            drawn.push((name, t));
        }
        let mut file = self.base_text.clone();
        let obstacles = file
            .entry("obstacles")
            .or_insert_with(|| toml::Value::Array(Vec::new()));
        let toml::Value::Array(list) = obstacles else {
            return Err(DrawError::ObstaclesNotAnArray);
        };
        list.extend(drawn.iter().map(|(_, t)| toml::Value::Table(t.clone())));
        file.insert("name".into(), format!("{}#{k}", self.name).into());
        file.insert(
            "episodes".into(),
            toml::Value::Integer(i64::from(self.targets)),
        );
        file.insert("seed".into(), toml::Value::Integer(self.seed as i64));
        file.insert(
            "description".into(),
            format!("{}: scene {k}", self.description).into(),
        );
        let text = toml::to_string(&file)?;
        let s = Scenario::from_toml(&text, &self.source)
            .map_err(|e| DrawError::Scenario(Box::new(e)))?;
        self.check_clear(&s, &drawn)?;
        Ok(s)
    }

    /// The drawn obstacles keep `clearance_m` from the payload at the start and over the
    /// target region, from the truck, the environment and each other, and from the
    /// crane's slew axis.
    fn check_clear(&self, s: &Scenario, drawn: &[(String, toml::Table)]) -> Result<(), DrawError> {
        let clear = self.draw.clearance_m;
        let grow = |mut a: parry3d::bounding_volume::Aabb, m: f64| {
            let m = m as f32;
            a.mins -= glamx::Vec3::splat(m);
            a.maxs += glamx::Vec3::splat(m);
            a
        };
        let overlap_xy = |a: &parry3d::bounding_volume::Aabb,
                          b: &parry3d::bounding_volume::Aabb| {
            a.mins.x <= b.maxs.x
                && b.mins.x <= a.maxs.x
                && a.mins.y <= b.maxs.y
                && b.mins.y <= a.maxs.y
        };
        let shape = s.payload.shape();
        let payload_at = |p: DVec3| shape.compute_aabb(&s.payload.pose_at(p, s.payload.yaw_rad));
        let mut keep_out = vec![(
            PayloadPlace::Start,
            grow(payload_at(s.payload.start), clear),
        )];
        let r = &s.target;
        for (u, v) in [(-1.0, -1.0), (-1.0, 1.0), (1.0, -1.0), (1.0, 1.0)] {
            let p = r.center + DVec3::new(u * r.half_extents[0], v * r.half_extents[1], 0.0);
            keep_out.push((PayloadPlace::TargetRegion, grow(payload_at(p), clear)));
        }
        let names: Vec<&str> = drawn.iter().map(|(n, _)| n.as_str()).collect();
        let items: Vec<_> = s
            .scene
            .items
            .iter()
            .filter(|i| names.contains(&i.name.as_str()))
            .collect();
        let axis = s.crane.slew_origin;
        for it in &items {
            let bb = it.shape.compute_aabb(&it.pose);
            for (what, k) in &keep_out {
                if overlap_xy(&bb, k) {
                    return Err(DrawError::NearPayload {
                        item: it.name.clone(),
                        clearance_m: clear,
                        what: *what,
                    });
                }
            }
            // The slew axis: the turntable and column stand there.
            let nearest = DVec3::new(
                axis.x.clamp(f64::from(bb.mins.x), f64::from(bb.maxs.x)),
                axis.y.clamp(f64::from(bb.mins.y), f64::from(bb.maxs.y)),
                0.0,
            );
            if (nearest - DVec3::new(axis.x, axis.y, 0.0)).length() < 1.5 + clear {
                return Err(DrawError::OnCrane {
                    item: it.name.clone(),
                });
            }
            let others = s.scene.items.iter().filter(|o| {
                o.name != it.name
                    && o.kind != SceneKind::Ground
                    && (o.kind != SceneKind::Environment || o.lidar_visible)
            });
            for o in others {
                let ob = grow(o.shape.compute_aabb(&o.pose), clear);
                if overlap_xy(&bb, &ob) && bb.mins.z <= ob.maxs.z {
                    return Err(DrawError::NearItem {
                        item: it.name.clone(),
                        clearance_m: clear,
                        other: o.name.clone(),
                    });
                }
            }
        }
        Ok(())
    }
}

/// Separates the scenes' seeds from the targets' (both derive from the family's seed).
const SCENE_SALT: u64 = 0x5CE4_E5F4_A111_0000;

/// The base scenario's relative asset paths (the crane's URDF, environment meshes) made
/// absolute, since the drawn scenes are validated with the family file as their source.
fn absolute_assets(mut t: toml::Table, base_path: &Path) -> toml::Table {
    let dir = base_path.parent().unwrap_or(Path::new("."));
    let fix = |v: &mut toml::Value| {
        if let toml::Value::String(s) = v
            && Path::new(s.as_str()).is_relative()
        {
            *s = dir.join(s.as_str()).display().to_string();
        }
    };
    if let Some(toml::Value::Table(c)) = t.get_mut("crane")
        && let Some(u) = c.get_mut("urdf")
    {
        fix(u);
    }
    for key in ["environment", "obstacles"] {
        if let Some(toml::Value::Array(list)) = t.get_mut(key) {
            for item in list {
                if let toml::Value::Table(it) = item
                    && let Some(f) = it.get_mut("file")
                {
                    fix(f);
                }
            }
        }
    }
    t
}
