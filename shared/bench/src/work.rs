//! The per-sample work of the services the chain's stages stand for, with the configuration the
//! bench graph gives them (`lodestar bench`: `graph_toml` in `launch/src/cmd/bench.rs`), so that
//! a chain measures the transport and not a lighter workload.
//!
//! Every stage calls the service's own code, configured through the service's own
//! `Config::validate` from a [`NodeEnv`] like the launcher's ([`bench_env`]: the graph's
//! `[mission]` and the process's `params`):
//! - **source** (`scan`): the bench source's sweep, `lodestar_scan::bench::synthetic_scan` of the
//!   mission's landmark ([`bench_scan`]), the same content on every sample;
//! - **landmarks** ([`LandmarksWork`]): `Scan::copy_to_algo` into a preallocated
//!   `lodestar_algo::laser::Scan`, `Tracker::update` (detector + tracking gate), then
//!   `lodestar_landmarks::fill` into a real [`LandmarkObservation`];
//! - **orientation** ([`OrientationWork`]): `lodestar_orientation::step` (`source =
//!   "geometric"`) into a real [`HeadingEstimate`], which carries the reading it derives from;
//! - **control** ([`ControlWork`]): the plan the supervisor makes from the first detected reading
//!   and the graph's goal (`lodestar_supervisor::State::on_observation`: the Balkcom–Mason
//!   planner and the references), rebuilt as the controller does
//!   (`lodestar_controller::references`), then per estimate the controller's step (the primitive
//!   executor, `lodestar_algo::control::step`) into a real [`VelocityCommand`];
//! - **supervisor** ([`SupervisorWork`]): `lodestar_supervisor::State::on_observation` for every
//!   observation and `on_command` for every command, plus the status sample it would publish
//!   when the status changes. Not on the measured path; it competes for the CPU like the real one.
//!
//! Nothing here allocates per sample: every buffer is made in `new`; planning (once, at the first
//! detected reading, inside the warm-up) is the only step that may.
//!
//! # What still differs from the graph
//! - The tracker's commanded motion is zero: in the graph `lodestar-landmarks` reads the
//!   controller's commands (without a wake-up) for its prediction and de-skew; the chain has no
//!   feedback link. The bench sweep has no beam timing, so there is no de-skew either way, and the
//!   gate's prediction moves by `v·dt` (0.3 mm per scan at 1 kHz): the same code path.
//! - The control stage plans by itself at the first detected reading (the very plan the
//!   supervisor would publish) instead of receiving it on `lodestar/plan/trajectory`; no plan or
//!   status messages travel in the chain, the supervisor fills its status sample locally.
//! - `lodestar_controller::step` needs a `lodestar_controller::State` holding the plan's
//!   executor, and that state's fields are private (no constructor with a plan): [`ControlWork`]
//!   runs the same lines on the same `lodestar_algo::control` executor (`control_step`, checked
//!   against `lodestar_controller::step` where both can run, see the tests). Replanning is off in
//!   the bench graph, so its branch is not mirrored.
//! - The services' clock bookkeeping (`Clock::observe`) and the supervisor's
//!   `update_connections` per publish are iceoryx2/graph plumbing, not the stage's work.

use lodestar_algo::detector::tracker::Tracker;
use lodestar_algo::geometry::Pose;
use lodestar_algo::laser::Scan as AlgoScan;
use lodestar_msgs::{
    CommandMode, HeadingEstimate, HeadingSource, LandmarkObservation, LandmarkStatus, MissionState,
    MissionStatus, Sample, Scan, VelocityCommand,
};
use lodestar_node::{MissionSettings, NodeEnv, ServiceConfig};
use serde_json::json;

/// The bench graph's landmark diameter (`landmark_diameter_m` of its `scan` and `landmarks`).
pub const LANDMARK_DIAMETER_M: f64 = 0.2;

/// The bench graph's `[mission]`: goal `[40, 0, 0]` (far: the mission lasts the whole run),
/// landmark `[2, 1]`, seed 1, 100 Hz simulator ticks, control divisor 8; everything else default
/// (cosine references, no replanning).
pub fn bench_mission() -> MissionSettings {
    MissionSettings {
        goal: [40.0, 0.0, 0.0],
        landmark: [2.0, 1.0],
        seed: 1,
        sim_rate_hz: 100.0,
        control_divisor: 8,
        ..MissionSettings::default()
    }
}

/// The environment the launcher hands process `id` of the bench graph: real time, the bench
/// mission, the process's `params` table. (Its domain is a fresh name only: nothing is opened.)
pub fn bench_env(id: &str, params: serde_json::Value) -> NodeEnv {
    let mut env = NodeEnv::standalone(id);
    env.mission = bench_mission();
    env.params = params;
    env
}

/// The bench source's sweep of `beams` beams (header zero): the landmark cylinder of the
/// bench mission in front of a 4 m wall, exactly what `lodestar-scan` in `mode = "bench"` sends.
pub fn bench_scan(beams: usize) -> Box<Scan> {
    lodestar_scan::bench::synthetic_scan(beams, bench_mission().landmark, LANDMARK_DIAMETER_M)
}

/// A service's configuration or state could not be made.
#[derive(Debug, Clone, thiserror::Error)]
#[error("{service}: {detail}")]
pub struct WorkError {
    /// The service.
    pub service: &'static str,
    /// What failed.
    pub detail: String,
}

fn failed<E: core::fmt::Display>(service: &'static str) -> impl FnOnce(E) -> WorkError {
    move |e| WorkError {
        service,
        detail: e.to_string(),
    }
}

fn detected(obs: &LandmarkObservation) -> bool {
    obs.status == u8::from(LandmarkStatus::Detected)
}

/// `lodestar-landmarks`' work per scan: detector and tracker.
#[derive(Debug)]
pub struct LandmarksWork {
    tracker: Tracker,
    algo: Box<AlgoScan>,
    radius_m: f64,
    last_stamp: Option<u64>,
}

impl LandmarksWork {
    /// The detector and tracker as the bench graph configures them (`landmark_diameter_m =
    /// 0.2`, de-skew on).
    pub fn new() -> Result<Self, WorkError> {
        let env = bench_env(
            "landmarks",
            json!({ "landmark_diameter_m": LANDMARK_DIAMETER_M }),
        );
        let cfg = lodestar_landmarks::Config::from_env(&env).map_err(failed("landmarks"))?;
        Ok(Self {
            tracker: Tracker::new(cfg.detector, cfg.tracker).map_err(failed("landmarks"))?,
            algo: AlgoScan::new_boxed(),
            radius_m: 0.5 * cfg.detector.landmark_diameter_m,
            last_stamp: None,
        })
    }

    /// One scan in, its observation's payload out (the header is the caller's).
    pub fn on_scan(&mut self, scan: &Scan, out: &mut LandmarkObservation) {
        let stamp = scan.header.source_stamp_ns;
        let dt = self
            .last_stamp
            .map_or(0.0, |l| stamp.saturating_sub(l) as f64 * 1e-9);
        self.last_stamp = Some(stamp);
        scan.copy_to_algo(&mut self.algo);
        // No commanded motion: see the module docs.
        let o = self.tracker.update(&self.algo, 0.0, 0.0, dt);
        lodestar_landmarks::fill(&o, scan.header.seq, self.radius_m, out);
    }
}

/// `lodestar-orientation`'s work per observation: the geometric heading estimator.
#[derive(Debug, Clone)]
pub struct OrientationWork {
    state: lodestar_orientation::State,
    source: HeadingSource,
    /// `lodestar_orientation::State`'s update count (private there): readings taken.
    updates: u32,
}

impl OrientationWork {
    /// The estimator as the bench graph configures it (`source = "geometric"`).
    pub fn new() -> Result<Self, WorkError> {
        let env = bench_env("orientation", json!({ "source": "geometric" }));
        let cfg = lodestar_orientation::Config::from_env(&env).map_err(failed("orientation"))?;
        let state = lodestar_orientation::State::new(&cfg);
        Ok(Self {
            source: state.wire_source(),
            state,
            updates: 0,
        })
    }

    /// One observation in, the estimate's payload out (the header is the caller's).
    pub fn on_observation(&mut self, obs: &LandmarkObservation, out: &mut HeadingEstimate) {
        let reading = detected(obs).then(|| obs.reduced());
        // The odometry heading is unused by the geometric source; the service passes its
        // initial value, the start heading.
        let e = lodestar_orientation::step(&mut self.state, reading, Pose::START.theta_rad);
        if reading.is_some() {
            self.updates += 1;
        }
        out.set_theta(e.theta_rad, e.delta_rad);
        out.set_landmark(obs);
        out.update_count = self.updates;
        out.source = self.source.into();
        out.quality = e.quality.into();
    }
}

/// `lodestar-controller`'s work per estimate, with the plan the supervisor makes.
#[derive(Debug, Clone)]
pub struct ControlWork {
    cfg: lodestar_controller::Config,
    env: NodeEnv,
    /// The supervisor's state machine, used once: it plans from the first detected reading.
    planner: lodestar_supervisor::State,
    /// The controller's own state (plan, executor, abort).
    state: lodestar_controller::State,
}

impl ControlWork {
    /// The controller (`watchdog_periods = 3`) and the supervisor's planner as the bench graph
    /// configures them; no plan yet.
    pub fn new() -> Result<Self, WorkError> {
        let env = bench_env("controller", json!({ "watchdog_periods": 3 }));
        let cfg = lodestar_controller::Config::from_env(&env).map_err(failed("controller"))?;
        Ok(Self {
            cfg,
            env,
            planner: supervisor_state()?,
            state: lodestar_controller::State::default(),
        })
    }

    /// Whether the plan has been made.
    pub fn has_plan(&self) -> bool {
        self.state.has_plan()
    }

    /// One estimate (with the reading it carries) in, the command's payload out (the header is
    /// the caller's). The first detected reading makes the plan first (the supervisor's, rebuilt
    /// as the controller rebuilds it), so no estimate waits for it.
    pub fn on_estimate(&mut self, heading: &HeadingEstimate, out: &mut VelocityCommand) {
        if !self.state.has_plan() && !self.state.is_aborted() && heading.landmark_detected() {
            self.plan_from(heading);
        }
        let t = self
            .env
            .time_s(heading.header.source_stamp_ns, self.state.plan_start_ns());
        // The service's own step. `None` (a detected reading without a plan: only if planning
        // failed) would hold the estimate in the service; here it is the zero `Stopped` command,
        // so that the chain keeps one message per hop.
        let c = lodestar_controller::step(&mut self.state, &self.cfg, heading, t)
            .unwrap_or_else(|| VelocityCommand::zero(heading.header, CommandMode::Stopped));
        let h = out.header;
        *out = c;
        out.header = h;
    }

    /// The supervisor's plan from the estimate's reading (the observation the supervisor
    /// receives: same stamps, same centre), received as the controller receives it.
    fn plan_from(&mut self, heading: &HeadingEstimate) {
        let mut obs = LandmarkObservation::ZEROED;
        obs.header = heading.header;
        obs.status = heading.landmark_status;
        (obs.x_m, obs.y_m) = (heading.landmark_x_m, heading.landmark_y_m);
        let actions = self.planner.on_observation(&obs);
        if self.planner.state == MissionState::Aborted {
            // The mission status would say so: the controller commands `Aborted` from then on.
            self.state.abort();
        }
        let Some(plan) = actions.plan else { return };
        // An unusable plan leaves the controller without one, as the service (which logs it).
        if let Ok(refs) = lodestar_controller::references(&plan, &self.cfg.exec) {
            self.state
                .start_plan(refs, plan.plan_id, plan.start_stamp_ns);
        }
    }
}

fn supervisor_state() -> Result<lodestar_supervisor::State, WorkError> {
    let env = bench_env("supervisor", json!({}));
    let cfg = lodestar_supervisor::Config::from_env(&env).map_err(failed("supervisor"))?;
    Ok(lodestar_supervisor::State::new(cfg))
}

/// `lodestar-supervisor`'s work per observation and per command: its state machine.
#[derive(Debug, Clone)]
pub struct SupervisorWork {
    state: lodestar_supervisor::State,
    env: NodeEnv,
    /// The first plan's start stamp (the supervisor's mission-time origin).
    start_stamp_ns: Option<u64>,
    /// The status sample it would publish.
    status: MissionStatus,
    /// Status changes so far (each one a status sample in the graph).
    pub status_changes: u64,
}

impl SupervisorWork {
    /// The supervisor as the bench graph configures it (goal `[40, 0, 0]`), waiting.
    pub fn new() -> Result<Self, WorkError> {
        Ok(Self {
            state: supervisor_state()?,
            env: bench_env("supervisor", json!({})),
            start_stamp_ns: None,
            status: MissionStatus::ZEROED,
            status_changes: 0,
        })
    }

    /// The mission state.
    pub fn mission_state(&self) -> MissionState {
        self.state.state
    }

    /// A landmark observation (the first detected one makes the plan).
    pub fn on_observation(&mut self, obs: &LandmarkObservation) {
        let a = self.state.on_observation(obs);
        if let Some(p) = a.plan
            && self.start_stamp_ns.is_none()
        {
            self.start_stamp_ns = Some(p.start_stamp_ns);
        }
        self.publish(a.status_changed);
    }

    /// A controller command: progress, done, timeout.
    pub fn on_command(&mut self, cmd: &VelocityCommand) {
        let t = self
            .env
            .time_s(cmd.header.source_stamp_ns, self.start_stamp_ns.unwrap_or(0));
        let a = self.state.on_command(cmd, t);
        self.publish(a.status_changed);
    }

    fn publish(&mut self, changed: bool) {
        if changed {
            self.state.fill_status(&mut self.status);
            self.status_changes += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use lodestar_msgs::{Header, NodeRole};

    /// One pass of the data path's work on the bench sweep.
    struct Path {
        lm: LandmarksWork,
        or: OrientationWork,
        ct: ControlWork,
        sv: SupervisorWork,
        scan: Box<Scan>,
        obs: LandmarkObservation,
        est: HeadingEstimate,
        cmd: VelocityCommand,
    }

    impl Path {
        fn new(beams: usize) -> Self {
            Self {
                lm: LandmarksWork::new().unwrap(),
                or: OrientationWork::new().unwrap(),
                ct: ControlWork::new().unwrap(),
                sv: SupervisorWork::new().unwrap(),
                scan: bench_scan(beams),
                obs: LandmarkObservation::ZEROED,
                est: HeadingEstimate::ZEROED,
                cmd: VelocityCommand::ZEROED,
            }
        }

        fn step(&mut self, seq: u64) {
            let t = 1_000_000_000 + seq * 1_000_000;
            self.scan.header = Header::source(seq, NodeRole::Scan, t, t);
            self.obs = LandmarkObservation::ZEROED;
            self.obs.header = Header::derive_from(&self.scan.header, seq, NodeRole::Landmarks, t);
            self.lm.on_scan(&self.scan, &mut self.obs);
            self.sv.on_observation(&self.obs);
            self.est = HeadingEstimate::ZEROED;
            self.est.header = Header::derive_from(&self.obs.header, seq, NodeRole::Orientation, t);
            self.or.on_observation(&self.obs, &mut self.est);
            self.cmd = VelocityCommand::ZEROED;
            self.cmd.header = Header::derive_from(&self.est.header, seq, NodeRole::Control, t);
            self.ct.on_estimate(&self.est, &mut self.cmd);
            self.sv.on_command(&self.cmd);
        }
    }

    #[test]
    fn the_bench_sweep_is_detected_planned_and_tracked() {
        for beams in [1024, 2048] {
            let mut p = Path::new(beams);
            for seq in 0..50 {
                p.step(seq);
            }
            assert_eq!(p.obs.status, u8::from(LandmarkStatus::Detected), "{beams}");
            // The mission's landmark [2, 1] (body frame), seen from the start; the fit's
            // centre lies within a few centimetres.
            assert!(
                (p.obs.x_m - 2.0).abs() < 0.05 && (p.obs.y_m - 1.0).abs() < 0.05,
                "{beams}: {:?}",
                (p.obs.x_m, p.obs.y_m)
            );
            assert!(p.obs.beam_count > 0 && p.obs.radius_m == 0.1);
            assert_eq!(
                (
                    p.est.landmark_x_m,
                    p.est.landmark_y_m,
                    p.est.landmark_status
                ),
                (p.obs.x_m, p.obs.y_m, p.obs.status)
            );
            assert_eq!(p.est.update_count, 50);
            assert!(p.est.yaw_rad.abs() < 1e-6, "{}", p.est.yaw_rad);
            assert!(p.ct.has_plan());
            assert_eq!(p.cmd.plan_id, 1);
            assert_eq!(p.cmd.mode, u8::from(CommandMode::Tracking));
            assert_eq!(p.cmd.primitive_index, 0);
            assert!(p.cmd.primitive_time_s > 0.0);
            assert_eq!(p.sv.mission_state(), MissionState::Executing);
            assert_eq!(p.sv.status_changes, 1, "planned once, nothing else changed");
        }
    }

    /// Without a plan (landmark lost) the stage gives what `lodestar_controller::step` gives.
    #[test]
    fn control_step_matches_the_controller_without_a_plan() {
        let env = bench_env("controller", json!({ "watchdog_periods": 3 }));
        let cfg = lodestar_controller::Config::from_env(&env).unwrap();
        let mut real = lodestar_controller::State::default();
        let mut ours = ControlWork::new().unwrap();
        let mut obs = LandmarkObservation::ZEROED;
        obs.status = LandmarkStatus::Lost.into();
        let mut h = HeadingEstimate::ZEROED;
        h.header = Header::source(7, NodeRole::Orientation, 5, 6);
        h.set_theta(core::f64::consts::FRAC_PI_2, 0.0);
        h.set_landmark(&obs);
        let want = lodestar_controller::step(&mut real, &cfg, &h, 0.0).unwrap();
        let mut got = VelocityCommand::ZEROED;
        got.header = h.header;
        ours.on_estimate(&h, &mut got);
        assert_eq!(got, want);
        assert!(!ours.has_plan());
    }

    /// The plan the control stage executes is the supervisor's, for the bench goal.
    #[test]
    fn the_control_stage_plans_like_the_supervisor() {
        let mut p = Path::new(1024);
        p.step(0);
        let mut sup = supervisor_state().unwrap();
        let plan = sup.on_observation(&p.obs).plan.unwrap();
        assert!(plan.primitive_count >= 1);
        assert_eq!(plan.start_stamp_ns, p.obs.header.source_stamp_ns);
        let refs = lodestar_controller::references(&plan, &p.ct.cfg.exec).unwrap();
        let fresh = lodestar_algo::control::ExecutorState::new(refs);
        let ours = p.ct.state.executor().expect("planned");
        assert_eq!(ours.references(), fresh.references());
    }
}
