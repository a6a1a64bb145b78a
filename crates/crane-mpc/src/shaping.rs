//! Input shaping (Singer and Seering 1990; Singhose's crane shapers): the reference is
//! convolved with a short sequence of impulses whose responses cancel at the pendulum's
//! natural frequencies, so that a tip following the shaped reference leaves no residual
//! swing, without feedback.
//!
//! For an undamped mode of period `T`:
//! - ZV: impulses `1/2, 1/2` at `0, T/2`; the residual vibration (as a fraction of the
//!   unshaped one) is `|cos(pi f / (2 f0))|` at frequency `f`: 0 at the design frequency,
//!   16 % at a 10 % frequency error.
//! - ZVD: impulses `1/4, 1/2, 1/4` at `0, T/2, T` (ZV convolved with itself); the
//!   residual is `cos^2(pi f / (2 f0))`: 0 with a zero derivative at the design frequency,
//!   2.4 % at a 10 % error, for a delay of one period instead of half.
//!
//! The hanging load is a double pendulum (rope with hook, then the payload on its sling):
//! two modes per swing plane, the payload's inertia making the planes differ (along and
//! across the column: slow periods 4.43 and 3.98 s, fast ones 2.79 and 0.61 s for the
//! shipped load, [`SwingModel`]). The shapers here take the slow (dominant) mode at the
//! mean of the two planes' slow periods, so that the planes' difference (5 % either way)
//! is a frequency error the ZVD is insensitive to, and convolve a ZV for each plane's fast
//! mode, since the tip's motion excites both planes: the fast modes cost half their
//! periods of delay (1.7 s) on top of the slow mode's shaper.

use crane_core::Scenario;
use serde::{Deserialize, Serialize};

use crate::model::{Plane, SwingModel};
use crate::reference::{RefPoint, Reference};

/// Which shaper the plain tracker applies to its reference.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ShaperKind {
    /// No shaping.
    #[default]
    None,
    /// Zero vibration, for the slow and the fast mode.
    Zv,
    /// Zero vibration and derivative for the slow mode, zero vibration for the fast one.
    Zvd,
}

/// A sequence of impulses: times (s, the first at 0) and amplitudes summing to 1.
#[derive(Debug, Clone, PartialEq)]
pub struct Shaper {
    /// `(time s, amplitude)`, in time order.
    pub impulses: Vec<(f64, f64)>,
}

impl Shaper {
    /// The ZV shaper of an undamped mode of period `period_s`.
    pub fn zv(period_s: f64) -> Shaper {
        Shaper {
            impulses: vec![(0.0, 0.5), (0.5 * period_s, 0.5)],
        }
    }

    /// The ZVD shaper of an undamped mode of period `period_s`.
    pub fn zvd(period_s: f64) -> Shaper {
        Shaper {
            impulses: vec![(0.0, 0.25), (0.5 * period_s, 0.5), (period_s, 0.25)],
        }
    }

    /// The shaper whose impulse response is this one's followed by `other`'s (the
    /// convolution of the two sequences).
    pub fn convolve(&self, other: &Shaper) -> Shaper {
        let mut impulses: Vec<(f64, f64)> = self
            .impulses
            .iter()
            .flat_map(|&(t1, a1)| {
                other
                    .impulses
                    .iter()
                    .map(move |&(t2, a2)| (t1 + t2, a1 * a2))
            })
            .collect();
        impulses.sort_by(|a, b| a.0.total_cmp(&b.0));
        Shaper { impulses }
    }

    /// The shaper of `kind` for the scenario's hanging load (see the module docs);
    /// `None` for [`ShaperKind::None`].
    pub fn for_scenario(kind: ShaperKind, s: &Scenario) -> Option<Shaper> {
        let model = SwingModel::from_scenario(s);
        let [along, across] = [Plane::Along, Plane::Across].map(|p| model.plane(p).periods_s());
        let slow = 0.5 * (along[0] + across[0]);
        let fast = Shaper::zv(along[1]).convolve(&Shaper::zv(across[1]));
        match kind {
            ShaperKind::None => None,
            ShaperKind::Zv => Some(Shaper::zv(slow).convolve(&fast)),
            ShaperKind::Zvd => Some(Shaper::zvd(slow).convolve(&fast)),
        }
    }

    /// The shaper's length: the time of its last impulse (s).
    pub fn duration_s(&self) -> f64 {
        self.impulses.last().map_or(0.0, |i| i.0)
    }

    /// The residual vibration of an undamped mode of frequency `freq_hz` after the
    /// shaper, as a fraction of the unshaped one: `|sum_i A_i exp(j w t_i)|`.
    pub fn residual(&self, freq_hz: f64) -> f64 {
        let w = std::f64::consts::TAU * freq_hz;
        let (c, s) = self.impulses.iter().fold((0.0, 0.0), |(c, s), &(t, a)| {
            (c + a * (w * t).cos(), s + a * (w * t).sin())
        });
        c.hypot(s)
    }

    /// The shaped reference at `t_s`: the amplitudes' weighted sum of the reference
    /// delayed by each impulse's time.
    pub fn at(&self, reference: &Reference, t_s: f64) -> RefPoint {
        self.impulses
            .iter()
            .fold(RefPoint::default(), |acc, &(ti, a)| {
                let p = reference.at(t_s - ti);
                RefPoint {
                    pos: acc.pos + p.pos * a,
                    vel: acc.vel + p.vel * a,
                }
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An undamped oscillator `x'' = w^2 (u - x)` driven by the shaped unit step
    /// `u(t) = sum_i A_i H(t - t_i)` (the load under a tip that moves by 1 along the
    /// shaped reference), integrated finely; the amplitude of `x - 1` after the last
    /// impulse.
    fn residual_of_step(shaper: &Shaper, period_s: f64) -> f64 {
        let w = std::f64::consts::TAU / period_s;
        let dt = 1e-4;
        let (mut x, mut v, mut t) = (0.0f64, 0.0f64, 0.0f64);
        let end = shaper.duration_s() + 2.0 * period_s;
        let mut amplitude = 0.0f64;
        while t < end {
            let u: f64 = shaper
                .impulses
                .iter()
                .filter(|(ti, _)| t >= *ti)
                .map(|(_, a)| a)
                .sum();
            // Semi-implicit Euler conserves the oscillator's energy closely.
            v += w * w * (u - x) * dt;
            x += v * dt;
            t += dt;
            if t > shaper.duration_s() {
                amplitude = amplitude.max((x - 1.0).abs());
            }
        }
        amplitude
    }

    #[test]
    fn a_shaped_step_leaves_no_residual_vibration_at_the_design_frequency() {
        let period = 4.2;
        let unshaped = residual_of_step(
            &Shaper {
                impulses: vec![(0.0, 1.0)],
            },
            period,
        );
        assert!((unshaped - 1.0).abs() < 0.01, "{unshaped}");
        for shaper in [Shaper::zv(period), Shaper::zvd(period)] {
            let r = residual_of_step(&shaper, period);
            assert!(r < 0.005, "{shaper:?}: {r}");
            assert!(shaper.residual(1.0 / period) < 1e-12);
            let sum: f64 = shaper.impulses.iter().map(|i| i.1).sum();
            assert!((sum - 1.0).abs() < 1e-12);
        }
    }

    /// At a 10 % frequency error the ZV leaves 16 % of the vibration and the ZVD 2.4 %
    /// (the literature's figures: `|cos(1.1 pi / 2)|` and its square), both in closed
    /// form and in the simulated oscillator.
    #[test]
    fn the_zvd_is_robust_to_a_ten_percent_frequency_error() {
        let period = 4.2;
        for (shaper, want) in [(Shaper::zv(period), 0.1564), (Shaper::zvd(period), 0.0245)] {
            for f in [1.1 / period, 0.9 / period] {
                let closed = shaper.residual(f);
                assert!((closed - want).abs() < 5e-4, "{shaper:?} at {f}: {closed}");
                let sim = residual_of_step(&shaper, 1.0 / f);
                assert!((sim - want).abs() < 0.01, "{shaper:?} at {f}: {sim}");
            }
        }
    }

    #[test]
    fn the_scenario_shapers_cancel_both_modes_of_both_planes_closely() {
        let s = Scenario::by_name("loading_free").expect("scenario");
        let model = SwingModel::from_scenario(&s);
        let zvd = Shaper::for_scenario(ShaperKind::Zvd, &s).expect("shaper");
        assert_eq!(zvd.impulses.len(), 12);
        for plane in [Plane::Along, Plane::Across] {
            let [slow, fast] = model.plane(plane).periods_s();
            // The slow modes are 5 % off the design period: ZVD leaves under 1 %.
            assert!(zvd.residual(1.0 / slow) < 0.01, "{plane:?} slow {slow}");
            assert!(zvd.residual(1.0 / fast) < 1e-9, "{plane:?} fast {fast}");
        }
        assert!(Shaper::for_scenario(ShaperKind::None, &s).is_none());
    }
}
