//! The crane's structure is in the world: a tall pole standing where the boom sweeps as
//! the crane slews (1 m from the slew axis, between the truck bed and the target region,
//! clear of the payload's path) ends the direct lift in a collision of the boom with the
//! pole, while the same lift without the pole succeeds.

use std::sync::Arc;

use crane_core::{Outcome, Scenario, Task};
use crane_mpc::{MpcConfig, direct_mpc};
use crane_sim::{Env, RunOptions, SimConfig, run_task};

fn with_pole() -> Arc<Scenario> {
    let base = Scenario::shipped_dir().join("unloading_free.toml");
    let text = std::fs::read_to_string(&base).expect("scenario");
    let pole = "\n[[obstacles]]\nname = \"pole\"\nshape = \"cylinder\"\n\
                center = [-0.77, 0.64, 5.0]\nradius = 0.2\nheight = 10.0\n";
    let path = Scenario::shipped_dir().join("unloading_free_pole.toml");
    Arc::new(Scenario::from_toml(&format!("{text}{pole}"), &path).expect("scenario with a pole"))
}

#[test]
fn a_tall_pole_in_the_booms_sweep_ends_the_direct_lift_as_a_boom_collision() {
    let free = Arc::new(Scenario::by_name("unloading_free").expect("scenario"));
    let pole = with_pole();
    for seed in 0..3 {
        for (s, expect_pole) in [(&free, false), (&pole, true)] {
            let task = Task::sample(Arc::clone(s), seed);
            let mut env = Env::new(task.clone(), SimConfig::default()).expect("env");
            let mut mpc = direct_mpc(MpcConfig::from_scenario(s).expect("config")).expect("mpc");
            let run = run_task(&mut env, &mut mpc, task, None, RunOptions::default());
            if expect_pole {
                assert!(
                    matches!(&run.outcome, Outcome::Collision { with, by }
                        if with == "pole" && ["boom", "extension", "column"].contains(&by.as_str())),
                    "seed {seed}: {:?}",
                    run.outcome
                );
            } else {
                assert_eq!(
                    run.outcome,
                    Outcome::Reached,
                    "seed {seed} without the pole"
                );
            }
        }
    }
}
