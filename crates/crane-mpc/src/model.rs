//! The linearised swing model: the rope (with the hook) and the payload as a planar
//! two-body pendulum hanging from the accelerating boom tip, one model per horizontal
//! direction of the payload frame, discretised exactly for a constant tip acceleration
//! over each control period. See the crate docs for the derivation.

use crane_core::{DVec3, Observation, Scenario, SwingState};

/// Gravity (m/s^2), as in the simulation.
pub const GRAVITY_M_S2: f64 = 9.81;

/// A horizontal direction of the payload frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Plane {
    /// Swing in the vertical plane through the payload's long axis (the payload pitches).
    Along,
    /// Swing across the payload's long axis (the payload rolls about it).
    Across,
}

/// State of one swing plane: rope angle and payload (sling) angle from the downward
/// vertical and their rates, positive in the plane's horizontal direction.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlaneState {
    /// Rope angle, boom tip to hook (rad).
    pub rope_rad: f64,
    /// Payload angle, sling joint under the hook to the payload centre (rad).
    pub payload_rad: f64,
    /// Rate of `rope_rad` (rad/s).
    pub rope_rate: f64,
    /// Rate of `payload_rad` (rad/s).
    pub payload_rate: f64,
}

impl PlaneState {
    /// The state as an array `[rope, payload, rope rate, payload rate]`.
    pub fn to_array(self) -> [f64; 4] {
        [
            self.rope_rad,
            self.payload_rad,
            self.rope_rate,
            self.payload_rate,
        ]
    }

    /// A state from an array `[rope, payload, rope rate, payload rate]`.
    pub fn from_array(a: [f64; 4]) -> PlaneState {
        PlaneState {
            rope_rad: a[0],
            payload_rad: a[1],
            rope_rate: a[2],
            payload_rate: a[3],
        }
    }
}

/// The continuous linear model of one plane: `M th'' + K th = -h a_tip`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaneDynamics {
    /// Mass matrix over (rope angle, payload angle) (kg m^2).
    pub mass: [[f64; 2]; 2],
    /// Diagonal of the gravity stiffness (N m / rad).
    pub stiffness: [f64; 2],
    /// Coupling of the tip acceleration into each angle (kg m).
    pub forcing: [f64; 2],
}

impl PlaneDynamics {
    /// The two natural periods of the plane, slow first (s).
    pub fn periods_s(&self) -> [f64; 2] {
        // det(K - w^2 M) = 0: a quadratic in w^2.
        let m = &self.mass;
        let k = &self.stiffness;
        let a = m[0][0] * m[1][1] - m[0][1] * m[1][0];
        let b = -(k[0] * m[1][1] + k[1] * m[0][0]);
        let c = k[0] * k[1];
        let disc = (b * b - 4.0 * a * c).max(0.0).sqrt();
        let w2_lo = (-b - disc) / (2.0 * a);
        let w2_hi = (-b + disc) / (2.0 * a);
        let tau = std::f64::consts::TAU;
        [tau / w2_lo.sqrt(), tau / w2_hi.sqrt()]
    }

    /// `M^-1 K` and `M^-1 h`.
    fn solved(&self) -> ([[f64; 2]; 2], [f64; 2]) {
        let m = &self.mass;
        let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
        let inv = [
            [m[1][1] / det, -m[0][1] / det],
            [-m[1][0] / det, m[0][0] / det],
        ];
        let k = &self.stiffness;
        let mk = [
            [inv[0][0] * k[0], inv[0][1] * k[1]],
            [inv[1][0] * k[0], inv[1][1] * k[1]],
        ];
        let h = &self.forcing;
        let mh = [
            inv[0][0] * h[0] + inv[0][1] * h[1],
            inv[1][0] * h[0] + inv[1][1] * h[1],
        ];
        (mk, mh)
    }
}

/// The swing model of a scenario: two planar two-body pendulums (along and across the
/// payload's long axis) under the accelerating boom tip.
#[derive(Debug, Clone, PartialEq)]
pub struct SwingModel {
    /// Heading of the payload's long axis about z (rad): the `Along` direction.
    pub yaw_rad: f64,
    /// Tip to the sling joint under the hook (m).
    pub rope_joint_m: f64,
    /// Hook radius: hook centre to the sling joint (m).
    pub hook_radius_m: f64,
    /// Model of the `Along` plane.
    pub along: PlaneDynamics,
    /// Model of the `Across` plane.
    pub across: PlaneDynamics,
}

impl SwingModel {
    /// The model of a scenario's rope, hook, sling and payload.
    ///
    /// Body 1 is the rope (a uniform rod) with the hook ball at its end, rigid from the
    /// tip to the sling joint under the hook; body 2 is the payload, its centre
    /// `radius + sling` below that joint. The payload's inertia about the swing axis is
    /// that of a solid cylinder: about a transverse axis for `Along`, about its own axis
    /// for `Across`.
    pub fn from_scenario(s: &Scenario) -> SwingModel {
        let lr = s.rope.length_m;
        let mr = s.rope.mass_per_m_kg * lr;
        let (mh, rh) = (s.hook.mass_kg, s.hook.radius_m);
        let m1 = mr + mh;
        let c1 = (mr * lr / 2.0 + mh * (lr + rh)) / m1;
        let i1 = mr * lr * lr / 12.0
            + mr * (lr / 2.0 - c1).powi(2)
            + 0.4 * mh * rh * rh
            + mh * (lr + rh - c1).powi(2);
        let l1 = lr + 2.0 * rh;
        let p = &s.payload;
        let m2 = p.mass_kg;
        let c2 = p.radius_m + s.hook.sling_m;
        let plane = |i2: f64| PlaneDynamics {
            mass: [
                [m1 * c1 * c1 + i1 + m2 * l1 * l1, m2 * l1 * c2],
                [m2 * l1 * c2, m2 * c2 * c2 + i2],
            ],
            stiffness: [GRAVITY_M_S2 * (m1 * c1 + m2 * l1), GRAVITY_M_S2 * m2 * c2],
            forcing: [m1 * c1 + m2 * l1, m2 * c2],
        };
        let r2 = p.radius_m * p.radius_m;
        SwingModel {
            yaw_rad: p.yaw_rad,
            rope_joint_m: l1,
            hook_radius_m: rh,
            along: plane(m2 * (3.0 * r2 + p.length_m * p.length_m) / 12.0),
            across: plane(0.5 * m2 * r2),
        }
    }

    /// The model of one plane.
    pub fn plane(&self, plane: Plane) -> &PlaneDynamics {
        match plane {
            Plane::Along => &self.along,
            Plane::Across => &self.across,
        }
    }

    /// The swing states `[along, across]` of an observation: the rope angle from the
    /// rope (tip to hook), the payload angle from the sling joint under the hook to the
    /// payload's centre, each projected on the payload frame's horizontal axes.
    pub fn observe(&self, obs: &Observation) -> [PlaneState; 2] {
        let sw = &obs.swing;
        let rope_dir = (obs.hook_pos - obs.tip_pos).normalize_or(DVec3::NEG_Z);
        let joint = obs.hook_pos + rope_dir * self.hook_radius_m;
        let pl = SwingState::from_rope(joint, obs.hook_vel, obs.payload_pos, obs.payload_vel);
        let (sy, cy) = self.yaw_rad.sin_cos();
        // A horizontal (x, y) pair projected on (along, across).
        let proj = |x: f64, y: f64| [cy * x + sy * y, -sy * x + cy * y];
        let rope = proj(sw.x_rad, sw.y_rad);
        let rope_rate = proj(sw.x_rate, sw.y_rate);
        let load = proj(pl.x_rad, pl.y_rad);
        let load_rate = proj(pl.x_rate, pl.y_rate);
        std::array::from_fn(|i| PlaneState {
            rope_rad: rope[i],
            payload_rad: load[i],
            rope_rate: rope_rate[i],
            payload_rate: load_rate[i],
        })
    }

    /// The exact discretisation of one plane for a tip acceleration held constant over
    /// `dt_s` seconds.
    pub fn discretise(&self, plane: Plane, dt_s: f64) -> DiscretePlane {
        DiscretePlane::new(self.plane(plane), dt_s)
    }
}

/// One plane discretised: `x+ = Ad x + Bd a` with `x = [rope, payload, rope rate,
/// payload rate]` and `a` the tip acceleration over the period (m/s^2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiscretePlane {
    /// State transition over one period.
    pub ad: [[f64; 4]; 4],
    /// Input column (rad per m/s^2, rad/s per m/s^2).
    pub bd: [f64; 4],
    /// The period (s).
    pub dt_s: f64,
}

impl DiscretePlane {
    /// Discretises `dyn_` with a zero-order hold on the tip acceleration.
    pub fn new(dyn_: &PlaneDynamics, dt_s: f64) -> DiscretePlane {
        let (mk, mh) = dyn_.solved();
        // Augmented generator [[A, B], [0, 0]] of (x, a).
        let mut g = [[0.0; 5]; 5];
        g[0][2] = 1.0;
        g[1][3] = 1.0;
        for i in 0..2 {
            for j in 0..2 {
                g[2 + i][j] = -mk[i][j];
            }
            g[2 + i][4] = -mh[i];
        }
        for row in &mut g {
            for v in row.iter_mut() {
                *v *= dt_s;
            }
        }
        let e = expm5(&g);
        let mut ad = [[0.0; 4]; 4];
        let mut bd = [0.0; 4];
        for i in 0..4 {
            ad[i][..4].copy_from_slice(&e[i][..4]);
            bd[i] = e[i][4];
        }
        DiscretePlane { ad, bd, dt_s }
    }

    /// One period from `x` under tip acceleration `a` (m/s^2).
    pub fn step(&self, x: [f64; 4], a: f64) -> [f64; 4] {
        let mut out = [0.0; 4];
        for (i, o) in out.iter_mut().enumerate() {
            *o = self.bd[i] * a + (0..4).map(|j| self.ad[i][j] * x[j]).sum::<f64>();
        }
        out
    }

    /// The states after each period of `accels` (one tip acceleration per period),
    /// starting from `x0`: `accels.len()` states, the first one period after `x0`.
    pub fn simulate(&self, x0: PlaneState, accels: &[f64]) -> Vec<PlaneState> {
        let mut x = x0.to_array();
        accels
            .iter()
            .map(|&a| {
                x = self.step(x, a);
                PlaneState::from_array(x)
            })
            .collect()
    }
}

/// Matrix exponential of a 5x5 matrix: scaling and squaring with a Taylor series.
fn expm5(a: &[[f64; 5]; 5]) -> [[f64; 5]; 5] {
    let norm = a
        .iter()
        .map(|r| r.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let mut squarings = 0;
    let mut scale = 1.0;
    while norm * scale > 0.25 {
        scale *= 0.5;
        squarings += 1;
    }
    let mut x = *a;
    for row in &mut x {
        for v in row.iter_mut() {
            *v *= scale;
        }
    }
    let mut result = identity5();
    let mut term = identity5();
    for k in 1..=18 {
        term = mul5(&term, &x);
        let f = 1.0 / f64::from(k);
        for row in &mut term {
            for v in row.iter_mut() {
                *v *= f;
            }
        }
        for i in 0..5 {
            for j in 0..5 {
                result[i][j] += term[i][j];
            }
        }
    }
    for _ in 0..squarings {
        result = mul5(&result, &result);
    }
    result
}

fn identity5() -> [[f64; 5]; 5] {
    let mut m = [[0.0; 5]; 5];
    for (i, row) in m.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    m
}

fn mul5(a: &[[f64; 5]; 5], b: &[[f64; 5]; 5]) -> [[f64; 5]; 5] {
    let mut c = [[0.0; 5]; 5];
    for i in 0..5 {
        for k in 0..5 {
            let aik = a[i][k];
            for j in 0..5 {
                c[i][j] += aik * b[k][j];
            }
        }
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    fn simple() -> PlaneDynamics {
        // A single pendulum of 4 m as body 1, a negligible second body.
        let l: f64 = 4.0;
        let m = 100.0;
        let eps = 1e-6;
        PlaneDynamics {
            mass: [[m * l * l, 0.0], [0.0, eps]],
            stiffness: [GRAVITY_M_S2 * m * l, GRAVITY_M_S2 * eps],
            forcing: [m * l, 0.0],
        }
    }

    #[test]
    fn single_pendulum_discretisation_is_exact() {
        let d = simple();
        let dt = 0.1;
        let p = DiscretePlane::new(&d, dt);
        let w = (GRAVITY_M_S2 / 4.0f64).sqrt();
        // Free swing from 0.1 rad: theta(t) = 0.1 cos(w t).
        let xs = p.simulate(
            PlaneState {
                rope_rad: 0.1,
                ..Default::default()
            },
            &[0.0; 30],
        );
        for (k, x) in xs.iter().enumerate() {
            let t = dt * (k + 1) as f64;
            assert!((x.rope_rad - 0.1 * (w * t).cos()).abs() < 1e-9, "k {k}");
            assert!((x.rope_rate + 0.1 * w * (w * t).sin()).abs() < 1e-9);
        }
        // Constant acceleration from rest: theta = -(a/g)(1 - cos wt).
        let a = 0.5;
        let xs = p.simulate(PlaneState::default(), &[a; 30]);
        for (k, x) in xs.iter().enumerate() {
            let t = dt * (k + 1) as f64;
            let want = -(a / GRAVITY_M_S2) * (1.0 - (w * t).cos());
            assert!((x.rope_rad - want).abs() < 1e-9, "k {k}");
        }
        let [slow, _] = d.periods_s();
        assert!((slow - std::f64::consts::TAU / w).abs() < 1e-6);
    }

    #[test]
    fn static_tilt_under_constant_acceleration_is_a_over_g() {
        // K th = -h a gives th = -a/g for both bodies of any chain.
        let s = crane_core::Scenario::by_name("loading_free").expect("scenario");
        let m = SwingModel::from_scenario(&s);
        for d in [m.along, m.across] {
            for i in 0..2 {
                let th = -d.forcing[i] / d.stiffness[i];
                assert!((th + 1.0 / GRAVITY_M_S2).abs() < 1e-12);
            }
        }
    }
}
