//! Observation inputs stay in range off the training distribution: with the layout's
//! floor on the normaliser (`[ppo] input_floor`), a target 8 m outside the training
//! region gives network inputs within 9 (its 8 m over the 1 m floor, and the payload's
//! own offset), short of the clip; without the floor the target's height, constant in
//! training, goes to the clip.

use std::sync::Arc;

use crane_core::{DVec3, Scenario};
use crane_ppo::{CraneEnv, ObsLayout, PpoEnv, RunningNorm};

/// The normaliser after the observations of random-action episodes on `loading_free`,
/// with the crane environment's floor or without one.
fn trained_norm(floor: bool) -> RunningNorm {
    let s = Arc::new(Scenario::by_name("loading_free").unwrap());
    let mut env = CraneEnv::new(s, ObsLayout::Paper).unwrap();
    let d = env.obs_dim();
    let f = if floor { env.input_floor() } else { Vec::new() };
    let mut norm = RunningNorm::new(d, 10.0).with_floor(f);
    let mut obs = vec![0.0f32; d];
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    for ep in 0..20u64 {
        env.reset(ep, &mut obs);
        norm.update(&obs);
        for _ in 0..100 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let a: Vec<f32> = (0..3)
                .map(|k| ((state >> (16 * k)) & 0xFFFF) as f32 / 32768.0 - 1.0)
                .collect();
            let st = env.step(&a, &mut obs);
            norm.update(&obs);
            if st.ended() {
                break;
            }
        }
    }
    norm
}

/// A paper-layout vector with the payload at rest at the start and the target 8 m from
/// the training region's centre (horizontally, and 1.2 m lower: an unloading target).
fn far_target(s: &Scenario) -> Vec<f32> {
    let p = s.payload.start;
    let t = s.target.center + DVec3::new(0.0, 8.0, -1.2);
    vec![
        p.x as f32,
        p.y as f32,
        p.z as f32,
        t.x as f32,
        t.y as f32,
        t.z as f32,
        (p - t).length() as f32,
        0.0,
        0.0,
        0.0,
    ]
}

#[test]
fn a_target_8_m_outside_the_training_region_stays_in_range() {
    let s = Scenario::by_name("loading_free").unwrap();
    let x = far_target(&s);
    let with = trained_norm(true).normalize(&x);
    let worst = with.iter().map(|v| v.abs()).fold(0.0f32, f32::max);
    assert!(worst <= 9.0, "inputs {with:?}");
    // Without the floor the target's height (constant in training) is at the clip.
    let without = trained_norm(false).normalize(&x);
    assert_eq!(without[5].abs(), 10.0, "inputs {without:?}");
}

#[test]
fn the_floor_is_one_scale_per_input_of_each_layout() {
    let s = Scenario::by_name("loading_lidar").unwrap();
    for layout in [ObsLayout::Paper, ObsLayout::Extended] {
        let n = layout.len(&s);
        let f = layout.input_floor(n);
        assert_eq!(f.len(), n);
        assert!(f.iter().all(|x| *x > 0.0 && x.is_finite()), "{f:?}");
    }
    assert_eq!(
        ObsLayout::Paper.input_floor(10)[5],
        1.0,
        "the target's height"
    );
}
