//! The robot profile: the base's geometry and limits, the laser mounts, the ARCOS conversion
//! factors. The paper's base, the Pioneer P3-DX, is the default and lives in one file,
//! `shared/algo/profiles/p3dx.toml`, compiled in; another profile is read from a TOML file of the
//! same shape. Frames in the file are REP-103 (body frame: x forward, y left).

use serde::Deserialize;
use std::path::Path;

/// The compiled-in profile of the Pioneer P3-DX (`profiles/p3dx.toml`).
pub const P3DX_TOML: &str = include_str!("../profiles/p3dx.toml");

/// Errors reading or validating a robot profile.
#[derive(Debug, thiserror::Error)]
pub enum ProfileError {
    /// The file could not be read.
    #[error("cannot read robot profile {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The TOML did not parse into a profile (unknown keys are rejected).
    #[error("invalid robot profile: {0}")]
    Parse(#[from] toml::de::Error),
    /// A value is out of range.
    #[error("invalid robot profile: {key}: {why}")]
    Invalid {
        /// The offending key.
        key: &'static str,
        /// Why it is rejected.
        why: &'static str,
    },
}

/// A robot profile.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotProfile {
    /// A short name.
    pub name: String,
    /// Geometry and limits of the differential drive base.
    pub base: Base,
    /// The laser scanners, in the order they are merged.
    #[serde(default)]
    pub lasers: Vec<LaserMount>,
    /// ARCOS conversion factors (for the motor bridge).
    pub arcos: ArcosFactors,
}

/// Geometry and limits of a differential drive base.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Base {
    /// Half axle length b (centre to wheel), metres.
    pub half_axle_m: f64,
    /// Bound on each wheel's ground speed, m/s.
    pub wheel_speed_max_m_s: f64,
    /// Bound on each wheel's acceleration, m/s².
    pub wheel_accel_max_m_s2: f64,
    /// Control cycle, Hz.
    pub control_rate_hz: f64,
}

impl Base {
    /// The largest rotation rate in place, `v_max / b`, rad/s.
    pub fn omega_max_rad_s(&self) -> f64 {
        self.wheel_speed_max_m_s / self.half_axle_m
    }
}

/// Where a laser scanner sits on the robot (REP-103 body frame).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LaserMount {
    /// A name (`front`, `rear`).
    pub name: String,
    /// Forward offset, metres.
    pub x_m: f64,
    /// Left offset, metres.
    pub y_m: f64,
    /// Mounting yaw, counter-clockwise, radians (0 = facing forward).
    pub yaw_rad: f64,
    /// Mounted upside down (its angles change sign).
    #[serde(default)]
    pub upside_down: bool,
}

/// ARCOS conversion factors (ARCOS specification §7).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArcosFactors {
    /// mm per XPOS/YPOS unit.
    pub dist_conv_mm_per_unit: f64,
    /// (mm/s) per wheel velocity unit.
    pub vel_conv_mm_s_per_unit: f64,
    /// rad per THPOS unit.
    pub angle_conv_rad_per_unit: f64,
    /// ω = (vR − vL)/2 × diff_conv, 1/mm.
    pub diff_conv_per_mm: f64,
    /// mm/s per VEL2 unit.
    pub vel2_divisor_mm_s: f64,
}

impl RobotProfile {
    /// The Pioneer P3-DX, the paper's base (the default everywhere).
    pub fn p3dx() -> Self {
        Self::from_toml_str(P3DX_TOML).expect("the compiled-in P3-DX profile is valid")
    }

    /// Parses and validates a profile.
    pub fn from_toml_str(s: &str) -> Result<Self, ProfileError> {
        let p: RobotProfile = toml::from_str(s)?;
        p.validate()?;
        Ok(p)
    }

    /// Reads, parses and validates a profile file.
    pub fn from_file(path: &Path) -> Result<Self, ProfileError> {
        let s = std::fs::read_to_string(path).map_err(|source| ProfileError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml_str(&s)
    }

    fn validate(&self) -> Result<(), ProfileError> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        let checks: [(&'static str, f64); 4] = [
            ("base.half_axle_m", self.base.half_axle_m),
            ("base.wheel_speed_max_m_s", self.base.wheel_speed_max_m_s),
            ("base.wheel_accel_max_m_s2", self.base.wheel_accel_max_m_s2),
            ("base.control_rate_hz", self.base.control_rate_hz),
        ];
        for (key, v) in checks {
            if !pos(v) {
                return Err(ProfileError::Invalid {
                    key,
                    why: "must be a finite number > 0",
                });
            }
        }
        for l in &self.lasers {
            if !(l.x_m.is_finite() && l.y_m.is_finite() && l.yaw_rad.is_finite()) {
                return Err(ProfileError::Invalid {
                    key: "lasers",
                    why: "mount pose must be finite",
                });
            }
        }
        Ok(())
    }
}

impl Default for RobotProfile {
    fn default() -> Self {
        Self::p3dx()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn p3dx_loads() {
        let p = RobotProfile::p3dx();
        assert!((p.base.half_axle_m - 1.0 / 5.6).abs() < 1e-4);
        assert_eq!(p.lasers.len(), 2);
    }

    #[test]
    fn unknown_keys_are_rejected() {
        let s = P3DX_TOML.replace("[base]", "[base]\nbogus = 1");
        assert!(matches!(
            RobotProfile::from_toml_str(&s),
            Err(ProfileError::Parse(_))
        ));
    }

    #[test]
    fn non_positive_values_are_rejected() {
        let s = P3DX_TOML.replace("half_axle_m = 0.17857", "half_axle_m = -1.0");
        assert!(matches!(
            RobotProfile::from_toml_str(&s),
            Err(ProfileError::Invalid {
                key: "base.half_axle_m",
                ..
            })
        ));
    }
}
