//! The bench scan source (`mode = "bench"`, used by `lodestar bench`): instead of ray casting at
//! the simulator's pose, one synthetic sweep of `beams` beams (one sensor at the robot's centre,
//! 240° field of view, the mission's landmark cylinder in front of a 4 m circular wall) published
//! at a fixed rate. The source alone paces: a periodic timer ticking at absolute times
//! `start + i / rate` (no drift; re-armed by the kernel, `lodestar_node::sys::Periodic`);
//! `rate_hz = 0` publishes back to back (saturation). Every sent sample's stamp is kept
//! (preallocated) and written to `record_path` at the end, so the bench can count drops.
//!
//! `mode = "recorder"`: an extra subscriber of the scan (the recorder and viewer of issue 6's
//! fan-out 3): woken through the WaitSet like every consumer, it drains the scans and keeps
//! each one's publish stamp and its receipt stamp (preallocated), written to `record_path` at
//! the end.

use lodestar_msgs::{LaserInfo, NodeRole, Scan, SensorStatus, topics};
use lodestar_node::port::Doorbell;
use lodestar_node::{
    Ctx, Flow, Inbox, LoopExit, NodeError, Outbox, Shutdown, Stamp, sys, topics as node_topics,
    waitloop,
};

/// The bench source's settings.
#[derive(Debug, Clone)]
pub struct BenchSource {
    /// Samples per second; 0 = back to back.
    pub rate_hz: f64,
    /// Beams per scan (1..=2048).
    pub beams: usize,
    /// Where to write the sent stamps (JSON) at the end; none = nowhere.
    pub record_path: Option<String>,
    /// At most this many stamps are kept.
    pub record_capacity: usize,
    /// The landmark, REP-103 start frame (= body frame: the robot stays at the start).
    pub landmark: [f64; 2],
    /// Its diameter, metres.
    pub diameter_m: f64,
}

/// The synthetic sweep (header left zero).
pub fn synthetic_scan(beams: usize, landmark: [f64; 2], diameter_m: f64) -> Box<Scan> {
    use lodestar_msgs::Sample;
    let mut scan = Box::new(Scan::ZEROED);
    let n = beams.clamp(1, lodestar_msgs::scan::SCAN_MAX_BEAMS);
    let fov = 240f64.to_radians();
    let inc = fov / n as f64;
    let (cx, cy, r) = (landmark[0], landmark[1], diameter_m / 2.0);
    for i in 0..n {
        let b = -fov / 2.0 + (i as f64 + 0.5) * inc;
        let (dx, dy) = (b.cos(), b.sin());
        // Ray o + t d against the circle |p - c| = r.
        let proj = dx * cx + dy * cy;
        let d2 = cx * cx + cy * cy - proj * proj;
        let range = if proj > 0.0 && d2 <= r * r {
            proj - (r * r - d2).sqrt()
        } else {
            4.0
        };
        scan.range_m[i] = range as f32;
        scan.bearing_rad[i] = b as f32;
        scan.valid[i] = 1;
    }
    scan.beam_count = n as u32;
    scan.sensor_count = 1;
    scan.sensors[0] = LaserInfo {
        first_beam: 0,
        beam_count: n as u32,
        angle_increment_rad: inc as f32,
        range_min_m: 0.02,
        range_max_m: 5.6,
        status: SensorStatus::Ok.into(),
        ..LaserInfo::ZEROED
    };
    scan
}

/// The bench source's sending end and per-sample work: the sweep, its outbox, the pacing
/// timer (none at saturation) and the sent stamps (preallocated). [`run`] drives it; the data
/// path's system call test (`launch/tests/syscall_free.rs`) runs the same [`Source::step`].
pub struct Source {
    out: Outbox<Scan>,
    template: Box<Scan>,
    timer: Option<sys::Periodic>,
    sent: Vec<u64>,
    count: u64,
}

impl Source {
    /// Opens the scan topic and prepares the sweep; nothing is sent before [`Source::start`].
    pub fn open(ctx: &Ctx, cfg: &BenchSource) -> Result<Self, NodeError> {
        Ok(Self {
            out: ctx.publish(&topics::SCAN, NodeRole::Scan)?,
            template: synthetic_scan(cfg.beams, cfg.landmark, cfg.diameter_m),
            timer: None,
            sent: Vec::with_capacity(cfg.record_capacity),
            count: 0,
        })
    }

    /// Starts pacing at `rate_hz` from one period from now: ticks at `start + i / rate`,
    /// re-armed by the kernel when they fire, so that nothing is armed between a publish and
    /// the next wait (see `sys::Periodic`); none at saturation (`rate_hz = 0`).
    pub fn start(&mut self, rate_hz: f64) -> Result<(), NodeError> {
        self.timer = match sys::Periodic::period_ns(rate_hz) {
            Some(p) => Some(
                sys::Periodic::start(lodestar_msgs::monotonic_now_ns() + p, p)
                    .map_err(|e| NodeError::setup("pacing timer", e))?,
            ),
            None => None,
        };
        Ok(())
    }

    /// Waits for the next tick, then stamps and sends the sweep and keeps its stamp. `false`:
    /// a signal cut the wait short and nothing was sent.
    pub fn step(&mut self) -> Result<bool, NodeError> {
        if let Some(t) = &mut self.timer {
            let ticked = t
                .wait()
                .map_err(|e| NodeError::Wait(format!("pacing timer: {e}")))?;
            if !ticked {
                return Ok(false);
            }
        }
        let now = lodestar_msgs::monotonic_now_ns();
        // The sweep is written whole: copied into the loan in one pass (no zero-fill first).
        self.out
            .send_copy(Stamp::Source(now), now, &self.template)?;
        if self.sent.len() < self.sent.capacity() {
            self.sent.push(now);
        }
        self.count += 1;
        Ok(true)
    }
}

/// Publishes the synthetic sweep at the configured rate, from the launcher's start signal (every
/// process ready, so that the plan reaches the controller) until SIGINT/SIGTERM.
pub fn run(ctx: Ctx, cfg: BenchSource) -> Result<LoopExit, NodeError> {
    let mut source = Source::open(&ctx, &cfg)?;
    let go = Doorbell::open(&ctx.node, node_topics::LAUNCH_START)?;
    let ws = ctx.waitset()?;
    let g_go = ws
        .attach_notification(go.listener())
        .map_err(|e| NodeError::setup("waitset attachment", e))?;
    ctx.ready()?;
    // Blocks until "go" (or SIGINT/SIGTERM, which end the run before it started).
    let waited = waitloop::run::<NodeError>(&ctx.node, &ws, &Shutdown::signals(), |id| {
        Ok(if id.has_event_from(&g_go) {
            Flow::Stop
        } else {
            Flow::Continue
        })
    })?;
    if waited != LoopExit::Stopped {
        return Ok(waited);
    }
    source.start(cfg.rate_hz)?;
    let exit = loop {
        // SIGINT/SIGTERM (lodestar's handler, installed by the wait above): a flag, read once
        // per sample; a signal also cuts the pacing wait short (checked here next).
        match sys::termination_signal() {
            None => {}
            Some(sys::SIGINT) => break LoopExit::Interrupt,
            Some(_) => break LoopExit::Terminate,
        }
        source.step()?;
    };
    if let Some(p) = &cfg.record_path {
        let json = serde_json::json!({"rate_hz": cfg.rate_hz, "beams": source.template.beam_count,
            "sent": source.count, "source_stamps_ns": source.sent});
        std::fs::write(p, json.to_string())
            .map_err(|e| NodeError::Env(format!("cannot write {p}: {e}")))?;
    }
    tracing::info!(sent = source.count, "bench source stopped");
    Ok(exit)
}

/// Records `[publish, receipt]` stamps of every scan until SIGINT/SIGTERM (`mode = "recorder"`).
pub fn record(
    ctx: Ctx,
    record_path: Option<String>,
    capacity: usize,
    shutdown: Shutdown,
) -> Result<LoopExit, NodeError> {
    let scans: Inbox<Scan> = ctx.subscribe(&topics::SCAN)?;
    let ws = ctx.waitset()?;
    let g = ws
        .attach_notification(&scans)
        .map_err(|e| NodeError::setup("waitset attachment", e))?;
    let mut seen: Vec<[u64; 2]> = Vec::with_capacity(capacity);
    ctx.ready()?;
    let exit = waitloop::run(&ctx.node, &ws, &shutdown, |id| {
        if id.has_event_from(&g) {
            while let Some(s) = scans.receive()? {
                let now = lodestar_msgs::monotonic_now_ns();
                // Read the sweep as a recorder would (every beam), then keep the stamps.
                let mut sum = 0.0f32;
                for r in &s.range_m[..s.len()] {
                    sum += *r;
                }
                std::hint::black_box(sum);
                if let Some(h) = s.header.hops().first()
                    && seen.len() < seen.capacity()
                {
                    seen.push([h.stamp_ns, now]);
                }
            }
        }
        Ok(Flow::Continue)
    })?;
    if let Some(p) = &record_path {
        let json = serde_json::json!({ "records": seen });
        std::fs::write(p, json.to_string())
            .map_err(|e| NodeError::Env(format!("cannot write {p}: {e}")))?;
    }
    Ok(exit)
}
