//! One environment as Python sees it: the Rust [`Env`], the observation layout, the
//! stream of episode seeds and the bounds of the spaces.

use std::sync::Arc;

use crane_bench::RecordOutcome;
use crane_core::overrides::FieldSet;
use crane_core::{Action, DVec3, Observation, Outcome, Scenario, Task};
use crane_ppo::ObsLayout;
use crane_sim::{Env, SimConfig, Step};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The outcome labels, by the code [`outcome_code`] gives (`-1`: the episode runs): the
/// harness's outcome kinds, as `episodes.csv` writes them.
pub fn outcome_labels() -> Vec<&'static str> {
    RecordOutcome::ALL.iter().map(|o| o.label()).collect()
}

/// The code of `outcome` in [`outcome_labels`]; a truncated episode is a timeout.
pub fn outcome_code(outcome: Option<&Outcome>, truncated: bool) -> i8 {
    let kind = match outcome {
        Some(o) => RecordOutcome::of(o),
        None if truncated => RecordOutcome::Timeout,
        None => return -1,
    };
    RecordOutcome::ALL
        .iter()
        .position(|k| *k == kind)
        .map_or(-1, |i| i as i8)
}

/// A bad argument from Python, with the message the exception carries.
#[derive(Debug)]
pub enum ArgError {
    /// A scenario file that does not exist.
    NotFound(String),
    /// Anything else.
    Value(String),
}

/// Loads `spec` (a shipped name or a path) with `overrides` (`field=value`).
pub fn scenario(spec: &str, overrides: &[String]) -> Result<Arc<Scenario>, ArgError> {
    let mut sets = Vec::new();
    for o in overrides {
        sets.push(FieldSet::parse(o).map_err(|e| ArgError::Value(e.to_string()))?);
    }
    let looks_like_path = spec.ends_with(".toml") || spec.contains('/');
    if looks_like_path && !std::path::Path::new(spec).is_file() {
        return Err(ArgError::NotFound(format!(
            "scenario file `{spec}` does not exist"
        )));
    }
    Scenario::resolve_with(spec, &sets)
        .map(Arc::new)
        .map_err(|e| ArgError::Value(e.to_string()))
}

/// The observation layout named `name`.
pub fn layout(name: &str) -> Result<ObsLayout, ArgError> {
    name.parse::<ObsLayout>()
        .map_err(|e| ArgError::Value(e.to_string()))
}

/// The bounds of the observation vector of `layout` on `s`, as `(low, high)`: the
/// target within the scenario's region, the distance non-negative, the warning bit in
/// [0, 1], the rope angle in [0, pi], the step count up to the budget, the swing
/// components in [-pi, pi], the lidar ranges up to the lidar's range; positions,
/// velocities and rates are unbounded.
pub fn obs_bounds(layout: ObsLayout, s: &Scenario) -> (Vec<f32>, Vec<f32>) {
    let n = layout.len(s);
    let inf = f32::INFINITY;
    let pi = std::f32::consts::PI;
    let mut low = vec![-inf; n];
    let mut high = vec![inf; n];
    let r = &s.target;
    let c = r.center.as_vec3();
    let (hx, hy) = (r.half_extents[0] as f32, r.half_extents[1] as f32);
    let fixed: [(usize, f32, f32); 8] = [
        (3, c.x - hx, c.x + hx),
        (4, c.y - hy, c.y + hy),
        (5, c.z, c.z),
        (6, 0.0, inf),
        (7, 0.0, 1.0),
        (8, 0.0, pi),
        (9, 0.0, s.limits.max_steps as f32),
        (10, -pi, pi),
    ];
    for (i, lo, hi) in fixed {
        if i < n {
            low[i] = lo;
            high[i] = hi;
        }
    }
    if layout == ObsLayout::Extended {
        low[11] = -pi;
        high[11] = pi;
        for i in (n - s.lidar.directions().len())..n {
            low[i] = 0.0;
            high[i] = s.lidar.range_m as f32;
        }
    }
    // A target drawn in the region is rounded to f32: widen by that rounding.
    for i in 3..6 {
        low[i] = low[i].next_down();
        high[i] = high[i].next_up();
    }
    (low, high)
}

/// An action from Python: a boom-tip increment (m), each component finite.
pub fn tip_delta(a: &[f64]) -> Result<Action, ArgError> {
    if a.len() != 3 {
        return Err(ArgError::Value(format!(
            "an action is 3 boom-tip increments (x, y, z in m), got {} values",
            a.len()
        )));
    }
    if a.iter().any(|x| !x.is_finite()) {
        return Err(ArgError::Value(format!(
            "action [{}, {}, {}] has a component that is not finite",
            a[0], a[1], a[2]
        )));
    }
    Ok(Action::TipDelta(DVec3::new(a[0], a[1], a[2])))
}

/// One environment with its seed stream.
pub struct SubEnv {
    /// The simulation.
    pub env: Env,
    /// The layout of the observation vector.
    pub layout: ObsLayout,
    /// Draws each episode's target seed; reseeded by `reset(seed)`.
    rng: ChaCha8Rng,
    /// The episode has ended (terminated or truncated).
    pub done: bool,
}

impl SubEnv {
    /// An environment of `scenario` with observations in `layout`.
    pub fn new(scenario: Arc<Scenario>, layout: ObsLayout) -> Result<SubEnv, ArgError> {
        let task = Task::sample(Arc::clone(&scenario), 0);
        let env =
            Env::new(task, SimConfig::default()).map_err(|e| ArgError::Value(e.to_string()))?;
        Ok(SubEnv {
            env,
            layout,
            rng: ChaCha8Rng::seed_from_u64(0),
            done: false,
        })
    }

    /// Length of the observation vector.
    pub fn obs_len(&self) -> usize {
        self.layout.len(self.env.scenario())
    }

    /// Starts an episode: with `seed`, the seed stream restarts from it; the target is
    /// `target` or drawn from the scenario's region with the stream's next seed.
    pub fn reset(
        &mut self,
        seed: Option<u64>,
        target: Option<DVec3>,
        out: &mut [f32],
    ) -> Result<(), ArgError> {
        if let Some(s) = seed {
            self.rng = ChaCha8Rng::seed_from_u64(s);
        }
        let episode_seed = self.rng.next_u64();
        let scenario = Arc::clone(self.env.scenario());
        let task = match target {
            Some(t) => {
                if !t.is_finite() {
                    return Err(ArgError::Value(format!("target {t} is not finite")));
                }
                Task {
                    scenario,
                    target: t,
                    seed: episode_seed,
                }
            }
            None => Task::sample(scenario, episode_seed),
        };
        let obs = self
            .env
            .reset_to(task)
            .map_err(|e| ArgError::Value(e.to_string()))?;
        self.done = false;
        self.layout.write(&obs, out);
        Ok(())
    }

    /// One control period; writes the observation into `out`.
    pub fn step(&mut self, action: Action, out: &mut [f32]) -> Step {
        let step = self.env.step(action);
        self.layout.write(&step.obs, out);
        self.done = step.terminated.is_some() || step.truncated;
        step
    }

    /// The true state (without the scenario's observation noise).
    pub fn state(&self) -> &Observation {
        self.env.state()
    }
}
