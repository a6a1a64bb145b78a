//! Plain types shared by the crane simulation and every planner.
//!
//! `crane-core` holds what all parts of the toolkit agree on and nothing that steps
//! physics, learns or solves: the validated [`Scenario`] (read from TOML), the crane's
//! kinematics read from a URDF ([`CraneSpec`]), the static world as parry shapes
//! ([`StaticScene`], the one definition of obstacle geometry that the simulation and
//! the planners both use), and the episode vocabulary ([`Task`], [`Action`],
//! [`Observation`], [`Outcome`]).
//!
//! Frame and units everywhere: metres, seconds, radians unless a name says `_deg`;
//! world frame z up, x forward along the truck, the crane's slew axis at x = y = 0.

pub mod bound;
pub mod cells;
pub mod crane;
pub mod disturbance;
pub mod episode;
pub mod error;
pub mod family;
pub mod geometry;
pub mod overrides;
pub mod planning;
pub mod scenario;

pub use bound::{
    TimeBound, joint_min_time, placement_time_lower_bound, set_down_time_lower_bound,
    time_reference, transport_time_lower_bound,
};
pub use crane::{Actuator, CraneSpec, IkSolution, JointLimit, JointPos, LinkFrame};
pub use disturbance::Disturbances;
pub use episode::{Action, Observation, Outcome, PAPER_OBS_LEN, SwingState, Task};
pub use error::{CraneError, OverrideError, ScenarioError};
pub use family::{DrawError, Family, FamilyError, PayloadPlace};
pub use geometry::{SceneItem, SceneKind, StaticScene};
pub use glamx::{DQuat, DVec3};
pub use overrides::FieldSet;
pub use planning::{Budget, Controller, ControllerStats, CtrlError, PathPlanner, Plan, PlanError};
pub use scenario::{
    Ending, LidarSees, LidarSpec, Limits, PayloadSpec, Rest, RewardSpec, RopeSpec, Scenario,
    StartSurface, SuccessSpec, Support, TargetRegion, TaskKind,
};
