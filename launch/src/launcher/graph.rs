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

/// Validates one process's `params` (the service's own typed check), if the launcher knows
/// the binary. `None` = unknown binary (it validates itself when it starts).
pub type ParamsCheck = fn(binary: &str, params: &serde_json::Value) -> Option<Result<(), String>>;

impl Graph {
    /// Reads and validates `path`. `bin_dir` is where binaries are looked up; `known_topics`
    /// the topic names that exist; `check_params` the services' own parameter checks.
    pub fn load(
        path: &Path,
        bin_dir: &Path,
        known_topics: &[&str],
        check_params: ParamsCheck,
    ) -> Result<Self, GraphError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| GraphError(format!("{file}: cannot read graph file: {e}")))?;
        Self::parse(&text, path, bin_dir, known_topics, check_params)
    }

    /// Validates graph text as if read from `path`.
    pub fn parse(
        text: &str,
        path: &Path,
        bin_dir: &Path,
        known_topics: &[&str],
        check_params: ParamsCheck,
    ) -> Result<Self, GraphError> {
        let file = path.display().to_string();
        let raw: GraphFile = toml::from_str(text)
            .map_err(|e| GraphError(format!("{file}: {}", one_line(&e.to_string()))))?;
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
            if let Some(Err(why)) = check_params(&p.binary, &params) {
                return Err(err(i, "params", why));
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

    /// Whether some process publishes `topic`.
    pub fn publishes(&self, topic: &str) -> bool {
        self.processes
            .iter()
            .any(|p| p.publishes.iter().any(|t| t == topic))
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

    fn no_check(_: &str, _: &serde_json::Value) -> Option<Result<(), String>> {
        None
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
        )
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
