//! Swing-suppression MPC for the loader crane, and the plain tracker it is compared with.
//!
//! - [`direct_mpc`] / [`MpcController`]: a model-predictive controller that moves the
//!   boom tip along a reference and keeps the payload from swinging. Every control
//!   step it solves a quadratic program (with second-order cones for the swing limit)
//!   by clarabel: the solver is built once per episode and its data updated in place.
//! - [`tracker`] / [`Tracker`]: the same reference followed by a proportional tip
//!   controller, no swing suppression (the `direct-track` / `rrt-track` baseline).
//! - Both follow the plan given to [`crane_core::Controller::reset`] (`rrt-mpc`,
//!   `rrt-track`), or, given none, the operator's direct path ([`direct_path`]: up to
//!   a clearance over the truck, across, down), time-parameterised under the crane's
//!   joint limits ([`Reference`]).
//!
//! # The swing model
//! Units: m, s, rad; `g` = 9.81 m/s^2. In each vertical plane along a horizontal axis
//! of the payload frame (`Along` the timber column's axis, `Across` it), the load is a
//! planar two-body pendulum hanging from the boom tip, whose horizontal position
//! `x_t(t)` is imposed by the crane:
//! - body 1, the rope with the hook: a rigid rod from the tip to the sling joint under
//!   the hook, length `l1 = rope + 2 r_hook`; the rope a uniform rod (mass `m_r`), the
//!   hook a ball (mass `m_h`) at `rope + r_hook`; together mass `m1`, centre of mass
//!   `c1` below the tip, inertia `I1` about it. Its angle from the vertical `th1` is
//!   the rope angle that the environment reports (tip to hook). The rope's links are
//!   kept straight by the payload's weight: their own modes are over ten times faster;
//! - body 2, the payload, hanging from the sling joint with its centre
//!   `c2 = r_payload + sling` below it, mass `m2`, inertia `I2` about its centre: a
//!   solid cylinder's, about a transverse axis in the `Along` plane (the column pitches)
//!   and about its own axis in the `Across` plane (it rolls). Its angle `th2`.
//!
//! Horizontal positions: body 1's centre `x_t + c1 th1`, body 2's `x_t + l1 th1 + c2
//! th2`; heights `-c1 cos th1` and `-l1 cos th1 - c2 cos th2`. Lagrange's equations,
//! linearised about hanging straight (`sin th = th`, `cos th = 1 - th^2 / 2`):
//!
//! ```text
//! M th'' + K th = -h a_t,          a_t = x_t''
//! M = [[m1 c1^2 + I1 + m2 l1^2,  m2 l1 c2      ],
//!      [m2 l1 c2,                m2 c2^2 + I2  ]]
//! K = diag(g (m1 c1 + m2 l1), g m2 c2),      h = (m1 c1 + m2 l1, m2 c2)
//! ```
//!
//! Under a constant `a_t` both bodies tilt by `-a_t / g` (`K^-1 h = 1 / g`). A
//! vertical tip acceleration `a_z` replaces `g` by `g + a_z` in `K`; that term
//! multiplies the angles (`a_z th`), a product of small quantities, and is dropped in
//! the linear model: the vertical tip motion enters it as a double integrator with
//! its own tracking cost and limits, uncoupled from the swing. With the shipped
//! scenarios (3 m rope, 30 kg hook, 200 kg 5 m column on a 0.6 m sling) the periods
//! are 3.98 s and 0.61 s across (the simulation's free swing: 3.993 s), 4.43 s and
//! 2.79 s along: pitching the long column couples with the rope's swing, and the two
//! close modes beat, which one pendulum per axis could not predict.
//!
//! With the state `x = (th1, th2, th1', th2')`, `x' = A x + B a_t`, the tip
//! acceleration held constant over each control period `dt` (the actuators reach the
//! planned tip velocity at the period's end) gives the exact discretisation
//! `x+ = Ad x + Bd a_k` from `exp([[A, B], [0, 0]] dt)` ([`model::DiscretePlane`]).
//! The tip itself: `p+ = p + dt (v + v+) / 2`, `a_k = (v+ - v) / dt`.
//!
//! # The QP
//! See [`qp`]: the tip velocities at M knots of the N-step horizon are the decision
//! variables (linear in between); positions, accelerations and swing are affine in
//! them (condensed form). Cost over every step of the horizon: tracking error of
//! position and velocity, swing angle and rate of both bodies, acceleration and its
//! change; the last step's tracking and swing weights multiplied by `w_terminal`.
//! Constraints: joint speeds and accelerations within their limits at the predicted
//! poses (inverse Jacobian, [`kin`]), the rope's swing within `theta_max` (a
//! second-order cone per knot). A solve that is not `Solved` (inaccurate, infeasible,
//! limits, numerical trouble) falls back to decelerating every joint and is counted in
//! [`crane_core::ControllerStats::fallbacks`] and [`SolveCounts`].
//!
//! # From plan to actuators
//! The environment's joints are position-controlled: each tracks its target under
//! speed and acceleration limits, braking to stop on it. A target one step ahead of the
//! plan would make the tip lag; instead the controller simulates each joint's actuator
//! over the coming period ([`crane_core::Actuator`]) and picks the target that ends the
//! period at the planned joint speed ([`kin::target_for_speed`]), then sends the tip
//! of those joint targets. The plant then behaves as the double integrator of the model.

//! # Results (this 2-core shared machine)
//! `cargo test -p crane-mpc` (the 100-target campaign takes about 25 s, dev build or
//! release), test `lift_campaign`: on `loading_free` and `unloading_free`, seeds
//! 0..100, `direct-mpc` reaches 100/100 and 100/100, no fallback, largest swing 1.23
//! and 1.24 deg (theta_thr 20 deg), largest residual swing at arrival 0.49 and 0.46
//! deg. Against `direct-track` on the same targets: mean peak swing 1.21 vs 4.69 deg
//! (-74 %) and 1.23 vs 3.76 deg (-67 %); mean time to target 21.6 vs 21.1 s (+2.6 %)
//! and 22.1 vs 22.2 s (-0.7 %). On the fence scenes the direct path hits the fence,
//! as it should (test `direct_path_knows_only_the_truck`).
//!
//! `cargo bench -p crane-mpc --bench decision` times one decision (the whole `act`) in
//! closed loop per horizon, default 8 knots (5 to 8 solver iterations on average);
//! docs/benchmarks.md gives the current figures.
//! Deciding every step instead (knots = N) took 0.68 ms at N = 20 with a cone per step;
//! clarabel's equilibration and iterative refinement, on by default, doubled that.
//! Horizon and knots were chosen on 30 targets per scenario (time and peak swing
//! against `direct-track`, largest residual swing): N = 20: +7.6 % / -68 % / 0.33 deg
//! on `loading_free`, +3.2 % / -59 % / 0.82 deg on `unloading_free`; N = 30: +2.4 % /
//! -76 % / 0.49 deg and -0.8 % / -69 % / 0.27 deg; N = 40: +1.7 % / -80 % / 0.71 deg
//! and -0.8 % / -72 % / 0.41 deg. N = 30 (3 s, near the swing periods) keeps the
//! largest margin to the 1 deg residual bound. 6, 8 and 10 knots performed alike; 8
//! cost 0.17 ms and 10 0.28 ms per solve at N = 30 in isolation.

pub mod config;
pub mod estimate;
pub mod kin;
pub mod model;
mod mpc;
pub mod qp;
pub mod reference;
pub mod shaping;
pub mod topp;
mod track;

pub use config::{ConfigError, MpcConfig, ReferenceConfig, Timing, TrackConfig};
pub use model::{Plane, PlaneState, SwingModel};
pub use mpc::{MpcController, SolveCounts};
pub use qp::{MpcQp, QpState, SolveStatus};
pub use reference::{RefPoint, Reference, direct_path};
pub use shaping::{Shaper, ShaperKind};
pub use track::Tracker;

/// The MPC controller (`direct-mpc` without a plan, `rrt-mpc` with one).
pub fn direct_mpc(cfg: MpcConfig) -> Result<MpcController, ConfigError> {
    MpcController::new(cfg)
}

/// The plain tracker (`direct-track` without a plan, `rrt-track` with one).
pub fn tracker(cfg: TrackConfig) -> Result<Tracker, ConfigError> {
    Tracker::new(cfg)
}
