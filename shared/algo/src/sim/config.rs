//! Configuration of the simulated base: disturbances, measurement noise, encoders, seed.
//!
//! Every type here deserialises with `deny_unknown_fields`; a missing field takes its default,
//! and [`SimConfig::default`] is the paper's setup (Section 8): no disturbance, no measurement
//! noise, the P3-DX half axle, ideal encoders that see none of the disturbance.

use crate::profile::RobotProfile;
use serde::{Deserialize, Serialize};

/// Errors of the simulator: a configuration value out of range or a bad step.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum SimError {
    /// A configuration value is out of range.
    #[error("invalid simulator configuration: {field}: {why}")]
    InvalidConfig {
        /// The offending field (dotted path).
        field: &'static str,
        /// Why it is rejected.
        why: &'static str,
    },
    /// The start pose or the landmark is not finite.
    #[error("the start pose and the landmark must be finite")]
    NonFiniteState,
    /// A commanded velocity is NaN or infinite.
    #[error("commanded velocities must be finite (got v = {v_m_s} m/s, ω = {omega_rad_s} rad/s)")]
    NonFiniteCommand {
        /// The commanded linear velocity, m/s.
        v_m_s: f64,
        /// The commanded angular velocity, rad/s.
        omega_rad_s: f64,
    },
    /// The step length is not a finite number > 0.
    #[error("the step length must be a finite number > 0 s (got {dt_s})")]
    InvalidStep {
        /// The rejected step, seconds.
        dt_s: f64,
    },
}

/// The disturbance signal `d(t)` added to the commanded inputs (paper Section 8.2).
///
/// The value is in the paper's unnamed "units"; it enters the robot as
/// `v = v_cmd + on_v·d`, `ω = ω_cmd + on_omega·d` with the gains of [`DisturbanceInput`]
/// (default 1 m/s and 1 rad/s per unit: the paper's "equal disturbances on the DDR's input
/// velocities"). `d` is evaluated once per integration step, at the step's start, and held
/// constant over the step (zero-order hold). In TOML: `disturbance = { kind = "gaussian",
/// sigma = 0.5 }`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Disturbance {
    /// No disturbance (the paper's ND).
    #[default]
    None,
    /// Zero-mean Gaussian noise (the paper's G), one draw per integration step. Note that a
    /// per-step draw makes the effect depend on the step length (the paper steps at 20 Hz).
    Gaussian {
        /// Standard deviation, units (the paper: 0.5).
        sigma: f64,
    },
    /// Zero-mean uniform noise in `[−half_width, half_width]`, one draw per integration step (the
    /// "uniform noise" of the paper's Section 8.3).
    Uniform {
        /// Half width of the interval, units.
        half_width: f64,
    },
    /// A periodic disturbance `amplitude·sin(2π·frequency_hz·t)` (the paper's P: `0.5 sin 2πt`),
    /// `t` in seconds since the simulation started.
    Periodic {
        /// Amplitude, units (the paper: 0.5).
        amplitude: f64,
        /// Frequency, Hz (the paper: 1).
        frequency_hz: f64,
    },
    /// A constant bias (the paper's C).
    Constant {
        /// The bias, units (the paper: 1).
        bias: f64,
    },
}

/// How the disturbance value enters the two input channels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DisturbanceInput {
    /// Gain on the linear velocity, (m/s) per unit (default 1).
    pub on_v: f64,
    /// Gain on the angular velocity, (rad/s) per unit (default 1).
    pub on_omega: f64,
    /// For the random kinds (Gaussian, uniform): draw v's and ω's disturbance independently
    /// (`true`) or use one draw for both (`false`, the default: "equal disturbances").
    pub independent_draws: bool,
}

impl Default for DisturbanceInput {
    fn default() -> Self {
        Self {
            on_v: 1.0,
            on_omega: 1.0,
            independent_draws: false,
        }
    }
}

/// Measurement noise (the paper's NM): `N(mean, sigma²)` added independently to each of the
/// landmark reading's x and y (metres) and to a measured heading θ (radians).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeasurementNoise {
    /// Mean (a bias), metres for x and y, radians for θ (the paper: 0.1).
    pub mean: f64,
    /// Standard deviation, same units (the paper: 0.1).
    pub sigma: f64,
}

impl MeasurementNoise {
    /// The paper's NM: `N(0.1, 0.1²)`.
    pub const PAPER: MeasurementNoise = MeasurementNoise {
        mean: 0.1,
        sigma: 0.1,
    };
}

/// The wheel encoders and the odometry integrated from them.
///
/// The disturbance `δ = (δv, δω)` of a step is split into a part at the wheels, `at_wheels·δ`,
/// which changes how fast the wheels turn and therefore is counted by the encoders, and a part
/// between wheel and ground, `(1 − at_wheels)·δ` (slip, bumps), which moves the robot but not the
/// wheels. The wheels turn at the ground speeds of `(v_cmd + at_wheels·δv, ω_cmd +
/// at_wheels·δω)`; the robot moves with `(v_cmd + δv, ω_cmd + δω)`. The encoders accumulate each
/// wheel's travel, quantised to whole ticks when `ticks_per_m` is set, and the odometry
/// integrates the tick increments exactly (one arc per simulator step) with the true half axle.
///
/// `at_wheels = 0` (the default) is the paper's "numerical simulation of odometry": dead
/// reckoning of the commanded inputs, blind to the disturbance. `at_wheels = 1` with no
/// quantisation gives odometry equal to the truth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EncoderModel {
    /// Fraction of the disturbance at the wheels, in `[0, 1]`.
    pub at_wheels: f64,
    /// Encoder resolution, ticks per metre of wheel travel; `None` = no quantisation. (The P3-DX
    /// reports positions in units of about 0.485 mm, i.e. about 2062 ticks/m.)
    pub ticks_per_m: Option<f64>,
}

impl Default for EncoderModel {
    fn default() -> Self {
        Self {
            at_wheels: 0.0,
            ticks_per_m: None,
        }
    }
}

/// The simulated base.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// Half axle length b, metres (default: the P3-DX profile's).
    pub half_axle_m: f64,
    /// The disturbance on the inputs.
    pub disturbance: Disturbance,
    /// How the disturbance enters v and ω.
    pub disturbance_input: DisturbanceInput,
    /// Measurement noise on readings and headings; `None` = noiseless.
    pub measurement_noise: Option<MeasurementNoise>,
    /// The encoders and odometry.
    pub encoder: EncoderModel,
    /// Seed of the random streams (disturbance: ChaCha8 stream 0, measurement noise: stream 1).
    pub seed: u64,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            half_axle_m: RobotProfile::p3dx().base.half_axle_m,
            disturbance: Disturbance::None,
            disturbance_input: DisturbanceInput::default(),
            measurement_noise: None,
            encoder: EncoderModel::default(),
            seed: 0,
        }
    }
}

impl SimConfig {
    /// Checks every value's range.
    pub fn validate(&self) -> Result<(), SimError> {
        let bad = |field, why| Err(SimError::InvalidConfig { field, why });
        let finite = "must be finite";
        let non_neg = "must be a finite number >= 0";
        if !(self.half_axle_m.is_finite() && self.half_axle_m > 0.0) {
            return bad("half_axle_m", "must be a finite number > 0");
        }
        match self.disturbance {
            Disturbance::None => {}
            Disturbance::Gaussian { sigma } => {
                if !(sigma.is_finite() && sigma >= 0.0) {
                    return bad("disturbance.sigma", non_neg);
                }
            }
            Disturbance::Uniform { half_width } => {
                if !(half_width.is_finite() && half_width >= 0.0) {
                    return bad("disturbance.half_width", non_neg);
                }
            }
            Disturbance::Periodic {
                amplitude,
                frequency_hz,
            } => {
                if !amplitude.is_finite() {
                    return bad("disturbance.amplitude", finite);
                }
                if !(frequency_hz.is_finite() && frequency_hz >= 0.0) {
                    return bad("disturbance.frequency_hz", non_neg);
                }
            }
            Disturbance::Constant { bias } => {
                if !bias.is_finite() {
                    return bad("disturbance.bias", finite);
                }
            }
        }
        if !self.disturbance_input.on_v.is_finite() {
            return bad("disturbance_input.on_v", finite);
        }
        if !self.disturbance_input.on_omega.is_finite() {
            return bad("disturbance_input.on_omega", finite);
        }
        if let Some(nm) = self.measurement_noise {
            if !nm.mean.is_finite() {
                return bad("measurement_noise.mean", finite);
            }
            if !(nm.sigma.is_finite() && nm.sigma >= 0.0) {
                return bad("measurement_noise.sigma", non_neg);
            }
        }
        let f = self.encoder.at_wheels;
        if !(f.is_finite() && (0.0..=1.0).contains(&f)) {
            return bad("encoder.at_wheels", "must be in [0, 1]");
        }
        if let Some(k) = self.encoder.ticks_per_m
            && !(k.is_finite() && k > 0.0)
        {
            return bad("encoder.ticks_per_m", "must be a finite number > 0");
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid_and_noiseless() {
        let c = SimConfig::default();
        c.validate().unwrap();
        assert_eq!(c.disturbance, Disturbance::None);
        assert!(c.measurement_noise.is_none());
        assert!((c.half_axle_m - RobotProfile::p3dx().base.half_axle_m).abs() < 1e-15);
    }

    #[test]
    fn toml_round_trip_and_partial() {
        let c: SimConfig = toml::from_str(
            "seed = 7\ndisturbance = { kind = \"periodic\", amplitude = 0.5, frequency_hz = 1.0 }\n\
             measurement_noise = { mean = 0.1, sigma = 0.1 }\n[encoder]\nat_wheels = 0.5\n",
        )
        .unwrap();
        assert_eq!(c.seed, 7);
        assert_eq!(
            c.disturbance,
            Disturbance::Periodic {
                amplitude: 0.5,
                frequency_hz: 1.0
            }
        );
        assert_eq!(c.measurement_noise, Some(MeasurementNoise::PAPER));
        assert_eq!(c.encoder.at_wheels, 0.5);
        assert_eq!(c.encoder.ticks_per_m, None);
        c.validate().unwrap();
        let back: SimConfig = toml::from_str(&toml::to_string(&c).unwrap()).unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn json_disturbance_kinds() {
        let d: Disturbance = serde_json::from_str(r#"{"kind":"gaussian","sigma":0.5}"#).unwrap();
        assert_eq!(d, Disturbance::Gaussian { sigma: 0.5 });
        let d: Disturbance = serde_json::from_str(r#"{"kind":"none"}"#).unwrap();
        assert_eq!(d, Disturbance::None);
        let d: Disturbance = serde_json::from_str(r#"{"kind":"constant","bias":1}"#).unwrap();
        assert_eq!(d, Disturbance::Constant { bias: 1.0 });
    }

    #[test]
    fn unknown_fields_are_rejected() {
        assert!(toml::from_str::<SimConfig>("bogus = 1").is_err());
        assert!(toml::from_str::<SimConfig>("[encoder]\nat_wheel = 1.0").is_err());
        assert!(
            serde_json::from_str::<Disturbance>(r#"{"kind":"gaussian","sigma":0.5,"mu":0}"#)
                .is_err()
        );
        assert!(serde_json::from_str::<Disturbance>(r#"{"kind":"brownian"}"#).is_err());
    }

    #[test]
    fn out_of_range_values_are_rejected() {
        let field = |c: SimConfig| match c.validate() {
            Err(SimError::InvalidConfig { field, .. }) => field,
            other => panic!("expected an error, got {other:?}"),
        };
        let base = SimConfig::default();
        assert_eq!(
            field(SimConfig {
                half_axle_m: 0.0,
                ..base
            }),
            "half_axle_m"
        );
        assert_eq!(
            field(SimConfig {
                disturbance: Disturbance::Gaussian { sigma: -1.0 },
                ..base
            }),
            "disturbance.sigma"
        );
        assert_eq!(
            field(SimConfig {
                disturbance: Disturbance::Constant { bias: f64::NAN },
                ..base
            }),
            "disturbance.bias"
        );
        assert_eq!(
            field(SimConfig {
                measurement_noise: Some(MeasurementNoise {
                    mean: 0.0,
                    sigma: f64::INFINITY
                }),
                ..base
            }),
            "measurement_noise.sigma"
        );
        assert_eq!(
            field(SimConfig {
                encoder: EncoderModel {
                    at_wheels: 1.5,
                    ticks_per_m: None
                },
                ..base
            }),
            "encoder.at_wheels"
        );
        assert_eq!(
            field(SimConfig {
                encoder: EncoderModel {
                    at_wheels: 0.0,
                    ticks_per_m: Some(0.0)
                },
                ..base
            }),
            "encoder.ticks_per_m"
        );
    }
}
