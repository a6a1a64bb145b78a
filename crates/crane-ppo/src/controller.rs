//! A trained policy as a `crane_core::Controller`.

use std::path::Path;
use std::sync::Arc;

use crane_core::{
    Action, Controller, ControllerStats, CtrlError, DVec3, Observation, PAPER_OBS_LEN, Plan,
    Scenario, Task,
};

use crate::error::PpoError;
use crate::layout::{ObsLayout, TIP_ACTION_DIM};
use crate::policy::Policy;

/// A trained policy as a `crane_core::Controller`: each control step it reads the
/// observation through the checkpoint's layout and sends the mean action as a boom-tip
/// increment (deterministic).
pub struct PpoController {
    policy: Policy,
    layout: ObsLayout,
    scenario: Option<Arc<Scenario>>,
    obs: Vec<f32>,
    stats: ControllerStats,
}

impl PpoController {
    /// Loads the controller from a checkpoint file.
    pub fn load(path: &Path) -> Result<PpoController, PpoError> {
        PpoController::new(Policy::load(path, None)?)
    }

    /// The controller of a loaded policy (its layout must be `paper` or `extended`).
    pub fn new(policy: Policy) -> Result<PpoController, PpoError> {
        let layout: ObsLayout = policy.layout().name.parse()?;
        if policy.act_dim() != TIP_ACTION_DIM {
            return Err(PpoError::checkpoint(format!(
                "the policy has {} action components, the crane takes 3",
                policy.act_dim()
            )));
        }
        if layout == ObsLayout::Paper && policy.layout().len != PAPER_OBS_LEN {
            return Err(PpoError::checkpoint(format!(
                "layout `paper` must have {PAPER_OBS_LEN} values, the checkpoint says {}",
                policy.layout().len
            )));
        }
        Ok(PpoController {
            policy,
            layout,
            scenario: None,
            obs: Vec::new(),
            stats: ControllerStats::default(),
        })
    }

    /// The policy.
    pub fn policy(&self) -> &Policy {
        &self.policy
    }

    /// The observation layout.
    pub fn layout(&self) -> ObsLayout {
        self.layout
    }
}

impl Controller for PpoController {
    fn reset(&mut self, task: &Task, _reference: Option<&Plan>) -> Result<(), CtrlError> {
        let want = self.layout.len(&task.scenario);
        if want != self.policy.layout().len {
            return Err(CtrlError::Config(format!(
                "the policy reads {} values of layout `{}`, scenario `{}` gives {want}",
                self.policy.layout().len,
                self.layout.name(),
                task.scenario.name
            )));
        }
        self.obs = vec![0.0; want];
        self.scenario = Some(Arc::clone(&task.scenario));
        self.stats = ControllerStats::default();
        Ok(())
    }

    fn act(&mut self, obs: &Observation) -> Action {
        self.stats.decisions += 1;
        let Some(s) = &self.scenario else {
            self.stats.fallbacks += 1;
            return Action::TipDelta(DVec3::ZERO);
        };
        let m = s.limits.max_tip_step_m;
        self.layout.write(obs, &mut self.obs);
        match self.policy.act(&self.obs) {
            Ok(a) if a.iter().all(|x| x.is_finite()) => Action::TipDelta(DVec3::new(
                f64::from(a[0]) * m,
                f64::from(a[1]) * m,
                f64::from(a[2]) * m,
            )),
            _ => {
                self.stats.fallbacks += 1;
                Action::TipDelta(DVec3::ZERO)
            }
        }
    }

    fn stats(&self) -> ControllerStats {
        self.stats
    }
}
