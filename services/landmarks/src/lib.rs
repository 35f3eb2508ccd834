//! # lodestar-landmarks
//!
//! The landmark detector (paper Section 9, `lodestar_algo::detector`): for every scan
//! (`lodestar/scan/points`) one observation (`lodestar/landmarks/detections`, derived from the
//! scan): the cylinder's centre in the robot frame, the fit residual and beam count, or the
//! reason it was lost. A tracking gate follows the landmark across scans, predicted with the
//! commanded motion (`lodestar/control/wheel_cmd`).

use lodestar_algo::detector::tracker::{Tracker, TrackerConfig};
use lodestar_algo::detector::{DetectorConfig, LossReason, Observation};
use lodestar_algo::laser::Scan as AlgoScan;
use lodestar_msgs::{
    CommandMode, LandmarkObservation, LandmarkStatus, LostReason, NodeRole, Scan, VelocityCommand,
    topics,
};
use lodestar_node::config::{ConfigError, ServiceConfig, positive};
use lodestar_node::{
    Clock, Ctx, Flow, Inbox, LoopExit, NodeEnv, NodeError, Outbox, Reader, Shutdown, Stamp,
    waitloop,
};
use serde::Deserialize;

/// The `params` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawConfig {
    /// The landmark's diameter, metres.
    #[serde(default = "default_diameter")]
    pub landmark_diameter_m: f64,
    /// Bring each detection from its beams' measurement time to the scan's stamp with the
    /// commanded motion (the tracker's de-skew; default true).
    #[serde(default = "default_deskew")]
    pub deskew: bool,
}

fn default_deskew() -> bool {
    true
}

fn default_diameter() -> f64 {
    0.2
}

/// The validated configuration.
#[derive(Debug, Clone, Copy)]
pub struct Config {
    /// The detector's settings.
    pub detector: DetectorConfig,
    /// The tracker's settings.
    pub tracker: TrackerConfig,
}

impl ServiceConfig for Config {
    type Raw = RawConfig;

    fn validate(raw: RawConfig, _env: &NodeEnv) -> Result<Self, ConfigError> {
        Ok(Config {
            tracker: TrackerConfig {
                deskew: raw.deskew,
                ..TrackerConfig::default()
            },
            detector: DetectorConfig::new(positive(
                "landmark_diameter_m",
                raw.landmark_diameter_m,
            )?),
        })
    }
}

/// Fills an observation sample from the detector's result.
pub fn fill(o: &Observation, scan_seq: u64, radius_m: f64, s: &mut LandmarkObservation) {
    s.scan_seq = scan_seq;
    match o.centre() {
        Some(c) => {
            s.set_reduced(c);
            s.status = LandmarkStatus::Detected.into();
            s.lost_reason = LostReason::None.into();
            s.radius_m = radius_m;
            s.fit_residual_m = o.candidate.residual_rms_m;
            s.beam_count = o.candidate.beams as u32;
        }
        None => {
            if let Some(p) = o.predicted {
                s.set_reduced(p);
            }
            s.status = LandmarkStatus::Lost.into();
            s.lost_reason = match o.lost {
                Some(LossReason::BadScan) => LostReason::BadScan,
                Some(LossReason::NothingInGate)
                | Some(LossReason::Occluded)
                | Some(LossReason::OutOfRange) => LostReason::Gated,
                _ => LostReason::NoCandidate,
            }
            .into();
        }
    }
}

/// Runs the detector until a signal or the shutdown event.
pub fn run(ctx: Ctx, cfg: Config, shutdown: Shutdown) -> Result<LoopExit, NodeError> {
    let scans: Inbox<Scan> = ctx.subscribe(&topics::SCAN)?;
    // The commands only feed the tracker's motion prediction: read on the scan's wake-up
    // (no listener, so the controller's send does not notify this process) — except in
    // lockstep, where a scan waits for the command of the previous one and that command wakes.
    let (commands, quiet_commands): (Option<Inbox<VelocityCommand>>, Option<Reader<_>>) =
        if ctx.env.lockstep {
            (Some(ctx.subscribe(&topics::COMMAND)?), None)
        } else {
            (None, Some(ctx.read(&topics::COMMAND)?))
        };
    let mut out: Outbox<LandmarkObservation> =
        ctx.publish(&topics::LANDMARK, NodeRole::Landmarks)?;
    let ws = ctx.waitset()?;
    let _g = ws
        .attach_notification(&scans)
        .map_err(|e| NodeError::setup("waitset attachment", e))?;
    // Lockstep only: a command may reach this process after the simulator has already stepped on
    // it (the controller's send is not atomic across subscribers), so a scan waits until the
    // command derived from the previous scan is here; the commands wake the loop for that.
    let _g_cmd = match &commands {
        Some(c) => Some(
            ws.attach_notification(c)
                .map_err(|e| NodeError::setup("waitset attachment", e))?,
        ),
        None => None,
    };
    let mut tracker =
        Tracker::new(cfg.detector, cfg.tracker).map_err(|e| NodeError::Env(e.to_string()))?;
    let mut algo = AlgoScan::new_boxed();
    let radius = 0.5 * cfg.detector.landmark_diameter_m;
    let mut last_stamp: Option<u64> = None;
    let mut motion = (0.0, 0.0);
    let mut motion_stamp: Option<u64> = None;
    let lockstep = ctx.env.lockstep;
    ctx.ready()?;
    waitloop::run(&ctx.node, &ws, &shutdown, |_id| {
        let mut take = |c: &VelocityCommand| {
            // Lockstep: the simulator ignores the controller's watchdog zeros (wall-clock
            // timing), so must the motion the tracker predicts and de-skews with.
            if lockstep && c.mode() == Ok(CommandMode::Stale) {
                return;
            }
            motion = (c.v_m_s, c.omega_rad_s);
            motion_stamp = Some(c.header.source_stamp_ns);
        };
        if let Some(c) = &commands {
            c.for_each(&mut take)?;
        }
        if let Some(c) = &quiet_commands {
            c.for_each(&mut take)?;
        }
        if lockstep && last_stamp.is_some() && motion_stamp != last_stamp {
            return Ok(Flow::Continue); // the scan stays queued until its command is here
        }
        while let Some(s) = scans.receive()? {
            let stamp = s.header.source_stamp_ns;
            let dt = last_stamp.map_or(0.0, |l| stamp.saturating_sub(l) as f64 * 1e-9);
            last_stamp = Some(stamp);
            s.copy_to_algo(&mut algo);
            let o = tracker.update(&algo, motion.0, motion.1, dt);
            ctx.clock.observe(stamp);
            let seq = s.header.seq;
            out.send(Stamp::Derived(&s.header), ctx.clock.now_ns(), |m| {
                fill(&o, seq, radius, m)
            })?;
            if lockstep {
                break; // one scan per command
            }
        }
        Ok(Flow::Continue)
    })
}
