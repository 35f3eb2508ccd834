//! # lodestar-controller
//!
//! The primitive executor (paper Section 7, `lodestar_algo::control`): for every heading estimate
//! (`lodestar/orientation/estimate`, which carries the landmark reading it derives from), one
//! velocity command (`lodestar/control/wheel_cmd`), derived from the estimate (so its hops trace
//! the whole path): one wake-up per control cycle.
//! The references are rebuilt from the plan (`lodestar/plan/trajectory`: its primitives and the
//! first reading), bit-identical to the supervisor's and the in-process runner's.
//!
//! - Before the plan: an estimate with a detected reading waits for it (the supervisor plans
//!   from that very reading); otherwise zero (`Stopped`).
//! - **Watchdog**: no estimate for `watchdog_periods` control periods (WaitSet deadline) → zero
//!   (`Stale`), every period while it lasts.
//! - Mission aborted (`lodestar/mission/status`) → zero (`Aborted`) from then on.
//! - The references' profile is the graph's `[mission] reference` (the supervisor reads the
//!   same table, so the two cannot disagree).
//! - **Replanning** (`[mission] replan`, issue 8 §3; see the supervisor's docs): when a plan
//!   ends, the controller sends a verdict request (zero, mode `Stale`, primitive index = the
//!   plan's count; the lockstep simulator does not step on it) instead of the final `Stopped`
//!   command, and holds that estimate. A corrective plan (a new `plan_id` whose
//!   `start_stamp_ns` is the held estimate's stamp) is rebuilt from the estimated pose
//!   (`lodestar_algo::mission::estimated_pose` of the first reading's landmark, the reading at
//!   that stamp and the held θ̃, as the supervisor computes it) and answers the held estimate
//!   at once, as the in-process runner does at the same tick; the mission's done status ends
//!   the wait.

use lodestar_algo::control::{
    ExecutorConfig, ExecutorState, Gains, Mode as ExecMode, Observation, Primitive,
    PrimitiveKind as ExecKind, References, Status, step as exec_step,
};
use lodestar_algo::geometry::{Pose, Reduced, reduced_to_world};
use lodestar_algo::mission::{FeedforwardKind, MissionConfig, Rates, estimated_pose};
use lodestar_msgs::convert::reduced_from_body;
use lodestar_msgs::{
    CommandMode, HeadingEstimate, MissionState, MissionStatus, NO_PRIMITIVE, NodeRole, Plan,
    PrimitiveKind, VelocityCommand, topics,
};
use lodestar_node::config::{ConfigError, ServiceConfig, non_negative, positive};
use lodestar_node::{
    Clock, Ctx, Flow, Inbox, LoopExit, NodeEnv, NodeError, Outbox, Shutdown, Stamp, waitloop,
};
use serde::Deserialize;
use std::time::Duration;

/// The `params` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawConfig {
    /// `K = diag(k1, k2, k3)` (default `[1, 1, 1]`, the paper's without disturbance).
    #[serde(default)]
    pub gains: Option<[f64; 3]>,
    /// Time a primitive may take after its τ to converge, seconds.
    #[serde(default)]
    pub settle_s: Option<f64>,
    /// `hold` (default: mean reference rate over the control period) or `continuous`.
    #[serde(default)]
    pub feedforward: Option<String>,
    /// No estimate for this many control periods → zero.
    #[serde(default = "default_watchdog")]
    pub watchdog_periods: f64,
}

fn default_watchdog() -> f64 {
    3.0
}

/// The validated configuration.
#[derive(Debug, Clone, Copy)]
pub struct Config {
    /// The executor's configuration (as the in-process runner's for the same mission).
    pub exec: ExecutorConfig,
    /// Staleness limit, seconds.
    pub watchdog_s: f64,
    /// Replanning is on (`[mission] replan`): a plan's end asks the supervisor's verdict.
    pub replan: bool,
}

impl ServiceConfig for Config {
    type Raw = RawConfig;

    fn validate(raw: RawConfig, env: &NodeEnv) -> Result<Self, ConfigError> {
        let mut mc = MissionConfig {
            rates: Rates {
                sim_rate_hz: env.mission.sim_rate_hz,
                estimator_divisor: env.mission.control_divisor,
                control_divisor: env.mission.control_divisor,
            },
            ..MissionConfig::default()
        };
        if let Some([k1, k2, k3]) = raw.gains {
            mc.gains = Gains { k1, k2, k3 };
            mc.gains
                .validate()
                .map_err(|e| ConfigError::invalid("gains", e.to_string()))?;
        }
        mc.limits = env.mission.reference.apply(mc.limits);
        mc.limits
            .validate()
            .map_err(|e| ConfigError::invalid("mission.reference", e.to_string()))?;
        if let Some(s) = raw.settle_s {
            mc.settle_s = non_negative("settle_s", s)?;
        }
        mc.feedforward = match raw.feedforward.as_deref() {
            None | Some("hold") => FeedforwardKind::Hold,
            Some("continuous") => FeedforwardKind::Continuous,
            Some(other) => {
                return Err(ConfigError::invalid(
                    "feedforward",
                    format!("{other:?}: expected \"hold\" or \"continuous\""),
                ));
            }
        };
        Ok(Config {
            exec: mc.executor_config(),
            watchdog_s: positive("watchdog_periods", raw.watchdog_periods)?
                * env.mission.control_period_s(),
            replan: env.mission.replan.enabled(),
        })
    }
}

/// The references of a plan sample: its primitives from the start pose and its first reading.
pub fn references(plan: &Plan, cfg: &ExecutorConfig) -> Result<References, String> {
    let r0 = reduced_from_body(plan.landmark_x_m, plan.landmark_y_m);
    references_from(plan, r0, Pose::START, cfg)
}

/// The references of a corrective plan sample: its primitives from the pose estimated at its
/// start (the first reading's landmark, the `reading` at `start_stamp_ns` and the heading
/// `theta_hat_rad` used there), built from that reading, as
/// `lodestar_algo::mission::corrective_references` does.
pub fn corrective_references(
    plan: &Plan,
    reading: Reduced,
    theta_hat_rad: f64,
    cfg: &ExecutorConfig,
) -> Result<References, String> {
    let r0 = reduced_from_body(plan.landmark_x_m, plan.landmark_y_m);
    let landmark = reduced_to_world(&Pose::START, r0);
    let from = estimated_pose(landmark, reading, theta_hat_rad);
    references_from(plan, reading, from, cfg)
}

fn references_from(
    plan: &Plan,
    reading: Reduced,
    start: Pose,
    cfg: &ExecutorConfig,
) -> Result<References, String> {
    let mut prims = Vec::with_capacity(plan.primitives().len());
    for p in plan.primitives() {
        prims.push(match p.kind() {
            Ok(PrimitiveKind::Rotate) => Primitive::rotation(p.angle_rad),
            Ok(PrimitiveKind::Translate) => Primitive::line(p.distance_m),
            Err(e) => return Err(e.to_string()),
        });
    }
    References::build(&prims, reading, start, &cfg.limits).map_err(|e| e.to_string())
}

/// The controller's state.
#[derive(Debug, Clone, Default)]
pub struct State {
    exec: Option<ExecutorState>,
    plan_id: u32,
    plan_start_ns: u64,
    aborted: bool,
    /// The mission is done (its status said so).
    done: bool,
    /// Replanning: the stamp of the estimate whose verdict is awaited (held, not answered).
    awaiting: Option<u64>,
}

impl State {
    /// Starts executing `refs` (the references rebuilt from plan `plan_id`, whose first reading
    /// is at `plan_start_ns`): what a received plan does.
    pub fn start_plan(&mut self, refs: References, plan_id: u32, plan_start_ns: u64) {
        self.exec = Some(ExecutorState::new(refs));
        self.plan_id = plan_id;
        self.plan_start_ns = plan_start_ns;
        self.awaiting = None;
    }

    /// The mission was aborted: zero (`Aborted`) from now on.
    pub fn abort(&mut self) {
        self.aborted = true;
    }

    /// Whether the mission was aborted.
    pub fn is_aborted(&self) -> bool {
        self.aborted
    }

    /// Whether a plan is being executed.
    pub fn has_plan(&self) -> bool {
        self.exec.is_some()
    }

    /// The executor of the plan, if any.
    pub fn executor(&self) -> Option<&ExecutorState> {
        self.exec.as_ref()
    }

    /// The plan's first reading's stamp (the mission-time origin).
    pub fn plan_start_ns(&self) -> u64 {
        self.plan_start_ns
    }
}

/// Logs each primitive that ended in the last step (from index `before` on): how long it took
/// past its τ, whether it converged within the executor's tolerances or was switched at the end
/// of its settle window, and its final tracking errors as magnitudes (sign-free in every frame):
/// a line's position error `|(e_x, e_y)|` and heading error `|e_θ|`, a rotation's range error
/// `|e_ρ|` and bearing error `|e_ϕ|`. Once per primitive, never in the per-sample steady state.
fn log_finished(ex: &ExecutorState, before: usize, cfg: &ExecutorConfig) {
    let refs = ex.references().as_slice();
    for (i, s) in ex.stats().iter().enumerate().take(ex.index()).skip(before) {
        let tau_s = refs.get(i).map_or(0.0, |r| r.tau_s);
        let e = &s.final_errors;
        // A line tracks the landmark's position and the heading; a rotation its bearing and
        // range.
        let (kind, distance_m, angle_rad) = match s.kind {
            ExecKind::Line => ("line", e.x_m.hypot(e.y_m), e.theta_rad),
            ExecKind::Rotation => ("rotation", e.rho_m, e.phi_rad),
        };
        let (converged, verdict) = match (cfg.mode, s.timed_out) {
            (ExecMode::OpenLoop, _) => (false, "open loop: switched at its τ"),
            (ExecMode::ClosedLoop, true) => (
                false,
                "not converged: switched at the end of its settle window",
            ),
            (ExecMode::ClosedLoop, false) => (true, "converged"),
        };
        tracing::info!(
            primitive = i,
            kind,
            tau_s,
            after_tau_s = s.duration_s - tau_s,
            converged,
            distance_error_mm = distance_m.abs() * 1e3,
            angle_error_deg = angle_rad.abs().to_degrees(),
            "primitive ended ({verdict}; tolerances {:.1} mm, {:.2}°, settle window {:.2} s)",
            cfg.tolerances.position_m * 1e3,
            cfg.tolerances.angle_rad.to_degrees(),
            cfg.settle_s,
        );
    }
}

/// The command for one estimate and the reading it carries; `None` = wait for the plan.
pub fn step(
    state: &mut State,
    cfg: &Config,
    heading: &HeadingEstimate,
    t_s: f64,
) -> Option<VelocityCommand> {
    let mut c = VelocityCommand::zero(heading.header, CommandMode::Stopped);
    c.plan_id = state.plan_id;
    let detected = heading.landmark_detected();
    if state.aborted {
        c.mode = CommandMode::Aborted.into();
        return Some(c);
    }
    let Some(ex) = state.exec.as_mut() else {
        return if detected { None } else { Some(c) };
    };
    let o = Observation {
        reading: reduced_from_body(heading.landmark_x_m, heading.landmark_y_m),
        theta_hat_rad: heading.theta_rad(),
        t_s,
        valid: detected,
    };
    let before = ex.index();
    let cmd = exec_step(ex, &o, &cfg.exec);
    log_finished(ex, before, &cfg.exec);
    c.v_m_s = cmd.v_m_s;
    c.omega_rad_s = cmd.omega_rad_s;
    c.v_left_m_s = cmd.wheel_left_m_s;
    c.v_right_m_s = cmd.wheel_right_m_s;
    c.v_sat_m_s = cmd.v_m_s;
    c.omega_sat_rad_s = cmd.omega_rad_s;
    c.primitive_index = u8::try_from(cmd.primitive_index).unwrap_or(NO_PRIMITIVE);
    c.mode = match cmd.status {
        Status::Done if cfg.replan && !state.done => {
            state.awaiting = Some(heading.header.source_stamp_ns);
            CommandMode::Stale
        }
        Status::Done => CommandMode::Stopped,
        _ => CommandMode::Tracking,
    }
    .into();
    c.saturated = cmd.saturated.into();
    c.primitive_time_s = ex.elapsed_s();
    let e = ex.errors();
    c.err_x_m = e.x_m;
    c.err_y_m = e.y_m;
    c.err_yaw_rad = e.theta_rad;
    c.err_bearing_rad = e.phi_rad;
    Some(c)
}

/// Runs the controller until a signal or the shutdown event.
pub fn run(ctx: Ctx, cfg: Config, shutdown: Shutdown) -> Result<LoopExit, NodeError> {
    let headings: Inbox<HeadingEstimate> = ctx.subscribe(&topics::HEADING)?;
    let plans: Inbox<Plan> = ctx.subscribe(&topics::PLAN)?;
    let status: Inbox<MissionStatus> = ctx.subscribe(&topics::MISSION_STATUS)?;
    let mut out: Outbox<VelocityCommand> = ctx.publish(&topics::COMMAND, NodeRole::Control)?;
    let ws = ctx.waitset()?;
    let attach_err = |e| NodeError::setup("waitset attachment", e);
    // The loop calls back in attachment order: on a wake-up that brings several inputs, the
    // status and the plan come before the estimates.
    let g_s = ws.attach_notification(&status).map_err(attach_err)?;
    let g_p = ws.attach_notification(&plans).map_err(attach_err)?;
    let g_h = ws
        .attach_deadline(&headings, Duration::from_secs_f64(cfg.watchdog_s))
        .map_err(attach_err)?;
    ctx.ready()?;
    let env = &ctx.env;
    let clock = &ctx.clock;
    let mut state = State::default();
    let mut pending: Option<HeadingEstimate> = None;
    let mut stale_reported = false;

    waitloop::run(&ctx.node, &ws, &shutdown, |id| {
        // Each input is read on its own event (the wait loop has taken the events): status and
        // plan first, then the estimates that trigger commands.
        let (on_status, on_plan) = (id.has_event_from(&g_s), id.has_event_from(&g_p));
        while on_status && let Some(s) = status.receive()? {
            if s.state() == Ok(MissionState::Aborted) && !state.aborted {
                tracing::warn!("mission aborted: zero velocity from now on");
                state.aborted = true;
            }
            if s.state() == Ok(MissionState::Done) && !state.done {
                state.done = true;
                if state.awaiting.take().is_some() {
                    pending = None;
                }
            }
        }
        while on_plan && let Some(p) = plans.receive()? {
            if p.plan_id == state.plan_id {
                continue;
            }
            // A corrective plan starts at the held estimate (replanning).
            let corrective = match (state.exec.is_some(), &pending) {
                (true, Some(h)) if state.awaiting == Some(p.start_stamp_ns) => {
                    match h.landmark_reduced() {
                        Some(r) => Some((r, h.theta_rad())),
                        None => {
                            tracing::error!("corrective plan without its reading: ignored");
                            continue;
                        }
                    }
                }
                (true, _) => {
                    tracing::error!(plan_id = p.plan_id, "unexpected new plan: ignored");
                    continue;
                }
                (false, _) if p.plan_id > 1 => {
                    // A restarted controller lacks the heading the corrective plan started from.
                    tracing::error!(
                        plan_id = p.plan_id,
                        "a corrective plan cannot be resumed after a restart: ignored"
                    );
                    continue;
                }
                (false, _) => None,
            };
            let built = match corrective {
                Some((r, theta)) => corrective_references(&p, r, theta, &cfg.exec),
                None => references(&p, &cfg.exec),
            };
            match built {
                Ok(refs) => {
                    let start_ns = if corrective.is_none() {
                        p.start_stamp_ns
                    } else {
                        state.plan_start_ns
                    };
                    let primitives = refs.len();
                    state.start_plan(refs, p.plan_id, start_ns);
                    tracing::info!(
                        plan_id = p.plan_id,
                        primitives,
                        corrective = corrective.is_some(),
                        "plan received"
                    );
                }
                Err(e) => tracing::error!("unusable plan: {e}"),
            }
        }
        // The estimates: on their event, and after a status or a plan (the estimate waiting for
        // the plan). The deadline's call only runs the watchdog below.
        let on_estimate = on_status || on_plan || id.has_event_from(&g_h);
        let mut first = if on_estimate && state.awaiting.is_none() {
            pending.take()
        } else {
            None
        };
        while on_estimate && state.awaiting.is_none() {
            let h = match first.take() {
                Some(h) => h,
                None => match headings.receive()? {
                    Some(s) => *s,
                    None => break,
                },
            };
            let stamp = h.header.source_stamp_ns;
            let t = env.time_s(stamp, state.plan_start_ns);
            match step(&mut state, &cfg, &h, t) {
                None => {
                    pending = Some(h);
                    break;
                }
                Some(c) => {
                    clock.observe(stamp);
                    out.send(Stamp::Derived(&h.header), clock.now_ns(), |s| {
                        let hd = s.header;
                        *s = c;
                        s.header = hd;
                    })?;
                    stale_reported = false;
                    if state.awaiting.is_some() {
                        pending = Some(h);
                    }
                }
            }
        }
        // The watchdog: the wait loop restarts the deadline at every estimate's event.
        if id.has_missed_deadline(&g_h) {
            if !stale_reported && state.exec.is_some() {
                tracing::warn!(
                    "no heading estimate for {:.0} ms: zero velocity",
                    cfg.watchdog_s * 1e3
                );
                stale_reported = true;
            }
            let now = clock.now_ns();
            out.send(Stamp::Source(now), now, |s| {
                s.mode = CommandMode::Stale.into();
                s.plan_id = state.plan_id;
                s.primitive_index = NO_PRIMITIVE;
            })?;
        }
        Ok(Flow::Continue)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use lodestar_msgs::{LandmarkObservation, LandmarkStatus, Sample};

    /// Plan 1: one straight line of `distance_m`, landmark at (2, 1).
    fn translate_plan(distance_m: f64) -> Plan {
        let mut plan = Plan::ZEROED;
        plan.plan_id = 1;
        plan.landmark_x_m = 2.0;
        plan.landmark_y_m = 1.0;
        let mut p = lodestar_msgs::PrimitiveRef::ZEROED;
        p.kind = PrimitiveKind::Translate.into();
        p.distance_m = distance_m;
        plan.push_primitive(p).unwrap();
        plan
    }

    /// θ̂ = π/2 with the landmark detected at (2, 1) (the plans' landmark, seen from the start).
    fn heading_at_start() -> HeadingEstimate {
        let mut obs = LandmarkObservation::ZEROED;
        obs.status = LandmarkStatus::Detected.into();
        obs.x_m = 2.0;
        obs.y_m = 1.0;
        let mut h = HeadingEstimate::ZEROED;
        h.set_theta(std::f64::consts::FRAC_PI_2, 0.0);
        h.set_landmark(&obs);
        h
    }

    #[test]
    fn waits_for_the_plan_then_tracks() {
        let env = NodeEnv::standalone("controller");
        let cfg = Config::from_env(&env).unwrap();
        let mut s = State::default();
        let h = heading_at_start();
        assert!(step(&mut s, &cfg, &h, 0.0).is_none(), "waits for the plan");
        let plan = translate_plan(1.0);
        s.start_plan(references(&plan, &cfg.exec).unwrap(), 1, 0);
        let c = step(&mut s, &cfg, &h, 0.0).unwrap();
        assert_eq!(c.mode, u8::from(CommandMode::Tracking));
        assert_eq!(c.primitive_index, 0);
        let c = step(&mut s, &cfg, &h, 0.5).unwrap();
        assert!(c.v_m_s > 0.0, "drives forward: {}", c.v_m_s);
        s.aborted = true;
        let c = step(&mut s, &cfg, &h, 0.6).unwrap();
        assert_eq!((c.v_m_s, c.mode), (0.0, u8::from(CommandMode::Aborted)));
    }

    /// The formatted log lines written while a test runs (a `tracing_subscriber` writer).
    #[derive(Clone, Default)]
    struct Lines(std::sync::Arc<std::sync::Mutex<Vec<u8>>>);

    impl std::io::Write for Lines {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.0.lock().unwrap().extend_from_slice(b);
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    /// A primitive's end is logged once, with the verdict: here the reading never changes (the
    /// robot does not move), so the line cannot converge and is switched at the end of its
    /// settle window.
    #[test]
    fn the_end_of_each_primitive_is_logged_once() {
        let env = NodeEnv::standalone("controller");
        let cfg = Config::from_env(&env).unwrap();
        let mut s = State::default();
        let h = heading_at_start();
        s.start_plan(references(&translate_plan(1.0), &cfg.exec).unwrap(), 1, 0);
        let lines = Lines::default();
        let w = lines.clone();
        let sub = tracing_subscriber::fmt()
            .with_writer(move || w.clone())
            .with_ansi(false)
            .finish();
        let mut done = 0;
        tracing::subscriber::with_default(sub, || {
            for k in 0..300 {
                let c = step(&mut s, &cfg, &h, f64::from(k) * 0.1).unwrap();
                done += usize::from(c.mode == u8::from(CommandMode::Stopped));
            }
        });
        assert!(done > 0, "the plan ended");
        let text = String::from_utf8(lines.0.lock().unwrap().clone()).unwrap();
        let ended: Vec<&str> = text
            .lines()
            .filter(|l| l.contains("primitive ended"))
            .collect();
        assert_eq!(ended.len(), 1, "{text}");
        assert!(
            ended[0].contains("not converged")
                && ended[0].contains("converged=false")
                && ended[0].contains("kind=\"line\"")
                && ended[0].contains("primitive=0"),
            "{text}"
        );
    }

    /// With replanning on, the end of a plan is a verdict request (zero, `Stale`, index =
    /// count) that holds the estimate; a corrective plan is rebuilt from the estimated pose.
    #[test]
    fn a_plan_end_asks_for_the_verdict_with_replanning_on() {
        let mut env = NodeEnv::standalone("controller");
        env.mission.replan = lodestar_algo::mission::ReplanPolicy::attempts(2);
        let cfg = Config::from_env(&env).unwrap();
        assert!(cfg.replan);
        let mut s = State::default();
        let mut h = heading_at_start();
        h.header.source_stamp_ns = 42;
        let plan = translate_plan(0.001);
        s.start_plan(references(&plan, &cfg.exec).unwrap(), 1, 0);
        // Far past τ and the settle time: the executor is done.
        step(&mut s, &cfg, &h, 0.0).unwrap();
        let c = step(&mut s, &cfg, &h, 100.0).unwrap();
        assert_eq!(c.mode, u8::from(CommandMode::Stale));
        assert_eq!((c.primitive_index, c.v_m_s), (1, 0.0));
        assert_eq!(s.awaiting, Some(42));
        // The corrective plan from the pose the reading and θ̂ give (here the start).
        let refs = corrective_references(
            &plan,
            reduced_from_body(h.landmark_x_m, h.landmark_y_m),
            h.theta_rad(),
            &cfg.exec,
        )
        .unwrap();
        let start = refs.start;
        assert!(
            start.x_m.abs() < 1e-12 && start.y_m.abs() < 1e-12,
            "{start:?}"
        );
        assert_eq!(start.theta_rad, h.theta_rad());
        assert_eq!((refs.len(), refs.as_slice()[0].amount), (1, 0.001));
        // Once the mission is done, the end is a plain stop.
        s.done = true;
        let c = step(&mut s, &cfg, &h, 101.0).unwrap();
        assert_eq!(c.mode, u8::from(CommandMode::Stopped));
    }
}

#[cfg(test)]
mod process_tests {
    use super::*;
    use lodestar_msgs::{LandmarkStatus, PrimitiveRef};
    use lodestar_node::port::Bell;

    /// The controller in a thread, fed by this test in a fresh domain: one command per
    /// estimate while they come, then the watchdog's zero 3 control periods after the last one.
    #[test]
    fn watchdog_commands_zero_three_periods_after_the_last_estimate() {
        let env = NodeEnv::standalone("controller");
        let domain = env.domain.clone();
        let cfg = Config::from_env(&env).unwrap();
        let (tx, rx) = std::sync::mpsc::channel();
        let d2 = domain.clone();
        let worker = std::thread::spawn(move || {
            let ctx = Ctx::new(env).unwrap();
            tx.send(()).unwrap();
            run(ctx, cfg, Shutdown::on_event("test/stop/controller")).unwrap()
        });
        rx.recv().unwrap();
        let mut tenv = NodeEnv::standalone("feeder");
        tenv.domain = d2;
        let ctx = Ctx::new(tenv).unwrap();
        let mut plans: Outbox<Plan> = ctx.publish(&topics::PLAN, NodeRole::Plan).unwrap();
        let mut head_out: Outbox<HeadingEstimate> = ctx
            .publish(&topics::HEADING, NodeRole::Orientation)
            .unwrap();
        let cmds: Inbox<VelocityCommand> = ctx.subscribe(&topics::COMMAND).unwrap();
        let stop = Bell::open(&ctx.node, "test/stop/controller").unwrap();
        std::thread::sleep(Duration::from_millis(200)); // let the controller's ports connect
        let t0 = lodestar_msgs::monotonic_now_ns();
        plans
            .send(Stamp::Source(t0), t0, |p| {
                p.plan_id = 1;
                p.landmark_x_m = 2.0;
                p.landmark_y_m = 1.0;
                p.start_stamp_ns = t0;
                let mut q = PrimitiveRef::ZEROED;
                q.kind = PrimitiveKind::Translate.into();
                q.distance_m = 1.0;
                p.push_primitive(q).unwrap();
            })
            .unwrap();
        let mut last_ns = 0;
        let mut got = Vec::new();
        for _ in 0..5 {
            let now = lodestar_msgs::monotonic_now_ns();
            head_out
                .send(Stamp::Source(now), now, |e| {
                    e.set_theta(std::f64::consts::FRAC_PI_2, 0.0);
                    e.landmark_status = LandmarkStatus::Detected.into();
                    (e.landmark_x_m, e.landmark_y_m) = (2.0, 1.0);
                })
                .unwrap();
            last_ns = now;
            std::thread::sleep(Duration::from_millis(80)); // the control period (test pacing)
            cmds.for_each(|c| got.push(*c)).unwrap();
        }
        std::thread::sleep(Duration::from_millis(700));
        cmds.for_each(|c| got.push(*c)).unwrap();
        stop.ring().unwrap();
        assert_eq!(worker.join().unwrap(), LoopExit::Shutdown);
        let tracking = got
            .iter()
            .filter(|c| c.mode == u8::from(CommandMode::Tracking))
            .count();
        assert!(tracking >= 4, "one command per estimate: {tracking}");
        let stale = got
            .iter()
            .find(|c| c.mode == u8::from(CommandMode::Stale) && c.header.source_stamp_ns > last_ns)
            .expect("a watchdog zero");
        assert_eq!((stale.v_m_s, stale.omega_rad_s), (0.0, 0.0));
        // Never early: the deadline restarts when the loop takes the estimate's event, which is
        // after the estimate's stamp. The upper bound only says that the zero comes, with room
        // for a loaded machine's scheduling (the test waits 700 ms for it).
        let after_ms = (stale.header.source_stamp_ns - last_ns) as f64 * 1e-6;
        assert!(
            (240.0..=600.0).contains(&after_ms),
            "zero {after_ms:.1} ms after the last estimate (3 periods = 240 ms)"
        );
        drop((plans, head_out, cmds, stop, ctx));
        domain.remove_all();
    }
}
