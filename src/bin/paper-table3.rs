//! `paper-table3`: the paper's Table 3 and figures with every planner (see
//! `paper-table3 --help` and `crane_bench::paper`).

fn main() -> std::process::ExitCode {
    crane_bench::paper::main()
}
