//! The committed recipes and the committed runs agree: every run under `results/models`
//! (`<recipe>/seed<k>/`) names its recipe and seed; the recipe resolves to the run's PPO
//! configuration, reward terms, scenes and curriculum as its `run.toml` records them, and
//! the recipe's run writes the first rows of the committed learning curve byte for byte
//! (a prefix of every run, a longer one across a curriculum stage change for one run).

use std::path::{Path, PathBuf};

use crane_ppo::{Recipe, RunOptions, train};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Every committed run: (run directory, recipe file, seed), a run directory being
/// `results/models/<recipe>/seed<k>/` for `recipes/<recipe>.toml` trained with seed `k`.
fn committed_runs() -> Vec<(PathBuf, PathBuf, u64)> {
    let models = root().join("results/models");
    let mut runs = Vec::new();
    for recipe in std::fs::read_dir(&models).unwrap().flatten() {
        if !recipe.path().is_dir() {
            continue;
        }
        let name = recipe.file_name().to_string_lossy().into_owned();
        for run in std::fs::read_dir(recipe.path()).unwrap().flatten() {
            let dir = run.path();
            let Some(k) = run
                .file_name()
                .to_string_lossy()
                .strip_prefix("seed")
                .and_then(|k| k.parse::<u64>().ok())
            else {
                continue;
            };
            let seed = run_toml(&dir)["config"]["seed"].as_integer().unwrap();
            assert_eq!(seed as u64, k, "{}", dir.display());
            runs.push((dir, root().join(format!("recipes/{name}.toml")), k));
        }
    }
    runs.sort();
    runs
}

fn run_toml(dir: &Path) -> toml::Table {
    std::fs::read_to_string(dir.join("run.toml"))
        .unwrap()
        .parse()
        .unwrap()
}

#[test]
fn every_committed_run_has_its_recipe_and_they_resolve_to_its_settings() {
    let runs = committed_runs();
    // The paper's protocol: models #1, #2 and the extended one on loading, seeds 0 to 4.
    for recipe in ["model1_loading", "model2_loading", "extended_loading"] {
        for k in 0..5 {
            let dir = root().join(format!("results/models/{recipe}/seed{k}"));
            assert!(runs.iter().any(|r| r.0 == dir), "no run {}", dir.display());
        }
    }
    for (dir, file, seed) in &runs {
        let what = dir.display().to_string();
        let loaded = Recipe::load(file).unwrap_or_else(|e| panic!("{what}: {e}"));
        let old = run_toml(dir);
        // The PPO configuration, but the thread count.
        let mut want: toml::Table = old["config"].as_table().unwrap().clone();
        want.remove("threads");
        let mut got = toml::Table::try_from(loaded.recipe.ppo.config(*seed, 1)).unwrap();
        got.remove("threads");
        assert_eq!(got, want, "{what}: config");
        // The scenes, in order, and the reward the first one trained with.
        let env = old["env"].as_table().unwrap();
        let scenes: Vec<String> = match env.get("scenarios") {
            Some(a) => a
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_str().unwrap().into())
                .collect(),
            None => vec![env["scenario"].as_str().unwrap().into()],
        };
        let names: Vec<String> = loaded.scenes.iter().map(|s| s.name.clone()).collect();
        assert_eq!(names, scenes, "{what}: scenes");
        assert_eq!(
            env["layout"].as_str(),
            Some(loaded.recipe.layout.name()),
            "{what}"
        );
        let r = &loaded.scenes[0].reward;
        for (term, v) in [
            ("p1", r.p1),
            ("p2", r.p2),
            ("p3", r.p3),
            ("p4", r.p4),
            ("p5", r.p5),
        ] {
            assert_eq!(env[term].as_float(), Some(v), "{what}: {term}");
        }
        assert_eq!(
            env["p4_on_swing_limit"].as_bool(),
            Some(r.p4_on_swing_limit)
        );
        assert_eq!(env["p4_on_side_pull"].as_bool(), Some(r.p4_on_side_pull));
        // Model selection.
        let sel = old["selection"].as_table().unwrap();
        let episodes = sel["validation_episodes"].as_integer().unwrap();
        assert_eq!(
            i64::from(loaded.recipe.validation_episodes),
            episodes,
            "{what}"
        );
        assert_eq!(loaded.recipe.steps, 1_000_000, "{what}");
        assert_eq!(loaded.recipe.checkpoint_every, 50_000, "{what}");
        // A run of train-ppo records its recipe whole: it is the file's.
        if let Some(rec) = old.get("recipe") {
            let rec: crane_ppo::Recipe = rec.clone().try_into().unwrap();
            assert_eq!(rec, loaded.recipe, "{what}: recipe");
            continue;
        }
        // Runs from before: the curriculum, stage by stage, from the run's own record.
        let c = loaded.recipe.curriculum.as_ref().unwrap();
        let oc = old["curriculum"].as_table().unwrap();
        let float = |v: &toml::Value| v.as_float().unwrap();
        let tols: Vec<f64> = oc["reach_tol_m"]
            .as_array()
            .unwrap()
            .iter()
            .map(float)
            .collect();
        assert_eq!(c.stages.len(), tols.len() + 1, "{what}: stages");
        assert_eq!(c.advance_success, float(&oc["advance_success"]), "{what}");
        assert_eq!(
            i64::from(c.min_episodes),
            oc["min_episodes"].as_integer().unwrap()
        );
        assert_eq!(
            c.max_stage_steps.is_some(),
            oc.contains_key("max_stage_steps")
        );
        for (k, st) in c.stages.iter().enumerate() {
            let at = format!("{what}: stage {k}");
            assert_eq!(st.reach_tol_m, tols.get(k).copied(), "{at}");
            let scale = oc
                .get("obstacle_scale")
                .and_then(|s| s.as_array().unwrap().get(k).map(float))
                .unwrap_or(1.0);
            assert_eq!(st.obstacle_scale, scale, "{at}: obstacle_scale");
            let from = |t: &toml::Value| t["from_stage"].as_integer().unwrap() as usize;
            let p4 = oc.get("stage_reward").and_then(|rs| {
                let r = rs.as_array().unwrap().iter().rfind(|r| from(r) <= k)?;
                assert_eq!(r["term"].as_str(), Some("p4"), "{at}");
                Some(r["value"].as_str().unwrap().parse::<f64>().unwrap())
            });
            assert_eq!(st.reward.p4, p4, "{at}: reward");
            let cap = oc.get("log_std_cap").and_then(|cs| {
                let c = cs.as_array().unwrap().iter().rfind(|c| from(c) <= k)?;
                Some(
                    c["max"]
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(float)
                        .collect::<Vec<_>>(),
                )
            });
            assert_eq!(st.log_std_cap, cap, "{at}: log_std_cap");
            let draws = oc
                .get("near_targets")
                .filter(|n| from(n) <= k)
                .map_or(1, |n| n["draws"].as_integer().unwrap() as u32);
            assert_eq!(st.target_draws, draws, "{at}: target_draws");
            for legacy in [
                "scene_weights",
                "final_reach_tol_m",
                "swing_from_stage",
                "obstacle_shift_m",
            ] {
                assert!(!oc.contains_key(legacy), "{at}: {legacy}");
            }
        }
    }
}

/// Rows compared on every committed run: the first rollout with the initial weights and
/// the next ones after an update each.
const EVERY_RUN_ROWS: usize = 4;

/// The run compared on a longer prefix, and how many rows: `model2_loading` seed 0 (the
/// fastest scene) up to past its first curriculum stage change (at step 110,592, row 27).
const LONG_RUN: (&str, u64, usize) = ("model2_loading", 0, 30);

/// The first rows of every committed run's learning curve, byte for byte, from its recipe
/// and seed: `EVERY_RUN_ROWS` rollouts of each run (the first with the initial weights,
/// each next one after an update), and `LONG_RUN`'s longer prefix, which takes its
/// curriculum across a stage change.
#[test]
fn a_prefix_of_every_recipe_run_writes_its_committed_learning_curve() {
    let tmp = std::env::temp_dir().join(format!("crane-recipes-{}", std::process::id()));
    let runs = committed_runs();
    let long = root().join(format!("results/models/{}/seed{}", LONG_RUN.0, LONG_RUN.1));
    assert!(
        runs.iter().any(|r| r.0 == long),
        "no run {}",
        long.display()
    );
    for (i, (dir, file, seed)) in runs.iter().enumerate() {
        let rows = if *dir == long {
            LONG_RUN.2
        } else {
            EVERY_RUN_ROWS
        };
        let mut loaded = Recipe::load(file).unwrap();
        // No model selection: it does not change the curve.
        loaded.recipe.validation_episodes = 0;
        let out = tmp.join(i.to_string());
        let opts = RunOptions {
            seed: *seed,
            out: out.clone(),
            threads: 2,
            resume: None,
            stop_at: Some((rows * loaded.recipe.ppo.0.n_steps) as u64),
            force: false,
        };
        train(&loaded, &opts, &mut |_| {}).unwrap();
        let got = std::fs::read_to_string(out.join("learning_curve.csv")).unwrap();
        let want = std::fs::read_to_string(dir.join("learning_curve.csv")).unwrap();
        let head = |s: &str| s.lines().take(1 + rows).collect::<Vec<_>>().join("\n");
        assert!(want.lines().count() > 1 + rows, "{}", dir.display());
        assert_eq!(head(&got), head(&want), "{}", dir.display());
        assert_eq!(got.lines().count(), 1 + rows, "{got}");
        if *dir == long {
            // The prefix crosses a stage change.
            let record: toml::Table = std::fs::read_to_string(out.join("run.toml"))
                .unwrap()
                .parse()
                .unwrap();
            let stages = record.get("stages").and_then(|s| s.as_array());
            assert!(
                stages.is_some_and(|s| !s.is_empty()),
                "{}: no stage change in the prefix",
                dir.display()
            );
        }
    }
    std::fs::remove_dir_all(&tmp).unwrap();
}
