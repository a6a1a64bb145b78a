//! `paper-table3`: the paper's Table 3 and figures with every planner, written by
//! [`crane_bench::paper::write_table3`] (see `paper-table3 --help`).
//!
//! Bad arguments, and a planner of the table that cannot run (a model file missing,
//! truncated, or of another task or layout), exit with code 2 before any episode; a run
//! or write that fails exits with code 1.
// A command line prints its results and errors.
#![allow(clippy::print_stdout, clippy::print_stderr)]

use std::num::{NonZeroU32, NonZeroUsize};
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use crane_bench::paper::{TablePlan, write_table3};
use crane_bench::{BenchError, Registry};

/// Reproduce the paper's Table 3 and its figures with this workspace's planners.
#[derive(Debug, Parser)]
#[command(
    name = "paper-table3",
    version,
    long_about = None,
    after_help = "Runs every training seed of PPO models #1, #2 and the extended one under \
                  the paper's protocol (trained on loading, run on every task), of #2 trained \
                  and run with the paper's lidar (rays hit everything: the tasks with \
                  lidar.sees = everything), of #1 and #2 per task, and rrt-mpc and \
                  direct-mpc on the four evaluation tasks and \
                  writes into --out: table3.csv (mean over seeds, interquartile mean, \
                  bootstrap interval), table3_seeds.csv (every seed), table3.md (beside the \
                  paper's numbers), episodes.csv and summary.csv of every run, meta.json, \
                  and the figures (success, time, swing, lift paths, learning curves).\n\
                  Exit status: 0 done; 1 a run or write failed; 2 bad arguments or a \
                  planner that cannot run (checked before any episode)."
)]
struct Args {
    /// Output directory.
    #[arg(long, default_value = "results/paper")]
    out: PathBuf,
    /// Episodes (seeded targets) per planner and task [default: the scenario's, 100].
    #[arg(long)]
    episodes: Option<NonZeroU32>,
    /// Worker threads [default: the number of cores].
    #[arg(long)]
    threads: Option<NonZeroUsize>,
    /// Write wall-clock timing columns as 0 (byte-identical reruns).
    #[arg(long)]
    no_timings: bool,
    /// No progress bars.
    #[arg(long)]
    quiet: bool,
}

fn main() -> ExitCode {
    let args = Args::parse();
    let plan = TablePlan {
        out: args.out,
        episodes: args.episodes,
        threads: args
            .threads
            .unwrap_or_else(|| std::thread::available_parallelism().unwrap_or(NonZeroUsize::MIN)),
        timings: !args.no_timings,
        progress: !args.quiet,
    };
    match write_table3(&plan, &Registry::builtin()) {
        Ok(report) => {
            if !args.quiet {
                println!("{}", report.markdown);
                println!(
                    "wall time {:.1} s ({} threads)",
                    report.wall_s, plan.threads
                );
            }
            println!(
                "wrote {} files to {}",
                report.written.len(),
                plan.out.display()
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            match e {
                BenchError::Build { .. }
                | BenchError::Unavailable { .. }
                | BenchError::UnknownPlanner { .. } => ExitCode::from(2),
                _ => ExitCode::FAILURE,
            }
        }
    }
}
