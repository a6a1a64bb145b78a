//! Touchdown and set-down on the support: a slow landing over the target region is a
//! touchdown and the sling goes slack once the tip is lowered further; a fast one, or
//! one outside the region, is a collision with the support that records its speed.
//!
//! The scene is `loading_free` with its target region moved over the payload's start on
//! the ground and the ground as the support, so the load is lifted straight up and set
//! back down without a swing.

use std::sync::Arc;

use crane_core::{Action, DVec3, FieldSet, Outcome, Scenario, Task};
use crane_sim::{Env, SimConfig, Step};

/// `loading_free` with the target region `offset` (m, horizontal) from the start, 0.25 m
/// above the ground, and the ground as the support.
fn lift_in_place(offset: [f64; 2]) -> Arc<Scenario> {
    let base = Scenario::by_name("loading_free").unwrap();
    let st = base.payload.start;
    let sets = [
        FieldSet::parse(&format!(
            "target.center=[{}, {}, {}]",
            st.x + offset[0],
            st.y + offset[1],
            st.z + 0.25
        ))
        .unwrap(),
        FieldSet::parse("target.half_extents=[0.2, 0.2]").unwrap(),
        FieldSet::parse("target.support=\"ground\"").unwrap(),
    ];
    Arc::new(Scenario::load_with(&base.source, &sets).unwrap())
}

/// Moves the tip target towards `to` by at most `speed` per second, then holds it for
/// `hold_s`; stops at the first step that ends the episode (a reach goes on into the
/// set-down window).
fn move_tip(env: &mut Env, tip: &mut DVec3, to: DVec3, speed: f64, hold_s: f64) -> Option<Step> {
    let period = env.scenario().limits.control_period_s;
    let mut held = 0.0;
    loop {
        let d = to - *tip;
        let max = speed * period;
        if d.length() > max {
            *tip += d.normalize() * max;
        } else {
            *tip = to;
            held += period;
        }
        let st = env.step(Action::TipTarget(*tip));
        if st.terminated == Some(Outcome::Reached) {
            assert!(env.continue_after_reach());
        } else if st.terminated.is_some() {
            return Some(st);
        }
        if held >= hold_s {
            return None;
        }
    }
}

/// The load lifted slowly to `height` above its start and held still.
fn lifted(s: &Arc<Scenario>, height: f64) -> (Env, DVec3) {
    let task = Task::sample(Arc::clone(s), 3);
    let mut env = Env::new(task, SimConfig::default()).unwrap();
    let mut tip = env.state().tip_pos;
    let up = tip + DVec3::Z * height;
    assert!(move_tip(&mut env, &mut tip, up, 0.05, 3.0).is_none());
    (env, tip)
}

#[test]
fn the_sling_carries_the_load_while_it_hangs() {
    let s = lift_in_place([0.0, 0.0]);
    let (env, _) = lifted(&s, 0.3);
    let t = env.sling_tension();
    assert!((t - 1.0).abs() < 0.05, "tension {t} of the weight");
    assert!(env.touchdown().is_none());
}

#[test]
fn a_slow_landing_is_a_touchdown_and_lowering_further_slackens_the_sling() {
    let s = lift_in_place([0.0, 0.0]);
    let (mut env, mut tip) = lifted(&s, 0.3);
    let (rest, _) = s.rest_for(env.task().target);
    // Lower at 5 cm/s to 10 cm below the tip that holds the payload at rest.
    let low = s.tip_for(rest) - DVec3::Z * 0.1;
    let ended = move_tip(&mut env, &mut tip, low, 0.05, 3.0);
    assert!(
        ended.is_none(),
        "{:?} {:?}",
        ended.map(|e| e.terminated),
        env.impact()
    );
    let td = env.touchdown().expect("a touchdown");
    assert!(td.speed_m_s < 0.1, "{td:?}");
    assert_eq!(td.outside_m, 0.0);
    let t = env.sling_tension();
    assert!(
        t < s.success.max_rest_tension,
        "tension {t} of the weight at rest"
    );
    let p = env.state().payload_pos;
    // Resting on the ground, the payload's radius above it (the target, drawn within
    // 0.2 m of the start, sets only the height of the resting pose here).
    assert!((p.z - rest.z).abs() < 0.005, "{p} vs {rest}");
    assert!(env.impact().is_none());
}

#[test]
fn a_landing_at_one_metre_per_second_is_a_collision_with_the_support() {
    let s = lift_in_place([0.0, 0.0]);
    let (mut env, mut tip) = lifted(&s, 0.8);
    let (rest, _) = s.rest_for(env.task().target);
    let st = move_tip(
        &mut env,
        &mut tip,
        s.tip_for(rest) - DVec3::Z * 1.0,
        1.0,
        2.0,
    )
    .expect("the landing ends the episode");
    assert_eq!(
        st.terminated,
        Some(Outcome::Collision {
            with: "ground".into(),
            by: "payload".into()
        })
    );
    let hit = env.impact().expect("the impact is recorded");
    assert!(hit.speed_m_s > 0.7 && hit.speed_m_s < 1.3, "{hit:?}");
    assert!(env.touchdown().is_none());
}

#[test]
fn a_slow_landing_outside_the_target_region_is_a_collision() {
    // The region 1 m away from the start: the payload lands 0.8 m outside it.
    let s = lift_in_place([1.0, 0.0]);
    let (mut env, mut tip) = lifted(&s, 0.3);
    let down = tip - DVec3::Z * 0.5;
    let st = move_tip(&mut env, &mut tip, down, 0.05, 1.0).expect("the landing ends the episode");
    assert!(matches!(st.terminated, Some(Outcome::Collision { .. })));
    let hit = env.impact().expect("the impact is recorded");
    assert!((hit.outside_m - 0.8).abs() < 0.02, "{hit:?}");
    assert!(hit.speed_m_s < 0.1, "{hit:?}");
}
