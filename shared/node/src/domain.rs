//! One run = one iceoryx2 domain: a unique `config.global.prefix` (every `/dev/shm` file of the
//! run starts with it) and a root path of its own (the `nodes/` and `services/` folders), so that
//! two runs on one machine never meet. Also: finding and removing what crashed runs left behind.

use crate::error::NodeError;
use iceoryx2::config::Config;
use iceoryx2::prelude::{FileName, Path as IoxPath, SemanticString};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Every lodestar prefix starts with this.
pub const PREFIX_STEM: &str = "lodestar_";

/// Where run roots live: `<ROOT_BASE>/<prefix>/`.
pub const ROOT_BASE: &str = "/tmp/lodestar";

/// Where iceoryx2 keeps shared memory.
pub const SHM_DIR: &str = "/dev/shm";

/// An iceoryx2 domain.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Domain {
    /// `config.global.prefix`, e.g. `lodestar_4242_k3j2_`.
    pub prefix: String,
    /// `config.global.root_path`, e.g. `/tmp/lodestar/lodestar_4242_k3j2_`.
    pub root: PathBuf,
}

impl Domain {
    /// A fresh domain for this process: `lodestar_<pid>_<random>_`. The pid lets a later run tell
    /// a crashed run's leftovers (pid gone) from a live run's.
    pub fn unique() -> Self {
        Self::with_prefix(&format!(
            "{PREFIX_STEM}{}_{}_",
            std::process::id(),
            random_tag()
        ))
    }

    /// The shared domain of processes started by hand (no launcher).
    pub fn manual() -> Self {
        Self::with_prefix("lodestar_manual_")
    }

    /// The domain with this prefix and the root `ROOT_BASE/<prefix>`.
    pub fn with_prefix(prefix: &str) -> Self {
        Self {
            prefix: prefix.to_string(),
            root: Path::new(ROOT_BASE).join(prefix),
        }
    }

    /// Checks that the prefix is a short file-name-safe string and the root is absolute.
    pub fn validate(&self) -> Result<(), NodeError> {
        let ok = !self.prefix.is_empty()
            && self.prefix.len() <= 48
            && self
                .prefix
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
        if !ok {
            return Err(NodeError::Domain(format!(
                "prefix {:?} must be 1-48 characters of [A-Za-z0-9_-]",
                self.prefix
            )));
        }
        if !self.root.is_absolute() {
            return Err(NodeError::Domain(format!(
                "root {} must be an absolute path",
                self.root.display()
            )));
        }
        Ok(())
    }

    /// The iceoryx2 configuration of this domain (creates the root folder).
    pub fn iox2_config(&self) -> Result<Config, NodeError> {
        self.validate()?;
        std::fs::create_dir_all(&self.root)
            .map_err(|e| NodeError::Domain(format!("{}: {e}", self.root.display())))?;
        let mut cfg = Config::default();
        cfg.global.prefix = FileName::new(self.prefix.as_bytes())
            .map_err(|e| NodeError::Domain(format!("prefix {:?}: {e:?}", self.prefix)))?;
        let mut root = self.root.display().to_string();
        if !root.ends_with('/') {
            root.push('/');
        }
        let root = IoxPath::new(root.as_bytes())
            .map_err(|e| NodeError::Domain(format!("root {root:?}: {e:?}")))?;
        cfg.global.set_root_path(&root);
        Ok(cfg)
    }

    /// The `/dev/shm` files of this domain.
    pub fn shm_files(&self) -> Vec<PathBuf> {
        shm_files_with_prefix(&self.prefix)
    }

    /// Removes everything this domain left: its `/dev/shm/<prefix>*` files and its root folder.
    /// Call only when no process of the domain runs any more. Returns how many files went.
    pub fn remove_all(&self) -> usize {
        let files = self.shm_files();
        let n = files
            .iter()
            .filter(|f| std::fs::remove_file(f).is_ok())
            .count();
        let _ = std::fs::remove_dir_all(&self.root);
        n
    }

    /// The pid embedded in a launcher-made prefix (`lodestar_<pid>_<tag>_`).
    pub fn owner_pid(&self) -> Option<i32> {
        prefix_pid(&self.prefix)
    }
}

fn prefix_pid(prefix: &str) -> Option<i32> {
    let rest = prefix.strip_prefix(PREFIX_STEM)?;
    let pid = rest.split('_').next()?;
    pid.parse().ok()
}

/// Resolves a leading `{run}` to the run's folder (the domain root).
pub fn resolve_run_path(path: &str, domain: &Domain) -> String {
    match path.strip_prefix("{run}") {
        Some(rest) => format!("{}{rest}", domain.root.display()),
        None => path.to_owned(),
    }
}

/// The `/dev/shm` files whose names start with `prefix`.
pub fn shm_files_with_prefix(prefix: &str) -> Vec<PathBuf> {
    let Ok(rd) = std::fs::read_dir(SHM_DIR) else {
        return Vec::new();
    };
    rd.filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with(prefix))
        .map(|e| e.path())
        .collect()
}

/// Whether process `pid` exists.
pub fn pid_alive(pid: i32) -> bool {
    // /proc is enough here (Linux) and needs no unsafe.
    pid > 0 && Path::new(&format!("/proc/{pid}")).exists()
}

/// Removes the leftovers of crashed runs: `/dev/shm/lodestar_<pid>_*` files and
/// `ROOT_BASE/lodestar_<pid>_*` folders whose launcher `pid` no longer exists. Returns the
/// prefixes cleaned.
pub fn clean_stale_runs() -> Vec<String> {
    let mut stale: Vec<String> = Vec::new();
    let mut consider = |name: &str| {
        let Some(pid) = prefix_pid(name) else { return };
        if pid_alive(pid) {
            return;
        }
        // The prefix is `lodestar_<pid>_<tag>_`: keep the first three `_`-separated parts.
        let parts: Vec<&str> = name.splitn(4, '_').collect();
        if parts.len() < 3 {
            return;
        }
        let prefix = format!("{}_{}_{}_", parts[0], parts[1], parts[2]);
        if !stale.contains(&prefix) {
            stale.push(prefix);
        }
    };
    for dir in [SHM_DIR, ROOT_BASE] {
        if let Ok(rd) = std::fs::read_dir(dir) {
            for e in rd.filter_map(|e| e.ok()) {
                consider(&e.file_name().to_string_lossy());
            }
        }
    }
    for p in &stale {
        Domain::with_prefix(p).remove_all();
    }
    stale
}

fn random_tag() -> String {
    // No RNG dependency: the clock's nanoseconds mixed with the address of a stack value.
    let t = lodestar_msgs::monotonic_now_ns();
    let local = 0u8;
    let addr = &local as *const u8 as u64;
    let mut x = t ^ addr.rotate_left(17) ^ u64::from(std::process::id()).rotate_left(40);
    // splitmix64 finaliser
    x = (x ^ (x >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    x ^= x >> 31;
    const ALPHABET: &[u8] = b"0123456789abcdefghijklmnopqrstuvwxyz";
    (0..8)
        .map(|i| ALPHABET[((x >> (i * 6)) % 36) as usize] as char)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unique_domains_differ_and_carry_the_pid() {
        let a = Domain::unique();
        let b = Domain::unique();
        assert_ne!(a.prefix, b.prefix);
        assert_eq!(a.owner_pid(), Some(std::process::id() as i32));
        a.validate().unwrap();
        assert!(a.root.starts_with(ROOT_BASE));
    }

    #[test]
    fn bad_prefixes_are_rejected() {
        assert!(Domain::with_prefix("a/b").validate().is_err());
        assert!(Domain::with_prefix("").validate().is_err());
        assert!(Domain::with_prefix(&"x".repeat(60)).validate().is_err());
    }

    #[test]
    fn stale_runs_of_dead_pids_are_removed_and_live_ones_kept() {
        // A pid that cannot exist (above pid_max's hard limit of 2^22).
        let dead = Domain::with_prefix("lodestar_4999999_zz_");
        let live = Domain::unique();
        let f_dead = Path::new(SHM_DIR).join(format!("{}test", dead.prefix));
        let f_live = Path::new(SHM_DIR).join(format!("{}test", live.prefix));
        std::fs::write(&f_dead, b"x").unwrap();
        std::fs::write(&f_live, b"x").unwrap();
        let cleaned = clean_stale_runs();
        assert!(cleaned.contains(&dead.prefix));
        assert!(!f_dead.exists());
        assert!(f_live.exists());
        live.remove_all();
        assert!(!f_live.exists());
    }
}
