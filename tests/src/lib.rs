//! # lodestar-tests
//!
//! The harness of lodestar's integration tests: it builds the launcher and the process binaries
//! (once per test run), starts `lodestar launch` on a graph in an iceoryx2 domain of the test's
//! own, collects its output line by line, and records topics of the running graph from the
//! test process (a node in the same domain).
#![forbid(unsafe_code)]

use lodestar_msgs::{Sample, Topic};
use lodestar_node::{Ctx, Domain, Flow, Inbox, NodeEnv, NodeError, Shutdown, waitloop};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Arc, Mutex, Once};
use std::time::{Duration, Instant};

/// The workspace root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ is inside the workspace")
        .to_path_buf()
}

/// The target directory of this test binary's profile (`target/debug` or `target/release`).
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("current exe");
    // target/<profile>/deps/graph-<hash>
    exe.parent()
        .and_then(Path::parent)
        .expect("test binary in target/<profile>/deps")
        .to_path_buf()
}

/// Every binary the graphs use.
pub const BINARIES: &[&str] = &[
    "lodestar",
    "lodestar-sim",
    "lodestar-scan",
    "lodestar-landmarks",
    "lodestar-orientation",
    "lodestar-supervisor",
    "lodestar-controller",
    "lodestar-motor-bridge",
    "lodestar-urg",
    "lodestar-arcos",
    "lodestar-emulators",
    "lodestar-bench",
];

/// Builds the launcher and the process binaries in this profile (once per test binary).
pub fn build_binaries() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let dir = bin_dir();
        let release = dir.file_name().is_some_and(|n| n == "release");
        let mut cmd = Command::new(env!("CARGO"));
        cmd.current_dir(root()).arg("build").arg("--quiet");
        if release {
            cmd.arg("--release");
        }
        for b in BINARIES {
            cmd.args(["-p", b]);
        }
        let out = cmd.output().expect("run cargo build");
        assert!(
            out.status.success(),
            "cargo build of the binaries failed:\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        for b in BINARIES {
            assert!(
                dir.join(b).is_file(),
                "{} missing after the build",
                dir.join(b).display()
            );
        }
    });
}

/// A fresh iceoryx2 prefix for one test: `lodestar_<pid>_<tag><n>_` (pid of the test process, so
/// the launcher's stale-run cleanup leaves it alone while the test runs).
pub fn unique_prefix(tag: &str) -> String {
    static N: AtomicU32 = AtomicU32::new(0);
    format!(
        "lodestar_{}_{tag}{}_",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    )
}

/// Serialises the tests of one binary: each mission runs alone on the machine's cores (the
/// real-time tests measure watchdog delays).
pub fn serial() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

/// A running `lodestar launch`.
pub struct Launch {
    child: Child,
    /// The run's iceoryx2 domain.
    pub domain: Domain,
    stdout: Arc<Mutex<Vec<String>>>,
    stderr: Arc<Mutex<Vec<String>>>,
    readers: Vec<std::thread::JoinHandle<()>>,
}

/// A finished `lodestar launch`.
#[derive(Debug)]
pub struct Finished {
    /// Exit status.
    pub status: ExitStatus,
    /// Stdout lines.
    pub stdout: Vec<String>,
    /// Stderr lines.
    pub stderr: Vec<String>,
}

impl Finished {
    /// Stderr as one string.
    pub fn stderr_text(&self) -> String {
        self.stderr.join("\n")
    }

    /// The JSON object on the last stdout line.
    pub fn json(&self) -> serde_json::Value {
        let last = self
            .stdout
            .last()
            .unwrap_or_else(|| panic!("no stdout; stderr:\n{}", self.stderr_text()));
        serde_json::from_str(last)
            .unwrap_or_else(|e| panic!("last stdout line {last:?} is not JSON: {e}"))
    }
}

fn collect(
    stream: impl std::io::Read + Send + 'static,
    into: Arc<Mutex<Vec<String>>>,
) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        for line in BufReader::new(stream).lines() {
            match line {
                Ok(l) => into.lock().unwrap().push(l),
                Err(_) => break,
            }
        }
    })
}

impl Launch {
    /// Starts `lodestar launch GRAPH ARGS --prefix P --bin-dir D` (graph path relative to the
    /// workspace root).
    pub fn start(graph: &str, args: &[&str], prefix: &str) -> Launch {
        build_binaries();
        let dir = bin_dir();
        let mut child = Command::new(dir.join("lodestar"))
            .current_dir(root())
            .arg("launch")
            .arg(graph)
            .args(args)
            .args(["--prefix", prefix])
            .arg("--bin-dir")
            .arg(&dir)
            .env("RUST_LOG", "info")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start lodestar launch");
        let stdout = Arc::new(Mutex::new(Vec::new()));
        let stderr = Arc::new(Mutex::new(Vec::new()));
        let readers = vec![
            collect(child.stdout.take().unwrap(), stdout.clone()),
            collect(child.stderr.take().unwrap(), stderr.clone()),
        ];
        Launch {
            child,
            domain: Domain::with_prefix(prefix),
            stdout,
            stderr,
            readers,
        }
    }

    /// The launcher's pid.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Waits until a stderr line contains `pat`; returns it.
    pub fn wait_line(&self, pat: &str, timeout: Duration) -> Option<String> {
        let t0 = Instant::now();
        while t0.elapsed() < timeout {
            if let Some(l) = self.stderr.lock().unwrap().iter().find(|l| l.contains(pat)) {
                return Some(l.clone());
            }
            std::thread::sleep(Duration::from_millis(10)); // test harness only
        }
        None
    }

    /// The pid of process `id`, from the launcher's "started ID (pid N)" line.
    pub fn child_pid(&self, id: &str, timeout: Duration) -> Option<u32> {
        let l = self.wait_line(&format!("[launch] started {id} (pid "), timeout)?;
        let after = l.split("(pid ").nth(1)?;
        let digits: String = after.chars().take_while(char::is_ascii_digit).collect();
        digits.parse().ok()
    }

    /// Waits for the launcher to exit (killing it after `timeout`).
    pub fn finish(mut self, timeout: Duration) -> Finished {
        let t0 = Instant::now();
        let status = loop {
            if let Some(s) = self.child.try_wait().expect("try_wait") {
                break s;
            }
            if t0.elapsed() > timeout {
                let _ = self.child.kill();
                let s = self.child.wait().expect("wait");
                let err = self.stderr.lock().unwrap().join("\n");
                panic!("lodestar launch did not finish within {timeout:?} ({s}); stderr:\n{err}");
            }
            std::thread::sleep(Duration::from_millis(10)); // test harness only
        };
        for r in self.readers.drain(..) {
            let _ = r.join();
        }
        Finished {
            status,
            stdout: std::mem::take(&mut *self.stdout.lock().unwrap()),
            stderr: std::mem::take(&mut *self.stderr.lock().unwrap()),
        }
    }
}

impl Drop for Launch {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// One recorded sample: receipt time (`CLOCK_MONOTONIC` ns) and the sample.
pub type Recorded<T> = (u64, T);

/// Records every sample of a topic in a domain, on a thread with its own node. (The launcher
/// removes the domain's files when it exits, so the recorder is stopped by a flag it checks on
/// a 20 ms WaitSet interval, not by an event.)
pub struct Recorder<T: Sample + Send> {
    samples: Arc<Mutex<Vec<Recorded<T>>>>,
    stop: Arc<std::sync::atomic::AtomicBool>,
    thread: Option<std::thread::JoinHandle<Result<(), String>>>,
}

impl<T: Sample + Send> Recorder<T> {
    /// Starts recording `topic` in `domain` (returns once the subscriber exists).
    pub fn start(domain: &Domain, topic: Topic<T>, name: &str) -> Self {
        let samples = Arc::new(Mutex::new(Vec::new()));
        let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let (tx, rx) = std::sync::mpsc::channel();
        let s = samples.clone();
        let d = domain.clone();
        let flag = stop.clone();
        let id = name.to_string();
        let thread = std::thread::spawn(move || -> Result<(), String> {
            let mut env = NodeEnv::standalone(&id);
            env.domain = d;
            let ctx = Ctx::new(env).map_err(|e| e.to_string())?;
            let inbox: Inbox<T> = ctx.subscribe(&topic).map_err(|e| e.to_string())?;
            let ws = ctx.waitset().map_err(|e| e.to_string())?;
            let g = ws
                .attach_notification(&inbox)
                .map_err(|e| format!("{e:?}"))?;
            let _tick = ws
                .attach_interval(Duration::from_millis(20))
                .map_err(|e| format!("{e:?}"))?;
            let _ = tx.send(());
            waitloop::run::<NodeError>(&ctx.node, &ws, &Shutdown::signals(), |wid| {
                if flag.load(Ordering::Relaxed) {
                    return Ok(Flow::Stop);
                }
                if wid.has_event_from(&g) {
                    while let Some(x) = inbox.receive()? {
                        s.lock()
                            .unwrap()
                            .push((lodestar_msgs::monotonic_now_ns(), *x));
                    }
                }
                Ok(Flow::Continue)
            })
            .map_err(|e| e.to_string())?;
            Ok(())
        });
        rx.recv_timeout(Duration::from_secs(10))
            .expect("recorder started");
        Self {
            samples,
            stop,
            thread: Some(thread),
        }
    }

    /// Stops and returns everything recorded.
    pub fn stop(mut self) -> Vec<Recorded<T>> {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let r = t.join().expect("recorder thread");
            r.expect("recorder");
        }
        std::mem::take(&mut *self.samples.lock().unwrap())
    }
}

/// Whether process `pid` still exists (and is not a zombie).
pub fn alive(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(s) => !s.split(") ").nth(1).is_some_and(|r| r.starts_with('Z')),
        Err(_) => false,
    }
}

/// Sends `sig` to `pid`.
pub fn signal(pid: u32, sig: i32) {
    assert!(
        lodestar_node::sys::send_signal(pid, sig),
        "signal {sig} to {pid}"
    );
}
