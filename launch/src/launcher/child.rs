//! Spawning one process of the graph: its environment, its own process group (Ctrl-C reaches
//! only the launcher, which stops the graph in order), a parent-death signal, and threads that
//! forward its output and report its exit.

use super::Event;
use lodestar_node::env::{NODE_ENV_VAR, READY_LINE};
use std::io::{BufRead, BufReader, Read};
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::Path;
use std::process::{Command, ExitStatus, Stdio};
use std::sync::mpsc::Sender;

/// How a process ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ending {
    /// Exit code.
    Code(i32),
    /// Killed by a signal.
    Signal(i32),
}

impl Ending {
    /// From std's status.
    pub fn from_status(s: ExitStatus) -> Self {
        match (s.code(), s.signal()) {
            (Some(c), _) => Ending::Code(c),
            (None, Some(sig)) => Ending::Signal(sig),
            _ => Ending::Code(-1),
        }
    }
}

impl std::fmt::Display for Ending {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Ending::Code(c) => write!(f, "exited with code {c}"),
            Ending::Signal(s) => write!(f, "was killed by {}", lodestar_node::sys::signal_name(*s)),
        }
    }
}

/// Spawns `binary args` with the node environment `env_json`; events go to `tx` tagged with
/// `(index, generation)`. Returns the pid.
pub fn spawn(
    index: usize,
    generation: u32,
    binary: &Path,
    args: &[String],
    env_json: &str,
    tx: &Sender<Event>,
) -> std::io::Result<u32> {
    let mut cmd = Command::new(binary);
    cmd.args(args)
        .env(NODE_ENV_VAR, env_json)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .process_group(0);
    lodestar_node::sys::kill_child_with_parent(&mut cmd, lodestar_node::sys::SIGKILL);
    let mut child = cmd.spawn()?;
    let pid = child.id();
    let stdout = child.stdout.take().expect("piped stdout");
    let stderr = child.stderr.take().expect("piped stderr");
    forward(index, generation, stdout, true, tx.clone());
    forward(index, generation, stderr, false, tx.clone());
    let tx = tx.clone();
    std::thread::Builder::new()
        .name(format!("wait-{index}"))
        .spawn(move || {
            let ending = match child.wait() {
                Ok(s) => Ending::from_status(s),
                Err(_) => Ending::Code(-1),
            };
            let _ = tx.send(Event::Exited {
                index,
                generation,
                ending,
            });
        })?;
    Ok(pid)
}

fn forward(
    index: usize,
    generation: u32,
    stream: impl Read + Send + 'static,
    stdout: bool,
    tx: Sender<Event>,
) {
    let _ = std::thread::Builder::new()
        .name(format!("log-{index}"))
        .spawn(move || {
            let mut r = BufReader::new(stream);
            let mut line = Vec::new();
            loop {
                line.clear();
                match r.read_until(b'\n', &mut line) {
                    Ok(0) | Err(_) => break,
                    Ok(_) => {
                        let text = String::from_utf8_lossy(&line).trim_end().to_string();
                        let ev = if stdout && text == READY_LINE {
                            Event::Ready { index, generation }
                        } else {
                            Event::Line { index, text }
                        };
                        if tx.send(ev).is_err() {
                            break;
                        }
                    }
                }
            }
            let _ = tx.send(Event::Eof { index });
        });
}
