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
//!
//! The references' profile is the graph's `[mission] reference` (the controller reads the same
//! table, so the two cannot disagree).
//!
//! # Replanning (issue 8 §3)
//! With `[mission] replan = { max_attempts = N }` (`N > 0`; default 0 = off) the supervisor
//! mirrors the in-process runner (`lodestar_algo::mission`, module docs "Replanning"). The
//! controller then reports the end of a plan with a *verdict request* (mode `Stale`, primitive
//! index = the plan's count: the lockstep simulator does not step on it) instead of its final
//! `Stopped` command, and waits. For that command's stamp `k` the supervisor takes the reading
//! `r_k` (`lodestar/landmarks/detections`) and the heading the controller used, `θ̃_k`
//! (`lodestar/orientation/estimate`), and
//! 1. estimates the pose ([`estimated_pose`]) with the landmark's position from the first
//!    reading;
//! 2. checks the tolerance ([`ReplanPolicy::within`]): within it, or no attempts left, the
//!    mission is done at `k`;
//! 3. otherwise plans from the estimate ([`corrective_references`]) and publishes the plan with
//!    the next `plan_id` (`start_stamp_ns` = `k`, landmark = the first reading); the controller
//!    rebuilds the same references from the same inputs and answers stamp `k` with the new
//!    plan's first command. The time limit restarts as the runner's.
//!
//! Every attempt is logged (its estimated errors and verdict) and counted in the status: the
//! attempt index is `plan_id − 1`.

use lodestar_algo::control::{Limits, References};
use lodestar_algo::geometry::frames::{Rep103Pose, pose_from_rep103};
use lodestar_algo::geometry::{Pose, Reduced, World, wrap_angle};
use lodestar_algo::mission::{MissionConfig, ReplanPolicy, corrective_references, estimated_pose};
use lodestar_algo::planner::{self, PlannerParams};
use lodestar_msgs::convert::{bearing_from_phi, body_from_reduced, yaw_from_theta};
use lodestar_msgs::{
    AbortReason, CommandMode, Header, HeadingEstimate, LandmarkObservation, LandmarkStatus,
    MissionCommand, MissionCommandKind, MissionState, MissionStatus, NodeRole, Plan, Pose2,
    PrimitiveKind, PrimitiveRef, Sample, VelocityCommand, topics,
};
use lodestar_node::config::{ConfigError, ServiceConfig, non_negative};
use lodestar_node::{
    Clock, Ctx, Flow, Inbox, LoopExit, NodeEnv, NodeError, Outbox, Reader, Shutdown, Stamp,
    waitloop,
};
use serde::Deserialize;

/// The `params` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawConfig {
    /// Time a primitive may take after its τ (as the controller's), seconds.
    #[serde(default)]
    pub settle_s: Option<f64>,
    /// Abort after this much mission time, seconds (default `Σ(τ + settle) + 5`).
    #[serde(default)]
    pub max_time_s: Option<f64>,
}

/// The validated configuration.
#[derive(Debug, Clone, Copy)]
pub struct Config {
    /// Goal, REP-103 start frame.
    pub goal: Rep103Pose,
    /// Limits of the planner and the references (profile from `[mission] reference`).
    pub limits: Limits,
    /// Settle time per primitive, seconds.
    pub settle_s: f64,
    /// Explicit time limit, seconds.
    pub max_time_s: Option<f64>,
    /// Replanning (`[mission] replan`; default off).
    pub replan: ReplanPolicy,
}

impl ServiceConfig for Config {
    type Raw = RawConfig;

    fn validate(raw: RawConfig, env: &NodeEnv) -> Result<Self, ConfigError> {
        let d = MissionConfig::default();
        let limits = env.mission.reference.apply(d.limits);
        limits
            .validate()
            .map_err(|e| ConfigError::invalid("mission.reference", e.to_string()))?;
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
            replan: env.mission.replan,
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
    /// The first reading, body frame (every plan message carries it).
    first_reading_body: (f64, f64),
    /// The landmark's world position from the first reading (paper frame).
    landmark: World,
    /// Recent readings by source stamp (replanning).
    readings: [Option<(u64, Reduced)>; RECENT],
    /// Recent headings θ̃ (paper frame) by source stamp (replanning).
    headings: [Option<(u64, f64)>; RECENT],
    /// Every finished attempt, the original plan first.
    pub attempts: Vec<AttemptEnd>,
}

/// Readings and headings kept for the replanning look-up.
const RECENT: usize = 8;

/// How one attempt (the original plan, or a corrective one) ended, by the robot's estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttemptEnd {
    /// 0 for the original plan, then 1, 2, …
    pub index: u32,
    /// Mission time at its end, seconds.
    pub t_end_s: f64,
    /// The estimated pose at its end, paper frame.
    pub estimate: Pose,
    /// Distance of the estimated position from the goal, metres.
    pub estimated_position_error_m: f64,
    /// `wrap(θ̃ − θ_goal)`, radians.
    pub estimated_yaw_error_rad: f64,
    /// Within the replanning tolerances.
    pub within_tolerance: bool,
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
            first_reading_body: (0.0, 0.0),
            landmark: World::default(),
            readings: [None; RECENT],
            headings: [None; RECENT],
            attempts: Vec::new(),
        }
    }

    /// The attempt now executing (0 = the original plan).
    pub fn attempt(&self) -> u32 {
        self.plan_id.saturating_sub(1)
    }

    /// A heading estimate (kept for the replanning look-up).
    pub fn on_heading(&mut self, h: &HeadingEstimate) {
        let slot = (h.header.seq % RECENT as u64) as usize;
        self.headings[slot] = Some((h.header.source_stamp_ns, h.theta_rad()));
    }

    fn reading_at(&self, stamp: u64) -> Option<Reduced> {
        self.readings
            .iter()
            .flatten()
            .find(|(s, _)| *s == stamp)
            .map(|(_, r)| *r)
    }

    fn heading_at(&self, stamp: u64) -> Option<f64> {
        self.headings
            .iter()
            .flatten()
            .find(|(s, _)| *s == stamp)
            .map(|(_, t)| *t)
    }

    fn deadline(&self, t_s: f64, refs: &References) -> f64 {
        lodestar_algo::mission::deadline_s(self.cfg.max_time_s, self.cfg.settle_s, t_s, refs)
    }

    /// The plan sample of `refs` (the next `plan_id`), starting at `start_stamp_ns`.
    fn plan_message(
        &mut self,
        optimal_time_s: f64,
        refs: &References,
        start_stamp_ns: u64,
    ) -> Plan {
        self.plan_id += 1;
        self.count = refs.len() as u8;
        self.index = 0;
        let params = self.planner_params();
        let mut p = Plan::ZEROED;
        p.plan_id = self.plan_id;
        p.goal = Pose2::from(self.cfg.goal);
        p.optimal_time_s = optimal_time_s;
        p.reference_time_s = refs.total_tau_s();
        p.half_axle_m = params.half_axle_m;
        p.wheel_speed_m_s = params.wheel_speed_m_s;
        p.landmark_x_m = self.first_reading_body.0;
        p.landmark_y_m = self.first_reading_body.1;
        p.start_stamp_ns = start_stamp_ns;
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
        p
    }

    fn planner_params(&self) -> PlannerParams {
        PlannerParams {
            half_axle_m: self.cfg.limits.half_axle_m,
            wheel_speed_m_s: self.cfg.limits.wheel_speed_max_m_s,
        }
    }

    fn finish(&mut self, t_s: f64) -> Actions {
        self.state = MissionState::Done;
        self.index = self.count;
        self.executed_s = t_s;
        Actions {
            plan: None,
            status_changed: true,
        }
    }

    /// The end of the current plan at `stamp` (mission time `t_s`) with replanning on: steps
    /// 1–3 of the module docs, "Replanning".
    fn on_plan_end(&mut self, stamp: u64, t_s: f64) -> Actions {
        let (Some(reading), Some(theta)) = (self.reading_at(stamp), self.heading_at(stamp)) else {
            tracing::warn!(
                stamp,
                "no reading or heading for the plan's end: not replanning"
            );
            return self.finish(t_s);
        };
        let est = estimated_pose(self.landmark, reading, theta);
        let goal = pose_from_rep103(self.cfg.goal);
        let end = AttemptEnd {
            index: self.attempt(),
            t_end_s: t_s,
            estimate: est,
            estimated_position_error_m: (est.x_m - goal.x_m).hypot(est.y_m - goal.y_m),
            estimated_yaw_error_rad: wrap_angle(est.theta_rad - goal.theta_rad),
            within_tolerance: self.cfg.replan.within(&est, &goal),
        };
        self.attempts.push(end);
        let last = end.index >= self.cfg.replan.max_attempts;
        tracing::info!(
            attempt = end.index,
            t_s,
            estimated_error_mm = end.estimated_position_error_m * 1e3,
            estimated_yaw_error_deg = end.estimated_yaw_error_rad.to_degrees(),
            within_tolerance = end.within_tolerance,
            "attempt ended{}",
            if end.within_tolerance {
                ""
            } else if last {
                ": outside tolerance, no attempts left"
            } else {
                ": outside tolerance, replanning"
            }
        );
        if end.within_tolerance || last {
            return self.finish(t_s);
        }
        let (plan, refs) =
            match corrective_references(est, self.cfg.goal, reading, &self.cfg.limits) {
                Ok(v) => v,
                Err(e) => {
                    tracing::error!("no corrective plan: {e}");
                    return self.abort(AbortReason::PlanFailed);
                }
            };
        if refs.is_empty() {
            return self.finish(t_s);
        }
        self.max_time_s = self.deadline(t_s, &refs);
        self.executed_s = t_s;
        let p = self.plan_message(plan.time_s, &refs, stamp);
        tracing::info!(
            attempt = self.attempt(),
            primitives = self.count,
            optimal_s = plan.time_s,
            "corrective plan from the estimated pose"
        );
        Actions {
            plan: Some(p),
            status_changed: true,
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
        if obs.status == u8::from(LandmarkStatus::Detected) {
            let slot = (obs.header.seq % RECENT as u64) as usize;
            self.readings[slot] = Some((obs.header.source_stamp_ns, obs.reduced()));
        }
        if self.state != MissionState::Waiting || obs.status != u8::from(LandmarkStatus::Detected) {
            return Actions::default();
        }
        let r0 = obs.reduced();
        let params = self.planner_params();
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
        self.optimal_s = plan.time_s;
        self.start_stamp_ns = obs.header.source_stamp_ns;
        self.first_reading_body = (obs.x_m, obs.y_m);
        self.landmark = refs.landmark;
        self.max_time_s = self.deadline(0.0, &refs);
        self.state = MissionState::Executing;
        let p = self.plan_message(plan.time_s, &refs, obs.header.source_stamp_ns);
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
        // The controller's verdict request (replanning on): the plan ended at this stamp.
        let ended = cmd.mode == u8::from(CommandMode::Stale) && idx == self.count;
        if ended && self.cfg.replan.enabled() {
            return self.on_plan_end(cmd.header.source_stamp_ns, t_s);
        }
        if done || ended {
            return self.finish(t_s);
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
    // Replanning needs the heading the controller used at the plan's end: read on the
    // readings' and commands' wake-ups (no listener of its own).
    let headings: Option<Reader<HeadingEstimate>> = cfg
        .replan
        .enabled()
        .then(|| ctx.read(&topics::HEADING))
        .transpose()?;
    let mut plan_out: Outbox<Plan> = ctx.publish(&topics::PLAN, NodeRole::Plan)?;
    let mut status_out: Outbox<MissionStatus> =
        ctx.publish(&topics::MISSION_STATUS, NodeRole::Mission)?;
    let ws = ctx.waitset()?;
    let attach_err = |e| NodeError::setup("waitset attachment", e);
    let _g_l = ws.attach_notification(&landmarks).map_err(attach_err)?;
    let g_c = ws.attach_notification(&commands).map_err(attach_err)?;
    let g_o = ws.attach_notification(&operator).map_err(attach_err)?;
    ctx.ready()?;
    let mut state = State::new(cfg);
    let env = &ctx.env;
    let clock = &ctx.clock;
    let mut publish = |state: &State, a: Actions, up: &Header| -> Result<(), NodeError> {
        // A controller that subscribed after the plan was published (a restart, or real sensors
        // streaming before it started) gets the plan from the history with the next reading.
        plan_out.update_connections()?;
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
            while let Some(c) = operator.receive()? {
                let a = state.on_operator(&c);
                publish(&state, a, &c.header)?;
            }
        }
        // Readings and headings before the commands derived from them (replanning looks
        // them up by the command's stamp).
        while let Some(o) = landmarks.receive()? {
            let a = state.on_observation(&o);
            publish(&state, a, &o.header)?;
        }
        if let Some(h) = &headings {
            while let Some(e) = h.receive()? {
                state.on_heading(&e);
            }
        }
        if id.has_event_from(&g_c) {
            while let Some(c) = commands.receive()? {
                if let Some(h) = &headings {
                    // What arrived since the reads above (the command's own reading and heading
                    // reached this process before the command was published).
                    while let Some(o) = landmarks.receive()? {
                        let a = state.on_observation(&o);
                        publish(&state, a, &o.header)?;
                    }
                    while let Some(e) = h.receive()? {
                        state.on_heading(&e);
                    }
                }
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

    /// Replanning: the controller's verdict request at a pose short of the goal gets a
    /// corrective plan (next id, same first reading, starting at the request's stamp); one
    /// within tolerance ends the mission; without attempts left the mission ends as well.
    #[test]
    fn replans_from_the_estimate_until_within_tolerance() {
        use lodestar_algo::geometry::{frames::pose_from_rep103, world_to_reduced};
        use lodestar_msgs::convert::body_from_reduced;
        let mut env = NodeEnv::standalone("supervisor");
        env.mission.goal = [1.0, 0.0, 0.0];
        env.mission.replan = ReplanPolicy::attempts(1);
        let cfg = Config::from_env(&env).unwrap();
        assert!(cfg.replan.enabled());
        let mut s = State::new(cfg);
        // The landmark 2 m ahead, 1 m left of the start.
        let landmark =
            World::from_rep103(lodestar_algo::geometry::frames::Rep103Point::new(2.0, 1.0));
        let obs_at = |q: &Pose, stamp: u64, seq: u64| {
            let b = body_from_reduced(world_to_reduced(q, landmark));
            let mut o = LandmarkObservation::ZEROED;
            o.status = LandmarkStatus::Detected.into();
            o.x_m = b.x_m;
            o.y_m = b.y_m;
            o.header.source_stamp_ns = stamp;
            o.header.seq = seq;
            o
        };
        let heading_at = |q: &Pose, stamp: u64, seq: u64| {
            let mut h = HeadingEstimate::ZEROED;
            h.set_theta(q.theta_rad, 0.0);
            h.header.source_stamp_ns = stamp;
            h.header.seq = seq;
            h
        };
        let first = obs_at(&Pose::START, 0, 0);
        let plan = s.on_observation(&first).plan.unwrap();
        assert_eq!((plan.plan_id, s.attempt()), (1, 0));
        // The plan "ended" 10 cm short of the goal.
        let goal = pose_from_rep103(s.cfg.goal);
        let short = Pose::new(goal.x_m, goal.y_m - 0.1, goal.theta_rad);
        s.on_observation(&obs_at(&short, 100, 1));
        s.on_heading(&heading_at(&short, 100, 1));
        let mut cmd = VelocityCommand::ZEROED;
        cmd.plan_id = 1;
        cmd.mode = CommandMode::Stale.into();
        cmd.primitive_index = plan.primitive_count;
        cmd.header.source_stamp_ns = 100;
        let a = s.on_command(&cmd, 4.0);
        let p2 = a.plan.expect("a corrective plan");
        assert_eq!((p2.plan_id, p2.start_stamp_ns), (2, 100));
        assert_eq!((p2.landmark_x_m, p2.landmark_y_m), (first.x_m, first.y_m));
        // 10 cm straight ahead (rotations, if any, of nothing).
        let ahead: f64 = p2.primitives().iter().map(|q| q.distance_m).sum();
        let turn: f64 = p2.primitives().iter().map(|q| q.angle_rad.abs()).sum();
        assert!(
            (ahead - 0.1).abs() < 1e-6 && turn < 1e-6,
            "{:?}",
            p2.primitives()
        );
        assert_eq!(s.state, MissionState::Executing);
        assert_eq!(s.attempts.len(), 1);
        assert!(!s.attempts[0].within_tolerance);
        assert!((s.attempts[0].estimated_position_error_m - 0.1).abs() < 1e-9);
        // The corrective plan ends still 1 cm short, but no attempts are left: done.
        let short = Pose::new(goal.x_m, goal.y_m - 0.01, goal.theta_rad);
        s.on_observation(&obs_at(&short, 200, 2));
        s.on_heading(&heading_at(&short, 200, 2));
        cmd.plan_id = 2;
        cmd.primitive_index = p2.primitive_count;
        cmd.header.source_stamp_ns = 200;
        let a = s.on_command(&cmd, 6.0);
        assert!(a.plan.is_none() && a.status_changed);
        assert_eq!((s.state, s.executed_s), (MissionState::Done, 6.0));
        assert_eq!(s.attempts.len(), 2);
    }

    #[test]
    fn the_reference_profile_comes_from_the_mission_table() {
        use lodestar_algo::control::ReferenceProfile;
        let mut env = NodeEnv::standalone("supervisor");
        env.mission.reference.profile = ReferenceProfile::Trapezoid;
        let cfg = Config::from_env(&env).unwrap();
        assert_eq!(cfg.limits.profile, ReferenceProfile::Trapezoid);
        env.params = serde_json::json!({"reference_speed_fraction": 0.5});
        assert!(
            Config::from_env(&env).is_err(),
            "only the graph-level setting"
        );
    }
}
