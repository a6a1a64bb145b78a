//! The MPC's swing estimator: a Kalman filter per swing plane on the controller's own
//! linear two-body pendulum ([`DiscretePlane`]), driven by the tip acceleration the MPC
//! commanded and corrected by the observed swing. It runs when the scenario's `[noise]`
//! makes the swing or the payload's state noisy; the measurement noise is that section
//! (the sensors' data sheet), the process noise a white angular acceleration of
//! `estimator_accel_std` on each angle, which also absorbs what the linear model leaves
//! out (the rope's stretch, the payload's roll, the actuators' lag).

// 4x4 matrix algebra reads as its formulas with explicit indices.
#![allow(clippy::needless_range_loop)]

use crane_core::disturbance::NoiseSpec;
use crane_core::{DVec3, Scenario};

use crate::model::{DiscretePlane, Plane, PlaneState, SwingModel};

type M4 = [[f64; 4]; 4];

/// The filter of one swing plane: state `[rope, payload, rope rate, payload rate]`.
#[derive(Debug, Clone)]
struct PlaneFilter {
    model: DiscretePlane,
    x: [f64; 4],
    p: M4,
    q: M4,
    r: [f64; 4],
}

impl PlaneFilter {
    fn new(model: DiscretePlane, accel_std: f64, r: [f64; 4]) -> PlaneFilter {
        let dt = model.dt_s;
        let qa = accel_std * accel_std;
        let mut q = [[0.0; 4]; 4];
        for i in 0..2 {
            q[i][i] = qa * dt.powi(4) / 4.0;
            q[i][i + 2] = qa * dt.powi(3) / 2.0;
            q[i + 2][i] = q[i][i + 2];
            q[i + 2][i + 2] = qa * dt * dt;
        }
        PlaneFilter {
            model,
            x: [0.0; 4],
            p: [[0.0; 4]; 4],
            q,
            r,
        }
    }

    fn start(&mut self, z: [f64; 4]) {
        self.x = z;
        self.p = [[0.0; 4]; 4];
        for i in 0..4 {
            self.p[i][i] = self.r[i];
        }
    }

    /// Predicts one period under tip acceleration `a`, then corrects with `z`.
    fn advance(&mut self, a: f64, z: [f64; 4]) -> [f64; 4] {
        let ad = &self.model.ad;
        self.x = self.model.step(self.x, a);
        let ap = mul(ad, &self.p);
        let mut p = mul_t(&ap, ad);
        for i in 0..4 {
            for j in 0..4 {
                p[i][j] += self.q[i][j];
            }
        }
        // Every state is measured: H = I, S = P + R, K = P S^-1.
        let mut s = p;
        for i in 0..4 {
            s[i][i] += self.r[i];
        }
        let k = mul(&p, &inverse(&s));
        let innov: [f64; 4] = std::array::from_fn(|i| z[i] - self.x[i]);
        for i in 0..4 {
            self.x[i] += (0..4).map(|j| k[i][j] * innov[j]).sum::<f64>();
        }
        let kp = mul(&k, &p);
        for i in 0..4 {
            for j in 0..4 {
                p[i][j] -= kp[i][j];
            }
        }
        // Keep P symmetric against rounding.
        for i in 0..4 {
            for j in 0..i {
                let m = 0.5 * (p[i][j] + p[j][i]);
                p[i][j] = m;
                p[j][i] = m;
            }
        }
        self.p = p;
        self.x
    }
}

/// The two planes' filters of one episode.
#[derive(Debug, Clone)]
pub struct SwingFilter {
    planes: [PlaneFilter; 2],
    yaw_rad: f64,
    started: bool,
}

impl SwingFilter {
    /// The filter for a scenario whose swing or payload is observed with noise, `None`
    /// otherwise (the observed swing is then used as it is).
    pub fn for_scenario(s: &Scenario, model: &SwingModel, accel_std: f64) -> Option<SwingFilter> {
        let noise = &s.disturbances.noise;
        if !noise.swing_is_noisy() {
            return None;
        }
        let dt = s.limits.control_period_s;
        let r = measurement_variances(noise, model, s.hook.sling_m + s.payload.radius_m);
        Some(SwingFilter {
            planes: [Plane::Along, Plane::Across]
                .map(|p| PlaneFilter::new(model.discretise(p, dt), accel_std, r)),
            yaw_rad: model.yaw_rad,
            started: false,
        })
    }

    /// The estimate after the observation `measured` (both planes), the tip having
    /// been driven at `accel` (world, m/s^2) over the period since the last one.
    pub fn update(&mut self, accel: DVec3, measured: [PlaneState; 2]) -> [PlaneState; 2] {
        if !self.started {
            self.started = true;
            for (f, z) in self.planes.iter_mut().zip(measured) {
                f.start(z.to_array());
            }
            return measured;
        }
        let (sy, cy) = self.yaw_rad.sin_cos();
        let a = [cy * accel.x + sy * accel.y, -sy * accel.x + cy * accel.y];
        std::array::from_fn(|i| {
            PlaneState::from_array(self.planes[i].advance(a[i], measured[i].to_array()))
        })
    }
}

/// Variances of the measured `[rope, payload, rope rate, payload rate]`: the rope's from
/// the swing noise, the payload's angle and rate from the payload's position and
/// velocity noise and the hook's (at the rope joint's distance) over the payload's
/// lever `c2` below the joint. Each has a floor, what the linear model itself misses
/// (0.001 rad, 0.01 rad/s): without it a rate observed without noise would pin the
/// angle to the model's integral of it, and the angle's model error would grow unseen.
fn measurement_variances(n: &NoiseSpec, m: &SwingModel, c2: f64) -> [f64; 4] {
    let (angle_floor, rate_floor) = (1e-6, 1e-4);
    let l1 = m.rope_joint_m;
    let sq = |x: f64| x * x;
    [
        sq(n.swing_rad) + angle_floor,
        (sq(n.payload_pos_m) + sq(l1 * n.swing_rad)) / sq(c2) + angle_floor,
        sq(n.swing_rate_rad_s) + rate_floor,
        (sq(n.payload_vel_m_s) + sq(l1 * n.swing_rate_rad_s)) / sq(c2) + rate_floor,
    ]
}

fn mul(a: &M4, b: &M4) -> M4 {
    let mut c = [[0.0; 4]; 4];
    for i in 0..4 {
        for k in 0..4 {
            for j in 0..4 {
                c[i][j] += a[i][k] * b[k][j];
            }
        }
    }
    c
}

/// `a b^T`.
fn mul_t(a: &M4, b: &M4) -> M4 {
    let mut c = [[0.0; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            c[i][j] = (0..4).map(|k| a[i][k] * b[j][k]).sum();
        }
    }
    c
}

/// Inverse of a symmetric positive definite 4x4 matrix (Gauss-Jordan with partial
/// pivoting).
fn inverse(a: &M4) -> M4 {
    let mut m = *a;
    let mut inv = [[0.0; 4]; 4];
    for (i, row) in inv.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    for col in 0..4 {
        let piv = (col..4)
            .max_by(|&i, &j| m[i][col].abs().total_cmp(&m[j][col].abs()))
            .unwrap_or(col);
        m.swap(col, piv);
        inv.swap(col, piv);
        let d = m[col][col];
        for j in 0..4 {
            m[col][j] /= d;
            inv[col][j] /= d;
        }
        for i in 0..4 {
            if i != col {
                let f = m[i][col];
                for j in 0..4 {
                    m[i][j] -= f * m[col][j];
                    inv[i][j] -= f * inv[col][j];
                }
            }
        }
    }
    inv
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_inverse_inverts() {
        let a = [
            [4.0, 1.0, 0.5, 0.0],
            [1.0, 3.0, 0.2, 0.1],
            [0.5, 0.2, 2.0, 0.3],
            [0.0, 0.1, 0.3, 1.0],
        ];
        let p = mul(&a, &inverse(&a));
        for (i, row) in p.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((v - want).abs() < 1e-12, "{i} {j}: {v}");
            }
        }
    }

    /// On the filter's own model, with the measurement noise it is told of, the
    /// estimate's error is well below the measurement's.
    #[test]
    fn the_filter_halves_the_error_of_noisy_swing_on_its_own_model() {
        let s = crane_core::Scenario::by_name("loading_free").expect("scenario");
        let model = SwingModel::from_scenario(&s);
        let dt = s.limits.control_period_s;
        let plane = model.discretise(Plane::Along, dt);
        let sigma = 0.02;
        let r = [sigma * sigma; 4];
        let mut f = PlaneFilter::new(plane, 0.5, r);
        // A fixed pseudo-random sequence (a linear congruential generator, uniform in
        // +-sqrt(3) sigma: variance sigma^2).
        let mut state = 12345u64;
        let mut noise = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0) * 3f64.sqrt() * sigma
        };
        let mut x = [0.05, 0.04, 0.0, 0.0];
        let meas = |x: &[f64; 4], n: &mut dyn FnMut() -> f64| -> [f64; 4] {
            std::array::from_fn(|i| x[i] + n())
        };
        f.start(meas(&x, &mut noise));
        let (mut err_raw, mut err_est) = (0.0, 0.0);
        for k in 0..400 {
            let a = if k % 80 < 20 { 0.3 } else { 0.0 };
            x = plane.step(x, a);
            let z = meas(&x, &mut noise);
            let est = f.advance(a, z);
            if k > 50 {
                err_raw += (z[0] - x[0]).powi(2);
                err_est += (est[0] - x[0]).powi(2);
            }
        }
        assert!(
            err_est < 0.25 * err_raw,
            "rope angle: estimate's squared error {err_est}, measurement's {err_raw}"
        );
    }
}
