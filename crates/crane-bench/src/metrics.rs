//! Per-episode records and per-(scenario, planner) summaries.

use crane_core::{DVec3, Outcome};
use crane_sim::EpisodeSummary;

/// How an episode of the harness ended: the kinds of [`Outcome`] and `error` (the
/// planner could not be built, or it failed or panicked). `episodes.csv` writes it as
/// its [`label`](Self::label).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RecordOutcome {
    /// [`Outcome::Reached`].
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

/// One episode's row of `episodes.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeRecord {
    /// Scenario name.
    pub scenario: String,
    /// Planner name.
    pub planner: String,
    /// Episode number within the scenario (0-based).
    pub episode: u32,
    /// The target's seed.
    pub seed: u64,
    /// Target of the payload centre (m).
    pub target: DVec3,
    /// How the episode ended.
    pub outcome: RecordOutcome,
    /// What was hit, for collisions; the error message for errors.
    pub detail: String,
    /// Simulated time to the end (s).
    pub time_s: f64,
    /// The task's transport-time lower bound on this crane
    /// (`crane_core::transport_time_lower_bound`, s).
    pub time_lb_s: f64,
    /// Whether the episode counts as a success under the run's criterion.
    pub success: bool,
    /// The payload reached the target (the paper's criterion).
    pub reached: bool,
    /// The payload was placed: within the placement limits at the end of the placement
    /// window after reaching (the scenario's `[success]`).
    pub placed: bool,
    /// Distance from the payload centre to the target at the end of the placement window
    /// (m; NaN without one).
    pub settle_error_m: f64,
    /// Payload speed at the end of the placement window (m/s; NaN without one).
    pub payload_speed_m_s: f64,
    /// Time to placement: from which the payload stayed within the limits to the end of
    /// the window (s; NaN when not placed).
    pub place_time_s: f64,
    /// Control steps.
    pub steps: u32,
    /// Payload path length (m).
    pub path_m: f64,
    /// Largest swing (deg).
    pub max_swing_deg: f64,
    /// RMS swing (deg).
    pub rms_swing_deg: f64,
    /// Swing at the end (deg).
    pub residual_swing_deg: f64,
    /// Distance to the target at the end (m).
    pub final_error_m: f64,
    /// Smallest clearance to obstacles and environment (m; empty when none).
    pub min_clearance_m: f64,
    /// Path planning wall time (ms).
    pub plan_ms: f64,
    /// Mean decision wall time (us).
    pub act_us_mean: f64,
    /// Largest decision wall time (us).
    pub act_us_max: f64,
    /// Controller fallbacks (safe actions after failed solves).
    pub fallbacks: u64,
    /// Steps up to the end or the first reach whose swing passed the plan's swing
    /// envelope; `None` for planners whose plan assumes none.
    pub envelope_exceeded_steps: Option<u32>,
    /// The episode's trace at `f32` precision, kept for plots (not written to the CSV).
    pub trace: Vec<crane_sim::TraceSample>,
    /// The full trace, for the episodes a run traces (`--traces`); taken out and
    /// written to `traces/` with the rest of the run's files.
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
    /// placement limits at the end of the placement window.
    #[default]
    Place,
}

impl Criterion {
    /// The name on the command line and in meta.json.
    pub fn name(self) -> &'static str {
        match self {
            Criterion::Reach => "reach",
            Criterion::Place => "place",
        }
    }
}

impl std::str::FromStr for Criterion {
    type Err = String;

    fn from_str(s: &str) -> Result<Criterion, String> {
        match s {
            "reach" => Ok(Criterion::Reach),
            "place" => Ok(Criterion::Place),
            other => Err(format!(
                "`{other}` is not a success criterion (reach, place)"
            )),
        }
    }
}

impl EpisodeRecord {
    /// Whether the episode counts as a success under the run's criterion.
    pub fn success(&self) -> bool {
        self.success
    }

    /// Time to reach the target over its lower bound (NaN when it did not reach).
    pub fn time_ratio(&self) -> f64 {
        if self.reached && self.time_lb_s > 0.0 {
            self.time_s / self.time_lb_s
        } else {
            f64::NAN
        }
    }

    /// Time to placement over the lower bound (NaN when not placed).
    pub fn place_time_ratio(&self) -> f64 {
        if self.placed && self.time_lb_s > 0.0 {
            self.place_time_s / self.time_lb_s
        } else {
            f64::NAN
        }
    }

    /// A record from a simulated episode, its success judged by `criterion`.
    pub fn from_summary(
        ids: (&str, &str, u32, u64, DVec3),
        s: EpisodeSummary,
        plan_ms: f64,
        criterion: Criterion,
    ) -> EpisodeRecord {
        let mut detail = match &s.outcome {
            Outcome::Collision { with, by } => format!("{by} hit {with}"),
            Outcome::Reached => String::new(),
            Outcome::SwingLimit => format!(
                "the swing reached {:.1} deg, past the scenario's limit (theta_thr)",
                s.max_swing_deg
            ),
            Outcome::Timeout => format!(
                "timeout after {} steps ({:.1} s), {:.2} m from the target",
                s.steps, s.time_s, s.final_error_m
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
                    format!("after reaching: {by} hit {with}")
                }
                Some(o) => format!("after reaching: {o}"),
                None => format!(
                    "not placed: {:.2} m from the target, swing {:.1} deg, payload at {:.2} m/s after the placement window",
                    p.error_m, p.residual_swing_deg, p.payload_speed_m_s
                ),
            };
        }
        let settle_error_m = p.map_or(f64::NAN, |p| p.error_m);
        let payload_speed_m_s = p.map_or(f64::NAN, |p| p.payload_speed_m_s);
        let place_time_s = p.and_then(|p| p.time_s).unwrap_or(f64::NAN);
        EpisodeRecord {
            scenario: ids.0.to_string(),
            planner: ids.1.to_string(),
            episode: ids.2,
            seed: ids.3,
            target: ids.4,
            outcome: RecordOutcome::of(&s.outcome),
            detail,
            time_s: s.time_s,
            time_lb_s: f64::NAN,
            success: match criterion {
                Criterion::Reach => reached,
                Criterion::Place => placed,
            },
            reached,
            placed,
            settle_error_m,
            payload_speed_m_s,
            place_time_s,
            steps: s.steps,
            path_m: s.path_m,
            max_swing_deg: s.max_swing_deg,
            rms_swing_deg: s.rms_swing_deg,
            residual_swing_deg: s.residual_swing_deg,
            final_error_m: s.final_error_m,
            min_clearance_m: s.min_clearance_m,
            plan_ms,
            act_us_mean: s.act_us_mean,
            act_us_max: s.act_us_max,
            fallbacks: s.fallbacks,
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
            0.0,
            Criterion::Reach,
        );
        r.outcome = RecordOutcome::Error;
        r.detail = message;
        r
    }
}

/// One row of `summary.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Planner name.
    pub planner: String,
    /// Episodes run.
    pub episodes: u32,
    /// Episodes that reached the target.
    pub successes: u32,
    /// successes / episodes.
    pub success_rate: f64,
    /// Lower end of the 95 % Wilson interval.
    pub success_ci_low: f64,
    /// Upper end of the 95 % Wilson interval.
    pub success_ci_high: f64,
    /// Share of the episodes that reached the target, with its 95 % Wilson interval.
    pub reach_rate: [f64; 3],
    /// Share of the episodes that placed the payload, with its 95 % Wilson interval.
    pub placement_rate: [f64; 3],
    /// Median over placed episodes of the time to placement over the lower bound.
    pub place_time_ratio_median: f64,
    /// Time to target over successes: median, first and third quartile (s).
    pub time_s: [f64; 3],
    /// Median over successes of the time to target over its lower bound.
    pub time_ratio_median: f64,
    /// Largest swing over successes: median, q1, q3 (deg).
    pub max_swing_deg: [f64; 3],
    /// Mean planning time (ms).
    pub plan_ms_mean: f64,
    /// Mean decision time (us).
    pub act_us_mean: f64,
    /// Of the episodes whose plan assumed a swing envelope, the share in which the swing
    /// left it at least once (NaN when no plan assumed one).
    pub envelope_exceeded_rate: f64,
    /// Median swing at the end (at the end of the placement window where there is one)
    /// over the successful episodes (deg).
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
        let times: Vec<f64> = ok.iter().map(|r| r.time_s).collect();
        let swings: Vec<f64> = ok.iter().map(|r| r.max_swing_deg).collect();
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
                    .map(|r| r.time_ratio())
                    .collect::<Vec<_>>(),
            )[0],
            reach_rate: rate(records.iter().filter(|r| r.reached).count(), episodes),
            placement_rate: rate(records.iter().filter(|r| r.placed).count(), episodes),
            place_time_ratio_median: quartiles(
                &records
                    .iter()
                    .filter(|r| r.placed)
                    .map(|r| r.place_time_ratio())
                    .collect::<Vec<_>>(),
            )[0],
            max_swing_deg: quartiles(&swings),
            plan_ms_mean: mean(records.iter().map(|r| r.plan_ms)),
            act_us_mean: mean(records.iter().map(|r| r.act_us_mean)),
            residual_swing_deg_median: quartiles(
                &ok.iter().map(|r| r.residual_swing_deg).collect::<Vec<_>>(),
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

    #[test]
    fn quartiles_interpolate() {
        assert_eq!(quartiles(&[4.0, 1.0, 3.0, 2.0, 5.0]), [3.0, 2.0, 4.0]);
        assert_eq!(quartiles(&[1.0, 2.0]), [1.5, 1.25, 1.75]);
        assert!(quartiles(&[])[0].is_nan());
    }
}
