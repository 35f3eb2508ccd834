//! `missions` — lodestar's own experiment: random goals and landmark positions through the
//! in-process mission runner ([`lodestar_algo::mission::run`]): plan → references → simulator →
//! reading → θ estimator → controller, until the plan is done.
//!
//! # Setup
//! - Trial `i` draws, from its own seed: a goal in the REP-103 start frame at a distance
//!   `U[0.5, 4] m`, bearing and yaw `U(−π, π]`; a landmark at a distance `U[1, 5] m` from the
//!   start, bearing `U(−π, π]`, redrawn until it is at least 1 m from the goal.
//! - Every variant runs the same goals and landmarks: `closed_ND` (closed loop, no disturbance,
//!   `K = I`), `closed_G` (closed loop, Table 1's Gaussian disturbance G with its calibrated input
//!   gains, `K = 5·I`), `open_G` (the references' nominal commands, no feedback, same G). The
//!   mission runner's defaults otherwise: P3-DX limits, 20 Hz (the paper's simulations), the
//!   geometric estimator, hold feedforward.
//! - Success: the mission ended (every primitive done) with the final position within
//!   [`SUCCESS_POSITION_M`] and the heading within [`SUCCESS_YAW_DEG`] of the goal (ground truth),
//!   the closed-loop criterion of issue 3 §6.
//!
//! The batch of missions — [`draws`], [`Trial`], [`Summary`], [`run_batch`] and the table rows
//! and JSON they share — serves [`execution_profile`](crate::execution_profile) too.
//!
//! The paper has no such experiment; its robot (Section 9) ended "within a few cm in x, y and
//! centiradians in ϕ" of its goals.

use crate::plot::{self, PointGroup};
use crate::stats::Spread;
use crate::table::{Table, fmt_num};
use crate::table1::DisturbanceKind;
use crate::{
    ExperimentError, ExperimentName, Outcome, Progress, RunOptions, Session, files_json, num,
    trial_seeds,
};
use lodestar_algo::control::{Gains, Mode};
use lodestar_algo::geometry::frames::{Rep103Point, Rep103Pose};
use lodestar_algo::mission::{self, MissionConfig};
use lodestar_algo::sim::SimConfig;
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::json;
use std::f64::consts::PI;

/// Success threshold on the final position error, metres (issue 3 §6: 1 cm).
pub const SUCCESS_POSITION_M: f64 = 0.01;
/// Success threshold on the final heading error, degrees (issue 3 §6: 0.5°).
pub const SUCCESS_YAW_DEG: f64 = 0.5;
/// A looser threshold, metres: the paper's robot ended "within a few cm" (Section 9).
pub const NEAR_POSITION_M: f64 = 0.05;
/// A looser threshold, degrees: the paper's robot ended within "centiradians" (Section 9).
pub const NEAR_YAW_DEG: f64 = 3.0;

/// One random mission: goal and landmark (REP-103 start frame) and the simulator's seed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Draw {
    /// The goal.
    pub goal: Rep103Pose,
    /// The landmark.
    pub landmark: Rep103Point,
    /// The simulator's seed.
    pub sim_seed: u64,
}

impl Draw {
    /// The draw of a trial seed (see the module docs).
    pub fn from_seed(seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let r = rng.random_range(0.5..4.0);
        let b: f64 = rng.random_range(-PI..PI);
        let yaw = rng.random_range(-PI..PI);
        let goal = Rep103Pose::new(r * b.cos(), r * b.sin(), yaw);
        let mut landmark = Rep103Point::new(0.0, 0.0);
        for _ in 0..1000 {
            let rl = rng.random_range(1.0..5.0);
            let bl: f64 = rng.random_range(-PI..PI);
            landmark = Rep103Point::new(rl * bl.cos(), rl * bl.sin());
            if (landmark.x_m - goal.x_m).hypot(landmark.y_m - goal.y_m) >= 1.0 {
                break;
            }
        }
        Self {
            goal,
            landmark,
            sim_seed: rng.next_u64(),
        }
    }
}

/// The variants, in table order: `(key, header)`.
pub const VARIANTS: [(&str, &str); 3] = [
    ("closed_ND", "closed loop, ND"),
    ("closed_G", "closed loop, G"),
    ("open_G", "open loop, G"),
];

/// The mission configuration of variant `key` for `draw`.
pub fn config(key: &str, draw: &Draw) -> MissionConfig {
    let g = DisturbanceKind::G;
    let disturbed = SimConfig {
        disturbance: g.disturbance(),
        disturbance_input: g.calibrated(),
        seed: draw.sim_seed,
        ..SimConfig::default()
    };
    let base = MissionConfig {
        goal: draw.goal,
        landmark: draw.landmark,
        ..MissionConfig::default()
    };
    match key {
        "closed_G" => MissionConfig {
            sim: disturbed,
            gains: Gains::PAPER_DISTURBED,
            ..base
        },
        "open_G" => MissionConfig {
            sim: disturbed,
            mode: Mode::OpenLoop,
            ..base
        },
        _ => MissionConfig {
            sim: SimConfig {
                seed: draw.sim_seed,
                ..SimConfig::default()
            },
            ..base
        },
    }
}

/// The outcome of one mission (of `missions` or of `execution-profile`).
#[derive(Debug, Clone, PartialEq)]
pub struct Trial {
    /// The draw.
    pub draw: Draw,
    /// `None` if the mission could not run (the runner's error), else the numbers below.
    pub error: Option<String>,
    /// Every primitive (of the last attempt) ended, not the time limit.
    pub done: bool,
    /// Final position error (ground truth), metres.
    pub position_error_m: f64,
    /// Final heading error (ground truth), degrees (absolute).
    pub yaw_error_deg: f64,
    /// Executed time, seconds.
    pub executed_time_s: f64,
    /// The planner's optimal time, seconds.
    pub optimal_time_s: f64,
    /// Peak commanded wheel speed, m/s.
    pub peak_wheel_m_s: f64,
    /// Peak commanded wheel acceleration, m/s².
    pub peak_accel_m_s2: f64,
    /// Executions (1 + corrective plans).
    pub attempts: usize,
}

impl Trial {
    /// Runs the mission `cfg`, made for `draw`, through the mission runner.
    pub fn run(draw: &Draw, cfg: MissionConfig) -> Self {
        match mission::run(cfg) {
            Ok(r) => Trial {
                draw: *draw,
                error: None,
                done: r.outcome == mission::Outcome::Done,
                position_error_m: r.position_error_m,
                yaw_error_deg: r.yaw_error_rad.abs().to_degrees(),
                executed_time_s: r.executed_time_s,
                optimal_time_s: r.optimal_time_s,
                peak_wheel_m_s: r.peak_wheel_speed_m_s,
                peak_accel_m_s2: r.peak_wheel_accel_m_s2,
                attempts: r.attempts.len(),
            },
            Err(e) => Trial {
                draw: *draw,
                error: Some(e.to_string()),
                done: false,
                position_error_m: f64::NAN,
                yaw_error_deg: f64::NAN,
                executed_time_s: f64::NAN,
                optimal_time_s: f64::NAN,
                peak_wheel_m_s: f64::NAN,
                peak_accel_m_s2: f64::NAN,
                attempts: 0,
            },
        }
    }

    /// Executed / optimal time.
    pub fn time_ratio(&self) -> f64 {
        self.executed_time_s / self.optimal_time_s
    }

    /// Whether the mission met the success criterion.
    pub fn success(&self) -> bool {
        self.error.is_none()
            && self.done
            && self.position_error_m < SUCCESS_POSITION_M
            && self.yaw_error_deg < SUCCESS_YAW_DEG
    }

    /// Whether the mission ended within the looser [`NEAR_POSITION_M`] and [`NEAR_YAW_DEG`].
    pub fn near(&self) -> bool {
        self.error.is_none()
            && self.done
            && self.position_error_m < NEAR_POSITION_M
            && self.yaw_error_deg < NEAR_YAW_DEG
    }
}

/// Runs variant `key` on `draw`.
pub fn run_trial(key: &str, draw: &Draw) -> Trial {
    Trial::run(draw, config(key, draw))
}

/// The statistics of one variant over its missions.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// Successful missions / missions.
    pub success_rate: f64,
    /// Missions within the looser thresholds / missions.
    pub near_rate: f64,
    /// Missions stopped by the time limit.
    pub time_limit: usize,
    /// Missions the runner refused.
    pub errors: usize,
    /// Final position error, metres.
    pub position_error_m: Spread,
    /// Final heading error, degrees.
    pub yaw_error_deg: Spread,
    /// Executed time / optimal time.
    pub time_ratio: Spread,
    /// Mean executed / optimal time.
    pub time_ratio_mean: f64,
    /// Peak wheel speed per mission, m/s.
    pub peak_wheel_m_s: Spread,
    /// Peak wheel acceleration per mission, m/s².
    pub peak_accel_m_s2: Spread,
    /// Mean executions per mission.
    pub attempts_mean: f64,
}

impl Summary {
    /// The statistics of `trials` (the errors and times over the missions the runner ran).
    pub fn of(trials: &[Trial]) -> Self {
        let ok: Vec<&Trial> = trials.iter().filter(|t| t.error.is_none()).collect();
        let col = |f: fn(&Trial) -> f64| ok.iter().map(|t| f(t)).collect::<Vec<f64>>();
        let n = trials.len().max(1) as f64;
        let ratios = col(Trial::time_ratio);
        Summary {
            success_rate: trials.iter().filter(|t| t.success()).count() as f64 / n,
            near_rate: trials.iter().filter(|t| t.near()).count() as f64 / n,
            time_limit: ok.iter().filter(|t| !t.done).count(),
            errors: trials.len() - ok.len(),
            position_error_m: Spread::of(&col(|t| t.position_error_m)),
            yaw_error_deg: Spread::of(&col(|t| t.yaw_error_deg)),
            time_ratio_mean: ratios.iter().sum::<f64>() / ratios.len().max(1) as f64,
            time_ratio: Spread::of(&ratios),
            peak_wheel_m_s: Spread::of(&col(|t| t.peak_wheel_m_s)),
            peak_accel_m_s2: Spread::of(&col(|t| t.peak_accel_m_s2)),
            attempts_mean: ok.iter().map(|t| t.attempts as f64).sum::<f64>()
                / ok.len().max(1) as f64,
        }
    }

    /// Missions stopped by the time limit or refused by the runner.
    pub fn failed(&self) -> usize {
        self.time_limit + self.errors
    }
}

/// The draws of a run: one per trial seed of `seed` (stream 0), shared by every variant and by
/// `execution-profile`.
pub fn draws(seed: u64, trials: usize) -> Vec<Draw> {
    trial_seeds(seed, 0, trials)
        .into_iter()
        .map(Draw::from_seed)
        .collect()
}

/// Runs one variant, the mission `config` makes of each draw, over `draws`: its statistics and
/// its trials (in draw order), advancing `progress` once per mission.
pub fn run_batch(
    draws: &[Draw],
    config: impl Fn(&Draw) -> MissionConfig,
    progress: &Progress,
) -> (Summary, Vec<Trial>) {
    let trials: Vec<Trial> = draws
        .iter()
        .map(|d| {
            let t = Trial::run(d, config(d));
            progress.inc();
            t
        })
        .collect();
    (Summary::of(&trials), trials)
}

/// The results of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Results {
    /// `(key, summary, trials)` per variant, in [`VARIANTS`] order.
    pub variants: Vec<(&'static str, Summary, Vec<Trial>)>,
    /// Missions per variant.
    pub trials: usize,
}

/// Runs `trials` random missions per variant, seeded from `seed`.
pub fn compute(trials: usize, seed: u64, progress: &Progress) -> Result<Results, ExperimentError> {
    let draws = draws(seed, trials);
    let variants = VARIANTS
        .iter()
        .map(|&(key, _)| {
            let (summary, ts) = run_batch(&draws, |d| config(key, d), progress);
            (key, summary, ts)
        })
        .collect();
    Ok(Results { variants, trials })
}

/// A cell `median / p90 / max` of `s` times `scale`.
pub(crate) fn spread_cells(s: &Spread, scale: f64) -> String {
    format!(
        "{} / {} / {}",
        fmt_num(s.median * scale),
        fmt_num(s.p90 * scale),
        fmt_num(s.max * scale)
    )
}

/// One cell per column: `f` of its summary.
pub(crate) fn cells(columns: &[&Summary], f: impl Fn(&Summary) -> String) -> Vec<String> {
    columns.iter().map(|s| f(s)).collect()
}

/// Appends the rows every table of mission batches starts with: success, near, final position
/// and heading errors, executed / optimal time (one column per summary).
pub(crate) fn summary_rows(t: &mut Table, columns: &[&Summary]) {
    t.row(
        format!("success (< {SUCCESS_POSITION_M} m and < {SUCCESS_YAW_DEG}°)"),
        cells(columns, |s| format!("{:.0} %", 100.0 * s.success_rate)),
    );
    t.row(
        format!("within {NEAR_POSITION_M} m and {NEAR_YAW_DEG}°"),
        cells(columns, |s| format!("{:.0} %", 100.0 * s.near_rate)),
    );
    t.row(
        "final position error [mm] median / p90 / max",
        cells(columns, |s| spread_cells(&s.position_error_m, 1000.0)),
    );
    t.row(
        "final heading error [°] median / p90 / max",
        cells(columns, |s| spread_cells(&s.yaw_error_deg, 1.0)),
    );
    t.row(
        "executed / optimal time median / p90 / max",
        cells(columns, |s| spread_cells(&s.time_ratio, 1.0)),
    );
}

/// The markdown table.
pub fn markdown(r: &Results) -> String {
    let mut header = vec!["statistic"];
    header.extend(VARIANTS.iter().map(|v| v.1));
    let mut t = Table::new(
        format!(
            "Missions: {} random goals and landmarks per variant",
            r.trials
        ),
        &header,
    );
    let columns: Vec<&Summary> = r.variants.iter().map(|v| &v.1).collect();
    summary_rows(&mut t, &columns);
    t.row(
        "stopped by the time limit",
        cells(&columns, |s| s.time_limit.to_string()),
    );
    t.row(
        "refused by the runner",
        cells(&columns, |s| s.errors.to_string()),
    );
    t.note("Goals at 0.5–4 m, any bearing and yaw; landmark 1–5 m from the start, ≥ 1 m from the goal (REP-103 start frame). 20 Hz, P3-DX limits, geometric estimator; G = Table 1's Gaussian disturbance with its calibrated gains, K = 5·I closed loop; ND with K = I. Errors against ground truth.");
    t.note("The optimal time is the planner's bang-bang time; the references' cosine profiles alone take π/2 of it on every primitive, plus the settling the executor allows.");
    t.to_markdown()
}

/// A spread as `{"median", "p90", "max"}`.
pub(crate) fn spread_json(s: &Spread) -> serde_json::Value {
    json!({"median": num(s.median), "p90": num(s.p90), "max": num(s.max)})
}

/// The statistics [`summary_rows`] shows, as JSON: `success_rate`, `near_rate`,
/// `position_error_m`, `yaw_error_deg`, `time_ratio` (callers add their own).
pub(crate) fn summary_json(s: &Summary) -> serde_json::Map<String, serde_json::Value> {
    let mut m = serde_json::Map::new();
    m.insert("success_rate".into(), num(s.success_rate));
    m.insert("near_rate".into(), num(s.near_rate));
    m.insert("position_error_m".into(), spread_json(&s.position_error_m));
    m.insert("yaw_error_deg".into(), spread_json(&s.yaw_error_deg));
    m.insert("time_ratio".into(), spread_json(&s.time_ratio));
    m
}

/// The JSON object.
pub fn to_json(r: &Results, seed: u64, files: &[std::path::PathBuf]) -> serde_json::Value {
    let mut m = serde_json::Map::new();
    for (key, s, _) in &r.variants {
        let mut v = summary_json(s);
        v.insert("time_limit".into(), json!(s.time_limit));
        v.insert("errors".into(), json!(s.errors));
        m.insert((*key).to_string(), serde_json::Value::Object(v));
    }
    json!({
        "experiment": ExperimentName::Missions.as_str(),
        "seed": seed,
        "trials": r.trials,
        "success_criterion": {"position_m": SUCCESS_POSITION_M, "yaw_deg": SUCCESS_YAW_DEG},
        "near_criterion": {"position_m": NEAR_POSITION_M, "yaw_deg": NEAR_YAW_DEG},
        "variants": m,
        "files": files_json(files),
    })
}

/// `lodestar experiment missions`.
pub fn run(opts: &RunOptions) -> Result<Outcome, ExperimentError> {
    let mut s = Session::new(ExperimentName::Missions, opts)?;
    let r = s.compute(s.trials() * VARIANTS.len(), compute)?;
    for (key, _, ts) in &r.variants {
        let errs: Vec<f64> = ts.iter().map(|t| t.position_error_m.log10()).collect();
        s.svg(&format!("missions_{key}_position_error.svg"), || {
            plot::histogram(
                &format!("Missions ({key}): final position error"),
                "log10(final position error [m])",
                &errs,
                20,
            )
        })?;
    }
    s.svg("missions_time.svg", || {
        let groups: Vec<PointGroup> = r
            .variants
            .iter()
            .map(|(key, _, ts)| PointGroup {
                label: (*key).to_string(),
                points: ts
                    .iter()
                    .map(|t| (t.optimal_time_s, t.executed_time_s))
                    .collect(),
            })
            .collect();
        plot::scatter(
            "Missions: executed against optimal time",
            "optimal time [s]",
            "executed time [s]",
            &groups,
        )
    })?;
    s.svg("missions_goals.svg", || {
        let (key, _, ts) = &r.variants[1];
        let pick = |ok: bool| -> Vec<(f64, f64)> {
            ts.iter()
                .filter(|t| t.near() == ok)
                .map(|t| (t.draw.goal.x_m, t.draw.goal.y_m))
                .collect()
        };
        plot::scatter(
            &format!("Missions ({key}): goals by outcome (REP-103 start frame)"),
            "x [m] (forward)",
            "y [m] (left)",
            &[
                PointGroup {
                    label: format!("goal reached within {NEAR_POSITION_M} m, {NEAR_YAW_DEG}°"),
                    points: pick(true),
                },
                PointGroup {
                    label: "goal missed".into(),
                    points: pick(false),
                },
                PointGroup {
                    label: "landmarks".into(),
                    points: ts
                        .iter()
                        .map(|t| (t.draw.landmark.x_m, t.draw.landmark.y_m))
                        .collect(),
                },
            ],
        )
    })?;
    Ok(s.outcome(&r, markdown, to_json))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_are_deterministic_and_keep_the_landmark_off_the_goal() {
        for s in 0..50 {
            let d = Draw::from_seed(s);
            assert_eq!(d, Draw::from_seed(s));
            let r = d.goal.x_m.hypot(d.goal.y_m);
            assert!((0.5..4.0).contains(&r));
            let gl = (d.landmark.x_m - d.goal.x_m).hypot(d.landmark.y_m - d.goal.y_m);
            assert!(gl >= 1.0, "{d:?}");
        }
    }

    #[test]
    fn closed_loop_without_disturbance_succeeds_and_beats_open_loop() {
        let p = Progress::hidden();
        let r = compute(6, 2, &p).unwrap();
        let nd = &r.variants[0];
        assert_eq!(nd.0, "closed_ND");
        assert_eq!(nd.1.errors, 0);
        assert!(nd.1.success_rate >= 0.99, "{:?}", nd.1);
        let closed = &r.variants[1].1;
        let open = &r.variants[2].1;
        assert!(
            closed.position_error_m.median < open.position_error_m.median,
            "closed {:?} open {:?}",
            closed.position_error_m,
            open.position_error_m
        );
    }

    /// Prints the table (`cargo test -p lodestar-experiments -- --ignored --nocapture
    /// print_missions`).
    #[test]
    #[ignore]
    fn print_missions() {
        let p = Progress::hidden();
        let r = compute(100, 1, &p).unwrap();
        println!("{}", markdown(&r));
        for (k, _, ts) in &r.variants {
            for t in ts.iter().filter(|t| !t.success()).take(5) {
                println!("{k}: {t:?}");
            }
        }
    }
}
