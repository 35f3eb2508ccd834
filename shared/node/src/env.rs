//! The launcher ↔ process contract.
//!
//! The launcher starts every process with one environment variable, [`NODE_ENV_VAR`], holding a
//! [`NodeEnv`] as JSON: the process's id (= its iceoryx2 node name), the run's iceoryx2 domain,
//! the mode (real time or lockstep), the mission settings shared by the whole graph, and the
//! process's own `params` table from the graph file (typed and validated by the process itself,
//! see [`config`](crate::config)).
//!
//! When its ports are open, a process prints [`READY_LINE`] on stdout (the readiness handshake);
//! the launcher starts the next process only then. Logs go to stderr.

use crate::domain::Domain;
use crate::error::NodeError;
use lodestar_algo::control::{Limits, ReferenceProfile, TRAPEZOID_SPEED_FRACTION};
use lodestar_algo::mission::ReplanPolicy;
use serde::{Deserialize, Serialize};

/// The environment variable that carries the [`NodeEnv`] JSON.
pub const NODE_ENV_VAR: &str = "LODESTAR_NODE";

/// The line a process prints on stdout once it is ready.
pub const READY_LINE: &str = "lodestar:ready";

/// Mission settings shared by every process of a graph (the graph's `[mission]` table, with the
/// launcher's command-line overrides). REP-103 start frame: x forward, y left, yaw
/// counter-clockwise; the start pose is the origin.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MissionSettings {
    /// Goal `[x_m, y_m, yaw_deg]`.
    pub goal: [f64; 3],
    /// Landmark (cylinder centre) `[x_m, y_m]`.
    pub landmark: [f64; 2],
    /// Seed of every random source of the run.
    #[serde(default)]
    pub seed: u64,
    /// Simulator steps per second, Hz (the simulated clock's tick).
    #[serde(default = "default_sim_rate")]
    pub sim_rate_hz: f64,
    /// The control cycle (scan → command) runs every this many simulator ticks.
    #[serde(default = "default_control_divisor")]
    pub control_divisor: u32,
    /// The references' velocity profile, shared by the supervisor (plan, references, time
    /// limit) and the controller (references, feedforward) so that they cannot disagree:
    /// `reference = { profile = "trapezoid" }` (issue 8 §1). Default: the paper's cosine.
    #[serde(default)]
    pub reference: ReferenceSettings,
    /// Replanning when a plan ends outside tolerance by the robot's own estimate (issue 8 §3):
    /// `replan = { max_attempts = 2 }` (also `position_tol_m`, `yaw_tol_rad`). Default off.
    #[serde(default)]
    pub replan: ReplanPolicy,
}

/// The graph-wide settings of the references (`[mission] reference = {...}`): every field
/// optional; what is not given keeps the robot's limits ([`Limits::default`], the P3-DX).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReferenceSettings {
    /// `cosine` (default, the paper's) or `trapezoid` (acceleration-limited).
    pub profile: ReferenceProfile,
    /// Wheel acceleration bound of the trapezoid, m/s² (default: the robot's, 0.3).
    pub wheel_accel_max_m_s2: Option<f64>,
    /// The references cruise (trapezoid) or peak (cosine) at this fraction of the wheel-speed
    /// bound, in (0, 1]; default 1 for the cosine and [`TRAPEZOID_SPEED_FRACTION`] (0.9) for the
    /// trapezoid.
    pub reference_speed_fraction: Option<f64>,
}

impl ReferenceSettings {
    /// `limits` with this profile, acceleration bound and speed fraction.
    pub fn apply(&self, limits: Limits) -> Limits {
        let f = self.reference_speed_fraction.unwrap_or(match self.profile {
            ReferenceProfile::Cosine => 1.0,
            ReferenceProfile::Trapezoid => TRAPEZOID_SPEED_FRACTION,
        });
        Limits {
            profile: self.profile,
            reference_speed_fraction: f,
            wheel_accel_max_m_s2: self
                .wheel_accel_max_m_s2
                .unwrap_or(limits.wheel_accel_max_m_s2),
            ..limits
        }
    }
}

fn default_sim_rate() -> f64 {
    100.0
}
fn default_control_divisor() -> u32 {
    8
}

impl MissionSettings {
    /// The control period, seconds (`control_divisor / sim_rate_hz`; 80 ms by default, the
    /// paper's 12.5 Hz).
    pub fn control_period_s(&self) -> f64 {
        f64::from(self.control_divisor) / self.sim_rate_hz
    }

    /// The simulator tick in simulated nanoseconds (lockstep stamps are multiples of it).
    pub fn tick_ns(&self) -> u64 {
        (1e9 / self.sim_rate_hz).round() as u64
    }

    /// The simulated time of a lockstep stamp, with the in-process runner's own formula
    /// (`lodestar_algo::mission::tick_time_s`), so that both see bit-identical times.
    pub fn lockstep_time_s(&self, stamp_ns: u64) -> f64 {
        let k = stamp_ns / self.tick_ns().max(1);
        lodestar_algo::mission::tick_time_s(self.sim_rate_hz, k)
    }

    /// Checks the rates.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.sim_rate_hz.is_finite() && self.sim_rate_hz > 0.0 && self.sim_rate_hz <= 1e6) {
            return Err(format!(
                "mission.sim_rate_hz`: {} must be in (0, 1e6]",
                self.sim_rate_hz
            ));
        }
        if self.control_divisor == 0 {
            return Err("mission.control_divisor`: must be >= 1".into());
        }
        if let Err(e) = self.reference.apply(Limits::default()).validate() {
            return Err(format!("mission.reference`: {e}"));
        }
        if self.replan.validate().is_err() {
            return Err(
                "mission.replan`: position_tol_m and yaw_tol_rad must be finite numbers >= 0"
                    .into(),
            );
        }
        if !self
            .goal
            .iter()
            .chain(self.landmark.iter())
            .all(|v| v.is_finite())
        {
            return Err("mission`: goal and landmark must be finite".into());
        }
        Ok(())
    }
}

impl Default for MissionSettings {
    fn default() -> Self {
        Self {
            goal: [1.0, 0.0, 0.0],
            landmark: [2.0, 1.0],
            seed: 0,
            sim_rate_hz: default_sim_rate(),
            control_divisor: default_control_divisor(),
            reference: ReferenceSettings::default(),
            replan: ReplanPolicy::default(),
        }
    }
}

/// Everything the launcher hands a process.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NodeEnv {
    /// The process id in the graph, also its iceoryx2 node name and log prefix.
    pub id: String,
    /// The run's iceoryx2 domain.
    pub domain: Domain,
    /// Lockstep mode (the simulation advances only when the command for its last scan arrived).
    #[serde(default)]
    pub lockstep: bool,
    /// The graph's mission settings.
    #[serde(default)]
    pub mission: MissionSettings,
    /// The process's `params` table from the graph file.
    #[serde(default = "empty_params")]
    pub params: serde_json::Value,
}

fn empty_params() -> serde_json::Value {
    serde_json::Value::Object(Default::default())
}

impl NodeEnv {
    /// A standalone environment (no launcher): id `id`, a fresh private domain, real time.
    pub fn standalone(id: &str) -> Self {
        Self {
            id: id.to_string(),
            domain: Domain::unique(),
            lockstep: false,
            mission: MissionSettings::default(),
            params: empty_params(),
        }
    }

    /// Reads [`NODE_ENV_VAR`]. Without it, a process run by hand gets
    /// [`NodeEnv::standalone`]`(default_id)` in the shared `lodestar_manual_` domain so that
    /// processes started by hand in several shells meet.
    pub fn from_env(default_id: &str) -> Result<Self, NodeError> {
        match std::env::var(NODE_ENV_VAR) {
            Ok(s) => Self::from_json(&s),
            Err(std::env::VarError::NotPresent) => {
                let mut env = Self::standalone(default_id);
                env.domain = Domain::manual();
                Ok(env)
            }
            Err(e) => Err(NodeError::Env(format!("{NODE_ENV_VAR}: {e}"))),
        }
    }

    /// Parses the JSON form.
    pub fn from_json(s: &str) -> Result<Self, NodeError> {
        let env: NodeEnv =
            serde_json::from_str(s).map_err(|e| NodeError::Env(format!("{NODE_ENV_VAR}: {e}")))?;
        env.domain.validate()?;
        env.mission.validate().map_err(NodeError::Env)?;
        if env.id.is_empty() {
            return Err(NodeError::Env("empty process id".into()));
        }
        Ok(env)
    }

    /// The JSON form (what the launcher puts in [`NODE_ENV_VAR`]).
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("a NodeEnv always serialises")
    }

    /// The time of a stamp for the algorithms: the runner's `k·Δ` in lockstep, seconds since
    /// `origin_ns` in real time.
    pub fn time_s(&self, stamp_ns: u64, origin_ns: u64) -> f64 {
        if self.lockstep {
            self.mission.lockstep_time_s(stamp_ns)
        } else {
            stamp_ns.saturating_sub(origin_ns) as f64 * 1e-9
        }
    }
}

/// Prints [`READY_LINE`] on stdout and flushes (the readiness handshake).
pub fn signal_ready() -> Result<(), NodeError> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    writeln!(out, "{READY_LINE}")
        .and_then(|_| out.flush())
        .map_err(|e| NodeError::Ready(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_round_trip() {
        let mut env = NodeEnv::standalone("controller");
        env.lockstep = true;
        env.params = serde_json::json!({"watchdog_periods": 3});
        let back = NodeEnv::from_json(&env.to_json()).unwrap();
        assert_eq!(back, env);
    }

    #[test]
    fn mission_reference_and_replan_parse_and_validate() {
        let m: MissionSettings = serde_json::from_value(serde_json::json!({
            "goal": [1.0, 0.0, 0.0], "landmark": [2.0, 1.0],
            "reference": {"profile": "trapezoid"},
            "replan": {"max_attempts": 2}
        }))
        .unwrap();
        m.validate().unwrap();
        let l = m.reference.apply(Limits::default());
        assert_eq!(l.profile, ReferenceProfile::Trapezoid);
        assert_eq!(l.reference_speed_fraction, TRAPEZOID_SPEED_FRACTION);
        assert_eq!(m.replan.max_attempts, 2);
        let d = MissionSettings::default();
        assert_eq!(d.reference.apply(Limits::default()), Limits::default());
        assert!(!d.replan.enabled());
        let mut bad = m;
        bad.reference.reference_speed_fraction = Some(1.5);
        assert!(
            bad.validate()
                .unwrap_err()
                .starts_with("mission.reference`")
        );
        let bad: Result<MissionSettings, _> = serde_json::from_value(serde_json::json!({
            "goal": [1.0, 0.0, 0.0], "landmark": [2.0, 1.0],
            "reference": {"profile": "sine"}
        }));
        assert!(bad.is_err());
    }

    #[test]
    fn unknown_keys_and_bad_domains_are_rejected() {
        let env = NodeEnv::standalone("x");
        let mut v: serde_json::Value = serde_json::from_str(&env.to_json()).unwrap();
        v["bogus"] = serde_json::json!(1);
        assert!(NodeEnv::from_json(&v.to_string()).is_err());
        let mut v: serde_json::Value = serde_json::from_str(&env.to_json()).unwrap();
        v["domain"]["prefix"] = serde_json::json!("has/slash_");
        assert!(NodeEnv::from_json(&v.to_string()).is_err());
    }
}
