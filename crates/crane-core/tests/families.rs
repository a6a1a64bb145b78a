//! Scene families: scenes drawn from a seed, validated and kept clear.

use std::path::{Path, PathBuf};

use crane_core::{Family, FamilyError, SceneKind};

fn shipped(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../scenarios/families/{name}.toml"))
}

fn drawn(s: &crane_core::Scenario) -> Vec<String> {
    s.scene
        .items
        .iter()
        .filter(|i| i.name.starts_with("drawn_"))
        .map(|i| {
            format!(
                "{} {:?} {:?}",
                i.name,
                i.pose,
                i.shape.compute_aabb(&i.pose)
            )
        })
        .collect()
}

#[test]
fn the_shipped_families_draw_valid_scenes_the_same_for_the_same_seed() {
    for name in ["unloading_clutter", "loading_rubble"] {
        let f = Family::load(&shipped(name)).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(f.scenes, 50);
        let scenes = f.draw_scenes(12).unwrap_or_else(|e| panic!("{e}"));
        let mut distinct = std::collections::BTreeSet::new();
        for (k, s) in scenes.iter().enumerate() {
            assert_eq!(s.name, format!("{name}#{k}"));
            assert_eq!(s.episodes, f.targets);
            assert_eq!(s.seed, f.seed);
            let d = drawn(s);
            assert!(!d.is_empty() && d.len() <= 5, "{name}#{k}: {d:?}");
            // The base scenario's obstacles, truck and environment are all still there.
            for item in &f.base().scene.items {
                assert!(s.scene.items.iter().any(|i| i.name == item.name));
            }
            // Drawn obstacles stand on the ground.
            for i in s
                .scene
                .items
                .iter()
                .filter(|i| i.name.starts_with("drawn_"))
            {
                assert_eq!(i.kind, SceneKind::Obstacle);
                let bb = i.shape.compute_aabb(&i.pose);
                assert!(bb.mins.z.abs() < 0.05, "{name}#{k} {}: {bb:?}", i.name);
            }
            distinct.insert(d.join(";"));
            // Scene k does not depend on how many scenes are drawn.
            assert_eq!(drawn(&f.scene(k as u32).unwrap()), drawn(s));
        }
        assert_eq!(distinct.len(), scenes.len(), "{name}: scenes repeat");
    }
}

fn family(text: &str) -> Result<Family, FamilyError> {
    let dir = std::env::temp_dir().join(format!("crane-family-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("f{}.toml", text.len()));
    std::fs::write(&path, text).unwrap();
    Family::load(&path)
}

const OK: &str = r#"
name = "t"
description = "test"
base = "unloading_free"
targets = 2
seed = 1
[obstacles]
count = [1, 2]
kinds = ["box"]
along = [0.4, 0.6]
across_m = [-1.0, 1.0]
[obstacles.box]
size_min = [0.5, 0.5, 0.5]
size_max = [1.0, 1.0, 1.0]
"#;

#[test]
fn bad_families_are_refused_naming_the_field() {
    assert!(family(OK).is_ok());
    let msg = |t: String| family(&t).map(|_| ()).unwrap_err().to_string();
    let m = msg(OK.replace("targets = 2", "targets = 2\nextra = 1"));
    assert!(m.contains("extra"), "{m}");
    let m = msg(OK.replace("kinds = [\"box\"]", "kinds = [\"box\", \"fence\"]"));
    assert!(m.contains("obstacles.fence"), "{m}");
    let m = msg(OK.replace("count = [1, 2]", "count = [3, 2]"));
    assert!(m.contains("obstacles.count"), "{m}");
    let m = msg(OK.replace("along = [0.4, 0.6]", "along = [0.4, 1.6]"));
    assert!(m.contains("obstacles.along"), "{m}");
    let m = msg(OK.replace("base = \"unloading_free\"", "base = \"nowhere\""));
    assert!(m.contains("base scenario"), "{m}");
    // Boxes that cannot fit between the truck and the target region.
    let crowded = family(
        &OK.replace("size_min = [0.5, 0.5, 0.5]", "size_min = [6.0, 6.0, 1.0]")
            .replace("size_max = [1.0, 1.0, 1.0]", "size_max = [7.0, 7.0, 1.0]"),
    )
    .unwrap();
    let m = crowded.scene(0).unwrap_err().to_string();
    assert!(m.contains("no valid scene"), "{m}");
}

/// Why the last draw of a crowded scene was refused is a typed error, shown as before.
#[test]
fn a_crowded_scene_says_why_its_last_draw_was_refused() {
    use crane_core::{DrawError, PayloadPlace};

    // Boxes too wide to stand anywhere between the truck and the target region.
    let crowded = family(
        &(OK.replace("size_min = [0.5, 0.5, 0.5]", "size_min = [6.0, 6.0, 1.0]")
            .replace("size_max = [1.0, 1.0, 1.0]", "size_max = [7.0, 7.0, 1.0]")
            .replace("count = [1, 2]", "count = [1, 1]")
            // A length of its own: the helper names the file by it, and tests run at once.
            + "# one box, typed errors\n"),
    )
    .unwrap();
    let err = crowded.scene(0).unwrap_err();
    let msg = err.to_string();
    let FamilyError::Crowded { scene, last, .. } = err else {
        panic!("not crowded: {msg}")
    };
    assert_eq!(scene, 0);
    let why = last.to_string();
    assert!(msg.contains(&format!("(last: {why})")), "{msg}");
    match *last {
        DrawError::NearPayload {
            item,
            clearance_m,
            what,
        } => {
            assert_eq!(item, "drawn_0");
            assert_eq!(clearance_m, 0.5);
            let place = match what {
                PayloadPlace::Start => "the payload at the start",
                PayloadPlace::TargetRegion => "the target region",
            };
            assert_eq!(why, format!("`drawn_0` is within 0.5 m of {place}"));
        }
        DrawError::NearItem { item, other, .. } => {
            assert_eq!(why, format!("`{item}` is within 0.5 m of `{other}`"));
        }
        DrawError::OnCrane { item } => assert_eq!(why, format!("`{item}` stands on the crane")),
        DrawError::Scenario(e) => assert_eq!(why, e.to_string()),
        other => panic!("unexpected: {other}"),
    }
}
