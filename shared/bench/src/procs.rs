//! Starting, watching and always reaping the helper processes of a run.
//!
//! Each child runs `lodestar-bench node '<json spec>'`. A thread per child reads its stdout lines
//! and then waits for its end without reaping it (`waitid(WNOWAIT)`); the parent reaps it with
//! `wait4` (which yields its CPU time) when that message arrives, so a pid is never signalled
//! after it was reaped, and nothing polls: the parent waits on a channel with timeouts. Dropping [`Procs`] SIGKILLs whatever still runs and
//! joins the reaper threads: no child outlives a run, whatever error ended it.

use crate::stage::StageReport;
use crate::sys::{Reaped, signal_child, wait_child, wait_exited};
use std::io::{self, BufRead, BufReader, Write};
use std::path::Path;
use std::process::{ChildStdin, Command, Stdio};
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// A run's process handling failed.
#[derive(Debug, thiserror::Error)]
pub enum ProcError {
    /// The helper could not be started.
    #[error("starting {name} ({helper}): {source}")]
    Spawn {
        /// The child's name.
        name: String,
        /// The helper binary.
        helper: String,
        /// Why.
        source: io::Error,
    },
    /// A child did not say `ready` / did not finish in time.
    #[error("{name} timed out waiting for {what}")]
    Timeout {
        /// The child's name.
        name: String,
        /// What was awaited.
        what: &'static str,
    },
    /// A child ended before it said what was awaited.
    #[error("{name} ended early ({status}) while waiting for {what}")]
    Died {
        /// The child's name.
        name: String,
        /// How it ended.
        status: String,
        /// What was awaited.
        what: &'static str,
    },
    /// A child's report line was malformed, or writing to its stdin failed.
    #[error("{name}: {detail}")]
    Protocol {
        /// The child's name.
        name: String,
        /// What went wrong.
        detail: String,
    },
}

enum Msg {
    Line(String),
    Exited(io::Result<()>),
}

/// One child's state as seen by the parent.
#[derive(Debug)]
pub struct ChildState {
    /// Its name.
    pub name: String,
    /// Its pid.
    pub pid: i32,
    /// Whether it printed `ready`.
    pub ready: bool,
    /// Its `done` report.
    pub report: Option<StageReport>,
    /// How it ended (and its CPU time), once reaped.
    pub exit: Option<Result<Reaped, String>>,
    stdin: Option<ChildStdin>,
    thread: Option<JoinHandle<()>>,
}

/// The children of one run.
#[derive(Debug)]
pub struct Procs {
    children: Vec<ChildState>,
    tx: Sender<(usize, Msg)>,
    rx: Receiver<(usize, Msg)>,
}

impl core::fmt::Debug for Msg {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Msg::Line(l) => write!(f, "Line({l:?})"),
            Msg::Exited(e) => write!(f, "Exited({e:?})"),
        }
    }
}

impl Default for Procs {
    fn default() -> Self {
        Self::new()
    }
}

impl Procs {
    /// No children yet.
    pub fn new() -> Self {
        let (tx, rx) = channel();
        Self {
            children: Vec::new(),
            tx,
            rx,
        }
    }

    /// The children, in start order.
    pub fn children(&self) -> &[ChildState] {
        &self.children
    }

    /// Starts `helper node <spec_json>` as child `name`; returns its index.
    pub fn spawn(
        &mut self,
        name: &str,
        helper: &Path,
        spec_json: &str,
    ) -> Result<usize, ProcError> {
        let mut child = Command::new(helper)
            .arg("node")
            .arg(spec_json)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .map_err(|source| ProcError::Spawn {
                name: name.to_string(),
                helper: helper.display().to_string(),
                source,
            })?;
        let pid = child.id() as i32;
        let idx = self.children.len();
        let stdout = child.stdout.take();
        let stdin = child.stdin.take();
        let tx = self.tx.clone();
        // The std `Child` is dropped without `wait`: this module reaps the pid itself.
        drop(child);
        let thread = std::thread::spawn(move || {
            if let Some(out) = stdout {
                for line in BufReader::new(out).lines() {
                    let Ok(line) = line else { break };
                    if tx.send((idx, Msg::Line(line))).is_err() {
                        break;
                    }
                }
            }
            let _ = tx.send((idx, Msg::Exited(wait_exited(pid))));
        });
        self.children.push(ChildState {
            name: name.to_string(),
            pid,
            ready: false,
            report: None,
            exit: None,
            stdin,
            thread: Some(thread),
        });
        Ok(idx)
    }

    fn handle(&mut self, idx: usize, msg: Msg) {
        let Some(c) = self.children.get_mut(idx) else {
            return;
        };
        match msg {
            Msg::Line(l) if l == "ready" => c.ready = true,
            Msg::Line(l) => {
                if let Some(json) = l.strip_prefix("done ") {
                    c.report = serde_json::from_str(json).ok();
                }
            }
            // The child is a zombie now: reaping cannot block, and until here signalling it
            // could not hit a reused pid.
            Msg::Exited(r) => {
                c.exit = Some(
                    r.and_then(|()| wait_child(c.pid))
                        .map_err(|e| e.to_string()),
                )
            }
        }
    }

    fn exit_text(c: &ChildState) -> String {
        match &c.exit {
            Some(Ok(r)) => match (r.code, r.signal) {
                (Some(code), _) => format!("exit code {code}"),
                (_, Some(sig)) => format!("signal {sig}"),
                _ => "unknown status".into(),
            },
            Some(Err(e)) => format!("wait failed: {e}"),
            None => "running".into(),
        }
    }

    /// Waits until child `idx` printed `ready`.
    pub fn wait_ready(&mut self, idx: usize, timeout: Duration) -> Result<(), ProcError> {
        self.wait_until(timeout, "ready", |p| {
            let c = &p.children[idx];
            if c.ready {
                Some(Ok(()))
            } else if c.exit.is_some() {
                Some(Err(ProcError::Died {
                    name: c.name.clone(),
                    status: Self::exit_text(c),
                    what: "ready",
                }))
            } else {
                None
            }
        })
    }

    /// Writes `go` to child `idx`'s stdin.
    pub fn go(&mut self, idx: usize) -> Result<(), ProcError> {
        let c = &mut self.children[idx];
        let name = c.name.clone();
        let stdin = c.stdin.as_mut().ok_or_else(|| ProcError::Protocol {
            name: name.clone(),
            detail: "stdin closed".into(),
        })?;
        stdin
            .write_all(b"go\n")
            .and_then(|_| stdin.flush())
            .map_err(|e| ProcError::Protocol {
                name,
                detail: format!("writing go: {e}"),
            })
    }

    /// Closes child `idx`'s stdin (its release: a lingering producer exits).
    pub fn release(&mut self, idx: usize) {
        if let Some(c) = self.children.get_mut(idx) {
            c.stdin = None;
        }
    }

    /// Waits until the children `which` have been reaped (no signals on timeout).
    pub fn wait_exited(&mut self, which: &[usize], timeout: Duration) -> Result<(), ProcError> {
        self.wait_until(timeout, "exit", |p| {
            which
                .iter()
                .all(|&i| p.children.get(i).is_none_or(|c| c.exit.is_some()))
                .then_some(Ok(()))
        })
    }

    /// Waits until every child has been reaped; on timeout SIGTERMs the rest, then SIGKILLs
    /// what is left after `kill_after`. Returns whether all ended on their own.
    pub fn wait_all(&mut self, timeout: Duration, kill_after: Duration) -> bool {
        let all_done = |p: &Procs| p.children.iter().all(|c| c.exit.is_some());
        if self
            .wait_until(timeout, "exit", |p| all_done(p).then_some(Ok(())))
            .is_ok()
        {
            return true;
        }
        for c in &self.children {
            if c.exit.is_none() {
                signal_child(c.pid, libc::SIGTERM);
            }
        }
        if self
            .wait_until(kill_after, "exit", |p| all_done(p).then_some(Ok(())))
            .is_err()
        {
            self.kill_rest();
        }
        false
    }

    fn kill_rest(&mut self) {
        for c in &self.children {
            if c.exit.is_none() {
                signal_child(c.pid, libc::SIGKILL);
            }
        }
        // SIGKILL cannot be ignored: the reapers report shortly.
        let _ = self.wait_until(Duration::from_secs(10), "exit", |p| {
            p.children
                .iter()
                .all(|c| c.exit.is_some())
                .then_some(Ok(()))
        });
    }

    fn wait_until(
        &mut self,
        timeout: Duration,
        what: &'static str,
        mut check: impl FnMut(&Procs) -> Option<Result<(), ProcError>>,
    ) -> Result<(), ProcError> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(r) = check(self) {
                return r;
            }
            let left = deadline.saturating_duration_since(Instant::now());
            match self.rx.recv_timeout(left) {
                Ok((idx, msg)) => self.handle(idx, msg),
                Err(RecvTimeoutError::Timeout) | Err(RecvTimeoutError::Disconnected) => {
                    let name = self
                        .children
                        .iter()
                        .find(|c| c.exit.is_none())
                        .map_or_else(String::new, |c| c.name.clone());
                    return Err(ProcError::Timeout { name, what });
                }
            }
        }
    }

    /// How child `idx` ended (for error messages).
    pub fn status_of(&self, idx: usize) -> String {
        self.children
            .get(idx)
            .map_or_else(String::new, Self::exit_text)
    }
}

impl Drop for Procs {
    fn drop(&mut self) {
        for c in &mut self.children {
            c.stdin = None; // EOF: a source still waiting for `go` ends by itself
        }
        if self.children.iter().any(|c| c.exit.is_none()) {
            self.kill_rest();
        }
        for c in &mut self.children {
            if let Some(t) = c.thread.take() {
                let _ = t.join();
            }
        }
    }
}
