//! `bench-planners`: runs every registered planner on the same seeded targets of a
//! scenario set and writes episodes.csv, summary.csv, meta.json and plots.
//! See `bench-planners --help`.

fn main() -> std::process::ExitCode {
    crane_bench::cli::main()
}
