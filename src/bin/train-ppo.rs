//! `train-ppo`: trains a PPO policy on a crane scenario (see `train-ppo --help`), then
//! plots its learning curve (the paper's Figure 3) beside `learning_curve.csv`.

fn main() -> std::process::ExitCode {
    let code = crane_ppo::cli::main();
    if code == std::process::ExitCode::SUCCESS
        && let Some(out) = crane_ppo::cli::out_dir_of_args()
        && let Err(e) = crane_bench::paper::plot_run_curve(&out)
    {
        #[allow(clippy::print_stderr)]
        {
            eprintln!("train-ppo: learning-curve plot: {e}");
        }
    }
    code
}
