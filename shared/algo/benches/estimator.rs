//! criterion benchmarks: estimator (filled in by the issue that owns it).
#![allow(missing_docs)]
fn main() {}
