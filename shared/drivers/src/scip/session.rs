//! [`UrgSession`]: one URG-04LX over any [`Link`] (SCIP2.md §2, §7, §9, §12).
//!
//! Every wait has a deadline; nothing here blocks longer than the configured timeouts. Corrupted
//! frames are dropped and counted ([`UrgStats`]); the stream resynchronises on the next echo line.
//! After a timeout or a broken link, [`UrgSession::restart`] runs the start-up procedure again on
//! the same link (a sensor that came back), or [`UrgSession::replace_link`] swaps in a reopened
//! port.

use super::ScipError;
use super::codec::{Encoding, Status};
use super::command::{Command, Request, ScanRange, TimeControl};
use super::reply::{LineSplitter, RawReply, Reading, ReplyAssembler, SensorParams, VersionInfo};
use super::time::TimeMapper;
use crate::transport::{Link, after, is_timeout};
use std::io;
use std::time::{Duration, Instant};

/// How scans are acquired.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AcquisitionMode {
    /// `MD`/`MS` continuous streaming (the default).
    Stream,
    /// `BM` once, then one `GD`/`GS` per scan.
    Poll,
}

/// Session settings. The defaults suit a real sensor; tests shorten the timeouts.
#[derive(Debug, Clone)]
pub struct UrgConfig {
    /// Deadline for the reply to a simple command (VV, PP, BM, QT …).
    pub reply_timeout: Duration,
    /// Start-up step 1: the line must be quiet this long after `QT` (§2: about 200 ms).
    pub quiet_period: Duration,
    /// Upper bound on the start-up drain (a sensor that never goes quiet is an error).
    pub drain_limit: Duration,
    /// Deadline for the next scan (MD frame or GD reply).
    pub scan_timeout: Duration,
    /// Streaming or polling.
    pub mode: AcquisitionMode,
    /// Steps to request; `None` = AMIN..=AMAX from `PP`, no clustering.
    pub range: Option<ScanRange>,
    /// 3-character (GD/MD, the default) or 2-character (GS/MS, ≤ 4095 mm) distances.
    pub encoding: Encoding,
    /// MD/MS scan interval (scans skipped between two sent), 0..=9.
    pub interval: u8,
    /// Scans in the sliding window of the time mapping.
    pub time_window: usize,
}

impl Default for UrgConfig {
    fn default() -> Self {
        Self {
            reply_timeout: Duration::from_millis(500),
            quiet_period: Duration::from_millis(200),
            drain_limit: Duration::from_secs(2),
            scan_timeout: Duration::from_secs(1),
            mode: AcquisitionMode::Stream,
            range: None,
            encoding: Encoding::Three,
            interval: 0,
            time_window: 100,
        }
    }
}

/// Errors of a URG session.
#[derive(Debug, thiserror::Error)]
pub enum UrgError {
    /// The link failed (port unplugged, closed, I/O error).
    #[error("link error: {0}")]
    Io(#[from] io::Error),
    /// The link reached end of file (peer closed).
    #[error("link closed by the sensor side")]
    Closed,
    /// No (valid) answer in time.
    #[error("timeout waiting for {0}")]
    Timeout(&'static str),
    /// The sensor answered with an error status.
    #[error("sensor rejected {command}: status {status}")]
    Rejected {
        /// The command.
        command: &'static str,
        /// The status.
        status: Status,
    },
    /// The sensor reports trouble in an MD/MS frame (status 21–98); the stream goes on.
    #[error("sensor reports status {0} while streaming")]
    SensorFault(Status),
    /// `VV` does not report SCIP 2.0.
    #[error("sensor speaks {0:?}, not SCIP 2.0")]
    NotScip2(String),
    /// A reply that cannot be decoded.
    #[error(transparent)]
    Protocol(#[from] ScipError),
    /// The session is not acquiring (start-up failed or it was stopped).
    #[error("session not started: call restart()")]
    NotStarted,
}

impl UrgError {
    /// Whether restarting (or reopening) the device may help: timeouts, link failures, and a
    /// `GD` refused because the laser is off (the sensor was reset).
    pub fn needs_restart(&self) -> bool {
        match self {
            UrgError::Io(_) | UrgError::Closed | UrgError::Timeout(_) | UrgError::NotStarted => {
                true
            }
            UrgError::Rejected { status, .. } => *status == Status::LASER_OFF,
            _ => false,
        }
    }
}

/// Counters of a session.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct UrgStats {
    /// Scans delivered.
    pub scans: u64,
    /// Frames dropped (bad sum, wrong value count, malformed).
    pub dropped_frames: u64,
    /// Lines skipped while resynchronising.
    pub skipped_lines: u64,
    /// Start-up procedures run (1 + restarts).
    pub startups: u64,
}

/// Geometry needed to interpret a scan's indices.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepGeometry {
    /// Steps per turn.
    pub ares: u32,
    /// Front step.
    pub afrt: u32,
    /// Seconds per turn.
    pub scan_period_s: f64,
}

impl StepGeometry {
    /// Angle of a step, radians, CCW positive, 0 at the front (§6).
    pub fn angle_rad(&self, step: u32) -> f64 {
        (f64::from(step) - f64::from(self.afrt)) * std::f64::consts::TAU / f64::from(self.ares)
    }

    /// Time of a step after step 0, seconds (§9).
    pub fn step_time_s(&self, step: u32) -> f64 {
        f64::from(step) / f64::from(self.ares) * self.scan_period_s
    }
}

/// One decoded scan from one sensor.
#[derive(Debug, Clone, PartialEq)]
pub struct UrgScan {
    /// The sensor's serial number (`SERI` of `VV`): its identity.
    pub serial: String,
    /// The steps and clustering of the request.
    pub range: ScanRange,
    /// Step geometry from `PP`.
    pub geometry: StepGeometry,
    /// Raw 24-bit sensor time at step 0, ms.
    pub sensor_time_ms: u32,
    /// Estimated host time of step 0 ([`TimeMapper`]).
    pub stamp: Instant,
    /// When the frame was complete on the host.
    pub received: Instant,
    /// One reading per cluster, in step order.
    pub readings: Vec<Reading>,
}

impl UrgScan {
    /// The first step of reading `i` (the angle convention of this crate).
    pub fn step_of(&self, i: usize) -> u32 {
        self.range.first_step_of(i)
    }

    /// Angle of reading `i` in the sensor frame, radians (CCW, 0 at the front).
    pub fn angle_rad(&self, i: usize) -> f64 {
        self.geometry.angle_rad(self.step_of(i))
    }
}

/// A URG-04LX session over a link.
pub struct UrgSession<L: Link> {
    link: L,
    cfg: UrgConfig,
    splitter: LineSplitter,
    assembler: ReplyAssembler,
    version: Option<VersionInfo>,
    params: Option<SensorParams>,
    range: ScanRange,
    stream_echo: Option<Vec<u8>>,
    acquiring: bool,
    mapper: TimeMapper,
    epoch: Instant,
    stats: UrgStats,
}

fn instant_from(epoch: Instant, s: f64) -> Instant {
    if !s.is_finite() {
        return epoch;
    }
    let Ok(d) = Duration::try_from_secs_f64(s.abs()) else {
        return epoch;
    };
    if s >= 0.0 {
        epoch.checked_add(d).unwrap_or(epoch)
    } else {
        epoch.checked_sub(d).unwrap_or(epoch)
    }
}

impl<L: Link> UrgSession<L> {
    /// Opens a session: runs the start-up procedure (§2), reads VV and PP, and starts
    /// acquiring. The link is kept even when start-up fails ([`UrgSession::new`] +
    /// [`UrgSession::restart`] to keep it).
    pub fn start(link: L, cfg: UrgConfig) -> Result<Self, UrgError> {
        let mut s = Self::new(link, cfg);
        s.restart()?;
        Ok(s)
    }

    /// A session that has not talked to the sensor yet; call [`UrgSession::restart`].
    pub fn new(link: L, cfg: UrgConfig) -> Self {
        let window = cfg.time_window;
        Self {
            link,
            cfg,
            splitter: LineSplitter::new(),
            assembler: ReplyAssembler::new(),
            version: None,
            params: None,
            range: ScanRange::URG04LX_FULL,
            stream_echo: None,
            acquiring: false,
            mapper: TimeMapper::new(window),
            epoch: Instant::now(),
            stats: UrgStats::default(),
        }
    }

    /// The `VV` reply of the last start-up.
    pub fn version(&self) -> Option<&VersionInfo> {
        self.version.as_ref()
    }

    /// The sensor's serial number (`SERI`), once started.
    pub fn serial(&self) -> Option<&str> {
        self.version.as_ref().map(|v| v.serial.as_str())
    }

    /// The `PP` reply of the last start-up.
    pub fn params(&self) -> Option<&SensorParams> {
        self.params.as_ref()
    }

    /// Counters.
    pub fn stats(&self) -> UrgStats {
        let mut s = self.stats;
        s.skipped_lines = self.assembler.skipped_lines();
        s
    }

    /// The time mapping.
    pub fn time_mapper(&self) -> &TimeMapper {
        &self.mapper
    }

    /// Replaces the link (a reopened port); call [`UrgSession::restart`] next.
    pub fn replace_link(&mut self, link: L) {
        self.link = link;
        self.acquiring = false;
        self.splitter.clear();
        self.assembler.reset();
    }

    /// Runs the start-up procedure again (after a timeout, an unplug/replug, garbage), then
    /// VV, PP and the acquisition command. The time mapping is reset (the sensor timer of a
    /// power-cycled unit is unrelated).
    pub fn restart(&mut self) -> Result<(), UrgError> {
        self.acquiring = false;
        self.stream_echo = None;
        self.stats.startups += 1;
        self.splitter.clear();
        self.assembler.reset();
        // 1. QT, then drain until quiet.
        self.send(&Request::new(Command::Quit))?;
        let time_adjust = self.drain_quiet()?;
        // 2. TM2 if the sensor was left in time-adjust mode; then SCIP2.0.
        if time_adjust {
            self.simple(Command::Time(TimeControl::Leave), "TM2", true)?;
        }
        let st = self.simple(Command::Scip20, "SCIP2.0", true)?;
        if st != Status::OK && st != Status::UNDEFINED {
            return Err(UrgError::Rejected {
                command: "SCIP2.0",
                status: st,
            });
        }
        // 3. VV.
        let reply = self.command(Command::Version, "VV")?;
        let version = VersionInfo::from_fields(&reply.fields()?)?;
        if !version.protocol.contains("SCIP 2.0") {
            return Err(UrgError::NotScip2(version.protocol));
        }
        // 4. PP.
        let reply = self.command(Command::Parameters, "PP")?;
        let params = SensorParams::from_fields(&reply.fields()?)?;
        self.range = self.cfg.range.unwrap_or_else(|| params.full_range());
        self.version = Some(version);
        self.params = Some(params);
        self.mapper.reset();
        // 5. Acquisition.
        match self.cfg.mode {
            AcquisitionMode::Stream => {
                let req = Request::new(Command::Stream {
                    range: self.range,
                    encoding: self.cfg.encoding,
                    interval: self.cfg.interval,
                    count: 0,
                });
                let line = req.line()?;
                self.send(&req)?;
                let deadline = after(self.cfg.reply_timeout);
                loop {
                    let reply = self.read_reply(|l| l == line.as_slice(), deadline, "MD ack")?;
                    match reply.status(false) {
                        Ok(Status::OK) => break,
                        // A data frame of an earlier identical stream: not the acknowledgement.
                        Ok(Status::SCAN_DATA) | Err(_) => continue,
                        Ok(status) => {
                            return Err(UrgError::Rejected {
                                command: "MD",
                                status,
                            });
                        }
                    }
                }
                self.stream_echo = Some(line);
            }
            AcquisitionMode::Poll => {
                let st = self.simple(Command::LaserOn, "BM", false)?;
                if st != Status::OK && st != Status::ALREADY {
                    return Err(UrgError::Rejected {
                        command: "BM",
                        status: st,
                    });
                }
            }
        }
        self.acquiring = true;
        Ok(())
    }

    /// Waits for the next scan (at most `scan_timeout`). Corrupted frames are dropped and
    /// counted; the wait goes on until the deadline.
    pub fn next_scan(&mut self) -> Result<UrgScan, UrgError> {
        if !self.acquiring {
            return Err(UrgError::NotStarted);
        }
        let result = self.next_scan_inner();
        if let Err(e) = &result
            && e.needs_restart()
        {
            self.acquiring = false;
        }
        result
    }

    fn next_scan_inner(&mut self) -> Result<UrgScan, UrgError> {
        // §12: allow 2 × scan period × (interval + 1) between MD frames.
        let period = self
            .params
            .as_ref()
            .map_or(0.1, SensorParams::scan_period_s);
        let frame_gap = Duration::from_secs_f64(
            (2.0 * period * (f64::from(self.cfg.interval) + 1.0)).clamp(0.0, 60.0),
        );
        let deadline = after(self.cfg.scan_timeout.max(frame_gap));
        let (echo, is_stream) = match (&self.cfg.mode, &self.stream_echo) {
            (AcquisitionMode::Stream, Some(e)) => (e.clone(), true),
            _ => {
                let req = Request::new(Command::GetScan {
                    range: self.range,
                    encoding: self.cfg.encoding,
                });
                let line = req.line()?;
                self.send(&req)?;
                (line, false)
            }
        };
        let cmd = Command::Stream {
            range: self.range,
            encoding: self.cfg.encoding,
            interval: 0,
            count: 0,
        };
        loop {
            let reply = if is_stream {
                self.read_reply(|l| cmd.echo_matches(&echo, l), deadline, "scan")?
            } else {
                self.read_reply(|l| l == echo.as_slice(), deadline, "scan")?
            };
            let received = Instant::now();
            let status = match reply.status(false) {
                Ok(s) => s,
                Err(_) => {
                    self.stats.dropped_frames += 1;
                    continue;
                }
            };
            let want = if is_stream {
                Status::SCAN_DATA
            } else {
                Status::OK
            };
            if status != want {
                if is_stream && status == Status::OK {
                    continue; // a repeated acknowledgement
                }
                return Err(if is_stream {
                    UrgError::SensorFault(status)
                } else {
                    UrgError::Rejected {
                        command: "GD",
                        status,
                    }
                });
            }
            match reply.scan(&self.range, self.cfg.encoding) {
                Ok(frame) => return Ok(self.make_scan(frame, received)),
                Err(_) => {
                    self.stats.dropped_frames += 1;
                    if !is_stream {
                        return Err(UrgError::Protocol(ScipError::Malformed(
                            "corrupted GD reply",
                        )));
                    }
                }
            }
        }
    }

    fn make_scan(&mut self, frame: super::reply::ScanFrame, received: Instant) -> UrgScan {
        let params = self.params.clone().unwrap_or_else(SensorParams::urg04lx);
        let geometry = StepGeometry {
            ares: params.ares,
            afrt: params.afrt,
            scan_period_s: params.scan_period_s(),
        };
        // The last requested step is measured before anything can be sent.
        let floor = geometry.step_time_s(u32::from(self.range.end) + 1);
        let host_s = received.saturating_duration_since(self.epoch).as_secs_f64() - floor;
        let stamp_s = self.mapper.observe(frame.timestamp_ms, host_s);
        self.stats.scans += 1;
        UrgScan {
            serial: self.serial().unwrap_or_default().to_owned(),
            range: self.range,
            geometry,
            sensor_time_ms: frame.timestamp_ms,
            stamp: instant_from(self.epoch, stamp_s),
            received,
            readings: frame.values.iter().map(|&v| params.reading(v)).collect(),
        }
    }

    /// Stops acquisition (`QT`) and waits briefly for its reply.
    pub fn stop(&mut self) -> Result<(), UrgError> {
        self.acquiring = false;
        self.stream_echo = None;
        self.send(&Request::new(Command::Quit))?;
        let deadline = after(self.cfg.reply_timeout.saturating_add(self.cfg.scan_timeout));
        self.read_reply(|l| l == b"QT", deadline, "QT")?;
        Ok(())
    }

    /// Reads the sensor time with `TM0`/`TM1`/`TM2` (ms, raw 24-bit). Stops acquisition; call
    /// [`UrgSession::restart`] afterwards.
    pub fn read_sensor_time(&mut self) -> Result<u32, UrgError> {
        if self.acquiring {
            self.stop()?;
        }
        self.simple(Command::Time(TimeControl::Enter), "TM0", false)?;
        let r = self.command(Command::Time(TimeControl::Read), "TM1");
        let _ = self.simple(Command::Time(TimeControl::Leave), "TM2", false);
        let r = r?;
        let line = r
            .body
            .first()
            .ok_or(ScipError::Malformed("TM1 reply without time"))?;
        Ok(super::codec::decode_timestamp_line(line)?)
    }

    fn send(&mut self, req: &Request) -> Result<(), UrgError> {
        let bytes = req.encode()?;
        self.link.write_all(&bytes)?;
        self.link.flush()?;
        Ok(())
    }

    /// Sends a command and returns its status (any status, sum verified).
    fn simple(
        &mut self,
        cmd: Command,
        what: &'static str,
        one_char_ok: bool,
    ) -> Result<Status, UrgError> {
        let req = Request::new(cmd);
        let line = req.line()?;
        self.send(&req)?;
        let deadline = after(self.cfg.reply_timeout);
        let reply = self.read_reply(|l| l == line.as_slice(), deadline, what)?;
        Ok(reply.status(one_char_ok)?)
    }

    /// Sends a command and returns its reply, which must have status `00`.
    fn command(&mut self, cmd: Command, what: &'static str) -> Result<RawReply, UrgError> {
        let req = Request::new(cmd);
        let line = req.line()?;
        self.send(&req)?;
        let deadline = after(self.cfg.reply_timeout);
        let reply = self.read_reply(|l| l == line.as_slice(), deadline, what)?;
        let st = reply.status(false)?;
        if st != Status::OK {
            return Err(UrgError::Rejected {
                command: what,
                status: st,
            });
        }
        Ok(reply)
    }

    /// Reads until a reply with a matching echo is complete, or the deadline.
    fn read_reply(
        &mut self,
        is_echo: impl Fn(&[u8]) -> bool,
        deadline: Instant,
        what: &'static str,
    ) -> Result<RawReply, UrgError> {
        loop {
            while let Some(line) = self.splitter.next_line() {
                let Ok(line) = line else {
                    self.assembler.reset();
                    continue;
                };
                match self.assembler.push_line(line, &is_echo) {
                    Some(Ok(r)) => return Ok(r),
                    Some(Err(_)) => self.stats.dropped_frames += 1,
                    None => {}
                }
            }
            if !self.fill(deadline)? {
                return Err(UrgError::Timeout(what));
            }
        }
    }

    /// Reads some bytes into the splitter; `Ok(false)` when the deadline passed.
    fn fill(&mut self, deadline: Instant) -> Result<bool, UrgError> {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return Ok(false);
        }
        self.link.set_read_timeout(left)?;
        let mut buf = [0u8; 1024];
        match self.link.read(&mut buf) {
            Ok(0) => Err(UrgError::Closed),
            Ok(n) => {
                self.splitter.push(&buf[..n]);
                Ok(true)
            }
            Err(e) if is_timeout(&e) => Ok(Instant::now() < deadline),
            Err(e) => Err(UrgError::Io(e)),
        }
    }

    /// Start-up step 1: reads and discards until the line has been quiet for `quiet_period`.
    /// Returns whether a `QT` was answered `0E` (time-adjust mode, §2).
    fn drain_quiet(&mut self) -> Result<bool, UrgError> {
        let limit = after(self.cfg.drain_limit);
        let mut time_adjust = false;
        let mut prev_qt = false;
        loop {
            let quiet_until = after(self.cfg.quiet_period);
            let mut got = false;
            while Instant::now() < quiet_until {
                let mut buf = [0u8; 1024];
                self.link
                    .set_read_timeout(quiet_until.saturating_duration_since(Instant::now()))?;
                match self.link.read(&mut buf) {
                    Ok(0) => return Err(UrgError::Closed),
                    Ok(n) => {
                        self.splitter.push(&buf[..n]);
                        got = true;
                        break;
                    }
                    Err(e) if is_timeout(&e) => {}
                    Err(e) => return Err(UrgError::Io(e)),
                }
            }
            while let Some(line) = self.splitter.next_line() {
                if let Ok(line) = line {
                    if prev_qt && line == b"0Ee" {
                        time_adjust = true;
                    }
                    prev_qt = line == b"QT";
                }
            }
            if !got {
                self.splitter.clear();
                return Ok(time_adjust);
            }
            if Instant::now() >= limit {
                return Err(UrgError::Timeout("the line to go quiet after QT"));
            }
        }
    }
}

impl<L: Link> Drop for UrgSession<L> {
    fn drop(&mut self) {
        if self.acquiring {
            // Best effort: laser off, streaming stopped. No wait.
            let _ = self.link.write_all(b"QT\n");
            let _ = self.link.flush();
        }
    }
}
