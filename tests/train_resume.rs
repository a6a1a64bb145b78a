//! A training run killed (SIGKILL) at several points and resumed with `train-ppo --resume
//! DIR` writes the same learning curve, the same checkpoints and the same `model.ppo`,
//! byte for byte, as the uninterrupted run of the same command; a truncated newest
//! checkpoint is skipped with a message naming it and the one before it is used.
//!
//! The run is short (3072 steps of `loading_free`, 4 environments, a checkpoint every 512
//! steps) and its curriculum changes stage every 768 steps, so the kills land with
//! episodes in flight across stage changes.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_train-ppo");

const RECIPE: &str = r#"
description = "A short run for the resume test"
scenes = ["loading_free"]
layout = "paper"
steps = 3072
checkpoint_every = 512
validation_episodes = 2

[ppo]
n_envs = 4
n_steps = 256
n_epochs = 2
minibatch_size = 64
hidden = [16, 16]

[curriculum]
advance_success = 0.7
min_episodes = 100
max_stage_steps = 768

[[curriculum.stage]]
reach_tol_m = 2.0

[[curriculum.stage]]
reach_tol_m = 1.0

[[curriculum.stage]]
"#;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("train-resume-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn train(args: &[&str]) -> Command {
    train_on(args, 1)
}

fn train_on(args: &[&str], threads: usize) -> Command {
    let mut c = Command::new(BIN);
    c.args(args)
        .args(["--threads", &threads.to_string(), "--quiet"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    c
}

/// Rows of the run's learning curve so far.
fn rows(out: &Path) -> usize {
    std::fs::read_to_string(out.join("learning_curve.csv"))
        .map_or(0, |t| t.lines().count().saturating_sub(1))
}

/// Starts `cmd` and kills it (SIGKILL) once its learning curve has `at` rows.
fn kill_at(mut cmd: Command, out: &Path, at: usize) {
    let mut child = cmd.spawn().expect("spawn train-ppo");
    let t0 = Instant::now();
    while rows(out) < at {
        if child.try_wait().expect("wait").is_some() {
            panic!("the run ended before {at} rows");
        }
        assert!(t0.elapsed() < Duration::from_secs(600), "no progress");
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().expect("kill");
    child.wait().expect("reap");
}

fn finish(cmd: &mut Command) -> String {
    let o = cmd.output().expect("run train-ppo");
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "{err}");
    err
}

/// Every file of the run that must be byte-identical: the curve, the checkpoints and the
/// model (run.toml holds wall times and the resume's own record).
fn outputs(out: &Path) -> Vec<(String, Vec<u8>)> {
    let mut files = vec![
        (
            "learning_curve.csv".to_string(),
            std::fs::read(out.join("learning_curve.csv")).unwrap(),
        ),
        (
            "model.ppo".to_string(),
            std::fs::read(out.join("model.ppo")).unwrap(),
        ),
    ];
    let mut ckpts: Vec<PathBuf> = std::fs::read_dir(out.join("checkpoints"))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "ppo"))
        .collect();
    ckpts.sort();
    for p in ckpts {
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        files.push((name, std::fs::read(&p).unwrap()));
    }
    files
}

fn assert_same(a: &Path, b: &Path) {
    let (x, y) = (outputs(a), outputs(b));
    let names = |v: &[(String, Vec<u8>)]| v.iter().map(|f| f.0.clone()).collect::<Vec<_>>();
    assert_eq!(names(&x), names(&y));
    for ((name, p), (_, q)) in x.iter().zip(&y) {
        assert!(p == q, "{name} differs after the resume");
    }
}

#[test]
fn a_killed_run_resumes_to_the_same_bytes() {
    let dir = tmp("runs");
    let recipe = dir.join("short.toml");
    std::fs::write(&recipe, RECIPE).unwrap();
    let r = recipe.to_string_lossy().to_string();
    let whole = dir.join("whole");
    let w = whole.to_string_lossy().to_string();
    finish(&mut train(&["--recipe", &r, "--seed", "5", "--out", &w]));

    // Killed three times (after 3, 6 and 9 of the 12 iterations) and resumed each time.
    let cut = dir.join("cut");
    let c = cut.to_string_lossy().to_string();
    kill_at(
        train(&["--recipe", &r, "--seed", "5", "--out", &c]),
        &cut,
        3,
    );
    kill_at(train(&["--resume", &c]), &cut, 6);
    kill_at(train(&["--resume", &c]), &cut, 9);
    let said = finish(&mut train(&["--resume", &c]));
    assert!(said.contains("resume: from"), "{said}");
    assert_same(&whole, &cut);

    // The newest checkpoint cut short: skipped with its name, the one before used.
    let trunc = dir.join("trunc");
    let t = trunc.to_string_lossy().to_string();
    kill_at(
        train(&["--recipe", &r, "--seed", "5", "--out", &t]),
        &trunc,
        8,
    );
    let mut ckpts: Vec<PathBuf> = std::fs::read_dir(trunc.join("checkpoints"))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "ppo"))
        .collect();
    ckpts.sort_by_key(|p| {
        p.file_stem().unwrap().to_string_lossy()[5..]
            .parse::<u64>()
            .unwrap()
    });
    assert!(ckpts.len() >= 2, "{ckpts:?}");
    let newest = ckpts.last().unwrap();
    let bytes = std::fs::read(newest).unwrap();
    std::fs::write(newest, &bytes[..bytes.len() / 2]).unwrap();
    let said = finish(&mut train(&["--resume", &t]));
    assert!(
        said.contains(&format!("skipping {}", newest.display())),
        "{said}"
    );
    assert_same(&whole, &trunc);
    let _ = std::fs::remove_dir_all(&dir);
}

/// The plain gradient (`gradient = "plain"`) resumes exactly too, on two threads, and
/// its learning curve does not depend on the thread count (the checkpoints and the model
/// record the thread count in their configuration, so only the curve is compared across
/// thread counts).
#[test]
fn a_killed_run_of_the_plain_gradient_resumes_to_the_same_bytes() {
    let dir = tmp("plain");
    let recipe = dir.join("plain.toml");
    let text = RECIPE.replace(
        "hidden = [16, 16]",
        "hidden = [16, 16]\ngradient = \"plain\"",
    );
    assert!(text.contains("gradient = \"plain\""));
    std::fs::write(&recipe, text).unwrap();
    let r = recipe.to_string_lossy().to_string();
    let run = |name: &str, threads: usize| {
        let out = dir.join(name);
        let o = out.to_string_lossy().to_string();
        finish(&mut train_on(
            &["--recipe", &r, "--seed", "7", "--out", &o],
            threads,
        ));
        out
    };
    let one = run("one", 1);
    let two = run("two", 2);

    let cut = dir.join("cut");
    let c = cut.to_string_lossy().to_string();
    kill_at(
        train_on(&["--recipe", &r, "--seed", "7", "--out", &c], 2),
        &cut,
        4,
    );
    kill_at(train_on(&["--resume", &c], 2), &cut, 9);
    let said = finish(&mut train_on(&["--resume", &c], 2));
    assert!(said.contains("resume: from"), "{said}");
    assert_same(&two, &cut);
    let curve = |d: &Path| std::fs::read(d.join("learning_curve.csv")).unwrap();
    assert!(
        curve(&one) == curve(&two),
        "the curve depends on the thread count"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
