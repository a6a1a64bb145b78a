//! The swing estimator on the simulation (not its own model): under noise on the
//! observed swing it follows the true swing, and stays close even for a swing rate
//! observed without noise (which must not pin the angle to the model's integral).

use std::sync::Arc;

use crane_core::{Action, DVec3, FieldSet, Scenario, Task};
use crane_mpc::estimate::SwingFilter;
use crane_mpc::model::SwingModel;
use crane_sim::{Env, SimConfig};

/// The largest rope-angle errors (rad) of the estimate and of the measurement over a
/// lift and a traverse of 12 s, both planes.
fn errors(noise: &str) -> (f64, f64) {
    let file = Scenario::shipped_dir().join("unloading_free.toml");
    let s = Scenario::load_with(&file, &[FieldSet::parse(noise).expect("set")]).expect("scenario");
    let s = Arc::new(s);
    let model = SwingModel::from_scenario(&s);
    let mut filter = SwingFilter::for_scenario(&s, &model, 0.05).expect("a noisy swing");
    let mut e = Env::new(Task::sample(Arc::clone(&s), 9000), SimConfig::default()).expect("env");
    let dt = s.limits.control_period_s;
    let mut prev_vel = DVec3::ZERO;
    let (mut est_err, mut meas_err) = (0.0f64, 0.0f64);
    for k in 0..120 {
        let obs = e.observe();
        let truth = model.observe(e.state());
        let measured = model.observe(&obs);
        let accel = (obs.tip_vel - prev_vel) / dt;
        prev_vel = obs.tip_vel;
        let est = filter.update(accel, measured);
        if k > 10 {
            for i in 0..2 {
                est_err = est_err.max((est[i].rope_rad - truth[i].rope_rad).abs());
                meas_err = meas_err.max((measured[i].rope_rad - truth[i].rope_rad).abs());
            }
        }
        let d = if k < 30 {
            DVec3::new(0.0, 0.0, 0.05)
        } else {
            DVec3::new(0.0, -0.1, 0.0)
        };
        let st = e.step(Action::TipDelta(d));
        assert!(st.terminated.is_none(), "{:?}", st.terminated);
    }
    (est_err, meas_err)
}

#[test]
fn the_estimate_follows_the_true_swing() {
    let (est, meas) = errors("noise.swing_rad=0.001");
    assert!(
        est < 0.003,
        "estimate off by up to {est} rad (measurement {meas})"
    );
    let (est, meas) = errors("noise.swing_rad=0.01");
    assert!(
        est < meas,
        "estimate off by up to {est} rad, measurement {meas}"
    );
}
