//! `estimator-noise` — heading estimation under real laser noise (issue 8 §2): the paper's
//! geometric method (Section 6.1), the odometry, the fused estimator
//! ([`lodestar_algo::estimator::FusedEstimator`]) and the sliding-window estimator
//! ([`lodestar_algo::estimator::WindowEstimator`]) side by side, on the same runs.
//!
//! # Setup
//! - Three open-loop drives from `q₀ = (0, 0, π/2)` at 10 Hz (one URG-04LX sweep per step, the
//!   inputs held per step, exact arcs), each with the landmark placed so that it passes abeam
//!   ([`Scenario`]): a straight drive past the landmark, Section 9's rotation–line–rotation, and
//!   a full spin in place.
//! - Disturbances: none (ND), and the paper's G, P, C on the inputs with Table 1's calibrated
//!   gains ([`crate::table1::DisturbanceKind::calibrated`]).
//! - Odometry: the simulator's encoders with `at_wheels = 0`, i.e. dead reckoning of the commands
//!   (the paper's "numerical simulation of odometry"): blind to the disturbance, exact without.
//! - Readings ([`ReadingSource`]): **detector** — the two-URG-04LX rig of the P3-DX profile
//!   (datasheet noise, 1 % dropouts) ray-casting a 0.2 m cylinder, each sweep taken as
//!   instantaneous (no motion skew), then the detector's circle-fit centre; a lost detection is
//!   a lost reading. **gaussian** — the true reading plus independent `N(0, σ(ρ)²)` on x and y with
//!   the URG's datasheet σ (`max(10 mm, 1 % ρ)/3`, [`NoiseModel::DATASHEET`]): the raw beam noise,
//!   not averaged by a fit. **detector-skewed** — the detector on sweeps taken while moving.
//!   **detector-other-side** — the detector with the landmark mirrored across each drive's line
//!   ([`Scenario::landmark_other_side`]), a check on the geometry's influence.
//! - The fused estimator runs with [`fused_config`] (reading σ from the detector's measured centre
//!   error, odometry σ from G's disturbance at 10 Hz), the same for every column; the window
//!   estimator with [`window_config`] (the same σ's, the odometry's distance σ likewise from G),
//!   fed the odometry's whole pose.
//! - `ε_θ = θ̂ − θ` at every step; per trial its RMS over the run and its final value; the table
//!   gives `√(mean of the trials' MSE)` and the mean `|ε_θ(end)|` over `--trials` trials, then
//!   each fusing estimator's RMS ÷ the paper's. All four estimators see the same readings and
//!   odometry in a trial.

use crate::plot::{self, LineChart, Series};
use crate::table::{Table, fmt_num};
use crate::table1::DisturbanceKind;
use crate::{
    ExperimentError, ExperimentName, Outcome, Progress, RunOptions, Session, files_json, num,
    trial_seeds,
};
use lodestar_algo::detector::{Detector, DetectorConfig};
use lodestar_algo::estimator::{
    FusedConfig, FusedEstimator, GeometricEstimator, OdometryHeading, WindowConfig, WindowEstimator,
};
use lodestar_algo::geometry::{Pose, Reduced, World};
use lodestar_algo::laser::urg::Motion;
use lodestar_algo::laser::{Cylinder, LaserRig, NoiseModel, Scan, Scene, UrgConfig};
use lodestar_algo::profile::RobotProfile;
use lodestar_algo::sim::{Disturbance, DisturbanceInput, SimConfig, Simulator};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde_json::json;
use std::f64::consts::{FRAC_PI_2, PI};

/// Simulation step = laser period, seconds (10 Hz, the URG-04LX at 600 rpm).
pub const DT_S: f64 = 0.1;
/// The landmark's diameter, metres.
pub const LANDMARK_DIAMETER_M: f64 = 0.2;
/// ChaCha stream of the laser's noise (the simulator uses 0 and 1).
const LASER_STREAM: u64 = 7;
/// ChaCha stream of the Gaussian reading noise.
const GAUSSIAN_STREAM: u64 = 8;

/// The fused estimator's configuration in this experiment for readings from `source`: the
/// reading σ is what the source is known to deliver — the detector's measured centre error
/// (about 2 mm per coordinate, [`Summary::reading_rms_m`]) or the datasheet's `σ(ρ)` for the
/// Gaussian readings; the odometry σ per step is G's disturbance on ω times the step
/// (`0.5·0.5365·0.1 ≈ 0.027` rad); the bias model and the gate are the defaults. The same for
/// every column.
pub fn fused_config(source: ReadingSource) -> FusedConfig {
    let (reading_sigma_m, reading_sigma_rel) = match source {
        ReadingSource::Detector
        | ReadingSource::DetectorSkewed
        | ReadingSource::DetectorOtherSide => (0.002, 0.0),
        ReadingSource::Gaussian => (
            NoiseModel::DATASHEET.sigma_abs_m,
            NoiseModel::DATASHEET.sigma_rel,
        ),
    };
    FusedConfig {
        reading_sigma_m,
        reading_sigma_rel,
        odometry_sigma_rad: 0.03,
        ..FusedConfig::default()
    }
}

/// The window estimator's configuration in this experiment for readings from `source`: the
/// reading σ as [`fused_config`]'s, the odometry σ per step from G's disturbance at 10 Hz on ω
/// and on v (`0.5·0.6407·0.1 ≈ 0.032` m); the rest are the defaults. The same for every column.
pub fn window_config(source: ReadingSource) -> WindowConfig {
    let f = fused_config(source);
    WindowConfig {
        reading_sigma_m: f.reading_sigma_m,
        reading_sigma_rel: f.reading_sigma_rel,
        odometry_sigma_rad: 0.03,
        odometry_sigma_m: 0.03,
        ..WindowConfig::default()
    }
}

/// The drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Scenario {
    /// Straight 4 m at 0.5 m/s past a landmark 1 m to the right, abeam at half way.
    DrivePast,
    /// Section 9's shape: a quarter turn left (3 s), 2 m straight (4 s) past the landmark
    /// 1.2 m to the right, a quarter turn right (3 s).
    RotateLineRotate,
    /// A spin in place by 6.4 rad at 0.8 rad/s: the landmark passes abeam on both sides.
    Spin,
}

impl Scenario {
    /// All three, in table order.
    pub const ALL: [Scenario; 3] = [Self::DrivePast, Self::RotateLineRotate, Self::Spin];

    /// The name in tables and JSON.
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::DrivePast => "drive-past",
            Self::RotateLineRotate => "rotate-line-rotate",
            Self::Spin => "spin",
        }
    }

    /// The landmark, realistic space.
    pub const fn landmark(self) -> World {
        match self {
            Self::DrivePast => World::new(1.0, 2.0),
            Self::RotateLineRotate => World::new(-1.0, 1.2),
            Self::Spin => World::new(0.5, 2.0),
        }
    }

    /// The landmark mirrored across the drive's straight line (drive-past and spin: `x → −x`;
    /// rotate-line-rotate: `y → −y`), realistic space.
    pub const fn landmark_other_side(self) -> World {
        let l = self.landmark();
        match self {
            Self::RotateLineRotate => World::new(l.x_m, -l.y_m),
            Self::DrivePast | Self::Spin => World::new(-l.x_m, l.y_m),
        }
    }

    /// Number of steps.
    pub const fn steps(self) -> usize {
        match self {
            Self::DrivePast => 80,
            Self::RotateLineRotate => 100,
            Self::Spin => 80,
        }
    }

    /// The commanded `(v, ω)` of step `k` (0-based).
    pub fn command(self, k: usize) -> (f64, f64) {
        match self {
            Self::DrivePast => (0.5, 0.0),
            Self::RotateLineRotate => match k {
                0..30 => (0.0, PI / 6.0),
                30..70 => (0.5, 0.0),
                _ => (0.0, -PI / 6.0),
            },
            Self::Spin => (0.0, 0.8),
        }
    }
}

/// Where the landmark readings come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ReadingSource {
    /// The detector on simulated two-URG scans.
    Detector,
    /// The true reading plus the URG's datasheet σ as Gaussian noise on x and y.
    Gaussian,
    /// The detector on scans taken while moving (the robot's commanded motion during each
    /// 100 ms sweep, not de-skewed): a systematic error common to every landmark-based estimator.
    DetectorSkewed,
    /// The detector as [`Self::Detector`], with the landmark on the other side of each drive
    /// ([`Scenario::landmark_other_side`]): a check that a result is not a property of one
    /// geometry.
    DetectorOtherSide,
}

impl ReadingSource {
    /// All, in table order.
    pub const ALL: [ReadingSource; 4] = [
        Self::Detector,
        Self::Gaussian,
        Self::DetectorSkewed,
        Self::DetectorOtherSide,
    ];

    /// The name in tables and JSON.
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::Detector => "detector",
            Self::Gaussian => "gaussian",
            Self::DetectorSkewed => "detector-skewed",
            Self::DetectorOtherSide => "detector-other-side",
        }
    }
}

/// The disturbance columns: ND, then the paper's G, P, C.
pub const COLUMNS: [Option<DisturbanceKind>; 4] = [
    None,
    Some(DisturbanceKind::G),
    Some(DisturbanceKind::P),
    Some(DisturbanceKind::C),
];

/// A column's name.
pub fn column_name(d: Option<DisturbanceKind>) -> &'static str {
    d.map_or("ND", DisturbanceKind::as_str)
}

/// The estimators compared, in table order.
pub const ESTIMATORS: [&str; 4] = ["paper (geometric)", "odometry", "fused", "window"];

/// Index of the fused estimator in [`ESTIMATORS`].
pub const FUSED: usize = 2;
/// Index of the window estimator in [`ESTIMATORS`].
pub const WINDOW: usize = 3;

/// One trial.
#[derive(Debug, Clone, PartialEq)]
pub struct Trial {
    /// Sample times, seconds.
    pub t_s: Vec<f64>,
    /// `ε_θ = θ̂ − θ` per estimator ([`ESTIMATORS`] order), radians, at every step.
    pub eps_rad: [Vec<f64>; 4],
    /// Readings lost (detector found nothing).
    pub lost: usize,
    /// Readings taken.
    pub readings: usize,
    /// Sum of squared reading errors (both coordinates) of the readings not lost, m².
    pub reading_se_m2: f64,
    /// Readings rejected by the fused estimator's gate.
    pub rejected: u64,
    /// Readings rejected by the window estimator's gate.
    pub window_rejected: u64,
}

/// The reading sensor of a trial.
struct Sensor {
    source: ReadingSource,
    rng: ChaCha8Rng,
    rig: LaserRig,
    detector: Detector,
    scene: Scene,
    scan: Box<Scan>,
}

impl Sensor {
    fn new(source: ReadingSource, landmark: World, seed: u64) -> Result<Self, ExperimentError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(match source {
            ReadingSource::Gaussian => GAUSSIAN_STREAM,
            _ => LASER_STREAM,
        });
        let profile = RobotProfile::p3dx();
        Ok(Self {
            source,
            rng,
            rig: LaserRig::new(&profile.lasers, UrgConfig::default())
                .map_err(|e| ExperimentError::Algo(e.to_string()))?,
            detector: Detector::new(DetectorConfig::new(LANDMARK_DIAMETER_M))
                .map_err(|e| ExperimentError::Algo(e.to_string()))?,
            scene: Scene {
                landmark: Some(Cylinder {
                    centre: landmark,
                    diameter_m: LANDMARK_DIAMETER_M,
                }),
                ..Scene::default()
            },
            scan: Scan::new_boxed(),
        })
    }

    /// The reading at the simulator's current pose, the robot moving with `motion` during the
    /// sweep (ignored unless skewed); NaN when lost.
    fn read(&mut self, sim: &Simulator, motion: Motion) -> Reduced {
        let truth = sim.true_reading();
        match self.source {
            ReadingSource::Detector
            | ReadingSource::DetectorSkewed
            | ReadingSource::DetectorOtherSide => {
                let motion = if self.source == ReadingSource::DetectorSkewed {
                    motion
                } else {
                    Motion::default()
                };
                self.rig.simulate(
                    &self.scene,
                    &sim.pose(),
                    motion,
                    &mut self.rng,
                    sim.time_s(),
                    &mut self.scan,
                );
                self.detector
                    .detect(&self.scan)
                    .centre()
                    .unwrap_or(Reduced::new(f64::NAN, f64::NAN))
            }
            ReadingSource::Gaussian => {
                let s = NoiseModel::DATASHEET.sigma_m(truth.x_m.hypot(truth.y_m));
                let nx: f64 = self.rng.sample(StandardNormal);
                let ny: f64 = self.rng.sample(StandardNormal);
                Reduced::new(truth.x_m + s * nx, truth.y_m + s * ny)
            }
        }
    }
}

/// Runs one trial of `scenario` under `disturbance` with readings from `source`, seed `seed`.
pub fn run_trial(
    scenario: Scenario,
    disturbance: Option<DisturbanceKind>,
    source: ReadingSource,
    fused: FusedConfig,
    window: WindowConfig,
    seed: u64,
) -> Result<Trial, ExperimentError> {
    let cfg = SimConfig {
        disturbance: disturbance.map_or(Disturbance::None, DisturbanceKind::disturbance),
        disturbance_input: disturbance.map_or(DisturbanceInput::default(), |d| d.calibrated()),
        seed,
        ..SimConfig::default()
    };
    let landmark = match source {
        ReadingSource::DetectorOtherSide => scenario.landmark_other_side(),
        _ => scenario.landmark(),
    };
    let mut sim = Simulator::new(cfg, Pose::START, landmark)?;
    let mut sensor = Sensor::new(source, landmark, seed)?;
    let mut paper = GeometricEstimator::new(FRAC_PI_2);
    let mut odo = OdometryHeading::new(FRAC_PI_2);
    let mut fus = FusedEstimator::with_config(FusedConfig {
        theta0_rad: FRAC_PI_2,
        ..fused
    });
    let mut win = WindowEstimator::with_config(WindowConfig {
        theta0_rad: FRAC_PI_2,
        ..window
    });
    let n = scenario.steps();
    let mut trial = Trial {
        t_s: Vec::with_capacity(n),
        eps_rad: Default::default(),
        lost: 0,
        readings: 0,
        reading_se_m2: 0.0,
        rejected: 0,
        window_rejected: 0,
    };
    let mut observe = |sim: &Simulator, r: Reduced, trial: &mut Trial| {
        let odom = sim.odometry();
        paper.update(r);
        odo.update(odom.theta_rad);
        fus.update(r, odom.theta_rad);
        win.update_pose(r, odom);
        trial.readings += 1;
        if r.x_m.is_finite() {
            let t = sim.true_reading();
            trial.reading_se_m2 += (r.x_m - t.x_m).powi(2) + (r.y_m - t.y_m).powi(2);
        } else {
            trial.lost += 1;
        }
        [
            paper.theta_rad(),
            odo.theta_rad(),
            fus.theta_rad(),
            win.theta_rad(),
        ]
    };
    let motion = |k: usize| {
        let (v_m_s, omega_rad_s) = scenario.command(k.min(n - 1));
        Motion { v_m_s, omega_rad_s }
    };
    let r = sensor.read(&sim, motion(0));
    observe(&sim, r, &mut trial);
    for k in 0..n {
        let (v, w) = scenario.command(k);
        sim.step(v, w, DT_S)?;
        let r = sensor.read(&sim, motion(k + 1));
        let est = observe(&sim, r, &mut trial);
        let theta = sim.pose().theta_rad;
        trial.t_s.push(sim.time_s());
        for (e, th) in trial.eps_rad.iter_mut().zip(est) {
            e.push(th - theta);
        }
    }
    trial.rejected = fus.rejected();
    trial.window_rejected = win.rejected();
    Ok(trial)
}

/// The statistics of one case (scenario × disturbance × reading source) over its trials.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Summary {
    /// `√(mean over trials of MSE(ε_θ))` per estimator, radians.
    pub rms_rad: [f64; 4],
    /// Mean over trials of `|ε_θ|` at the end, per estimator, radians.
    pub final_mae_rad: [f64; 4],
    /// Largest `|ε_θ|` of any step of any trial, per estimator, radians.
    pub max_abs_rad: [f64; 4],
    /// Fraction of readings lost.
    pub lost_fraction: f64,
    /// RMS of a reading coordinate's error (readings not lost), metres.
    pub reading_rms_m: f64,
    /// Mean number of readings the fused estimator's gate rejected per trial.
    pub rejected_per_trial: f64,
    /// Mean number of readings the window estimator's gate rejected per trial.
    pub window_rejected_per_trial: f64,
}

/// Summarises trials.
pub fn summarize(trials: &[Trial]) -> Summary {
    let n = trials.len().max(1) as f64;
    let mut s = Summary {
        rms_rad: [0.0; 4],
        final_mae_rad: [0.0; 4],
        max_abs_rad: [0.0; 4],
        lost_fraction: 0.0,
        reading_rms_m: 0.0,
        rejected_per_trial: 0.0,
        window_rejected_per_trial: 0.0,
    };
    let (mut readings, mut lost, mut se) = (0usize, 0usize, 0.0);
    for t in trials {
        for i in 0..ESTIMATORS.len() {
            s.rms_rad[i] += crate::stats::mse(&t.eps_rad[i]) / n;
            s.final_mae_rad[i] += t.eps_rad[i].last().map_or(0.0, |e| e.abs()) / n;
            for e in &t.eps_rad[i] {
                s.max_abs_rad[i] = s.max_abs_rad[i].max(e.abs());
            }
        }
        readings += t.readings;
        lost += t.lost;
        se += t.reading_se_m2;
        s.rejected_per_trial += t.rejected as f64 / n;
        s.window_rejected_per_trial += t.window_rejected as f64 / n;
    }
    for r in &mut s.rms_rad {
        *r = r.sqrt();
    }
    s.lost_fraction = lost as f64 / readings.max(1) as f64;
    s.reading_rms_m = (se / (2 * (readings - lost).max(1)) as f64).sqrt();
    s
}

/// One case's result.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    /// The drive.
    pub scenario: Scenario,
    /// The disturbance (`None` = ND).
    pub disturbance: Option<DisturbanceKind>,
    /// The readings.
    pub source: ReadingSource,
    /// The statistics.
    pub summary: Summary,
    /// The first trial (for the plots).
    pub first: Trial,
}

/// The results of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Results {
    /// Every case, by source, then scenario, then column.
    pub cases: Vec<Case>,
    /// Trials per case.
    pub trials: usize,
}

impl Results {
    /// The case of `source`, `scenario`, `disturbance`.
    pub fn case(
        &self,
        source: ReadingSource,
        scenario: Scenario,
        disturbance: Option<DisturbanceKind>,
    ) -> Option<&Case> {
        self.cases
            .iter()
            .find(|c| c.source == source && c.scenario == scenario && c.disturbance == disturbance)
    }

    /// Over the cases of `source`: the mean and the largest ratio of estimator `i`'s RMS
    /// ([`ESTIMATORS`] order) to the paper method's.
    pub fn ratio_to_paper(&self, source: ReadingSource, i: usize) -> (f64, f64) {
        let ratios: Vec<f64> = self
            .cases
            .iter()
            .filter(|c| c.source == source)
            .map(|c| c.summary.rms_rad[i] / c.summary.rms_rad[0])
            .collect();
        (
            crate::stats::mean(&ratios),
            ratios.iter().copied().fold(0.0, f64::max),
        )
    }

    /// [`Self::ratio_to_paper`] of the fused estimator.
    pub fn fused_to_paper(&self, source: ReadingSource) -> (f64, f64) {
        self.ratio_to_paper(source, FUSED)
    }

    /// Over the cases of `source`: how many have estimator `i`'s RMS at most half the paper
    /// method's, and how many cases there are.
    pub fn halved(&self, source: ReadingSource, i: usize) -> (usize, usize) {
        let of: Vec<&Case> = self.cases.iter().filter(|c| c.source == source).collect();
        let n = of
            .iter()
            .filter(|c| c.summary.rms_rad[i] <= 0.5 * c.summary.rms_rad[0])
            .count();
        (n, of.len())
    }
}

/// Runs every case `trials` times, seeded from `seed` (the same simulator seeds for every
/// source and column of a scenario, so the columns differ only in what they change).
pub fn compute(trials: usize, seed: u64, progress: &Progress) -> Result<Results, ExperimentError> {
    let mut cases = Vec::new();
    for source in ReadingSource::ALL {
        cases.extend(
            compute_with(
                trials,
                seed,
                fused_config(source),
                window_config(source),
                &[source],
                progress,
            )?
            .cases,
        );
    }
    Ok(Results { cases, trials })
}

/// [`compute`] with given fused and window configurations and reading sources.
pub fn compute_with(
    trials: usize,
    seed: u64,
    fused: FusedConfig,
    window: WindowConfig,
    sources: &[ReadingSource],
    progress: &Progress,
) -> Result<Results, ExperimentError> {
    let mut cases = Vec::new();
    for &source in sources {
        for (si, scenario) in Scenario::ALL.into_iter().enumerate() {
            let seeds = trial_seeds(seed, si as u64, trials);
            for disturbance in COLUMNS {
                let runs = seeds
                    .iter()
                    .map(|&s| run_trial(scenario, disturbance, source, fused, window, s))
                    .collect::<Result<Vec<_>, _>>()?;
                let summary = summarize(&runs);
                let first = runs.into_iter().next().ok_or_else(|| {
                    ExperimentError::InvalidOption("--trials must be at least 1".into())
                })?;
                cases.push(Case {
                    scenario,
                    disturbance,
                    source,
                    summary,
                    first,
                });
                progress.inc();
            }
        }
    }
    Ok(Results { cases, trials })
}

fn deg(rad: f64) -> String {
    fmt_num(rad.to_degrees())
}

/// The markdown tables: one per reading source, rows scenario × estimator, cells
/// `RMS / final` in degrees; then the ratios.
pub fn markdown(r: &Results) -> String {
    let mut out = String::new();
    let mut header = vec!["drive, estimator"];
    header.extend(COLUMNS.map(column_name));
    let sources: Vec<ReadingSource> = ReadingSource::ALL
        .into_iter()
        .filter(|s| r.cases.iter().any(|c| c.source == *s))
        .collect();
    for &source in &sources {
        let mut t = Table::new(
            format!(
                "estimator-noise ({} readings): heading RMS / mean final |ε_θ| [°], {} trials",
                source.as_str(),
                r.trials
            ),
            &header,
        );
        for scenario in Scenario::ALL {
            for (i, name) in ESTIMATORS.iter().enumerate() {
                let cells = COLUMNS
                    .iter()
                    .map(|&d| {
                        r.case(source, scenario, d).map_or("—".into(), |c| {
                            format!(
                                "{} / {}",
                                deg(c.summary.rms_rad[i]),
                                deg(c.summary.final_mae_rad[i])
                            )
                        })
                    })
                    .collect();
                t.row(format!("{}, {name}", scenario.as_str()), cells);
            }
        }
        let reading = COLUMNS
            .iter()
            .filter_map(|&d| r.case(source, Scenario::DrivePast, d))
            .map(|c| c.summary.reading_rms_m)
            .fold(0.0, f64::max);
        let of_source = |f: fn(&Summary) -> f64| -> Vec<f64> {
            r.cases
                .iter()
                .filter(|c| c.source == source)
                .map(|c| f(&c.summary))
                .collect()
        };
        let lost = of_source(|s| s.lost_fraction);
        let rejected = of_source(|s| s.rejected_per_trial);
        let window_rejected = of_source(|s| s.window_rejected_per_trial);
        let ratio_note = |i: usize| {
            let (mean, worst) = r.ratio_to_paper(source, i);
            let (halved, n) = r.halved(source, i);
            format!(
                "{} RMS ÷ paper RMS: mean {}, worst {}, ≤ ½ in {halved} of {n} cases",
                ESTIMATORS[i],
                fmt_num(mean),
                fmt_num(worst)
            )
        };
        t.note(format!(
            "Cells: √(mean MSE of ε_θ = θ̂ − θ over each run) / mean |ε_θ| at the end, degrees. {}; {}.",
            ratio_note(FUSED),
            ratio_note(WINDOW)
        ));
        t.note(match source {
            ReadingSource::Detector => format!(
                "Readings: the detector's circle-fit centre on simulated two-URG-04LX scans (datasheet noise, 1 % dropouts), sweeps instantaneous; reading error RMS per coordinate ≈ {} m (drive-past); lost {}–{} % of the readings.",
                fmt_num(reading),
                fmt_num(100.0 * lost.iter().copied().fold(f64::INFINITY, f64::min)),
                fmt_num(100.0 * lost.iter().copied().fold(0.0, f64::max))
            ),
            ReadingSource::DetectorOtherSide => format!(
                "Readings: as the detector table, with the landmark mirrored across each drive's straight line ({}): the same runs, the landmark on the robot's other side when abeam; reading error RMS per coordinate ≈ {} m (drive-past). The paper's equal disturbance on v and ω makes the odometry's heading and distance errors one signal: on one side of the path their effects on the abeam readings cancel, on the other they add.",
                Scenario::ALL
                    .map(|s| {
                        let l = s.landmark_other_side();
                        format!("{} ({}, {})", s.as_str(), fmt_num(l.x_m), fmt_num(l.y_m))
                    })
                    .join(", "),
                fmt_num(reading)
            ),
            ReadingSource::DetectorSkewed => format!(
                "Readings: as the detector table, but each sweep simulated while the robot moves with the next step's commanded (v, ω) (no de-skew): the landmark is seen up to 100 ms late, a bias common to every landmark-based estimator; reading error RMS per coordinate ≈ {} m (drive-past, against the pose at the sweep's start).",
                fmt_num(reading)
            ),
            ReadingSource::Gaussian => format!(
                "Readings: the true reading + N(0, σ(ρ)²) on x and y, σ(ρ) = max(10 mm, 1 % ρ)/3 (the URG-04LX datasheet, raw beam noise); RMS per coordinate ≈ {} m (drive-past).",
                fmt_num(reading)
            ),
        });
        t.note(format!(
            "Open loop at 10 Hz (one reading per step, exact arcs); ND = no disturbance, G/P/C = the paper's input disturbances with Table 1's calibrated gains; odometry = dead reckoning of the commands. Fused: reading σ = max({} m, {}·ρ), odometry σ {} rad/step, bias prior {} rad/step, walk {}, gate {}σ; gate rejections per trial ≤ {}.",
            fmt_num(fused_config(source).reading_sigma_m),
            fmt_num(fused_config(source).reading_sigma_rel),
            fmt_num(fused_config(source).odometry_sigma_rad),
            fmt_num(fused_config(source).odometry_bias_sigma_rad),
            fmt_num(fused_config(source).odometry_bias_walk_rad),
            fmt_num(fused_config(source).gate_sigmas),
            fmt_num(rejected.iter().copied().fold(0.0, f64::max))
        ));
        let w = window_config(source);
        t.note(format!(
            "Window: the last {} updates' poses fitted jointly (Gauss–Newton, ≤ {} iterations, the older ones marginalised) to the readings (σ as fused), one arc per step (sideways σ {} m), the odometry's heading (σ {} rad/step) and distance (σ {} m/step) with their biases (prior {} rad, {} m; walk {} rad, {} m per step), gate {}σ; gate rejections per trial ≤ {}.",
            w.window,
            w.iterations,
            fmt_num(w.arc_sigma_m),
            fmt_num(w.odometry_sigma_rad),
            fmt_num(w.odometry_sigma_m),
            fmt_num(w.odometry_bias_sigma_rad),
            fmt_num(w.odometry_bias_sigma_m),
            fmt_num(w.odometry_bias_walk_rad),
            fmt_num(w.odometry_bias_walk_m),
            fmt_num(w.gate_sigmas),
            fmt_num(window_rejected.iter().copied().fold(0.0, f64::max))
        ));
        out.push_str(&t.to_markdown());
        out.push('\n');
        let mut ratios = Table::new(
            format!(
                "estimator-noise ({} readings): heading RMS ÷ the paper method's RMS",
                source.as_str()
            ),
            &header,
        );
        for scenario in Scenario::ALL {
            for i in [FUSED, WINDOW] {
                let cells = COLUMNS
                    .iter()
                    .map(|&d| {
                        r.case(source, scenario, d).map_or("—".into(), |c| {
                            fmt_num(c.summary.rms_rad[i] / c.summary.rms_rad[0])
                        })
                    })
                    .collect();
                ratios.row(format!("{}, {}", scenario.as_str(), ESTIMATORS[i]), cells);
            }
        }
        ratios.note("The aim (issue 8 §2): ≤ 0.5 in every case.");
        out.push_str(&ratios.to_markdown());
        out.push('\n');
    }
    out
}

/// The JSON object.
pub fn to_json(r: &Results, seed: u64, files: &[std::path::PathBuf]) -> serde_json::Value {
    let cases: Vec<serde_json::Value> = r
        .cases
        .iter()
        .map(|c| {
            let per = |xs: [f64; 4]| {
                ESTIMATORS
                    .iter()
                    .zip(xs)
                    .map(|(n, x)| ((*n).to_string(), num(x)))
                    .collect::<serde_json::Map<_, _>>()
            };
            json!({
                "source": c.source.as_str(),
                "scenario": c.scenario.as_str(),
                "disturbance": column_name(c.disturbance),
                "rms_rad": per(c.summary.rms_rad),
                "final_mae_rad": per(c.summary.final_mae_rad),
                "max_abs_rad": per(c.summary.max_abs_rad),
                "lost_fraction": num(c.summary.lost_fraction),
                "reading_rms_m": num(c.summary.reading_rms_m),
                "rejected_per_trial": num(c.summary.rejected_per_trial),
                "window_rejected_per_trial": num(c.summary.window_rejected_per_trial),
            })
        })
        .collect();
    let ratios = |i: usize| -> serde_json::Map<String, serde_json::Value> {
        ReadingSource::ALL
            .iter()
            .filter(|s| r.cases.iter().any(|c| c.source == **s))
            .map(|s| {
                let (m, w) = r.ratio_to_paper(*s, i);
                let (halved, n) = r.halved(*s, i);
                (
                    s.as_str().to_string(),
                    json!({"mean": num(m), "worst": num(w), "halved": halved, "cases": n}),
                )
            })
            .collect()
    };
    let window: serde_json::Map<String, serde_json::Value> = ReadingSource::ALL
        .iter()
        .map(|s| {
            let w = serde_json::to_value(window_config(*s)).unwrap_or(serde_json::Value::Null);
            (s.as_str().to_string(), w)
        })
        .collect();
    let fused: serde_json::Map<String, serde_json::Value> = ReadingSource::ALL
        .iter()
        .map(|s| {
            let f = fused_config(*s);
            (
                s.as_str().to_string(),
                json!({
                    "reading_sigma_m": num(f.reading_sigma_m),
                    "reading_sigma_rel": num(f.reading_sigma_rel),
                    "odometry_sigma_rad": num(f.odometry_sigma_rad),
                    "odometry_sigma_per_rad": num(f.odometry_sigma_per_rad),
                    "odometry_bias_sigma_rad": num(f.odometry_bias_sigma_rad),
                    "odometry_bias_walk_rad": num(f.odometry_bias_walk_rad),
                    "gate_sigmas": num(f.gate_sigmas),
                }),
            )
        })
        .collect();
    json!({
        "experiment": ExperimentName::EstimatorNoise.as_str(),
        "seed": seed,
        "trials": r.trials,
        "cases": cases,
        "fused_to_paper_rms": ratios(FUSED),
        "window_to_paper_rms": ratios(WINDOW),
        "model": {
            "dt_s": DT_S,
            "landmark_diameter_m": LANDMARK_DIAMETER_M,
            "fused": fused,
            "window": window,
        },
        "files": files_json(files),
    })
}

/// `ε_θ(t)` of the first trial of one case, the four estimators.
pub fn error_chart(c: &Case) -> LineChart {
    let series = ESTIMATORS
        .iter()
        .enumerate()
        .map(|(i, name)| {
            Series::held(
                (*name).to_string(),
                Some(i),
                &c.first.t_s,
                c.first.eps_rad[i].iter().map(|e| e.to_degrees()),
            )
        })
        .collect();
    LineChart {
        title: format!(
            "estimator-noise: heading error, {}, {}, {} readings (first trial)",
            c.scenario.as_str(),
            column_name(c.disturbance),
            c.source.as_str()
        ),
        x_label: "t [s]".into(),
        y_label: "ε_θ = θ̂ − θ [°]".into(),
        series,
        guides: Vec::new(),
    }
}

/// `lodestar experiment estimator-noise`.
pub fn run(opts: &RunOptions) -> Result<Outcome, ExperimentError> {
    let mut s = Session::new(ExperimentName::EstimatorNoise, opts)?;
    let total = ReadingSource::ALL.len() * Scenario::ALL.len() * COLUMNS.len();
    let r = s.compute(total, compute)?;
    for scenario in Scenario::ALL {
        if let Some(c) = r.case(ReadingSource::Detector, scenario, Some(DisturbanceKind::G)) {
            let name = format!(
                "estimator_noise_{}_g.svg",
                scenario.as_str().replace('-', "_")
            );
            s.svg(&name, || plot::line_chart(&error_chart(c)))?;
        }
    }
    Ok(s.outcome(&r, markdown, to_json))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn odometry_is_exact_without_disturbance_and_fused_beats_the_paper_method() {
        let p = Progress::hidden();
        let r = compute_with(
            2,
            9,
            fused_config(ReadingSource::Gaussian),
            window_config(ReadingSource::Gaussian),
            &[ReadingSource::Gaussian],
            &p,
        )
        .unwrap();
        assert_eq!(r.cases.len(), Scenario::ALL.len() * COLUMNS.len());
        for c in &r.cases {
            let s = &c.summary;
            assert_eq!(c.first.t_s.len(), c.scenario.steps());
            if c.disturbance.is_none() {
                assert!(
                    s.rms_rad[1] < 1e-9,
                    "{:?}: odometry {}",
                    c.scenario,
                    s.rms_rad[1]
                );
            }
            assert!(
                s.rms_rad[2] < 0.75 * s.rms_rad[0],
                "{:?} {:?}: fused {} paper {}",
                c.scenario,
                c.disturbance,
                s.rms_rad[2],
                s.rms_rad[0]
            );
            assert!(
                s.rms_rad[WINDOW] < 0.75 * s.rms_rad[0],
                "{:?} {:?}: window {} paper {}",
                c.scenario,
                c.disturbance,
                s.rms_rad[WINDOW],
                s.rms_rad[0]
            );
            assert!(s.rms_rad.iter().all(|x| x.is_finite()));
        }
        let md = markdown(&r);
        assert!(md.contains("gaussian readings") && md.contains("spin, fused"));
        assert!(md.contains("spin, window") && md.contains("RMS ÷ the paper method's RMS"));
        let j = to_json(&r, 9, &[]);
        assert_eq!(j["cases"].as_array().map(Vec::len), Some(12));
        assert!(j["window_to_paper_rms"]["gaussian"]["worst"].is_number());
        assert_eq!(j["model"]["window"]["detector"]["window"], 12);
    }

    /// The aim on fewer, different seeds than the table's: the window estimator's RMS
    /// is at most half the paper method's in every case with the detector's readings.
    #[test]
    fn window_halves_the_paper_methods_rms_on_detector_readings() {
        let source = ReadingSource::Detector;
        let r = compute_with(
            6,
            2,
            fused_config(source),
            window_config(source),
            &[source],
            &Progress::hidden(),
        )
        .unwrap();
        for c in &r.cases {
            let s = &c.summary;
            assert!(
                s.rms_rad[WINDOW] <= 0.5 * s.rms_rad[0],
                "{:?} {:?}: window {} paper {}",
                c.scenario,
                c.disturbance,
                s.rms_rad[WINDOW],
                s.rms_rad[0]
            );
        }
        assert_eq!(r.halved(source, WINDOW), (12, 12));
    }

    #[test]
    fn the_other_side_mirrors_the_landmark() {
        for s in Scenario::ALL {
            let (a, b) = (s.landmark(), s.landmark_other_side());
            assert!(a.x_m == -b.x_m || a.y_m == -b.y_m);
            assert_ne!(a, b);
        }
        let t = run_trial(
            Scenario::Spin,
            None,
            ReadingSource::DetectorOtherSide,
            fused_config(ReadingSource::DetectorOtherSide),
            window_config(ReadingSource::DetectorOtherSide),
            4,
        )
        .unwrap();
        let s = summarize(std::slice::from_ref(&t));
        assert!(s.reading_rms_m < 0.004 && s.lost_fraction < 0.05, "{s:?}");
        assert!(s.rms_rad.iter().all(|x| x.is_finite()));
    }

    #[test]
    fn detector_readings_are_millimetre_accurate_and_rarely_lost() {
        let t = run_trial(
            Scenario::DrivePast,
            None,
            ReadingSource::Detector,
            fused_config(ReadingSource::Detector),
            window_config(ReadingSource::Detector),
            3,
        )
        .unwrap();
        let s = summarize(std::slice::from_ref(&t));
        assert!(s.reading_rms_m < 0.004, "{}", s.reading_rms_m);
        assert!(s.lost_fraction < 0.05, "{}", s.lost_fraction);
        assert!(s.rms_rad[2] < s.rms_rad[0], "{:?}", s.rms_rad);
    }

    /// Sweeps the fused estimator's settings (tuning aid; `--ignored --nocapture sweep`).
    #[test]
    #[ignore]
    fn sweep() {
        let env = |k: &str, d: &str| -> Vec<f64> {
            std::env::var(k)
                .unwrap_or(d.into())
                .split(',')
                .map(|v| v.parse().unwrap())
                .collect()
        };
        for rs in env("RS", "0.002") {
            for os in env("OS", "0.03") {
                for b0 in env("B0", "0,0.01") {
                    for walk in env("WALK", "0.003") {
                        let cfg = FusedConfig {
                            reading_sigma_m: rs,
                            reading_sigma_rel: 0.0,
                            odometry_sigma_rad: os,
                            odometry_bias_sigma_rad: b0,
                            odometry_bias_walk_rad: walk,
                            ..FusedConfig::default()
                        };
                        let r = compute_with(
                            30,
                            1,
                            cfg,
                            window_config(ReadingSource::Detector),
                            &[ReadingSource::Detector],
                            &Progress::hidden(),
                        )
                        .unwrap();
                        let ratios: Vec<String> = r
                            .cases
                            .iter()
                            .map(|c| fmt_num(c.summary.rms_rad[2] / c.summary.rms_rad[0]))
                            .collect();
                        let (m, w) = r.fused_to_paper(ReadingSource::Detector);
                        println!(
                            "rs {rs} os {os} b0 {b0} walk {walk}: mean {m:.3} worst {w:.3} | {}",
                            ratios.join(" ")
                        );
                    }
                }
            }
        }
    }

    /// Sweeps the window estimator's settings (tuning aid; `--ignored --nocapture
    /// sweep_window`): each of `N IT RS RR CORR ARC OS OM WT WM B0T B0M` may be a comma-separated
    /// list; `SRC=other` for the landmark on the other side.
    #[test]
    #[ignore]
    fn sweep_window() {
        type Set = fn(&mut WindowConfig, f64);
        let knobs: [(&str, Set); 12] = [
            ("N", |c, v| c.window = v as usize),
            ("RS", |c, v| c.reading_sigma_m = v),
            ("RR", |c, v| c.reading_sigma_rel = v),
            ("CORR", |c, v| c.odometry_correlation = v),
            ("IT", |c, v| c.iterations = v as usize),
            ("ARC", |c, v| c.arc_sigma_m = v),
            ("OS", |c, v| c.odometry_sigma_rad = v),
            ("OM", |c, v| c.odometry_sigma_m = v),
            ("WT", |c, v| c.odometry_bias_walk_rad = v),
            ("WM", |c, v| c.odometry_bias_walk_m = v),
            ("B0T", |c, v| c.odometry_bias_sigma_rad = v),
            ("B0M", |c, v| c.odometry_bias_sigma_m = v),
        ];
        let mut configs = vec![(window_config(ReadingSource::Detector), String::new())];
        for (name, set) in knobs {
            let Ok(list) = std::env::var(name) else {
                continue;
            };
            configs = configs
                .into_iter()
                .flat_map(|(c, label)| {
                    list.split(',')
                        .map(|v| {
                            let mut c = c;
                            set(&mut c, v.parse().unwrap());
                            (c, format!("{label}{name} {v} "))
                        })
                        .collect::<Vec<_>>()
                })
                .collect();
        }
        let source = match std::env::var("SRC").as_deref() {
            Ok("other") => ReadingSource::DetectorOtherSide,
            _ => ReadingSource::Detector,
        };
        let fused = fused_config(source);
        let trials = std::env::var("TRIALS").map_or(30, |t| t.parse().unwrap());
        for (cfg, label) in configs {
            let r = compute_with(trials, 1, fused, cfg, &[source], &Progress::hidden()).unwrap();
            let ratios: Vec<String> = r
                .cases
                .iter()
                .map(|c| format!("{:.2}", c.summary.rms_rad[WINDOW] / c.summary.rms_rad[0]))
                .collect();
            let (m, w) = r.ratio_to_paper(source, WINDOW);
            let (h, _) = r.halved(source, WINDOW);
            println!(
                "{label}: mean {m:.3} worst {w:.3} halved {h} | {}",
                ratios.join(" ")
            );
        }
    }

    /// Prints the tables with the default trials (`cargo test -p lodestar-experiments --release
    /// -- --ignored --nocapture estimator_noise`).
    #[test]
    #[ignore]
    fn print_tables() {
        let r = compute(30, 1, &Progress::hidden()).unwrap();
        println!("{}", markdown(&r));
    }
}
