//! The rope of rigid links is physically valid: it keeps its length and swings with the
//! period of the equivalent pendulum, without its amplitude growing.

#![allow(clippy::print_stderr)] // the measured figures are printed for the record

mod common;

use crane_sim::SimConfig;
use crane_sim::probe::{SlewProfile, lifted_world, peak_stretch_under_slew};
use nalgebra::{DMatrix, SymmetricEigen};

#[test]
fn rope_stretch_stays_under_one_percent_while_the_tip_accelerates_and_stops() {
    for name in ["unloading_free", "loading_free"] {
        let s = common::scenario(name);
        let peak = peak_stretch_under_slew(&s, &SimConfig::default());
        eprintln!("{name}: peak stretch {:.3} %", peak * 100.0);
        assert!(
            peak < 0.01,
            "{name}: peak rope stretch {:.3} %",
            peak * 100.0
        );
    }
}

/// Lowest natural frequency (rad/s) of the planar chain tip -> rope links -> hook ->
/// payload, linearised about hanging straight: M q'' + K q = 0 over the bodies' angles.
/// Each body: mass m, pin-to-COM c, pin-to-next-pin l, inertia about its COM i.
fn chain_frequency(bodies: &[(f64, f64, f64, f64)], g: f64) -> f64 {
    let n = bodies.len();
    let mut m = DMatrix::<f64>::zeros(n, n);
    let mut k = DMatrix::<f64>::zeros(n, n);
    for (b, &(mass, c, _, inertia)) in bodies.iter().enumerate() {
        // Horizontal COM speed of body b = sum_{j<b} l_j th'_j + c_b th'_b.
        let a: Vec<f64> = (0..n)
            .map(|j| match j.cmp(&b) {
                std::cmp::Ordering::Less => bodies[j].2,
                std::cmp::Ordering::Equal => c,
                std::cmp::Ordering::Greater => 0.0,
            })
            .collect();
        for i in 0..n {
            for j in 0..n {
                m[(i, j)] += mass * a[i] * a[j];
            }
        }
        m[(b, b)] += inertia;
        let below: f64 = bodies[b + 1..].iter().map(|x| x.0).sum();
        k[(b, b)] = g * (mass * c + bodies[b].2 * below);
    }
    // Symmetric form: L^-1 K L^-T with M = L L^T.
    let l = m.cholesky().expect("M is positive definite").l();
    let li = l.try_inverse().expect("invertible");
    let a = &li * k * li.transpose();
    let eig = SymmetricEigen::new(a);
    eig.eigenvalues
        .iter()
        .cloned()
        .fold(f64::INFINITY, f64::min)
        .sqrt()
}

/// Period and amplitude of a recorded swing signal: mean period over the upward zero
/// crossings, and the peak amplitude of the first and last full cycles.
fn period_and_peaks(t: &[f64], x: &[f64]) -> (f64, f64, f64) {
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    let mut ups = Vec::new();
    for i in 1..x.len() {
        let (a, b) = (x[i - 1] - mean, x[i] - mean);
        if a < 0.0 && b >= 0.0 {
            ups.push(t[i - 1] + (t[i] - t[i - 1]) * (-a) / (b - a));
        }
    }
    assert!(ups.len() >= 4, "too few swing cycles: {}", ups.len());
    let period = (ups[ups.len() - 1] - ups[0]) / (ups.len() - 1) as f64;
    let peak_in = |t0: f64, t1: f64| {
        t.iter()
            .zip(x)
            .filter(|(tt, _)| **tt >= t0 && **tt < t1)
            .map(|(_, v)| (v - mean).abs())
            .fold(0.0, f64::max)
    };
    let first = peak_in(ups[0], ups[1]);
    let n = ups.len();
    let last = peak_in(ups[n - 2], ups[n - 1]);
    (period, first, last)
}

#[test]
fn free_swing_has_the_period_of_the_equivalent_pendulum_and_does_not_grow() {
    let s = common::scenario("unloading_free");
    let cfg = SimConfig::default();
    let (mut w, q, dt) = lifted_world(&s, &cfg, 1.0);
    // A short sideways jog of the tip (slew at bearing 180 deg moves it along y, across
    // the column's axis) starts a small swing; then the tip holds still.
    let mut t = Vec::new();
    let mut y = Vec::new();
    let jog = SlewProfile {
        acc_m_s2: 0.5,
        speed_m_s: 0.15,
        hold_s: 40.0,
    };
    jog.drive(&s, &mut w, q, dt, |w, time| {
        let d = w.pos(w.hook) - w.tip();
        t.push(time);
        y.push(d.y.atan2(-d.z));
    });
    let keep = t.iter().position(|tt| *tt > 3.0).expect("samples");
    let (period, first, last) = period_and_peaks(&t[keep..], &y[keep..]);
    let amp_deg = first.to_degrees();
    assert!(
        amp_deg > 0.2 && amp_deg < 5.0,
        "small swing: {amp_deg:.2} deg"
    );

    // The equivalent pendulum: rope links (uniform rods), the hook ball and the payload
    // (rolling about its own axis: inertia m r^2 / 2) on its sling.
    let links = f64::from(s.rope.links);
    let lm = s.rope.length_m / links;
    let mut bodies: Vec<(f64, f64, f64, f64)> = (0..s.rope.links)
        .map(|_| {
            let m = s.rope.mass_per_m_kg * lm;
            (m, lm / 2.0, lm, m * lm * lm / 12.0)
        })
        .collect();
    let (mh, rh) = (s.hook.mass_kg, s.hook.radius_m);
    bodies.push((mh, rh, 2.0 * rh, 0.4 * mh * rh * rh));
    let p = &s.payload;
    let sling = p.radius_m + s.hook.sling_m;
    bodies.push((
        p.mass_kg,
        sling,
        0.0,
        0.5 * p.mass_kg * p.radius_m * p.radius_m,
    ));
    let expected = std::f64::consts::TAU / chain_frequency(&bodies, 9.81);
    let err = (period - expected).abs() / expected;
    eprintln!(
        "period {period:.4} expected {expected:.4} first {:.3} last {:.3} deg",
        first.to_degrees(),
        last.to_degrees()
    );
    assert!(
        err < 0.03,
        "period {period:.3} s, equivalent pendulum {expected:.3} s ({:.1} %)",
        err * 100.0
    );
    assert!(
        last <= first * 1.02,
        "amplitude grew: first {:.3} deg, last {:.3} deg",
        first.to_degrees(),
        last.to_degrees()
    );
}
