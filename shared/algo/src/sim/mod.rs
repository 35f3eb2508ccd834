//! Simulator core: exact DDR kinematics, the paper's disturbances, encoder odometry (issue 3 §3).
//!
//! A [`Simulator`] holds the ground-truth [`Pose`] of the robot (paper world frame), the landmark,
//! the simulated encoders and two seeded random streams. Each [`Simulator::step`] takes commanded
//! `(v, ω)` and a step length, adds the configured [`Disturbance`] (sampled once at the step's
//! start and held over the step) and integrates the arc **exactly** with
//! [`geometry::integrate`](crate::geometry::integrate): with piecewise-constant inputs there is no
//! integration error at all.
//!
//! # Units and models
//! - Disturbance: `v = v_cmd + on_v·d`, `ω = ω_cmd + on_omega·d` (see [`Disturbance`],
//!   [`DisturbanceInput`]); the paper does not say how its units enter its integrator, so the
//!   gains are explicit (default 1 m/s and 1 rad/s per unit).
//! - Measurement noise NM ([`MeasurementNoise`]): added by [`Simulator::reading`] to x and y
//!   (metres) and by [`Simulator::measure_heading`] to θ (radians).
//! - Encoders ([`EncoderModel`]): the share of the disturbance at the wheels is counted, the
//!   share between wheel and ground is not; optional tick quantisation; odometry integrated
//!   exactly per step from the tick increments.
//!
//! # Randomness
//! ChaCha8 seeded with [`SimConfig::seed`]: stream 0 for the disturbance, stream 1 for the
//! measurement noise, so enabling one never changes the other's draws. The same configuration
//! and the same calls give a bit-identical run. `step` does not allocate.

mod config;

pub use config::{
    Disturbance, DisturbanceInput, EncoderModel, MeasurementNoise, SimConfig, SimError,
};

use crate::geometry::{Pose, Reduced, World, body_from_wheels, integrate, wheels_from_body};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use std::f64::consts::TAU;

/// ChaCha stream of the disturbance draws.
const DISTURBANCE_STREAM: u64 = 0;
/// ChaCha stream of the measurement-noise draws.
const NOISE_STREAM: u64 = 1;

/// The simulated differential drive base and its landmark.
#[derive(Debug, Clone)]
pub struct Simulator {
    cfg: SimConfig,
    pose: Pose,
    landmark: World,
    t_s: f64,
    steps: u64,
    applied: (f64, f64),
    disturbance_rng: ChaCha8Rng,
    noise_rng: ChaCha8Rng,
    odometry: Pose,
    /// True travel of the (left, right) wheel surfaces since the start, metres.
    wheel_travel_m: (f64, f64),
    /// Encoder counts (left, right) when quantised.
    ticks: (i64, i64),
}

impl Simulator {
    /// A simulator at `start` (paper world frame; usually [`Pose::START`]) with the landmark at
    /// `landmark` (world frame). Fails if the configuration is out of range or the state is not
    /// finite.
    pub fn new(cfg: SimConfig, start: Pose, landmark: World) -> Result<Self, SimError> {
        cfg.validate()?;
        let finite = [
            start.x_m,
            start.y_m,
            start.theta_rad,
            landmark.x_m,
            landmark.y_m,
        ]
        .iter()
        .all(|v| v.is_finite());
        if !finite {
            return Err(SimError::NonFiniteState);
        }
        let mut disturbance_rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        disturbance_rng.set_stream(DISTURBANCE_STREAM);
        let mut noise_rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        noise_rng.set_stream(NOISE_STREAM);
        Ok(Self {
            cfg,
            pose: start,
            landmark,
            t_s: 0.0,
            steps: 0,
            applied: (0.0, 0.0),
            disturbance_rng,
            noise_rng,
            odometry: start,
            wheel_travel_m: (0.0, 0.0),
            ticks: (0, 0),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &SimConfig {
        &self.cfg
    }

    /// Advances the simulation by `dt_s` seconds with the commanded velocities (m/s, rad/s CCW)
    /// plus the disturbance, both held constant over the step, integrated exactly. Also advances
    /// the encoders and the odometry. Fails (and changes nothing) on non-finite commands or a step
    /// that is not a finite number > 0.
    pub fn step(
        &mut self,
        v_cmd_m_s: f64,
        omega_cmd_rad_s: f64,
        dt_s: f64,
    ) -> Result<(), SimError> {
        if !(v_cmd_m_s.is_finite() && omega_cmd_rad_s.is_finite()) {
            return Err(SimError::NonFiniteCommand {
                v_m_s: v_cmd_m_s,
                omega_rad_s: omega_cmd_rad_s,
            });
        }
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(SimError::InvalidStep { dt_s });
        }
        let (dv, dw) = self.draw_disturbance();
        let v = v_cmd_m_s + dv;
        let w = omega_cmd_rad_s + dw;
        self.pose = integrate(&self.pose, v, w, dt_s);
        self.applied = (v, w);

        // Encoders: the wheels turn with the commanded inputs plus the wheel share of δ.
        let f = self.cfg.encoder.at_wheels;
        let b = self.cfg.half_axle_m;
        let (vl, vr) = wheels_from_body(v_cmd_m_s + f * dv, omega_cmd_rad_s + f * dw, b);
        let travel = (
            self.wheel_travel_m.0 + vl * dt_s,
            self.wheel_travel_m.1 + vr * dt_s,
        );
        let (dl, dr) = match self.cfg.encoder.ticks_per_m {
            None => (vl * dt_s, vr * dt_s),
            Some(k) => {
                let ticks = ((travel.0 * k).floor() as i64, (travel.1 * k).floor() as i64);
                let d = (
                    (ticks.0 - self.ticks.0) as f64 / k,
                    (ticks.1 - self.ticks.1) as f64 / k,
                );
                self.ticks = ticks;
                d
            }
        };
        self.wheel_travel_m = travel;
        let (ds, dth) = body_from_wheels(dl, dr, b);
        self.odometry = integrate(&self.odometry, ds, dth, 1.0);

        self.steps += 1;
        self.t_s += dt_s;
        Ok(())
    }

    /// The disturbance `(δv, δω)` of the step starting now (m/s, rad/s), already scaled.
    fn draw_disturbance(&mut self) -> (f64, f64) {
        let input = self.cfg.disturbance_input;
        let (dv, dw) = match self.cfg.disturbance {
            Disturbance::None => (0.0, 0.0),
            Disturbance::Constant { bias } => (bias, bias),
            Disturbance::Periodic {
                amplitude,
                frequency_hz,
            } => {
                let d = amplitude * (TAU * frequency_hz * self.t_s).sin();
                (d, d)
            }
            Disturbance::Gaussian { sigma } => {
                let a = sigma * self.disturbance_rng.sample::<f64, _>(StandardNormal);
                if input.independent_draws {
                    (
                        a,
                        sigma * self.disturbance_rng.sample::<f64, _>(StandardNormal),
                    )
                } else {
                    (a, a)
                }
            }
            Disturbance::Uniform { half_width } => {
                let mut u = || half_width * (2.0 * self.disturbance_rng.random::<f64>() - 1.0);
                let a = u();
                if input.independent_draws {
                    (a, u())
                } else {
                    (a, a)
                }
            }
        };
        (input.on_v * dv, input.on_omega * dw)
    }

    /// The ground-truth pose (paper world frame).
    pub fn pose(&self) -> Pose {
        self.pose
    }

    /// Simulated time since the start, seconds (the sum of the step lengths).
    pub fn time_s(&self) -> f64 {
        self.t_s
    }

    /// Number of steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The landmark (paper world frame).
    pub fn landmark(&self) -> World {
        self.landmark
    }

    /// The landmark seen from the true pose (Eq. 3), plus NM noise on x and y when configured
    /// (two draws from the measurement-noise stream).
    pub fn reading(&mut self) -> Reduced {
        let mut r = self.true_reading();
        if let Some(nm) = self.cfg.measurement_noise {
            r.x_m += nm.mean + nm.sigma * self.noise_rng.sample::<f64, _>(StandardNormal);
            r.y_m += nm.mean + nm.sigma * self.noise_rng.sample::<f64, _>(StandardNormal);
        }
        r
    }

    /// The landmark seen from the true pose, without noise.
    pub fn true_reading(&self) -> Reduced {
        crate::geometry::world_to_reduced(&self.pose, self.landmark)
    }

    /// A heading (radians) as the controller would measure it: plus NM noise when configured (one
    /// draw from the measurement-noise stream), unchanged otherwise.
    pub fn measure_heading(&mut self, theta_hat_rad: f64) -> f64 {
        match self.cfg.measurement_noise {
            Some(nm) => {
                theta_hat_rad + nm.mean + nm.sigma * self.noise_rng.sample::<f64, _>(StandardNormal)
            }
            None => theta_hat_rad,
        }
    }

    /// The wheel-encoder odometry (paper world frame, starting at the start pose).
    pub fn odometry(&self) -> Pose {
        self.odometry
    }

    /// The encoder counts `(left, right)` since the start (0 when quantisation is off).
    pub fn encoder_ticks(&self) -> (i64, i64) {
        self.ticks
    }

    /// The true travel of the `(left, right)` wheel surfaces since the start, metres (what the
    /// encoders would count with infinite resolution).
    pub fn wheel_travel_m(&self) -> (f64, f64) {
        self.wheel_travel_m
    }

    /// The inputs `(v, ω)` the robot actually moved with in the last step (commanded plus
    /// disturbance), m/s and rad/s; `(0, 0)` before the first step.
    pub fn applied(&self) -> (f64, f64) {
        self.applied
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::world_to_reduced;
    use std::f64::consts::{FRAC_PI_2, PI};

    fn sim(cfg: SimConfig) -> Simulator {
        Simulator::new(cfg, Pose::START, World::new(1.0, 2.0)).unwrap()
    }

    fn with(d: Disturbance) -> SimConfig {
        SimConfig {
            disturbance: d,
            seed: 42,
            ..SimConfig::default()
        }
    }

    #[test]
    fn circle_of_known_radius() {
        // v = 0.5 m/s, ω = 0.25 rad/s: radius 2 m, centre 2 m to the start's left, i.e. at
        // world (−2, 0). After t the pose is (−2 + 2 cos ωt, 2 sin ωt, π/2 + ωt).
        let mut s = sim(SimConfig::default());
        let (v, w, dt) = (0.5, 0.25, 0.05);
        for k in 1..=400 {
            s.step(v, w, dt).unwrap();
            let t = k as f64 * dt;
            let q = s.pose();
            assert!(
                (q.x_m - (-2.0 + 2.0 * (w * t).cos())).abs() < 1e-12,
                "k={k}"
            );
            assert!((q.y_m - 2.0 * (w * t).sin()).abs() < 1e-12, "k={k}");
            assert!((q.theta_rad - (FRAC_PI_2 + w * t)).abs() < 1e-12);
            let r = ((q.x_m + 2.0).powi(2) + q.y_m.powi(2)).sqrt();
            assert!((r - 2.0).abs() < 1e-12);
        }
        assert!((s.time_s() - 20.0).abs() < 1e-12);
        assert_eq!(s.steps(), 400);
    }

    #[test]
    fn straight_line_and_rotation_in_place() {
        let mut s = sim(SimConfig::default());
        for _ in 0..20 {
            s.step(0.3, 0.0, 0.1).unwrap();
        }
        let q = s.pose();
        assert!(q.x_m.abs() < 1e-15 && (q.y_m - 0.6).abs() < 1e-12);
        assert_eq!(q.theta_rad, FRAC_PI_2);
        for _ in 0..10 {
            s.step(0.0, -PI / 2.0, 0.1).unwrap(); // a quarter turn clockwise in 1 s
        }
        let q = s.pose();
        assert!(q.x_m.abs() < 1e-15 && (q.y_m - 0.6).abs() < 1e-12);
        assert!(q.theta_rad.abs() < 1e-12);
        // Facing +x_W now: the landmark at (1, 2) is 1.4 m ahead and 1 m to the left.
        let r = s.true_reading();
        assert!((r.y_m - 1.0).abs() < 1e-12 && (r.x_m - (-1.4)).abs() < 1e-12);
    }

    #[test]
    fn constant_bias_is_added_to_both_inputs() {
        let mut s = sim(SimConfig {
            disturbance_input: DisturbanceInput {
                on_v: 0.5,
                on_omega: 2.0,
                independent_draws: false,
            },
            ..with(Disturbance::Constant { bias: 0.2 })
        });
        s.step(1.0, 0.0, 0.05).unwrap();
        assert_eq!(s.applied(), (1.0 + 0.5 * 0.2, 2.0 * 0.2));
        // Closed form: an arc of v = 1.1, ω = 0.4 for 0.05 s from the start.
        let q = s.pose();
        let e = integrate(&Pose::START, 1.1, 0.4, 0.05);
        assert_eq!((q.x_m, q.y_m, q.theta_rad), (e.x_m, e.y_m, e.theta_rad));
    }

    #[test]
    fn periodic_value_at_known_times() {
        // 0.5 sin(2π·1·t), sampled at the start of each 0.05 s step.
        let mut s = sim(with(Disturbance::Periodic {
            amplitude: 0.5,
            frequency_hz: 1.0,
        }));
        for k in 0..40 {
            let t = k as f64 * 0.05;
            s.step(0.0, 0.0, 0.05).unwrap();
            let expected = 0.5 * (TAU * t).sin();
            let (v, w) = s.applied();
            assert!((v - expected).abs() < 1e-12 && (w - expected).abs() < 1e-12);
        }
        // t = 0.25 s (k = 5) is the peak.
        let mut s = sim(with(Disturbance::Periodic {
            amplitude: 0.5,
            frequency_hz: 1.0,
        }));
        for _ in 0..6 {
            s.step(0.0, 0.0, 0.05).unwrap();
        }
        assert!((s.applied().0 - 0.5).abs() < 1e-12);
    }

    fn mean_sd(xs: &[f64]) -> (f64, f64) {
        let n = xs.len() as f64;
        let m = xs.iter().sum::<f64>() / n;
        let var = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0);
        (m, var.sqrt())
    }

    #[test]
    fn gaussian_statistics() {
        let n = 20_000;
        let mut s = sim(with(Disturbance::Gaussian { sigma: 0.5 }));
        let mut dv = Vec::with_capacity(n);
        for _ in 0..n {
            s.step(1.0, 0.0, 0.05).unwrap();
            let (v, w) = s.applied();
            assert!(
                (v - 1.0 - w).abs() < 1e-15,
                "shared draws: the same δ on v and ω"
            );
            dv.push(w);
        }
        let (m, sd) = mean_sd(&dv);
        // Standard error of the mean 0.5/√20000 ≈ 0.0035; of σ ≈ 0.0025.
        assert!(m.abs() < 0.015, "mean {m}");
        assert!((sd - 0.5).abs() < 0.012, "sd {sd}");

        let mut s = sim(SimConfig {
            disturbance_input: DisturbanceInput {
                independent_draws: true,
                ..DisturbanceInput::default()
            },
            ..with(Disturbance::Gaussian { sigma: 0.5 })
        });
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for _ in 0..n {
            s.step(0.0, 0.0, 0.05).unwrap();
            a.push(s.applied().0);
            b.push(s.applied().1);
        }
        let (ma, sa) = mean_sd(&a);
        let (mb, sb) = mean_sd(&b);
        let corr = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (x - ma) * (y - mb))
            .sum::<f64>()
            / ((n - 1) as f64 * sa * sb);
        assert!(
            corr.abs() < 0.05,
            "independent draws are uncorrelated: {corr}"
        );
        assert!((sa - 0.5).abs() < 0.012 && (sb - 0.5).abs() < 0.012);
    }

    #[test]
    fn uniform_statistics() {
        let n = 20_000;
        let mut s = sim(with(Disturbance::Uniform { half_width: 0.3 }));
        let mut d = Vec::with_capacity(n);
        for _ in 0..n {
            s.step(0.0, 0.0, 0.05).unwrap();
            d.push(s.applied().0);
        }
        assert!(d.iter().all(|x| x.abs() <= 0.3));
        let (m, sd) = mean_sd(&d);
        assert!(m.abs() < 0.01, "mean {m}");
        assert!((sd - 0.3 / 3f64.sqrt()).abs() < 0.005, "sd {sd}");
    }

    #[test]
    fn measurement_noise_statistics() {
        let mut s = sim(SimConfig {
            measurement_noise: Some(MeasurementNoise::PAPER),
            ..SimConfig::default()
        });
        let truth = s.true_reading();
        let n = 20_000;
        let (mut ex, mut ey, mut et) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..n {
            let r = s.reading();
            ex.push(r.x_m - truth.x_m);
            ey.push(r.y_m - truth.y_m);
            et.push(s.measure_heading(1.0) - 1.0);
        }
        for e in [&ex, &ey, &et] {
            let (m, sd) = mean_sd(e);
            assert!((m - 0.1).abs() < 0.004, "mean {m}");
            assert!((sd - 0.1).abs() < 0.003, "sd {sd}");
        }
        // Without NM: identity.
        let mut s = sim(SimConfig::default());
        assert_eq!(s.measure_heading(0.7), 0.7);
        assert_eq!(s.reading(), s.true_reading());
    }

    fn run(cfg: SimConfig, noisy_readings: bool) -> Vec<(Pose, Pose, Reduced)> {
        let mut s = sim(cfg);
        (0..300)
            .map(|k| {
                s.step(0.5, (k as f64 * 0.1).sin(), 0.05).unwrap();
                let r = if noisy_readings {
                    s.reading()
                } else {
                    s.true_reading()
                };
                (s.pose(), s.odometry(), r)
            })
            .collect()
    }

    #[test]
    fn same_seed_is_bit_identical() {
        let cfg = SimConfig {
            measurement_noise: Some(MeasurementNoise::PAPER),
            encoder: EncoderModel {
                at_wheels: 0.3,
                ticks_per_m: Some(2000.0),
            },
            ..with(Disturbance::Gaussian { sigma: 0.5 })
        };
        let a = run(cfg, true);
        let b = run(cfg, true);
        assert_eq!(a, b);
        let c = run(SimConfig { seed: 43, ..cfg }, true);
        assert_ne!(a, c);
    }

    #[test]
    fn streams_are_independent() {
        // Enabling NM does not change the disturbance draws (the true trajectory).
        let cfg = with(Disturbance::Gaussian { sigma: 0.5 });
        let quiet = run(cfg, true);
        let noisy = run(
            SimConfig {
                measurement_noise: Some(MeasurementNoise::PAPER),
                ..cfg
            },
            true,
        );
        for (q, n) in quiet.iter().zip(&noisy) {
            assert_eq!(q.0, n.0);
        }
        assert_ne!(quiet.last().unwrap().2, noisy.last().unwrap().2);
        // And enabling a disturbance does not change the NM draws.
        let nm = |d| {
            let mut s = sim(SimConfig {
                measurement_noise: Some(MeasurementNoise::PAPER),
                ..with(d)
            });
            (0..50)
                .map(|_| {
                    s.step(0.0, 0.0, 0.05).unwrap();
                    let r = s.reading();
                    let t = s.true_reading();
                    (r.x_m - t.x_m, r.y_m - t.y_m)
                })
                .collect::<Vec<_>>()
        };
        let a = nm(Disturbance::None);
        let b = nm(Disturbance::Gaussian { sigma: 0.5 });
        for (x, y) in a.iter().zip(&b) {
            assert!((x.0 - y.0).abs() < 1e-12 && (x.1 - y.1).abs() < 1e-12);
        }
    }

    #[test]
    fn odometry_is_truth_when_the_disturbance_is_at_the_wheels() {
        let cfg = SimConfig {
            encoder: EncoderModel {
                at_wheels: 1.0,
                ticks_per_m: None,
            },
            ..with(Disturbance::Gaussian { sigma: 0.5 })
        };
        for (truth, odom, _) in run(cfg, false) {
            assert!((truth.x_m - odom.x_m).abs() < 1e-12);
            assert!((truth.y_m - odom.y_m).abs() < 1e-12);
            assert!((truth.theta_rad - odom.theta_rad).abs() < 1e-12);
        }
    }

    #[test]
    fn odometry_is_blind_to_ground_disturbance() {
        // All at the ground: odometry integrates the commands exactly, the truth drifts away.
        let cfg = with(Disturbance::Constant { bias: 0.1 });
        let mut s = sim(cfg);
        let mut dead_reckoning = Pose::START;
        for _ in 0..100 {
            s.step(0.5, 0.0, 0.05).unwrap();
            dead_reckoning = integrate(&dead_reckoning, 0.5, 0.0, 0.05);
        }
        let (t, o) = (s.pose(), s.odometry());
        assert!((o.x_m - dead_reckoning.x_m).abs() < 1e-12);
        assert!((o.y_m - dead_reckoning.y_m).abs() < 1e-12);
        assert!((o.theta_rad - FRAC_PI_2).abs() < 1e-12);
        assert!(
            (t.theta_rad - (FRAC_PI_2 + 0.5)).abs() < 1e-12,
            "ω bias 0.1 for 5 s"
        );
        assert!(((t.x_m - o.x_m).powi(2) + (t.y_m - o.y_m).powi(2)).sqrt() > 0.1);
        // Half at the wheels: odometry sees half the heading drift.
        let mut s = sim(SimConfig {
            encoder: EncoderModel {
                at_wheels: 0.5,
                ticks_per_m: None,
            },
            ..cfg
        });
        for _ in 0..100 {
            s.step(0.5, 0.0, 0.05).unwrap();
        }
        assert!((s.odometry().theta_rad - (FRAC_PI_2 + 0.25)).abs() < 1e-12);
    }

    #[test]
    fn quantised_encoders() {
        let k = 1000.0; // 1 mm ticks
        let mut s = sim(SimConfig {
            encoder: EncoderModel {
                at_wheels: 1.0,
                ticks_per_m: Some(k),
            },
            ..SimConfig::default()
        });
        // 0.33 m/s for 0.05 s = 16.5 mm per step; after 10 steps 165 mm = 165 ticks.
        for _ in 0..10 {
            s.step(0.33, 0.0, 0.05).unwrap();
        }
        let (l, r) = s.encoder_ticks();
        assert_eq!(l, r);
        assert!((164..=165).contains(&l), "{l}");
        let travel = s.wheel_travel_m();
        assert_eq!(l, (travel.0 * k).floor() as i64);
        // Odometry is within one tick of the truth, and on the tick grid.
        let e = s.odometry().y_m - s.pose().y_m;
        assert!(e <= 0.0 && e > -1.0 / k, "{e}");
        assert!((s.odometry().y_m * k - (s.odometry().y_m * k).round()).abs() < 1e-9);
        // Reverse: ticks count down.
        for _ in 0..20 {
            s.step(-0.33, 0.0, 0.05).unwrap();
        }
        assert!(s.encoder_ticks().0 <= -164 && s.encoder_ticks().0 >= -166);
    }

    #[test]
    fn bad_input_is_an_error_and_changes_nothing() {
        let mut s = sim(SimConfig::default());
        s.step(0.1, 0.1, 0.05).unwrap();
        let before = s.pose();
        assert!(matches!(
            s.step(f64::NAN, 0.0, 0.05),
            Err(SimError::NonFiniteCommand { .. })
        ));
        assert!(matches!(
            s.step(0.0, f64::INFINITY, 0.05),
            Err(SimError::NonFiniteCommand { .. })
        ));
        assert!(matches!(
            s.step(0.0, 0.0, 0.0),
            Err(SimError::InvalidStep { .. })
        ));
        assert!(matches!(
            s.step(0.0, 0.0, -1.0),
            Err(SimError::InvalidStep { .. })
        ));
        assert!(matches!(
            s.step(0.0, 0.0, f64::NAN),
            Err(SimError::InvalidStep { .. })
        ));
        assert_eq!(s.pose(), before);
        assert_eq!(s.steps(), 1);
        assert!(matches!(
            Simulator::new(SimConfig::default(), Pose::START, World::new(f64::NAN, 0.0)),
            Err(SimError::NonFiniteState)
        ));
        assert!(matches!(
            Simulator::new(
                SimConfig {
                    half_axle_m: -1.0,
                    ..SimConfig::default()
                },
                Pose::START,
                World::new(1.0, 0.0)
            ),
            Err(SimError::InvalidConfig { .. })
        ));
    }

    #[test]
    fn first_reading_is_the_landmark_world_position() {
        let s = sim(SimConfig::default());
        let r = s.true_reading();
        assert_eq!(r, world_to_reduced(&Pose::START, s.landmark()));
        assert!((r.x_m - 1.0).abs() < 1e-15 && (r.y_m - 2.0).abs() < 1e-15);
    }
}
