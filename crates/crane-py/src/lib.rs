//! `crane_planners._native`: the Rust side of the Python package `crane_planners`.
//!
//! - [`Sim`]: one crane environment (`reset`, `step`, `render`), wrapped by the
//!   package's `CraneEnv(gymnasium.Env)`.
//! - [`VecSim`]: N environments stepped in Rust on threads, writing into numpy arrays
//!   the caller allocated once, with gymnasium's next-step autoreset; wrapped by
//!   `CraneVecEnv(gymnasium.vector.VectorEnv)`.
//! - [`run_bench`] (`bench`): registered planners and a Python policy on the same paired targets of a
//!   scenario, recorded as `bench-planners` records them.
//! - [`planner_actions`]: the actions a registered planner's controller took in one
//!   episode, for replaying them from Python.
//!
//! Scenarios and PPO models are read from the repository this module was built in (or
//! `CRANE_MODELS`), as the command-line tools read them.

use std::num::NonZeroUsize;
use std::path::PathBuf;
use std::sync::Arc;

use crane_bench::output::{PendingFiles, episodes_csv, summary_csv};
use crane_bench::run::{
    EPISODE_OPTIONS, RunConfig, controller_episode, episode_task, run_scenario,
};
use crane_bench::{BenchError, Criterion, EpisodeRecord, RecordOutcome, Registry, Summary};
use crane_core::{Action, Controller, ControllerStats, CtrlError, DVec3, Observation, Plan, Task};
use numpy::{
    PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyReadwriteArray1,
    PyReadwriteArray2, PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyFileNotFoundError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

mod render;
mod sub;

use sub::{ArgError, SubEnv, outcome_code, outcome_labels};

impl From<ArgError> for PyErr {
    fn from(e: ArgError) -> PyErr {
        match e {
            ArgError::NotFound(m) => PyFileNotFoundError::new_err(m),
            ArgError::Value(m) => PyValueError::new_err(m),
        }
    }
}

fn bench_err(e: BenchError) -> PyErr {
    match e {
        BenchError::Write { .. } | BenchError::Csv { .. } => PyRuntimeError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

fn vec3(v: DVec3) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// The state of `o` as a dict: time, step, payload, hook and tip positions and
/// velocities, the tip command, the target, distance, warning, swing (angle and
/// components with rates), joints and joint speeds, lidar ranges.
fn state_dict<'py>(py: Python<'py>, o: &Observation) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("time_s", o.time_s)?;
    d.set_item("step", o.step)?;
    d.set_item("payload_pos", vec3(o.payload_pos))?;
    d.set_item("payload_vel", vec3(o.payload_vel))?;
    d.set_item("hook_pos", vec3(o.hook_pos))?;
    d.set_item("hook_vel", vec3(o.hook_vel))?;
    d.set_item("tip_pos", vec3(o.tip_pos))?;
    d.set_item("tip_vel", vec3(o.tip_vel))?;
    d.set_item("tip_cmd", vec3(o.tip_cmd))?;
    d.set_item("target", vec3(o.target))?;
    d.set_item("distance_m", o.distance_m)?;
    d.set_item("warning", o.warning)?;
    let s = &o.swing;
    d.set_item("swing_rad", s.angle_rad)?;
    d.set_item("swing_x_rad", s.x_rad)?;
    d.set_item("swing_y_rad", s.y_rad)?;
    d.set_item("swing_x_rate", s.x_rate)?;
    d.set_item("swing_y_rate", s.y_rate)?;
    d.set_item(
        "joints",
        [o.joints.slew_rad, o.joints.luff_rad, o.joints.boom_m],
    )?;
    d.set_item("joint_vel", o.joint_vel)?;
    d.set_item("lidar_m", PyArray1::from_slice(py, &o.lidar_m))?;
    Ok(d)
}

/// One crane environment of a scenario (a shipped name or a `.toml` path), with
/// `overrides` (`field=value`, as `bench-planners --set`) and the observation `layout`
/// (`paper`: the paper's Table 1; `extended`: with swing components and rates, payload
/// velocity and lidar ranges).
#[pyclass(module = "crane_planners._native")]
pub struct Sim {
    sub: SubEnv,
    obs: Vec<f32>,
    view: Option<render::View>,
}

#[pymethods]
impl Sim {
    #[new]
    #[pyo3(signature = (scenario, layout = "paper", overrides = Vec::new()))]
    fn new(scenario: &str, layout: &str, overrides: Vec<String>) -> PyResult<Sim> {
        let s = sub::scenario(scenario, &overrides)?;
        let sub = SubEnv::new(s, sub::layout(layout)?)?;
        let obs = vec![0.0; sub.obs_len()];
        Ok(Sim {
            sub,
            obs,
            view: None,
        })
    }

    /// The scenario's name.
    #[getter]
    fn scenario_name(&self) -> String {
        self.sub.env.scenario().name.clone()
    }

    /// The largest boom-tip increment per step and axis (m): the action bound.
    #[getter]
    fn max_tip_step_m(&self) -> f64 {
        self.sub.env.scenario().limits.max_tip_step_m
    }

    /// The control period (s).
    #[getter]
    fn control_period_s(&self) -> f64 {
        self.sub.env.scenario().limits.control_period_s
    }

    /// The step budget N_step.
    #[getter]
    fn max_steps(&self) -> u32 {
        self.sub.env.scenario().limits.max_steps
    }

    /// The observation bounds `(low, high)`.
    fn obs_bounds<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<f32>>) {
        let (lo, hi) = sub::obs_bounds(self.sub.layout, self.sub.env.scenario());
        (PyArray1::from_vec(py, lo), PyArray1::from_vec(py, hi))
    }

    /// Starts an episode (see the package's `CraneEnv.reset`); returns the observation
    /// and the info dict.
    #[pyo3(signature = (seed = None, target = None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
        target: Option<[f64; 3]>,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, Bound<'py, PyDict>)> {
        let target = target.map(|t| DVec3::new(t[0], t[1], t[2]));
        self.sub.reset(seed, target, &mut self.obs)?;
        let info = PyDict::new(py);
        info.set_item("target", vec3(self.sub.env.task().target))?;
        info.set_item("episode_seed", self.sub.env.task().seed)?;
        info.set_item("state", state_dict(py, self.sub.state())?)?;
        Ok((PyArray1::from_slice(py, &self.obs), info))
    }

    /// One control period with `action` (3 boom-tip increments in m, each clipped to
    /// `max_tip_step_m`); returns `(obs, reward, terminated, truncated, info)`.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<(
        Bound<'py, PyArray1<f32>>,
        f64,
        bool,
        bool,
        Bound<'py, PyDict>,
    )> {
        let a = sub::tip_delta(action.as_slice()?)?;
        if self.sub.done {
            return Err(PyRuntimeError::new_err(
                "the episode has ended: call reset() before step()",
            ));
        }
        let step = self.sub.step(a, &mut self.obs);
        let info = PyDict::new(py);
        let code = outcome_code(step.terminated.as_ref(), step.truncated);
        info.set_item(
            "outcome",
            (code >= 0).then(|| RecordOutcome::ALL[code as usize].label()),
        )?;
        if let Some(crane_core::Outcome::Collision { with, by }) = &step.terminated {
            info.set_item("collision", (by.as_str(), with.as_str()))?;
        }
        info.set_item("reward_terms", step.info.reward_terms)?;
        info.set_item("clipped", step.info.clipped)?;
        info.set_item("lifted", step.info.lifted)?;
        info.set_item("max_swing_rad", step.info.max_swing_rad)?;
        info.set_item("state", state_dict(py, &step.state)?)?;
        Ok((
            PyArray1::from_slice(py, &self.obs),
            step.reward,
            step.terminated.is_some(),
            step.truncated,
            info,
        ))
    }

    /// The frame now: an `(H, W, 3)` uint8 array, top view left, side view right.
    fn render<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let view = *self
            .view
            .get_or_insert_with(|| render::View::of(&self.sub.env));
        let px = render::frame(&self.sub.env, &view);
        let a = PyArray1::from_vec(py, px);
        Ok(a.reshape([render::FRAME_PX, 2 * render::FRAME_PX, 3])?
            .into_any())
    }
}

/// `n` environments of one scenario stepped together in Rust on `threads` threads.
/// Sub-environment `i` reset with seed `s` draws the episodes a [`Sim`] reset with
/// `s + i` draws, whatever the thread count.
#[pyclass(module = "crane_planners._native")]
pub struct VecSim {
    subs: Vec<SubEnv>,
    pool: rayon::ThreadPool,
    obs_len: usize,
}

/// Runs `f` on each sub-environment with its row of `obs` and its other per-env slot,
/// on `pool` (or inline for one thread or one environment). Rayon hands the
/// environments out as its threads come free (episodes differ in cost); they are
/// independent, so the results do not depend on the schedule.
fn for_each_env<T: Send>(
    pool: &rayon::ThreadPool,
    subs: &mut [SubEnv],
    obs: &mut [f32],
    per_env: &mut [T],
    f: &(dyn Fn(&mut SubEnv, &mut [f32], &mut T) + Sync),
) {
    use rayon::prelude::*;
    let n = subs.len();
    if n == 0 {
        return;
    }
    let d = obs.len() / n;
    if pool.current_num_threads() == 1 || n == 1 {
        for ((s, o), x) in subs
            .iter_mut()
            .zip(obs.chunks_mut(d))
            .zip(per_env.iter_mut())
        {
            f(s, o, x);
        }
        return;
    }
    pool.install(|| {
        subs.par_iter_mut()
            .zip(obs.par_chunks_mut(d))
            .zip(per_env.par_iter_mut())
            .with_max_len(1)
            .for_each(|((s, o), x)| f(s, o, x));
    });
}

/// One sub-environment's results of a step.
#[derive(Debug, Clone, Copy, Default)]
struct Slot {
    action: [f64; 3],
    reward: f64,
    terminated: bool,
    truncated: bool,
    outcome: i8,
}

#[pymethods]
impl VecSim {
    #[new]
    #[pyo3(signature = (scenario, n, layout = "paper", threads = None, overrides = Vec::new()))]
    fn new(
        scenario: &str,
        n: usize,
        layout: &str,
        threads: Option<usize>,
        overrides: Vec<String>,
    ) -> PyResult<VecSim> {
        if n == 0 {
            return Err(PyValueError::new_err("a vector env needs at least 1 env"));
        }
        let s = sub::scenario(scenario, &overrides)?;
        let layout = sub::layout(layout)?;
        let mut subs = Vec::with_capacity(n);
        for _ in 0..n {
            subs.push(SubEnv::new(Arc::clone(&s), layout)?);
        }
        let threads = match threads {
            Some(0) => return Err(PyValueError::new_err("threads must be at least 1")),
            Some(t) => t,
            None => std::thread::available_parallelism().map_or(1, NonZeroUsize::get),
        };
        let obs_len = subs[0].obs_len();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads.min(n))
            .build()
            .map_err(|e| PyRuntimeError::new_err(format!("worker threads: {e}")))?;
        Ok(VecSim {
            subs,
            pool,
            obs_len,
        })
    }

    /// Number of environments.
    #[getter]
    fn num_envs(&self) -> usize {
        self.subs.len()
    }

    /// Length of one observation.
    #[getter]
    fn obs_len(&self) -> usize {
        self.obs_len
    }

    /// Resets every environment: with `seeds` (one per env) their seed streams restart;
    /// writes the observations into `obs` (`(n, obs_len)` float32).
    #[pyo3(signature = (obs, seeds = None))]
    fn reset(
        &mut self,
        py: Python<'_>,
        mut obs: PyReadwriteArray2<'_, f32>,
        seeds: Option<Vec<u64>>,
    ) -> PyResult<()> {
        let n = self.subs.len();
        if let Some(s) = &seeds
            && s.len() != n
        {
            return Err(PyValueError::new_err(format!(
                "{} seeds for {n} envs",
                s.len()
            )));
        }
        check_shape("obs", obs.shape(), &[n, self.obs_len])?;
        let o = obs.as_slice_mut()?;
        let mut seeds: Vec<Option<u64>> = match seeds {
            Some(s) => s.into_iter().map(Some).collect(),
            None => vec![None; n],
        };
        let (subs, pool) = (&mut self.subs, &self.pool);
        let mut slots: Vec<(Option<u64>, Option<ArgError>)> =
            seeds.drain(..).map(|s| (s, None)).collect();
        py.detach(|| {
            for_each_env(pool, subs, o, &mut slots, &|s, o, (seed, err)| {
                if let Err(e) = s.reset(*seed, None, o) {
                    *err = Some(e);
                }
            });
        });
        match slots.into_iter().find_map(|(_, e)| e) {
            Some(e) => Err(e.into()),
            None => Ok(()),
        }
    }

    /// Steps every environment with its row of `actions` (`(n, 3)` float64, boom-tip
    /// increments in m) and writes observations, rewards, terminations, truncations and
    /// outcome codes (indices into `OUTCOMES`, -1 while running) into the arrays given.
    ///
    /// Without `final_obs` (gymnasium's next-step autoreset), an environment whose
    /// episode ended at the previous step is reset instead, its action ignored: reward
    /// 0, not terminated. With `final_obs` (`(n, obs_len)`, same-step autoreset), an
    /// environment whose episode ends in this step writes its last observation there
    /// and is reset at once, `obs` holding the first observation of the next episode.
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (actions, obs, rewards, terminated, truncated, outcomes, final_obs = None))]
    fn step(
        &mut self,
        py: Python<'_>,
        actions: PyReadonlyArray2<'_, f64>,
        mut obs: PyReadwriteArray2<'_, f32>,
        mut rewards: PyReadwriteArray1<'_, f64>,
        mut terminated: PyReadwriteArray1<'_, bool>,
        mut truncated: PyReadwriteArray1<'_, bool>,
        mut outcomes: PyReadwriteArray1<'_, i8>,
        final_obs: Option<PyReadwriteArray2<'_, f32>>,
    ) -> PyResult<()> {
        let n = self.subs.len();
        let d = self.obs_len;
        check_shape("actions", actions.shape(), &[n, 3])?;
        check_shape("obs", obs.shape(), &[n, d])?;
        for (name, shape) in [
            ("rewards", rewards.shape()),
            ("terminated", terminated.shape()),
            ("truncated", truncated.shape()),
            ("outcomes", outcomes.shape()),
        ] {
            check_shape(name, shape, &[n])?;
        }
        let mut final_obs = final_obs;
        if let Some(f) = &final_obs {
            check_shape("final_obs", f.shape(), &[n, d])?;
        }
        let a = actions.as_slice()?;
        if let Some(i) = a.iter().position(|x| !x.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "action of env {} has a component that is not finite: {:?}",
                i / 3,
                &a[(i / 3) * 3..(i / 3) * 3 + 3]
            )));
        }
        let same_step = final_obs.is_some();
        let mut spare = Vec::new();
        let finals: &mut [f32] = match &mut final_obs {
            Some(f) => f.as_slice_mut()?,
            None => {
                spare.resize(n * d, 0.0);
                &mut spare
            }
        };
        let mut slots: Vec<(Slot, &mut [f32])> = a
            .chunks(3)
            .zip(finals.chunks_mut(d))
            .map(|(c, f)| {
                let slot = Slot {
                    action: [c[0], c[1], c[2]],
                    ..Slot::default()
                };
                (slot, f)
            })
            .collect();
        let o = obs.as_slice_mut()?;
        let (subs, pool) = (&mut self.subs, &self.pool);
        py.detach(|| {
            for_each_env(pool, subs, o, &mut slots, &|s, o, (slot, fin)| {
                if s.done {
                    // Streams restart only on reset(seed): the next seed of this one.
                    let _ = s.reset(None, None, o);
                    slot.outcome = -1;
                    return;
                }
                let [x, y, z] = slot.action;
                let step = s.step(Action::TipDelta(DVec3::new(x, y, z)), o);
                slot.reward = step.reward;
                slot.terminated = step.terminated.is_some();
                slot.truncated = step.truncated;
                slot.outcome = outcome_code(step.terminated.as_ref(), step.truncated);
                if same_step && s.done {
                    fin.copy_from_slice(o);
                    let _ = s.reset(None, None, o);
                }
            });
        });
        let (r, te, tr, oc) = (
            rewards.as_slice_mut()?,
            terminated.as_slice_mut()?,
            truncated.as_slice_mut()?,
            outcomes.as_slice_mut()?,
        );
        for (i, (s, _)) in slots.iter().enumerate() {
            r[i] = s.reward;
            te[i] = s.terminated;
            tr[i] = s.truncated;
            oc[i] = s.outcome;
        }
        Ok(())
    }
}

fn check_shape(name: &str, got: &[usize], want: &[usize]) -> PyResult<()> {
    if got == want {
        Ok(())
    } else {
        Err(PyValueError::new_err(format!(
            "{name} has shape {got:?}, expected {want:?}"
        )))
    }
}

/// A Python callable from observation vector to action as a [`Controller`]. A Python
/// error is kept (the episode then holds the tip to its end) and raised after it.
struct PyPolicy {
    policy: Py<PyAny>,
    layout: crane_ppo::ObsLayout,
    buf: Vec<f32>,
    error: Option<PyErr>,
    stats: ControllerStats,
}

impl PyPolicy {
    fn call(&mut self, py: Python<'_>, obs: &Observation) -> PyResult<Action> {
        py.check_signals()?;
        self.layout.write(obs, &mut self.buf);
        let x = PyArray1::from_slice(py, &self.buf);
        let a = self.policy.bind(py).call1((x,))?;
        let v: Vec<f64> = match a.extract::<PyReadonlyArray1<'_, f64>>() {
            Ok(arr) => arr.as_slice()?.to_vec(),
            Err(_) => a.extract::<Vec<f64>>()?,
        };
        Ok(sub::tip_delta(&v)?)
    }
}

impl Controller for PyPolicy {
    fn reset(&mut self, task: &Task, _reference: Option<&Plan>) -> Result<(), CtrlError> {
        self.stats = ControllerStats::default();
        self.buf = vec![0.0; self.layout.len(&task.scenario)];
        Python::attach(|py| {
            let p = self.policy.bind(py);
            if p.hasattr("reset").unwrap_or(false)
                && let Err(e) = p.call_method0("reset")
            {
                self.error.get_or_insert(e);
            }
        });
        Ok(())
    }

    fn act(&mut self, obs: &Observation) -> Action {
        self.stats.decisions += 1;
        if self.error.is_some() {
            return Action::TipTarget(obs.tip_pos);
        }
        match Python::attach(|py| self.call(py, obs)) {
            Ok(a) => a,
            Err(e) => {
                self.error = Some(e);
                Action::TipTarget(obs.tip_pos)
            }
        }
    }

    fn stats(&self) -> ControllerStats {
        self.stats
    }
}

/// Runs registered `planners` (names as `bench-planners --planners`; a PPO model's
/// name stands for all its seeds) and, when given, `policy` (a callable from the
/// observation vector in `layout` to an action, recorded as `policy_name`) on the
/// same `episodes` seeded targets of `scenario`. Returns the text of `episodes.csv`
/// and `summary.csv` as `bench-planners` writes them; with `out`, writes both there.
#[pyfunction(name = "bench")]
#[pyo3(signature = (scenario, planners = None, policy = None, policy_name = "python",
    layout = "paper", episodes = None, seed = None, threads = None, criterion = "set-down",
    overrides = Vec::new(), out = None))]
#[allow(clippy::too_many_arguments)]
fn run_bench(
    py: Python<'_>,
    scenario: &str,
    planners: Option<Vec<String>>,
    policy: Option<Py<PyAny>>,
    policy_name: &str,
    layout: &str,
    episodes: Option<u32>,
    seed: Option<u64>,
    threads: Option<usize>,
    criterion: &str,
    overrides: Vec<String>,
    out: Option<PathBuf>,
) -> PyResult<(String, String)> {
    let s = sub::scenario(scenario, &overrides)?;
    let criterion: Criterion = criterion.parse().map_err(PyValueError::new_err)?;
    let layout = sub::layout(layout)?;
    if planners.as_ref().is_none_or(Vec::is_empty) && policy.is_none() {
        return Err(PyValueError::new_err(
            "nothing to run: give planners, a policy, or both",
        ));
    }
    if let Some(p) = &policy
        && !p.bind(py).is_callable()
    {
        return Err(PyValueError::new_err(
            "policy must be a callable from observation to action",
        ));
    }
    if episodes == Some(0) {
        return Err(PyValueError::new_err("episodes must be at least 1"));
    }
    let cfg = RunConfig {
        episodes: episodes.unwrap_or(s.episodes),
        seed: seed.unwrap_or(s.seed),
        threads: threads
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, NonZeroUsize::get))
            .max(1),
        timings: true,
        criterion,
        traces: crane_bench::trace::Traces::Off,
    };
    let mut records: Vec<EpisodeRecord> = Vec::new();
    if let Some(names) = planners.filter(|v| !v.is_empty()) {
        let registry = Registry::builtin();
        let scenarios = [Arc::clone(&s)];
        let entries = registry
            .select_for(Some(&names), &scenarios)
            .map_err(bench_err)?;
        crane_bench::bench::preflight(&scenarios, &entries).map_err(bench_err)?;
        let s2 = Arc::clone(&s);
        records = py.detach(move || run_scenario(&s2, &entries, &cfg, &|_| {}));
    }
    if let Some(policy) = policy {
        let mut ctrl = PyPolicy {
            policy,
            layout,
            buf: Vec::new(),
            error: None,
            stats: ControllerStats::default(),
        };
        let mut env = SubEnv::new(
            crane_bench::run::with_ending(&s, criterion.ending()),
            layout,
        )?
        .env;
        for e in 0..cfg.episodes {
            let rec = controller_episode(&mut env, &mut ctrl, policy_name, e, &cfg);
            if let Some(err) = ctrl.error.take() {
                return Err(err);
            }
            records.push(rec);
        }
    }
    let summaries = Summary::all(&records);
    let ep = episodes_csv(&records).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    let su = summary_csv(&summaries).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    if let Some(dir) = out {
        let mut files = PendingFiles::default();
        files.add(dir.join("episodes.csv"), ep.clone());
        files.add(dir.join("summary.csv"), su.clone());
        files.commit().map_err(|e| {
            PyRuntimeError::new_err(format!("cannot write into {}: {e}", dir.display()))
        })?;
    }
    let text =
        |b: Vec<u8>| String::from_utf8(b).map_err(|e| PyRuntimeError::new_err(e.to_string()));
    Ok((text(ep)?, text(su)?))
}

/// Records what another controller does.
struct Recorder<'a> {
    inner: &'a mut dyn Controller,
    actions: Vec<[f64; 3]>,
}

impl Controller for Recorder<'_> {
    fn reset(&mut self, task: &Task, reference: Option<&Plan>) -> Result<(), CtrlError> {
        self.actions.clear();
        self.inner.reset(task, reference)
    }

    fn act(&mut self, obs: &Observation) -> Action {
        let a = self.inner.act(obs);
        match a {
            Action::TipDelta(d) => self.actions.push(vec3(d)),
            // As the increment from the observed tip: the same command wherever it is
            // within the step limit (the trackers' holds are increments of zero).
            Action::TipTarget(t) => self.actions.push(vec3(t - obs.tip_pos)),
        }
        a
    }

    fn stats(&self) -> ControllerStats {
        self.inner.stats()
    }
}

/// The boom-tip increments (an `(steps, 3)` list) that registered `planner`'s
/// controller commanded in episode `episode` of `scenario` (its base seed or `seed`),
/// run as the harness runs it by default (the set-down ending), with the episode's outcome
/// label. A tip target is given as the increment from the observed tip: the same
/// command where it lies within the step limit (exact for the tracking controllers).
#[pyfunction]
#[pyo3(signature = (scenario, planner, episode = 0, seed = None, overrides = Vec::new()))]
fn planner_actions(
    py: Python<'_>,
    scenario: &str,
    planner: &str,
    episode: u32,
    seed: Option<u64>,
    overrides: Vec<String>,
) -> PyResult<(Vec<[f64; 3]>, String)> {
    let s = crane_bench::run::with_ending(
        &sub::scenario(scenario, &overrides)?,
        Criterion::default().ending(),
    );
    let registry = Registry::builtin();
    let names = [planner.to_string()];
    let scenarios = [Arc::clone(&s)];
    let entries = registry
        .select_for(Some(&names), &scenarios)
        .map_err(bench_err)?;
    let [entry] = entries.as_slice() else {
        return Err(PyValueError::new_err(format!(
            "`{planner}` names {} planners: name one",
            entries.len()
        )));
    };
    let mut pair = entry
        .build(&s)
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let task = episode_task(&s, seed.unwrap_or(s.seed), episode);
    py.detach(move || {
        let plan = match pair.planner.as_mut() {
            Some(p) => Some(
                p.plan(&task, &pair.budget)
                    .map_err(|e| format!("plan failed: {e}"))?,
            ),
            None => None,
        };
        let mut env = crane_sim::Env::new(task.clone(), crane_sim::SimConfig::default())
            .map_err(|e| e.to_string())?;
        let mut rec = Recorder {
            inner: pair.controller.as_mut(),
            actions: Vec::new(),
        };
        let summary = crane_sim::run_task(&mut env, &mut rec, task, plan.as_ref(), EPISODE_OPTIONS);
        Ok::<_, String>((rec.actions, summary.outcome.label().to_string()))
    })
    .map_err(PyRuntimeError::new_err)
}

/// Steps per second of the Rust environment alone, on one thread, over `actions` (one
/// row of boom-tip increments per step; an ended episode is reset with the seed
/// stream's next seed, as the Python envs do): the baseline of the bindings' benchmark.
#[pyfunction]
#[pyo3(signature = (scenario, actions, seed = 0, layout = "paper"))]
fn rust_steps_per_s(
    py: Python<'_>,
    scenario: &str,
    actions: PyReadonlyArray2<'_, f64>,
    seed: u64,
    layout: &str,
) -> PyResult<f64> {
    let s = sub::scenario(scenario, &[])?;
    let mut env = SubEnv::new(s, sub::layout(layout)?)?;
    check_shape("actions", actions.shape(), &[actions.shape()[0], 3])?;
    let a = actions.as_slice()?.to_vec();
    let mut obs = vec![0.0; env.obs_len()];
    env.reset(Some(seed), None, &mut obs)?;
    let steps = a.len() / 3;
    let t0 = std::time::Instant::now();
    py.detach(|| {
        for c in a.chunks(3) {
            if env.done {
                let _ = env.reset(None, None, &mut obs);
            } else {
                env.step(Action::TipDelta(DVec3::new(c[0], c[1], c[2])), &mut obs);
            }
        }
    });
    Ok(steps as f64 / t0.elapsed().as_secs_f64())
}

/// The module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Sim>()?;
    m.add_class::<VecSim>()?;
    m.add_function(wrap_pyfunction!(run_bench, m)?)?;
    m.add_function(wrap_pyfunction!(planner_actions, m)?)?;
    m.add_function(wrap_pyfunction!(rust_steps_per_s, m)?)?;
    m.add("OUTCOMES", outcome_labels())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
