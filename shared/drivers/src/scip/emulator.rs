//! A URG-04LX emulator: answers the SCIP 2.0 command set of SCIP2.md §7 and streams MD/MS (or
//! serves GD/GS) scans whose distances come from a caller-supplied [`RangeSource`].
//!
//! [`UrgEmulatorCore`] is the pure state machine (lines in, bytes out, time passed in);
//! [`UrgEmulator`] runs it on its own thread behind a pseudo-terminal whose path a client opens
//! like `/dev/ttyACM0`. It can be "unplugged" (stops answering, loses its state) and
//! "replugged" (fresh power-up state), and can inject garbage or corrupt a frame for tests.

use super::codec::{self, Encoding, Status};
use super::command::{Command, ScanRange, TimeControl, parse_request};
use super::reply::{LineSplitter, SensorParams, VersionInfo};
use crate::transport::{Link, is_timeout, pty::Pty};
use lodestar_algo::geometry::{Pose, integrate};
use lodestar_algo::laser::Scene;
use lodestar_algo::laser::urg::{Motion, UrgConfig as LaserConfig, simulate_sweep};
use lodestar_algo::profile::LaserMount;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::io::{self, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// When the scan being measured was taken.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanInfo {
    /// The sensor's revolution number.
    pub revolution: u64,
    /// Time from step 0 of that revolution to now (the call), seconds. A source that reads the
    /// robot's current pose goes back this far to get the pose at step 0.
    pub step0_age_s: f64,
    /// One revolution, seconds.
    pub period_s: f64,
}

/// Supplies the distances of an emulated scan.
///
/// `angles_rad[k]` is the angle (sensor frame, CCW, 0 at the front, §6) of step
/// `first_step + k`; write into `out[k]` the distance in mm, or an error code below DMIN (§8,
/// e.g. 0 for no return).
pub trait RangeSource: Send {
    /// Fills one scan.
    fn measure(&mut self, info: &ScanInfo, angles_rad: &[f64], out: &mut [u32]);
}

impl<F: FnMut(&ScanInfo, &[f64], &mut [u32]) + Send> RangeSource for F {
    fn measure(&mut self, info: &ScanInfo, angles_rad: &[f64], out: &mut [u32]) {
        self(info, angles_rad, out)
    }
}

/// A wall at the same distance in every direction.
#[derive(Debug, Clone, Copy)]
pub struct ConstantRange(pub u32);

impl RangeSource for ConstantRange {
    fn measure(&mut self, _info: &ScanInfo, _angles_rad: &[f64], out: &mut [u32]) {
        out.fill(self.0);
    }
}

/// Where the robot carrying an emulated sensor is: its pose (paper frame) and motion now.
pub trait PoseSource: Send {
    /// The robot's pose and motion at the time of the call.
    fn now(&mut self) -> (Pose, Motion);
}

impl<F: FnMut() -> (Pose, Motion) + Send> PoseSource for F {
    fn now(&mut self) -> (Pose, Motion) {
        self()
    }
}

impl PoseSource for crate::arcos::emulator::RobotProbe {
    fn now(&mut self) -> (Pose, Motion) {
        let s = self.snapshot();
        (
            s.pose,
            Motion {
                v_m_s: s.v_m_s,
                omega_rad_s: s.omega_rad_s,
            },
        )
    }
}

/// Ranges by ray casting in a scene with the laser simulation of `lodestar_algo::laser`
/// (`simulate_sweep`: noise, dropouts, motion during the sweep), for a sensor at `mount` on a
/// robot whose pose comes from a [`PoseSource`] (e.g. the ARCOS emulator's
/// [`RobotProbe`](crate::arcos::emulator::RobotProbe)).
pub struct SimulatedLaser {
    scene: Scene,
    mount: LaserMount,
    cfg: LaserConfig,
    pose: Box<dyn PoseSource>,
    rng: ChaCha8Rng,
    buf: Vec<u16>,
}

impl SimulatedLaser {
    /// A simulated sensor; `seed` seeds its noise.
    pub fn new(
        scene: Scene,
        mount: LaserMount,
        cfg: LaserConfig,
        pose: impl PoseSource + 'static,
        seed: u64,
    ) -> Self {
        Self {
            scene,
            mount,
            cfg,
            pose: Box::new(pose),
            rng: ChaCha8Rng::seed_from_u64(seed),
            buf: Vec::new(),
        }
    }
}

impl RangeSource for SimulatedLaser {
    fn measure(&mut self, info: &ScanInfo, angles_rad: &[f64], out: &mut [u32]) {
        let Some(&a0) = angles_rad.first() else {
            return;
        };
        let (now, motion) = self.pose.now();
        // The pose at step 0: back along the current motion.
        let pose = integrate(&now, motion.v_m_s, motion.omega_rad_s, -info.step0_age_s);
        let first = (a0 / lodestar_algo::laser::urg::STEP_RAD).round() as i64
            + i64::from(lodestar_algo::laser::urg::AFRT);
        let n = angles_rad.len();
        let cfg = LaserConfig {
            first_step: first.max(0) as u32,
            last_step: first.max(0) as u32 + n as u32 - 1,
            scan_rate_hz: 1.0 / info.period_s.max(1e-3),
            ..self.cfg
        };
        self.buf.resize(n, 0);
        simulate_sweep(
            &self.scene,
            &pose,
            motion,
            &self.mount,
            &cfg,
            &mut self.rng,
            &mut self.buf,
        );
        for (o, &v) in out.iter_mut().zip(&self.buf) {
            *o = u32::from(v);
        }
    }
}

/// What the emulated sensor is.
#[derive(Debug, Clone)]
pub struct UrgEmulatorConfig {
    /// `VV` fields (the serial number identifies the unit).
    pub version: VersionInfo,
    /// `PP` fields.
    pub params: SensorParams,
    /// Power up in SCIP 1.1 mode (classic URG-04LX) rather than SCIP 2.0.
    pub start_in_scip1: bool,
    /// Sensor timer value at power-up, ms (set near 2^24 to test the wrap).
    pub timer_start_ms: u32,
    /// One revolution (100 ms at 600 rpm).
    pub scan_period: Duration,
}

impl UrgEmulatorConfig {
    /// A URG-04LX with the given serial number, starting in SCIP 1.1 mode.
    pub fn urg04lx(serial: &str) -> Self {
        Self {
            version: VersionInfo {
                vendor: "Hokuyo Automatic Co.,Ltd.".into(),
                product: "SOKUIKI Sensor URG-04LX".into(),
                firmware: "3.1.00(lodestar emulator)".into(),
                protocol: "SCIP 2.0".into(),
                serial: serial.into(),
            },
            params: SensorParams::urg04lx(),
            start_in_scip1: true,
            timer_start_ms: 0,
            scan_period: Duration::from_millis(100),
        }
    }
}

#[derive(Debug, Clone)]
struct Stream {
    /// The echo with `nn` at bytes 13..15.
    echo: Vec<u8>,
    range: ScanRange,
    encoding: Encoding,
    interval: u8,
    /// Remaining scans; `None` = unlimited.
    remaining: Option<u32>,
    /// Revolutions since the stream began (for the interval).
    counter: u64,
}

/// The emulated sensor's state machine.
pub struct UrgEmulatorCore {
    cfg: UrgEmulatorConfig,
    source: Box<dyn RangeSource>,
    scip2: bool,
    laser_on: bool,
    time_adjust: bool,
    stream: Option<Stream>,
    next_scan: u64,
    timer_base: Duration,
    timer_start_ms: u32,
}

impl UrgEmulatorCore {
    /// A sensor just powered up.
    pub fn new(cfg: UrgEmulatorConfig, source: Box<dyn RangeSource>) -> Self {
        let scip2 = !cfg.start_in_scip1;
        let timer_start_ms = cfg.timer_start_ms;
        Self {
            cfg,
            source,
            scip2,
            laser_on: false,
            time_adjust: false,
            stream: None,
            next_scan: 0,
            timer_base: Duration::ZERO,
            timer_start_ms,
        }
    }

    /// Back to the power-up state (`now` is the time of the power-up).
    pub fn power_cycle(&mut self, now: Duration) {
        self.scip2 = !self.cfg.start_in_scip1;
        self.laser_on = false;
        self.time_adjust = false;
        self.stream = None;
        self.timer_base = now;
        self.timer_start_ms = self.cfg.timer_start_ms;
    }

    /// Whether MD/MS is streaming.
    pub fn is_streaming(&self) -> bool {
        self.stream.is_some()
    }

    /// Whether the laser is on.
    pub fn laser_on(&self) -> bool {
        self.laser_on
    }

    fn timer_ms(&self, t: Duration) -> u32 {
        let ms = t.saturating_sub(self.timer_base).as_millis() as u64;
        ((u64::from(self.timer_start_ms) + ms) & 0xFF_FFFF) as u32
    }

    fn period(&self) -> Duration {
        self.cfg.scan_period.max(Duration::from_millis(1))
    }

    fn revolution_at(&self, now: Duration) -> u64 {
        (now.as_nanos() / self.period().as_nanos()) as u64
    }

    /// Handles one request line (without terminator) received at `now`; returns the reply.
    pub fn handle_line(&mut self, line: &[u8], now: Duration) -> Vec<u8> {
        let mut out = Vec::new();
        if line.is_empty() {
            return out;
        }
        out.extend_from_slice(line);
        out.push(b'\n');
        if !self.scip2 {
            // SCIP 1.1: only the switch matters here; other commands fail with a 1.1 status.
            if line == b"SCIP2.0" {
                self.scip2 = true;
                out.extend_from_slice(b"0\n\n");
            } else {
                out.extend_from_slice(b"E\n\n");
            }
            return out;
        }
        let req = match parse_request(line) {
            Ok(r) => r,
            Err(status) => {
                out.extend_from_slice(&status.line());
                out.push(b'\n');
                return out;
            }
        };
        let status = |out: &mut Vec<u8>, s: &[u8; 2]| {
            out.extend_from_slice(&Status(*s).line());
        };
        if self.time_adjust {
            match req.command {
                Command::Time(TimeControl::Read) => {
                    status(&mut out, b"00");
                    let mut t = Vec::new();
                    let _ = codec::encode_value(self.timer_ms(now), Encoding::Four, &mut t);
                    let s = codec::sum(&t);
                    out.extend_from_slice(&t);
                    out.push(s);
                    out.push(b'\n');
                }
                Command::Time(TimeControl::Leave) => {
                    self.time_adjust = false;
                    status(&mut out, b"00");
                }
                Command::Time(TimeControl::Enter) => status(&mut out, b"02"),
                _ => status(&mut out, b"0E"),
            }
            out.push(b'\n');
            return out;
        }
        match req.command {
            Command::Scip20 => status(&mut out, b"0E"),
            Command::Version => {
                status(&mut out, b"00");
                for (k, v) in self.cfg.version.to_fields() {
                    codec::encode_field_line(k, &v, &mut out);
                }
            }
            Command::Parameters => {
                status(&mut out, b"00");
                for (k, v) in self.cfg.params.to_fields() {
                    codec::encode_field_line(k, &v, &mut out);
                }
            }
            Command::Status => {
                status(&mut out, b"00");
                let p = &self.cfg.params;
                let fields = [
                    ("MODL", p.model.clone()),
                    ("LASR", if self.laser_on { "ON" } else { "OFF" }.to_owned()),
                    ("SCSP", format!("Initial({}[rpm])", p.scan_rpm)),
                    (
                        "MESM",
                        if self.stream.is_some() {
                            "MEASURING"
                        } else {
                            "IDLE"
                        }
                        .to_owned(),
                    ),
                    ("SBPS", "USB only".to_owned()),
                    ("TIME", format!("{:06X}", self.timer_ms(now))),
                    ("STAT", "Sensor works well.".to_owned()),
                ];
                for (k, v) in fields {
                    codec::encode_field_line(k, &v, &mut out);
                }
            }
            Command::LaserOn => {
                status(&mut out, if self.laser_on { b"02" } else { b"00" });
                self.laser_on = true;
            }
            Command::Quit => {
                self.stream = None;
                self.laser_on = false;
                status(&mut out, b"00");
            }
            Command::Reset => {
                self.stream = None;
                self.laser_on = false;
                self.timer_base = now;
                self.timer_start_ms = 0;
                status(&mut out, b"00");
            }
            Command::Time(TimeControl::Enter) => {
                self.stream = None;
                self.laser_on = false;
                self.time_adjust = true;
                status(&mut out, b"00");
            }
            Command::Time(TimeControl::Read) => status(&mut out, b"04"),
            Command::Time(TimeControl::Leave) => status(&mut out, b"03"),
            Command::GetScan { range, encoding } => {
                if !self.laser_on {
                    status(&mut out, b"10");
                } else {
                    // The latest completed revolution.
                    let k = self.revolution_at(now).saturating_sub(1);
                    out.truncate(0);
                    self.scan_frame(line, b"00", k, now, range, encoding, &mut out);
                    return out;
                }
            }
            Command::Stream {
                range,
                encoding,
                interval,
                count,
            } => {
                status(&mut out, b"00");
                self.laser_on = true;
                self.next_scan = self.revolution_at(now) + 1;
                self.stream = Some(Stream {
                    echo: line.to_vec(),
                    range,
                    encoding,
                    interval,
                    remaining: if count == 0 {
                        None
                    } else {
                        Some(u32::from(count))
                    },
                    counter: 0,
                });
            }
        }
        out.push(b'\n');
        out
    }

    /// Emits the MD/MS frames that are due at `now` (at most one; a late thread skips scans).
    pub fn tick(&mut self, now: Duration) -> Vec<u8> {
        let mut out = Vec::new();
        let Some(mut st) = self.stream.take() else {
            return out;
        };
        let current = self.revolution_at(now);
        // Revolution `next_scan` is complete once `current > next_scan`.
        if current > self.next_scan {
            let k = current - 1;
            let skipped = k - self.next_scan;
            self.next_scan = current;
            st.counter += skipped;
            let send = st.counter.is_multiple_of(u64::from(st.interval) + 1);
            st.counter += 1;
            if send {
                if let Some(r) = st.remaining.as_mut() {
                    *r = r.saturating_sub(1);
                }
                let mut echo = st.echo.clone();
                let rr = format!("{:02}", st.remaining.unwrap_or(0).min(99));
                echo[13..15].copy_from_slice(rr.as_bytes());
                self.scan_frame(&echo, b"99", k, now, st.range, st.encoding, &mut out);
                if st.remaining == Some(0) {
                    self.laser_on = false;
                    return out;
                }
            }
        }
        self.stream = Some(st);
        out
    }

    #[allow(clippy::too_many_arguments)]
    fn scan_frame(
        &mut self,
        echo: &[u8],
        status: &[u8; 2],
        revolution: u64,
        now: Duration,
        range: ScanRange,
        encoding: Encoding,
        out: &mut Vec<u8>,
    ) {
        let p = &self.cfg.params;
        let steps: Vec<u32> = (u32::from(range.start)..=u32::from(range.end)).collect();
        let angles: Vec<f64> = steps.iter().map(|&s| p.step_angle_rad(s)).collect();
        let mut raw = vec![0u32; steps.len()];
        let period = self.period();
        let start = period * revolution as u32;
        let info = ScanInfo {
            revolution,
            step0_age_s: now.saturating_sub(start).as_secs_f64(),
            period_s: period.as_secs_f64(),
        };
        self.source.measure(&info, &angles, &mut raw);
        let dmin = p.dmin_mm;
        let max = if encoding == Encoding::Two {
            4095
        } else {
            262_143
        };
        // Cluster: the minimum distance, ignoring error values (§6); all errors → the first.
        let values: Vec<u32> = raw
            .chunks(usize::from(range.cluster_count()))
            .map(|c| {
                c.iter()
                    .copied()
                    .filter(|&v| v >= dmin)
                    .min()
                    .unwrap_or(c[0])
                    .min(max)
            })
            .collect();
        let period_ms = self.period().as_millis() as u64;
        let t0 = self.timer_ms(Duration::from_millis(revolution * period_ms));
        out.extend_from_slice(echo);
        out.push(b'\n');
        out.extend_from_slice(&Status(*status).line());
        let mut ts = Vec::new();
        let _ = codec::encode_value(t0, Encoding::Four, &mut ts);
        let s = codec::sum(&ts);
        out.extend_from_slice(&ts);
        out.push(s);
        out.push(b'\n');
        if let Ok(block) = codec::encode_data_block(&values, encoding) {
            out.extend_from_slice(&block);
        }
        out.push(b'\n');
    }
}

#[derive(Default)]
struct Controls {
    stop: AtomicBool,
    unplugged: AtomicBool,
    replug: AtomicBool,
    corrupt: AtomicU32,
    inject: Mutex<Vec<u8>>,
}

/// A URG-04LX emulator on a pseudo-terminal, running on its own thread.
pub struct UrgEmulator {
    path: PathBuf,
    controls: Arc<Controls>,
    thread: Option<JoinHandle<()>>,
}

impl UrgEmulator {
    /// Opens a pty and starts the emulator thread.
    pub fn spawn(cfg: UrgEmulatorConfig, source: impl RangeSource + 'static) -> io::Result<Self> {
        let mut pty = Pty::open()?;
        pty.set_write_timeout(Duration::from_millis(50));
        let path = pty.path().to_owned();
        let controls = Arc::new(Controls::default());
        let c = controls.clone();
        let core = UrgEmulatorCore::new(cfg, Box::new(source));
        let thread = std::thread::Builder::new()
            .name("urg-emulator".into())
            .spawn(move || run(pty, core, &c))?;
        Ok(Self {
            path,
            controls,
            thread: Some(thread),
        })
    }

    /// The device path to open (`/dev/pts/N`).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Stops answering and loses all state (the USB cable is pulled).
    pub fn unplug(&self) {
        self.controls.unplugged.store(true, Ordering::SeqCst);
    }

    /// Comes back in the power-up state.
    pub fn replug(&self) {
        self.controls.replug.store(true, Ordering::SeqCst);
        self.controls.unplugged.store(false, Ordering::SeqCst);
    }

    /// Corrupts one byte in each of the next `n` scan frames.
    pub fn corrupt_next_frames(&self, n: u32) {
        self.controls.corrupt.store(n, Ordering::SeqCst);
    }

    /// Sends raw bytes to the client (garbage on the line).
    pub fn inject(&self, bytes: &[u8]) {
        if let Ok(mut q) = self.controls.inject.lock() {
            q.extend_from_slice(bytes);
        }
    }

    /// Stops the thread and closes the pty (the device disappears).
    pub fn stop(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        self.controls.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for UrgEmulator {
    fn drop(&mut self) {
        self.shutdown();
    }
}

fn run(mut pty: Pty, mut core: UrgEmulatorCore, c: &Controls) {
    let t0 = Instant::now();
    let mut splitter = LineSplitter::new();
    let mut buf = [0u8; 512];
    let _ = pty.set_read_timeout(Duration::from_millis(5));
    let mut loops = 0u64;
    while !c.stop.load(Ordering::SeqCst) {
        let now = t0.elapsed();
        loops += 1;
        if loops.is_multiple_of(20) {
            // A client that opened the path with TIOCEXCL and closed it would lock out the next
            // opener (non-root); clients still exclude each other with their flock.
            let _ = pty.clear_exclusive();
        }
        if c.replug.swap(false, Ordering::SeqCst) {
            core.power_cycle(now);
            splitter.clear();
            let _ = pty.flush_all();
            let _ = pty.clear_exclusive();
        }
        let unplugged = c.unplugged.load(Ordering::SeqCst);
        let mut out = Vec::new();
        match pty.read(&mut buf) {
            Ok(n) if !unplugged => splitter.push(&buf[..n]),
            Ok(_) => {}
            Err(e) if is_timeout(&e) => {}
            Err(_) => std::thread::sleep(Duration::from_millis(5)),
        }
        if unplugged {
            core.power_cycle(now);
            splitter.clear();
            continue;
        }
        while let Some(line) = splitter.next_line() {
            if let Ok(line) = line {
                out.extend_from_slice(&core.handle_line(&line, t0.elapsed()));
            }
        }
        let mut frame = core.tick(t0.elapsed());
        if !frame.is_empty() && c.corrupt.load(Ordering::SeqCst) > 0 {
            c.corrupt.fetch_sub(1, Ordering::SeqCst);
            // Flip a data character in the middle of the frame (its line sum no longer matches).
            if let Some(i) = (frame.len() / 2..frame.len()).find(|&i| frame[i] != b'\n') {
                frame[i] = if frame[i] == b'0' { b'1' } else { b'0' };
            }
        }
        out.extend_from_slice(&frame);
        if let Ok(mut q) = c.inject.lock()
            && !q.is_empty()
        {
            let mut g = std::mem::take(&mut *q);
            g.extend_from_slice(&out);
            out = g;
        }
        if !out.is_empty() {
            // A client that does not read loses data, as with a real device.
            let _ = pty.write_all(&out);
        }
    }
}
