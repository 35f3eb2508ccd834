//! # lodestar-orientation
//!
//! The θ estimator (paper Section 6.1): one heading estimate (`lodestar/orientation/estimate`)
//! per landmark observation (`lodestar/landmarks/detections`), derived from it (same source
//! stamp) and carrying its reading (status and centre), so that the controller gets the pair in
//! one sample. `source = "geometric"` (default) uses the landmark readings; `source =
//! "odometry"` the odometry's heading (`lodestar/motor/odometry`, the newest sample at or before the
//! observation's stamp); `source = "fused"` both (`lodestar_algo::estimator::FusedEstimator`,
//! issue 8 §2: the geometric increments weighed against the odometry's by a small Kalman
//! filter); `source = "window"` both, the odometry's whole pose
//! (`lodestar_algo::estimator::WindowEstimator`, issue 8 §2: the last readings and the
//! odometry's heading and distance fitted jointly over a sliding window; on the wire it is
//! reported as `Fused`, the message has no value of its own for it). A lost landmark holds the
//! previous heading (quality `Held`). The first update of the geometric, fused and window
//! sources is reported as `Initial`.

use lodestar_algo::estimator::{Estimator, HeadingSource as AlgoSource, Quality};
use lodestar_algo::geometry::{Pose, Reduced};
use lodestar_msgs::{
    HeadingEstimate, HeadingQuality, HeadingSource, LandmarkObservation, LandmarkStatus, NodeRole,
    Odometry, topics,
};
use lodestar_node::config::{ConfigError, ServiceConfig};
use lodestar_node::{
    Ctx, Flow, Inbox, LoopExit, NodeEnv, NodeError, Outbox, Reader, Shutdown, Stamp, waitloop,
};
use serde::Deserialize;

/// The `params` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawConfig {
    /// `geometric` (default), `odometry`, `fused` or `window` (the last three subscribe to
    /// `lodestar/motor/odometry`).
    #[serde(default)]
    pub source: AlgoSource,
}

/// The validated configuration.
#[derive(Debug, Clone, Copy)]
pub struct Config {
    /// Where θ comes from.
    pub source: AlgoSource,
}

impl ServiceConfig for Config {
    type Raw = RawConfig;

    fn validate(raw: RawConfig, _env: &NodeEnv) -> Result<Self, ConfigError> {
        Ok(Config { source: raw.source })
    }
}

/// The estimator state.
#[derive(Debug, Clone)]
pub struct State {
    estimator: Estimator,
    updates: u32,
}

/// One estimate (paper frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// θ̂, radians.
    pub theta_rad: f64,
    /// The change this step, radians.
    pub delta_rad: f64,
    /// Quality on the wire.
    pub quality: HeadingQuality,
}

impl State {
    /// θ̂₀ = π/2 (the start frame).
    pub fn new(cfg: &Config) -> Self {
        Self {
            estimator: Estimator::new(cfg.source, Pose::START.theta_rad),
            updates: 0,
        }
    }

    /// The source on the wire (`window` is a fusion of the readings and the odometry too:
    /// `Fused`).
    pub fn wire_source(&self) -> HeadingSource {
        match self.estimator.source() {
            AlgoSource::Geometric => HeadingSource::Geometric,
            AlgoSource::Odometry => HeadingSource::Odometry,
            AlgoSource::Fused => HeadingSource::Fused,
            AlgoSource::Window => HeadingSource::Window,
        }
    }
}

/// The pure step: one observation (`None` = landmark lost) and the odometry heading in, the
/// estimate out. The window source gets no odometry distance this way ([`step_pose`] gives it).
pub fn step(state: &mut State, reading: Option<Reduced>, odom_theta_rad: f64) -> Estimate {
    step_with(state, reading, |e, r| e.update(r, odom_theta_rad))
}

/// [`step`] with the odometry's whole pose (paper frame): the window source uses its distance
/// too, the others its heading.
pub fn step_pose(state: &mut State, reading: Option<Reduced>, odom: Pose) -> Estimate {
    step_with(state, reading, |e, r| e.update_pose(r, odom))
}

fn step_with(
    state: &mut State,
    reading: Option<Reduced>,
    update: impl FnOnce(&mut Estimator, Reduced) -> lodestar_algo::estimator::HeadingEstimate,
) -> Estimate {
    let before = state.estimator.theta_rad();
    let Some(r) = reading else {
        return Estimate {
            theta_rad: before,
            delta_rad: 0.0,
            quality: HeadingQuality::Held,
        };
    };
    let e = update(&mut state.estimator, r);
    state.updates += 1;
    let quality = match e.quality {
        Quality::Good if state.updates == 1 && state.estimator.source() != AlgoSource::Odometry => {
            HeadingQuality::Initial
        }
        Quality::Good => HeadingQuality::Good,
        Quality::IllConditioned => HeadingQuality::Weak,
        Quality::InvalidInput => HeadingQuality::Held,
    };
    Estimate {
        theta_rad: e.theta_rad,
        delta_rad: e.theta_rad - before,
        quality,
    }
}

/// Runs the estimator until a signal or the shutdown event.
pub fn run(ctx: Ctx, cfg: Config, shutdown: Shutdown) -> Result<LoopExit, NodeError> {
    let landmarks: Inbox<LandmarkObservation> = ctx.subscribe(&topics::LANDMARK)?;
    // The odometry is read on the reading's wake-up (no listener of its own).
    let odometry: Option<Reader<Odometry>> = match cfg.source {
        AlgoSource::Odometry | AlgoSource::Fused | AlgoSource::Window => {
            Some(ctx.read(&topics::ODOMETRY)?)
        }
        AlgoSource::Geometric => None,
    };
    let mut out: Outbox<HeadingEstimate> = ctx.publish(&topics::HEADING, NodeRole::Orientation)?;
    let ws = ctx.waitset()?;
    let g = ws
        .attach_notification(&landmarks)
        .map_err(|e| NodeError::setup("waitset attachment", e))?;
    ctx.ready()?;
    let mut state = State::new(&cfg);
    let source = state.wire_source();
    let mut odom = Pose::START;
    waitloop::run(&ctx.node, &ws, &shutdown, |id| {
        if id.has_event_from(&g) {
            while let Some(obs) = landmarks.receive()? {
                if let Some(o) = &odometry {
                    // Odometry of this tick was published before the scan it derives from.
                    while let Some(s) = o.receive()? {
                        if s.header.source_stamp_ns <= obs.header.source_stamp_ns {
                            odom = s.pose.to_paper();
                        }
                    }
                }
                let reading =
                    (obs.status == u8::from(LandmarkStatus::Detected)).then(|| obs.reduced());
                let e = step_pose(&mut state, reading, odom);
                ctx.clock.observe(obs.header.source_stamp_ns);
                let now = lodestar_node::Clock::now_ns(&ctx.clock);
                let updates = state.updates;
                out.send(Stamp::Derived(&obs.header), now, |h| {
                    h.set_theta(e.theta_rad, e.delta_rad);
                    h.set_landmark(&obs);
                    h.update_count = updates;
                    h.source = source.into();
                    h.quality = e.quality.into();
                })?;
            }
        }
        Ok(Flow::Continue)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use lodestar_algo::geometry::{World, integrate, world_to_reduced};

    #[test]
    fn tracks_a_turning_robot_and_holds_when_lost() {
        let cfg = Config {
            source: AlgoSource::Geometric,
        };
        let mut s = State::new(&cfg);
        let l = World::new(1.0, 2.0);
        let mut q = Pose::START;
        let mut last = None;
        for _ in 0..20 {
            last = Some(step(&mut s, Some(world_to_reduced(&q, l)), 0.0));
            q = integrate(&q, 0.2, 0.3, 0.1);
        }
        let e = last.unwrap();
        let truth_before_last = q.theta_rad - 0.03;
        assert!(
            (e.theta_rad - truth_before_last).abs() < 1e-9,
            "{} vs {}",
            e.theta_rad,
            truth_before_last
        );
        let held = step(&mut s, None, 0.0);
        assert_eq!(held.theta_rad, e.theta_rad);
        assert_eq!(held.quality, HeadingQuality::Held);
    }

    #[test]
    fn fused_is_selectable_and_tracks_with_the_odometry() {
        let mut env = NodeEnv::standalone("orientation");
        env.params = serde_json::json!({"source": "fused"});
        let cfg = Config::from_env(&env).unwrap();
        assert_eq!(cfg.source, AlgoSource::Fused);
        let mut s = State::new(&cfg);
        assert_eq!(s.wire_source(), HeadingSource::Fused);
        let l = World::new(1.0, 2.0);
        let mut q = Pose::START;
        let mut last = None;
        for i in 0..20 {
            let e = step(&mut s, Some(world_to_reduced(&q, l)), q.theta_rad);
            if i == 0 {
                assert_eq!(e.quality, HeadingQuality::Initial);
            }
            last = Some((e, q.theta_rad));
            q = integrate(&q, 0.2, 0.3, 0.1);
        }
        let (e, truth) = last.unwrap();
        assert!(
            (e.theta_rad - truth).abs() < 1e-9,
            "{} vs {truth}",
            e.theta_rad
        );
        env.params = serde_json::json!({"source": "kalman"});
        assert!(Config::from_env(&env).is_err());
    }

    #[test]
    fn window_is_selectable_and_exact_with_the_odometry_pose() {
        let mut env = NodeEnv::standalone("orientation");
        env.params = serde_json::json!({"source": "window"});
        let cfg = Config::from_env(&env).unwrap();
        assert_eq!(cfg.source, AlgoSource::Window);
        let mut s = State::new(&cfg);
        assert_eq!(s.wire_source(), HeadingSource::Window);
        let l = World::new(1.0, 2.0);
        let mut q = Pose::START;
        // The odometry in its own frame (a start elsewhere): only its motion is used.
        let mut odom = Pose::new(3.0, -1.0, 0.4);
        let mut last = None;
        for i in 0..40 {
            let reading = (i != 7).then(|| world_to_reduced(&q, l));
            let e = step_pose(&mut s, reading, odom);
            match i {
                0 => assert_eq!(e.quality, HeadingQuality::Initial),
                7 => assert_eq!(e.quality, HeadingQuality::Held),
                _ => assert_eq!(e.quality, HeadingQuality::Good),
            }
            last = Some((e, q.theta_rad));
            q = integrate(&q, 0.4, -0.2, 0.1);
            odom = integrate(&odom, 0.4, -0.2, 0.1);
        }
        let (e, truth) = last.unwrap();
        assert!(
            (e.theta_rad - truth).abs() < 1e-9,
            "{} vs {truth}",
            e.theta_rad
        );
    }
}
