//! `train-ppo`: trains a PPO policy on a crane scenario (see `train-ppo --help`).

fn main() -> std::process::ExitCode {
    crane_ppo::cli::main()
}
