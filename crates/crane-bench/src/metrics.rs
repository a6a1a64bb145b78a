//! Per-episode records and per-(scenario, planner) summaries.

use crane_core::{DVec3, Outcome};
use crane_sim::{EpisodeMetrics, EpisodeSummary};

/// How an episode of the harness ended: the kinds of [`Outcome`] and `error` (the
/// planner could not be built, or it failed or panicked). `episodes.csv` writes it as
/// its [`label`](Self::label).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum RecordOutcome {
    /// [`Outcome::Reached`].
    #[default]
    Reached,
    /// [`Outcome::Collision`] (what was hit is the record's `detail`).
    Collision,
    /// [`Outcome::SwingLimit`].
    SwingLimit,
    /// [`Outcome::Timeout`].
    Timeout,
    /// [`Outcome::Unreachable`].
    Unreachable,
    /// [`Outcome::PlanFailed`].
    PlanFailed,
    /// [`Outcome::SimDiverged`].
    SimDiverged,
    /// The planner could not be built, or it failed or panicked (the message is the
    /// record's `detail`).
    Error,
}

impl RecordOutcome {
    /// Every outcome, in the order of the docs.
    pub const ALL: [RecordOutcome; 8] = [
        RecordOutcome::Reached,
        RecordOutcome::Collision,
        RecordOutcome::SwingLimit,
        RecordOutcome::Timeout,
        RecordOutcome::Unreachable,
        RecordOutcome::PlanFailed,
        RecordOutcome::SimDiverged,
        RecordOutcome::Error,
    ];

    /// The kind of a simulated episode's outcome.
    pub fn of(outcome: &Outcome) -> RecordOutcome {
        match outcome {
            Outcome::Reached => RecordOutcome::Reached,
            Outcome::Collision { .. } => RecordOutcome::Collision,
            Outcome::SwingLimit => RecordOutcome::SwingLimit,
            Outcome::Timeout => RecordOutcome::Timeout,
            Outcome::Unreachable => RecordOutcome::Unreachable,
            Outcome::PlanFailed => RecordOutcome::PlanFailed,
            Outcome::SimDiverged => RecordOutcome::SimDiverged,
        }
    }

    /// The name in the `outcome` column of `episodes.csv` ([`Outcome::label`] for the
    /// simulated kinds).
    pub fn label(self) -> &'static str {
        match self {
            RecordOutcome::Reached => "reached",
            RecordOutcome::Collision => "collision",
            RecordOutcome::SwingLimit => "swing_limit",
            RecordOutcome::Timeout => "timeout",
            RecordOutcome::Unreachable => "unreachable",
            RecordOutcome::PlanFailed => "plan_failed",
            RecordOutcome::SimDiverged => "sim_diverged",
            RecordOutcome::Error => "error",
        }
    }
}

impl std::fmt::Display for RecordOutcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.label())
    }
}

/// A name that is not one of the [`RecordOutcome`] labels.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "unknown outcome `{0}` (one of reached, collision, swing_limit, timeout, unreachable, plan_failed, sim_diverged, error)"
)]
pub struct UnknownOutcome(pub String);

impl std::str::FromStr for RecordOutcome {
    type Err = UnknownOutcome;

    /// Reads an `outcome` column back.
    fn from_str(s: &str) -> Result<RecordOutcome, UnknownOutcome> {
        RecordOutcome::ALL
            .into_iter()
            .find(|o| o.label() == s)
            .ok_or_else(|| UnknownOutcome(s.to_string()))
    }
}

impl serde::Serialize for RecordOutcome {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.label())
    }
}

impl<'de> serde::Deserialize<'de> for RecordOutcome {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<RecordOutcome, D::Error> {
        String::deserialize(d)?
            .parse()
            .map_err(serde::de::Error::custom)
    }
}

/// One episode's row of `episodes.csv`, and of a shard's `records.bin`: the fields in
/// the order of the columns, each with its cell's format (`crane_core::cells`); the
/// runner's [`EpisodeMetrics`] sit in the middle, their columns inline. A field added
/// here (or to [`EpisodeMetrics`]) is a column of both, read back by both, with
/// nothing else to change.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct EpisodeRecord {
    /// Scenario name.
    pub scenario: String,
    /// Planner name.
    pub planner: String,
    /// Episode number within the scenario (0-based).
    pub episode: u32,
    /// The target's seed.
    pub seed: u64,
    /// Target of the payload centre (m): `target_x_m`, `target_y_m`, `target_z_m`.
    #[serde(with = "crate::table::target")]
    pub target: DVec3,
    /// How the episode ended.
    pub outcome: RecordOutcome,
    /// Whether the episode counts as a success under the run's criterion.
    #[serde(with = "crane_core::cells::flag")]
    pub success: bool,
    /// What the runner measured (and the planning time).
    pub metrics: EpisodeMetrics,
    /// What was hit, for collisions; the error message for errors.
    pub detail: String,
    /// The task's transport-time lower bound on this crane
    /// (`crane_core::transport_time_lower_bound`, s).
    #[serde(with = "crane_core::cells::dp2")]
    pub time_lb_s: f64,
    /// Time to reach the target over its lower bound (NaN when it did not reach).
    #[serde(with = "crane_core::cells::dp3")]
    pub time_ratio: f64,
    /// The payload reached the target (the paper's criterion).
    #[serde(with = "crane_core::cells::flag")]
    pub reached: bool,
    /// The payload was placed: within the placement limits at the end of the placement
    /// window after reaching (the scenario's `[success]`).
    #[serde(with = "crane_core::cells::flag")]
    pub placed: bool,
    /// Distance from the payload centre to the target at the end of the placement window
    /// (m; NaN without one).
    #[serde(with = "crane_core::cells::dp4")]
    pub settle_error_m: f64,
    /// Payload speed at the end of the placement window (m/s; NaN without one).
    #[serde(with = "crane_core::cells::dp4")]
    pub payload_speed_m_s: f64,
    /// Time to placement: from which the payload stayed within the limits to the end of
    /// the window (s; NaN when not placed).
    #[serde(with = "crane_core::cells::dp2")]
    pub place_time_s: f64,
    /// The task's placement time lower bound
    /// (`crane_core::placement_time_lower_bound`, s).
    #[serde(with = "crane_core::cells::dp2")]
    pub place_lb_s: f64,
    /// Time to placement over its lower bound (NaN when not placed).
    #[serde(with = "crane_core::cells::dp3")]
    pub place_time_ratio: f64,
    /// Speed of the payload's first touchdown on its support (m/s; NaN without one).
    #[serde(with = "crane_core::cells::dp4")]
    pub touchdown_speed_m_s: f64,
    /// Time of the first touchdown (s since the start; NaN without one).
    #[serde(with = "crane_core::cells::dp2")]
    pub touchdown_time_s: f64,
    /// The payload was set down: at rest on its support within the set-down limits at
    /// the end of the set-down window (the scenario's `[success]`).
    #[serde(with = "crane_core::cells::flag")]
    pub set_down: bool,
    /// Distance from the payload centre to its resting pose below the target at the end
    /// of the set-down window (m; NaN without one).
    #[serde(with = "crane_core::cells::dp4")]
    pub set_down_error_m: f64,
    /// The crane operator's cycle: from the start to the load resting, the first time
    /// from which it rested within the limits to the end of the window (s; NaN when not
    /// set down).
    #[serde(with = "crane_core::cells::dp2")]
    pub set_down_time_s: f64,
    /// The task's set-down time lower bound (`crane_core::set_down_time_lower_bound`,
    /// s).
    #[serde(with = "crane_core::cells::dp2")]
    pub set_down_lb_s: f64,
    /// Set-down time over its lower bound (NaN when not set down).
    #[serde(with = "crane_core::cells::dp3")]
    pub set_down_time_ratio: f64,
    /// The joint-limit trapezoid between the exact poses over start and target
    /// (`crane_core::time_reference`, s): a reference, not a bound.
    #[serde(with = "crane_core::cells::dp2")]
    pub time_ref_s: f64,
    /// The cycle (set-down time, or the time to target without a set-down ending) over
    /// `time_ref_s` (NaN when it did not end so).
    #[serde(with = "crane_core::cells::dp3")]
    pub time_ref_ratio: f64,
    /// Steps up to the end or the first reach whose swing passed the plan's swing
    /// envelope; none (an empty cell) for planners whose plan assumes none.
    pub envelope_exceeded_steps: Option<u32>,
    /// The episode's trace at `f32` precision, kept for plots (not a column: a shard's
    /// records carry it beside the record).
    #[serde(skip)]
    pub trace: Vec<crane_sim::TraceSample>,
    /// The full trace, for the episodes a run traces (`--traces`); taken out and
    /// written to `traces/` with the rest of the run's files.
    #[serde(skip)]
    pub full: Option<Box<crate::trace::EpisodeTrace>>,
}

/// Which episodes count as successes in the rates, the plots and the time and swing
/// medians.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Criterion {
    /// The payload came within the reach tolerance of the target (the paper's criterion).
    Reach,
    /// The payload was placed (the scenario's `[success]`): reached, then within the
    /// placement limits at the end of the placement window (the hover ending).
    Place,
    /// The payload was set down (the scenario's `[success]`): reached, lowered onto its
    /// support, and at rest there at the end of the set-down window.
    #[default]
    SetDown,
}

impl Criterion {
    /// The name on the command line and in meta.json.
    pub fn name(self) -> &'static str {
        match self {
            Criterion::Reach => "reach",
            Criterion::Place => "place",
            Criterion::SetDown => "set-down",
        }
    }

    /// The ending the episodes run with under this criterion: the hover ending for the
    /// placement, the set-down for the others (the reach is decided before the ending).
    pub fn ending(self) -> crane_core::Ending {
        match self {
            Criterion::Place => crane_core::Ending::Hover,
            Criterion::Reach | Criterion::SetDown => crane_core::Ending::SetDown,
        }
    }
}

impl std::str::FromStr for Criterion {
    type Err = String;

    fn from_str(s: &str) -> Result<Criterion, String> {
        match s {
            "reach" => Ok(Criterion::Reach),
            "place" => Ok(Criterion::Place),
            "set-down" => Ok(Criterion::SetDown),
            other => Err(format!(
                "`{other}` is not a success criterion (reach, place, set-down)"
            )),
        }
    }
}

impl EpisodeRecord {
    /// Whether the episode counts as a success under the run's criterion.
    pub fn success(&self) -> bool {
        self.success
    }

    /// Sets the task's set-down time lower bound and time reference, and the ratios over
    /// them.
    pub fn set_cycle_bounds(&mut self, set_down_lb_s: f64, time_ref_s: f64) {
        self.set_down_lb_s = set_down_lb_s;
        self.time_ref_s = time_ref_s;
        self.set_down_time_ratio = if self.set_down && set_down_lb_s > 0.0 {
            self.set_down_time_s / set_down_lb_s
        } else {
            f64::NAN
        };
        let cycle = if self.set_down {
            self.set_down_time_s
        } else if self.placed {
            self.place_time_s
        } else {
            f64::NAN
        };
        self.time_ref_ratio = if time_ref_s > 0.0 {
            cycle / time_ref_s
        } else {
            f64::NAN
        };
    }

    /// Sets the task's transport-time (reach) and placement lower bounds and the time
    /// ratios over them.
    pub fn set_time_bound(&mut self, time_lb_s: f64, place_lb_s: f64) {
        self.time_lb_s = time_lb_s;
        self.place_lb_s = place_lb_s;
        self.time_ratio = if self.reached && time_lb_s > 0.0 {
            self.metrics.time_s / time_lb_s
        } else {
            f64::NAN
        };
        self.place_time_ratio = if self.placed && place_lb_s > 0.0 {
            self.place_time_s / place_lb_s
        } else {
            f64::NAN
        };
    }

    /// A record from a simulated episode, its success judged by `criterion`; the
    /// planning time is the metrics' `plan_ms`, the time bound unset (NaN, see
    /// [`Self::set_time_bound`]).
    pub fn from_summary(
        ids: (&str, &str, u32, u64, DVec3),
        s: EpisodeSummary,
        criterion: Criterion,
    ) -> EpisodeRecord {
        let m = &s.metrics;
        let hit = |with: &str, by: &str| match &s.impact {
            Some(t) if t.outside_m > 0.0 => format!(
                "{by} hit {with} at {:.2} m/s, {:.2} m outside the target region",
                t.speed_m_s, t.outside_m
            ),
            Some(t) if t.below_top_m > crane_sim::SUPPORT_TOP_TOL_M => format!(
                "{by} hit {with} at {:.2} m/s, {:.2} m below its top under the target",
                t.speed_m_s, t.below_top_m
            ),
            Some(t) => format!(
                "{by} hit {with} at {:.2} m/s, faster than the touchdown limit",
                t.speed_m_s
            ),
            None => format!("{by} hit {with}"),
        };
        let mut detail = match &s.outcome {
            Outcome::Collision { with, by } => hit(with, by),
            Outcome::Reached => String::new(),
            Outcome::SwingLimit => format!(
                "the swing reached {:.1} deg, past the scenario's limit (theta_thr)",
                m.max_swing_deg
            ),
            Outcome::Timeout => format!(
                "timeout after {} steps ({:.1} s), {:.2} m from the target",
                m.steps, m.time_s, m.final_error_m
            ),
            Outcome::Unreachable => "the target is outside the crane's reach".into(),
            Outcome::PlanFailed => "no plan, or the controller refused the task".into(),
            Outcome::SimDiverged => "the simulation diverged (a body moved too fast)".into(),
        };
        let reached = s.outcome == Outcome::Reached;
        let p = s.placement.as_ref();
        let placed = p.is_some_and(|p| p.placed);
        if let Some(p) = p
            && !p.placed
        {
            detail = match &p.ended_by {
                Some(Outcome::Collision { with, by }) => {
                    format!("after reaching: {}", hit(with, by))
                }
                Some(o) => format!("after reaching: {o}"),
                None => format!(
                    "not placed: {:.2} m from the target, swing {:.1} deg, payload at {:.2} m/s after the placement window",
                    p.error_m, p.residual_swing_deg, p.payload_speed_m_s
                ),
            };
        }
        let d = s.set_down.as_ref();
        let set_down = d.is_some_and(|d| d.set_down);
        if let Some(d) = d
            && !d.set_down
        {
            detail = match (&d.ended_by, d.touchdown) {
                (Some(Outcome::Collision { with, by }), _) => {
                    format!("after reaching: {}", hit(with, by))
                }
                (Some(o), _) => format!("after reaching: {o}"),
                (None, None) => "no touchdown within the set-down window".to_string(),
                (None, Some(_)) => format!(
                    "not at rest: {:.2} m from the resting pose, sling at {:.0} % of the weight, payload at {:.2} m/s after the settle window",
                    d.error_m,
                    100.0 * d.tension,
                    d.payload_speed_m_s
                ),
            };
        }
        let touchdown = d.and_then(|d| d.touchdown);
        EpisodeRecord {
            scenario: ids.0.to_string(),
            planner: ids.1.to_string(),
            episode: ids.2,
            seed: ids.3,
            target: ids.4,
            outcome: RecordOutcome::of(&s.outcome),
            success: match criterion {
                Criterion::Reach => reached,
                Criterion::Place => placed,
                Criterion::SetDown => set_down,
            },
            metrics: s.metrics,
            detail,
            time_lb_s: f64::NAN,
            time_ratio: f64::NAN,
            reached,
            placed,
            settle_error_m: p.map_or(f64::NAN, |p| p.error_m),
            payload_speed_m_s: p.map_or(f64::NAN, |p| p.payload_speed_m_s),
            place_time_s: p.and_then(|p| p.time_s).unwrap_or(f64::NAN),
            place_lb_s: f64::NAN,
            place_time_ratio: f64::NAN,
            touchdown_speed_m_s: touchdown.map_or(f64::NAN, |t| t.speed_m_s),
            touchdown_time_s: touchdown.map_or(f64::NAN, |t| t.time_s),
            set_down,
            set_down_error_m: d.map_or(f64::NAN, |d| d.error_m),
            set_down_time_s: d.and_then(|d| d.time_s).unwrap_or(f64::NAN),
            set_down_lb_s: f64::NAN,
            set_down_time_ratio: f64::NAN,
            time_ref_s: f64::NAN,
            time_ref_ratio: f64::NAN,
            envelope_exceeded_steps: s.envelope_exceeded_steps,
            // Kept at f32 precision, as shards store them (crate::shard), so that merged
            // shards draw the plots of the whole run.
            trace: s.trace.into_iter().map(crate::shard::at_f32).collect(),
            full: None,
        }
    }

    /// A record of an episode that failed with an error or a panic inside the planner.
    pub fn error(ids: (&str, &str, u32, u64, DVec3), message: String) -> EpisodeRecord {
        let mut r = Self::from_summary(
            ids,
            EpisodeSummary::before_start(Outcome::PlanFailed, f64::INFINITY),
            Criterion::Reach,
        );
        r.outcome = RecordOutcome::Error;
        r.detail = message;
        r
    }
}

/// One row of `summary.csv`: the fields in the order of the columns, each with its
/// cell's format (see [`EpisodeRecord`]).
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Planner name.
    pub planner: String,
    /// Episodes run.
    pub episodes: u32,
    /// Episodes that succeeded under the run's criterion.
    pub successes: u32,
    /// successes / episodes.
    #[serde(with = "crane_core::cells::dp4")]
    pub success_rate: f64,
    /// Lower end of the 95 % Wilson interval.
    #[serde(with = "crane_core::cells::dp4")]
    pub success_ci_low: f64,
    /// Upper end of the 95 % Wilson interval.
    #[serde(with = "crane_core::cells::dp4")]
    pub success_ci_high: f64,
    /// Time to target over successes: median, first and third quartile (s).
    #[serde(with = "crate::table::time_s_quartiles")]
    pub time_s: [f64; 3],
    /// Largest swing over successes: median, q1, q3 (deg).
    #[serde(with = "crate::table::max_swing_quartiles")]
    pub max_swing_deg: [f64; 3],
    /// Mean planning time (ms).
    #[serde(with = "crane_core::cells::dp3")]
    pub plan_ms_mean: f64,
    /// Mean decision time (us).
    #[serde(with = "crane_core::cells::dp2")]
    pub act_us_mean: f64,
    /// Median over the episodes that reached the target of the time to target over its
    /// lower bound.
    #[serde(with = "crane_core::cells::dp3")]
    pub time_ratio_median: f64,
    /// Share of the episodes that reached the target, with its 95 % Wilson interval.
    #[serde(with = "crate::table::reach_rate")]
    pub reach_rate: [f64; 3],
    /// Share of the episodes that placed the payload, with its 95 % Wilson interval.
    #[serde(with = "crate::table::placement_rate")]
    pub placement_rate: [f64; 3],
    /// Median over placed episodes of the time to placement over its lower bound.
    #[serde(with = "crane_core::cells::dp3")]
    pub place_time_ratio_median: f64,
    /// Share of the episodes that set the payload down, with its 95 % Wilson interval.
    #[serde(with = "crate::table::set_down_rate")]
    pub set_down_rate: [f64; 3],
    /// Median over set-down episodes of the crane operator's cycle (s).
    #[serde(with = "crane_core::cells::dp3")]
    pub set_down_time_s_median: f64,
    /// Median over set-down episodes of the touchdown speed (m/s).
    #[serde(with = "crane_core::cells::dp4")]
    pub touchdown_speed_median: f64,
    /// Median over set-down episodes of the set-down time over its lower bound.
    #[serde(with = "crane_core::cells::dp3")]
    pub set_down_time_ratio_median: f64,
    /// Median over the episodes with a cycle (set down, or placed) of the cycle over
    /// the time reference.
    #[serde(with = "crane_core::cells::dp3")]
    pub time_ref_ratio_median: f64,
    /// Of the episodes whose plan assumed a swing envelope, the share in which the swing
    /// left it at least once (NaN when no plan assumed one).
    #[serde(with = "crane_core::cells::dp4")]
    pub envelope_exceeded_rate: f64,
    /// Median swing at the end (at the end of the placement window where there is one)
    /// over the successful episodes (deg).
    #[serde(with = "crane_core::cells::dp4")]
    pub residual_swing_deg_median: f64,
}

/// The 95 % Wilson score interval of `k` successes in `n` trials.
pub fn wilson(k: u32, n: u32) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let z = 1.959_963_984_540_054_f64;
    let n = f64::from(n);
    let p = f64::from(k) / n;
    let z2 = z * z;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = z * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt() / (1.0 + z2 / n);
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// Median and quartiles (linear interpolation between order statistics); NaN when
/// `xs` is empty.
pub fn quartiles(xs: &[f64]) -> [f64; 3] {
    if xs.is_empty() {
        return [f64::NAN; 3];
    }
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    let q = |p: f64| {
        let h = p * (v.len() - 1) as f64;
        let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
        v[lo] + (h - lo as f64) * (v[hi] - v[lo])
    };
    [q(0.5), q(0.25), q(0.75)]
}

/// `k` of `n` as a share with its 95 % Wilson interval `[rate, low, high]`.
fn rate(k: usize, n: u32) -> [f64; 3] {
    let (lo, hi) = wilson(k as u32, n);
    let r = if n == 0 { 0.0 } else { k as f64 / f64::from(n) };
    [r, lo, hi]
}

/// The median of `value` over the records that `keep` accepts (NaN over none).
fn median_of(
    records: &[&EpisodeRecord],
    keep: impl Fn(&EpisodeRecord) -> bool,
    value: impl Fn(&EpisodeRecord) -> f64,
) -> f64 {
    let xs: Vec<f64> = records
        .iter()
        .filter(|r| keep(r))
        .map(|r| value(r))
        .collect();
    quartiles(&xs)[0]
}

fn mean(xs: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = xs.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { 0.0 } else { s / n as f64 }
}

impl Summary {
    /// Summarises the records of one (scenario, planner).
    pub fn of(records: &[&EpisodeRecord]) -> Summary {
        let first = records.first();
        let episodes = records.len() as u32;
        let ok: Vec<&&EpisodeRecord> = records.iter().filter(|r| r.success()).collect();
        let successes = ok.len() as u32;
        let (lo, hi) = wilson(successes, episodes);
        let times: Vec<f64> = ok.iter().map(|r| r.metrics.time_s).collect();
        let swings: Vec<f64> = ok.iter().map(|r| r.metrics.max_swing_deg).collect();
        Summary {
            scenario: first.map(|r| r.scenario.clone()).unwrap_or_default(),
            planner: first.map(|r| r.planner.clone()).unwrap_or_default(),
            episodes,
            successes,
            success_rate: if episodes == 0 {
                0.0
            } else {
                f64::from(successes) / f64::from(episodes)
            },
            success_ci_low: lo,
            success_ci_high: hi,
            time_s: quartiles(&times),
            time_ratio_median: quartiles(
                &records
                    .iter()
                    .filter(|r| r.reached)
                    .map(|r| r.time_ratio)
                    .collect::<Vec<_>>(),
            )[0],
            reach_rate: rate(records.iter().filter(|r| r.reached).count(), episodes),
            placement_rate: rate(records.iter().filter(|r| r.placed).count(), episodes),
            place_time_ratio_median: quartiles(
                &records
                    .iter()
                    .filter(|r| r.placed)
                    .map(|r| r.place_time_ratio)
                    .collect::<Vec<_>>(),
            )[0],
            set_down_rate: rate(records.iter().filter(|r| r.set_down).count(), episodes),
            set_down_time_s_median: median_of(records, |r| r.set_down, |r| r.set_down_time_s),
            touchdown_speed_median: median_of(records, |r| r.set_down, |r| r.touchdown_speed_m_s),
            set_down_time_ratio_median: median_of(
                records,
                |r| r.set_down,
                |r| r.set_down_time_ratio,
            ),
            time_ref_ratio_median: median_of(
                records,
                |r| r.time_ref_ratio.is_finite(),
                |r| r.time_ref_ratio,
            ),
            max_swing_deg: quartiles(&swings),
            plan_ms_mean: mean(records.iter().map(|r| r.metrics.plan_ms)),
            act_us_mean: mean(records.iter().map(|r| r.metrics.act_us_mean)),
            residual_swing_deg_median: quartiles(
                &ok.iter()
                    .map(|r| r.metrics.residual_swing_deg)
                    .collect::<Vec<_>>(),
            )[0],
            envelope_exceeded_rate: {
                let with: Vec<u32> = records
                    .iter()
                    .filter_map(|r| r.envelope_exceeded_steps)
                    .collect();
                if with.is_empty() {
                    f64::NAN
                } else {
                    with.iter().filter(|&&n| n > 0).count() as f64 / with.len() as f64
                }
            },
        }
    }

    /// Summaries of all (scenario, planner) groups, in the records' order.
    pub fn all(records: &[EpisodeRecord]) -> Vec<Summary> {
        let mut keys: Vec<(&str, &str)> = Vec::new();
        for r in records {
            let k = (r.scenario.as_str(), r.planner.as_str());
            if !keys.contains(&k) {
                keys.push(k);
            }
        }
        keys.iter()
            .map(|(s, p)| {
                let group: Vec<&EpisodeRecord> = records
                    .iter()
                    .filter(|r| r.scenario == *s && r.planner == *p)
                    .collect();
                Summary::of(&group)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_matches_a_hand_computed_interval() {
        // 8 of 10: centre (0.8 + 0.19208) / 1.38415 = 0.71678, half 0.23645.
        let (lo, hi) = wilson(8, 10);
        assert!((lo - 0.4902).abs() < 1e-3, "{lo}");
        assert!((hi - 0.9433).abs() < 1e-3, "{hi}");
        let (lo, hi) = wilson(0, 20);
        assert_eq!(lo, 0.0);
        assert!((hi - 0.1611).abs() < 1e-3, "{hi}");
    }

    #[test]
    fn outcomes_are_named_as_the_episode_outcomes_and_read_back() {
        let sim = [
            Outcome::Reached,
            Outcome::Collision {
                with: "fence".into(),
                by: "payload".into(),
            },
            Outcome::SwingLimit,
            Outcome::Timeout,
            Outcome::Unreachable,
            Outcome::PlanFailed,
            Outcome::SimDiverged,
        ];
        for o in &sim {
            assert_eq!(RecordOutcome::of(o).label(), o.label(), "{o:?}");
        }
        for o in RecordOutcome::ALL {
            assert_eq!(o.label().parse::<RecordOutcome>(), Ok(o));
        }
        assert_eq!(RecordOutcome::Error.to_string(), "error");
        let err = "reach".parse::<RecordOutcome>().unwrap_err();
        assert!(err.to_string().contains("`reach`"), "{err}");
    }

    /// The columns of `episodes.csv` and `summary.csv` are the records' fields, in
    /// order: a field added to [`EpisodeRecord`] (or to the runner's `EpisodeMetrics`)
    /// or to [`Summary`] shows up here, and nowhere else needs a change.
    #[test]
    fn the_columns_are_the_records_fields() {
        let episodes = crate::table::columns::<EpisodeRecord>().unwrap();
        assert_eq!(
            episodes.join(","),
            "scenario,planner,episode,seed,target_x_m,target_y_m,target_z_m,outcome,success,\
             time_s,steps,path_m,max_swing_deg,rms_swing_deg,residual_swing_deg,\
             final_error_m,min_clearance_m,plan_ms,act_us_mean,act_us_max,fallbacks,detail,\
             time_lb_s,time_ratio,reached,placed,settle_error_m,payload_speed_m_s,\
             place_time_s,place_lb_s,place_time_ratio,touchdown_speed_m_s,touchdown_time_s,\
             set_down,set_down_error_m,set_down_time_s,set_down_lb_s,set_down_time_ratio,\
             time_ref_s,time_ref_ratio,envelope_exceeded_steps"
        );
        let summary = crate::table::columns::<Summary>().unwrap();
        assert_eq!(
            summary.join(","),
            "scenario,planner,episodes,successes,success_rate,success_ci_low,\
             success_ci_high,time_s_median,time_s_q1,time_s_q3,max_swing_deg_median,\
             max_swing_deg_q1,max_swing_deg_q3,plan_ms_mean,act_us_mean,time_ratio_median,\
             reach_rate,reach_ci_low,reach_ci_high,placement_rate,placement_ci_low,\
             placement_ci_high,place_time_ratio_median,set_down_rate,set_down_ci_low,\
             set_down_ci_high,set_down_time_s_median,touchdown_speed_median,\
             set_down_time_ratio_median,time_ref_ratio_median,envelope_exceeded_rate,\
             residual_swing_deg_median"
        );
    }

    /// A new metric is one field: a record type with one more field (as `EpisodeRecord`
    /// would have) writes every column of the old one, then its own, and reads back.
    #[test]
    fn a_new_metric_is_one_field() {
        #[derive(Debug, Default, serde::Serialize, serde::Deserialize)]
        struct WithMetric {
            /// Written inline, as `EpisodeRecord` writes its `metrics`.
            record: EpisodeRecord,
            /// A metric in three decimals.
            #[serde(with = "crane_core::cells::dp3")]
            hook_height_m: f64,
        }
        let row = WithMetric {
            record: EpisodeRecord::error(
                ("loading_free", "rrt-mpc", 3, 77, DVec3::new(1.0, -2.5, 0.4)),
                "plan failed".into(),
            ),
            hook_height_m: 2.345_67,
        };
        let mut want = crate::table::columns::<EpisodeRecord>().unwrap();
        want.push("hook_height_m".into());
        assert_eq!(crate::table::columns::<WithMetric>().unwrap(), want);
        let bytes = crate::table::table_bytes(std::slice::from_ref(&row)).unwrap();
        let text = String::from_utf8(bytes.clone()).unwrap();
        assert!(text.lines().nth(1).unwrap().ends_with(",2.346"), "{text}");
        let back: Vec<WithMetric> = crate::table::read_table(&bytes).unwrap();
        assert_eq!(back[0].hook_height_m, 2.346);
        assert_eq!(back[0].record.detail, "plan failed");
    }

    /// A record written to `episodes.csv` reads back with every cell as written.
    #[test]
    fn an_episode_row_reads_back_as_written() {
        let mut r = EpisodeRecord::error(
            ("loading_free", "rrt-mpc", 3, 77, DVec3::new(1.0, -2.5, 0.4)),
            "plan failed: \"quoted\", with a comma".into(),
        );
        r.metrics.path_m = 12.345_67;
        r.envelope_exceeded_steps = Some(4);
        r.set_time_bound(7.5, 9.25);
        r.set_cycle_bounds(10.5, 12.75);
        let bytes = crate::output::episodes_csv(std::slice::from_ref(&r)).unwrap();
        let back: Vec<EpisodeRecord> = crate::table::read_table(&bytes).unwrap();
        assert_eq!(crate::output::episodes_csv(&back).unwrap(), bytes);
        assert_eq!(back[0].metrics.path_m, 12.3457);
        assert_eq!(back[0].detail, r.detail);
        assert_eq!(back[0].outcome, RecordOutcome::Error);
    }

    /// A landing on the support that was too fast, or off the target region, is a
    /// collision whose detail says how fast and where.
    #[test]
    fn a_hard_landing_names_its_speed_and_place() {
        let hit = |speed_m_s: f64, outside_m: f64| {
            let mut s = EpisodeSummary::before_start(
                Outcome::Collision {
                    with: "bed".into(),
                    by: "payload".into(),
                },
                0.5,
            );
            s.impact = Some(crane_sim::Touch {
                time_s: 12.0,
                speed_m_s,
                outside_m,
                below_top_m: 0.0,
            });
            let ids = ("loading_free", "p", 0, 1, DVec3::ZERO);
            EpisodeRecord::from_summary(ids, s, Criterion::SetDown).detail
        };
        assert_eq!(
            hit(1.0, 0.0),
            "payload hit bed at 1.00 m/s, faster than the touchdown limit"
        );
        assert_eq!(
            hit(0.62, 0.8),
            "payload hit bed at 0.62 m/s, 0.80 m outside the target region"
        );
    }

    #[test]
    fn quartiles_interpolate() {
        assert_eq!(quartiles(&[4.0, 1.0, 3.0, 2.0, 5.0]), [3.0, 2.0, 4.0]);
        assert_eq!(quartiles(&[1.0, 2.0]), [1.5, 1.25, 1.75]);
        assert!(quartiles(&[])[0].is_nan());
    }
}
