//! Typed configuration: a process's `params` table from the graph file is parsed into its
//! `RawConfig` (serde, unknown keys rejected) and validated into its `Config`.
//!
//! The launcher runs the same validation before it starts anything (each service crate exposes
//! its `validate_params`), so a typo in a graph file is reported with the file and key and no
//! process starts.

use crate::env::NodeEnv;
use serde::de::DeserializeOwned;
use std::time::Duration;
use thiserror::Error;

/// A configuration error: which key, and why.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ConfigError {
    /// The table did not parse (unknown key, wrong type).
    #[error("{0}")]
    Parse(String),
    /// A value is out of range.
    #[error("{key}: {why}")]
    Invalid {
        /// The offending key, e.g. `watchdog_periods`.
        key: &'static str,
        /// Why it is rejected.
        why: String,
    },
}

impl ConfigError {
    /// An out-of-range value.
    pub fn invalid(key: &'static str, why: impl Into<String>) -> Self {
        ConfigError::Invalid {
            key,
            why: why.into(),
        }
    }
}

/// A process's validated configuration.
pub trait ServiceConfig: Sized {
    /// The serde form of the `params` table (`#[serde(deny_unknown_fields)]`).
    type Raw: DeserializeOwned;

    /// Validates the raw form, with the run's environment (mode, mission, rates) at hand.
    fn validate(raw: Self::Raw, env: &NodeEnv) -> Result<Self, ConfigError>;

    /// Parses and validates `env.params`.
    fn from_env(env: &NodeEnv) -> Result<Self, ConfigError> {
        let raw: Self::Raw = serde_json::from_value(env.params.clone())
            .map_err(|e| ConfigError::Parse(e.to_string()))?;
        Self::validate(raw, env)
    }
}

/// Refuses a lockstep run for a service that runs in real time only (`why` says why).
pub fn real_time_only(env: &NodeEnv, why: &'static str) -> Result<(), ConfigError> {
    if env.lockstep {
        Err(ConfigError::invalid("lockstep", why))
    } else {
        Ok(())
    }
}

/// Checks a duration in milliseconds is in `1..=60000` and converts it.
pub fn millis(key: &'static str, ms: u64) -> Result<Duration, ConfigError> {
    if (1..=60_000).contains(&ms) {
        Ok(Duration::from_millis(ms))
    } else {
        Err(ConfigError::invalid(
            key,
            format!("{ms} must be in 1..=60000 ms"),
        ))
    }
}

/// Checks `x` is finite and > 0.
pub fn positive(key: &'static str, x: f64) -> Result<f64, ConfigError> {
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err(ConfigError::invalid(
            key,
            format!("{x} must be a finite number > 0"),
        ))
    }
}

/// Checks `x` is finite and ≥ 0.
pub fn non_negative(key: &'static str, x: f64) -> Result<f64, ConfigError> {
    if x.is_finite() && x >= 0.0 {
        Ok(x)
    } else {
        Err(ConfigError::invalid(
            key,
            format!("{x} must be a finite number >= 0"),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Raw {
        #[serde(default = "three")]
        periods: f64,
    }
    fn three() -> f64 {
        3.0
    }
    struct Cfg {
        periods: f64,
    }
    impl ServiceConfig for Cfg {
        type Raw = Raw;
        fn validate(raw: Raw, _env: &NodeEnv) -> Result<Self, ConfigError> {
            Ok(Cfg {
                periods: positive("periods", raw.periods)?,
            })
        }
    }

    #[test]
    fn parse_validate_and_reject() {
        let mut env = NodeEnv::standalone("t");
        assert_eq!(Cfg::from_env(&env).unwrap().periods, 3.0);
        env.params = serde_json::json!({"periods": 5.0});
        assert_eq!(Cfg::from_env(&env).unwrap().periods, 5.0);
        env.params = serde_json::json!({"periods": -1.0});
        assert!(matches!(
            Cfg::from_env(&env),
            Err(ConfigError::Invalid { key: "periods", .. })
        ));
        env.params = serde_json::json!({"period": 1.0});
        let e = Cfg::from_env(&env).err().unwrap();
        assert!(e.to_string().contains("period"), "{e}");
    }
    #[test]
    fn millis_and_real_time_only_check() {
        assert_eq!(millis("t_ms", 1).unwrap(), Duration::from_millis(1));
        assert_eq!(millis("t_ms", 60_000).unwrap(), Duration::from_secs(60));
        for bad in [0, 60_001] {
            assert!(matches!(
                millis("t_ms", bad),
                Err(ConfigError::Invalid { key: "t_ms", .. })
            ));
        }
        let mut env = NodeEnv::standalone("t");
        assert!(real_time_only(&env, "why").is_ok());
        env.lockstep = true;
        assert!(matches!(
            real_time_only(&env, "why"),
            Err(ConfigError::Invalid {
                key: "lockstep",
                ..
            })
        ));
    }
}
