//! RRT* (Karaman and Frazzoli 2011) in boom-tip space or in joint space
//! ([`crate::config::SearchSpace`]), split as OMPL splits it: the
//! planner [`RrtStar`] (setup, solve), one `Search` per call with its steps (sample,
//! nearest, steer, choose parent, rewire, connect the goal), and a [`Termination`]
//! condition on iterations and wall time.
//!
//! - k-nearest RRT*: each new state looks at its `k = ceil(k_rrt ln n)` nearest nodes,
//!   `k_rrt = e (1 + 1/d)` with `d = 3`; it takes as parent the one giving the cheapest
//!   cost whose edge is valid (candidates sorted by cost, edges checked lazily in that
//!   order, as OMPL's delayed collision checking), then rewires the others through it.
//!   Edge verdicts are cached within the iteration (motions are symmetric).
//! - Goal bias: with probability `goal_bias` the sample is the goal. A new node within
//!   the steering range of the goal tries to connect to it directly. The goal node is a
//!   leaf: never a parent, so rewiring can only shorten its path.
//! - Informed sampling (Gammell et al. 2014), after the first solution: samples come
//!   from the prolate spheroid that holds every state that could shorten the path.
//! - Then the best path is shortcut ([`crate::shortcut`]).
//!
//! The search runs from the lifted start to the pre-goal over the goal
//! ([`crate::problem`]), the states where the envelope with its downward margin is
//! clear; the goal of the search (in the steps above and in the code) is that pre-goal.
//! The returned path is the lift, the
//! shortcut search path and the final vertical descent to the goal; costs include the
//! lift and the descent. In joint space the search runs between the joints of the
//! lifted start (the episode's starting slew, turned towards the target) and of the
//! pre-goal (its slew nearest to the start's),
//! and each edge of the path becomes the tips at its chords' ends.

use std::sync::Arc;
use std::time::Instant;

use crane_core::{Budget, PathPlanner, Plan, PlanError, Scenario, Task};
use glamx::DVec3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::config::{ConfigError, RrtConfig, SearchSpace};
use crate::problem::{ProblemDefinition, ProblemError};
use crate::result::{CostSample, RrtOutcome, RrtSolution, RrtStats, polyline_length};
use crate::shortcut::shortcut;
use crate::space::{InformedSet, JointSpace, TipSpace};
use crate::tree::Tree;
use crate::validity::{Coordinates, Margins, SetupError, SpaceInformation, ValidityChecker};

/// State-space dimension.
const DIM: f64 = 3.0;

/// States closer than this are the same state (m).
const SAME_M: f64 = 1e-9;

/// Why [`RrtStar::solve`] could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RrtError {
    /// The configuration does not fit the task's scenario.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The validity checker could not be built for the scenario.
    #[error("setup: {0}")]
    Setup(#[from] SetupError),
}

/// The checker built for one scenario, kept while tasks of that scenario come.
struct Setup {
    scenario: Arc<Scenario>,
    checker: ValidityChecker,
    /// The joint space, when the search runs in it.
    joints: Option<JointSpace>,
}

/// The RRT* lift path planner. Build it once ([`Self::new`] or
/// [`Self::from_scenario`]) and call [`Self::solve`] (rich result) or
/// [`PathPlanner::plan`] (the harness's [`Plan`]) per task.
pub struct RrtStar {
    config: RrtConfig,
    setup: Option<Setup>,
}

impl std::fmt::Debug for RrtStar {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RrtStar")
            .field("config", &self.config)
            .finish()
    }
}

impl RrtStar {
    /// A planner with `config`, validated.
    pub fn new(config: RrtConfig) -> Result<RrtStar, ConfigError> {
        config.validate()?;
        Ok(RrtStar {
            config,
            setup: None,
        })
    }

    /// A planner configured by `scenario`'s `[planners.rrt]` table (defaults where
    /// absent).
    pub fn from_scenario(scenario: &Scenario) -> Result<RrtStar, ConfigError> {
        Self::new(RrtConfig::from_scenario(scenario)?)
    }

    /// The configuration.
    pub fn config(&self) -> &RrtConfig {
        &self.config
    }

    /// The validity checker for `scenario`, built on first use and kept for the next
    /// tasks of the same scenario (the same `Arc`).
    pub fn checker_for(&mut self, scenario: &Arc<Scenario>) -> Result<&ValidityChecker, RrtError> {
        Ok(&self.setup_for(scenario)?.checker)
    }

    /// The setup for `scenario`, built on first use and kept (see [`Self::checker_for`]).
    fn setup_for(&mut self, scenario: &Arc<Scenario>) -> Result<&Setup, RrtError> {
        let setup = match self.setup.take() {
            Some(s) if Arc::ptr_eq(&s.scenario, scenario) => s,
            _ => {
                let margin = self.config.swing_margin_for(scenario)?;
                let joint = self.config.space == SearchSpace::Joint;
                let chord = if joint { self.config.chord_tol_m } else { 0.0 };
                let margins = Margins {
                    swing_m: margin,
                    below_m: self.config.below_m,
                    safety_m: self.config.safety_m + chord,
                    boom_safety_m: self.config.check_crane.then_some(self.config.boom_safety_m),
                };
                let checker =
                    ValidityChecker::new(scenario, margins, self.config.reach_tolerance_m)?;
                let joints = joint.then(|| {
                    JointSpace::new(&scenario.crane, checker.space.lo.z, self.config.chord_tol_m)
                });
                Setup {
                    scenario: Arc::clone(scenario),
                    checker,
                    joints,
                }
            }
        };
        Ok(self.setup.insert(setup))
    }

    /// Plans a path for `task` within `budget`: validates the start and the goal
    /// (invalid ones are reported, not searched), runs RRT* from the lifted start to
    /// the pre-goal until the budget's iterations or time run out, then shortcuts the
    /// best path and appends the final descent to the goal.
    ///
    /// With the same config, task and an iteration budget that ends the search before
    /// the time budget does, the result is the same, bit for bit.
    pub fn solve(&mut self, task: &Task, budget: &Budget) -> Result<RrtSolution, RrtError> {
        let t0 = Instant::now();
        let config = self.config.clone();
        let setup = self.setup_for(&task.scenario)?;
        let checker = &setup.checker;
        let pd = match ProblemDefinition::new(task, checker, config.lift_m) {
            Ok(pd) => pd,
            Err(e) => return Ok(invalid_problem(e, t0, checker.envelope.swing_angle_rad)),
        };
        let rng = ChaCha8Rng::seed_from_u64(mix_seeds(config.seed, task.seed));
        let coords = match &setup.joints {
            Some(js) => Coordinates::Joint(js),
            None => Coordinates::Tip,
        };
        let mut search = Search::new(&config, checker, coords, &pd, rng, t0, budget);
        search.stats.setup_s = t0.elapsed().as_secs_f64();
        search.run();
        Ok(search.finish())
    }
}

impl PathPlanner for RrtStar {
    fn plan(&mut self, task: &Task, budget: &Budget) -> Result<Plan, PlanError> {
        self.solve(task, budget)
            .map_err(|e| PlanError::Config(e.to_string()))?
            .to_plan()
    }
}

fn invalid_problem(e: ProblemError, t0: Instant, swing_envelope_rad: f64) -> RrtSolution {
    let outcome = match e {
        ProblemError::InvalidStart(why) => RrtOutcome::InvalidStart(why),
        ProblemError::InvalidGoal(why) => RrtOutcome::InvalidGoal(why),
    };
    let s = t0.elapsed().as_secs_f64();
    RrtSolution {
        outcome,
        waypoints: Vec::new(),
        length_m: 0.0,
        min_clearance_m: None,
        stats: RrtStats {
            setup_s: s,
            total_s: s,
            ..RrtStats::default()
        },
        swing_envelope_rad,
    }
}

/// SplitMix64 finaliser.
fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The search's seed from the config's and the task's.
fn mix_seeds(config_seed: u64, task_seed: u64) -> u64 {
    splitmix(config_seed ^ splitmix(task_seed))
}

/// When a search stops: after `max_iterations` iterations or at `deadline`.
#[derive(Debug, Clone, Copy)]
pub struct Termination {
    deadline: Instant,
    max_iterations: u64,
}

impl Termination {
    /// The budget counted from `start`.
    pub fn new(start: Instant, budget: &Budget) -> Termination {
        let deadline = start
            .checked_add(budget.max_time)
            .unwrap_or_else(|| start + std::time::Duration::from_secs(86_400 * 365));
        Termination {
            deadline,
            max_iterations: budget.max_iterations,
        }
    }

    /// Whether the search must stop after `iterations` iterations.
    pub fn reached(&self, iterations: u64) -> bool {
        iterations >= self.max_iterations || Instant::now() >= self.deadline
    }
}

/// One call's search state.
struct Search<'a> {
    cfg: &'a RrtConfig,
    si: SpaceInformation<'a>,
    pd: &'a ProblemDefinition,
    tree: Tree,
    /// The search's root and goal states (the lifted start and the pre-goal).
    root: DVec3,
    target: DVec3,
    /// The lift's and the descent's costs in the search's metric.
    descent_cost: f64,
    /// The steering range in the search's metric.
    range: f64,
    rng: ChaCha8Rng,
    informed: InformedSet,
    termination: Termination,
    t0: Instant,
    /// The goal's node, once reached.
    goal: Option<u32>,
    /// The node nearest the goal and its distance (m).
    closest: (u32, f64),
    k_rrt: f64,
    /// Neighbours of the current new state: (squared distance, id).
    nbrs: Vec<(f64, u32)>,
    /// Edge verdicts for `nbrs` found in this iteration.
    verdict: Vec<Option<bool>>,
    stats: RrtStats,
}

impl<'a> Search<'a> {
    fn new(
        cfg: &'a RrtConfig,
        checker: &'a ValidityChecker,
        coords: Coordinates<'a>,
        pd: &'a ProblemDefinition,
        rng: ChaCha8Rng,
        t0: Instant,
        budget: &Budget,
    ) -> Search<'a> {
        let (root, target, lift_cost, descent_cost, range) = match coords {
            Coordinates::Tip => (pd.start, pd.pre_goal, pd.lift_m, pd.descent_m, cfg.range_m),
            Coordinates::Joint(js) => {
                let rest = js.state_at_tip(pd.rest, pd.start_slew_rad);
                let root = js.state_at_tip(pd.start, js.joints(rest).slew_rad);
                let slew = js.joints(root).slew_rad;
                let target = js.state_at_tip(pd.pre_goal, slew);
                let goal = js.state_at_tip(pd.goal, js.joints(target).slew_rad);
                (
                    root,
                    target,
                    rest.distance(root),
                    target.distance(goal),
                    cfg.joint_range_s,
                )
            }
        };
        let tree = Tree::new(root, lift_cost);
        Search {
            cfg,
            si: SpaceInformation::new(checker, coords),
            pd,
            tree,
            root,
            target,
            descent_cost,
            range,
            rng,
            informed: InformedSet::new(root, target),
            termination: Termination::new(t0, budget),
            t0,
            goal: None,
            closest: (0, root.distance(target)),
            k_rrt: std::f64::consts::E * (1.0 + 1.0 / DIM),
            nbrs: Vec::new(),
            verdict: Vec::new(),
            stats: RrtStats::default(),
        }
    }

    fn run(&mut self) {
        self.try_connect_goal(0);
        self.record_cost();
        while !self.termination.reached(self.stats.iterations) {
            self.stats.iterations += 1;
            self.iterate();
            self.record_cost();
        }
    }

    /// One RRT* iteration: sample, nearest, steer, choose parent, add, rewire.
    fn iterate(&mut self) {
        let sample = self.sample();
        let Some((near, _)) = self.tree.kd.nearest(sample, self.goal) else {
            return;
        };
        let x_new = TipSpace::steer(self.tree.pos[near as usize], sample, self.range);
        let at_goal = x_new.distance(self.target) < SAME_M;
        if at_goal && self.goal.is_some() {
            self.improve_goal();
            return;
        }
        if !self.si.state_valid(x_new) {
            return;
        }
        self.find_neighbours(x_new, near);
        let Some((parent, cost)) = self.choose_parent(x_new) else {
            return;
        };
        let id = self.tree.add(x_new, parent, cost);
        if at_goal {
            self.goal = Some(id);
            return;
        }
        self.rewire(id);
        self.note_closest(id);
        self.try_connect_goal(id);
    }

    /// The search's goal (the pre-goal) with probability `goal_bias`, else a uniform
    /// state of the reach, or of the informed set once a path is known.
    fn sample(&mut self) -> DVec3 {
        if self.rng.random::<f64>() < self.cfg.goal_bias {
            return self.target;
        }
        let si = &self.si;
        let informed = match self.goal {
            Some(g) if self.cfg.informed => {
                let c = self.tree.cost[g as usize] - self.tree.cost[0];
                self.informed
                    .sample(c, |x| si.within_bounds(x), &mut self.rng)
            }
            _ => None,
        };
        informed
            .or_else(|| si.sample_uniform(&mut self.rng))
            .unwrap_or(self.target)
    }

    /// The `k = ceil(k_rrt ln n)` nearest nodes of `x`, `near` always among them.
    fn find_neighbours(&mut self, x: DVec3, near: u32) {
        let n = self.tree.len() as f64;
        let k = ((self.k_rrt * n.ln()).ceil() as usize).max(1);
        self.tree.kd.k_nearest(x, k, &mut self.nbrs);
        if !self.nbrs.iter().any(|e| e.1 == near) {
            let d = self.tree.pos[near as usize].distance_squared(x);
            self.nbrs.push((d, near));
        }
        self.verdict.clear();
        self.verdict.resize(self.nbrs.len(), None);
    }

    /// The neighbour through which `x` is cheapest with a valid edge, and that cost.
    fn choose_parent(&mut self, x: DVec3) -> Option<(u32, f64)> {
        let mut order: Vec<(f64, usize)> = self
            .nbrs
            .iter()
            .enumerate()
            .filter(|(_, e)| Some(e.1) != self.goal)
            .map(|(i, e)| (self.tree.cost[e.1 as usize] + e.0.sqrt(), i))
            .collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (cost, i) in order {
            let id = self.nbrs[i].1;
            let ok = self.si.motion_valid(self.tree.pos[id as usize], x);
            self.verdict[i] = Some(ok);
            if ok {
                return Some((id, cost));
            }
        }
        None
    }

    /// Re-parents every neighbour that is cheaper through `id`.
    fn rewire(&mut self, id: u32) {
        let x = self.tree.pos[id as usize];
        let base = self.tree.cost[id as usize];
        let parent = self.tree.parent[id as usize];
        for i in 0..self.nbrs.len() {
            let (d2, j) = self.nbrs[i];
            if j == parent || j == id {
                continue;
            }
            let c = base + d2.sqrt();
            if c >= self.tree.cost[j as usize] - SAME_M {
                continue;
            }
            let ok = match self.verdict[i] {
                Some(v) => v,
                None => self.si.motion_valid(x, self.tree.pos[j as usize]),
            };
            if ok {
                self.tree.reparent(j, id, c);
                self.stats.rewires += 1;
            }
        }
    }

    /// Connects the goal to node `id` when none is connected yet and it is in range.
    fn try_connect_goal(&mut self, id: u32) {
        if self.goal.is_some() {
            return;
        }
        let x = self.tree.pos[id as usize];
        let d = x.distance(self.target);
        if d <= self.range && self.si.motion_valid(x, self.target) {
            let cost = self.tree.cost[id as usize] + d;
            self.goal = Some(self.tree.add(self.target, id, cost));
        }
    }

    /// A goal sample once the goal is connected: re-parent the goal to the cheapest of
    /// its neighbours that improves it.
    fn improve_goal(&mut self) {
        let Some(g) = self.goal else {
            return;
        };
        let goal = self.target;
        let n = self.tree.len() as f64;
        let k = ((self.k_rrt * n.ln()).ceil() as usize).max(1) + 1;
        self.tree.kd.k_nearest(goal, k, &mut self.nbrs);
        let current = self.tree.cost[g as usize];
        let mut order: Vec<(f64, u32)> = self
            .nbrs
            .iter()
            .filter(|e| e.1 != g)
            .map(|e| (self.tree.cost[e.1 as usize] + e.0.sqrt(), e.1))
            .filter(|(c, _)| *c < current - SAME_M)
            .collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (cost, j) in order {
            if self.si.motion_valid(self.tree.pos[j as usize], goal) {
                self.tree.reparent(g, j, cost);
                self.stats.rewires += 1;
                return;
            }
        }
    }

    fn note_closest(&mut self, id: u32) {
        let d = self.tree.pos[id as usize].distance(self.target);
        if d < self.closest.1 {
            self.closest = (id, d);
        }
    }

    /// Appends to the cost history when the best path improved.
    fn record_cost(&mut self) {
        let Some(g) = self.goal else {
            return;
        };
        let cost = self.tree.cost[g as usize] + self.descent_cost;
        let improved = self
            .stats
            .cost_history
            .last()
            .is_none_or(|last| cost < last.cost_m - SAME_M);
        if !improved {
            return;
        }
        let time_s = self.t0.elapsed().as_secs_f64();
        if self.stats.first_solution_s.is_none() {
            self.stats.first_solution_s = Some(time_s);
            self.stats.first_solution_iteration = Some(self.stats.iterations);
        }
        self.stats.cost_history.push(CostSample {
            time_s,
            iteration: self.stats.iterations,
            cost_m: cost,
        });
    }

    /// The outcome and the path: shortcut, with the lift in front and (for an exact
    /// solution) the descent behind, measured.
    fn finish(mut self) -> RrtSolution {
        self.stats.search_s = self.t0.elapsed().as_secs_f64() - self.stats.setup_s;
        let post = Instant::now();
        let (outcome, mut path) = self.best_path();
        self.stats.tree_cost_m = self
            .goal
            .map(|g| self.tree.cost[g as usize] + self.descent_cost);
        let si = &mut self.si;
        shortcut(
            &mut path,
            self.cfg.shortcut_attempts,
            &mut self.rng,
            |a, b| si.motion_valid(a, b),
        );
        let mut waypoints = Vec::with_capacity(path.len() + 2);
        waypoints.push(self.pd.rest);
        if let Some(first) = path.first() {
            waypoints.push(self.si.tip(*first));
        }
        for w in path.windows(2) {
            self.si.edge_tips(w[0], w[1], &mut waypoints);
        }
        if outcome == RrtOutcome::Exact && self.pd.descent_m > 0.0 {
            waypoints.push(self.pd.goal);
        }
        let length_m = polyline_length(&waypoints);
        let min_clearance_m = Some(self.path_clearance(&waypoints));
        self.stats.tree_nodes = self.tree.len();
        self.stats.state_checks = self.si.state_checks;
        self.stats.motion_checks = self.si.motion_checks;
        self.stats.post_s = post.elapsed().as_secs_f64();
        self.stats.total_s = self.t0.elapsed().as_secs_f64();
        RrtSolution {
            outcome,
            waypoints,
            length_m,
            min_clearance_m,
            stats: self.stats,
            swing_envelope_rad: self.si.checker.envelope.swing_angle_rad,
        }
    }

    fn best_path(&self) -> (RrtOutcome, Vec<DVec3>) {
        if let Some(g) = self.goal {
            return (RrtOutcome::Exact, self.tree.path_to(g));
        }
        let (id, d) = self.closest;
        if id == 0 {
            (RrtOutcome::Timeout, vec![self.root])
        } else {
            (
                RrtOutcome::Approximate { distance_m: d },
                self.tree.path_to(id),
            )
        }
    }

    /// The exact load's smallest clearance after the lift (the descent included),
    /// sampled every `clearance_step_m` along the path (m).
    fn path_clearance(&self, waypoints: &[DVec3]) -> f64 {
        let checker = self.si.checker;
        let step = self.cfg.clearance_step_m;
        let mut best = f64::INFINITY;
        for w in waypoints.windows(2).skip(1) {
            let n = (w[0].distance(w[1]) / step).ceil().max(1.0) as usize;
            for k in 0..=n {
                let p = w[0].lerp(w[1], k as f64 / n as f64);
                best = checker.clearance(&checker.exact, p, None, best);
            }
        }
        if best.is_finite() {
            best
        } else {
            checker.clearance(&checker.exact, self.pd.start, None, f64::INFINITY)
        }
    }
}
