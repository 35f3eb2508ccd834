//! `execution-profile` — issue 8 §1 and §3 over the `missions` draws: the paper's cosine
//! reference against the trapezoidal velocity profile, and replanning under disturbances.
//!
//! # Setup
//! Every variant runs the same random goals and landmarks as [`missions`]
//! ([`missions::draws`], the same trial seeds for the same master seed), through the in-process
//! mission runner at 20 Hz with the geometric estimator and hold feedforward; the trials, their
//! statistics and the rows they share are `missions`' ([`run_batch`], [`Summary`]).
//!
//! **Profiles** (first table): `cosine` (the paper's, `f = 1`), `trapezoid` (the P3-DX's wheel
//! acceleration bound `a_max = 0.3 m/s²` from the robot profile, cruise at
//! [`TRAPEZOID_SPEED_FRACTION`]` = 0.9` of the wheel bound) and `trapezoid, a_max = 3 m/s²` (the
//! same with [`FAST_ACCEL_M_S2`], to show what the ≤ 1.25× aim needs), each without disturbance
//! (`K = I`) and under Table 1's Gaussian disturbance G with its calibrated input gains
//! (`K = 5·I`).
//!
//! **Replanning** (second table): the cosine profile under Table 1's G, P and C (calibrated,
//! `K = 5·I`), without and with replanning ([`ReplanPolicy::attempts`]`(`[`REPLAN_ATTEMPTS`]`)`,
//! default tolerances 5 mm / 0.25° on the estimate), and the trapezoid under G with replanning.
//!
//! Success is the `missions` criterion (ground truth: < 1 cm and < 0.5°, every primitive done).
//! The executed time is against the planner's bang-bang optimum, which assumes infinite
//! acceleration; the peak wheel acceleration is the largest change of a commanded wheel speed
//! between control ticks over the period.

use crate::missions::{
    self, Draw, SUCCESS_POSITION_M, SUCCESS_YAW_DEG, Summary, Trial, cells, run_batch,
    spread_cells, spread_json, summary_json, summary_rows,
};
use crate::plot::{self, PointGroup};
use crate::table::Table;
use crate::table1::DisturbanceKind;
use crate::{
    ExperimentError, ExperimentName, Outcome, Progress, RunOptions, Session, files_json, num,
};
use lodestar_algo::control::{Gains, Limits, TRAPEZOID_SPEED_FRACTION};
use lodestar_algo::mission::{MissionConfig, ReplanPolicy};
use lodestar_algo::sim::SimConfig;
use serde_json::json;

/// The faster base of the third profile variant, wheel acceleration m/s².
pub const FAST_ACCEL_M_S2: f64 = 3.0;
/// Corrective plans allowed in the replanning variants.
pub const REPLAN_ATTEMPTS: u32 = 3;
/// Trials when `--trials` is not given (as `missions`).
pub const DEFAULT_TRIALS: usize = 100;

/// The velocity profile of a variant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ProfileKind {
    /// The paper's cosine reference, `f = 1`.
    Cosine,
    /// The trapezoid with the P3-DX's acceleration bound.
    Trapezoid,
    /// The trapezoid with [`FAST_ACCEL_M_S2`].
    TrapezoidFast,
}

impl ProfileKind {
    /// The limits of this profile (P3-DX speed bound and half axle).
    pub fn limits(self) -> Limits {
        let base = Limits::default();
        match self {
            ProfileKind::Cosine => base,
            ProfileKind::Trapezoid => base.trapezoid(TRAPEZOID_SPEED_FRACTION),
            ProfileKind::TrapezoidFast => Limits {
                wheel_accel_max_m_s2: FAST_ACCEL_M_S2,
                ..base.trapezoid(TRAPEZOID_SPEED_FRACTION)
            },
        }
    }
}

/// One variant: profile, disturbance (`None` = ND, `K = I`; else `K = 5·I`), replanning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Variant {
    /// Key in the JSON.
    pub key: &'static str,
    /// Column header.
    pub header: &'static str,
    /// Velocity profile.
    pub profile: ProfileKind,
    /// Table 1's disturbance with its calibrated gains, or none.
    pub disturbance: Option<DisturbanceKind>,
    /// Replanning on.
    pub replan: bool,
}

const fn v(
    key: &'static str,
    header: &'static str,
    profile: ProfileKind,
    disturbance: Option<DisturbanceKind>,
    replan: bool,
) -> Variant {
    Variant {
        key,
        header,
        profile,
        disturbance,
        replan,
    }
}

use DisturbanceKind::{C, G, P};
use ProfileKind::{Cosine, Trapezoid, TrapezoidFast};

/// The profile table's variants, in column order.
pub const PROFILE_VARIANTS: [Variant; 6] = [
    v("cosine_ND", "cosine, ND", Cosine, None, false),
    v("trapezoid_ND", "trapezoid, ND", Trapezoid, None, false),
    v(
        "trapezoid3_ND",
        "trapezoid a=3, ND",
        TrapezoidFast,
        None,
        false,
    ),
    v("cosine_G", "cosine, G", Cosine, Some(G), false),
    v("trapezoid_G", "trapezoid, G", Trapezoid, Some(G), false),
    v(
        "trapezoid3_G",
        "trapezoid a=3, G",
        TrapezoidFast,
        Some(G),
        false,
    ),
];

/// The replanning table's variants, in column order.
pub const REPLAN_VARIANTS: [Variant; 7] = [
    v("cosine_G", "G", Cosine, Some(G), false),
    v("cosine_G_replan", "G, replan", Cosine, Some(G), true),
    v("cosine_P", "P", Cosine, Some(P), false),
    v("cosine_P_replan", "P, replan", Cosine, Some(P), true),
    v("cosine_C", "C", Cosine, Some(C), false),
    v("cosine_C_replan", "C, replan", Cosine, Some(C), true),
    v(
        "trapezoid_G_replan",
        "trapezoid, G, replan",
        Trapezoid,
        Some(G),
        true,
    ),
];

impl Variant {
    /// The mission configuration of this variant for `draw`.
    pub fn config(&self, draw: &Draw) -> MissionConfig {
        let (sim, gains) = match self.disturbance {
            None => (
                SimConfig {
                    seed: draw.sim_seed,
                    ..SimConfig::default()
                },
                Gains::PAPER_ND,
            ),
            Some(k) => (
                SimConfig {
                    disturbance: k.disturbance(),
                    disturbance_input: k.calibrated(),
                    seed: draw.sim_seed,
                    ..SimConfig::default()
                },
                Gains::PAPER_DISTURBED,
            ),
        };
        MissionConfig {
            goal: draw.goal,
            landmark: draw.landmark,
            gains,
            limits: self.profile.limits(),
            sim,
            replan: if self.replan {
                ReplanPolicy::attempts(REPLAN_ATTEMPTS)
            } else {
                ReplanPolicy::default()
            },
            ..MissionConfig::default()
        }
    }
}

/// Runs `variant` on `draw`.
pub fn run_trial(variant: &Variant, draw: &Draw) -> Trial {
    Trial::run(draw, variant.config(draw))
}

/// The results of one table: `(variant, summary, trials)` per column.
pub type Columns = Vec<(Variant, Summary, Vec<Trial>)>;

/// The results of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Results {
    /// The profile table.
    pub profiles: Columns,
    /// The replanning table.
    pub replan: Columns,
    /// Missions per variant.
    pub trials: usize,
}

/// Runs `trials` missions per variant (the `missions` draws of `seed`).
pub fn compute(trials: usize, seed: u64, progress: &Progress) -> Result<Results, ExperimentError> {
    let draws = missions::draws(seed, trials);
    let table = |vs: &[Variant]| -> Columns {
        vs.iter()
            .map(|var| {
                let (summary, ts) = run_batch(&draws, |d| var.config(d), progress);
                (*var, summary, ts)
            })
            .collect()
    };
    Ok(Results {
        profiles: table(&PROFILE_VARIANTS),
        replan: table(&REPLAN_VARIANTS),
        trials,
    })
}

fn table_of(title: String, cols: &Columns, replan: bool) -> Table {
    let mut header = vec!["statistic"];
    header.extend(cols.iter().map(|c| c.0.header));
    let mut t = Table::new(title, &header);
    let columns: Vec<&Summary> = cols.iter().map(|c| &c.1).collect();
    summary_rows(&mut t, &columns);
    t.row(
        "executed / optimal time mean",
        cells(&columns, |s| format!("{:.3}", s.time_ratio_mean)),
    );
    if replan {
        t.row(
            "executions per mission (mean)",
            cells(&columns, |s| format!("{:.2}", s.attempts_mean)),
        );
    } else {
        t.row(
            "peak wheel speed [m/s] median / p90 / max",
            cells(&columns, |s| spread_cells(&s.peak_wheel_m_s, 1.0)),
        );
        t.row(
            "peak wheel accel [m/s²] median / p90 / max",
            cells(&columns, |s| spread_cells(&s.peak_accel_m_s2, 1.0)),
        );
    }
    t.row(
        "time limit or refused",
        cells(&columns, |s| s.failed().to_string()),
    );
    t
}

/// The markdown tables.
pub fn markdown(r: &Results) -> String {
    let mut a = table_of(
        format!(
            "Execution profile: {} random missions per variant (the `missions` draws)",
            r.trials
        ),
        &r.profiles,
        false,
    );
    a.note(format!("P3-DX: v_max = 0.5 m/s, b = 0.179 m, a_max = 0.3 m/s² (profiles/p3dx.toml). cosine: the paper's reference, f = 1. trapezoid: a_max on the wheels (a_max/b in rotation), cruise at f = {TRAPEZOID_SPEED_FRACTION} of v_max (ω_max = v_max/b). 'a=3': the same with a_max = {FAST_ACCEL_M_S2} m/s². 20 Hz, geometric estimator, hold feedforward; ND with K = I, G = Table 1's Gaussian with its calibrated gains and K = 5·I."));
    a.note("The optimal time is the planner's bang-bang time (infinite acceleration). A rest-to-rest primitive under |v| ≤ V, |a| ≤ a cannot be faster than the trapezoid with f = 1, so at the P3-DX's 0.3 m/s² no profile that respects the acceleration bound reaches π/2, let alone 1.25: the cosine reaches π/2 only by commanding the peak accelerations in its column.");
    let mut b = table_of(
        format!(
            "Replanning: {} random missions per variant, without and with up to {REPLAN_ATTEMPTS} corrective plans",
            r.trials
        ),
        &r.replan,
        true,
    );
    b.note("Table 1's disturbances G, P, C with their calibrated gains, K = 5·I, cosine profile unless stated. Replanning: when the plan ends with the estimated pose (landmark reading + θ̂) more than 5 mm or 0.25° from the goal, plan from the estimate and execute, at most 3 times. Success against ground truth.");
    format!("{}\n{}", a.to_markdown(), b.to_markdown())
}

fn columns_json(cols: &Columns) -> serde_json::Value {
    let mut m = serde_json::Map::new();
    for (v, s, _) in cols {
        let mut c = summary_json(s);
        c.insert("failed".into(), json!(s.failed()));
        c.insert("time_ratio_mean".into(), num(s.time_ratio_mean));
        c.insert("peak_wheel_m_s".into(), spread_json(&s.peak_wheel_m_s));
        c.insert(
            "peak_wheel_accel_m_s2".into(),
            spread_json(&s.peak_accel_m_s2),
        );
        c.insert("executions_mean".into(), num(s.attempts_mean));
        m.insert(v.key.to_string(), serde_json::Value::Object(c));
    }
    serde_json::Value::Object(m)
}

/// The JSON object.
pub fn to_json(r: &Results, seed: u64, files: &[std::path::PathBuf]) -> serde_json::Value {
    json!({
        "experiment": ExperimentName::ExecutionProfile.as_str(),
        "seed": seed,
        "trials": r.trials,
        "success_criterion": {"position_m": SUCCESS_POSITION_M, "yaw_deg": SUCCESS_YAW_DEG},
        "profiles": columns_json(&r.profiles),
        "replanning": columns_json(&r.replan),
        "files": files_json(files),
    })
}

/// `lodestar experiment execution-profile` (`--trials`, default [`DEFAULT_TRIALS`]).
pub fn run(opts: &RunOptions) -> Result<Outcome, ExperimentError> {
    let mut s = Session::new(ExperimentName::ExecutionProfile, opts)?;
    let n_var = PROFILE_VARIANTS.len() + REPLAN_VARIANTS.len();
    let r = s.compute(s.trials() * n_var, compute)?;
    s.svg("execution_profile_time.svg", || {
        let groups: Vec<PointGroup> = r.profiles[..3]
            .iter()
            .map(|(v, _, ts)| PointGroup {
                label: v.header.to_string(),
                points: ts
                    .iter()
                    .map(|t| (t.peak_accel_m_s2, t.time_ratio()))
                    .collect(),
            })
            .collect();
        plot::scatter(
            "Execution profile (ND): executed / optimal time against peak wheel acceleration",
            "peak commanded wheel acceleration [m/s²]",
            "executed / optimal time",
            &groups,
        )
    })?;
    Ok(s.outcome(&r, markdown, to_json))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trapezoid_is_accurate_within_its_bounds_and_replanning_does_not_lose_successes() {
        let r = compute(4, 3, &Progress::hidden()).unwrap();
        let get = |cols: &Columns, k: &str| cols.iter().find(|c| c.0.key == k).unwrap().1.clone();
        let cos = get(&r.profiles, "cosine_ND");
        let trap = get(&r.profiles, "trapezoid_ND");
        assert_eq!(trap.success_rate, 1.0, "{trap:?}");
        assert!(trap.position_error_m.max <= cos.position_error_m.max.max(1e-6));
        assert!(trap.peak_wheel_m_s.max <= TRAPEZOID_SPEED_FRACTION * 0.5 + 1e-9);
        assert!(trap.peak_accel_m_s2.max <= 0.3 + 1e-9, "{trap:?}");
        let fast = get(&r.profiles, "trapezoid3_ND");
        assert!(fast.time_ratio_mean < cos.time_ratio_mean);
        for k in ["G", "P", "C"] {
            let off = get(&r.replan, &format!("cosine_{k}"));
            let on = get(&r.replan, &format!("cosine_{k}_replan"));
            assert!(on.success_rate >= off.success_rate, "{k}: {off:?} {on:?}");
        }
    }

    /// Prints the tables (`cargo test -p lodestar-experiments --release -- --ignored
    /// --nocapture print_execution_profile`).
    #[test]
    #[ignore]
    fn print_execution_profile() {
        let r = compute(DEFAULT_TRIALS, 1, &Progress::hidden()).unwrap();
        println!("{}", markdown(&r));
    }
}
