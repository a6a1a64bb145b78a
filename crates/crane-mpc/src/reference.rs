//! Reference paths of the boom tip: the operator's direct path (up, across, down), and
//! any waypoint path time-parameterised under the crane's speed and acceleration
//! limits.

use crane_core::{CraneSpec, CtrlError, DVec3, Ending, Plan, Scenario, SceneKind, Task};

use crate::config::{ReferenceConfig, Timing};
use crate::kin::inverse_jacobian;

/// The operator's direct lift for `task`: the tip straight up from over the payload's
/// start to a crossing height, straight across, straight down to over the target.
///
/// The crossing height puts the payload's bottom `cfg.clearance_m` over the highest
/// truck part whose footprint (its axis-aligned box seen from above) meets the payload's
/// footprint swept from the start to the target, widened by `cfg.footprint_margin_m`;
/// never below the start or the target. The path knows nothing of other obstacles.
pub fn direct_path(task: &Task, cfg: &ReferenceConfig) -> Plan {
    let s = &task.scenario;
    let start = s.payload.start;
    let target = task.target;
    let top = truck_top_under_crossing(s, start, target, cfg.footprint_margin_m);
    let bottom_to_centre = s.payload.radius_m;
    let high =
        start
            .z
            .max(target.z + cfg.final_descent_m)
            .max(top.map_or(f64::NEG_INFINITY, |z| {
                z + bottom_to_centre + cfg.clearance_m
            }));
    let up = DVec3::new(start.x, start.y, high);
    let across = DVec3::new(target.x, target.y, high);
    let mut waypoints = vec![s.tip_for(start)];
    for p in [up, across, target] {
        let tip = s.tip_for(p);
        if waypoints
            .last()
            .is_none_or(|last: &DVec3| (*last - tip).length() > 1e-6)
        {
            waypoints.push(tip);
        }
    }
    Plan::from_waypoints(waypoints)
}

/// The highest top (m) of the truck parts under the payload's footprint swept from
/// `start` to `target` (centres), or `None` when it crosses none.
pub fn truck_top_under_crossing(
    s: &Scenario,
    start: DVec3,
    target: DVec3,
    margin_m: f64,
) -> Option<f64> {
    let (sy, cy) = s.payload.yaw_rad.sin_cos();
    let u = [cy, sy];
    let w = [-sy, cy];
    let half_len = 0.5 * s.payload.length_m + margin_m;
    let half_wid = s.payload.radius_m + margin_m;
    let mut hull = Vec::with_capacity(8);
    for c in [start, target] {
        for (a, b) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
            hull.push([
                c.x + a * half_len * u[0] + b * half_wid * w[0],
                c.y + a * half_len * u[1] + b * half_wid * w[1],
            ]);
        }
    }
    let d = [target.x - start.x, target.y - start.y];
    let mut axes = vec![[1.0, 0.0], [0.0, 1.0], u, w];
    let dn = d[0].hypot(d[1]);
    if dn > 1e-9 {
        axes.push([-d[1] / dn, d[0] / dn]);
    }
    s.scene
        .of_kind(SceneKind::Truck)
        .filter_map(|item| {
            let bb = item.shape.compute_aabb(&item.pose);
            let (lo, hi) = (bb.mins.as_dvec3(), bb.maxs.as_dvec3());
            let rect = [[lo.x, lo.y], [lo.x, hi.y], [hi.x, lo.y], [hi.x, hi.y]];
            let separated = axes.iter().any(|ax| {
                let proj = |pts: &[[f64; 2]]| {
                    pts.iter()
                        .map(|p| p[0] * ax[0] + p[1] * ax[1])
                        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                            (a.min(x), b.max(x))
                        })
                };
                let (a0, a1) = proj(&hull);
                let (b0, b1) = proj(&rect);
                a1 < b0 || b1 < a0
            });
            (!separated).then_some(hi.z)
        })
        .reduce(f64::max)
}

/// A point of the reference: where the tip should be and how fast it should move.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RefPoint {
    /// Tip position (m).
    pub pos: DVec3,
    /// Tip velocity (m/s).
    pub vel: DVec3,
}

/// A tip path with its time parameterisation: the tip's position and velocity at any
/// time, at rest at the start and at the goal, within the crane's limits along the way.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    /// Nodes along the path (m).
    nodes: Vec<DVec3>,
    /// Time at each node (s).
    times: Vec<f64>,
    /// Speed at each node (m/s).
    speeds: Vec<f64>,
    /// When the set-down's descent begins (s), where the reference has one.
    descent_from_s: Option<f64>,
}

impl Reference {
    /// Time-parameterises the polyline through `waypoints` for the crane of `s`, as
    /// `cfg.timing` says.
    ///
    /// Time-optimal: the corners are blended by `cfg.blend_m`, and the speed profile is
    /// the fastest under `cfg.joint_speed_fraction` and `cfg.joint_accel_fraction` of
    /// every joint's limits and with the tip's horizontal acceleration within
    /// `cfg.max_accel_m_s2` ([`crate::topp`]).
    ///
    /// Conservative: the speed at each point of the path is bounded by `cfg.speed_fraction` of every
    /// joint's speed limit there (through the inverse Jacobian along the path's
    /// direction) and by `cfg.max_speed_m_s`; the acceleration along the path likewise
    /// by `cfg.accel_fraction` of the joints' acceleration limits and
    /// `cfg.max_accel_m_s2`; at a corner turning by `alpha` the speed is at most
    /// `a dt / (2 sin(alpha / 2))`, the speed whose turn the acceleration bound absorbs
    /// within one control period `dt`. Forward and backward passes give the fastest
    /// profile under these bounds, starting and ending at rest.
    pub fn new(
        s: &Scenario,
        waypoints: &[DVec3],
        cfg: &ReferenceConfig,
    ) -> Result<Reference, CtrlError> {
        let Some(first) = waypoints.first() else {
            return Err(CtrlError::Reference("the path has no waypoints".into()));
        };
        if let Some((i, w)) = waypoints.iter().enumerate().find(|(_, w)| !w.is_finite()) {
            return Err(CtrlError::Reference(format!(
                "waypoint {i} is not finite: {w}"
            )));
        }
        if let Some((i, w)) = waypoints
            .iter()
            .enumerate()
            .find(|(_, w)| !s.crane.reachable(**w))
        {
            return Err(CtrlError::Reference(format!(
                "waypoint {i} {w} is outside the crane's reach"
            )));
        }
        let mut pts = vec![*first];
        for w in &waypoints[1..] {
            if pts
                .last()
                .is_some_and(|l: &DVec3| (*l - *w).length() > 1e-6)
            {
                pts.push(*w);
            }
        }
        let crane = &s.crane;
        if cfg.timing == Timing::TimeOptimal {
            let nodes = crate::topp::blend_corners(&pts, cfg.blend_m, cfg.sample_m);
            let limits = crate::topp::ToppLimits {
                speed_fraction: cfg.joint_speed_fraction,
                accel_fraction: cfg.joint_accel_fraction,
                horizontal_accel_m_s2: cfg.max_accel_m_s2,
            };
            let speeds = crate::topp::time_optimal_speeds(crane, &nodes, &limits);
            return Ok(Self::timed(nodes, speeds));
        }
        let dt = s.limits.control_period_s;
        // Nodes, with the direction of the segment that starts at each.
        let mut nodes = vec![pts[0]];
        let mut corner_speed = vec![0.0];
        for (k, seg) in pts.windows(2).enumerate() {
            let (a, b) = (seg[0], seg[1]);
            let len = (b - a).length();
            let n = (len / cfg.sample_m).ceil().max(1.0) as usize;
            for i in 1..=n {
                nodes.push(a.lerp(b, i as f64 / n as f64));
                corner_speed.push(f64::INFINITY);
            }
            // The node at the end of this segment is a corner unless it ends the path.
            if k + 2 < pts.len() {
                let d0 = (b - a) / len;
                let d1 = (pts[k + 2] - b).normalize();
                let alpha = d0.dot(d1).clamp(-1.0, 1.0).acos();
                let amax = accel_limit(crane, b, d0, cfg).min(accel_limit(crane, b, d1, cfg));
                let half = (alpha / 2.0).sin();
                if let Some(last) = corner_speed.last_mut() {
                    *last = if half > 1e-9 {
                        amax * dt / (2.0 * half)
                    } else {
                        f64::INFINITY
                    };
                }
            }
        }
        let m = nodes.len();
        let mut vmax = vec![0.0; m];
        let mut amax = vec![0.0; m.saturating_sub(1)];
        for j in 0..m - 1 {
            let d = (nodes[j + 1] - nodes[j]).normalize();
            amax[j] =
                accel_limit(crane, nodes[j], d, cfg).min(accel_limit(crane, nodes[j + 1], d, cfg));
            let v =
                speed_limit(crane, nodes[j], d, cfg).min(speed_limit(crane, nodes[j + 1], d, cfg));
            vmax[j] = if j == 0 { v } else { vmax[j].min(v) };
            vmax[j + 1] = v;
        }
        for j in 0..m {
            vmax[j] = vmax[j].min(corner_speed[j]);
        }
        vmax[0] = 0.0;
        vmax[m - 1] = 0.0;
        let mut speeds = vmax.clone();
        for j in 0..m - 1 {
            let ds = (nodes[j + 1] - nodes[j]).length();
            speeds[j + 1] = speeds[j + 1].min((speeds[j] * speeds[j] + 2.0 * amax[j] * ds).sqrt());
        }
        for j in (0..m - 1).rev() {
            let ds = (nodes[j + 1] - nodes[j]).length();
            speeds[j] = speeds[j].min((speeds[j + 1] * speeds[j + 1] + 2.0 * amax[j] * ds).sqrt());
        }
        Ok(Self::timed(nodes, speeds))
    }

    /// The reference through `nodes` with the speed `speeds[j]` at each, the
    /// acceleration constant between two nodes.
    fn timed(nodes: Vec<DVec3>, speeds: Vec<f64>) -> Reference {
        let m = nodes.len();
        let mut times = vec![0.0; m];
        for j in 0..m.saturating_sub(1) {
            let ds = (nodes[j + 1] - nodes[j]).length();
            times[j + 1] = times[j] + 2.0 * ds / (speeds[j] + speeds[j + 1]).max(1e-9);
        }
        Reference {
            nodes,
            times,
            speeds,
            descent_from_s: None,
        }
    }

    /// The reference through a plan's waypoints, starting from `start_tip` (prepended
    /// when the plan starts elsewhere). A plan without waypoints is refused.
    pub fn from_plan(
        s: &Scenario,
        plan: &Plan,
        start_tip: DVec3,
        cfg: &ReferenceConfig,
    ) -> Result<Reference, CtrlError> {
        if plan.waypoints.is_empty() {
            return Err(CtrlError::Reference("the plan has no waypoints".into()));
        }
        let mut w = Vec::with_capacity(plan.waypoints.len() + 1);
        if plan
            .waypoints
            .first()
            .is_none_or(|p| (*p - start_tip).length() > 1e-3)
        {
            w.push(start_tip);
        }
        w.extend_from_slice(&plan.waypoints);
        Reference::new(s, &w, cfg)
    }

    /// The reference of a lift with the set-down ending when `task` has it: from the
    /// goal (the tip over the target, at rest), after `cfg.set_down_dwell_s` there,
    /// straight down at `cfg.set_down_approach_m_s` to `cfg.set_down_final_m` above the
    /// tip that holds the payload on its support, then at `cfg.set_down_speed_m_s` on
    /// to `cfg.set_down_slack_m` below it, where it ends at rest; the speed changes at
    /// `cfg.set_down_accel_m_s2`. Unchanged for the hover ending.
    pub fn with_ending(mut self, task: &Task, cfg: &ReferenceConfig) -> Reference {
        let s = &task.scenario;
        if s.success.ending != Ending::SetDown {
            return self;
        }
        let (rest, _) = s.rest_for(task.target);
        let top = self.goal();
        let contact = s.tip_for(rest).z;
        let bottom = contact - cfg.set_down_slack_m;
        let len = top.z - bottom;
        if len <= 1e-6 {
            return self;
        }
        let slow_from = (top.z - (contact + cfg.set_down_final_m)).max(0.0);
        let a = cfg.set_down_accel_m_s2;
        let n = (len / cfg.sample_m).ceil().max(2.0) as usize;
        let ds = len / n as f64;
        // The fastest profile under the two speed caps and the acceleration, from rest
        // to rest (forward and backward passes).
        let mut v: Vec<f64> = (0..=n)
            .map(|i| {
                let d = len * i as f64 / n as f64;
                if d < slow_from - 1e-9 {
                    cfg.set_down_approach_m_s
                } else {
                    cfg.set_down_speed_m_s
                }
            })
            .collect();
        v[0] = 0.0;
        v[n] = 0.0;
        for i in 0..n {
            v[i + 1] = v[i + 1].min((v[i] * v[i] + 2.0 * a * ds).sqrt());
        }
        for i in (0..n).rev() {
            v[i] = v[i].min((v[i + 1] * v[i + 1] + 2.0 * a * ds).sqrt());
        }
        let mut t = self.duration_s() + cfg.set_down_dwell_s;
        self.descent_from_s = Some(t);
        if cfg.set_down_dwell_s > 0.0 {
            self.nodes.push(top);
            self.times.push(t);
            self.speeds.push(0.0);
        }
        for i in 1..=n {
            t += 2.0 * ds / (v[i - 1] + v[i]).max(1e-9);
            self.nodes
                .push(top - DVec3::Z * (len * i as f64 / n as f64));
            self.times.push(t);
            self.speeds.push(v[i]);
        }
        self
    }

    /// When the set-down's descent begins (s from the start), for a reference with one.
    pub fn descent_from_s(&self) -> Option<f64> {
        self.descent_from_s
    }

    /// Time from the start to the goal (s).
    pub fn duration_s(&self) -> f64 {
        self.times.last().copied().unwrap_or(0.0)
    }

    /// The goal: the path's last point (m).
    pub fn goal(&self) -> DVec3 {
        self.nodes.last().copied().unwrap_or(DVec3::ZERO)
    }

    /// The path's nodes (m).
    pub fn nodes(&self) -> &[DVec3] {
        &self.nodes
    }

    /// The reference at time `t_s` from the start: at the start before 0, at the goal
    /// at rest after the end.
    pub fn at(&self, t_s: f64) -> RefPoint {
        let m = self.nodes.len();
        if m < 2 || t_s <= 0.0 {
            return RefPoint {
                pos: self.nodes[0],
                vel: DVec3::ZERO,
            };
        }
        if t_s >= self.times[m - 1] {
            return RefPoint {
                pos: self.nodes[m - 1],
                vel: DVec3::ZERO,
            };
        }
        // Interval j with times[j] <= t < times[j + 1].
        let j = self
            .times
            .partition_point(|&t| t <= t_s)
            .saturating_sub(1)
            .min(m - 2);
        let (a, b) = (self.nodes[j], self.nodes[j + 1]);
        let ds = (b - a).length();
        let (v0, v1) = (self.speeds[j], self.speeds[j + 1]);
        let tau = t_s - self.times[j];
        // Constant acceleration over the interval.
        let acc = (v1 * v1 - v0 * v0) / (2.0 * ds.max(1e-12));
        let s = (v0 * tau + 0.5 * acc * tau * tau).clamp(0.0, ds);
        let dir = (b - a) / ds.max(1e-12);
        RefPoint {
            pos: a + dir * s,
            vel: dir * (v0 + acc * tau).max(0.0),
        }
    }
}

/// The fastest tip speed along unit direction `d` at tip `p` within the joints' speed
/// limits (scaled by `cfg.speed_fraction`) and `cfg.max_speed_m_s` (m/s).
fn speed_limit(crane: &CraneSpec, p: DVec3, d: DVec3, cfg: &ReferenceConfig) -> f64 {
    joint_bound(crane, p, d, |l| l.velocity * cfg.speed_fraction).min(cfg.max_speed_m_s)
}

/// The largest tip acceleration along unit direction `d` at tip `p` within the joints'
/// acceleration limits (scaled by `cfg.accel_fraction`) and `cfg.max_accel_m_s2` (m/s^2).
fn accel_limit(crane: &CraneSpec, p: DVec3, d: DVec3, cfg: &ReferenceConfig) -> f64 {
    joint_bound(crane, p, d, |l| l.acceleration * cfg.accel_fraction).min(cfg.max_accel_m_s2)
}

fn joint_bound(
    crane: &CraneSpec,
    p: DVec3,
    d: DVec3,
    limit: impl Fn(&crane_core::JointLimit) -> f64,
) -> f64 {
    let q = crane.ik(p, p.y.atan2(p.x)).joints;
    let rows = inverse_jacobian(crane, &q);
    let lims = crane.limits();
    (0..3)
        .map(|i| {
            let rate = rows[i].dot(d).abs();
            if rate > 1e-12 {
                limit(&lims[i]) / rate
            } else {
                f64::INFINITY
            }
        })
        .fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    fn scenario(name: &str) -> Arc<Scenario> {
        Arc::new(Scenario::by_name(name).expect("scenario"))
    }

    #[test]
    fn direct_path_goes_up_across_and_down_over_the_bed() {
        let s = scenario("loading_free");
        let task = Task::sample(Arc::clone(&s), 3);
        let cfg = ReferenceConfig::default();
        let plan = direct_path(&task, &cfg);
        let w = &plan.waypoints;
        assert_eq!(w.len(), 4, "{w:?}");
        // Up and down are vertical, across is level.
        assert!((w[1] - w[0]).truncate().length() < 1e-9);
        assert!((w[3] - w[2]).truncate().length() < 1e-9);
        assert!((w[2].z - w[1].z).abs() < 1e-9);
        // The bed (top 1.2 m) is the highest truck part under the crossing; the cab
        // (top 2.4 m) is not.
        let top = truck_top_under_crossing(&s, s.payload.start, task.target, 0.5);
        assert!(
            (top.expect("truck under the path") - 1.2).abs() < 1e-6,
            "{top:?}"
        );
        // The crossing: 0.5 m clearance over the bed, or 0.5 m over the target.
        let crossing_centre = w[1].z - s.hang_m();
        let want = (1.2 + s.payload.radius_m + 0.5).max(task.target.z + 0.5);
        assert!(
            (crossing_centre - want).abs() < 1e-6,
            "{crossing_centre} vs {want}"
        );
    }

    #[test]
    fn conservative_timing_respects_the_bounds_and_rests_at_the_ends() {
        let s = scenario("unloading_free");
        let cfg = ReferenceConfig {
            timing: Timing::Conservative,
            ..ReferenceConfig::default()
        };
        for seed in 0..5 {
            let task = Task::sample(Arc::clone(&s), seed);
            let plan = direct_path(&task, &cfg);
            let r = Reference::new(&s, &plan.waypoints, &cfg).expect("reference");
            // Sampled at the control period: a corner's turn is absorbed within one.
            let dt = s.limits.control_period_s;
            let n = (r.duration_s() / dt).ceil() as usize + 2;
            let mut prev = r.at(0.0);
            assert_eq!(prev.pos, plan.waypoints[0]);
            for k in 1..=n {
                let p = r.at(k as f64 * dt);
                let speed = p.vel.length();
                assert!(speed <= cfg.max_speed_m_s + 1e-9, "speed {speed}");
                let acc = (p.vel - prev.vel).length() / dt;
                // Along-path acceleration bound, plus the turn absorbed at a corner.
                assert!(acc <= 2.0 * cfg.max_accel_m_s2 + 1e-6, "acc {acc} at {k}");
                // Positions follow the velocities.
                let mid = (p.pos - prev.pos) / dt;
                assert!(
                    (mid - 0.5 * (p.vel + prev.vel)).length() < 0.02,
                    "{mid} at {k}"
                );
                prev = p;
            }
            assert_eq!(prev.pos, *plan.waypoints.last().expect("goal"));
            assert_eq!(prev.vel, DVec3::ZERO);
        }
    }

    #[test]
    fn an_unreachable_or_empty_path_is_refused() {
        let s = scenario("loading_free");
        let cfg = ReferenceConfig::default();
        assert!(Reference::new(&s, &[], &cfg).is_err());
        let far = DVec3::new(40.0, 0.0, 3.0);
        let start = s.tip_for(s.payload.start);
        let e = Reference::new(&s, &[start, far], &cfg).expect_err("outside the reach");
        assert!(e.to_string().contains("reach"), "{e}");
    }
}
