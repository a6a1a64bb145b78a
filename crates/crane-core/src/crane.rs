//! The loader crane: kinematics and limits read from a URDF, forward and inverse
//! kinematics of the boom tip, and the actuator model of its hydraulic joints.
//!
//! The URDF must follow this convention (checked on load, errors name the joint):
//! - `slew`: revolute, axis `0 0 1`, parent is the truck's root link;
//! - `luff`: revolute, axis `0 -1 0` (a positive angle raises the boom), origin in the
//!   column frame with y = 0;
//! - `telescope`: prismatic, axis `1 0 0`, its position is the pivot-to-extension
//!   distance along the boom (m);
//! - `tip`: fixed, on the boom axis (origin y = z = 0) of the extension link.
//!
//! Then the tip is, with slew psi, luff phi and boom position q:
//! `tip = o_slew + Rz(psi) * (o_luff + (c + q) * (cos phi, 0, sin phi))` where `c` is
//! the summed x of the telescope and tip origins. The inverse is closed-form.

use std::f64::consts::{PI, TAU};
use std::path::Path;

use glamx::{DQuat, DVec3, EulerRot};

use crate::error::CraneError;

/// Position, speed and acceleration limits of one joint (rad or m, per s, per s^2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimit {
    /// Lowest position.
    pub lower: f64,
    /// Highest position.
    pub upper: f64,
    /// Largest speed magnitude.
    pub velocity: f64,
    /// Largest acceleration magnitude.
    pub acceleration: f64,
}

impl JointLimit {
    /// `x` clamped into `[lower, upper]`.
    pub fn clamp(&self, x: f64) -> f64 {
        x.clamp(self.lower, self.upper)
    }
}

/// Positions of the three actuated joints.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointPos {
    /// Slew angle of the turntable about z (rad).
    pub slew_rad: f64,
    /// Luff angle of the boom above horizontal (rad).
    pub luff_rad: f64,
    /// Telescope position: pivot to extension along the boom (m).
    pub boom_m: f64,
}

impl JointPos {
    /// The joints as an array `[slew, luff, boom]`.
    pub fn to_array(self) -> [f64; 3] {
        [self.slew_rad, self.luff_rad, self.boom_m]
    }

    /// Joints from an array `[slew, luff, boom]`.
    pub fn from_array(a: [f64; 3]) -> Self {
        JointPos {
            slew_rad: a[0],
            luff_rad: a[1],
            boom_m: a[2],
        }
    }
}

/// Which moving frame a crane link rides on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LinkFrame {
    /// Fixed to the truck (the world).
    Truck,
    /// Turns with the slew joint.
    Column,
    /// Turns with slew and luff.
    Boom,
    /// Moves with slew, luff and telescope.
    Extension,
}

/// A rigid pose in f64: rotation then translation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DPose {
    /// Rotation.
    pub rot: DQuat,
    /// Translation (m).
    pub pos: DVec3,
}

impl DPose {
    /// The identity pose.
    pub const IDENTITY: DPose = DPose {
        rot: DQuat::IDENTITY,
        pos: DVec3::ZERO,
    };

    /// Pose from a URDF origin (`xyz`, `rpy` with R = Rz(yaw) Ry(pitch) Rx(roll)).
    pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Self {
        DPose {
            rot: DQuat::from_euler(EulerRot::ZYX, rpy[2], rpy[1], rpy[0]),
            pos: DVec3::from_array(xyz),
        }
    }

    /// `self * other`: `other` expressed in the frame of `self`.
    pub fn mul(&self, other: &DPose) -> DPose {
        DPose {
            rot: self.rot * other.rot,
            pos: self.pos + self.rot * other.pos,
        }
    }

    /// Maps a point from this frame to the parent frame.
    pub fn transform_point(&self, p: DVec3) -> DVec3 {
        self.pos + self.rot * p
    }
}

/// Geometry of one collision element of a crane link, in the link's moving frame.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkShape {
    /// Name of the link (what a collision with it reports).
    pub link: String,
    /// The frame it rides on.
    pub frame: LinkFrame,
    /// Pose of the element in that frame (URDF cylinders and capsules have their axis on z).
    pub pose: DPose,
    /// The shape.
    pub shape: LinkGeometry,
}

/// The URDF geometry kinds the crane may use.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LinkGeometry {
    /// A box of these half extents (m).
    Cuboid {
        /// Half extents (m).
        half_extents: DVec3,
    },
    /// A cylinder along local z.
    Cylinder {
        /// Radius (m).
        radius: f64,
        /// Half of the length (m).
        half_height: f64,
    },
    /// A capsule along local z.
    Capsule {
        /// Radius (m).
        radius: f64,
        /// Half of the cylindrical part's length (m).
        half_height: f64,
    },
    /// A sphere.
    Sphere {
        /// Radius (m).
        radius: f64,
    },
}

/// The crane read from a URDF: kinematic parameters, joint limits and link shapes.
#[derive(Debug, Clone, PartialEq)]
pub struct CraneSpec {
    /// The robot's name in the URDF.
    pub name: String,
    /// World position of the slew joint's origin.
    pub slew_origin: DVec3,
    /// Luff pivot in the column frame (y = 0).
    pub luff_origin: DVec3,
    /// Distance along the boom axis added to the telescope position to reach the tip (m).
    pub tip_offset_m: f64,
    /// Telescope joint origin along the boom axis (m); the extension frame sits at this plus q.
    pub telescope_origin_m: f64,
    /// Slew joint limits.
    pub slew: JointLimit,
    /// Luff joint limits.
    pub luff: JointLimit,
    /// Telescope joint limits.
    pub telescope: JointLimit,
    /// Collision elements of every link.
    pub shapes: Vec<LinkShape>,
}

/// The frames of the moving crane links at one joint position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CranePoses {
    /// Column (turntable) frame.
    pub column: DPose,
    /// Boom frame (at the luff pivot).
    pub boom: DPose,
    /// Extension frame.
    pub extension: DPose,
    /// Boom tip position, where the rope hangs.
    pub tip: DVec3,
}

impl CranePoses {
    /// The pose of a frame.
    pub fn frame(&self, f: LinkFrame) -> DPose {
        match f {
            LinkFrame::Truck => DPose::IDENTITY,
            LinkFrame::Column => self.column,
            LinkFrame::Boom => self.boom,
            LinkFrame::Extension => self.extension,
        }
    }
}

/// Result of inverse kinematics for a boom-tip target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkSolution {
    /// Joint positions (within limits).
    pub joints: JointPos,
    /// The tip those joints give (equals the target unless clipped).
    pub tip: DVec3,
    /// Whether the target was outside the reach and was clipped to it.
    pub clipped: bool,
}

fn invalid(file: &Path, field: &str, problem: impl Into<String>) -> CraneError {
    CraneError::Invalid {
        file: file.to_path_buf(),
        field: field.to_string(),
        problem: problem.into(),
    }
}

impl CraneSpec {
    /// Reads and checks a crane URDF. A file read once is kept for the rest of the
    /// process (sweeps resolve one scenario many times), so a change to it while the
    /// process runs is not seen.
    pub fn from_urdf_file(path: &Path) -> Result<CraneSpec, CraneError> {
        static READ: std::sync::Mutex<Vec<(std::path::PathBuf, CraneSpec)>> =
            std::sync::Mutex::new(Vec::new());
        if let Ok(read) = READ.lock()
            && let Some((_, spec)) = read.iter().find(|(p, _)| p == path)
        {
            return Ok(spec.clone());
        }
        let spec = Self::read_urdf_file(path)?;
        if let Ok(mut read) = READ.lock() {
            read.push((path.to_path_buf(), spec.clone()));
        }
        Ok(spec)
    }

    fn read_urdf_file(path: &Path) -> Result<CraneSpec, CraneError> {
        let robot = urdf_rs::read_file(path).map_err(|e| CraneError::Read {
            file: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Self::from_robot(&robot, path)
    }

    /// Builds the spec from a parsed URDF (`file` is used in error messages).
    pub fn from_robot(robot: &urdf_rs::Robot, file: &Path) -> Result<CraneSpec, CraneError> {
        let joint = |name: &str| {
            robot
                .joints
                .iter()
                .find(|j| j.name == name)
                .ok_or_else(|| invalid(file, name, "joint is missing"))
        };
        let slew = joint("slew")?;
        let luff = joint("luff")?;
        let tele = joint("telescope")?;
        let tip = joint("tip")?;
        check_type(file, slew, urdf_rs::JointType::Revolute)?;
        check_type(file, luff, urdf_rs::JointType::Revolute)?;
        check_type(file, tele, urdf_rs::JointType::Prismatic)?;
        check_type(file, tip, urdf_rs::JointType::Fixed)?;
        check_axis(file, slew, [0.0, 0.0, 1.0])?;
        check_axis(file, luff, [0.0, -1.0, 0.0])?;
        check_axis(file, tele, [1.0, 0.0, 0.0])?;
        for j in [slew, luff, tele, tip] {
            if j.origin.rpy.0.iter().any(|a| a.abs() > 1e-9) {
                return Err(invalid(file, &j.name, "origin rpy must be zero"));
            }
        }
        let chain = [
            (slew, luff, "slew child must be the luff parent"),
            (luff, tele, "luff child must be the telescope parent"),
            (tele, tip, "telescope child must be the tip parent"),
        ];
        for (a, b, why) in chain {
            if a.child.link != b.parent.link {
                return Err(invalid(file, &b.name, why));
            }
        }
        let lo = luff.origin.xyz.0;
        if lo[1].abs() > 1e-9 {
            return Err(invalid(
                file,
                "luff",
                "origin y must be 0 (pivot on the slew plane)",
            ));
        }
        let to = tele.origin.xyz.0;
        let ti = tip.origin.xyz.0;
        if to[1].abs() > 1e-9 || to[2].abs() > 1e-9 || ti[1].abs() > 1e-9 || ti[2].abs() > 1e-9 {
            return Err(invalid(
                file,
                "tip",
                "telescope and tip origins must lie on the boom axis",
            ));
        }
        let spec = CraneSpec {
            name: robot.name.clone(),
            slew_origin: DVec3::from_array(slew.origin.xyz.0),
            luff_origin: DVec3::from_array(lo),
            tip_offset_m: to[0] + ti[0],
            telescope_origin_m: to[0],
            slew: limit(file, slew)?,
            luff: limit(file, luff)?,
            telescope: limit(file, tele)?,
            shapes: link_shapes(robot, file, [slew, luff, tele])?,
        };
        if spec.telescope.lower + spec.tip_offset_m <= 0.0 {
            return Err(invalid(
                file,
                "telescope",
                "the boom must have positive length",
            ));
        }
        Ok(spec)
    }

    /// Frames of the moving links and the tip at joint position `q`.
    pub fn poses(&self, q: &JointPos) -> CranePoses {
        let column = DPose {
            rot: DQuat::from_rotation_z(q.slew_rad),
            pos: self.slew_origin,
        };
        let boom = DPose {
            rot: column.rot * DQuat::from_rotation_y(-q.luff_rad),
            pos: column.transform_point(self.luff_origin),
        };
        let extension = DPose {
            rot: boom.rot,
            pos: boom.transform_point(DVec3::X * (self.telescope_origin_m + q.boom_m)),
        };
        CranePoses {
            column,
            boom,
            extension,
            tip: self.tip(q),
        }
    }

    /// Forward kinematics: the boom tip at joint position `q`.
    pub fn tip(&self, q: &JointPos) -> DVec3 {
        let reach = self.tip_offset_m + q.boom_m;
        let (ss, cs) = q.slew_rad.sin_cos();
        let (sl, cl) = q.luff_rad.sin_cos();
        let u = self.luff_origin.x + reach * cl;
        DVec3::new(
            self.slew_origin.x + cs * u,
            self.slew_origin.y + ss * u,
            self.slew_origin.z + self.luff_origin.z + reach * sl,
        )
    }

    /// Inverse kinematics: joints that put the tip at `target`, or at the nearest point
    /// of the reach when it is outside (then `clipped` is set). The slew angle is the
    /// equivalent of the target's bearing nearest to `current_slew_rad`.
    pub fn ik(&self, target: DVec3, current_slew_rad: f64) -> IkSolution {
        let p = target - self.slew_origin;
        let rho = p.x.hypot(p.y);
        let mut clipped = false;
        let mut slew = if rho < 1e-9 {
            current_slew_rad
        } else {
            self.slew_for_bearing(p.y.atan2(p.x), current_slew_rad)
        };
        let slew_c = self.slew.clamp(slew);
        if (slew_c - slew).abs() > 1e-12 {
            clipped = true;
            slew = slew_c;
        }
        // In the slew plane: horizontal distance along the boom direction, height.
        let (ss, cs) = slew.sin_cos();
        let along = p.x * cs + p.y * ss;
        if (rho - along).abs() > 1e-9 {
            clipped = true;
        }
        let u = along - self.luff_origin.x;
        let w = p.z - self.luff_origin.z;
        let mut luff = w.atan2(u);
        let mut reach = u.hypot(w);
        let luff_c = self.luff.clamp(luff);
        if (luff_c - luff).abs() > 1e-12 {
            clipped = true;
            luff = luff_c;
            // Nearest point on the boundary ray.
            reach = u * luff.cos() + w * luff.sin();
        }
        let boom = reach - self.tip_offset_m;
        let boom_c = self.telescope.clamp(boom);
        if (boom_c - boom).abs() > 1e-9 {
            clipped = true;
        }
        let joints = JointPos {
            slew_rad: slew,
            luff_rad: luff,
            boom_m: boom_c,
        };
        IkSolution {
            joints,
            tip: self.tip(&joints),
            clipped,
        }
    }

    /// Whether `tip` is within the reach (inverse kinematics needs no clipping).
    pub fn reachable(&self, tip: DVec3) -> bool {
        !self.ik(tip, 0.0).clipped
    }

    /// The slew angle for a bearing: of its equivalents `bearing + k * 2 pi` within the
    /// slew limits, the one nearest to `reference`; the clamped nearest if none is.
    pub fn slew_for_bearing(&self, bearing: f64, reference: f64) -> f64 {
        let nearest = bearing + ((reference - bearing) / TAU).round() * TAU;
        (-2..=2)
            .map(|k| nearest + f64::from(k) * TAU)
            .filter(|a| *a >= self.slew.lower && *a <= self.slew.upper)
            .min_by(|a, b| (a - reference).abs().total_cmp(&(b - reference).abs()))
            .unwrap_or_else(|| self.slew.clamp(nearest))
    }

    /// The joint limits as an array `[slew, luff, telescope]`.
    pub fn limits(&self) -> [JointLimit; 3] {
        [self.slew, self.luff, self.telescope]
    }
}

fn check_type(file: &Path, j: &urdf_rs::Joint, t: urdf_rs::JointType) -> Result<(), CraneError> {
    if j.joint_type == t {
        Ok(())
    } else {
        Err(invalid(
            file,
            &j.name,
            format!("type must be {t:?}, found {:?}", j.joint_type),
        ))
    }
}

fn check_axis(file: &Path, j: &urdf_rs::Joint, axis: [f64; 3]) -> Result<(), CraneError> {
    let a = j.axis.xyz.0;
    let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    let ok = n > 0.0 && (0..3).all(|i| (a[i] / n - axis[i]).abs() < 1e-9);
    if ok {
        Ok(())
    } else {
        Err(invalid(
            file,
            &j.name,
            format!("axis must be {axis:?}, found {a:?}"),
        ))
    }
}

fn limit(file: &Path, j: &urdf_rs::Joint) -> Result<JointLimit, CraneError> {
    let l = &j.limit;
    let lim = JointLimit {
        lower: l.lower,
        upper: l.upper,
        velocity: l.velocity,
        acceleration: l.acceleration,
    };
    if !(lim.lower < lim.upper) {
        return Err(invalid(file, &j.name, "limit lower must be below upper"));
    }
    if !(lim.velocity > 0.0 && lim.velocity.is_finite()) {
        return Err(invalid(file, &j.name, "limit velocity must be positive"));
    }
    if !(lim.acceleration > 0.0 && lim.acceleration.is_finite()) {
        return Err(invalid(
            file,
            &j.name,
            "limit acceleration must be given (URDF version 1.2) and positive",
        ));
    }
    if j.name == "slew" && lim.upper - lim.lower > 4.0 * PI {
        return Err(invalid(
            file,
            "slew",
            "slew range over two turns is not supported",
        ));
    }
    Ok(lim)
}

/// Collision elements of all links, each assigned to its moving frame.
fn link_shapes(
    robot: &urdf_rs::Robot,
    file: &Path,
    [slew, luff, tele]: [&urdf_rs::Joint; 3],
) -> Result<Vec<LinkShape>, CraneError> {
    // A link's frame: the moving frame it descends from and its fixed offset in it.
    let mut frames: Vec<(String, LinkFrame, DPose)> = vec![
        (slew.parent.link.clone(), LinkFrame::Truck, DPose::IDENTITY),
        (slew.child.link.clone(), LinkFrame::Column, DPose::IDENTITY),
        (luff.child.link.clone(), LinkFrame::Boom, DPose::IDENTITY),
        (
            tele.child.link.clone(),
            LinkFrame::Extension,
            DPose::IDENTITY,
        ),
    ];
    // Fixed joints hang further links off these (parents listed before children or not).
    let mut changed = true;
    while changed {
        changed = false;
        for j in robot
            .joints
            .iter()
            .filter(|j| j.joint_type == urdf_rs::JointType::Fixed)
        {
            if frames.iter().any(|f| f.0 == j.child.link) {
                continue;
            }
            if let Some(parent) = frames.iter().find(|f| f.0 == j.parent.link).cloned() {
                let off = DPose::from_xyz_rpy(j.origin.xyz.0, j.origin.rpy.0);
                frames.push((j.child.link.clone(), parent.1, parent.2.mul(&off)));
                changed = true;
            }
        }
    }
    let mut out = Vec::new();
    for link in &robot.links {
        let Some((_, frame, offset)) = frames.iter().find(|f| f.0 == link.name) else {
            if !link.collision.is_empty() {
                return Err(invalid(
                    file,
                    &link.name,
                    "link with collisions is not attached",
                ));
            }
            continue;
        };
        for c in &link.collision {
            let pose = offset.mul(&DPose::from_xyz_rpy(c.origin.xyz.0, c.origin.rpy.0));
            let shape = match &c.geometry {
                urdf_rs::Geometry::Box { size } => LinkGeometry::Cuboid {
                    half_extents: DVec3::from_array(size.0) * 0.5,
                },
                urdf_rs::Geometry::Cylinder { radius, length } => LinkGeometry::Cylinder {
                    radius: *radius,
                    half_height: length * 0.5,
                },
                urdf_rs::Geometry::Capsule { radius, length } => LinkGeometry::Capsule {
                    radius: *radius,
                    half_height: length * 0.5,
                },
                urdf_rs::Geometry::Sphere { radius } => LinkGeometry::Sphere { radius: *radius },
                other => {
                    return Err(invalid(
                        file,
                        &link.name,
                        format!("collision geometry {other:?} is not supported"),
                    ));
                }
            };
            out.push(LinkShape {
                link: link.name.clone(),
                frame: *frame,
                pose,
                shape,
            });
        }
    }
    Ok(out)
}

/// A position-controlled hydraulic joint: tracks its target as fast as its speed and
/// acceleration limits allow, braking so as to stop on the target.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Actuator {
    /// Position (rad or m).
    pub pos: f64,
    /// Speed (rad/s or m/s).
    pub vel: f64,
}

impl Actuator {
    /// Advances the joint by `dt` seconds towards `target` (clamped to the limits).
    pub fn step(&mut self, target: f64, lim: &JointLimit, dt: f64) {
        let target = lim.clamp(target);
        let err = target - self.pos;
        // The fastest speed from which the joint can still stop on the target when
        // braking at the limit in steps of dt (v^2 / 2a + v dt / 2 = |err|), also no
        // faster than reaching it within this step.
        let half = 0.5 * lim.acceleration * dt;
        let stop_speed = (half * half + 2.0 * lim.acceleration * err.abs()).sqrt() - half;
        let desired = err.signum() * stop_speed.min(lim.velocity).min(err.abs() / dt);
        let dv = (desired - self.vel).clamp(-lim.acceleration * dt, lim.acceleration * dt);
        self.vel = (self.vel + dv).clamp(-lim.velocity, lim.velocity);
        self.pos += self.vel * dt;
        if self.pos <= lim.lower || self.pos >= lim.upper {
            self.pos = lim.clamp(self.pos);
            self.vel = 0.0;
        }
    }
}
