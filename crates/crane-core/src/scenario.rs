//! Scenario files: TOML parsed into file structs (unknown fields rejected), then
//! validated into a [`Scenario`]. Every error names the file, the field and the problem.

use std::path::{Path, PathBuf};

use glamx::{DVec3, Pose3, Quat};
use parry3d::shape::SharedShape;
use serde::Deserialize;

use crate::crane::{CraneSpec, JointPos};
use crate::disturbance::{ActuatorSpec, Disturbances, NoiseSpec, WindSpec};
use crate::error::ScenarioError;
use crate::geometry::{
    SceneItem, SceneKind, StaticScene, ground_item, load_obj_trimesh, pose_xyz_yaw, truck_items,
    z_axis_fix, z_cylinder,
};
use crate::overrides::FieldSet;

// ---------------------------------------------------------------- file structs

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioFile {
    name: String,
    description: String,
    task: TaskKind,
    episodes: u32,
    seed: u64,
    crane: CraneFile,
    rope: RopeSpec,
    hook: HookSpec,
    payload: PayloadFile,
    target: TargetFile,
    limits: Limits,
    #[serde(default)]
    success: SuccessSpec,
    reward: RewardSpec,
    lidar: LidarSpec,
    #[serde(default)]
    obstacles: Vec<ObstacleFile>,
    #[serde(default)]
    environment: Vec<ObstacleFile>,
    #[serde(default)]
    planners: toml::Table,
    #[serde(default)]
    wind: WindSpec,
    #[serde(default)]
    noise: NoiseSpec,
    #[serde(default)]
    actuators: ActuatorSpec,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CraneFile {
    urdf: PathBuf,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PayloadFile {
    length_m: f64,
    radius_m: f64,
    mass_kg: f64,
    start: [f64; 3],
    #[serde(default)]
    yaw_deg: f64,
    start_surface: String,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TargetFile {
    center: [f64; 3],
    half_extents: [f64; 2],
    support: Option<String>,
    yaw_deg: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(tag = "shape", rename_all = "snake_case", deny_unknown_fields)]
enum ObstacleFile {
    Box {
        name: String,
        center: [f64; 3],
        size: [f64; 3],
        #[serde(default)]
        yaw_deg: f64,
    },
    Cylinder {
        name: String,
        center: [f64; 3],
        radius: f64,
        height: f64,
    },
    Mesh {
        name: String,
        file: PathBuf,
        /// Whether the hook lidar sees it (terrain is not an obstacle to warn of).
        #[serde(default = "yes")]
        lidar_visible: bool,
        position: [f64; 3],
        #[serde(default)]
        yaw_deg: f64,
        #[serde(default = "one")]
        scale: f64,
    },
}

fn one() -> f64 {
    1.0
}

fn yes() -> bool {
    true
}

// ---------------------------------------------------------------- bounds

/// The longest duration a scenario or a family may give (s): an hour, 90 times the
/// shipped 40 s episode (`max_steps * control_period_s`) and 720 times its 5 s settling
/// window, so a longer value is a slip (a unit, an exponent), not a plan. Without it
/// `success.settle_s = 1e308` turns into `u32::MAX` control steps of settling, an
/// episode that never ends.
pub const MAX_DURATION_S: f64 = 3600.0;

/// The most of anything a scenario or a family counts (evaluation episodes, control steps
/// of an episode, scenes, targets per scene): a million, 10,000 times the shipped 100
/// episodes. A million episodes of the shipped 400 steps are 4e8 environment steps, half
/// a day of physics alone on one core at the ~10,000 steps/s crane-sim measures.
pub const MAX_COUNT: u32 = 1_000_000;

/// The most physics substeps per control period. The shipped scenarios take 6 (1/60 s),
/// and crane-sim's solver table goes up to 12; 1000 substeps of the shipped 0.1 s period
/// are 0.1 ms steps, far finer than any setting measured there.
pub const MAX_PHYSICS_SUBSTEPS: u32 = 1000;

/// The most rigid links of the hoist rope, the value the validator has always used. The
/// shipped rope has 3; the simulation's stretch grows with the links against the
/// payload's mass (8 links already need twice the substeps to stay within 1 %,
/// crane-sim's solver table), and each link is one more rigid body and joint in every
/// physics step.
pub const MAX_ROPE_LINKS: u32 = 64;

/// The most lidar rays (azimuths times rings, plus the down ray): 10,000, 270 times the
/// shipped lidar's 37 and a ray per degree of azimuth on 27 rings. Every ray is cast
/// against the scene at every control step, so the cost grows with the count.
pub const MAX_LIDAR_RAYS: u64 = 10_000;

/// The longest length a scenario or a family may give (m): a kilometre, some eighty
/// times the crane's reach of about 12 m. A length typed in millimetres (a 3000 m rope)
/// is refused by it.
pub const MAX_LENGTH_M: f64 = 1000.0;

// ---------------------------------------------------------------- validated types

/// The planners' tables a scenario may hold (`[planners.mpc]`, ...), each read and
/// checked by its planner's configuration.
pub const PLANNER_TABLES: [&str; 4] = ["mpc", "reference", "rrt", "track"];

/// Loading (ground to truck bed) or unloading (bed to ground).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TaskKind {
    /// From the ground onto the truck bed.
    Loading,
    /// From the truck bed onto the ground.
    Unloading,
}

impl TaskKind {
    /// Both kinds.
    pub const ALL: [TaskKind; 2] = [TaskKind::Loading, TaskKind::Unloading];

    /// The name used in scenario files (`loading`, `unloading`).
    pub fn name(self) -> &'static str {
        match self {
            TaskKind::Loading => "loading",
            TaskKind::Unloading => "unloading",
        }
    }
}

/// The hoist rope: a chain of rigid links.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RopeSpec {
    /// Length from the boom tip to the hook (m).
    pub length_m: f64,
    /// Number of rigid links.
    pub links: u32,
    /// Radius of each link's capsule (m).
    pub radius_m: f64,
    /// Mass per metre (kg/m).
    pub mass_per_m_kg: f64,
}

/// The hook, a ball under the rope, and the sling to the payload.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HookSpec {
    /// Mass (kg).
    pub mass_kg: f64,
    /// Radius of the hook's ball (m).
    pub radius_m: f64,
    /// Sling height from the hook's bottom down to the payload's top (m).
    pub sling_m: f64,
}

/// The payload: a cylindrical timber column slung level at its centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PayloadSpec {
    /// Length (m).
    pub length_m: f64,
    /// Radius (m).
    pub radius_m: f64,
    /// Mass (kg).
    pub mass_kg: f64,
    /// Centre at the start, resting on the start surface (m).
    pub start: DVec3,
    /// Heading of the column's axis about z (rad; 0 = along x).
    pub yaw_rad: f64,
}

impl PayloadSpec {
    /// The payload's shape (a parry cylinder, axis on local y).
    pub fn shape(&self) -> SharedShape {
        SharedShape::cylinder((self.length_m * 0.5) as f32, self.radius_m as f32)
    }

    /// [`Self::shape`] grown by `margin_m` at each end and around (a clearance check).
    pub fn padded_shape(&self, margin_m: f64) -> SharedShape {
        SharedShape::cylinder(
            (self.length_m * 0.5 + margin_m) as f32,
            (self.radius_m + margin_m) as f32,
        )
    }

    /// The pose of [`Self::shape`] for a level column centred at `center` with heading `yaw`.
    pub fn pose_at(&self, center: DVec3, yaw_rad: f64) -> Pose3 {
        // parry's cylinder axis is y; the column lies along x rotated by yaw.
        let rot = Quat::from_rotation_z((yaw_rad - std::f64::consts::FRAC_PI_2) as f32);
        Pose3::from_parts(center.as_vec3(), rot)
    }
}

/// Which surface the payload starts on: contact with it is allowed until lift-off.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StartSurface(pub String);

/// The item the payload is set down on at the target: contact with it inside the target
/// region, slow enough, is a touchdown rather than a collision.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Support(pub String);

/// The region the episode's target is drawn from: a horizontal rectangle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TargetRegion {
    /// Centre of the rectangle; its z is the target height of the payload centre (m):
    /// the approach point over the support, where reaching and placement are measured.
    pub center: DVec3,
    /// Half extents in x and y (m).
    pub half_extents: [f64; 2],
    /// The payload's yaw at the set-down (rad), where the target gives one
    /// (`target.yaw_deg`); the column is symmetric, so yaws half a turn apart are the same.
    pub yaw_rad: Option<f64>,
}

impl TargetRegion {
    /// An n x n grid of points over the region, corners included.
    pub fn grid(&self, n: usize) -> Vec<DVec3> {
        let n = n.max(2);
        let mut out = Vec::with_capacity(n * n);
        for i in 0..n {
            for j in 0..n {
                let u = -1.0 + 2.0 * i as f64 / (n - 1) as f64;
                let v = -1.0 + 2.0 * j as f64 / (n - 1) as f64;
                out.push(
                    self.center
                        + DVec3::new(u * self.half_extents[0], v * self.half_extents[1], 0.0),
                );
            }
        }
        out
    }
}

/// Episode limits and the control period.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Limits {
    /// Control period: one `Env::step` (s).
    pub control_period_s: f64,
    /// Physics steps per control period.
    pub physics_substeps: u32,
    /// N_step: control steps before the episode is truncated.
    pub max_steps: u32,
    /// theta_thr: the largest allowed swing angle (deg); beyond it the episode ends.
    pub theta_thr_deg: f64,
    /// The payload centre within this distance of the target counts as reached (m).
    pub reach_tol_m: f64,
    /// Largest boom-tip increment per control step, per axis (m).
    pub max_tip_step_m: f64,
}

impl Limits {
    /// theta_thr in radians.
    pub fn theta_thr_rad(&self) -> f64 {
        self.theta_thr_deg.to_radians()
    }
}

/// The state a set-down is judged on ([`SuccessSpec::rests`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rest {
    /// Distance of the payload centre from its resting pose (m).
    pub distance_m: f64,
    /// Yaw error against the target's yaw (deg; 0 where the target gives none).
    pub yaw_err_deg: f64,
    /// Payload speed (m/s).
    pub speed_m_s: f64,
    /// The sling's pull over the payload's weight.
    pub tension: f64,
    /// Horizontal distance of the boom tip from over the payload's resting pose (m).
    pub tip_offset_m: f64,
}

/// How a lift ends after the payload first reaches the target.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Ending {
    /// The planner holds the load over the target for the placement window.
    #[default]
    Hover,
    /// The planner lowers the load onto its support and slackens the rope.
    SetDown,
}

/// What counts as a placement and a set-down (the `[success]` table; every field has a
/// default). Once the payload first comes within `limits.reach_tol_m` of the target (the
/// paper's criterion, `reached`), the episode goes on under the same planner.
///
/// - Placement (the hover ending): for `settle_s`; the payload is `placed` when, at the
///   end of that window, its centre is within `placement_tol_m` of the target, the rope's
///   swing is below `max_residual_swing_deg` and the payload moves slower than
///   `max_payload_speed_m_s`, with no collision in the window.
/// - Set-down (the set-down ending): until the payload touches its support (within
///   `set_down_window_s` of the reach), then for `settle_s` more; it is `set_down` when,
///   at the end, it rests on the support (the sling carries less than
///   `max_rest_tension` of its weight and it moves slower than `max_payload_speed_m_s`),
///   its centre is within `placement_tol_m` of its resting pose below the target, its
///   yaw within `yaw_tol_deg` of the target's, where the target gives one, and the boom
///   tip over the load: horizontally within `placement_tol_m` plus the rope's lean at
///   `max_residual_swing_deg` of the resting pose, as a settled hanging load would have
///   left it and an operator leaves it before unhooking (no side pull when the hook
///   comes up). Contact with
///   the support is a touchdown only while the payload's centre is over the target region
///   (within `placement_tol_m` of its rectangle) and the contact point moves slower than
///   `max_touchdown_speed_m_s`; any other contact is a collision.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SuccessSpec {
    /// How the lift ends after the first reach: `hover` (the placement window) or
    /// `set-down` (default `hover`; `bench-planners --success` sets it for its runs).
    pub ending: Ending,
    /// The payload centre within this distance of the target (or of its resting pose) at
    /// the end (m; default 0.3).
    pub placement_tol_m: f64,
    /// How long the episode goes on after the payload first reaches the target, or after
    /// it touches down (s; default 5, longer than one swing period of the hanging load,
    /// about 4 s).
    pub settle_s: f64,
    /// The largest swing angle allowed at the end (deg; default 2).
    pub max_residual_swing_deg: f64,
    /// The largest payload speed allowed at the end, measured as its displacement over the
    /// last second (m/s; default 0.1).
    pub max_payload_speed_m_s: f64,
    /// The fastest touchdown on the support: the speed of the payload's contact point
    /// just before contact (m/s; default 0.2). A rigging rule of thumb: a load is landed
    /// at creep speed, a few centimetres per second up to about 0.2 m/s (the slowest
    /// hoisting speed of loader cranes of this class); a 200 kg column landed at 0.2 m/s
    /// carries 4 J, which a timber bed takes without damage.
    pub max_touchdown_speed_m_s: f64,
    /// At rest, the sling's pull on the payload is under this fraction of its weight
    /// (default 0.1: the support carries at least 90 % of the load).
    pub max_rest_tension: f64,
    /// The payload's yaw within this angle of the target's at the set-down, where the
    /// target gives a yaw (deg; default 10).
    pub yaw_tol_deg: f64,
    /// The longest time from the first reach to the touchdown (s; default 30); an episode
    /// that has not touched down by then ends without a set-down.
    pub set_down_window_s: f64,
}

impl Default for SuccessSpec {
    fn default() -> Self {
        SuccessSpec {
            ending: Ending::Hover,
            placement_tol_m: 0.3,
            settle_s: 5.0,
            max_residual_swing_deg: 2.0,
            max_payload_speed_m_s: 0.1,
            max_touchdown_speed_m_s: 0.2,
            max_rest_tension: 0.1,
            yaw_tol_deg: 10.0,
            set_down_window_s: 30.0,
        }
    }
}

impl SuccessSpec {
    /// Whether a payload `distance_m` from the target, swinging `swing_deg` and moving at
    /// `speed_m_s`, is within the placement limits.
    pub fn holds(&self, distance_m: f64, swing_deg: f64, speed_m_s: f64) -> bool {
        distance_m <= self.placement_tol_m
            && swing_deg <= self.max_residual_swing_deg
            && speed_m_s <= self.max_payload_speed_m_s
    }

    /// Whether the payload in state `r`, under a rope `rope_m` long, rests within the
    /// set-down limits.
    pub fn rests(&self, r: &Rest, rope_m: f64) -> bool {
        r.distance_m <= self.placement_tol_m
            && r.yaw_err_deg <= self.yaw_tol_deg
            && r.speed_m_s <= self.max_payload_speed_m_s
            && r.tension <= self.max_rest_tension
            && r.tip_offset_m <= self.tip_over_load_m(rope_m)
    }

    /// How far the tip may be, horizontally, from over the payload's resting pose at a
    /// set-down (m): `placement_tol_m` and the lean of a rope `rope_m` long at
    /// `max_residual_swing_deg`, where a settled hanging load would leave it.
    pub fn tip_over_load_m(&self, rope_m: f64) -> f64 {
        self.placement_tol_m + rope_m * self.max_residual_swing_deg.to_radians().sin()
    }
}

/// The reward parameters p1..p5 of the paper's Table 2.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RewardSpec {
    /// p1 > 0: scale of the closeness reward p1 * 2^-|L|.
    pub p1: f64,
    /// p2 < 0: scale of the swing penalty p2 * theta / theta_thr.
    pub p2: f64,
    /// p3 < 0: the per-step time penalty.
    pub p3: f64,
    /// p4 < 0: the collision penalty.
    pub p4: f64,
    /// p5 > 0: the reward for reaching the target.
    pub p5: f64,
    /// Also give `p4` when the episode ends because the swing exceeded theta_thr, the
    /// paper's "maximum allowable swing angle" (default: false, collisions only). Without
    /// it that ending costs nothing, and far from the target, where `p1 * 2^-|L|` is
    /// about zero, ending early is as good as carrying on (docs/experiments.md).
    #[serde(default)]
    pub p4_on_swing_limit: bool,
    /// Give `p4` when the swing limit ends the episode before the payload has lifted off
    /// its support (default: false): the rope leans because the crane pulls its resting
    /// load sideways, a side pull, which crane operation forbids, not a swing. Implied by
    /// `p4_on_swing_limit`. It punishes the lift-off trap of a policy that drags the
    /// resting load sideways until the swing limit ends the episode (docs/experiments.md).
    #[serde(default)]
    pub p4_on_side_pull: bool,
}

impl RewardSpec {
    /// Whether the swing limit ending an episode costs `p4`, given whether the payload
    /// had lifted off by then.
    pub fn p4_at_swing_limit(&self, lifted: bool) -> bool {
        self.p4_on_swing_limit || (self.p4_on_side_pull && !lifted)
    }

    /// Checks the signs of Table 2: p1, p5 >= 0 and p2, p3, p4 <= 0, all finite. The
    /// error names the `reward.` field.
    pub fn check(&self) -> Result<(), (String, String)> {
        let signs = [
            ("p1", self.p1, true),
            ("p2", self.p2, false),
            ("p3", self.p3, false),
            ("p4", self.p4, false),
            ("p5", self.p5, true),
        ];
        for (term, v, positive) in signs {
            let ok = v.is_finite() && if positive { v >= 0.0 } else { v <= 0.0 };
            if !ok {
                let want = if positive { ">= 0" } else { "<= 0" };
                return Err((
                    format!("reward.{term}"),
                    format!("must be {want} (paper, Table 2), found {v}"),
                ));
            }
        }
        Ok(())
    }

    /// Sets one term from text, as a `[reward]` line would (`p1`..`p5`: a number;
    /// `p4_on_swing_limit`, `p4_on_side_pull`: `true` or `false`), and checks the signs.
    pub fn set(&mut self, term: &str, value: &str) -> Result<(), String> {
        let number = || {
            value
                .parse::<f64>()
                .map_err(|_| format!("reward.{term}: `{value}` is not a number"))
        };
        let flag = || {
            value
                .parse::<bool>()
                .map_err(|_| format!("reward.{term}: `{value}` is not true or false"))
        };
        let mut r = *self;
        match term {
            "p1" => r.p1 = number()?,
            "p2" => r.p2 = number()?,
            "p3" => r.p3 = number()?,
            "p4" => r.p4 = number()?,
            "p5" => r.p5 = number()?,
            "p4_on_swing_limit" => r.p4_on_swing_limit = flag()?,
            "p4_on_side_pull" => r.p4_on_side_pull = flag()?,
            _ => {
                return Err(format!(
                    "unknown reward term `{term}` (p1..p5, p4_on_swing_limit, p4_on_side_pull)"
                ));
            }
        }
        r.check()
            .map_err(|(field, problem)| format!("{field}: {problem}"))?;
        *self = r;
        Ok(())
    }
}

/// The lidar on the hook.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LidarSpec {
    /// Range (m): the warning fires when any ray hits within it.
    pub range_m: f64,
    /// Rays per elevation ring, evenly spread in azimuth.
    pub azimuths: u32,
    /// Elevations of the rings (deg, 0 = horizontal, negative = downward).
    pub elevations_deg: Vec<f64>,
    /// Add one ray straight down.
    pub down_ray: bool,
    /// What the rays hit (default `"obstacles"`).
    #[serde(default)]
    pub sees: LidarSees,
}

/// What the hook lidar's rays hit. The paper's simulator (PyBullet) casts its rays
/// against every body, so its warning also fires near the truck, the ground and the
/// crane; `obstacles` keeps the warning for what the task must avoid.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LidarSees {
    /// Obstacles and environment items marked `lidar_visible` (not the terrain, the
    /// truck, the ground or the crane).
    #[default]
    Obstacles,
    /// Everything a ray test would hit but the hanging load itself: obstacles,
    /// environment, terrain, truck, ground and the crane's column, boom and extension.
    Everything,
}

impl LidarSees {
    /// The name scenario files use (`obstacles`, `everything`).
    pub fn name(self) -> &'static str {
        match self {
            LidarSees::Obstacles => "obstacles",
            LidarSees::Everything => "everything",
        }
    }
}

impl LidarSpec {
    /// Unit ray directions in the world frame (the lidar does not turn with the hook).
    pub fn directions(&self) -> Vec<DVec3> {
        let mut dirs = Vec::new();
        for e in &self.elevations_deg {
            let (se, ce) = e.to_radians().sin_cos();
            for k in 0..self.azimuths {
                let a = std::f64::consts::TAU * f64::from(k) / f64::from(self.azimuths);
                dirs.push(DVec3::new(ce * a.cos(), ce * a.sin(), se));
            }
        }
        if self.down_ray {
            dirs.push(DVec3::NEG_Z);
        }
        dirs
    }
}

/// A validated scenario.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Short name (`loading_fence`).
    pub name: String,
    /// One-line description.
    pub description: String,
    /// The file it was read from.
    pub source: PathBuf,
    /// Loading or unloading.
    pub task: TaskKind,
    /// Evaluation episodes (targets) in a benchmark run.
    pub episodes: u32,
    /// Base seed of the evaluation targets.
    pub seed: u64,
    /// The crane.
    pub crane: CraneSpec,
    /// The hoist rope.
    pub rope: RopeSpec,
    /// The hook and sling.
    pub hook: HookSpec,
    /// The payload.
    pub payload: PayloadSpec,
    /// The surface the payload starts on (a truck link name, or `ground`).
    pub start_surface: StartSurface,
    /// Where targets are drawn.
    pub target: TargetRegion,
    /// What the payload is set down on at the target (`target.support`: `bed` or
    /// another truck link, `ground`, or an obstacle or environment item).
    pub support: Support,
    /// Limits and control period.
    pub limits: Limits,
    /// What counts as a placement.
    pub success: SuccessSpec,
    /// Reward parameters.
    pub reward: RewardSpec,
    /// The hook lidar.
    pub lidar: LidarSpec,
    /// Obstacles, environment, truck and ground as parry shapes.
    pub scene: StaticScene,
    /// Raw `[planners.<name>]` tables, parsed by each planner's `Config`.
    pub planners: toml::Table,
    /// Wind, observation noise and actuator errors (`[wind]`, `[noise]`,
    /// `[actuators]`; all off by default).
    pub disturbances: Disturbances,
    /// The fields changed from the file before validation ([`Scenario::load_with`]), in
    /// the order they were applied; empty for the file as it is.
    pub overrides: Vec<FieldSet>,
}

impl Scenario {
    /// Distance from the boom tip down to the payload centre with the rope hanging
    /// straight: rope, hook ball, sling and the payload's radius (m).
    pub fn hang_m(&self) -> f64 {
        self.rope.length_m + 2.0 * self.hook.radius_m + self.hook.sling_m + self.payload.radius_m
    }

    /// The boom tip that holds the payload centre at `payload_center` (rope straight).
    pub fn tip_for(&self, payload_center: DVec3) -> DVec3 {
        payload_center + DVec3::Z * self.hang_m()
    }

    /// The payload's resting pose below `target`: its centre at the same x and y, as low
    /// as it goes before touching the scene (to 0.1 mm), at the target's yaw where it gives
    /// one. Returns the centre and the yaw (rad).
    pub fn rest_for(&self, target: DVec3) -> (DVec3, f64) {
        let yaw = self.target.yaw_rad.unwrap_or(self.payload.yaw_rad);
        let shape = self.payload.shape();
        let touches = |z: f64| {
            let pose = self.payload.pose_at(DVec3::new(target.x, target.y, z), yaw);
            !self.scene.intersecting(shape.as_ref(), &pose).is_empty()
        };
        // Bisect between the target (free: validated) and a height that touches.
        let (mut lo, mut hi) = (target.z - 1.0, target.z);
        while !touches(lo) && lo > target.z - MAX_LENGTH_M {
            lo -= (target.z - lo) * 2.0;
        }
        while hi - lo > 1e-4 {
            let mid = 0.5 * (lo + hi);
            if touches(mid) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        (DVec3::new(target.x, target.y, hi), yaw)
    }

    /// The items the payload at its resting pose below `target` lies on (those it touches
    /// 5 mm lower).
    pub fn rests_on(&self, target: DVec3) -> Vec<&str> {
        let (rest, yaw) = self.rest_for(target);
        let pose = self.payload.pose_at(rest - DVec3::Z * 0.005, yaw);
        self.scene
            .intersecting(self.payload.shape().as_ref(), &pose)
    }

    /// The crane's joints at the start of an episode to `target`: the tip over the payload,
    /// the turntable turned the short way towards the target (as an operator would).
    pub fn start_joints(&self, target: DVec3) -> JointPos {
        let o = self.crane.slew_origin;
        let toward = (target.y - o.y).atan2(target.x - o.x);
        self.crane
            .ik(self.tip_for(self.payload.start), toward)
            .joints
    }

    /// The directory of the scenario files shipped with this repository.
    pub fn shipped_dir() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios")
    }

    /// Loads a shipped scenario by name (`loading_fence`).
    pub fn by_name(name: &str) -> Result<Scenario, ScenarioError> {
        let file = Self::shipped_dir().join(format!("{name}.toml"));
        if !file.is_file() {
            return Err(ScenarioError::Unknown {
                name: name.to_string(),
                shipped: Self::shipped_names(),
            });
        }
        Self::load(&file)
    }

    /// The one scenario resolver of every command: `spec` is a path when it ends in
    /// `.toml` or holds a `/`, else the name of a shipped scenario.
    pub fn resolve(spec: &str) -> Result<Scenario, ScenarioError> {
        if spec.ends_with(".toml") || spec.contains('/') {
            Self::load(Path::new(spec))
        } else {
            Self::by_name(spec)
        }
    }

    /// The names of the shipped scenarios (the `.toml` files of [`Self::shipped_dir`]),
    /// sorted.
    pub fn shipped_names() -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(Self::shipped_dir())
            .map(|d| {
                d.flatten()
                    .map(|e| e.path())
                    .filter(|p| p.extension().is_some_and(|x| x == "toml"))
                    .filter_map(|p| p.file_stem().map(|s| s.to_string_lossy().into_owned()))
                    .collect()
            })
            .unwrap_or_default();
        names.sort();
        names
    }

    /// Reads, parses and validates a scenario file.
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        Self::load_with(path, &[])
    }

    /// [`Self::load`] with `sets` applied to the file's fields before validation (see
    /// [`crate::overrides`]); the result records them in [`Scenario::overrides`].
    pub fn load_with(path: &Path, sets: &[FieldSet]) -> Result<Scenario, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            file: path.to_path_buf(),
            source,
        })?;
        Self::from_toml_with(&text, path, sets)
    }

    /// [`Self::resolve`] with `sets` applied (see [`Self::load_with`]).
    pub fn resolve_with(spec: &str, sets: &[FieldSet]) -> Result<Scenario, ScenarioError> {
        if spec.ends_with(".toml") || spec.contains('/') {
            Self::load_with(Path::new(spec), sets)
        } else {
            let file = Self::shipped_dir().join(format!("{spec}.toml"));
            if !file.is_file() {
                return Err(ScenarioError::Unknown {
                    name: spec.to_string(),
                    shipped: Self::shipped_names(),
                });
            }
            Self::load_with(&file, sets)
        }
    }

    /// [`Self::from_toml`] with `sets` applied before validation.
    pub fn from_toml_with(
        text: &str,
        path: &Path,
        sets: &[FieldSet],
    ) -> Result<Scenario, ScenarioError> {
        let changed = crate::overrides::apply_all(text, sets, path)?;
        let mut s = Self::from_toml(&changed, path).map_err(|e| match e {
            // Lines of the changed text are not the file's.
            ScenarioError::Parse { file, message, .. } if !sets.is_empty() => {
                ScenarioError::Parse {
                    file,
                    line: 0,
                    message: format!("{message} (with {})", show_sets(sets)),
                }
            }
            other => other,
        })?;
        s.overrides = sets.to_vec();
        Ok(s)
    }

    /// Parses and validates scenario text; `path` names the file in errors and is the
    /// base of relative asset paths.
    pub fn from_toml(text: &str, path: &Path) -> Result<Scenario, ScenarioError> {
        let file: ScenarioFile = toml::from_str(text).map_err(|e| {
            let line = e
                .span()
                .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1)
                .unwrap_or(0);
            ScenarioError::Parse {
                file: path.to_path_buf(),
                line,
                message: e.message().to_string(),
            }
        })?;
        Validator { path }.validate(file)
    }
}

/// A number as an error shows it: plainly (`2.5`), or with an exponent when it is very
/// large or small (`1e308`, not 309 digits).
fn show(x: f64) -> String {
    if x != 0.0 && x.is_finite() && !(1e-4..1e9).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// `a=1, b=2`.
pub fn show_sets(sets: &[FieldSet]) -> String {
    sets.iter()
        .map(ToString::to_string)
        .collect::<Vec<_>>()
        .join(", ")
}

struct Validator<'a> {
    path: &'a Path,
}

impl Validator<'_> {
    fn err(&self, field: &str, problem: impl Into<String>) -> ScenarioError {
        ScenarioError::Invalid {
            file: self.path.to_path_buf(),
            field: field.to_string(),
            problem: problem.into(),
        }
    }

    fn positive(&self, field: &str, x: f64) -> Result<f64, ScenarioError> {
        if x > 0.0 && x.is_finite() {
            Ok(x)
        } else {
            Err(self.err(
                field,
                format!("must be a positive number, found {}", show(x)),
            ))
        }
    }

    /// A positive number no larger than `max` (in `unit`).
    fn at_most(&self, field: &str, x: f64, max: f64, unit: &str) -> Result<f64, ScenarioError> {
        let x = self.positive(field, x)?;
        if x <= max {
            Ok(x)
        } else {
            Err(self.err(
                field,
                format!("must be at most {max} {unit}, found {}", show(x)),
            ))
        }
    }

    /// A positive length, at most [`MAX_LENGTH_M`].
    fn length(&self, field: &str, x: f64) -> Result<f64, ScenarioError> {
        self.at_most(field, x, MAX_LENGTH_M, "m")
    }

    /// A positive duration, at most [`MAX_DURATION_S`].
    fn duration(&self, field: &str, x: f64) -> Result<f64, ScenarioError> {
        self.at_most(field, x, MAX_DURATION_S, "s")
    }

    /// A count from 1 to `max`.
    fn count(&self, field: &str, n: u32, max: u32) -> Result<u32, ScenarioError> {
        if n == 0 {
            Err(self.err(field, "must be at least 1"))
        } else if n > max {
            Err(self.err(field, format!("must be at most {max}, found {n}")))
        } else {
            Ok(n)
        }
    }

    /// Every value finite (not NaN, not infinite).
    fn finite(&self, field: &str, xs: &[f64]) -> Result<(), ScenarioError> {
        match xs.iter().find(|x| !x.is_finite()) {
            Some(x) => Err(self.err(field, format!("must be a finite number, found {x}"))),
            None => Ok(()),
        }
    }

    fn resolve(&self, p: &Path) -> PathBuf {
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.path.parent().unwrap_or(Path::new(".")).join(p)
        }
    }

    fn validate(&self, f: ScenarioFile) -> Result<Scenario, ScenarioError> {
        if f.name.trim().is_empty() {
            return Err(self.err("name", "must not be empty"));
        }
        self.count("episodes", f.episodes, MAX_COUNT)?;
        let urdf = self.resolve(&f.crane.urdf);
        if !urdf.is_file() {
            return Err(self.err(
                "crane.urdf",
                format!("file {} does not exist", urdf.display()),
            ));
        }
        let crane = CraneSpec::from_urdf_file(&urdf).map_err(|source| ScenarioError::Crane {
            file: self.path.to_path_buf(),
            source,
        })?;
        self.length("rope.length_m", f.rope.length_m)?;
        self.length("rope.radius_m", f.rope.radius_m)?;
        self.positive("rope.mass_per_m_kg", f.rope.mass_per_m_kg)?;
        self.count("rope.links", f.rope.links, MAX_ROPE_LINKS)?;
        self.positive("hook.mass_kg", f.hook.mass_kg)?;
        self.length("hook.radius_m", f.hook.radius_m)?;
        if !(f.hook.sling_m >= 0.0) {
            return Err(self.err("hook.sling_m", "must not be negative"));
        }
        if !(f.hook.sling_m <= MAX_LENGTH_M) {
            return Err(self.err(
                "hook.sling_m",
                format!(
                    "must be at most {MAX_LENGTH_M} m, found {}",
                    show(f.hook.sling_m)
                ),
            ));
        }
        self.length("payload.length_m", f.payload.length_m)?;
        self.length("payload.radius_m", f.payload.radius_m)?;
        self.positive("payload.mass_kg", f.payload.mass_kg)?;
        self.finite("payload.start", &f.payload.start)?;
        self.finite("payload.yaw_deg", &[f.payload.yaw_deg])?;
        let l = &f.limits;
        self.duration("limits.control_period_s", l.control_period_s)?;
        self.count(
            "limits.physics_substeps",
            l.physics_substeps,
            MAX_PHYSICS_SUBSTEPS,
        )?;
        self.count("limits.max_steps", l.max_steps, MAX_COUNT)?;
        let episode_s = f64::from(l.max_steps) * l.control_period_s;
        if episode_s > MAX_DURATION_S {
            return Err(self.err(
                "limits.max_steps",
                format!(
                    "the episode, max_steps * control_period_s = {} s, must be at most \
                     {MAX_DURATION_S} s",
                    show(episode_s)
                ),
            ));
        }
        if !(l.theta_thr_deg > 0.0 && l.theta_thr_deg < 90.0) {
            return Err(self.err("limits.theta_thr_deg", "must be in (0, 90) degrees"));
        }
        self.length("limits.reach_tol_m", l.reach_tol_m)?;
        self.length("limits.max_tip_step_m", l.max_tip_step_m)?;
        let w = &f.success;
        self.length("success.placement_tol_m", w.placement_tol_m)?;
        self.duration("success.settle_s", w.settle_s)?;
        self.positive("success.max_residual_swing_deg", w.max_residual_swing_deg)?;
        self.positive("success.max_payload_speed_m_s", w.max_payload_speed_m_s)?;
        self.positive("success.max_touchdown_speed_m_s", w.max_touchdown_speed_m_s)?;
        self.positive("success.max_rest_tension", w.max_rest_tension)?;
        self.positive("success.yaw_tol_deg", w.yaw_tol_deg)?;
        self.duration("success.set_down_window_s", w.set_down_window_s)?;
        self.length("lidar.range_m", f.lidar.range_m)?;
        if f.lidar.azimuths == 0 && !f.lidar.down_ray {
            return Err(self.err("lidar.azimuths", "the lidar needs at least one ray"));
        }
        if let Some(e) = f.lidar.elevations_deg.iter().find(|e| !(e.abs() <= 90.0)) {
            return Err(self.err(
                "lidar.elevations_deg",
                format!("each must be within +-90 degrees, found {}", show(*e)),
            ));
        }
        let rays = u64::from(f.lidar.azimuths) * f.lidar.elevations_deg.len() as u64
            + u64::from(f.lidar.down_ray);
        if rays > MAX_LIDAR_RAYS {
            return Err(self.err(
                "lidar.azimuths",
                format!(
                    "the lidar casts azimuths * rings{} = {rays} rays, at most {MAX_LIDAR_RAYS}",
                    if f.lidar.down_ray { " + 1" } else { "" }
                ),
            ));
        }
        if let Err((field, problem)) = f.reward.check() {
            return Err(self.err(&field, problem));
        }
        if let Some(k) = f
            .planners
            .keys()
            .find(|k| !PLANNER_TABLES.contains(&k.as_str()))
        {
            return Err(self.err(
                &format!("planners.{k}"),
                format!("no planner reads it (known: {})", PLANNER_TABLES.join(", ")),
            ));
        }
        let disturbances = Disturbances {
            wind: f.wind,
            noise: f.noise,
            actuators: f.actuators,
        };
        if let Err((field, problem)) = disturbances.check() {
            return Err(self.err(&field, problem));
        }
        if f.target.half_extents.iter().any(|h| !(*h >= 0.0)) {
            return Err(self.err("target.half_extents", "must not be negative"));
        }
        if let Some(h) = f
            .target
            .half_extents
            .iter()
            .find(|h| !(**h <= MAX_LENGTH_M))
        {
            return Err(self.err(
                "target.half_extents",
                format!("each must be at most {MAX_LENGTH_M} m, found {}", show(*h)),
            ));
        }
        self.finite("target.center", &f.target.center)?;

        let mut items = Vec::new();
        for (i, o) in f.obstacles.iter().enumerate() {
            items.push(self.obstacle(o, SceneKind::Obstacle, &format!("obstacles[{i}]"))?);
        }
        for (i, o) in f.environment.iter().enumerate() {
            items.push(self.obstacle(o, SceneKind::Environment, &format!("environment[{i}]"))?);
        }
        items.extend(truck_items(&crane));
        items.push(ground_item());
        let scene = StaticScene { items };

        if f.payload.start_surface != "ground"
            && !scene
                .items
                .iter()
                .any(|i| i.kind == SceneKind::Truck && i.name == f.payload.start_surface)
        {
            return Err(self.err(
                "payload.start_surface",
                format!(
                    "`{}` is neither `ground` nor a truck link",
                    f.payload.start_surface
                ),
            ));
        }
        let support = f.target.support.clone();
        if let Some(support) = &support
            && !scene.items.iter().any(|i| &i.name == support)
        {
            let names: Vec<&str> = scene.items.iter().map(|i| i.name.as_str()).collect();
            return Err(self.err(
                "target.support",
                format!(
                    "`{support}` is not an item of the scene (one of {})",
                    names.join(", ")
                ),
            ));
        }
        if let Some(y) = f.target.yaw_deg
            && !y.is_finite()
        {
            return Err(self.err("target.yaw_deg", "must be finite"));
        }
        let payload = PayloadSpec {
            length_m: f.payload.length_m,
            radius_m: f.payload.radius_m,
            mass_kg: f.payload.mass_kg,
            start: DVec3::from_array(f.payload.start),
            yaw_rad: f.payload.yaw_deg.to_radians(),
        };
        let scenario = Scenario {
            name: f.name,
            description: f.description,
            source: self.path.to_path_buf(),
            task: f.task,
            episodes: f.episodes,
            seed: f.seed,
            crane,
            rope: f.rope,
            hook: f.hook,
            payload,
            start_surface: StartSurface(f.payload.start_surface),
            target: TargetRegion {
                center: DVec3::from_array(f.target.center),
                half_extents: f.target.half_extents,
                yaw_rad: f.target.yaw_deg.map(f64::to_radians),
            },
            // Set below when the file names none.
            support: Support(support.clone().unwrap_or_default()),
            limits: f.limits,
            success: f.success,
            reward: f.reward,
            lidar: f.lidar,
            scene,
            planners: f.planners,
            disturbances,
            overrides: Vec::new(),
        };
        let mut scenario = scenario;
        if support.is_none() {
            // The default: what the payload rests on below the region's centre, when
            // that is one item.
            let on = scenario.rests_on(scenario.target.center);
            let [only] = on.as_slice() else {
                return Err(self.err(
                    "target.support",
                    format!(
                        "missing, and the payload below the region's centre would rest on {} items ({}): name what it is set down on (`bed`, `ground`, or an item of the scene)",
                        on.len(),
                        on.join(", ")
                    ),
                ));
            };
            scenario.support = Support((*only).to_string());
        }
        self.check_geometry(&scenario)?;
        Ok(scenario)
    }

    fn obstacle(
        &self,
        o: &ObstacleFile,
        kind: SceneKind,
        field: &str,
    ) -> Result<SceneItem, ScenarioError> {
        let mut lidar_visible = true;
        let (name, shape, pose) = match o {
            ObstacleFile::Box {
                name,
                center,
                size,
                yaw_deg,
            } => {
                self.finite(&format!("{field}.center"), center)?;
                self.finite(&format!("{field}.yaw_deg"), &[*yaw_deg])?;
                for (k, s) in size.iter().enumerate() {
                    self.length(&format!("{field}.size[{k}]"), *s)?;
                }
                let shape = SharedShape::cuboid(
                    (size[0] * 0.5) as f32,
                    (size[1] * 0.5) as f32,
                    (size[2] * 0.5) as f32,
                );
                let pose = pose_xyz_yaw(DVec3::from_array(*center), yaw_deg.to_radians());
                (name, shape, pose)
            }
            ObstacleFile::Cylinder {
                name,
                center,
                radius,
                height,
            } => {
                self.finite(&format!("{field}.center"), center)?;
                self.length(&format!("{field}.radius"), *radius)?;
                self.length(&format!("{field}.height"), *height)?;
                let pose = Pose3::from_parts(DVec3::from_array(*center).as_vec3(), z_axis_fix());
                (name, z_cylinder(*radius, height * 0.5), pose)
            }
            ObstacleFile::Mesh {
                name,
                file,
                position,
                yaw_deg,
                scale,
                lidar_visible: visible,
            } => {
                lidar_visible = *visible;
                self.finite(&format!("{field}.position"), position)?;
                self.finite(&format!("{field}.yaw_deg"), &[*yaw_deg])?;
                self.positive(&format!("{field}.scale"), *scale)?;
                let full = self.resolve(file);
                if !full.is_file() {
                    return Err(self.err(
                        &format!("{field}.file"),
                        format!("mesh file {} does not exist", full.display()),
                    ));
                }
                let shape = load_obj_trimesh(&full, *scale)
                    .map_err(|e| self.err(&format!("{field}.file"), e.to_string()))?;
                let pose = pose_xyz_yaw(DVec3::from_array(*position), yaw_deg.to_radians());
                (name, shape, pose)
            }
        };
        if name.trim().is_empty() {
            return Err(self.err(&format!("{field}.name"), "must not be empty"));
        }
        Ok(SceneItem {
            name: name.clone(),
            kind,
            lidar_visible,
            shape,
            pose,
        })
    }

    /// The start and every target must be reachable and free of obstacles.
    fn check_geometry(&self, s: &Scenario) -> Result<(), ScenarioError> {
        let start_tip = s.tip_for(s.payload.start);
        if !s.crane.reachable(start_tip) {
            return Err(self.err(
                "payload.start",
                format!("the boom tip above the start {start_tip} is outside the crane's reach"),
            ));
        }
        let shape = s.payload.shape();
        // Resting: a slightly thinner payload touches nothing, a lowered one its surface.
        let thin = SharedShape::cylinder(
            (s.payload.length_m * 0.5) as f32,
            (s.payload.radius_m - 0.01) as f32,
        );
        let at_start = s.payload.pose_at(s.payload.start, s.payload.yaw_rad);
        if let Some(hit) = s.scene.intersecting(thin.as_ref(), &at_start).first() {
            return Err(self.err(
                "payload.start",
                format!("the payload at the start is inside `{hit}`"),
            ));
        }
        let lowered = s
            .payload
            .pose_at(s.payload.start - DVec3::Z * 0.03, s.payload.yaw_rad);
        if !s
            .scene
            .intersecting(shape.as_ref(), &lowered)
            .contains(&s.start_surface.0.as_str())
        {
            return Err(self.err(
                "payload.start",
                format!(
                    "the payload does not rest on `{}` (its bottom must touch it)",
                    s.start_surface.0
                ),
            ));
        }
        for p in s.target.grid(5) {
            let tip = s.tip_for(p);
            if !s.crane.reachable(tip) {
                return Err(self.err(
                    "target",
                    format!("target {p} of the region is outside the crane's reach (tip {tip})"),
                ));
            }
            let pose = s.payload.pose_at(p, s.payload.yaw_rad);
            if let Some(hit) = s.scene.intersecting(shape.as_ref(), &pose).first() {
                return Err(self.err(
                    "target",
                    format!("target {p} puts the payload inside `{hit}`"),
                ));
            }
        }
        for p in s.target.grid(5) {
            let on = s.rests_on(p);
            if on != [s.support.0.as_str()] {
                let (rest, _) = s.rest_for(p);
                return Err(self.err(
                    "target.support",
                    format!(
                        "the payload set down below target {p} rests at z = {:.3} on {}, not on `{}` alone",
                        rest.z,
                        if on.is_empty() {
                            "nothing".to_string()
                        } else {
                            on.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ")
                        },
                        s.support.0
                    ),
                ));
            }
        }
        Ok(())
    }
}
