//! The condensed MPC quadratic program and its clarabel solver.
//!
//! Decision variables: the tip velocity at the ends of M "knot" steps of the N-step
//! horizon (`knot_steps`: step 1 always, then quadratically spaced to step N; M = N
//! decides every step), per axis of the MPC frame (along and across the payload's long
//! axis, and up): `x = [v_along(knots), v_across(knots), v_up(knots)]`, `3 M`
//! variables; the velocities between knots are interpolated linearly (move blocking).
//! The tip acceleration over step k is `(v_(k+1) - v_k) / dt`, held constant over the step, so
//! the predicted tip positions and the swing states are affine in `x` and the initial
//! state (the dynamics are eliminated: the "condensed" form). The matrices that depend
//! only on the model and the weights (the Hessian `P`, the swing rows of `A`) are built
//! once; each decision updates `q` (state and reference), `b` (state and limits) and the
//! joint-limit rows of `A` (the inverse Jacobian along the predicted path), keeping
//! every sparsity pattern.
//!
//! Constraints (rows of `A x + s = b`):
//! - `12 M` nonnegative rows: `|J_j^-1 v_j|_i <= f_v qd_max_i` (joint speeds at knot
//!   j) and `|J_j^-1 v_j - J_(j-1)^-1 v_(j-1)|_i <= f_a qdd_max_i dt s_j` (joint
//!   accelerations over the `s_j` steps of knot j's block, `J_0^-1 v_0` being the
//!   measured joint speeds), for every knot and joint; velocities interpolate linearly
//!   between knots, so their extremes are at the knots;
//! - `M` second-order cones `(theta_max, th_along_k, th_across_k)`: the rope's swing
//!   angle within `theta_max` at every knot step `k`.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use crane_core::{CraneSpec, DVec3, JointPos};

use crate::config::MpcConfig;
use crate::kin::inverse_jacobian;
use crate::model::{DiscretePlane, Plane, PlaneState, SwingModel};

/// How a solve of the QP ended, from clarabel's status.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SolveStatus {
    /// Solved to the configured tolerance: the plan is used.
    Solved,
    /// Solved only to clarabel's reduced tolerance (`AlmostSolved`).
    Inaccurate,
    /// The constraint set is infeasible (primal infeasible, also to reduced accuracy).
    Infeasible,
    /// The cost is unbounded below (dual infeasible): a modelling error.
    Unbounded,
    /// The iteration limit was reached.
    IterationLimit,
    /// The time limit was reached.
    TimeLimit,
    /// A numerical error or insufficient progress stopped the solver.
    NumericalError,
    /// The solver did not run, was stopped, or returned non-finite values.
    NotSolved,
    /// Updating the solver's data failed (a pattern mismatch: a bug).
    UpdateFailed,
}

impl SolveStatus {
    fn from_clarabel(s: SolverStatus) -> SolveStatus {
        match s {
            SolverStatus::Solved => SolveStatus::Solved,
            SolverStatus::AlmostSolved => SolveStatus::Inaccurate,
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                SolveStatus::Infeasible
            }
            SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible => {
                SolveStatus::Unbounded
            }
            SolverStatus::MaxIterations => SolveStatus::IterationLimit,
            SolverStatus::MaxTime => SolveStatus::TimeLimit,
            SolverStatus::NumericalError | SolverStatus::InsufficientProgress => {
                SolveStatus::NumericalError
            }
            SolverStatus::Unsolved | SolverStatus::CallbackTerminated => SolveStatus::NotSolved,
        }
    }

    /// Whether the plan may be used.
    pub fn is_ok(self) -> bool {
        self == SolveStatus::Solved
    }
}

/// Why the QP could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum QpError {
    /// clarabel rejected the problem or the settings.
    #[error("clarabel: {0}")]
    Solver(String),
}

/// The state a decision starts from (world frame).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct QpState {
    /// Boom tip position (m).
    pub tip_pos: DVec3,
    /// Boom tip velocity (m/s).
    pub tip_vel: DVec3,
    /// Joint positions.
    pub joints: JointPos,
    /// Joint speeds `[slew rad/s, luff rad/s, boom m/s]`.
    pub joint_vel: [f64; 3],
    /// Tip acceleration over the last control step (m/s^2), for the jerk cost.
    pub prev_accel: DVec3,
    /// Swing along the payload's long axis.
    pub along: PlaneState,
    /// Swing across the payload's long axis.
    pub across: PlaneState,
}

/// A small dense row-major matrix.
#[derive(Debug, Clone, PartialEq)]
struct Mat {
    rows: usize,
    cols: usize,
    data: Vec<f64>,
}

impl Mat {
    fn zeros(rows: usize, cols: usize) -> Mat {
        Mat {
            rows,
            cols,
            data: vec![0.0; rows * cols],
        }
    }

    fn at(&self, r: usize, c: usize) -> f64 {
        self.data[r * self.cols + c]
    }

    fn set(&mut self, r: usize, c: usize, v: f64) {
        self.data[r * self.cols + c] = v;
    }

    /// `out = self * x`.
    fn mul_vec(&self, x: &[f64], out: &mut [f64]) {
        for (r, o) in out.iter_mut().enumerate().take(self.rows) {
            let row = &self.data[r * self.cols..(r + 1) * self.cols];
            *o = row.iter().zip(x).map(|(a, b)| a * b).sum();
        }
    }

    /// `out += self * x`.
    fn mul_vec_add(&self, x: &[f64], out: &mut [f64]) {
        for (r, o) in out.iter_mut().enumerate().take(self.rows) {
            let row = &self.data[r * self.cols..(r + 1) * self.cols];
            *o += row.iter().zip(x).map(|(a, b)| a * b).sum::<f64>();
        }
    }
}

/// Index of each quantity in an axis's response.
const POS: usize = 0;
const VEL: usize = 1;
const ACC: usize = 2;
const JERK: usize = 3;
const ROPE: usize = 4;
const PAYLOAD: usize = 5;
const ROPE_RATE: usize = 6;
const PAYLOAD_RATE: usize = 7;
const OUTPUTS: usize = 8;

/// Initial-state layout of an axis: `[p0, v0, a_prev, rope, payload, rope rate,
/// payload rate]` (the last four only for the horizontal axes).
const NS: usize = 7;

/// The predicted trajectory of one axis over the horizon, every output per step.
fn simulate_axis(
    plane: Option<&DiscretePlane>,
    dt: f64,
    s0: &[f64; NS],
    v: &[f64],
    out: &mut [Vec<f64>; OUTPUTS],
) {
    let (mut p, mut vel, mut a_prev) = (s0[0], s0[1], s0[2]);
    let mut x = [s0[3], s0[4], s0[5], s0[6]];
    for (k, &v_next) in v.iter().enumerate() {
        let a = (v_next - vel) / dt;
        p += dt * 0.5 * (vel + v_next);
        if let Some(pl) = plane {
            x = pl.step(x, a);
        }
        out[POS][k] = p;
        out[VEL][k] = v_next;
        out[ACC][k] = a;
        out[JERK][k] = a - a_prev;
        out[ROPE][k] = x[0];
        out[PAYLOAD][k] = x[1];
        out[ROPE_RATE][k] = x[2];
        out[PAYLOAD_RATE][k] = x[3];
        vel = v_next;
        a_prev = a;
    }
}

/// The condensed matrices of one axis.
#[derive(Debug, Clone)]
struct AxisQp {
    /// Response of each output to the decision variables (N x M).
    g: Vec<Mat>,
    /// Response of each output to the initial state (N x NS).
    f: Vec<Mat>,
    /// Cost gradient from the initial state (M x NS).
    q_state: Mat,
    /// Cost gradient from the reference positions (M x N).
    q_ref_pos: Mat,
    /// Cost gradient from the reference velocities (M x N).
    q_ref_vel: Mat,
    /// Hessian block (M x M).
    hess: Mat,
}

impl AxisQp {
    /// `interp` (N x M) maps the knot velocities to the velocities at every step.
    fn new(plane: Option<&DiscretePlane>, dt: f64, interp: &Mat, cfg: &MpcConfig) -> AxisQp {
        let n = interp.rows;
        let nk = interp.cols;
        let mut out: [Vec<f64>; OUTPUTS] = std::array::from_fn(|_| vec![0.0; n]);
        let mut g: Vec<Mat> = (0..OUTPUTS).map(|_| Mat::zeros(n, nk)).collect();
        let mut f: Vec<Mat> = (0..OUTPUTS).map(|_| Mat::zeros(n, NS)).collect();
        let mut v = vec![0.0; n];
        for j in 0..nk {
            for (k, vk) in v.iter_mut().enumerate() {
                *vk = interp.at(k, j);
            }
            simulate_axis(plane, dt, &[0.0; NS], &v, &mut out);
            for (gm, o) in g.iter_mut().zip(&out) {
                for (k, x) in o.iter().enumerate() {
                    gm.set(k, j, *x);
                }
            }
        }
        v.fill(0.0);
        for i in 0..NS {
            let mut s0 = [0.0; NS];
            s0[i] = 1.0;
            simulate_axis(plane, dt, &s0, &v, &mut out);
            for (fm, o) in f.iter_mut().zip(&out) {
                for (k, x) in o.iter().enumerate() {
                    fm.set(k, i, *x);
                }
            }
        }
        // Per-output, per-step weights.
        let swing = plane.is_some();
        let weight = |o: usize, k: usize| -> f64 {
            let term = if k + 1 == n { cfg.w_terminal } else { 1.0 };
            match o {
                POS => cfg.w_position * term,
                VEL => cfg.w_velocity * term,
                ACC => cfg.w_accel,
                JERK => cfg.w_jerk,
                ROPE | PAYLOAD if swing => cfg.w_swing * term,
                ROPE_RATE | PAYLOAD_RATE if swing => cfg.w_swing_rate * term,
                _ => 0.0,
            }
        };
        // Cost sum_o sum_k w (G x + F s0 - r)^2 = x' P x / 2 + q' x + const with
        // P = 2 G' W G, q = 2 G' W (F s0 - r).
        let mut hess = Mat::zeros(nk, nk);
        let mut q_state = Mat::zeros(nk, NS);
        let mut q_ref_pos = Mat::zeros(nk, n);
        let mut q_ref_vel = Mat::zeros(nk, n);
        for o in 0..OUTPUTS {
            for k in 0..n {
                let w = weight(o, k);
                if w == 0.0 {
                    continue;
                }
                for i in 0..nk {
                    let gi = g[o].at(k, i);
                    if gi == 0.0 {
                        continue;
                    }
                    for j in 0..nk {
                        let v = hess.at(i, j) + 2.0 * w * gi * g[o].at(k, j);
                        hess.set(i, j, v);
                    }
                    for s in 0..NS {
                        let v = q_state.at(i, s) + 2.0 * w * gi * f[o].at(k, s);
                        q_state.set(i, s, v);
                    }
                    if o == POS {
                        q_ref_pos.set(i, k, q_ref_pos.at(i, k) - 2.0 * w * gi);
                    }
                    if o == VEL {
                        q_ref_vel.set(i, k, q_ref_vel.at(i, k) - 2.0 * w * gi);
                    }
                }
            }
        }
        AxisQp {
            g,
            f,
            q_state,
            q_ref_pos,
            q_ref_vel,
            hess,
        }
    }
}

/// Where each nonzero of `A` comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Src {
    /// `sign * Jinv[step][joint][axis]`.
    Joint {
        step: usize,
        joint: usize,
        axis: usize,
        sign: f64,
    },
    /// A fixed value (the swing rows).
    Const(f64),
}

/// Rotation between the world frame and the MPC frame (along, across, up).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    cos: f64,
    sin: f64,
}

impl Frame {
    /// The frame whose first axis has heading `yaw_rad`.
    pub fn new(yaw_rad: f64) -> Frame {
        let (sin, cos) = yaw_rad.sin_cos();
        Frame { cos, sin }
    }

    /// World vector into the frame.
    pub fn to_frame(&self, v: DVec3) -> [f64; 3] {
        [
            self.cos * v.x + self.sin * v.y,
            -self.sin * v.x + self.cos * v.y,
            v.z,
        ]
    }

    /// Frame vector into the world.
    pub fn to_world(&self, v: [f64; 3]) -> DVec3 {
        DVec3::new(
            self.cos * v[0] - self.sin * v[1],
            self.sin * v[0] + self.cos * v[1],
            v[2],
        )
    }
}

/// The steps (1-based) at which the velocities are decided: `knots` of them from step 1
/// to step `n`, spaced quadratically (dense at the start of the horizon).
pub fn knot_steps(n: usize, knots: usize) -> Vec<usize> {
    let m = knots.clamp(1, n);
    let mut out = Vec::with_capacity(m);
    let mut last = 0;
    for i in 1..=m {
        let ideal = (n as f64 * (i as f64 / m as f64).powi(2)).round() as usize;
        // Strictly increasing, leaving room for the knots still to come.
        let k = ideal.max(last + 1).min(n - (m - i));
        out.push(k);
        last = k;
    }
    out
}

/// Linear interpolation of the step velocities (N) from the knot velocities (M).
fn interpolation(n: usize, knots: &[usize]) -> Mat {
    let mut t = Mat::zeros(n, knots.len());
    let mut prev_step = 0;
    for (j, &kj) in knots.iter().enumerate() {
        for k in (prev_step + 1)..=kj {
            let w = (k - prev_step) as f64 / (kj - prev_step) as f64;
            t.set(k - 1, j, w);
            if j > 0 {
                t.set(k - 1, j - 1, 1.0 - w);
            }
        }
        prev_step = kj;
    }
    t
}

/// The MPC's QP for one scenario: built once, then updated and solved every decision.
pub struct MpcQp {
    n: usize,
    knots: Vec<usize>,
    /// Steps (0-based) with a swing cone.
    cone_steps: Vec<usize>,
    interp: Mat,
    dt: f64,
    frame: Frame,
    crane: CraneSpec,
    speed_max: [f64; 3],
    accel_step_max: [f64; 3],
    theta_max_rad: f64,
    axes: [AxisQp; 3],
    solver: DefaultSolver<f64>,
    a_src: Vec<Src>,
    a_values: Vec<f64>,
    q: Vec<f64>,
    b: Vec<f64>,
    /// Inverse Jacobian rows in the MPC frame, per knot.
    jinv: Vec<[[f64; 3]; 3]>,
    /// Per-axis initial state of the current decision.
    s0: [[f64; NS]; 3],
    /// Decided knot velocities (MPC frame), per axis.
    sol: [Vec<f64>; 3],
    /// Scratch of length N.
    scratch: [Vec<f64>; 2],
    status: SolveStatus,
    iterations: u32,
}

impl std::fmt::Debug for MpcQp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MpcQp")
            .field("horizon", &self.n)
            .field("knots", &self.knots)
            .field("variables", &(3 * self.knots.len()))
            .field("rows", &self.b.len())
            .field("status", &self.status)
            .finish()
    }
}

impl MpcQp {
    /// Builds the QP and its solver for `model`'s payload on `crane`, control period
    /// `dt_s`, the swing limit `theta_max_rad`, with the joints at `joints` (the first
    /// linearisation point of the joint-limit rows).
    pub fn new(
        crane: &CraneSpec,
        model: &SwingModel,
        dt_s: f64,
        theta_max_rad: f64,
        joints: &JointPos,
        cfg: &MpcConfig,
    ) -> Result<MpcQp, QpError> {
        let n = cfg.horizon;
        let knots = knot_steps(n, cfg.knots);
        let nk = knots.len();
        let interp = interpolation(n, &knots);
        let along = model.discretise(Plane::Along, dt_s);
        let across = model.discretise(Plane::Across, dt_s);
        let axes = [
            AxisQp::new(Some(&along), dt_s, &interp, cfg),
            AxisQp::new(Some(&across), dt_s, &interp, cfg),
            AxisQp::new(None, dt_s, &interp, cfg),
        ];
        let nv = 3 * nk;
        let col = |axis: usize, j: usize| axis * nk + j; // j: 0-based knot
        // P: block diagonal, upper triangle, column by column.
        let mut colptr = vec![0usize];
        let mut rowval = Vec::new();
        let mut nzval = Vec::new();
        for (a, ax) in axes.iter().enumerate() {
            for j in 0..nk {
                for i in 0..=j {
                    rowval.push(col(a, i));
                    nzval.push(0.5 * (ax.hess.at(i, j) + ax.hess.at(j, i)));
                }
                colptr.push(rowval.len());
            }
        }
        let p = CscMatrix::new(nv, nv, colptr, rowval, nzval);

        // A: triplets (row, col, source), then CSC.
        let n_lin = 12 * nk;
        // The swing cones at the knot steps: a cone row is dense in the knots before it
        // and dominates the factorisation; at every step they cost 30 % more time.
        let cone_steps: Vec<usize> = knots.iter().map(|k| k - 1).collect();
        let m = n_lin + 3 * cone_steps.len();
        let mut trip: Vec<(usize, usize, Src)> = Vec::new();
        for j in 0..nk {
            for i in 0..3 {
                for (s, sign) in [(0, 1.0), (1, -1.0)] {
                    let r_vel = (j * 3 + i) * 2 + s;
                    let r_acc = 6 * nk + (j * 3 + i) * 2 + s;
                    for axis in 0..3 {
                        let cur = Src::Joint {
                            step: j,
                            joint: i,
                            axis,
                            sign,
                        };
                        trip.push((r_vel, col(axis, j), cur));
                        trip.push((r_acc, col(axis, j), cur));
                        if j > 0 {
                            let prev = Src::Joint {
                                step: j - 1,
                                joint: i,
                                axis,
                                sign: -sign,
                            };
                            trip.push((r_acc, col(axis, j - 1), prev));
                        }
                    }
                }
            }
        }
        // Swing cone rows: s = b - A x = (theta_max, rope_along_k, rope_across_k); the
        // rope angle at step k depends on the knots whose blocks start before it.
        for (c, &k) in cone_steps.iter().enumerate() {
            for (axis, ax) in axes.iter().enumerate().take(2) {
                let r = n_lin + 3 * c + 1 + axis;
                let mut block_start = 0;
                for (j, &kj) in knots.iter().enumerate() {
                    if block_start <= k {
                        trip.push((r, col(axis, j), Src::Const(-ax.g[ROPE].at(k, j))));
                    }
                    block_start = kj;
                }
            }
        }
        trip.sort_by_key(|t| (t.1, t.0));
        let mut colptr = vec![0usize; nv + 1];
        let mut rowval = Vec::with_capacity(trip.len());
        let mut a_src = Vec::with_capacity(trip.len());
        for (r, c, src) in &trip {
            colptr[c + 1] += 1;
            rowval.push(*r);
            a_src.push(*src);
        }
        for c in 0..nv {
            colptr[c + 1] += colptr[c];
        }
        let lims = crane.limits();
        let speed_max = lims.map(|l| cfg.speed_fraction * l.velocity);
        let accel_step_max = lims.map(|l| cfg.accel_fraction * l.acceleration * dt_s);
        let frame = Frame::new(model.yaw_rad);
        let j0 = frame_rows(crane, joints, &frame);
        let jinv = vec![j0; nk];
        let a_values = fill_a(&a_src, &jinv);
        let a = CscMatrix::new(m, nv, colptr, rowval, a_values.clone());

        let mut b = vec![0.0; m];
        fill_limit_rows(&mut b, &knots, &speed_max, &accel_step_max, &[0.0; 3]);
        for c in 0..cone_steps.len() {
            b[n_lin + 3 * c] = theta_max_rad;
        }
        let q = vec![0.0; nv];
        let mut cones = vec![SupportedConeT::NonnegativeConeT(n_lin)];
        cones.extend(
            cone_steps
                .iter()
                .map(|_| SupportedConeT::SecondOrderConeT(3)),
        );
        let settings = settings(cfg)?;
        let solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings)
            .map_err(|e| QpError::Solver(e.to_string()))?;
        Ok(MpcQp {
            n,
            knots,
            cone_steps,
            interp,
            dt: dt_s,
            frame,
            crane: crane.clone(),
            speed_max,
            accel_step_max,
            theta_max_rad,
            axes,
            solver,
            a_src,
            a_values,
            q,
            b,
            jinv,
            s0: [[0.0; NS]; 3],
            sol: std::array::from_fn(|_| vec![0.0; nk]),
            scratch: [vec![0.0; n], vec![0.0; n]],
            status: SolveStatus::NotSolved,
            iterations: 0,
        })
    }

    /// The horizon N.
    pub fn horizon(&self) -> usize {
        self.n
    }

    /// The steps (1-based) whose velocities are decision variables.
    pub fn knots(&self) -> &[usize] {
        &self.knots
    }

    /// Decision variables (3 per knot) and constraint rows of the QP.
    pub fn size(&self) -> (usize, usize) {
        (3 * self.knots.len(), self.b.len())
    }

    /// The MPC frame.
    pub fn frame(&self) -> Frame {
        self.frame
    }

    /// The swing-angle bound of the cone constraints (rad).
    pub fn theta_max_rad(&self) -> f64 {
        self.theta_max_rad
    }

    /// Joint speed bounds of the constraints `[slew rad/s, luff rad/s, boom m/s]`.
    pub fn speed_bounds(&self) -> [f64; 3] {
        self.speed_max
    }

    /// Joint acceleration bounds of the constraints (per s^2, as above).
    pub fn accel_bounds(&self) -> [f64; 3] {
        self.accel_step_max.map(|x| x / self.dt)
    }

    /// Updates the QP for a decision from `state` tracking `reference` (tip positions
    /// and velocities at the ends of the next N steps, world frame), with the joint-limit
    /// rows linearised at the tip positions `poses` (N of them, those at the knots are
    /// used), and solves it.
    ///
    /// A wrong length of `reference` or `poses` is reported as `NotSolved`.
    pub fn solve(
        &mut self,
        state: &QpState,
        reference: &[(DVec3, DVec3)],
        poses: &[DVec3],
    ) -> SolveStatus {
        let n = self.n;
        let nk = self.knots.len();
        if reference.len() != n || poses.len() != n {
            self.status = SolveStatus::NotSolved;
            return self.status;
        }
        // Initial states per axis.
        let p0 = self.frame.to_frame(state.tip_pos);
        let v0 = self.frame.to_frame(state.tip_vel);
        let a0 = self.frame.to_frame(state.prev_accel);
        let sw = [state.along.to_array(), state.across.to_array(), [0.0; 4]];
        for a in 0..3 {
            self.s0[a] = [p0[a], v0[a], a0[a], sw[a][0], sw[a][1], sw[a][2], sw[a][3]];
        }
        // q: gradient from the state and the reference.
        let [rp, rv] = &mut self.scratch;
        for (a, ax) in self.axes.iter().enumerate() {
            for (k, (pos, vel)) in reference.iter().enumerate() {
                rp[k] = self.frame.to_frame(*pos)[a];
                rv[k] = self.frame.to_frame(*vel)[a];
            }
            let q = &mut self.q[a * nk..(a + 1) * nk];
            ax.q_state.mul_vec(&self.s0[a], q);
            ax.q_ref_pos.mul_vec_add(rp, q);
            ax.q_ref_vel.mul_vec_add(rv, q);
        }
        // A: joint rows at the knots' predicted poses.
        let slew = state.joints.slew_rad;
        for (j, &kj) in self.knots.iter().enumerate() {
            let q = self.crane.ik(poses[kj - 1], slew).joints;
            self.jinv[j] = frame_rows(&self.crane, &q, &self.frame);
        }
        for (v, src) in self.a_values.iter_mut().zip(&self.a_src) {
            *v = src_value(src, &self.jinv);
        }
        // b: limits, measured joint speeds, and the swing's free response.
        fill_limit_rows(
            &mut self.b,
            &self.knots,
            &self.speed_max,
            &self.accel_step_max,
            &state.joint_vel,
        );
        let n_lin = 12 * nk;
        let free = &mut self.scratch[0];
        for a in 0..2 {
            self.axes[a].f[ROPE].mul_vec(&self.s0[a], free);
            for (c, &k) in self.cone_steps.iter().enumerate() {
                self.b[n_lin + 3 * c + 1 + a] = free[k];
                self.b[n_lin + 3 * c] = self.theta_max_rad;
            }
        }
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        if !(finite(&self.q) && finite(&self.b) && finite(&self.a_values)) {
            // A non-finite observation (a diverging simulation): nothing to solve.
            self.status = SolveStatus::NotSolved;
            return self.status;
        }
        let updated = self
            .solver
            .update_q(&self.q)
            .and_then(|_| self.solver.update_b(&self.b))
            .and_then(|_| self.solver.update_A(&self.a_values));
        if updated.is_err() {
            self.status = SolveStatus::UpdateFailed;
            return self.status;
        }
        self.solver.solve();
        let sol = &self.solver.solution;
        self.iterations = sol.iterations;
        let mut status = SolveStatus::from_clarabel(sol.status);
        if status.is_ok() && !sol.x.iter().all(|x| x.is_finite()) {
            status = SolveStatus::NotSolved;
        }
        if status.is_ok() {
            for a in 0..3 {
                self.sol[a].copy_from_slice(&sol.x[a * nk..(a + 1) * nk]);
            }
        }
        self.status = status;
        status
    }

    /// Status of the last solve.
    pub fn status(&self) -> SolveStatus {
        self.status
    }

    /// Interior-point iterations of the last solve.
    pub fn iterations(&self) -> u32 {
        self.iterations
    }

    /// The planned tip velocity at the end of step `k` (1-based, world frame, m/s) of
    /// the last successful solve.
    pub fn velocity(&self, k: usize) -> DVec3 {
        let i = k.clamp(1, self.n) - 1;
        let mut v = [0.0; 3];
        for (a, va) in v.iter_mut().enumerate() {
            *va = (0..self.knots.len())
                .map(|j| self.interp.at(i, j) * self.sol[a][j])
                .sum();
        }
        self.frame.to_world(v)
    }

    /// The predicted tip positions at the ends of steps 1..=N of the last successful
    /// solve (world frame, m).
    pub fn predicted_positions(&self) -> Vec<DVec3> {
        let per_axis: Vec<Vec<f64>> = (0..3).map(|a| self.predicted(a, POS)).collect();
        (0..self.n)
            .map(|k| {
                self.frame
                    .to_world([per_axis[0][k], per_axis[1][k], per_axis[2][k]])
            })
            .collect()
    }

    /// The predicted rope angles `[along, across]` at the ends of steps 1..=N of the
    /// last successful solve (rad).
    pub fn predicted_rope_angles(&self) -> Vec<[f64; 2]> {
        let along = self.predicted(0, ROPE);
        let across = self.predicted(1, ROPE);
        along.into_iter().zip(across).map(|(a, b)| [a, b]).collect()
    }

    fn predicted(&self, axis: usize, output: usize) -> Vec<f64> {
        let mut out = vec![0.0; self.n];
        self.axes[axis].g[output].mul_vec(&self.sol[axis], &mut out);
        self.axes[axis].f[output].mul_vec_add(&self.s0[axis], &mut out);
        out
    }
}

fn settings(cfg: &MpcConfig) -> Result<DefaultSettings<f64>, QpError> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .max_iter(cfg.max_iter)
        .tol_gap_abs(cfg.tolerance)
        .tol_gap_rel(cfg.tolerance)
        .tol_feas(cfg.tolerance)
        // Equilibration and iterative refinement are off. On this QP (N = 20, 10 knots)
        // equilibration takes clarabel 16 iterations instead of 9 (its scaling is fixed
        // at build time while the joint rows change every decision), and iterative
        // refinement costs 40 % more time without changing a status.
        .equilibrate_enable(false)
        .iterative_refinement_enable(false)
        .build()
        .map_err(|e| QpError::Solver(e.to_string()))
}

/// Inverse Jacobian rows at `q` expressed for velocities in `frame`.
fn frame_rows(crane: &CraneSpec, q: &JointPos, frame: &Frame) -> [[f64; 3]; 3] {
    let rows = inverse_jacobian(crane, q);
    // v_world = R v_frame, so row_frame = row_world R.
    rows.map(|r| {
        [
            r.x * frame.cos + r.y * frame.sin,
            -r.x * frame.sin + r.y * frame.cos,
            r.z,
        ]
    })
}

fn src_value(src: &Src, jinv: &[[[f64; 3]; 3]]) -> f64 {
    match *src {
        Src::Joint {
            step,
            joint,
            axis,
            sign,
        } => sign * jinv[step][joint][axis],
        Src::Const(v) => v,
    }
}

fn fill_a(src: &[Src], jinv: &[[[f64; 3]; 3]]) -> Vec<f64> {
    src.iter().map(|s| src_value(s, jinv)).collect()
}

/// The right-hand sides of the joint speed and acceleration rows: per knot, speed
/// bounds, and acceleration bounds over the knot's block (the first block's from the
/// measured joint speeds).
fn fill_limit_rows(
    b: &mut [f64],
    knots: &[usize],
    speed_max: &[f64; 3],
    accel_step_max: &[f64; 3],
    joint_vel: &[f64; 3],
) {
    let nk = knots.len();
    let mut prev = 0;
    for (j, &kj) in knots.iter().enumerate() {
        let steps = (kj - prev) as f64;
        prev = kj;
        for i in 0..3 {
            let r = (j * 3 + i) * 2;
            b[r] = speed_max[i];
            b[r + 1] = speed_max[i];
            let ra = 6 * nk + r;
            let lim = accel_step_max[i] * steps;
            let (up, down) = if j == 0 {
                (lim + joint_vel[i], lim - joint_vel[i])
            } else {
                (lim, lim)
            };
            b[ra] = up;
            b[ra + 1] = down;
        }
    }
}
