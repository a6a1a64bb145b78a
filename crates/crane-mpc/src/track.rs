//! The plain tracker: the same reference as the MPC, followed by a proportional tip
//! controller with no swing feedback (the comparison baseline), optionally through an
//! input shaper ([`crate::shaping`]), the industrial anti-sway.

use crane_core::{Action, Controller, ControllerStats, CtrlError, Observation, Plan, Task};

use crate::config::TrackConfig;
use crate::reference::{Reference, direct_path};
use crate::shaping::Shaper;

/// A proportional tip controller on a time-parameterised reference, a [`Controller`]:
/// each step it commands the tip increment `gain * (r(t + dt) - tip)`, `r(t + dt)` being
/// the (shaped) reference at the end of the coming control step.
#[derive(Debug, Clone)]
pub struct Tracker {
    cfg: TrackConfig,
    reference: Option<Reference>,
    shaper: Option<Shaper>,
    dt: f64,
    stats: ControllerStats,
}

impl Tracker {
    /// A tracker with `cfg` (validated here).
    pub fn new(cfg: TrackConfig) -> Result<Tracker, crate::ConfigError> {
        cfg.validate()?;
        Ok(Tracker {
            cfg,
            reference: None,
            shaper: None,
            dt: 0.1,
            stats: ControllerStats::default(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &TrackConfig {
        &self.cfg
    }

    /// The reference being followed (after a reset).
    pub fn reference(&self) -> Option<&Reference> {
        self.reference.as_ref()
    }
}

impl Controller for Tracker {
    fn reset(&mut self, task: &Task, reference: Option<&Plan>) -> Result<(), CtrlError> {
        self.cfg
            .validate()
            .map_err(|e| CtrlError::Config(e.to_string()))?;
        self.stats = ControllerStats::default();
        let s = &task.scenario;
        let plan = match reference {
            Some(p) => p.clone(),
            None => direct_path(task, &self.cfg.reference),
        };
        let start_tip = s.tip_for(s.payload.start);
        self.reference = Some(
            Reference::from_plan(s, &plan, start_tip, &self.cfg.reference)?
                .with_ending(task, &self.cfg.reference),
        );
        self.shaper = Shaper::for_scenario(self.cfg.shaper, s);
        self.dt = s.limits.control_period_s;
        Ok(())
    }

    fn act(&mut self, obs: &Observation) -> Action {
        self.stats.decisions += 1;
        match &self.reference {
            Some(r) => {
                let t = obs.time_s + self.dt;
                let goal = match &self.shaper {
                    Some(shaper) => shaper.at(r, t).pos,
                    None => r.at(t).pos,
                };
                Action::TipDelta((goal - obs.tip_pos) * self.cfg.gain)
            }
            None => {
                self.stats.fallbacks += 1;
                Action::TipTarget(obs.tip_pos)
            }
        }
    }

    fn stats(&self) -> ControllerStats {
        self.stats
    }
}
