//! Shipped scenarios load; bad scenario files are refused with errors naming file and field.

use std::path::{Path, PathBuf};

use crane_core::{Family, Scenario, ScenarioError, TaskKind};

/// The `.toml` files of `dir`, sorted.
fn toml_files(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.expect("directory entry").path())
        .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files
}

fn stem(p: &Path) -> String {
    p.file_stem().unwrap().to_string_lossy().into_owned()
}

/// The repository's `scenarios/` directory, found from this crate, not from the code
/// under test.
fn repo_scenarios() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios")
}

/// Every `.toml` file of `scenarios/` loads and validates, by path and by name.
#[test]
fn every_shipped_scenario_loads_and_validates() {
    let files = toml_files(&repo_scenarios());
    // The eight shipped when this test was written: loading and unloading, each free,
    // with a fence, a desk (lidar) and tripods. More may come; none may vanish unseen.
    assert!(files.len() >= 8, "only {} scenario files", files.len());
    let names: Vec<String> = files.iter().map(|p| stem(p)).collect();
    let mut sorted = names.clone();
    sorted.sort();
    assert_eq!(
        Scenario::shipped_names(),
        sorted,
        "the shipped names are the files"
    );
    let mut loaded = 0;
    for (file, name) in files.iter().zip(&names) {
        let s = Scenario::load(file).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(&s.name, name, "{}: its name is its file's", file.display());
        let kind = if name.starts_with("unloading_") {
            TaskKind::Unloading
        } else {
            assert!(name.starts_with("loading_"), "{name}");
            TaskKind::Loading
        };
        assert_eq!(s.task, kind, "{name}");
        assert!(s.episodes >= 1, "{name}");
        assert!(s.scene.items.iter().any(|i| i.name == "ground"), "{name}");
        assert!(
            s.scene.items.iter().any(|i| i.name == "timber_structure"),
            "{name}"
        );
        assert!(s.overrides.is_empty(), "{name}");
        // The same by name.
        let by_name = Scenario::by_name(name).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(by_name.name, s.name);
        assert_eq!(by_name.payload, s.payload);
        loaded += 1;
    }
    assert_eq!(loaded, files.len());
    for name in [
        "loading_free",
        "loading_lidar",
        "loading_fence",
        "loading_tripods",
        "unloading_free",
        "unloading_lidar",
        "unloading_fence",
        "unloading_tripods",
    ] {
        assert!(names.iter().any(|n| n == name), "{name} is missing");
    }
}

/// Every `.toml` file of `scenarios/families/` loads as a family and draws its first
/// scene.
#[test]
fn every_shipped_family_loads_and_draws() {
    let dir = repo_scenarios().join("families");
    let files = toml_files(&dir);
    assert!(files.len() >= 2, "only {} family files", files.len());
    let mut loaded = 0;
    for file in &files {
        let name = stem(file);
        let f = Family::load(file).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(f.name, name, "{}: its name is its file's", file.display());
        assert!(f.scenes >= 1 && f.targets >= 1, "{name}");
        let s = f.scene(0).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(s.name, format!("{name}#0"));
        assert_eq!(s.task, f.base().task, "{name}");
        loaded += 1;
    }
    assert_eq!(loaded, files.len());
}

/// A shipped file with one edit applied, written beside the shipped assets so that
/// relative asset paths resolve; returns the error message.
fn error_after_edit(edit: impl Fn(&str) -> String) -> (String, ScenarioError) {
    let base = Scenario::shipped_dir().join("unloading_fence.toml");
    let text = std::fs::read_to_string(&base).expect("read shipped scenario");
    let edited = edit(&text);
    assert_ne!(edited, text, "the edit must change the file");
    let fake = Scenario::shipped_dir().join("edited_for_test.toml");
    let err = Scenario::from_toml(&edited, &fake).expect_err("edited file must be refused");
    (err.to_string(), err)
}

fn assert_names(msg: &str, field: &str) {
    assert!(msg.contains("edited_for_test.toml"), "no file in: {msg}");
    assert!(msg.contains(field), "no field `{field}` in: {msg}");
}

#[test]
fn missing_field_is_refused() {
    let (msg, err) = error_after_edit(|t| t.replace("mass_kg = 200.0\n", ""));
    assert!(matches!(err, ScenarioError::Parse { .. }), "{msg}");
    assert_names(&msg, "mass_kg");
}

#[test]
fn unknown_field_is_refused_with_line() {
    let (msg, err) =
        error_after_edit(|t| t.replace("mass_kg = 200.0\n", "mass_kg = 200.0\ncolour = \"red\"\n"));
    assert_names(&msg, "colour");
    let ScenarioError::Parse { line, .. } = err else {
        panic!("expected a parse error: {msg}")
    };
    let expected = std::fs::read_to_string(Scenario::shipped_dir().join("unloading_fence.toml"))
        .expect("read")
        .lines()
        .position(|l| l.starts_with("mass_kg = 200.0"))
        .expect("line")
        + 2;
    assert_eq!(line, expected, "{msg}");
}

#[test]
fn negative_mass_is_refused() {
    let (msg, _) = error_after_edit(|t| t.replace("mass_kg = 200.0", "mass_kg = -200.0"));
    assert_names(&msg, "payload.mass_kg");
}

#[test]
fn a_reward_of_the_wrong_sign_is_refused() {
    let (msg, _) = error_after_edit(|t| t.replace("p2 = -0.01", "p2 = 0.01"));
    assert_names(&msg, "reward.p2");
    assert!(msg.contains("<= 0"), "{msg}");
}

#[test]
fn one_reward_term_is_set_from_text_and_checked() {
    let s = Scenario::by_name("unloading_free").expect("shipped");
    let mut r = s.reward;
    r.set("p5", "500").expect("p5 = 500");
    assert_eq!(r.p5, 500.0);
    r.set("p4_on_side_pull", "true").expect("flag");
    assert!(r.p4_on_side_pull);
    // Refused edits leave the spec as it was.
    let before = r;
    for (term, value, says) in [
        ("p2", "0.5", "<= 0"),
        ("p5", "-1", ">= 0"),
        ("p5", "much", "not a number"),
        ("p4_on_swing_limit", "yes", "not true or false"),
        ("p6", "1", "unknown reward term"),
    ] {
        let e = r.set(term, value).expect_err(term);
        assert!(e.contains(says), "{term}={value}: {e}");
    }
    assert_eq!(r, before);
}

#[test]
fn target_outside_reach_is_refused() {
    let (msg, _) =
        error_after_edit(|t| t.replace("center = [-3.5, 7.5, 0.4]", "center = [-3.5, 14.0, 0.4]"));
    assert_names(&msg, "target");
    assert!(msg.contains("reach"), "{msg}");
}

#[test]
fn target_inside_obstacle_is_refused() {
    let (msg, _) =
        error_after_edit(|t| t.replace("center = [-3.5, 7.5, 0.4]", "center = [-3.5, 3.6, 0.4]"));
    assert_names(&msg, "target");
    assert!(msg.contains("fence"), "{msg}");
}

#[test]
fn missing_mesh_file_is_refused() {
    let (msg, _) =
        error_after_edit(|t| t.replace("assets/timber_structure.obj", "assets/no_such_mesh.obj"));
    assert_names(&msg, "environment[0].file");
    assert!(msg.contains("no_such_mesh.obj"), "{msg}");
}

#[test]
fn malformed_toml_names_the_line() {
    let (msg, err) = error_after_edit(|t| t.replacen("episodes = 100", "episodes = = 100", 1));
    let ScenarioError::Parse { line, .. } = err else {
        panic!("expected a parse error: {msg}")
    };
    assert_eq!(line, 4, "{msg}");
}

#[test]
fn missing_file_is_an_io_error() {
    let err = Scenario::load(Path::new("/no/such/scenario.toml")).expect_err("must fail");
    assert!(err.to_string().contains("/no/such/scenario.toml"));
}

#[test]
fn one_resolver_reads_names_and_paths_and_names_the_shipped_ones_when_lost() {
    let by_name = Scenario::resolve("loading_fence").unwrap();
    let path = Scenario::shipped_dir().join("loading_fence.toml");
    let by_path = Scenario::resolve(path.to_str().unwrap()).unwrap();
    assert_eq!(by_name.name, by_path.name);
    let err = Scenario::resolve("loading_fense").unwrap_err();
    assert!(matches!(err, ScenarioError::Unknown { .. }), "{err}");
    let msg = err.to_string();
    assert!(
        msg.contains("loading_fense") && msg.contains("loading_fence"),
        "{msg}"
    );
    assert!(
        Scenario::shipped_names()
            .iter()
            .any(|n| n == "unloading_free")
    );
    // A path that does not exist is an I/O error naming the file, not a name lookup.
    let err = Scenario::resolve("nowhere/x.toml").unwrap_err();
    assert!(matches!(err, ScenarioError::Io { .. }), "{err}");
}

#[test]
fn the_success_table_is_validated_and_defaults_when_absent() {
    for (edit, field) in [
        ("placement_tol_m = 0.3", "placement_tol_m = 0.0"),
        ("settle_s = 5.0", "settle_s = -1.0"),
        (
            "max_residual_swing_deg = 2.0",
            "max_residual_swing_deg = nan",
        ),
        ("max_payload_speed_m_s = 0.1", "max_payload_speed_m_s = 0.0"),
    ] {
        let (msg, _) = error_after_edit(|t| t.replace(edit, field));
        let name = field.split(' ').next().unwrap();
        assert_names(&msg, &format!("success.{name}"));
    }
    let (msg, _) = error_after_edit(|t| t.replace("settle_s = 5.0", "settle = 5.0"));
    assert!(msg.contains("settle"), "{msg}");
    // Without the table, the defaults.
    let base = Scenario::shipped_dir().join("unloading_fence.toml");
    let text = std::fs::read_to_string(&base).unwrap();
    let i = text.find("[success]").unwrap();
    let j = i + text[i..].find("\n\n").unwrap();
    let without = format!("{}{}", &text[..i], &text[j..]);
    let s = Scenario::from_toml(&without, &base).unwrap();
    assert_eq!(s.success, crane_core::SuccessSpec::default());
    assert_eq!(
        Scenario::by_name("unloading_fence").unwrap().success,
        s.success
    );
}

/// Every shipped scenario names its support, and the payload's resting pose below its
/// targets lies on it, the payload's radius above its top (bed top z = 1.2, ground z = 0),
/// 0.25 m below the approach point.
#[test]
fn every_shipped_target_rests_on_its_support() {
    for path in toml_files(&repo_scenarios()) {
        let s = Scenario::load(&path).unwrap();
        let (top, name) = match s.task {
            crane_core::TaskKind::Loading => (1.2, "bed"),
            crane_core::TaskKind::Unloading => (0.0, "ground"),
        };
        assert_eq!(s.support.0, name, "{}", s.name);
        for p in s.target.grid(3) {
            let (rest, _) = s.rest_for(p);
            assert!(
                (rest.z - (top + s.payload.radius_m)).abs() < 1e-3,
                "{}: {rest}",
                s.name
            );
            assert!((p.z - rest.z - 0.25).abs() < 1e-3, "{}: {p} {rest}", s.name);
            assert_eq!(s.rests_on(p), [name], "{}", s.name);
        }
    }
}

#[test]
fn a_support_that_is_not_in_the_scene_is_refused() {
    let (msg, _) = error_after_edit(|t| t.replace("support = \"ground\"", "support = \"roof\""));
    assert_names(&msg, "target.support");
    assert!(msg.contains("roof") && msg.contains("fence"), "{msg}");
}

/// A file without `target.support` takes what the payload rests on below the region's
/// centre.
#[test]
fn a_file_without_a_support_takes_what_lies_below_the_target() {
    let base = Scenario::shipped_dir().join("loading_fence.toml");
    let text = std::fs::read_to_string(&base).unwrap();
    let edited = text.replace("support = \"bed\"\n", "");
    assert_ne!(edited, text);
    let s = Scenario::from_toml(&edited, &Scenario::shipped_dir().join("no_support.toml")).unwrap();
    assert_eq!(s.support.0, "bed");
}

/// A support the payload does not rest on below the targets is refused, naming what it
/// would rest on.
#[test]
fn a_support_below_which_the_payload_does_not_rest_is_refused() {
    let (msg, _) = error_after_edit(|t| t.replace("support = \"ground\"", "support = \"bed\""));
    assert_names(&msg, "target.support");
    assert!(msg.contains("`ground`"), "{msg}");
}
