//! # lodestar-supervisor
//!
//! The planner and mission supervisor. Takes the goal (the graph's `[mission]`), waits for the
//! first landmark reading (`lodestar/landmarks/detections`), plans the time-optimal path
//! (Balkcom–Mason, `lodestar_algo::planner`), precomputes every primitive's reference from that
//! reading (paper Section 2) and publishes the plan (`lodestar/plan/trajectory`, kept for late
//! subscribers). It then follows the controller's commands (`lodestar/control/wheel_cmd`) and
//! publishes the mission status (`lodestar/mission/status`) on every change:
//! waiting → executing → done | aborted (plan failed, timeout `Σ(τ + settle) + 5 s` as the
//! in-process runner, or the operator's abort on `lodestar/operator/command`).

use lodestar_algo::control::{Limits, References};
use lodestar_algo::geometry::frames::Rep103Pose;
use lodestar_algo::mission::MissionConfig;
use lodestar_algo::planner::{self, PlannerParams};
use lodestar_msgs::convert::{bearing_from_phi, body_from_reduced, yaw_from_theta};
use lodestar_msgs::{
    AbortReason, CommandMode, Header, LandmarkObservation, LandmarkStatus, MissionCommand,
    MissionCommandKind, MissionState, MissionStatus, NodeRole, Plan, Pose2, PrimitiveKind,
    PrimitiveRef, Sample, VelocityCommand, topics,
};
use lodestar_node::config::{ConfigError, ServiceConfig, non_negative};
use lodestar_node::{
    Clock, Ctx, Flow, Inbox, LoopExit, NodeEnv, NodeError, Outbox, Shutdown, Stamp, waitloop,
};
use serde::Deserialize;

/// The `params` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawConfig {
    /// Time a primitive may take after its τ (as the controller's), seconds.
    #[serde(default)]
    pub settle_s: Option<f64>,
    /// The references peak at this fraction of the wheel-speed bound (as the controller's).
    #[serde(default)]
    pub reference_speed_fraction: Option<f64>,
    /// Abort after this much mission time, seconds (default `Σ(τ + settle) + 5`).
    #[serde(default)]
    pub max_time_s: Option<f64>,
}

/// The validated configuration.
#[derive(Debug, Clone, Copy)]
pub struct Config {
    /// Goal, REP-103 start frame.
    pub goal: Rep103Pose,
    /// Limits of the planner and the references.
    pub limits: Limits,
    /// Settle time per primitive, seconds.
    pub settle_s: f64,
    /// Explicit time limit, seconds.
    pub max_time_s: Option<f64>,
}

impl ServiceConfig for Config {
    type Raw = RawConfig;

    fn validate(raw: RawConfig, env: &NodeEnv) -> Result<Self, ConfigError> {
        let d = MissionConfig::default();
        let mut limits = d.limits;
        if let Some(f) = raw.reference_speed_fraction {
            if !(f.is_finite() && f > 0.0 && f <= 1.0) {
                return Err(ConfigError::invalid(
                    "reference_speed_fraction",
                    "must be in (0, 1]",
                ));
            }
            limits.reference_speed_fraction = f;
        }
        let settle_s = non_negative("settle_s", raw.settle_s.unwrap_or(d.settle_s))?;
        if let Some(t) = raw.max_time_s {
            non_negative("max_time_s", t)?;
        }
        let g = env.mission.goal;
        Ok(Config {
            goal: Rep103Pose::new(g[0], g[1], g[2].to_radians()),
            limits,
            settle_s,
            max_time_s: raw.max_time_s,
        })
    }
}

/// The supervisor's state.
#[derive(Debug, Clone)]
pub struct State {
    cfg: Config,
    /// The mission state.
    pub state: MissionState,
    /// Why it aborted.
    pub reason: AbortReason,
    plan_id: u32,
    count: u8,
    index: u8,
    optimal_s: f64,
    start_stamp_ns: u64,
    max_time_s: f64,
    executed_s: f64,
    last_cmd: Option<VelocityCommand>,
}

/// What a step asks to publish.
#[derive(Debug, Clone, Copy, Default)]
pub struct Actions {
    /// A new plan to publish.
    pub plan: Option<Plan>,
    /// The status changed: publish it.
    pub status_changed: bool,
}

impl State {
    /// Waiting for the first reading.
    pub fn new(cfg: Config) -> Self {
        Self {
            cfg,
            state: MissionState::Waiting,
            reason: AbortReason::None,
            plan_id: 0,
            count: 0,
            index: 0,
            optimal_s: 0.0,
            start_stamp_ns: 0,
            max_time_s: f64::INFINITY,
            executed_s: 0.0,
            last_cmd: None,
        }
    }

    fn abort(&mut self, reason: AbortReason) -> Actions {
        if matches!(self.state, MissionState::Done | MissionState::Aborted) {
            return Actions::default();
        }
        self.state = MissionState::Aborted;
        self.reason = reason;
        Actions {
            plan: None,
            status_changed: true,
        }
    }

    /// An observation: the first detected one, while waiting, makes the plan.
    pub fn on_observation(&mut self, obs: &LandmarkObservation) -> Actions {
        if self.state != MissionState::Waiting || obs.status != u8::from(LandmarkStatus::Detected) {
            return Actions::default();
        }
        let r0 = obs.reduced();
        let params = PlannerParams {
            half_axle_m: self.cfg.limits.half_axle_m,
            wheel_speed_m_s: self.cfg.limits.wheel_speed_max_m_s,
        };
        let made = planner::plan(self.cfg.goal, &params)
            .map_err(|e| e.to_string())
            .and_then(|p| {
                References::from_plan(&p, r0, &self.cfg.limits)
                    .map(|r| (p, r))
                    .map_err(|e| e.to_string())
            });
        let (plan, refs) = match made {
            Ok(v) => v,
            Err(e) => {
                tracing::error!("no plan: {e}");
                return self.abort(AbortReason::PlanFailed);
            }
        };
        self.plan_id += 1;
        self.count = refs.len() as u8;
        self.index = 0;
        self.optimal_s = plan.time_s;
        self.start_stamp_ns = obs.header.source_stamp_ns;
        self.max_time_s = self.cfg.max_time_s.unwrap_or_else(|| {
            refs.as_slice()
                .iter()
                .map(|r| r.tau_s + self.cfg.settle_s)
                .sum::<f64>()
                + 5.0
        });
        self.state = MissionState::Executing;
        let mut p = Plan::ZEROED;
        p.plan_id = self.plan_id;
        p.goal = Pose2::from(self.cfg.goal);
        p.optimal_time_s = plan.time_s;
        p.reference_time_s = refs.total_tau_s();
        p.half_axle_m = params.half_axle_m;
        p.wheel_speed_m_s = params.wheel_speed_m_s;
        p.landmark_x_m = obs.x_m;
        p.landmark_y_m = obs.y_m;
        p.start_stamp_ns = obs.header.source_stamp_ns;
        let mut start = 0.0;
        for r in refs.as_slice() {
            let mut q = PrimitiveRef::ZEROED;
            match r.kind {
                lodestar_algo::control::PrimitiveKind::Rotation => {
                    q.kind = PrimitiveKind::Rotate.into();
                    q.angle_rad = r.amount;
                    q.duration_s = params.half_axle_m * r.amount.abs() / params.wheel_speed_m_s;
                }
                lodestar_algo::control::PrimitiveKind::Line => {
                    q.kind = PrimitiveKind::Translate.into();
                    q.distance_m = r.amount;
                    q.duration_s = r.amount.abs() / params.wheel_speed_m_s;
                }
            }
            q.tau_s = r.tau_s;
            q.start_time_s = start;
            start += r.tau_s;
            let b = body_from_reduced(r.reading0);
            q.x_ref_m = b.x_m;
            q.y_ref_m = b.y_m;
            q.yaw_ref_rad = yaw_from_theta(r.pose0.theta_rad);
            q.bearing_ref_rad = bearing_from_phi(r.phi0_rad);
            let _ = p.push_primitive(q);
        }
        tracing::info!(
            primitives = self.count,
            optimal_s = plan.time_s,
            "planned from the first reading"
        );
        Actions {
            plan: Some(p),
            status_changed: true,
        }
    }

    /// A controller command at mission time `t_s`: progress, done, timeout.
    pub fn on_command(&mut self, cmd: &VelocityCommand, t_s: f64) -> Actions {
        self.last_cmd = Some(*cmd);
        if self.state != MissionState::Executing || cmd.plan_id != self.plan_id {
            return Actions::default();
        }
        let idx = cmd.primitive_index;
        let done = cmd.mode == u8::from(CommandMode::Stopped) && idx == self.count;
        if done {
            self.state = MissionState::Done;
            self.index = idx;
            self.executed_s = t_s;
            return Actions {
                plan: None,
                status_changed: true,
            };
        }
        if t_s >= self.max_time_s {
            self.executed_s = t_s;
            return self.abort(AbortReason::Timeout);
        }
        self.executed_s = t_s;
        if idx != lodestar_msgs::NO_PRIMITIVE && idx != self.index {
            self.index = idx;
            return Actions {
                plan: None,
                status_changed: true,
            };
        }
        Actions::default()
    }

    /// The operator's command.
    pub fn on_operator(&mut self, c: &MissionCommand) -> Actions {
        match c.kind() {
            Ok(MissionCommandKind::Abort) => self.abort(AbortReason::Operator),
            _ => Actions::default(),
        }
    }

    /// The status sample's payload.
    pub fn fill_status(&self, s: &mut MissionStatus) {
        s.plan_id = self.plan_id;
        s.state = self.state.into();
        s.abort_reason = self.reason.into();
        s.primitive_index = self.index;
        s.primitive_count = self.count;
        s.goal = Pose2::from(self.cfg.goal);
        s.optimal_time_s = self.optimal_s;
        s.executed_time_s = self.executed_s;
        if let Some(c) = &self.last_cmd {
            s.final_err_x_m = c.err_x_m;
            s.final_err_y_m = c.err_y_m;
            s.final_err_yaw_rad = c.err_yaw_rad;
            s.final_err_bearing_rad = c.err_bearing_rad;
        }
    }
}

/// Runs the supervisor until a signal or the shutdown event.
pub fn run(ctx: Ctx, cfg: Config, shutdown: Shutdown) -> Result<LoopExit, NodeError> {
    let landmarks: Inbox<LandmarkObservation> = ctx.subscribe(&topics::LANDMARK)?;
    let commands: Inbox<VelocityCommand> = ctx.subscribe(&topics::COMMAND)?;
    let operator: Inbox<MissionCommand> = ctx.subscribe(&topics::MISSION_COMMAND)?;
    let mut plan_out: Outbox<Plan> = ctx.publish(&topics::PLAN, NodeRole::Plan)?;
    let mut status_out: Outbox<MissionStatus> =
        ctx.publish(&topics::MISSION_STATUS, NodeRole::Mission)?;
    let ws = ctx.waitset()?;
    let attach_err = |e| NodeError::setup("waitset attachment", e);
    let g_l = ws
        .attach_notification(landmarks.listener())
        .map_err(attach_err)?;
    let g_c = ws
        .attach_notification(commands.listener())
        .map_err(attach_err)?;
    let g_o = ws
        .attach_notification(operator.listener())
        .map_err(attach_err)?;
    ctx.ready()?;
    let mut state = State::new(cfg);
    let env = &ctx.env;
    let clock = &ctx.clock;
    let mut publish = |state: &State, a: Actions, up: &Header| -> Result<(), NodeError> {
        clock.observe(up.source_stamp_ns);
        let now = clock.now_ns();
        if let Some(p) = a.plan {
            plan_out.send(Stamp::Derived(up), now, |s| {
                let h = s.header;
                *s = p;
                s.header = h;
            })?;
        }
        if a.status_changed {
            status_out.send(Stamp::Derived(up), now, |s| state.fill_status(s))?;
            tracing::info!(state = %state.state, primitive = state.index, "mission status");
        }
        Ok(())
    };
    publish(
        &state,
        Actions {
            plan: None,
            status_changed: true,
        },
        &Header::ZEROED,
    )?;
    waitloop::run(&ctx.node, &ws, &shutdown, |id| {
        if id.has_event_from(&g_o) {
            operator.drain_events()?;
            while let Some(c) = operator.receive()? {
                let a = state.on_operator(&c);
                publish(&state, a, &c.header)?;
            }
        }
        if id.has_event_from(&g_l) {
            landmarks.drain_events()?;
            while let Some(o) = landmarks.receive()? {
                let a = state.on_observation(&o);
                publish(&state, a, &o.header)?;
            }
        }
        if id.has_event_from(&g_c) {
            commands.drain_events()?;
            while let Some(c) = commands.receive()? {
                let t = env.time_s(c.header.source_stamp_ns, state.start_stamp_ns);
                let a = state.on_command(&c, t);
                publish(&state, a, &c.header)?;
            }
        }
        Ok(Flow::Continue)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn waits_plans_follows_and_finishes() {
        let mut env = NodeEnv::standalone("supervisor");
        env.mission.goal = [1.0, 0.5, 90.0];
        let mut s = State::new(Config::from_env(&env).unwrap());
        let mut obs = LandmarkObservation::ZEROED;
        obs.status = LandmarkStatus::Lost.into();
        assert!(s.on_observation(&obs).plan.is_none());
        assert_eq!(s.state, MissionState::Waiting);
        obs.status = LandmarkStatus::Detected.into();
        obs.x_m = 2.0;
        obs.y_m = 1.0;
        let a = s.on_observation(&obs);
        let plan = a.plan.expect("planned");
        assert_eq!(s.state, MissionState::Executing);
        assert!(plan.primitive_count >= 1 && plan.optimal_time_s > 0.0);
        let mut cmd = VelocityCommand::ZEROED;
        cmd.plan_id = plan.plan_id;
        cmd.mode = CommandMode::Tracking.into();
        cmd.primitive_index = 0;
        assert!(!s.on_command(&cmd, 0.1).status_changed);
        cmd.mode = CommandMode::Stopped.into();
        cmd.primitive_index = plan.primitive_count;
        assert!(s.on_command(&cmd, 5.0).status_changed);
        assert_eq!(s.state, MissionState::Done);
        assert_eq!(s.executed_s, 5.0);
    }

    #[test]
    fn times_out_and_obeys_the_operator() {
        let env = NodeEnv::standalone("supervisor");
        let mut s = State::new(Config::from_env(&env).unwrap());
        let mut obs = LandmarkObservation::ZEROED;
        obs.status = LandmarkStatus::Detected.into();
        obs.x_m = 2.0;
        let plan = s.on_observation(&obs).plan.unwrap();
        let mut cmd = VelocityCommand::ZEROED;
        cmd.plan_id = plan.plan_id;
        cmd.mode = CommandMode::Tracking.into();
        s.on_command(&cmd, 1e6);
        assert_eq!(
            (s.state, s.reason),
            (MissionState::Aborted, AbortReason::Timeout)
        );
        let mut s = State::new(Config::from_env(&env).unwrap());
        let mut c = MissionCommand::ZEROED;
        c.kind = MissionCommandKind::Abort.into();
        assert!(s.on_operator(&c).status_changed);
        assert_eq!(s.reason, AbortReason::Operator);
    }
}
