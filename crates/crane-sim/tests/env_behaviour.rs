//! Collisions, lidar, determinism and episode mechanics of the Env.

mod common;

use common::{drive_line, env};
use crane_core::{Action, DVec3, Outcome};

/// Lift the column off the bed, then drive the tip straight out over the fence line
/// at a height where the payload is below the fence's top.
fn drive_towards_fence(name: &str) -> (Option<crane_sim::Step>, Vec<crane_sim::Step>) {
    let mut e = env(name, 7);
    let start = e.observe().tip_pos;
    let mut log = Vec::new();
    let lift = start + DVec3::Z * 0.35;
    if let Some(end) = drive_line(&mut e, lift, 0.3, 20, &mut log) {
        return (Some(end), log);
    }
    let out = DVec3::new(start.x, 6.5, lift.z);
    let end = drive_line(&mut e, out, 0.5, 30, &mut log);
    (end, log)
}

#[test]
fn driving_into_the_fence_collides_with_it() {
    let (end, log) = drive_towards_fence("unloading_fence");
    let end = end.expect("the drive must end the episode");
    assert!(
        matches!(&end.terminated, Some(Outcome::Collision { with, by })
            if with == "fence" && ["rope", "hook", "payload"].contains(&by.as_str())),
        "{:?} after {} steps",
        end.terminated,
        log.len()
    );
    assert!(
        end.info.lifted,
        "the payload was lifted before it hit the fence"
    );
    assert!(
        end.reward < -40.0,
        "collision penalty p4 applies: {}",
        end.reward
    );
}

#[test]
fn the_same_drive_without_fence_does_not_collide() {
    let (end, log) = drive_towards_fence("unloading_free");
    if let Some(end) = end {
        assert!(
            !matches!(end.terminated, Some(Outcome::Collision { .. })),
            "{:?} after {} steps",
            end.terminated,
            log.len()
        );
    }
    let last = log.last().expect("steps");
    assert!(
        last.obs.payload_pos.y > 4.0,
        "the payload went past the fence line"
    );
}

#[test]
fn lidar_warns_within_range_of_the_fence_and_not_beyond() {
    // Away from the fence to the truck's far side, then back across towards it.
    let mut e = env("unloading_fence", 7);
    let start = e.observe().tip_pos;
    let mut log = Vec::new();
    let lift = start + DVec3::Z * 0.35;
    assert!(drive_line(&mut e, lift, 0.3, 10, &mut log).is_none());
    let away = DVec3::new(start.x, -2.8, lift.z);
    assert!(drive_line(&mut e, away, 0.5, 10, &mut log).is_none());
    drive_line(&mut e, DVec3::new(start.x, 6.5, lift.z), 0.5, 10, &mut log);
    let s = common::scenario("unloading_fence");
    let fence = s
        .scene
        .items
        .iter()
        .find(|i| i.name == "fence")
        .expect("fence");
    let ball = parry3d::shape::Ball::new(1e-3);
    let (mut near, mut far) = (0, 0);
    for st in &log {
        let hook = glamx::Pose3::from_translation(st.obs.hook_pos.as_vec3());
        let d = parry3d::query::distance(&fence.pose, fence.shape.as_ref(), &hook, &ball)
            .expect("distance")
            .distance;
        let d = f64::from(d);
        let bit = st.obs.paper_vector()[7];
        assert_eq!(
            bit,
            if st.obs.warning { 1.0 } else { 0.0 },
            "Table 1's warning bit"
        );
        if d > s.lidar.range_m {
            far += 1;
            assert!(!st.obs.warning, "warning with the fence {d:.2} m away");
        } else if d < s.lidar.range_m - 1.0 {
            near += 1;
            assert!(st.obs.warning, "no warning with the fence {d:.2} m away");
        }
    }
    // 12 azimuths x 3 rings (0, -30, -60 deg) + 1 down ray resolve the 2 m fence from
    // 4 m; between 4 and 5 m a ray may pass above it.
    assert!(
        near > 5 && far > 5,
        "the drive covers both cases: near {near}, far {far}"
    );
}

#[test]
fn same_task_seed_and_actions_give_bit_identical_trajectories() {
    let run = || {
        let mut e = env("loading_fence", 3);
        let mut traj = Vec::new();
        for k in 0..120u32 {
            let t = f64::from(k) * 0.1;
            let a = Action::TipDelta(DVec3::new(0.1 * t.sin(), -0.08, 0.05 * (t * 0.7).cos()));
            let st = e.step(a);
            let p = st.obs.payload_pos;
            traj.push([
                p.x.to_bits(),
                p.y.to_bits(),
                p.z.to_bits(),
                st.reward.to_bits(),
            ]);
            if st.terminated.is_some() {
                break;
            }
        }
        traj
    };
    let a = run();
    let b = run();
    assert!(a.len() > 20);
    assert_eq!(a, b);
}

#[test]
fn reset_with_a_seed_draws_the_same_target_and_restarts() {
    let mut e = env("loading_free", 11);
    let o1 = e.reset(5);
    for _ in 0..10 {
        e.step(Action::TipDelta(DVec3::new(0.0, 0.0, 0.2)));
    }
    let o2 = e.reset(5);
    assert_eq!(o1.target, o2.target);
    assert_eq!(o1.payload_pos, o2.payload_pos);
    assert_eq!(o2.step, 0);
    let o3 = e.reset(6);
    assert_ne!(o1.target, o3.target);
}

#[test]
fn paper_observation_has_table_1_layout() {
    let e = env("loading_lidar", 2);
    let o = e.observe();
    let v = o.paper_vector();
    assert_eq!(v.len(), crane_core::PAPER_OBS_LEN);
    assert_eq!(v[0], o.payload_pos.x as f32);
    assert_eq!(v[3], o.target.x as f32);
    assert!((f64::from(v[6]) - (o.payload_pos - o.target).length()).abs() < 1e-4);
    // The warning bit: any ray's range below the lidar's range (it toggles in
    // `lidar_warns_within_range_of_the_fence_and_not_beyond`).
    let range = common::scenario("loading_lidar").lidar.range_m;
    assert_eq!(
        o.warning,
        o.lidar_m.iter().any(|&d| f64::from(d) < range),
        "{:?}",
        o.lidar_m
    );
    assert_eq!(v[7], if o.warning { 1.0 } else { 0.0 });
    assert_eq!(v[9], 0.0);
}

#[test]
fn a_nan_action_is_ignored_and_never_panics() {
    let mut e = env("unloading_free", 1);
    let st = e.step(Action::TipDelta(DVec3::new(f64::NAN, 0.0, f64::INFINITY)));
    assert!(st.obs.payload_pos.is_finite());
    let st = e.step(Action::TipTarget(DVec3::splat(f64::NAN)));
    assert!(st.obs.payload_pos.is_finite());
}

#[test]
fn the_step_budget_truncates_the_episode() {
    let mut e = env("loading_free", 1);
    let hold_at = e.observe().tip_pos;
    let n = e.scenario().limits.max_steps;
    let mut last = None;
    for _ in 0..n {
        last = Some(e.step(Action::TipTarget(hold_at)));
    }
    let last = last.expect("steps");
    assert!(last.truncated);
    assert_eq!(last.terminated, None);
}

/// A `loading_free` episode whose reward gives p4 at the swing limit as the flags say.
fn env_with(p4_on_swing_limit: bool, p4_on_side_pull: bool) -> crane_sim::Env {
    let mut s = (*common::scenario("loading_free")).clone();
    s.reward.p4_on_swing_limit = p4_on_swing_limit;
    s.reward.p4_on_side_pull = p4_on_side_pull;
    let task = crane_core::Task::sample(std::sync::Arc::new(s), 3);
    crane_sim::Env::new(task, crane_sim::SimConfig::default()).expect("env")
}

/// Drags the resting column sideways until the swing limit ends the episode.
fn drag_until_swing_limit(p4_on_swing_limit: bool, p4_on_side_pull: bool) -> crane_sim::Step {
    let mut e = env_with(p4_on_swing_limit, p4_on_side_pull);
    for _ in 0..100 {
        let st = e.step(Action::TipDelta(DVec3::new(-0.25, 0.0, 0.0)));
        if st.terminated.is_some() {
            return st;
        }
    }
    panic!("dragging the column 25 m did not end the episode");
}

/// Lifts the tip 6 m, then pumps its swing by moving the tip back and forth at the
/// pendulum's period, across the column, until the swing limit ends the episode (p4 on a
/// side pull only).
fn pump_until_swing_limit() -> crane_sim::Step {
    let mut e = env_with(false, true);
    for _ in 0..30 {
        let st = e.step(Action::TipDelta(DVec3::new(0.0, 0.0, 0.2)));
        assert!(st.terminated.is_none(), "{:?}", st.terminated);
    }
    // Free-swing period about 4 s = 40 control periods: 20 one way, 20 back.
    for k in 0..400 {
        let dir = if (k / 20) % 2 == 0 { 0.1 } else { -0.1 };
        let st = e.step(Action::TipDelta(DVec3::new(0.0, dir, 0.0)));
        if st.terminated.is_some() {
            return st;
        }
    }
    panic!("pumping the swing for 40 s did not end the episode");
}

#[test]
fn the_swing_limit_costs_p4_only_when_the_scenario_says_so() {
    let p4 = common::scenario("loading_free").reward.p4;
    assert!(p4 < 0.0);
    let with = drag_until_swing_limit(true, false);
    assert_eq!(with.terminated, Some(Outcome::SwingLimit));
    assert!(!with.info.lifted, "the dragged column lifted off");
    assert_eq!(with.info.reward_terms[3], p4);
    let without = drag_until_swing_limit(false, false);
    assert_eq!(without.terminated, Some(Outcome::SwingLimit));
    assert_eq!(without.info.reward_terms[3], 0.0);
    assert!(
        (with.reward - without.reward - p4).abs() < 1e-9,
        "{} vs {}",
        with.reward,
        without.reward
    );
    // A side pull (swing limit before lift-off) costs p4 with `p4_on_side_pull` ...
    let side_pull = drag_until_swing_limit(false, true);
    assert_eq!(side_pull.terminated, Some(Outcome::SwingLimit));
    assert_eq!(side_pull.info.reward_terms[3], p4);
    // ... and a swing of the lifted load does not.
    let swing = pump_until_swing_limit();
    assert_eq!(swing.terminated, Some(Outcome::SwingLimit));
    assert!(swing.info.lifted);
    assert_eq!(swing.info.reward_terms[3], 0.0);
}

/// With `[lidar] sees = "everything"` the rays also hit the truck under the resting
/// column and the crane (as the paper's ray test does), never the hanging load; with the
/// shipped `obstacles`, the obstacle-free scene gives no warning there. Both hold for the
/// first observation (before any physics step, when rapier's broad phase is still empty)
/// and after one control step of holding the tip, and the two readings agree.
#[test]
fn a_lidar_that_sees_everything_warns_over_the_truck() {
    let base = common::scenario("unloading_free");
    let mut all = (*base).clone();
    all.lidar.sees = crane_core::LidarSees::Everything;
    let observe = |s: crane_core::Scenario| {
        let task = crane_core::Task::sample(std::sync::Arc::new(s), 3);
        let mut e = crane_sim::Env::new(task, crane_sim::SimConfig::default()).expect("env");
        let first = e.observe();
        let tip = first.tip_pos;
        (first, e.step(Action::TipTarget(tip)).obs)
    };
    let (first, obstacles) = observe((*base).clone());
    assert!(!first.warning, "{:?}", first.lidar_m);
    assert!(!obstacles.warning, "{:?}", obstacles.lidar_m);
    let (first, everything) = observe(all);
    assert!(first.warning, "first observation: {:?}", first.lidar_m);
    assert!(everything.warning);
    for (a, b) in first.lidar_m.iter().zip(&everything.lidar_m) {
        assert!((a - b).abs() < 0.02, "first {a} m, after a held step {b} m");
    }
    // The down ray (the last) passes the payload and meets the bed under it: the hook
    // hangs above the payload, the bed's top 1.2 m above the ground.
    let down = f64::from(*everything.lidar_m.last().expect("rays"));
    let to_bed = everything.hook_pos.z - 1.2;
    assert!(
        (down - to_bed).abs() < 0.05,
        "down ray {down} m, the bed {to_bed} m below"
    );
}
