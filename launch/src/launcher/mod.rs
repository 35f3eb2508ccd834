//! The launcher: `lodestar launch GRAPH.toml` validates a graph file, starts its processes in
//! dependency order in an iceoryx2 domain of their own, waits for each to be ready, forwards
//! their logs (`[id] ...` on stderr), follows the mission, and stops everything in order (the
//! motors first) when the mission ends, on Ctrl-C/SIGTERM, or when a process dies (restart or
//! abort per policy). Nothing of the run is left in `/dev/shm`.
//!
//! Exit codes: 0 mission done; 1 runtime failure (a process died, not ready in time, mission
//! aborted, timeout); 2 bad graph or arguments; 128+N stopped by signal N.

pub mod child;
pub mod graph;
pub mod monitor;
pub mod summary;

use child::Ending;
use graph::{Graph, ParamsCheck, RestartPolicy};
use lodestar_msgs::{GroundTruth, MissionState, MissionStatus, Plan, topics};
use lodestar_node::{Domain, MissionSettings, NodeEnv, sys};
use monitor::{Monitor, Request, Watch};
use std::collections::VecDeque;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::time::{Duration, Instant};

/// What the launcher's threads report to its main loop.
#[derive(Debug)]
pub enum Event {
    /// A process printed the readiness line.
    Ready {
        /// Process index.
        index: usize,
        /// Which incarnation.
        generation: u32,
    },
    /// A line of a process's output.
    Line {
        /// Process index.
        index: usize,
        /// The line.
        text: String,
    },
    /// One of a process's output pipes closed.
    Eof {
        /// Process index.
        index: usize,
    },
    /// A process ended.
    Exited {
        /// Process index.
        index: usize,
        /// Which incarnation.
        generation: u32,
        /// How.
        ending: Ending,
    },
    /// SIGINT or SIGTERM reached the launcher.
    Signal(i32),
    /// The monitor's ports are open.
    MonitorReady,
    /// The monitor failed.
    MonitorFailed(String),
    /// A mission status sample.
    Status(MissionStatus),
    /// A ground-truth sample.
    Truth(GroundTruth),
    /// A plan sample.
    Plan(Box<Plan>),
}

/// The launcher's options (from `lodestar launch`).
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// The graph file.
    pub graph: PathBuf,
    /// Goal override `[x_m, y_m, yaw_deg]` (REP-103).
    pub goal: Option<[f64; 3]>,
    /// Landmark override `[x_m, y_m]` (REP-103).
    pub landmark: Option<[f64; 2]>,
    /// Seed override.
    pub seed: Option<u64>,
    /// Lockstep mode.
    pub lockstep: bool,
    /// Print the JSON result as the last stdout line.
    pub json: bool,
    /// Give up after this many wall-clock seconds.
    pub timeout_s: Option<f64>,
    /// Use this iceoryx2 prefix instead of a fresh one (tests).
    pub prefix: Option<String>,
    /// Where the binaries are (default: beside the launcher's executable).
    pub bin_dir: Option<PathBuf>,
    /// Validate the graph and exit (0 valid, 2 invalid); start nothing.
    pub check: bool,
    /// `[mission] replan.max_attempts` override.
    pub replan: Option<u32>,
    /// `[mission] reference.profile` override.
    pub profile: Option<lodestar_algo::control::ReferenceProfile>,
    /// Write each process's CPU time (just before the stop) to this JSON file (`lodestar bench`).
    pub stats_out: Option<PathBuf>,
    /// Changes to `[process.params]` (`--set`, the device options), applied before validation.
    pub overrides: Vec<graph::ParamOverride>,
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// The supervisor reported the mission done.
    MissionDone,
    /// The supervisor reported the mission aborted.
    MissionAborted(String),
    /// Stopped by a signal.
    Signal(i32),
    /// A process died and the policy says abort.
    Died(String),
    /// A process did not become ready in time, or could not start.
    StartFailed(String),
    /// `--timeout` elapsed.
    Timeout,
    /// The launcher itself failed.
    Failed(String),
}

impl Outcome {
    fn exit_code(&self) -> u8 {
        match self {
            Outcome::MissionDone => 0,
            Outcome::Signal(s) => (128 + *s).clamp(0, 255) as u8,
            _ => 1,
        }
    }
}

/// Runs `lodestar launch`. `check_params` validates each known service's params; `topics` lists
/// every topic name a graph may use.
pub fn launch(opts: Options, check_params: ParamsCheck, known_topics: &[&str]) -> ExitCode {
    // Before any thread exists: SIGINT/SIGTERM are taken synchronously by the signal thread.
    if let Err(e) = sys::block_termination_signals() {
        eprintln!("lodestar: error: cannot block signals: {e}");
        return ExitCode::from(1);
    }
    let bin_dir = opts.bin_dir.clone().unwrap_or_else(|| {
        std::env::current_exe()
            .ok()
            .and_then(|p| p.parent().map(|d| d.to_path_buf()))
            .unwrap_or_else(|| PathBuf::from("."))
    });
    let graph = match Graph::load(
        &opts.graph,
        &bin_dir,
        known_topics,
        check_params,
        &opts.overrides,
    )
    .and_then(|g| {
        if opts.lockstep {
            g.check_lockstep(check_params)?;
        }
        Ok(g)
    }) {
        Ok(g) => g,
        Err(e) => {
            eprintln!("lodestar: error: {e}");
            return ExitCode::from(2);
        }
    };
    let mission = match mission_settings(&graph, &opts) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("lodestar: error: {e}");
            return ExitCode::from(2);
        }
    };
    if opts.check {
        println!(
            "{}: valid graph {:?} ({}), start order: {}",
            graph.path.display(),
            graph.meta.name,
            graph.meta.description,
            graph
                .start_order
                .iter()
                .map(|&i| graph.processes[i].id.as_str())
                .collect::<Vec<_>>()
                .join(" → ")
        );
        return ExitCode::SUCCESS;
    }
    let domain = match &opts.prefix {
        Some(p) => Domain::with_prefix(p),
        None => Domain::unique(),
    };
    if let Err(e) = domain.validate() {
        eprintln!("lodestar: error: --prefix: {e}");
        return ExitCode::from(2);
    }
    let cleaned = lodestar_node::domain::clean_stale_runs();
    if !cleaned.is_empty() {
        eprintln!(
            "[launch] removed the leftovers of {} crashed run(s)",
            cleaned.len()
        );
    }
    eprintln!(
        "[launch] graph {:?} ({} processes, {}), domain {}",
        graph.meta.name,
        graph.processes.len(),
        if opts.lockstep {
            "lockstep"
        } else {
            "real time"
        },
        domain.prefix
    );

    let (tx, rx) = mpsc::channel();
    {
        let tx = tx.clone();
        let _ = std::thread::Builder::new()
            .name("signals".into())
            .spawn(move || {
                loop {
                    let sig = sys::wait_termination_signal();
                    if tx.send(Event::Signal(sig)).is_err() {
                        break;
                    }
                }
            });
    }
    let mut run = Run::new(&graph, &opts, mission, domain.clone(), tx, rx);
    let outcome = run.execute();
    if let Some(path) = &opts.stats_out
        && let Err(e) = std::fs::write(path, run.cpu_stats_json())
    {
        eprintln!("[launch] cannot write {}: {e}", path.display());
    }
    run.shutdown(&outcome);
    let report = run.report(&outcome);
    drop(run);
    let left = domain.shm_files().len();
    domain.remove_all();
    if left > 0 {
        eprintln!("[launch] removed {left} shared-memory file(s) of this run");
    }
    match &outcome {
        Outcome::MissionDone => eprintln!("[launch] mission done"),
        other => eprintln!("[launch] stopped: {}", describe(other)),
    }
    if let Some(r) = report {
        print!("{}", r.human());
        if opts.json {
            println!("{}", r.json());
        }
    }
    ExitCode::from(outcome.exit_code())
}

fn describe(o: &Outcome) -> String {
    match o {
        Outcome::MissionDone => "mission done".into(),
        Outcome::MissionAborted(r) => format!("mission aborted ({r})"),
        Outcome::Signal(s) => format!("{} received", sys::signal_name(*s)),
        Outcome::Died(m) | Outcome::StartFailed(m) | Outcome::Failed(m) => m.clone(),
        Outcome::Timeout => "timeout".into(),
    }
}

fn mission_settings(graph: &Graph, opts: &Options) -> Result<Option<MissionSettings>, String> {
    let overrides = opts.goal.is_some()
        || opts.landmark.is_some()
        || opts.seed.is_some()
        || opts.replan.is_some()
        || opts.profile.is_some();
    let Some(mut m) = graph.mission else {
        if overrides {
            return Err(format!(
                "{}: --goal/--landmark/--seed/--replan/--profile need a [mission] table in the graph",
                graph.path.display()
            ));
        }
        return Ok(None);
    };
    if let Some(g) = opts.goal {
        m.goal = g;
    }
    if let Some(l) = opts.landmark {
        m.landmark = l;
    }
    if let Some(s) = opts.seed {
        m.seed = s;
    }
    if let Some(n) = opts.replan {
        m.replan.max_attempts = n;
    }
    if let Some(p) = opts.profile {
        m.reference.profile = p;
    }
    Ok(Some(m))
}

#[derive(Debug, Default)]
struct Proc {
    pid: Option<u32>,
    generation: u32,
    ready: bool,
    running: bool,
    restarts: u32,
    open_pipes: u8,
    ready_deadline: Option<Instant>,
}

struct Run<'g> {
    graph: &'g Graph,
    opts: &'g Options,
    mission: Option<MissionSettings>,
    domain: Domain,
    tx: Sender<Event>,
    rx: Receiver<Event>,
    procs: Vec<Proc>,
    node: Option<iceoryx2::node::Node<lodestar_node::Ipc>>,
    monitor: Option<Monitor>,
    started: bool,
    last_status: Option<MissionStatus>,
    done_status: Option<MissionStatus>,
    truths: VecDeque<GroundTruth>,
    plan: Option<Plan>,
    /// Every plan of the mission (the original, then the corrective ones) with the ground truth
    /// at its start.
    attempts: Vec<(Plan, Option<GroundTruth>)>,
    aborted_motors: bool,
    go_at: Option<Instant>,
    /// Whether a `slice_us` that could not be set was warned about (once per launch).
    warned_slices: bool,
}

impl<'g> Run<'g> {
    fn new(
        graph: &'g Graph,
        opts: &'g Options,
        mission: Option<MissionSettings>,
        domain: Domain,
        tx: Sender<Event>,
        rx: Receiver<Event>,
    ) -> Self {
        let procs = graph.processes.iter().map(|_| Proc::default()).collect();
        Self {
            graph,
            opts,
            mission,
            domain,
            tx,
            rx,
            procs,
            node: None,
            monitor: None,
            started: false,
            last_status: None,
            done_status: None,
            truths: VecDeque::new(),
            plan: None,
            attempts: Vec::new(),
            aborted_motors: false,
            go_at: None,
            warned_slices: false,
        }
    }

    /// `{"wall_s": f, "cpu": [{"name", "cpu_ns", "cores"}]}`: CPU time of every running process
    /// so far and the wall time since "go".
    fn cpu_stats_json(&self) -> String {
        let wall_s = self.go_at.map_or(0.0, |t| t.elapsed().as_secs_f64());
        let cpu: Vec<serde_json::Value> = self
            .procs
            .iter()
            .enumerate()
            .filter_map(|(i, st)| {
                let ns = sys::cpu_time_ns(st.pid.filter(|_| st.running)?)?;
                Some(serde_json::json!({"name": self.id(i), "cpu_ns": ns,
                    "cores": if wall_s > 0.0 { ns as f64 * 1e-9 / wall_s } else { 0.0 }}))
            })
            .collect();
        serde_json::json!({"wall_s": wall_s, "cpu": cpu}).to_string()
    }

    fn id(&self, i: usize) -> &str {
        &self.graph.processes[i].id
    }

    fn env_json(&self, i: usize) -> String {
        let p = &self.graph.processes[i];
        NodeEnv {
            id: p.id.clone(),
            domain: self.domain.clone(),
            lockstep: self.opts.lockstep,
            mission: self.mission.unwrap_or_default(),
            params: serde_json::to_value(&p.params).unwrap_or_default(),
        }
        .to_json()
    }

    fn spawn(&mut self, i: usize) -> Result<(), String> {
        let generation = self.procs[i].generation + 1;
        let env = self.env_json(i);
        let p = &self.graph.processes[i];
        let pid = child::spawn(
            i,
            generation,
            &self.graph.binaries[i],
            &p.args,
            &env,
            &self.tx,
        )
        .map_err(|e| {
            format!(
                "cannot start {:?} ({}): {e}",
                p.id,
                self.graph.binaries[i].display()
            )
        })?;
        let cpus = self.graph.cpus_of(i);
        if let Err(e) = sys::set_affinity(pid, cpus) {
            sys::send_signal(pid, sys::SIGKILL);
            return Err(format!("cannot pin {:?} to CPUs {cpus:?}: {e}", p.id));
        }
        if let Some(n) = p.nice
            && let Err(e) = sys::set_nice(pid, n)
        {
            sys::send_signal(pid, sys::SIGKILL);
            return Err(format!("cannot set nice {n} for {:?}: {e}", p.id));
        }
        if let Some(n) = p.rt_priority
            && let Err(e) = sys::set_fifo(pid, n)
        {
            sys::send_signal(pid, sys::SIGKILL);
            return Err(format!(
                "cannot set rt_priority {n} (SCHED_FIFO) for {:?}: {e} (needs CAP_SYS_NICE or an \
                 RLIMIT_RTPRIO of at least {n}, e.g. `ulimit -r {n}` where the limits allow it)",
                p.id
            ));
        }
        // A slice is a latency hint, not a requirement (unlike `rt_priority`): where it cannot
        // be set (an older kernel, a sandbox) the process runs the default slice, with one
        // warning per launch.
        let slice_set = p.slice_us.map(|us| sys::set_slice(pid, us));
        if let Some(Err(why)) = &slice_set
            && !self.warned_slices
        {
            self.warned_slices = true;
            eprintln!(
                "[launch] warning: {why}: slice_us ignored, {:?} runs the default slice",
                p.id
            );
        }
        let ready_timeout = Duration::from_secs_f64(self.graph.meta.ready_timeout_s);
        let st = &mut self.procs[i];
        st.pid = Some(pid);
        st.generation = generation;
        st.ready = false;
        st.running = true;
        st.open_pipes = 2;
        st.ready_deadline = Some(Instant::now() + ready_timeout);
        let mut how = format!("pid {pid}");
        if !cpus.is_empty() {
            how += &format!(", CPUs {cpus:?}");
        }
        if let Some(n) = p.rt_priority {
            how += &format!(", SCHED_FIFO {n}");
        }
        if let (Some(us), Some(Ok(()))) = (p.slice_us, &slice_set) {
            how += &format!(", slice {us} µs");
        }
        eprintln!("[launch] started {} ({how})", p.id);
        Ok(())
    }

    /// Starts everything and runs until the mission ends, a signal, or a fatal death.
    fn execute(&mut self) -> Outcome {
        let node = match monitor::launcher_node(&self.domain, "launch") {
            Ok(n) => n,
            Err(e) => return Outcome::Failed(format!("{e:#}")),
        };
        let watch = Watch {
            status: self.graph.publishes(topics::MISSION_STATUS.name()),
            truth: self.graph.publishes(topics::GROUND_TRUTH.name()),
            plan: self.graph.publishes(topics::PLAN.name()),
        };
        match Monitor::spawn(&self.domain, &node, watch, self.tx.clone()) {
            Ok(m) => self.monitor = Some(m),
            Err(e) => return Outcome::Failed(format!("monitor: {e:#}")),
        }
        self.node = Some(node);
        // Wait for the monitor's ports.
        let t0 = Instant::now();
        loop {
            match self
                .rx
                .recv_timeout(Duration::from_secs(5).saturating_sub(t0.elapsed()))
            {
                Ok(Event::MonitorReady) => break,
                Ok(Event::MonitorFailed(e)) => return Outcome::Failed(format!("monitor: {e}")),
                Ok(Event::Signal(s)) => return Outcome::Signal(s),
                Ok(_) => {}
                Err(_) => return Outcome::Failed("monitor did not start".into()),
            }
        }
        let order = self.graph.start_order.clone();
        let mut next = 0;
        if let Err(e) = self.spawn(order[0]) {
            return Outcome::StartFailed(e);
        }
        let deadline = self
            .opts
            .timeout_s
            .map(|s| Instant::now() + Duration::from_secs_f64(s));
        loop {
            let now = Instant::now();
            let mut wake = deadline;
            for st in &self.procs {
                if let (Some(d), false, true) = (st.ready_deadline, st.ready, st.running) {
                    wake = Some(wake.map_or(d, |w| w.min(d)));
                }
            }
            let ev = match wake {
                Some(w) => match self.rx.recv_timeout(w.saturating_duration_since(now)) {
                    Ok(ev) => ev,
                    Err(RecvTimeoutError::Timeout) => {
                        if deadline.is_some_and(|d| Instant::now() >= d) {
                            return Outcome::Timeout;
                        }
                        if let Some(i) = (0..self.procs.len()).find(|&i| {
                            let st = &self.procs[i];
                            st.running
                                && !st.ready
                                && st.ready_deadline.is_some_and(|d| Instant::now() >= d)
                        }) {
                            return Outcome::StartFailed(format!(
                                "{} was not ready within {} s",
                                self.id(i),
                                self.graph.meta.ready_timeout_s
                            ));
                        }
                        continue;
                    }
                    Err(RecvTimeoutError::Disconnected) => {
                        return Outcome::Failed("event channel closed".into());
                    }
                },
                None => match self.rx.recv() {
                    Ok(ev) => ev,
                    Err(_) => return Outcome::Failed("event channel closed".into()),
                },
            };
            match ev {
                Event::Ready { index, generation } => {
                    if self.procs[index].generation != generation {
                        continue;
                    }
                    self.procs[index].ready = true;
                    self.procs[index].ready_deadline = None;
                    if !self.started {
                        next += 1;
                        if next < order.len() {
                            if let Err(e) = self.spawn(order[next]) {
                                return Outcome::StartFailed(e);
                            }
                        } else {
                            self.started = true;
                            self.go_at = Some(Instant::now());
                            eprintln!("[launch] all {} processes ready: go", order.len());
                            if let Some(m) = &self.monitor {
                                m.request(Request::Start);
                            }
                        }
                    } else {
                        eprintln!("[launch] {} is ready again", self.id(index));
                    }
                }
                Event::Exited {
                    index,
                    generation,
                    ending,
                } => {
                    if self.procs[index].generation != generation {
                        continue;
                    }
                    if let Some(o) = self.on_death(index, ending) {
                        return o;
                    }
                }
                other => {
                    if let Some(o) = self.on_common(other) {
                        return o;
                    }
                }
            }
        }
    }

    /// Handles the events that need no run-phase logic. Returns an outcome that ends the run.
    fn on_common(&mut self, ev: Event) -> Option<Outcome> {
        match ev {
            Event::Line { index, text } => {
                eprintln!("[{}] {text}", self.id(index));
            }
            Event::Eof { index } => {
                let st = &mut self.procs[index];
                st.open_pipes = st.open_pipes.saturating_sub(1);
            }
            Event::Signal(s) => return Some(Outcome::Signal(s)),
            Event::MonitorFailed(e) => return Some(Outcome::Failed(format!("monitor: {e}"))),
            Event::Status(s) => {
                self.last_status = Some(s);
                match s.state() {
                    Ok(MissionState::Done) => {
                        self.done_status = Some(s);
                        return Some(Outcome::MissionDone);
                    }
                    Ok(MissionState::Aborted) => {
                        self.done_status = Some(s);
                        let why = s
                            .abort_reason()
                            .map(|r| r.label().to_string())
                            .unwrap_or_else(|e| e.to_string());
                        return Some(Outcome::MissionAborted(why));
                    }
                    _ => {}
                }
            }
            Event::Truth(t) => {
                if self.truths.len() == 256 {
                    self.truths.pop_front();
                }
                self.truths.push_back(t);
            }
            Event::Plan(p) => {
                if self.attempts.iter().all(|(q, _)| q.plan_id != p.plan_id) {
                    let truth = self
                        .truths
                        .iter()
                        .rev()
                        .find(|t| t.header.source_stamp_ns == p.header.source_stamp_ns)
                        .copied();
                    self.attempts.push((*p, truth));
                }
                if self.plan.is_none() {
                    self.plan = Some(*p);
                }
            }
            Event::Ready { .. } | Event::Exited { .. } | Event::MonitorReady => {}
        }
        None
    }

    /// A process died while the graph runs: zero velocity, report, restart or abort.
    fn on_death(&mut self, i: usize, ending: Ending) -> Option<Outcome> {
        let spec = &self.graph.processes[i];
        let pid = self.procs[i].pid.unwrap_or(0);
        self.procs[i].running = false;
        self.procs[i].ready = false;
        eprintln!("[launch] process {} (pid {pid}) {ending}", spec.id);
        if let Some(n) = &self.node {
            let _ = n.try_cleanup_dead_nodes();
        }
        let restartable = spec.restart == RestartPolicy::OnFailure
            && self.procs[i].restarts < spec.max_restarts
            && !matches!(ending, Ending::Code(0) | Ending::Code(2));
        if restartable {
            self.procs[i].restarts += 1;
            eprintln!(
                "[launch] restarting {} ({}/{})",
                spec.id, self.procs[i].restarts, spec.max_restarts
            );
            if let Err(e) = self.spawn(i) {
                self.stop_motors();
                return Some(Outcome::Died(e));
            }
            return None;
        }
        self.stop_motors();
        Some(Outcome::Died(format!("process {} {ending}", spec.id)))
    }

    /// Commands zero velocity: the operator's abort (supervisor aborts, motor bridge latches 0).
    fn stop_motors(&mut self) {
        if !self.aborted_motors {
            self.aborted_motors = true;
            if let Some(m) = &self.monitor {
                m.request(Request::Abort);
            }
        }
    }

    fn term(&self, i: usize, sig: i32) {
        if let (true, Some(pid)) = (self.procs[i].running, self.procs[i].pid) {
            sys::send_signal(pid, sig);
        }
    }

    /// Waits until none of `which` runs (processing events), SIGKILLs after `timeout`.
    fn wait_stopped(&mut self, which: &[usize], timeout: Duration) {
        let mut killed = false;
        let mut deadline = Instant::now() + timeout;
        while which.iter().any(|&i| self.procs[i].running) {
            match self
                .rx
                .recv_timeout(deadline.saturating_duration_since(Instant::now()))
            {
                Ok(Event::Exited {
                    index,
                    generation,
                    ending,
                }) => {
                    if self.procs[index].generation == generation {
                        self.procs[index].running = false;
                        if !matches!(ending, Ending::Code(0)) {
                            eprintln!("[launch] {} {ending} while stopping", self.id(index));
                        }
                    }
                }
                Ok(Event::Signal(_)) => {} // already stopping
                Ok(ev) => {
                    let _ = self.on_common(ev);
                }
                Err(_) => {
                    if killed {
                        break;
                    }
                    for &i in which {
                        if self.procs[i].running {
                            eprintln!("[launch] {} did not stop in time: SIGKILL", self.id(i));
                            self.term(i, sys::SIGKILL);
                        }
                    }
                    killed = true;
                    deadline = Instant::now() + Duration::from_secs(2);
                }
            }
        }
    }

    /// Stops the graph: the motors first (abort, then the stop-first processes), then the rest
    /// in reverse start order; then the monitor; flushes the remaining log lines.
    fn shutdown(&mut self, outcome: &Outcome) {
        if !matches!(outcome, Outcome::MissionDone) {
            self.stop_motors();
        }
        let stop_timeout = Duration::from_secs_f64(self.graph.meta.stop_timeout_s);
        let order = self.graph.start_order.clone();
        let first: Vec<usize> = order
            .iter()
            .copied()
            .filter(|&i| self.graph.processes[i].stop_first)
            .collect();
        for &i in &first {
            self.term(i, sys::SIGTERM);
            self.wait_stopped(&[i], stop_timeout);
        }
        let rest: Vec<usize> = order
            .iter()
            .rev()
            .copied()
            .filter(|i| !first.contains(i))
            .collect();
        for &i in &rest {
            self.term(i, sys::SIGTERM);
        }
        self.wait_stopped(&rest, stop_timeout);
        // Flush what the processes wrote before they ended.
        let t0 = Instant::now();
        while self.procs.iter().any(|p| p.open_pipes > 0) && t0.elapsed() < Duration::from_secs(1) {
            match self.rx.recv_timeout(Duration::from_millis(200)) {
                Ok(ev) => {
                    let _ = self.on_common(ev);
                }
                Err(_) => break,
            }
        }
        if let Some(m) = self.monitor.take() {
            m.quit();
        }
        while let Ok(ev) = self.rx.try_recv() {
            let _ = self.on_common(ev);
        }
        if let Some(n) = self.node.take() {
            let _ = n.try_cleanup_dead_nodes();
        }
    }

    fn report(&self, outcome: &Outcome) -> Option<summary::Report> {
        let mission = self.mission?;
        let status = self.done_status.or(self.last_status);
        // The ground truth at the stamp the supervisor judged the mission by, else the newest.
        let truth = status
            .and_then(|s| {
                self.truths
                    .iter()
                    .rev()
                    .find(|t| t.header.source_stamp_ns == s.header.source_stamp_ns)
                    .copied()
            })
            .or_else(|| self.truths.back().copied());
        Some(summary::Report {
            mission,
            done: matches!(outcome, Outcome::MissionDone),
            outcome: describe(outcome),
            status,
            truth,
            plan: self.plan,
            attempts: self.attempts.clone(),
            lockstep: self.opts.lockstep,
        })
    }
}
