//! # lodestar-experiments
//!
//! The paper's experiments (Section 8) and lodestar's own, over the pure algorithm library
//! [`lodestar_algo`]. Each experiment runs deterministically from a seed, prints a markdown table
//! of our numbers beside the paper's published ones, returns the same numbers as one JSON object,
//! and writes SVG plots in the style of the paper's figures.
//!
//! Everything inside works in the **paper's frames** (realistic space: +y along the start heading;
//! reduced space: the robot frame with +y ahead): the paper's metrics are defined there, and the
//! tables say so in their captions.
//!
//! # Layout
//! - [`ExperimentName`]: the registry; [`run`] dispatches on it.
//! - [`estimator_rate`] (Section 8.1, Figure 6), [`table1`] (Section 8.2, Table 1), [`table2`]
//!   (Section 8.3, Table 2), [`missions`] (random goals through the mission runner; its batch of
//!   missions also serves [`execution_profile`]), [`estimator_noise`].
//! - [`paper`]: the published numbers, as constants with their source.
//! - [`euler`]: the forward-Euler plant, our hypothesis of the paper's simulator.
//! - [`table`]: the markdown writer; [`plot`]: SVG plots; [`progress`]: the progress bar;
//!   [`stats`]: MSE, MAE, quantiles.
//!
//! # Determinism
//! Every random draw comes from `ChaCha8Rng::seed_from_u64`: trial `i` of a run with seed `S`
//! gets its own seed from [`trial_seeds`], so the same seed gives byte-identical tables, JSON and
//! SVG files.
#![forbid(unsafe_code)]

pub mod estimator_noise;
pub mod estimator_rate;
pub mod euler;
pub mod execution_profile;
pub mod missions;
pub mod paper;
pub mod plot;
pub mod progress;
pub mod stats;
pub mod table;
pub mod table1;
pub mod table2;

use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;

pub use progress::{Progress, ProgressMode};

/// Why an experiment could not run or finish.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    /// The options are out of range (e.g. zero trials).
    #[error("invalid option: {0}")]
    InvalidOption(String),
    /// A file or directory could not be written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A plot could not be rendered.
    #[error("cannot render a plot: {0}")]
    Plot(String),
    /// The simulator rejected its configuration or a step.
    #[error(transparent)]
    Sim(#[from] lodestar_algo::sim::SimError),
    /// References or gains were rejected by the control module.
    #[error(transparent)]
    Reference(#[from] lodestar_algo::control::ReferenceError),
    /// Anything else the algorithm library reported.
    #[error("{0}")]
    Algo(String),
}

/// The registered experiments.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ExperimentName {
    /// Section 8.1: the θ estimator at 20 / 4 / 1 Hz (Figure 6).
    EstimatorRate,
    /// Section 8.2: the straight-line controller under disturbances (Table 1).
    Table1,
    /// Section 8.3: straight line vs half circle, odometry vs geometric heading (Table 2).
    Table2,
    /// Random goals and landmarks through the in-process mission runner.
    Missions,
    /// Issue 8 §2: paper's θ estimator vs odometry vs the fused estimator under laser noise.
    EstimatorNoise,
    /// Issue 8 §1 and §3: cosine vs trapezoidal velocity profile, and replanning, over the
    /// `missions` draws.
    ExecutionProfile,
}

impl ExperimentName {
    /// Every experiment, in the order `lodestar experiment --help` lists them.
    pub const ALL: [ExperimentName; 6] = [
        ExperimentName::EstimatorRate,
        ExperimentName::Table1,
        ExperimentName::Table2,
        ExperimentName::Missions,
        ExperimentName::EstimatorNoise,
        ExperimentName::ExecutionProfile,
    ];

    /// The command-line name (`estimator-rate`, `table1`, `table2`, `missions`).
    pub const fn as_str(self) -> &'static str {
        match self {
            ExperimentName::EstimatorRate => "estimator-rate",
            ExperimentName::Table1 => "table1",
            ExperimentName::Table2 => "table2",
            ExperimentName::Missions => "missions",
            ExperimentName::EstimatorNoise => "estimator-noise",
            ExperimentName::ExecutionProfile => "execution-profile",
        }
    }

    /// One line saying what the experiment reproduces.
    pub const fn summary(self) -> &'static str {
        match self {
            ExperimentName::EstimatorRate => {
                "Section 8.1 / Figure 6: geometric θ estimator at 20, 4 and 1 Hz on a noisy straight drive"
            }
            ExperimentName::Table1 => {
                "Section 8.2 / Table 1: straight-line controller, open vs closed loop under G, P, C (+NM)"
            }
            ExperimentName::Table2 => {
                "Section 8.3 / Table 2: straight line vs half circle, final heading by odometry vs geometric"
            }
            ExperimentName::Missions => {
                "random goals and landmarks through the mission runner: success, errors, time"
            }
            ExperimentName::EstimatorNoise => {
                "issue 8 §2: paper's θ estimator vs odometry vs fused, detector readings, G/P/C"
            }
            ExperimentName::ExecutionProfile => {
                "issue 8 §1/§3: cosine vs trapezoid profile (time, error, wheel peaks); replanning"
            }
        }
    }

    /// The number of trials when `--trials` is not given.
    pub const fn default_trials(self) -> usize {
        match self {
            ExperimentName::EstimatorRate => 30,
            ExperimentName::Table1 => 30,
            ExperimentName::Table2 => 30,
            ExperimentName::Missions => 100,
            ExperimentName::EstimatorNoise => 30,
            ExperimentName::ExecutionProfile => 100,
        }
    }

    /// Parses a command-line name; `None` if unknown.
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|n| n.as_str() == s)
    }

    /// The names, comma-separated (for error messages).
    pub fn list() -> String {
        Self::ALL.map(|n| n.as_str()).join(", ")
    }
}

impl std::fmt::Display for ExperimentName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// How to run an experiment.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOptions {
    /// Number of trials (random repetitions); `None` = the experiment's default.
    pub trials: Option<usize>,
    /// The master seed.
    pub seed: u64,
    /// Where plots are written (created if missing); `None` = write no files.
    pub out_dir: Option<PathBuf>,
    /// Progress bar on stderr or not.
    pub progress: ProgressMode,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            trials: None,
            seed: 1,
            out_dir: None,
            progress: ProgressMode::Hidden,
        }
    }
}

impl RunOptions {
    /// The number of trials for experiment `name`, checked to be at least 1.
    pub fn trials_for(&self, name: ExperimentName) -> Result<usize, ExperimentError> {
        match self.trials {
            Some(0) => Err(ExperimentError::InvalidOption(
                "--trials must be at least 1".into(),
            )),
            Some(n) => Ok(n),
            None => Ok(name.default_trials()),
        }
    }
}

/// What an experiment produced.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// The experiment.
    pub name: ExperimentName,
    /// The tables (markdown), ready to print or paste into the README.
    pub markdown: String,
    /// The same numbers as one JSON object.
    pub json: serde_json::Value,
    /// The files written (plots), in the order written.
    pub files: Vec<PathBuf>,
}

/// Runs one experiment.
pub fn run(name: ExperimentName, opts: &RunOptions) -> Result<Outcome, ExperimentError> {
    match name {
        ExperimentName::EstimatorRate => estimator_rate::run(opts),
        ExperimentName::Table1 => table1::run(opts),
        ExperimentName::Table2 => table2::run(opts),
        ExperimentName::Missions => missions::run(opts),
        ExperimentName::EstimatorNoise => estimator_noise::run(opts),
        ExperimentName::ExecutionProfile => execution_profile::run(opts),
    }
}

/// The per-trial seeds of a run: `n` values drawn from `ChaCha8Rng::seed_from_u64(seed)` on the
/// ChaCha stream `stream` (one stream per experiment or variant, so that adding a variant never
/// changes another's draws).
pub fn trial_seeds(seed: u64, stream: u64, n: usize) -> Vec<u64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    (0..n).map(|_| rng.next_u64()).collect()
}

/// One run of an experiment from its [`RunOptions`]: the number of trials, the progress bar, the
/// plots written, and at the end its [`Outcome`].
pub(crate) struct Session<'a> {
    name: ExperimentName,
    opts: &'a RunOptions,
    /// The number of trials (`--trials`, or the experiment's default).
    trials: usize,
    files: Vec<PathBuf>,
}

impl<'a> Session<'a> {
    /// A run of `name` with `opts` (the trials checked to be at least 1).
    pub(crate) fn new(name: ExperimentName, opts: &'a RunOptions) -> Result<Self, ExperimentError> {
        Ok(Self {
            name,
            opts,
            trials: opts.trials_for(name)?,
            files: Vec::new(),
        })
    }

    /// The number of trials.
    pub(crate) fn trials(&self) -> usize {
        self.trials
    }

    /// Runs the experiment's `compute(trials, seed, progress)` under a progress bar of `steps`
    /// steps labelled with the experiment's name.
    pub(crate) fn compute<R>(
        &self,
        steps: usize,
        compute: fn(usize, u64, &Progress) -> Result<R, ExperimentError>,
    ) -> Result<R, ExperimentError> {
        let progress = Progress::new(self.opts.progress, steps as u64, self.name.as_str());
        let r = compute(self.trials, self.opts.seed, &progress)?;
        progress.finish();
        Ok(r)
    }

    /// Writes the SVG `svg` renders as `name` into the output directory, if the run has one
    /// (rendering it only then), and records the path.
    pub(crate) fn svg(
        &mut self,
        name: &str,
        svg: impl FnOnce() -> Result<String, ExperimentError>,
    ) -> Result<(), ExperimentError> {
        if let Some(dir) = &self.opts.out_dir {
            let text = svg()?;
            self.files.push(plot::write_svg(dir, name, &text)?);
        }
        Ok(())
    }

    /// The outcome: the experiment's `markdown` and `to_json(results, seed, files)` of `r`, and
    /// the plots written.
    pub(crate) fn outcome<R>(
        self,
        r: &R,
        markdown: fn(&R) -> String,
        to_json: fn(&R, u64, &[PathBuf]) -> serde_json::Value,
    ) -> Outcome {
        Outcome {
            name: self.name,
            markdown: markdown(r),
            json: to_json(r, self.opts.seed, &self.files),
            files: self.files,
        }
    }
}

/// The `"files"` entry of an experiment's JSON: the paths written, as strings.
pub(crate) fn files_json(files: &[PathBuf]) -> serde_json::Value {
    files.iter().map(|p| p.display().to_string()).collect()
}

/// The root of an increasing `f` on `[lo, hi]` by 50 bisection steps (`lo` if `f(lo) ≥ 0`, `hi`
/// if `f(hi) ≤ 0`): how the calibrations fit a gain to one of the paper's numbers.
pub(crate) fn bisect<E>(
    mut f: impl FnMut(f64) -> Result<f64, E>,
    lo: f64,
    hi: f64,
) -> Result<f64, E> {
    if f(lo)? >= 0.0 {
        return Ok(lo);
    }
    if f(hi)? <= 0.0 {
        return Ok(hi);
    }
    let (mut lo, mut hi) = (lo, hi);
    for _ in 0..50 {
        let mid = 0.5 * (lo + hi);
        if f(mid)? < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(0.5 * (lo + hi))
}

/// A JSON number that is `null` when not finite (JSON has no NaN).
pub(crate) fn num(x: f64) -> serde_json::Value {
    serde_json::Number::from_f64(x).map_or(serde_json::Value::Null, serde_json::Value::Number)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for n in ExperimentName::ALL {
            assert_eq!(ExperimentName::parse(n.as_str()), Some(n));
            assert!(n.default_trials() >= 1);
        }
        assert_eq!(ExperimentName::parse("table3"), None);
        assert_eq!(
            ExperimentName::list(),
            "estimator-rate, table1, table2, missions, estimator-noise, execution-profile"
        );
    }

    #[test]
    fn trial_seeds_are_deterministic_and_distinct() {
        let a = trial_seeds(7, 0, 5);
        assert_eq!(a, trial_seeds(7, 0, 5));
        assert_ne!(a, trial_seeds(8, 0, 5));
        assert_ne!(a, trial_seeds(7, 1, 5));
        assert_eq!(&trial_seeds(7, 0, 3)[..], &a[..3]);
    }

    /// Every experiment, run twice with the same seed into two directories, gives identical
    /// tables, JSON (but for the paths) and SVG bytes; another seed changes the JSON.
    #[test]
    fn same_seed_gives_byte_identical_outputs() {
        let base =
            std::env::temp_dir().join(format!("lodestar-experiments-{}", std::process::id()));
        for name in ExperimentName::ALL {
            let opts = |dir: &str, seed: u64| RunOptions {
                trials: Some(2),
                seed,
                out_dir: Some(base.join(name.as_str()).join(dir)),
                progress: ProgressMode::Hidden,
            };
            let a = run(name, &opts("a", 3)).unwrap();
            let b = run(name, &opts("b", 3)).unwrap();
            assert_eq!(a.markdown, b.markdown, "{name}");
            let strip = |mut j: serde_json::Value| {
                j["files"] = serde_json::Value::Null;
                j
            };
            assert_eq!(strip(a.json.clone()), strip(b.json.clone()), "{name}");
            assert!(!a.files.is_empty(), "{name}: no plots");
            assert_eq!(a.files.len(), b.files.len());
            for (fa, fb) in a.files.iter().zip(&b.files) {
                assert_eq!(fa.file_name(), fb.file_name());
                let (ba, bb) = (std::fs::read(fa).unwrap(), std::fs::read(fb).unwrap());
                assert!(ba.starts_with(b"<svg"), "{}", fa.display());
                assert_eq!(ba, bb, "{}", fa.display());
            }
            let c = run(name, &opts("c", 4)).unwrap();
            assert_ne!(strip(a.json), strip(c.json), "{name}: the seed is ignored");
        }
        let _ = std::fs::remove_dir_all(&base);
    }

    /// Renders every experiment's tables and plots with the default trials into
    /// `$TMPDIR/lodestar-experiments-plots` (`cargo test -p lodestar-experiments --release --
    /// --ignored --nocapture render_all`).
    #[test]
    #[ignore]
    fn render_all() {
        let dir = std::env::temp_dir().join("lodestar-experiments-plots");
        for name in ExperimentName::ALL {
            let o = run(
                name,
                &RunOptions {
                    out_dir: Some(dir.clone()),
                    ..RunOptions::default()
                },
            )
            .unwrap();
            println!("{}", o.markdown);
            for f in o.files {
                println!("- {}", f.display());
            }
        }
    }

    #[test]
    fn zero_trials_is_rejected() {
        let o = RunOptions {
            trials: Some(0),
            ..RunOptions::default()
        };
        assert!(matches!(
            o.trials_for(ExperimentName::Table1),
            Err(ExperimentError::InvalidOption(_))
        ));
        assert_eq!(
            RunOptions::default()
                .trials_for(ExperimentName::Table1)
                .unwrap(),
            30
        );
    }
}
