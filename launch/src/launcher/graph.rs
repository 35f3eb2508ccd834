//! The graph file: typed TOML, unknown keys rejected, validated as a whole before anything
//! starts. Every error names the file and the key.
//!
//! ```toml
//! [graph]
//! name = "sim"
//!
//! [mission]                      # shared by every process (REP-103 start frame)
//! goal = [1.5, 0.5, 90.0]        # x_m, y_m, yaw_deg
//! landmark = [2.0, 1.0]          # x_m, y_m
//!
//! [[process]]
//! id = "controller"
//! binary = "lodestar-controller"
//! subscribes = ["lodestar/landmarks/detections", "lodestar/orientation/estimate"]
//! publishes = ["lodestar/control/wheel_cmd"]
//! restart = "never"              # never | on-failure
//! [process.params]               # typed by the process itself
//! watchdog_periods = 3
//! ```

use lodestar_node::MissionSettings;
use serde::Deserialize;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Topics the launcher itself publishes (the operator's abort when a process dies or the
/// launcher is interrupted): processes may subscribe to them without a publisher in the graph.
pub const LAUNCHER_PUBLISHES: &[&str] = &["lodestar/operator/command"];

/// A graph error: the message already names the file and the key.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct GraphError(pub String);

/// The `[graph]` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraphMeta {
    /// A short name.
    pub name: String,
    /// What the graph is for.
    #[serde(default)]
    pub description: String,
    /// How long a process may take to become ready, seconds.
    #[serde(default = "default_ready_timeout")]
    pub ready_timeout_s: f64,
    /// How long a process may take to stop after SIGTERM before it is killed, seconds.
    #[serde(default = "default_stop_timeout")]
    pub stop_timeout_s: f64,
    /// CPUs every process is pinned to (`sched_setaffinity`) unless it names its own `cpus`;
    /// empty = the scheduler decides.
    #[serde(default)]
    pub cpus: Vec<usize>,
}

fn default_ready_timeout() -> f64 {
    10.0
}
fn default_stop_timeout() -> f64 {
    3.0
}
fn default_max_restarts() -> u32 {
    3
}

/// What to do when a process dies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RestartPolicy {
    /// Stop the motors and abort the whole graph.
    #[default]
    Never,
    /// Restart it (up to `max_restarts` times), unless it exited with code 0 or 2.
    OnFailure,
}

/// One `[[process]]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProcessSpec {
    /// Unique id: iceoryx2 node name and log prefix.
    pub id: String,
    /// The executable, looked up in the launcher's binary directory (or a path).
    pub binary: String,
    /// Command-line arguments.
    #[serde(default)]
    pub args: Vec<String>,
    /// Topics it publishes.
    #[serde(default)]
    pub publishes: Vec<String>,
    /// Topics it subscribes to.
    #[serde(default)]
    pub subscribes: Vec<String>,
    /// What to do when it dies.
    #[serde(default)]
    pub restart: RestartPolicy,
    /// Restarts allowed with `on-failure`.
    #[serde(default = "default_max_restarts")]
    pub max_restarts: u32,
    /// Drives the motors: stopped first on shutdown (the motor bridge, the simulator).
    #[serde(default)]
    pub stop_first: bool,
    /// CPUs this process is pinned to (overrides `graph.cpus`); empty = `graph.cpus`.
    #[serde(default)]
    pub cpus: Vec<usize>,
    /// Nice value (−20..=19) set at start (`setpriority`): e.g. 10 for a process off the
    /// latency-critical path (the supervisor) so that on a shared CPU the data path runs first.
    /// Negative values need `CAP_SYS_NICE`. Unset = inherited.
    #[serde(default)]
    pub nice: Option<i32>,
    /// Real-time priority (1..=99): the process runs under `SCHED_FIFO` at this priority
    /// (`sched_setscheduler` at start), ahead of every normal process of its CPU, and is woken
    /// straight onto it by a lower priority. Needs `CAP_SYS_NICE` or an `RLIMIT_RTPRIO` of at
    /// least this value: without it the graph does not start. Unset = the normal policy.
    #[serde(default)]
    pub rt_priority: Option<i32>,
    /// Time slice in µs (100..=100000) under the normal policy: EEVDF's custom slice
    /// (`sched_setattr` at start, Linux 6.12 and later; no privilege needed). A shorter slice is
    /// an earlier virtual deadline: on a shared CPU a woken process with a shorter slice than
    /// the running one preempts it and runs before the other runnable ones. Slices that shorten
    /// along the data path run each stage before the rest of its producer's turn, as rising
    /// `rt_priority` does without the privilege. Not with `rt_priority`. Unset = the kernel's
    /// default slice. A hint, not a requirement: where it cannot be set (a kernel without custom
    /// slices, a sandbox that refuses `sched_setattr`) the launcher warns once and the process
    /// runs the default slice.
    #[serde(default)]
    pub slice_us: Option<u32>,
    /// The process's own parameters (validated by the process's `validate_params`).
    #[serde(default)]
    pub params: toml::Table,
}

/// The file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraphFile {
    /// `[graph]`.
    pub graph: GraphMeta,
    /// `[mission]` (optional: a graph without a mission runs until stopped).
    #[serde(default)]
    pub mission: Option<MissionSettings>,
    /// `[[process]]`.
    #[serde(rename = "process", default)]
    pub processes: Vec<ProcessSpec>,
}

/// A validated graph.
#[derive(Debug, Clone)]
pub struct Graph {
    /// The file it came from.
    pub path: PathBuf,
    /// `[graph]`.
    pub meta: GraphMeta,
    /// `[mission]`.
    pub mission: Option<MissionSettings>,
    /// The processes, in file order.
    pub processes: Vec<ProcessSpec>,
    /// The resolved executable of each process.
    pub binaries: Vec<PathBuf>,
    /// Start order (indices into `processes`): publishers before their subscribers, cycles
    /// broken in file order.
    pub start_order: Vec<usize>,
}

/// Validates one process's `params` (the service's own typed check, in lockstep or in real
/// time), if the launcher knows the binary. `None` = unknown binary (it validates itself when it
/// starts).
pub type ParamsCheck =
    fn(binary: &str, params: &serde_json::Value, lockstep: bool) -> Option<Result<(), String>>;

/// Which process a [`ParamOverride`] applies to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ProcessRef {
    /// The process with this id (`--set ID.KEY=VALUE`).
    Id(String),
    /// The one process running this binary (the device options: `--urg-front` → `lodestar-urg`).
    Binary(&'static str),
}

/// A change to one process's `[process.params]` from the command line, applied to the file's
/// tables before the graph is validated (so the service's own check sees the final values).
#[derive(Debug, Clone, PartialEq)]
pub struct ParamOverride {
    /// The process.
    pub process: ProcessRef,
    /// The key in its params; dots walk into nested tables (`reference.profile`).
    pub key: String,
    /// The new value.
    pub value: toml::Value,
    /// Whether `value` was typed as text that may stand for a string: then, if the key already
    /// holds a string, the text is kept as a string (`--set urg.front_serial=1234`).
    pub text: Option<String>,
    /// The option as given, for errors (`--set urg.baud=0`, `--base /dev/ttyUSB0`).
    pub option: String,
}

impl ParamOverride {
    /// Parses `ID.KEY=VALUE` (`--set`). VALUE is a TOML value (`3`, `0.5`, `true`, `"text"`,
    /// `[1.0, 2.0]`); text that is not one is taken as a string (`/dev/ttyUSB0`, `tcp:h:8101`).
    pub fn parse_set(s: &str) -> Result<Self, String> {
        let option = format!("--set {s}");
        let (lhs, raw) = s
            .split_once('=')
            .ok_or_else(|| format!("{option}: expected ID.KEY=VALUE"))?;
        let (id, key) = lhs
            .trim()
            .split_once('.')
            .ok_or_else(|| format!("{option}: expected ID.KEY=VALUE (no `.` in {lhs:?})"))?;
        if id.is_empty() || key.is_empty() || key.split('.').any(str::is_empty) {
            return Err(format!("{option}: expected ID.KEY=VALUE"));
        }
        let raw = raw.trim();
        let value = toml::from_str::<toml::Table>(&format!("v = {raw}"))
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| toml::Value::String(raw.to_owned()));
        let text = (!raw.starts_with(['"', '\''])).then(|| raw.to_owned());
        Ok(Self {
            process: ProcessRef::Id(id.to_owned()),
            key: key.to_owned(),
            value,
            text,
            option,
        })
    }

    /// A device option: `option PATH` sets `key` of the one process running `binary` to the
    /// string `path`.
    pub fn device(option: &str, binary: &'static str, key: &str, path: &str) -> Self {
        Self {
            process: ProcessRef::Binary(binary),
            key: key.to_owned(),
            value: toml::Value::String(path.to_owned()),
            text: None,
            option: format!("{option} {path}"),
        }
    }

    /// Finds the process (index into `procs`) and sets the value; the error says why not.
    fn apply(&self, procs: &mut [ProcessSpec], graph: &str, known: bool) -> Result<usize, String> {
        let o = &self.option;
        let i = match &self.process {
            ProcessRef::Id(id) => procs.iter().position(|p| &p.id == id).ok_or_else(|| {
                let ids: Vec<&str> = procs.iter().map(|p| p.id.as_str()).collect();
                format!(
                    "{o}: no process with id {id:?} in graph {graph:?} (ids: {})",
                    ids.join(", ")
                )
            })?,
            ProcessRef::Binary(bin) => {
                let runs = |p: &ProcessSpec| {
                    Path::new(&p.binary).file_name().and_then(|n| n.to_str()) == Some(bin)
                };
                let hits: Vec<usize> = (0..procs.len()).filter(|&i| runs(&procs[i])).collect();
                match hits[..] {
                    [i] => i,
                    [] => {
                        return Err(format!(
                            "{o}: does not apply to graph {graph:?}: it has no {bin} process"
                        ));
                    }
                    _ => {
                        let ids: Vec<&str> = hits.iter().map(|&i| procs[i].id.as_str()).collect();
                        return Err(format!(
                            "{o}: graph {graph:?} has several {bin} processes ({}); use \
                             --set ID.{}=VALUE",
                            ids.join(", "),
                            self.key
                        ));
                    }
                }
            }
        };
        let p = &mut procs[i];
        let mut table = &mut p.params;
        let mut path = self.key.split('.').peekable();
        while let Some(k) = path.next() {
            if path.peek().is_none() {
                let value = match (&self.text, table.get(k)) {
                    (Some(t), Some(toml::Value::String(_))) => toml::Value::String(t.clone()),
                    _ => self.value.clone(),
                };
                if !table.contains_key(k) && !known {
                    return Err(format!(
                        "{o}: process {:?} has no key `{}` in [process.params], and the \
                         launcher cannot check the parameters of {}",
                        p.id, self.key, p.binary
                    ));
                }
                table.insert(k.to_owned(), value);
                break;
            }
            let sub = table
                .entry(k.to_owned())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            table = sub.as_table_mut().ok_or_else(|| {
                format!(
                    "{o}: key `{k}` of process {:?} is not a table (in `{}`)",
                    p.id, self.key
                )
            })?;
        }
        Ok(i)
    }
}

impl Graph {
    /// Reads and validates `path`. `bin_dir` is where binaries are looked up; `known_topics`
    /// the topic names that exist; `check_params` the services' own parameter checks;
    /// `overrides` the command line's changes to `[process.params]` (applied first).
    pub fn load(
        path: &Path,
        bin_dir: &Path,
        known_topics: &[&str],
        check_params: ParamsCheck,
        overrides: &[ParamOverride],
    ) -> Result<Self, GraphError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| GraphError(format!("{file}: cannot read graph file: {e}")))?;
        Self::parse(&text, path, bin_dir, known_topics, check_params, overrides)
    }

    /// Validates graph text as if read from `path` (see [`Graph::load`]).
    pub fn parse(
        text: &str,
        path: &Path,
        bin_dir: &Path,
        known_topics: &[&str],
        check_params: ParamsCheck,
        overrides: &[ParamOverride],
    ) -> Result<Self, GraphError> {
        let file = path.display().to_string();
        let mut raw: GraphFile = toml::from_str(text)
            .map_err(|e| GraphError(format!("{file}: {}", one_line(&e.to_string()))))?;
        // The options applied to each process, for the errors of its params check.
        let mut overridden: BTreeMap<usize, Vec<&ParamOverride>> = BTreeMap::new();
        for o in overrides {
            let known = |p: &ProcessSpec| check_params(&p.binary, &serde_json::json!({}), false);
            let target = match &o.process {
                ProcessRef::Id(id) => raw.processes.iter().find(|p| &p.id == id),
                ProcessRef::Binary(_) => None,
            };
            let known = target.is_none_or(|p| known(p).is_some());
            let i = o
                .apply(&mut raw.processes, &raw.graph.name, known)
                .map_err(|e| GraphError(format!("{file}: {e}")))?;
            overridden.entry(i).or_default().push(o);
        }
        let err = |i: usize, key: &str, why: String| {
            let id = raw.processes.get(i).map(|p| p.id.as_str()).unwrap_or("?");
            GraphError(format!(
                "{file}: process[{i}] (id {id:?}) key `{key}`: {why}"
            ))
        };
        if raw.processes.is_empty() {
            return Err(GraphError(format!(
                "{file}: key `process`: the graph has no process"
            )));
        }
        let m = &raw.graph;
        for (key, v) in [
            ("graph.ready_timeout_s", m.ready_timeout_s),
            ("graph.stop_timeout_s", m.stop_timeout_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(GraphError(format!("{file}: key `{key}`: {v} must be > 0")));
            }
        }
        let ncpu = std::thread::available_parallelism().map_or(1, |n| n.get());
        if let Some(c) = m.cpus.iter().find(|&&c| c >= ncpu) {
            return Err(GraphError(format!(
                "{file}: key `graph.cpus`: CPU {c} does not exist (this machine has {ncpu})"
            )));
        }
        for (i, p) in raw.processes.iter().enumerate() {
            if let Some(c) = p.cpus.iter().find(|&&c| c >= ncpu) {
                return Err(err(
                    i,
                    "cpus",
                    format!("CPU {c} does not exist (this machine has {ncpu})"),
                ));
            }
            if let Some(n) = p.nice.filter(|n| !(-20..=19).contains(n)) {
                return Err(err(i, "nice", format!("{n} is outside -20..=19")));
            }
            if let Some(n) = p.rt_priority.filter(|n| !(1..=99).contains(n)) {
                return Err(err(i, "rt_priority", format!("{n} is outside 1..=99")));
            }
            let slices = &lodestar_node::sys::SLICE_US_RANGE;
            if let Some(n) = p.slice_us.filter(|n| !slices.contains(n)) {
                let (lo, hi) = (slices.start(), slices.end());
                return Err(err(i, "slice_us", format!("{n} is outside {lo}..={hi}")));
            }
            if p.slice_us.is_some() && p.rt_priority.is_some() {
                return Err(err(
                    i,
                    "slice_us",
                    "a slice is for the normal policy: not with `rt_priority`".into(),
                ));
            }
        }
        if let Some(ms) = &raw.mission {
            ms.validate()
                .map_err(|e| GraphError(format!("{file}: key `{e}")))?;
        }
        let mut ids = BTreeSet::new();
        let mut publisher_of: BTreeMap<&str, usize> = BTreeMap::new();
        let mut binaries = Vec::new();
        for (i, p) in raw.processes.iter().enumerate() {
            let id_ok = !p.id.is_empty()
                && p.id.len() <= 32
                && p.id
                    .bytes()
                    .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
            if !id_ok {
                return Err(err(
                    i,
                    "id",
                    "must be 1-32 characters of [A-Za-z0-9_-]".into(),
                ));
            }
            if !ids.insert(p.id.as_str()) {
                return Err(err(i, "id", format!("duplicate id {:?}", p.id)));
            }
            for (key, list) in [("publishes", &p.publishes), ("subscribes", &p.subscribes)] {
                for t in list {
                    if !known_topics.contains(&t.as_str()) {
                        return Err(err(
                            i,
                            key,
                            format!("unknown topic {t:?} (known: {})", known_topics.join(", ")),
                        ));
                    }
                }
            }
            for t in &p.publishes {
                if let Some(&j) = publisher_of.get(t.as_str()) {
                    return Err(err(
                        i,
                        "publishes",
                        format!(
                            "topic {t:?} is already published by {:?} (one publisher per topic)",
                            raw.processes[j].id
                        ),
                    ));
                }
                publisher_of.insert(t, i);
            }
            let bin = resolve_binary(&p.binary, bin_dir).ok_or_else(|| {
                err(
                    i,
                    "binary",
                    format!("{:?} not found (looked in {})", p.binary, bin_dir.display()),
                )
            })?;
            binaries.push(bin);
            let params =
                serde_json::to_value(&p.params).map_err(|e| err(i, "params", e.to_string()))?;
            if let Some(Err(why)) = check_params(&p.binary, &params, false) {
                let Some(opts) = overridden.get(&i) else {
                    return Err(err(i, "params", why));
                };
                let given: Vec<&str> = opts.iter().map(|o| o.option.as_str()).collect();
                let unknown = opts.iter().find(|o| {
                    o.key
                        .split('.')
                        .any(|k| why.contains(&format!("unknown field `{k}`")))
                });
                return Err(match unknown {
                    Some(o) => GraphError(format!(
                        "{file}: {}: process {:?} ({}) has no parameter `{}`: {why}",
                        o.option, p.id, p.binary, o.key
                    )),
                    None => err(i, "params", format!("{why} (with {})", given.join(", "))),
                });
            }
        }
        for (i, p) in raw.processes.iter().enumerate() {
            for t in &p.subscribes {
                if !publisher_of.contains_key(t.as_str())
                    && !LAUNCHER_PUBLISHES.contains(&t.as_str())
                {
                    return Err(err(
                        i,
                        "subscribes",
                        format!("topic {t:?} has no publisher in the graph"),
                    ));
                }
            }
        }
        let start_order = start_order(&raw.processes, &publisher_of);
        Ok(Graph {
            path: path.to_path_buf(),
            meta: raw.graph,
            mission: raw.mission,
            processes: raw.processes,
            binaries,
            start_order,
        })
    }

    /// Checks that every process can run in lockstep (the services' own checks with
    /// `lockstep = true`; binaries the launcher does not know are assumed able to).
    pub fn check_lockstep(&self, check_params: ParamsCheck) -> Result<(), GraphError> {
        for p in &self.processes {
            let params = serde_json::to_value(&p.params).unwrap_or_default();
            if let Some(Err(why)) = check_params(&p.binary, &params, true) {
                return Err(GraphError(format!(
                    "{}: --lockstep: graph {:?} cannot run in lockstep: process {:?} ({}): {why}",
                    self.path.display(),
                    self.meta.name,
                    p.id,
                    p.binary
                )));
            }
        }
        Ok(())
    }

    /// Whether some process publishes `topic`.
    pub fn publishes(&self, topic: &str) -> bool {
        self.processes
            .iter()
            .any(|p| p.publishes.iter().any(|t| t == topic))
    }

    /// The CPUs process `i` is pinned to: its own `cpus`, else `graph.cpus` (empty = none).
    pub fn cpus_of(&self, i: usize) -> &[usize] {
        let own = &self.processes[i].cpus;
        if own.is_empty() { &self.meta.cpus } else { own }
    }
}

fn one_line(s: &str) -> String {
    s.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join(" ")
}

fn resolve_binary(binary: &str, bin_dir: &Path) -> Option<PathBuf> {
    let p = Path::new(binary);
    let candidate = if p.components().count() > 1 || p.is_absolute() {
        p.to_path_buf()
    } else {
        bin_dir.join(binary)
    };
    candidate.is_file().then_some(candidate)
}

/// Kahn's algorithm over "publisher before subscriber", ties and cycles resolved in file order.
fn start_order(procs: &[ProcessSpec], publisher_of: &BTreeMap<&str, usize>) -> Vec<usize> {
    let n = procs.len();
    let deps: Vec<BTreeSet<usize>> = procs
        .iter()
        .enumerate()
        .map(|(i, p)| {
            p.subscribes
                .iter()
                .filter_map(|t| publisher_of.get(t.as_str()).copied())
                .filter(|&j| j != i)
                .collect()
        })
        .collect();
    let mut started = vec![false; n];
    let mut order = Vec::with_capacity(n);
    while order.len() < n {
        let next = (0..n)
            .find(|&i| !started[i] && deps[i].iter().all(|&j| started[j]))
            .or_else(|| (0..n).find(|&i| !started[i]))
            .expect("some process is left");
        started[next] = true;
        order.push(next);
    }
    order
}

#[cfg(test)]
mod tests {
    use super::*;

    fn no_check(_: &str, _: &serde_json::Value, _: bool) -> Option<Result<(), String>> {
        None
    }

    /// Knows `sh`: its params are `port` (a string, default) and `baud` (an integer), no others,
    /// and it cannot run in lockstep.
    fn sh_check(
        bin: &str,
        params: &serde_json::Value,
        lockstep: bool,
    ) -> Option<Result<(), String>> {
        (bin == "sh").then(|| {
            if lockstep {
                return Err("lockstep: real time only".into());
            }
            for (k, v) in params.as_object().unwrap() {
                match k.as_str() {
                    "port" if !v.is_string() => return Err(format!("port: not a string: {v}")),
                    "baud" if !v.is_u64() => return Err(format!("baud: not an integer: {v}")),
                    "port" | "baud" => {}
                    _ => return Err(format!("unknown field `{k}`, expected `port` or `baud`")),
                }
            }
            Ok(())
        })
    }

    const TOPICS: &[&str] = &["a/b/c", "a/b/d"];

    fn parse(text: &str) -> Result<Graph, GraphError> {
        // `sh` exists on every machine this runs on; use it as the binary.
        Graph::parse(
            text,
            Path::new("g.toml"),
            Path::new("/bin"),
            TOPICS,
            no_check,
            &[],
        )
    }

    /// Two `sh` processes (`a` with `port` and a nested table, `b`) and one `cat`.
    const DEVICES: &str = r#"
        [graph]
        name = "t"
        [[process]]
        id = "a"
        binary = "sh"
        [process.params]
        port = "/dev/ttyS0"
        [[process]]
        id = "b"
        binary = "sh"
        [[process]]
        id = "c"
        binary = "cat"
        [process.params]
        serial = "H1"
        limits = { speed = 1.0 }
    "#;

    fn with(sets: &[&str], devices: &[ParamOverride]) -> Result<Graph, GraphError> {
        let mut o: Vec<ParamOverride> = sets
            .iter()
            .map(|s| ParamOverride::parse_set(s).unwrap())
            .collect();
        o.extend_from_slice(devices);
        Graph::parse(
            DEVICES,
            Path::new("g.toml"),
            Path::new("/bin"),
            TOPICS,
            sh_check,
            &o,
        )
    }

    #[test]
    fn set_parses_toml_scalars_and_bare_text_as_strings() {
        let v = |s: &str| ParamOverride::parse_set(s).unwrap().value;
        assert_eq!(v("a.baud=9600"), toml::Value::Integer(9600));
        assert_eq!(v("a.x=0.5"), toml::Value::Float(0.5));
        assert_eq!(v("a.x=true"), toml::Value::Boolean(true));
        assert_eq!(v("a.x=\"1\""), toml::Value::String("1".into()));
        assert_eq!(
            v("a.port=/dev/ttyUSB0"),
            toml::Value::String("/dev/ttyUSB0".into())
        );
        assert_eq!(
            v("a.port=tcp:h:8101"),
            toml::Value::String("tcp:h:8101".into())
        );
        assert_eq!(ParamOverride::parse_set("a.b.c=1").unwrap().key, "b.c");
        for bad in ["a=1", "a.b", ".b=1", "a.=1", "a.b..c=1"] {
            let e = ParamOverride::parse_set(bad).unwrap_err();
            assert!(e.contains("--set") && e.contains("ID.KEY=VALUE"), "{e}");
        }
    }

    #[test]
    fn set_and_device_options_change_params_before_the_check() {
        let g = with(
            &["a.baud=115200", "c.serial=1234", "c.limits.speed=2.5"],
            &[],
        )
        .unwrap();
        assert_eq!(g.processes[0].params["baud"], toml::Value::Integer(115200));
        // The key held a string: the text stays a string.
        assert_eq!(
            g.processes[2].params["serial"],
            toml::Value::String("1234".into())
        );
        assert_eq!(
            g.processes[2].params["limits"]["speed"],
            toml::Value::Float(2.5)
        );
        let e = with(
            &[],
            &[ParamOverride::device("--dev", "sh", "port", "/dev/x")],
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("--dev /dev/x") && e.contains("several sh") && e.contains("a, b"),
            "{e}"
        );
        let g = with(
            &[],
            &[ParamOverride::device("--dev", "cat", "serial", "/dev/x")],
        )
        .unwrap();
        assert_eq!(
            g.processes[2].params["serial"],
            toml::Value::String("/dev/x".into())
        );
    }

    #[test]
    fn bad_overrides_name_the_option_and_the_key() {
        let cases: &[(&[&str], &[&str])] = &[
            // Unknown process id.
            (
                &["nope.baud=1"],
                &["g.toml: ", "--set nope.baud=1", "\"nope\"", "a, b, c"],
            ),
            // A key the service does not have.
            (&["a.bogus=1"], &["--set a.bogus=1", "`bogus`", "\"a\""]),
            // A key not in the table of a binary the launcher cannot check.
            (
                &["c.bogus=1"],
                &["--set c.bogus=1", "`bogus`", "cannot check"],
            ),
            // A value of the wrong type: the service's check, with the option.
            (
                &["a.baud=fast"],
                &["process[0]", "`params`", "baud", "--set a.baud=fast"],
            ),
            // Walking into a value that is not a table.
            (
                &["c.serial.x=1"],
                &["--set c.serial.x=1", "`serial`", "not a table"],
            ),
        ];
        for (sets, want) in cases {
            let e = with(sets, &[]).unwrap_err().to_string();
            for w in *want {
                assert!(e.contains(w), "{w:?} missing in {e}");
            }
        }
        let e = with(
            &[],
            &[ParamOverride::device(
                "--base",
                "lodestar-arcos",
                "base",
                "/dev/x",
            )],
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.starts_with("g.toml: --base /dev/x: does not apply") && e.contains("lodestar-arcos"),
            "{e}"
        );
    }

    #[test]
    fn lockstep_is_refused_when_a_service_cannot_do_it() {
        let g = with(&[], &[]).unwrap();
        let e = g.check_lockstep(sh_check).unwrap_err().to_string();
        assert!(
            e.starts_with("g.toml: --lockstep: ") && e.contains("\"a\"") && e.contains("real time"),
            "{e}"
        );
        assert!(g.check_lockstep(no_check).is_ok());
    }

    #[test]
    fn cpus_per_process_override_the_graph_and_must_exist() {
        let g = parse(
            r#"
            [graph]
            name = "t"
            cpus = [0]
            [[process]]
            id = "a"
            binary = "sh"
            [[process]]
            id = "b"
            binary = "sh"
            cpus = [0]
            [[process]]
            id = "c"
            binary = "sh"
            "#,
        )
        .unwrap();
        assert_eq!(g.cpus_of(0), &[0]);
        assert_eq!(g.cpus_of(1), &[0]);
        let e = parse(
            r#"
            [graph]
            name = "t"
            [[process]]
            id = "a"
            binary = "sh"
            cpus = [4096]
            "#,
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("g.toml") && e.contains("`cpus`") && e.contains("4096"),
            "{e}"
        );
        let e = parse(
            r#"
            [graph]
            name = "t"
            cpus = [4096]
            [[process]]
            id = "a"
            binary = "sh"
            "#,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("`graph.cpus`"), "{e}");
    }

    /// `nice`, `rt_priority` and `slice_us`: read per process (unset = none), out-of-range values
    /// refused with the key and the value in the error, a slice with a real-time priority too.
    #[test]
    fn priorities_are_read_per_process_and_range_checked() {
        let graph = |key: &str, value: i32| {
            parse(&format!(
                "[graph]\nname = \"t\"\n[[process]]\nid = \"a\"\nbinary = \"sh\"\n{key} = {value}\n\
                 [[process]]\nid = \"b\"\nbinary = \"sh\"\n"
            ))
        };
        let g = graph("nice", 10).unwrap();
        assert_eq!((g.processes[0].nice, g.processes[1].nice), (Some(10), None));
        assert_eq!(g.processes[0].rt_priority, None);
        let g = graph("rt_priority", 12).unwrap();
        assert_eq!(
            (g.processes[0].rt_priority, g.processes[1].rt_priority),
            (Some(12), None)
        );
        assert_eq!(g.processes[0].nice, None);
        let g = graph("slice_us", 250).unwrap();
        assert_eq!(
            (g.processes[0].slice_us, g.processes[1].slice_us),
            (Some(250), None)
        );
        for (key, bad) in [
            ("nice", 20),
            ("nice", -21),
            ("rt_priority", 0),
            ("rt_priority", 100),
            ("slice_us", 99),
            ("slice_us", 100_001),
        ] {
            let e = graph(key, bad).unwrap_err().to_string();
            assert!(
                e.contains(&format!("`{key}`")) && e.contains(&bad.to_string()),
                "{key} = {bad}: {e}"
            );
        }
        let e = parse(
            "[graph]\nname = \"t\"\n[[process]]\nid = \"a\"\nbinary = \"sh\"\n\
             rt_priority = 10\nslice_us = 200\n",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("`slice_us`") && e.contains("rt_priority"), "{e}");
    }

    #[test]
    fn order_puts_publishers_first_and_breaks_cycles_in_file_order() {
        let g = parse(
            r#"
            [graph]
            name = "t"
            [[process]]
            id = "consumer"
            binary = "sh"
            subscribes = ["a/b/c"]
            [[process]]
            id = "producer"
            binary = "sh"
            publishes = ["a/b/c"]
            "#,
        )
        .unwrap();
        assert_eq!(g.start_order, vec![1, 0]);
        let g = parse(
            r#"
            [graph]
            name = "t"
            [[process]]
            id = "x"
            binary = "sh"
            subscribes = ["a/b/d"]
            publishes = ["a/b/c"]
            [[process]]
            id = "y"
            binary = "sh"
            subscribes = ["a/b/c"]
            publishes = ["a/b/d"]
            "#,
        )
        .unwrap();
        assert_eq!(g.start_order, vec![0, 1]);
    }

    #[test]
    fn errors_name_the_file_and_key() {
        let cases = [
            (
                "[graph]\nname='t'\nbogus=1\n[[process]]\nid='a'\nbinary='sh'\n",
                "bogus",
            ),
            (
                "[graph]\nname='t'\n[[process]]\nid='a'\nbinary='sh'\n[[process]]\nid='a'\nbinary='sh'\n",
                "`id`",
            ),
            (
                "[graph]\nname='t'\n[[process]]\nid='a'\nbinary='no-such-binary-xyz'\n",
                "`binary`",
            ),
            (
                "[graph]\nname='t'\n[[process]]\nid='a'\nbinary='sh'\nsubscribes=['a/b/c']\n",
                "`subscribes`",
            ),
            (
                "[graph]\nname='t'\n[[process]]\nid='a'\nbinary='sh'\npublishes=['x/y/z']\n",
                "`publishes`",
            ),
            ("[graph]\nname='t'\n", "`process`"),
        ];
        for (text, key) in cases {
            let e = parse(text).unwrap_err().to_string();
            assert!(e.starts_with("g.toml: "), "{e}");
            assert!(e.contains(key), "{key} missing in {e}");
        }
    }
}
