//! # lodestar-motor-bridge
//!
//! The last stage before the wheels: forwards the controller's commands
//! (`lodestar/control/wheel_cmd`) to the base (`lodestar/motor/wheel_cmd`; the simulator now,
//! ARCOS later), and stands guard:
//! - **watchdog**: no command for `watchdog_periods` control periods (a WaitSet deadline) → a
//!   zero command (mode `Stale`), repeated every period while it lasts;
//! - **e-stop**: the operator's abort (`lodestar/operator/command`, e.g. the launcher when a
//!   process died) latches zero (mode `Aborted`);
//! - **shutdown**: on SIGINT/SIGTERM a final zero command before exiting.
//!
//! With `record_path` set (`lodestar bench`), it also keeps the hop stamps of every command that
//! derives from a scan, plus its receipt stamp, in a preallocated table (no allocation per
//! sample), and writes them as JSON at the end.

use lodestar_msgs::{
    CommandMode, MissionCommand, MissionCommandKind, NodeRole, VelocityCommand, topics,
};
use lodestar_node::config::{ConfigError, ServiceConfig, positive};
use lodestar_node::{
    Clock, Ctx, Flow, Inbox, LoopExit, NodeEnv, NodeError, Outbox, Shutdown, Stamp,
    topics as node_topics, waitloop,
};
use serde::Deserialize;
use std::time::Duration;

/// The `params` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawConfig {
    /// No command for this many control periods → zero.
    #[serde(default = "default_watchdog")]
    pub watchdog_periods: f64,
    /// Record the hop stamps of every scan-derived command and write them here at the end.
    #[serde(default)]
    pub record_path: Option<String>,
    /// How many commands to record at most (preallocated).
    #[serde(default = "default_capacity")]
    pub record_capacity: usize,
}

fn default_capacity() -> usize {
    1 << 20
}

fn default_watchdog() -> f64 {
    3.0
}

/// The validated configuration.
#[derive(Debug, Clone)]
pub struct Config {
    /// Staleness limit, seconds.
    pub watchdog_s: f64,
    /// Where to write the hop-stamp recording (`lodestar bench`).
    pub record_path: Option<String>,
    /// Recording capacity, commands.
    pub record_capacity: usize,
}

impl ServiceConfig for Config {
    type Raw = RawConfig;

    fn validate(raw: RawConfig, env: &NodeEnv) -> Result<Self, ConfigError> {
        Ok(Config {
            watchdog_s: positive("watchdog_periods", raw.watchdog_periods)?
                * env.mission.control_period_s(),
            record_path: raw.record_path,
            record_capacity: raw.record_capacity,
        })
    }
}

/// One recorded command: receipt stamp, then the hop stamps (scan first), ns.
pub type Record = [u64; 1 + lodestar_msgs::MAX_HOPS];

/// The hop stamps of received commands and each link's consumer work (preallocated; full =
/// later ones are not kept).
#[derive(Debug, Default)]
pub struct Recorder {
    records: Vec<Record>,
    /// Per record, the work of each link's consumer ([`lodestar_msgs::Hop::work_ns`]): the
    /// next hop's, and for the last link this bridge's own, from its wake-up to the receipt.
    works: Vec<[u64; lodestar_msgs::MAX_HOPS]>,
    hops: usize,
    roles: Vec<String>,
}

impl Recorder {
    /// Room for `capacity` commands.
    pub fn new(capacity: usize) -> Self {
        Self {
            records: Vec::with_capacity(capacity),
            works: Vec::with_capacity(capacity),
            hops: 0,
            roles: Vec::new(),
        }
    }

    /// Keeps `cmd`'s stamps and works if it derives from a scan (and there is room; no
    /// allocation). `woke_ns`: when this thread woke for it (0: not measured).
    pub fn record(&mut self, cmd: &VelocityCommand, receipt_ns: u64, woke_ns: u64) {
        let hops = cmd.header.hops();
        if hops.first().and_then(|h| h.role().ok()) != Some(NodeRole::Scan)
            || self.records.len() == self.records.capacity()
        {
            return;
        }
        if self.roles.is_empty() {
            self.hops = hops.len();
            self.roles = hops
                .iter()
                .map(|h| h.role().map_or_else(|_| "?".into(), |r| format!("{r:?}")))
                .collect();
        }
        if hops.len() != self.hops {
            return;
        }
        let mut r: Record = [0; 1 + lodestar_msgs::MAX_HOPS];
        r[0] = receipt_ns;
        for (d, h) in r[1..].iter_mut().zip(hops) {
            *d = h.stamp_ns;
        }
        self.records.push(r);
        self.works.push(cmd.header.link_works(woke_ns, receipt_ns));
    }

    /// `{"roles": [..], "records": [[receipt, hop0, ..], ..], "work_ns": [[link0, ..], ..]}`
    /// (`work_ns`: per record, each link's consumer work; 0 = not measured).
    pub fn to_json(&self) -> String {
        let recs: Vec<&[u64]> = self.records.iter().map(|r| &r[..1 + self.hops]).collect();
        let works: Vec<&[u64]> = self.works.iter().map(|w| &w[..self.hops]).collect();
        serde_json::json!({"roles": self.roles, "records": recs, "work_ns": works}).to_string()
    }
}

/// What to send to the base for one input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Output {
    /// Forward the command as it is.
    Forward,
    /// Zero, with this mode.
    Zero(CommandMode),
}

/// The bridge's state: the e-stop latch.
#[derive(Debug, Clone, Copy, Default)]
pub struct State {
    /// Latched by the operator's abort.
    pub estopped: bool,
}

/// The pure step: a command in, what goes to the base out.
pub fn step(state: &State, cmd: &VelocityCommand) -> Output {
    let finite = cmd.v_m_s.is_finite() && cmd.omega_rad_s.is_finite();
    if state.estopped {
        Output::Zero(CommandMode::Aborted)
    } else if !finite {
        Output::Zero(CommandMode::Stopped)
    } else {
        Output::Forward
    }
}

fn send(
    out: &mut Outbox<VelocityCommand>,
    stamp: Stamp<'_>,
    now: u64,
    input: Option<&VelocityCommand>,
    o: Output,
) -> Result<(), NodeError> {
    out.send(stamp, now, |c| match (o, input) {
        (Output::Forward, Some(cmd)) => {
            let h = c.header;
            *c = *cmd;
            c.header = h;
        }
        (Output::Forward, None) => {
            c.mode = CommandMode::Stopped.into();
        }
        (Output::Zero(mode), _) => {
            c.mode = mode.into();
        }
    })
    .map(|_| ())
}

/// Sends a zero command of `mode`, stamped as its own source at `now`.
fn send_zero(
    out: &mut Outbox<VelocityCommand>,
    now: u64,
    mode: CommandMode,
) -> Result<(), NodeError> {
    send(out, Stamp::Source(now), now, None, Output::Zero(mode))
}

/// Runs the bridge until a signal or the shutdown event; always ends with a zero command.
pub fn run(ctx: Ctx, cfg: Config, shutdown: Shutdown) -> Result<LoopExit, NodeError> {
    let commands: Inbox<VelocityCommand> = ctx.subscribe(&topics::COMMAND)?;
    let operator: Inbox<MissionCommand> = ctx.subscribe(&topics::MISSION_COMMAND)?;
    let mut base: Outbox<VelocityCommand> =
        ctx.publish(&node_topics::BASE_COMMAND, NodeRole::Motor)?;
    let ws = ctx.waitset()?;
    let attach_err = |e| NodeError::setup("waitset attachment", e);
    let g_cmd = ws
        .attach_deadline(&commands, Duration::from_secs_f64(cfg.watchdog_s))
        .map_err(attach_err)?;
    let g_op = ws.attach_notification(&operator).map_err(attach_err)?;
    let mut recorder = Recorder::new(if cfg.record_path.is_some() {
        cfg.record_capacity
    } else {
        0
    });
    ctx.ready()?;
    let mut state = State::default();
    let clock = &ctx.clock;
    let exit = waitloop::run(&ctx.node, &ws, &shutdown, |id| {
        if id.has_event_from(&g_op) {
            let mut abort = false;
            operator.for_each(|c| abort |= c.kind() == Ok(MissionCommandKind::Abort))?;
            if abort && !state.estopped {
                state.estopped = true;
                tracing::warn!("operator abort: motors stopped (latched)");
                send_zero(&mut base, clock.now_ns(), CommandMode::Aborted)?;
            }
        }
        if id.has_missed_deadline(&g_cmd) {
            tracing::debug!("command stale: zero");
            send_zero(&mut base, clock.now_ns(), CommandMode::Stale)?;
        } else if id.has_event_from(&g_cmd) {
            while let Some(c) = commands.receive()? {
                recorder.record(&c, lodestar_msgs::monotonic_now_ns(), waitloop::woke_ns());
                ctx.clock.observe(c.header.source_stamp_ns);
                let now = clock.now_ns();
                send(
                    &mut base,
                    Stamp::Derived(&c.header),
                    now,
                    Some(&c),
                    step(&state, &c),
                )?;
            }
        }
        Ok(Flow::Continue)
    })?;
    send_zero(&mut base, clock.now_ns(), CommandMode::Stopped)?;
    tracing::info!("stopped: zero velocity sent");
    if let Some(p) = &cfg.record_path {
        std::fs::write(p, recorder.to_json())
            .map_err(|e| NodeError::Env(format!("cannot write {p}: {e}")))?;
    }
    Ok(exit)
}

#[cfg(test)]
mod tests {
    use super::*;
    use lodestar_msgs::Sample;

    #[test]
    fn forwards_until_estopped_and_never_forwards_nan() {
        let mut cmd = VelocityCommand::ZEROED;
        cmd.v_m_s = 0.3;
        let mut s = State::default();
        assert_eq!(step(&s, &cmd), Output::Forward);
        cmd.omega_rad_s = f64::NAN;
        assert_eq!(step(&s, &cmd), Output::Zero(CommandMode::Stopped));
        cmd.omega_rad_s = 0.0;
        s.estopped = true;
        assert_eq!(step(&s, &cmd), Output::Zero(CommandMode::Aborted));
    }
}
