//! `lodestar-bench`: the floor, single chains and the comparison table; also the helper process
//! every run spawns (`lodestar-bench node '<json>'`).

use std::process::ExitCode;

fn main() -> ExitCode {
    lodestar_bench::cli::main()
}
