//! The QP's solution satisfies its constraints on random feasible states, checked
//! independently of the QP's own matrices: joint speeds through the crane's inverse
//! Jacobian, the swing by simulating the discretised model forward.

#![allow(clippy::print_stderr)]

use std::sync::Arc;

use crane_core::{DVec3, Scenario, Task};
use crane_mpc::kin::joint_speeds;
use crane_mpc::{MpcConfig, MpcQp, Plane, PlaneState, QpState, Reference, SolveStatus, SwingModel};
use crane_mpc::{direct_path, model::DiscretePlane};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Tolerance on the constraints: the solver's feasibility tolerance is 1e-7 on scaled
/// residuals; 1e-6 in rad/s, m/s and rad is well above it and far below any margin.
const TOL: f64 = 1e-6;

fn small_swing(rng: &mut ChaCha8Rng, amp: f64) -> PlaneState {
    PlaneState {
        rope_rad: rng.random_range(-amp..=amp),
        payload_rad: rng.random_range(-amp..=amp),
        rope_rate: rng.random_range(-amp..=amp),
        payload_rate: rng.random_range(-amp..=amp),
    }
}

#[test]
fn solutions_satisfy_joint_and_swing_constraints_on_random_states() {
    let mut rng = ChaCha8Rng::seed_from_u64(20240603);
    let mut speed_active = 0;
    let mut accel_active = 0;
    let mut swing_active = 0;
    let mut samples = 0;
    for name in ["loading_free", "unloading_free"] {
        let s = Arc::new(Scenario::by_name(name).expect("scenario"));
        let model = SwingModel::from_scenario(&s);
        let dt = s.limits.control_period_s;
        let disc: [DiscretePlane; 2] = [
            model.discretise(Plane::Along, dt),
            model.discretise(Plane::Across, dt),
        ];
        for (horizon, knots) in [(10, 10), (20, 8), (30, 8)] {
            let cfg = MpcConfig {
                horizon,
                knots,
                ..MpcConfig::default()
            };
            // A tight swing bound (1.5 deg) so that the cones bind on some states.
            let theta_max = 1.5f64.to_radians();
            let start = s.crane.ik(s.tip_for(s.payload.start), 0.0).joints;
            let mut qp = MpcQp::new(&s.crane, &model, dt, theta_max, &start, &cfg).expect("qp");
            let lims = s.crane.limits();
            let vmax = qp.speed_bounds();
            let amax = qp.accel_bounds();
            for _ in 0..40 {
                let task = Task::sample(Arc::clone(&s), rng.random_range(0..1000));
                let plan = direct_path(&task, &cfg.reference);
                let r = Reference::new(&s, &plan.waypoints, &cfg.reference).expect("reference");
                let t0 = rng.random_range(0.0..r.duration_s());
                // A tip near the reference, joints moving at up to 60 % of their limits.
                let tip = r.at(t0).pos
                    + DVec3::new(
                        rng.random_range(-0.3..0.3),
                        rng.random_range(-0.3..0.3),
                        rng.random_range(-0.2..0.2),
                    );
                let joints = s.crane.ik(tip, tip.y.atan2(tip.x)).joints;
                let tip = s.crane.tip(&joints);
                let joint_vel: [f64; 3] =
                    std::array::from_fn(|i| rng.random_range(-0.6..0.6) * lims[i].velocity);
                let tip_vel = crane_mpc::kin::tip_velocity(&s.crane, &joints, joint_vel);
                // Swing well inside the bound: some states still reach it (the free
                // response of a 0.5 deg, 0.5 deg/s swing grows to about 0.9 deg).
                let amp = 0.5f64.to_radians();
                let state = QpState {
                    tip_pos: tip,
                    tip_vel,
                    joints,
                    joint_vel,
                    prev_accel: DVec3::new(
                        rng.random_range(-0.3..0.3),
                        rng.random_range(-0.3..0.3),
                        rng.random_range(-0.3..0.3),
                    ),
                    along: small_swing(&mut rng, amp),
                    across: small_swing(&mut rng, amp),
                };
                let window: Vec<(DVec3, DVec3)> = (1..=horizon)
                    .map(|k| {
                        let p = r.at(t0 + dt * k as f64);
                        (p.pos, p.vel)
                    })
                    .collect();
                let poses: Vec<DVec3> = window.iter().map(|w| w.0).collect();
                let status = qp.solve(&state, &window, &poses);
                assert_eq!(
                    status,
                    SolveStatus::Solved,
                    "{name} N {horizon}: {status:?}"
                );
                samples += 1;

                // Joint speeds at the knots, accelerations over the knots' blocks.
                let mut prev_qd = joint_vel;
                let mut prev_k = 0;
                for &k in qp.knots() {
                    let q = s.crane.ik(poses[k - 1], joints.slew_rad).joints;
                    let qd = joint_speeds(&s.crane, &q, qp.velocity(k));
                    for i in 0..3 {
                        assert!(
                            qd[i].abs() <= vmax[i] + TOL,
                            "joint {i} speed {} > {}",
                            qd[i],
                            vmax[i]
                        );
                        let bound = amax[i] * dt * (k - prev_k) as f64;
                        let dq = qd[i] - prev_qd[i];
                        assert!(
                            dq.abs() <= bound + TOL,
                            "joint {i} speed change {dq} > {bound}"
                        );
                        speed_active += usize::from(qd[i].abs() > vmax[i] * 0.999);
                        accel_active += usize::from(dq.abs() > bound * 0.999);
                    }
                    prev_qd = qd;
                    prev_k = k;
                }
                // The swing, simulated step by step from the planned velocities.
                let frame = qp.frame();
                let mut x = [state.along.to_array(), state.across.to_array()];
                let mut v = frame.to_frame(tip_vel);
                let predicted = qp.predicted_rope_angles();
                for k in 1..=horizon {
                    let vn = frame.to_frame(qp.velocity(k));
                    for a in 0..2 {
                        x[a] = disc[a].step(x[a], (vn[a] - v[a]) / dt);
                        // The QP's own prediction is the same linear model.
                        assert!((predicted[k - 1][a] - x[a][0]).abs() < 1e-9);
                    }
                    v = vn;
                    if qp.knots().contains(&k) {
                        let theta = x[0][0].hypot(x[1][0]);
                        assert!(
                            theta <= theta_max + TOL,
                            "swing {theta} > {theta_max} at step {k}"
                        );
                        swing_active += usize::from(theta > theta_max * 0.999);
                    }
                }
            }
        }
    }
    eprintln!(
        "{samples} states: bounds active on joint speed {speed_active}, joint acceleration \
         {accel_active}, swing {swing_active} times"
    );
    // The test means something only if every kind of constraint bound somewhere.
    assert!(speed_active > 0 && accel_active > 0 && swing_active > 0);
}
