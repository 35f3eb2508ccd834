//! criterion benchmarks: planner (filled in by the issue that owns it).
#![allow(missing_docs)]
fn main() {}
