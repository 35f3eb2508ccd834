//! Shared by the CLI tests: run the built `lodestar` binary.

use std::io::Write;
use std::process::{Command, Output, Stdio};

/// Runs `lodestar ARGS` with `input` on stdin and returns its output. A broken pipe on stdin is
/// ignored: the binary may exit (e.g. on a usage error) before reading everything.
pub fn lodestar_stdin(args: &[&str], input: &str) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_lodestar"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run lodestar");
    let _ = child.stdin.take().unwrap().write_all(input.as_bytes());
    child.wait_with_output().unwrap()
}
