//! `table1` — the paper's Section 8.2, Table 1: the straight-line controller (Eq. 20 / Eq. 28)
//! against open loop, under the disturbances G, P, C on the inputs and measurement noise NM.
//!
//! # Setup (the paper's, where it says; ours, where it does not)
//! - One straight line, `d = 3 m`, `τ = 3 s` given (not from the velocity limits), from the start
//!   pose `q₀ = (0, 0, π/2)`; simulation at 20 Hz with the inputs held over each step (the
//!   simulator integrates each step's arc exactly). No wheel saturation: the paper's simulation is
//!   kinematic.
//! - Open loop: `v = 1 m/s`, `ω = 0` for 3 s. Closed loop: Eq. 20 fed the reading and the
//!   estimated heading (Eq. 28), with `K = I` without disturbance and `K = 5·I` with; the
//!   feedforward `ẏ*` is the paper's instantaneous Eq. 14.
//! - Heading: the geometric estimator (Section 6.1) on the noise-free readings — exact at 20 Hz
//!   with constant inputs per step (Theorem 2). With NM, `N(0.1, 0.1²)` is added to the reading's
//!   x and y and to the estimated θ, "and such perturbed signals are used to compute the
//!   controller inputs" (the paper's words); the statistics use the true values.
//! - The landmark: the paper does not give its position. Its table does: every column has
//!   `MSE e_x / MSE e_θ ≈ 70–90`, and to first order `e_x ≈ y·ε_θ`, so the landmark was about
//!   8–10 m ahead. We put it at [`LANDMARK`] (realistic space).
//! - Statistics over the samples `t = 0.05, 0.10, …, 3.00 s`: reduced-space `e_x = x − x₀`,
//!   `e_y = y − y*(t)`; realistic-space `e_xR`, `e_yR` against the nominal point of the cosine
//!   reference `y_R*(t) = d·(1 − cos(πt/τ))/2` on the line; `e_θ = θ − θ₀`; TE the Euclidean
//!   error at `t = τ`. The **open loop is measured against the same cosine reference**: that is
//!   what the paper's open-loop `MSE e_yR` (0.047–0.061 in all three columns) says, since a
//!   constant-speed drive differs from the cosine profile by 0.051 m² on its own.
//! - Averages: the Gaussian columns and every column with NM (random) over `--trials` trials;
//!   ND, P and C are deterministic and run once.
//!
//! # The disturbance model and its calibration
//! The disturbance `d(t)` enters as `v = v_cmd + on_v·d`, `ω = ω_cmd + on_omega·d`
//! ([`DisturbanceInput`]), one value for both channels ("equal disturbances on v and ω"), held
//! over each 50 ms step. The paper does not say how its units enter its integrator, and no single
//! gain fits its open-loop columns (a bias of 1 rad/s for 3 s would turn the robot by 3 rad; the
//! paper's `MSE e_θ = 0.029` means ≈ 0.1 rad/s, while its P column needs ≈ 1 rad/s per unit). So
//! the gains are calibrated **per disturbance** against the paper's open-loop column
//! ([`calibrate`]):
//! 1. `on_omega` from `MSE e_θ` (open loop, e_θ is linear in `on_omega`: closed form);
//! 2. `on_v` by bisection from `TE(x_R, y_R)` (G, C) or from `MSE e_yR` (P, whose terminal
//!    error does not depend on `on_v`: the periodic disturbance integrates to zero over 3 s).
//!
//! The result is [`CALIBRATED`]; a test re-runs the calibration and checks it. The closed-loop
//! columns then use the same gains: they are the comparison.

use crate::paper::{self, Table1Column};
use crate::plot::{self, LineChart, Series};
use crate::table::{Table, cell};
use crate::{
    ExperimentError, ExperimentName, Outcome, Progress, RunOptions, Session, bisect, files_json,
    num, trial_seeds,
};
use lodestar_algo::control::line::line_velocities;
use lodestar_algo::control::{
    Gains, Limits, Primitive, PrimitiveKind, PrimitiveRef, ReferenceProfile, References,
    TrackingErrors,
};
use lodestar_algo::estimator::GeometricEstimator;
use lodestar_algo::geometry::frames::pose_to_rep103;
use lodestar_algo::geometry::{Pose, World, world_to_reduced, wrap_angle};
use lodestar_algo::sim::{Disturbance, DisturbanceInput, MeasurementNoise, SimConfig, Simulator};
use serde_json::json;

/// Simulation step, seconds (the paper: 20 Hz).
pub const DT_S: f64 = 0.05;
/// Length of the line, metres (the paper: 3 m).
pub const D_M: f64 = 3.0;
/// Duration of the reference, seconds (the paper: τ = 3 s).
pub const TAU_S: f64 = 3.0;
/// The open-loop input, m/s (the paper: v = 1 m/s, ω = 0).
pub const OPEN_LOOP_V_M_S: f64 = 1.0;
/// The landmark in the realistic space (our choice; see the module docs).
pub const LANDMARK: World = World::new(1.0, 10.0);
/// Seed of the calibration runs (independent of `--seed`).
pub const CALIBRATION_SEED: u64 = 0x7AB1E1;
/// Trials of the calibration runs of the random (Gaussian) disturbance.
pub const CALIBRATION_TRIALS: usize = 30;

/// The paper's three input disturbances.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DisturbanceKind {
    /// Zero-mean Gaussian, σ = 0.5 (one draw per step).
    G,
    /// Periodic, `0.5·sin(2πt)`.
    P,
    /// Constant bias of 1.
    C,
}

impl DisturbanceKind {
    /// All three, in the paper's column order.
    pub const ALL: [DisturbanceKind; 3] = [Self::G, Self::P, Self::C];

    /// The paper's disturbance signal.
    pub const fn disturbance(self) -> Disturbance {
        match self {
            Self::G => Disturbance::Gaussian { sigma: 0.5 },
            Self::P => Disturbance::Periodic {
                amplitude: 0.5,
                frequency_hz: 1.0,
            },
            Self::C => Disturbance::Constant { bias: 1.0 },
        }
    }

    /// `G`, `P` or `C`.
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::G => "G",
            Self::P => "P",
            Self::C => "C",
        }
    }

    /// The calibrated input gains ([`CALIBRATED`]).
    pub fn calibrated(self) -> DisturbanceInput {
        CALIBRATED
            .iter()
            .find(|(k, _)| *k == self)
            .map(|c| c.1)
            .unwrap_or_default()
    }
}

/// The input gains of each disturbance, from [`calibrate`] (see the module docs).
pub const CALIBRATED: [(DisturbanceKind, DisturbanceInput); 3] = [
    (
        DisturbanceKind::G,
        DisturbanceInput {
            on_v: 0.640685,
            on_omega: 0.536519,
            independent_draws: false,
        },
    ),
    (
        DisturbanceKind::P,
        DisturbanceInput {
            on_v: 1.003916,
            on_omega: 0.977395,
            independent_draws: false,
        },
    ),
    (
        DisturbanceKind::C,
        DisturbanceInput {
            on_v: 0.084279,
            on_omega: 0.097106,
            independent_draws: false,
        },
    ),
];

/// Open or closed loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Loop {
    /// `v = 1 m/s`, `ω = 0`.
    Open,
    /// Eq. 20 / Eq. 28.
    Closed,
}

/// One column of Table 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Case {
    /// Open or closed loop.
    pub mode: Loop,
    /// The input disturbance; `None` = ND.
    pub disturbance: Option<DisturbanceKind>,
    /// Measurement noise NM on x, y and θ.
    pub nm: bool,
}

impl Case {
    /// Whether the column is random (averaged over trials).
    pub fn is_random(&self) -> bool {
        self.nm || self.disturbance == Some(DisturbanceKind::G)
    }

    /// The gains: `K = I` without disturbance, `K = 5·I` with (the paper).
    pub fn gains(&self) -> Gains {
        if self.disturbance.is_none() && !self.nm {
            Gains::PAPER_ND
        } else {
            Gains::PAPER_DISTURBED
        }
    }
}

/// The ten columns, in the paper's order, with their JSON keys.
pub const COLUMNS: [(&str, Case); 10] = {
    const fn c(mode: Loop, disturbance: Option<DisturbanceKind>, nm: bool) -> Case {
        Case {
            mode,
            disturbance,
            nm,
        }
    }
    use DisturbanceKind::{C, G, P};
    use Loop::{Closed, Open};
    [
        ("open_G", c(Open, Some(G), false)),
        ("open_P", c(Open, Some(P), false)),
        ("open_C", c(Open, Some(C), false)),
        ("closed_ND", c(Closed, None, false)),
        ("closed_G", c(Closed, Some(G), false)),
        ("closed_P", c(Closed, Some(P), false)),
        ("closed_C", c(Closed, Some(C), false)),
        ("closed_G_NM", c(Closed, Some(G), true)),
        ("closed_P_NM", c(Closed, Some(P), true)),
        ("closed_C_NM", c(Closed, Some(C), true)),
    ]
};

/// The time series of one trial (realistic space; for the plots).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trace {
    /// Sample times, seconds (`0` first).
    pub t_s: Vec<f64>,
    /// True poses at the sample times.
    pub poses: Vec<Pose>,
    /// MSE of the heading error *as the controller saw it*, `θ̃ − θ₀` with NM included, over the
    /// control steps (rad²; NaN in open loop). From [`run_case`]: the mean over its trials.
    pub mse_etheta_seen: f64,
}

/// The reference of the one straight line: `d = 3 m` from `q₀` with the paper's cosine profile
/// and its given `τ = 3 s` (the control module's references with an explicit duration).
pub fn line_reference() -> Result<PrimitiveRef, ExperimentError> {
    let refs = References::build(
        &[Primitive::line(D_M)],
        world_to_reduced(&Pose::START, LANDMARK),
        Pose::START,
        &Limits::default(),
    )?
    .with_durations(&[TAU_S])?;
    refs.get(0)
        .copied()
        .filter(|r| r.kind == PrimitiveKind::Line && r.profile == ReferenceProfile::Cosine)
        .ok_or_else(|| ExperimentError::Algo("no cosine line reference".into()))
}

/// Runs one trial of `case` with input gains `input` and simulator seed `seed`: the column's
/// seven statistics and the trace. The feedforward is the paper's instantaneous `ẏ*(t_k)`.
pub fn run_trial(
    case: &Case,
    input: DisturbanceInput,
    seed: u64,
) -> Result<(Table1Column, Trace), ExperimentError> {
    run_trial_with(case, input, seed, false)
}

/// [`run_trial`], with the feedforward either the paper's instantaneous `ẏ*(t_k)` or
/// (`hold_feedforward`) the reference's mean rate over the coming step, which a held command
/// follows exactly (the mission runner's default).
pub fn run_trial_with(
    case: &Case,
    input: DisturbanceInput,
    seed: u64,
    hold_feedforward: bool,
) -> Result<(Table1Column, Trace), ExperimentError> {
    let cfg = SimConfig {
        disturbance: case
            .disturbance
            .map_or(Disturbance::None, |k| k.disturbance()),
        disturbance_input: input,
        measurement_noise: case.nm.then_some(MeasurementNoise::PAPER),
        seed,
        ..SimConfig::default()
    };
    let reference = line_reference()?;
    let gains = case.gains();
    let mut sim = Simulator::new(cfg, Pose::START, LANDMARK)?;
    let mut est = GeometricEstimator::new(Pose::START.theta_rad);
    let steps = (TAU_S / DT_S).round() as usize;
    let mut ex = Vec::with_capacity(steps);
    let mut ey = Vec::with_capacity(steps);
    let mut exr = Vec::with_capacity(steps);
    let mut eyr = Vec::with_capacity(steps);
    let mut eth = Vec::with_capacity(steps);
    let mut trace = Trace {
        t_s: vec![0.0],
        poses: vec![sim.pose()],
        mse_etheta_seen: f64::NAN,
    };
    let mut seen = Vec::with_capacity(steps);
    let mut last = (0.0, 0.0, 0.0, 0.0);
    for k in 0..steps {
        let t = k as f64 * DT_S;
        let (v, w) = match case.mode {
            Loop::Open => (OPEN_LOOP_V_M_S, 0.0),
            Loop::Closed => {
                let theta_hat = est.update(sim.true_reading()).theta_rad;
                let reading = sim.reading();
                let theta_meas = sim.measure_heading(theta_hat);
                let desired = reference.desired(t);
                let e = TrackingErrors::new(reading, theta_meas, &desired);
                seen.push(e.theta_rad);
                let ff = reference.feedforward(t, hold_feedforward.then_some(DT_S));
                line_velocities(reading, &e, ff, &gains)
            }
        };
        sim.step(v, w, DT_S)?;
        let t1 = (k + 1) as f64 * DT_S;
        let desired = reference.desired(t1);
        let r = sim.true_reading();
        let q = sim.pose();
        let e = (
            r.x_m - desired.x_m,
            r.y_m - desired.y_m,
            q.x_m - desired.pose.x_m,
            q.y_m - desired.pose.y_m,
        );
        ex.push(e.0);
        ey.push(e.1);
        exr.push(e.2);
        eyr.push(e.3);
        eth.push(wrap_angle(q.theta_rad - reference.pose0.theta_rad));
        trace.t_s.push(t1);
        trace.poses.push(q);
        last = e;
    }
    let col = Table1Column {
        mse_ex: crate::stats::mse(&ex),
        mse_ey: crate::stats::mse(&ey),
        te_xy: last.0.hypot(last.1),
        mse_exr: crate::stats::mse(&exr),
        mse_eyr: crate::stats::mse(&eyr),
        te_xryr: last.2.hypot(last.3),
        mse_etheta: crate::stats::mse(&eth),
    };
    if !seen.is_empty() {
        trace.mse_etheta_seen = crate::stats::mse(&seen);
    }
    Ok((col, trace))
}

/// The mean of columns, statistic by statistic.
pub fn mean_column(cols: &[Table1Column]) -> Table1Column {
    let m =
        |f: fn(&Table1Column) -> f64| crate::stats::mean(&cols.iter().map(f).collect::<Vec<_>>());
    Table1Column {
        mse_ex: m(|c| c.mse_ex),
        mse_ey: m(|c| c.mse_ey),
        te_xy: m(|c| c.te_xy),
        mse_exr: m(|c| c.mse_exr),
        mse_eyr: m(|c| c.mse_eyr),
        te_xryr: m(|c| c.te_xryr),
        mse_etheta: m(|c| c.mse_etheta),
    }
}

/// Runs a column over `seeds` (only the first seed for a deterministic column) with gains
/// `input`: the mean column and the first trial's trace.
pub fn run_case(
    case: &Case,
    input: DisturbanceInput,
    seeds: &[u64],
) -> Result<(Table1Column, Trace), ExperimentError> {
    let n = if case.is_random() { seeds.len() } else { 1 };
    let mut cols = Vec::with_capacity(n);
    let mut seen = Vec::with_capacity(n);
    let mut first = None;
    for &s in seeds.iter().take(n.max(1)) {
        let (c, tr) = run_trial(case, input, s)?;
        cols.push(c);
        seen.push(tr.mse_etheta_seen);
        first.get_or_insert(tr);
    }
    let mut first = first.unwrap_or_default();
    first.mse_etheta_seen = crate::stats::mean(&seen);
    Ok((mean_column(&cols), first))
}

/// The calibration of one disturbance's input gains against the paper's open-loop column (see
/// the module docs): `on_omega` from `MSE e_θ`, then `on_v` by bisection on `[0, 4]` from
/// `TE(x_R, y_R)` (G, C) or `MSE e_yR` (P). Deterministic: [`CALIBRATION_SEED`],
/// [`CALIBRATION_TRIALS`].
pub fn calibrate(kind: DisturbanceKind) -> Result<DisturbanceInput, ExperimentError> {
    let key = format!("open_{}", kind.as_str());
    let target = paper::table1_column(&key)
        .ok_or_else(|| ExperimentError::Algo(format!("no paper column {key}")))?;
    let case = Case {
        mode: Loop::Open,
        disturbance: Some(kind),
        nm: false,
    };
    let seeds = trial_seeds(CALIBRATION_SEED, 0, CALIBRATION_TRIALS);
    let eval = |on_v: f64, on_omega: f64| {
        run_case(
            &case,
            DisturbanceInput {
                on_v,
                on_omega,
                independent_draws: false,
            },
            &seeds,
        )
        .map(|r| r.0)
    };
    // 1. e_θ is linear in on_omega in open loop (ω = on_omega·d): MSE ∝ on_omega².
    let unit = eval(0.0, 1.0)?.mse_etheta;
    if unit.is_nan() || unit <= 0.0 {
        return Err(ExperimentError::Algo(format!(
            "calibration of {key}: the disturbance does not turn the robot"
        )));
    }
    let on_omega = (target.mse_etheta / unit).sqrt();
    // 2. on_v by bisection on the second statistic.
    let (stat, goal): (fn(&Table1Column) -> f64, f64) = match kind {
        DisturbanceKind::P => (|c| c.mse_eyr, target.mse_eyr),
        _ => (|c| c.te_xryr, target.te_xryr),
    };
    let on_v = bisect(
        |on_v| eval(on_v, on_omega).map(|c| stat(&c) - goal),
        0.0,
        4.0,
    )?;
    Ok(DisturbanceInput {
        on_v,
        on_omega,
        independent_draws: false,
    })
}

/// The results of a run: every column in the paper's order.
#[derive(Debug, Clone, PartialEq)]
pub struct Results {
    /// `(json key, column, first trial's trace)`.
    pub columns: Vec<(&'static str, Table1Column, Trace)>,
    /// Trials of the random columns.
    pub trials: usize,
}

impl Results {
    /// The column with JSON key `key`.
    pub fn column(&self, key: &str) -> Option<&Table1Column> {
        self.columns.iter().find(|c| c.0 == key).map(|c| &c.1)
    }
}

/// Runs every column with `trials` trials of the random columns, seeded from `seed`.
pub fn compute(trials: usize, seed: u64, progress: &Progress) -> Result<Results, ExperimentError> {
    let mut columns = Vec::with_capacity(COLUMNS.len());
    for (i, (key, case)) in COLUMNS.iter().enumerate() {
        // One seed stream per column: columns do not share draws.
        let seeds = trial_seeds(seed, i as u64, trials);
        let input = case
            .disturbance
            .map_or(DisturbanceInput::default(), |k| k.calibrated());
        let (col, trace) = run_case(case, input, &seeds)?;
        columns.push((*key, col, trace));
        progress.inc();
    }
    Ok(Results { columns, trials })
}

/// The markdown table: our numbers beside the paper's.
pub fn markdown(r: &Results) -> String {
    let mut header = vec!["statistic"];
    header.extend(paper::TABLE1.iter().map(|c| c.1));
    let mut t = Table::new(
        "Table 1 (Section 8.2): straight line d = 3 m, τ = 3 s — ours (paper)",
        &header,
    );
    for (row, (label, _)) in Table1Column::ROWS.iter().enumerate() {
        let cells = paper::TABLE1
            .iter()
            .map(|(key, _, p)| {
                let ours = r.column(key).map_or(f64::NAN, |c| c.values()[row]);
                cell(ours, Some(p.values()[row]))
            })
            .collect();
        t.row(*label, cells);
    }
    let nd_hold = run_trial_with(&COLUMNS[3].1, DisturbanceInput::default(), 0, true)
        .map_or(f64::NAN, |(c, _)| c.te_xryr);
    let seen = paper::TABLE1
        .iter()
        .map(|(key, _, p)| {
            match r.columns.iter().find(|c| c.0 == *key) {
                Some((_, _, tr)) if !tr.mse_etheta_seen.is_nan() => {
                    // The paper's row "MSE e_θ" for the +NM columns matches this one.
                    let paper_seen = key.ends_with("_NM").then_some(p.mse_etheta);
                    cell(tr.mse_etheta_seen, paper_seen)
                }
                _ => "—".to_string(),
            }
        })
        .collect();
    t.row("MSE e_θ as the controller saw it [rad²] (extra)", seen);
    t.note("Cells: ours (paper). Paper frames: x, y are the landmark in the reduced space (robot frame, +y ahead); x_R, y_R the robot in the realistic space (start frame, +y along the start heading); θ the heading.");
    t.note(format!(
        "Random columns (G, +NM) averaged over {} trials; ND, P, C deterministic. Open loop v = 1 m/s, ω = 0; closed loop Eq. 20/28 with K = I (ND) or 5·I; 20 Hz; landmark at ({}, {}) m in the realistic space; errors against the cosine reference (open loop too).",
        r.trials, LANDMARK.x_m, LANDMARK.y_m
    ));
    let gains: Vec<String> = DisturbanceKind::ALL
        .iter()
        .map(|k| {
            let g = k.calibrated();
            format!(
                "{}: on_v = {:.4} m/s, on_ω = {:.4} rad/s per unit",
                k.as_str(),
                g.on_v,
                g.on_omega
            )
        })
        .collect();
    t.note(format!(
        "Closed ND: the paper's instantaneous feedforward ẏ*(t_k), held over each 50 ms step, overshoots the end of the line by 2 cm; with the mean rate over the step (the mission runner's default) the same column ends {} m from the reference.",
        crate::table::fmt_num(nd_hold)
    ));
    t.note("Extra row (not in the paper): the heading error the controller was fed, NM included. With NM it is ≈ 0.1² + 0.1² = 0.02 rad², which is what the paper's MSE e_θ row shows for its +NM columns: the paper evidently computed that row from the noisy heading.");
    t.note(format!(
        "Disturbance d(t) enters as v += on_v·d, ω += on_ω·d, calibrated per disturbance on the paper's open-loop columns: {}.",
        gains.join("; ")
    ));
    t.to_markdown()
}

fn column_json(c: &Table1Column) -> serde_json::Value {
    let mut m = serde_json::Map::new();
    for ((_, key), v) in Table1Column::ROWS.iter().zip(c.values()) {
        m.insert((*key).to_string(), num(v));
    }
    serde_json::Value::Object(m)
}

/// The JSON object: `{"experiment", "seed", "trials", "columns": {key: {...}}, "paper": {...},
/// "model": {...}, "files": [...]}`.
pub fn to_json(r: &Results, seed: u64, files: &[std::path::PathBuf]) -> serde_json::Value {
    let mut cols = serde_json::Map::new();
    for (key, c, _) in &r.columns {
        cols.insert((*key).to_string(), column_json(c));
    }
    let mut pcols = serde_json::Map::new();
    for (key, _, c) in paper::TABLE1.iter() {
        pcols.insert((*key).to_string(), column_json(c));
    }
    let mut seen = serde_json::Map::new();
    for (key, _, tr) in &r.columns {
        seen.insert((*key).to_string(), num(tr.mse_etheta_seen));
    }
    let mut gains = serde_json::Map::new();
    for k in DisturbanceKind::ALL {
        let g = k.calibrated();
        gains.insert(
            k.as_str().to_string(),
            json!({"on_v": num(g.on_v), "on_omega": num(g.on_omega)}),
        );
    }
    json!({
        "experiment": ExperimentName::Table1.as_str(),
        "seed": seed,
        "trials": r.trials,
        "columns": cols,
        "paper": {"columns": pcols},
        "mse_etheta_seen": seen,
        "model": {
            "dt_s": DT_S, "d_m": D_M, "tau_s": TAU_S,
            "landmark_world_m": [LANDMARK.x_m, LANDMARK.y_m],
            "disturbance_input": gains,
        },
        "files": files_json(files),
    })
}

/// The path plot of one disturbance: open loop, closed loop, closed loop + NM and the reference,
/// in the REP-103 start frame (x forward, y left).
fn path_chart(r: &Results, kind: DisturbanceKind) -> LineChart {
    let mut series = Vec::new();
    let to_pts = |tr: &Trace| {
        tr.poses
            .iter()
            .map(|q| {
                let p = pose_to_rep103(*q);
                (p.x_m, p.y_m)
            })
            .collect::<Vec<_>>()
    };
    series.push(Series {
        label: "reference".into(),
        points: vec![(0.0, 0.0), (D_M, 0.0)],
        step: false,
        color: None,
    });
    for (key, label) in [
        (format!("open_{}", kind.as_str()), "open loop"),
        (format!("closed_{}", kind.as_str()), "closed loop"),
        (format!("closed_{}_NM", kind.as_str()), "closed loop + NM"),
    ] {
        if let Some((_, _, tr)) = r.columns.iter().find(|c| c.0 == key) {
            series.push(Series {
                label: label.into(),
                points: to_pts(tr),
                step: false,
                color: None,
            });
        }
    }
    LineChart {
        title: format!(
            "Straight line under disturbance {} (first trial)",
            kind.as_str()
        ),
        x_label: "x [m] (REP-103 start frame, forward)".into(),
        y_label: "y [m] (REP-103 start frame, left)".into(),
        series,
        guides: Vec::new(),
    }
}

/// `lodestar experiment table1`.
pub fn run(opts: &RunOptions) -> Result<Outcome, ExperimentError> {
    let mut s = Session::new(ExperimentName::Table1, opts)?;
    let r = s.compute(COLUMNS.len(), compute)?;
    for kind in DisturbanceKind::ALL {
        s.svg(&format!("table1_path_{}.svg", kind.as_str()), || {
            plot::line_chart(&path_chart(&r, kind))
        })?;
    }
    Ok(s.outcome(&r, markdown, to_json))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_disturbance_tracks_at_the_millimetre_level() {
        let case = COLUMNS[3].1;
        assert_eq!(COLUMNS[3].0, "closed_ND");
        let (c, tr) = run_trial(&case, DisturbanceInput::default(), 1).unwrap();
        // The paper's instantaneous feedforward (Eq. 14), held over 50 ms, overshoots the end by
        // about 2 cm (the paper: 8 mm); the MSEs are at the 1e-4 level (the paper: 2.7e-5).
        assert!(c.te_xryr < 3e-2, "{c:?}");
        assert!(c.mse_eyr < 1e-3 && c.mse_ey < 1e-3, "{c:?}");
        assert!(
            c.mse_ex < 1e-20 && c.mse_exr < 1e-20 && c.mse_etheta < 1e-20,
            "{c:?}"
        );
        // The robot got to the end of the line.
        let end = tr.poses.last().unwrap();
        assert!((end.y_m - D_M).abs() < 3e-2, "{end:?}");
    }

    #[test]
    fn the_reference_is_the_papers_line() {
        let r = line_reference().unwrap();
        assert_eq!((r.amount, r.tau_s), (D_M, TAU_S));
        assert!((r.reading0.x_m - LANDMARK.x_m).abs() < 1e-12);
        assert!((r.reading0.y_m - LANDMARK.y_m).abs() < 1e-12);
        let mid = r.desired(0.5 * TAU_S);
        assert!((mid.y_m - (LANDMARK.y_m - 0.5 * D_M)).abs() < 1e-12);
        assert!((mid.pose.y_m - 0.5 * D_M).abs() < 1e-12);
        assert!(
            (r.feedforward(0.5 * TAU_S, None) + D_M * std::f64::consts::PI / (2.0 * TAU_S)).abs()
                < 1e-12
        );
    }

    /// Finding 2 of the README: with NM the heading error the controller sees has an MSE of
    /// ≈ 0.1² + 0.1² rad², the paper's "MSE e_θ" of its +NM columns.
    #[test]
    fn nm_heading_error_as_seen_is_the_papers_nm_row() {
        let r = compute(10, 21, &Progress::hidden()).unwrap();
        for key in ["closed_G_NM", "closed_P_NM", "closed_C_NM"] {
            let (_, col, tr) = r.columns.iter().find(|c| c.0 == key).unwrap();
            assert!(
                (0.014..0.026).contains(&tr.mse_etheta_seen),
                "{key}: {}",
                tr.mse_etheta_seen
            );
            assert!(
                col.mse_etheta < 0.01,
                "{key}: the true heading error is smaller"
            );
        }
    }

    #[test]
    fn hold_feedforward_makes_the_undisturbed_line_exact() {
        let (c, _) = run_trial_with(&COLUMNS[3].1, DisturbanceInput::default(), 1, true).unwrap();
        assert!(c.te_xryr < 1e-9 && c.mse_ey < 1e-18, "{c:?}");
    }

    #[test]
    fn closed_loop_beats_open_loop_in_the_realistic_space() {
        let r = compute(4, 11, &Progress::hidden()).unwrap();
        for k in DisturbanceKind::ALL {
            let open = r.column(&format!("open_{}", k.as_str())).unwrap();
            let closed = r.column(&format!("closed_{}", k.as_str())).unwrap();
            assert!(
                closed.te_xryr < open.te_xryr,
                "{}: closed {} open {}",
                k.as_str(),
                closed.te_xryr,
                open.te_xryr
            );
        }
        assert_eq!(r.columns.len(), 10);
    }

    #[test]
    fn same_seed_same_numbers() {
        let a = compute(2, 5, &Progress::hidden()).unwrap();
        let b = compute(2, 5, &Progress::hidden()).unwrap();
        // Bit for bit (Debug prints every f64 exactly; NaN == NaN here, unlike `==`).
        assert!(format!("{a:?}") == format!("{b:?}"), "not reproducible");
        let c = compute(2, 6, &Progress::hidden()).unwrap();
        assert_ne!(a.column("closed_G"), c.column("closed_G"));
        // Deterministic columns do not depend on the seed.
        assert_eq!(a.column("open_P"), c.column("open_P"));
    }

    /// The constants are what the calibration gives with the current simulator (if this fails,
    /// the simulator's draws or model changed: re-run `print_calibration` and update
    /// [`CALIBRATED`] and the README's tables).
    #[test]
    fn calibration_constants_are_current() {
        for k in DisturbanceKind::ALL {
            let got = calibrate(k).unwrap();
            let want = k.calibrated();
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-5 * (1.0 + b.abs());
            assert!(
                close(got.on_v, want.on_v) && close(got.on_omega, want.on_omega),
                "{}: calibrated {got:?}, constant {want:?}",
                k.as_str()
            );
        }
    }

    #[test]
    fn calibrated_open_loop_lands_on_the_papers_open_loop() {
        // The two calibrated statistics of each open-loop column, on independent draws.
        let r = compute(30, 99, &Progress::hidden()).unwrap();
        for k in DisturbanceKind::ALL {
            let key = format!("open_{}", k.as_str());
            let (ours, paper) = (r.column(&key).unwrap(), paper::table1_column(&key).unwrap());
            let within = |a: f64, b: f64, f: f64| a > b / f && a < b * f;
            assert!(
                within(ours.mse_etheta, paper.mse_etheta, 1.5),
                "{key}: {ours:?}"
            );
            assert!(within(ours.te_xryr, paper.te_xryr, 1.5), "{key}: {ours:?}");
        }
    }

    /// Prints the calibration (`cargo test -p lodestar-experiments -- --ignored --nocapture
    /// print_calibration`), to paste into [`CALIBRATED`].
    #[test]
    #[ignore]
    fn print_calibration() {
        for k in DisturbanceKind::ALL {
            let g = calibrate(k).unwrap();
            println!(
                "{}: on_v = {:.6}, on_omega = {:.6}",
                k.as_str(),
                g.on_v,
                g.on_omega
            );
        }
        let r = compute(30, 1, &Progress::hidden()).unwrap();
        println!("{}", markdown(&r));
    }

    #[test]
    fn json_has_every_column_and_key() {
        let r = compute(1, 1, &Progress::hidden()).unwrap();
        let j = to_json(&r, 1, &[]);
        for (key, _, _) in paper::TABLE1.iter() {
            let col = &j["columns"][*key];
            for (_, k) in Table1Column::ROWS {
                assert!(col[k].is_number(), "{key}.{k}");
            }
        }
    }
}
