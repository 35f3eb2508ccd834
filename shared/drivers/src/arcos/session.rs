//! [`ArcosSession`]: one connection to an ARCOS controller (or MobileSim, or the emulator) over
//! any [`Link`] (ARCOS.md §4, §5, §11), and [`ArcosBridge`], which reconnects.
//!
//! The session is driven by its caller: [`ArcosSession::poll`] reads SIPs (returning odometry),
//! sends the watchdog `PULSE` when nothing was sent for `pulse_period`, and zeroes the velocity
//! when the last velocity command is older than `command_timeout` (stale commands). Call it at
//! least every 100 ms. Safety rules:
//! - after connecting, the velocity setpoints are zeroed before anything else (a robot revives to
//!   its last setpoints, §4.1);
//! - on any error (link, SIP timeout, controller reset) the session tries `E_STOP` and zero
//!   velocity, then reports the error and refuses further commands;
//! - [`ArcosSession::shutdown`] and `Drop` send `E_STOP`, zero velocity and `CLOSE`.

use super::ArcosError;
use super::packet::{Command, Decoder, Packet, number};
use super::sip::{self, Odometry, OdometryIntegrator, RobotIdentity, Sip};
use crate::transport::{Link, TransportError, after, is_timeout, later};
use lodestar_algo::geometry::wheels_from_body;
use lodestar_algo::profile::{ArcosFactors, RobotProfile};
use std::time::{Duration, Instant};

/// How velocities are commanded (§5, §5.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VelocityMode {
    /// `VEL` (mm/s) + `RVEL` (deg/s): 1 mm/s and 1 °/s resolution. The default.
    VelRvel,
    /// `VEL2`: each wheel in Vel2Divisor units (20 mm/s on the P3-DX).
    Vel2,
}

/// Session settings.
#[derive(Debug, Clone)]
pub struct ArcosConfig {
    /// Wait for each SYNC reply (ARIA: 1 s).
    pub sync_timeout: Duration,
    /// Full SYNC0..2 attempts before giving up.
    pub sync_attempts: u32,
    /// Longest gap between SIPs (and the wait for the first one) before the link counts as
    /// lost (§11: 1 s).
    pub sip_timeout: Duration,
    /// PULSE when nothing was sent for this long (ARIA: 500 ms; the robot's watchdog is 2 s).
    pub pulse_period: Duration,
    /// A velocity command older than this is stale: the velocity is zeroed.
    pub command_timeout: Duration,
    /// Smallest gap between two commands (the controller may lose commands closer than 3–5 ms).
    pub min_command_gap: Duration,
    /// VEL/RVEL or VEL2.
    pub mode: VelocityMode,
    /// Conversion factors from the robot profile.
    pub factors: ArcosFactors,
    /// Half axle length, m (for VEL2 and for saturation).
    pub half_axle_m: f64,
    /// Wheel speed bound, m/s: commands are scaled down (keeping the curvature) to respect it.
    pub wheel_speed_max_m_s: f64,
    /// Send `ENABLE 1` after OPEN.
    pub enable_motors: bool,
}

impl ArcosConfig {
    /// Settings for a robot profile, with the spec's timings.
    pub fn from_profile(p: &RobotProfile) -> Self {
        Self {
            sync_timeout: Duration::from_secs(1),
            sync_attempts: 3,
            sip_timeout: Duration::from_secs(1),
            pulse_period: Duration::from_millis(500),
            command_timeout: Duration::from_millis(500),
            min_command_gap: Duration::from_millis(5),
            mode: VelocityMode::VelRvel,
            factors: p.arcos,
            half_axle_m: p.base.half_axle_m,
            wheel_speed_max_m_s: p.base.wheel_speed_max_m_s,
            enable_motors: true,
        }
    }
}

impl Default for ArcosConfig {
    fn default() -> Self {
        Self::from_profile(&RobotProfile::p3dx())
    }
}

/// Counters of a session.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ArcosStats {
    /// SIPs received.
    pub sips: u64,
    /// PULSEs sent.
    pub pulses: u64,
    /// Times a stale command was zeroed.
    pub stale_stops: u64,
    /// Packets dropped by the decoder.
    pub bad_packets: u64,
    /// Garbage bytes skipped.
    pub garbage_bytes: u64,
}

/// The velocity actually commanded after saturation and quantisation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandedVelocity {
    /// Forward speed, m/s.
    pub v_m_s: f64,
    /// Yaw rate, rad/s.
    pub omega_rad_s: f64,
    /// The packets' values: `(VEL mm/s, RVEL deg/s)` or `(left, right)` VEL2 units.
    pub raw: (i32, i32),
}

/// One axis of a command in its packet's unit (`x`, requested), with the previous command's
/// residual `carry`: the value to send (`x + carry` rounded, within `±limit`) and the residual
/// to carry on (within ±½ unit; 0 when `x` is 0: a stop is exact).
fn diffuse(x: f64, carry: f64, limit: f64) -> (i32, f64) {
    if x == 0.0 {
        return (0, 0.0);
    }
    let want = x + carry;
    let q = want.round().clamp(-limit, limit);
    (q as i32, (want - q).clamp(-0.5, 0.5))
}

/// A connection to an ARCOS controller.
pub struct ArcosSession<L: Link> {
    link: L,
    cfg: ArcosConfig,
    decoder: Decoder,
    identity: RobotIdentity,
    odom: OdometryIntegrator,
    last_sent: Instant,
    last_sip: Instant,
    last_cmd: Option<Instant>,
    moving: bool,
    open: bool,
    stats: ArcosStats,
    /// The rounding residuals of the last command, in the packets' units (see
    /// [`ArcosSession::set_velocity`]).
    carry: (f64, f64),
}

impl<L: Link> ArcosSession<L> {
    /// Syncs, opens, waits for the first SIP, enables the motors and zeroes the velocity.
    pub fn connect(link: L, cfg: ArcosConfig) -> Result<Self, ArcosError> {
        let odom = OdometryIntegrator::new(cfg.factors);
        Self::connect_with_odometry(link, cfg, odom)
    }

    /// Like [`ArcosSession::connect`], continuing an odometry (after a reconnection).
    pub fn connect_with_odometry(
        link: L,
        cfg: ArcosConfig,
        mut odom: OdometryIntegrator,
    ) -> Result<Self, ArcosError> {
        odom.reset_reference();
        let now = Instant::now();
        let mut s = Self {
            link,
            cfg,
            decoder: Decoder::new(),
            identity: RobotIdentity {
                name: String::new(),
                class: String::new(),
                subclass: String::new(),
            },
            odom,
            last_sent: now,
            last_sip: now,
            last_cmd: None,
            moving: false,
            open: false,
            stats: ArcosStats::default(),
            carry: (0.0, 0.0),
        };
        s.identity = s.sync()?;
        s.send(&Command::open())?;
        // The servers are running from now on: any failure below must stop the robot.
        s.open = true;
        let first = after(s.cfg.sip_timeout);
        loop {
            match s.read_packet(first) {
                Ok(Some(p)) if sip::is_sip(p.kind) => {
                    if let Ok(sip) = Sip::parse(&p) {
                        s.stats.sips += 1;
                        s.odom.update(&sip, Instant::now());
                        s.last_sip = Instant::now();
                        break;
                    }
                }
                Ok(Some(p)) if p.kind == sip::TYPE_RESET || p.kind == sip::TYPE_RESET_DATA => {
                    return Err(s.fail(ArcosError::ControllerReset));
                }
                Ok(Some(_)) => {}
                Ok(None) => return Err(s.fail(ArcosError::SipTimeout(s.cfg.sip_timeout))),
                Err(e) => return Err(s.fail(e)),
            }
        }
        if s.cfg.enable_motors
            && let Err(e) = s.send(&Command::enable(true))
        {
            return Err(s.fail(e));
        }
        if let Err(e) = s.send_zero() {
            return Err(s.fail(e));
        }
        Ok(s)
    }

    /// SYNC0, SYNC1, SYNC2 (§4), restarting from SYNC0 on a missing or wrong reply.
    fn sync(&mut self) -> Result<RobotIdentity, ArcosError> {
        // Stale input first (replies to an earlier client, SIPs of a robot left open): drain
        // until the line is quiet for 50 ms (at most half a sync timeout); a robot still open
        // is closed before syncing.
        let limit = after(self.cfg.sync_timeout / 2);
        let mut saw_sip = false;
        loop {
            let quiet = after(Duration::from_millis(50)).min(limit);
            match self.read_packet(quiet)? {
                Some(p) => saw_sip |= sip::is_sip(p.kind),
                None => break,
            }
            if Instant::now() >= limit {
                break;
            }
        }
        if saw_sip {
            self.send(&Command::close())?;
            let drain = after(Duration::from_millis(50).min(self.cfg.sync_timeout / 2));
            while self.read_packet(drain)?.is_some() {}
        }
        self.decoder.clear();
        let mut stage = 0u8;
        for _attempt in 0..self.cfg.sync_attempts.max(1) {
            stage = 0;
            'attempt: while stage < 3 {
                let cmd = match stage {
                    0 => Command::sync0(),
                    1 => Command::sync1(),
                    _ => Command::sync2(),
                };
                self.send(&cmd)?;
                let deadline = after(self.cfg.sync_timeout);
                loop {
                    let Some(p) = self.read_packet(deadline)? else {
                        break 'attempt; // timeout: restart from SYNC0
                    };
                    if sip::is_sip(p.kind) {
                        // Still open from an earlier client: close, drain, start again.
                        self.send(&Command::close())?;
                        let drain = after(self.cfg.sync_timeout / 2);
                        while self.read_packet(drain)?.is_some() {}
                        break 'attempt;
                    }
                    if p.kind == stage {
                        if stage == 2 {
                            return RobotIdentity::parse(&p);
                        }
                        if p.data.is_empty() {
                            stage += 1;
                            continue 'attempt;
                        }
                    }
                    // Anything else: a stale echo; keep waiting for this stage's reply.
                }
            }
        }
        Err(ArcosError::SyncFailed {
            stage,
            attempts: self.cfg.sync_attempts.max(1),
        })
    }

    /// The robot's identity (SYNC2 reply).
    pub fn identity(&self) -> &RobotIdentity {
        &self.identity
    }

    /// Counters.
    pub fn stats(&self) -> ArcosStats {
        let d = self.decoder.stats();
        ArcosStats {
            bad_packets: d.bad_packets,
            garbage_bytes: d.garbage_bytes,
            ..self.stats
        }
    }

    /// Whether the session can still command the robot.
    pub fn is_open(&self) -> bool {
        self.open
    }

    /// The odometry integrator (to continue it after a reconnection).
    pub fn odometry(&self) -> &OdometryIntegrator {
        &self.odom
    }

    /// Commands a body velocity (REP-103: v forward, ω CCW). Scaled down to the wheel speed
    /// bound keeping the curvature, then quantised to the packets' units with error diffusion:
    /// each command carries the previous one's rounding residual (at most half a unit), so a
    /// held request is obeyed on average. Plain rounding sends every request under half a
    /// unit as 0: with `RVEL`'s 1 °/s, a rotation's feedback (k3 = 1) then stops the robot up
    /// to 0.5° short of its bearing. A request of exactly 0 sends 0 and drops the residual.
    /// Non-finite input stops the robot and is an error.
    pub fn set_velocity(
        &mut self,
        v_m_s: f64,
        omega_rad_s: f64,
    ) -> Result<CommandedVelocity, ArcosError> {
        if !self.open {
            return Err(ArcosError::NotConnected);
        }
        if !v_m_s.is_finite() || !omega_rad_s.is_finite() {
            let _ = self.send_zero();
            return Err(ArcosError::InvalidVelocity);
        }
        let (cmd, carry) = self.quantise_carrying(v_m_s, omega_rad_s, self.carry);
        self.carry = carry;
        let r = match self.cfg.mode {
            VelocityMode::VelRvel => self
                .send(&Command::vel(cmd.raw.0))
                .and_then(|_| self.send(&Command::rvel(cmd.raw.1))),
            VelocityMode::Vel2 => self.send(&Command::vel2(cmd.raw.0 as i8, cmd.raw.1 as i8)),
        };
        if let Err(e) = r {
            return Err(self.fail(e));
        }
        self.last_cmd = Some(Instant::now());
        self.moving = cmd.raw != (0, 0);
        Ok(cmd)
    }

    /// The velocity that [`ArcosSession::set_velocity`] would command with no residual
    /// carried (the first command, or the first after a stop): each axis rounded to its unit.
    pub fn quantise(&self, v_m_s: f64, omega_rad_s: f64) -> CommandedVelocity {
        self.quantise_carrying(v_m_s, omega_rad_s, (0.0, 0.0)).0
    }

    /// Quantises with the residuals `carry` of the previous command; returns the command and
    /// the residuals to carry into the next one.
    fn quantise_carrying(
        &self,
        v_m_s: f64,
        omega_rad_s: f64,
        carry: (f64, f64),
    ) -> (CommandedVelocity, (f64, f64)) {
        let b = self.cfg.half_axle_m;
        let (mut v, mut w) = (v_m_s, omega_rad_s);
        let (l, r) = wheels_from_body(v, w, b);
        let m = l.abs().max(r.abs());
        let vmax = self.cfg.wheel_speed_max_m_s;
        if m > vmax && m > 0.0 {
            v *= vmax / m;
            w *= vmax / m;
        }
        match self.cfg.mode {
            VelocityMode::VelRvel => {
                let (vel, cv) = diffuse(v * 1000.0, carry.0, 2200.0);
                let (rvel, cw) = diffuse(w.to_degrees(), carry.1, 500.0);
                let cmd = CommandedVelocity {
                    v_m_s: f64::from(vel) / 1000.0,
                    omega_rad_s: f64::from(rvel).to_radians(),
                    raw: (vel, rvel),
                };
                (cmd, (cv, cw))
            }
            VelocityMode::Vel2 => {
                let div = self.cfg.factors.vel2_divisor_mm_s;
                let (l, r) = wheels_from_body(v, w, b);
                let (ql, cl) = diffuse(l * 1000.0 / div, carry.0, 127.0);
                let (qr, cr) = diffuse(r * 1000.0 / div, carry.1, 127.0);
                let (lm, rm) = (f64::from(ql) * div / 1000.0, f64::from(qr) * div / 1000.0);
                let cmd = CommandedVelocity {
                    v_m_s: (lm + rm) / 2.0,
                    omega_rad_s: (rm - lm) / (2.0 * b),
                    raw: (ql, qr),
                };
                (cmd, (cl, cr))
            }
        }
    }

    /// `E_STOP` and zero velocity setpoints (motors stay enabled).
    pub fn stop_motion(&mut self) -> Result<(), ArcosError> {
        if !self.open {
            return Err(ArcosError::NotConnected);
        }
        let r = self.send(&Command::e_stop()).and_then(|_| self.send_zero());
        if let Err(e) = r {
            return Err(self.fail(e));
        }
        self.last_cmd = None;
        self.moving = false;
        Ok(())
    }

    /// Reads packets for up to `max_wait`; returns the odometry of the newest SIP received, if
    /// any. Sends PULSE when due, zeroes stale commands, fails (after stopping the robot) when
    /// no SIP arrived for `sip_timeout` or the controller reset.
    pub fn poll(&mut self, max_wait: Duration) -> Result<Option<Odometry>, ArcosError> {
        if !self.open {
            return Err(ArcosError::NotConnected);
        }
        let deadline = after(max_wait);
        let mut latest = None;
        loop {
            if let Err(e) = self.housekeeping() {
                return Err(self.fail(e));
            }
            let wait_until = deadline.min(later(self.last_sip, self.cfg.sip_timeout));
            match self.read_packet(wait_until) {
                Ok(Some(p)) if sip::is_sip(p.kind) => {
                    if let Ok(sip) = Sip::parse(&p) {
                        self.stats.sips += 1;
                        self.last_sip = Instant::now();
                        latest = Some(self.odom.update(&sip, self.last_sip));
                    }
                }
                Ok(Some(p)) if p.kind == sip::TYPE_RESET || p.kind == sip::TYPE_RESET_DATA => {
                    return Err(self.fail(ArcosError::ControllerReset));
                }
                Ok(Some(_)) => {}
                Ok(None) => {}
                Err(e) => return Err(self.fail(e)),
            }
            let now = Instant::now();
            if now.duration_since(self.last_sip) >= self.cfg.sip_timeout {
                return Err(self.fail(ArcosError::SipTimeout(self.cfg.sip_timeout)));
            }
            if latest.is_some() || now >= deadline {
                return Ok(latest);
            }
        }
    }

    fn housekeeping(&mut self) -> Result<(), ArcosError> {
        let now = Instant::now();
        if let Some(t) = self.last_cmd
            && self.moving
            && now.duration_since(t) >= self.cfg.command_timeout
        {
            self.send_zero()?;
            self.moving = false;
            self.stats.stale_stops += 1;
        }
        if now.duration_since(self.last_sent) >= self.cfg.pulse_period {
            self.send(&Command::pulse())?;
            self.stats.pulses += 1;
        }
        Ok(())
    }

    /// Stops the robot and closes the connection: E_STOP, zero velocity, CLOSE.
    pub fn shutdown(mut self) -> Result<(), ArcosError> {
        self.close_now()
    }

    fn close_now(&mut self) -> Result<(), ArcosError> {
        if !self.open {
            return Ok(());
        }
        self.open = false;
        self.send(&Command::e_stop())?;
        self.send_zero()?;
        self.send(&Command::close())
    }

    fn send_zero(&mut self) -> Result<(), ArcosError> {
        self.carry = (0.0, 0.0);
        match self.cfg.mode {
            VelocityMode::VelRvel => {
                self.send(&Command::vel(0))?;
                self.send(&Command::rvel(0))
            }
            VelocityMode::Vel2 => self.send(&Command::vel2(0, 0)),
        }
    }

    /// Best effort to stop the robot, then the error; the session is closed.
    fn fail(&mut self, e: ArcosError) -> ArcosError {
        if self.open {
            self.open = false;
            let _ = self.send(&Command::e_stop());
            let _ = self.send_zero();
        }
        e
    }

    fn send(&mut self, cmd: &Command) -> Result<(), ArcosError> {
        let bytes = cmd.encode()?;
        let since = self.last_sent.elapsed();
        if since < self.cfg.min_command_gap {
            std::thread::sleep(self.cfg.min_command_gap - since);
        }
        self.link.write_all(&bytes)?;
        self.link.flush()?;
        self.last_sent = Instant::now();
        Ok(())
    }

    /// The next valid packet before `deadline`, or `None` on timeout.
    fn read_packet(&mut self, deadline: Instant) -> Result<Option<Packet>, ArcosError> {
        loop {
            if let Some(p) = self.decoder.next_packet() {
                return Ok(Some(p));
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(None);
            }
            self.link.set_read_timeout(left)?;
            let mut buf = [0u8; 512];
            match self.link.read(&mut buf) {
                Ok(0) => return Err(ArcosError::Closed),
                Ok(n) => self.decoder.push(&buf[..n]),
                Err(e) if is_timeout(&e) => {}
                Err(e) => return Err(ArcosError::Io(e)),
            }
        }
    }
}

impl<L: Link> Drop for ArcosSession<L> {
    fn drop(&mut self) {
        let _ = self.close_now();
    }
}

/// Opens a link; called again for every reconnection.
pub type Opener<L> = Box<dyn FnMut() -> Result<L, TransportError> + Send>;

/// An ARCOS connection that reconnects: errors are reported once (the robot was stopped), then
/// the next [`ArcosBridge::poll`] calls reconnect, at most every `retry_period`. Odometry
/// continues across reconnections (motion while disconnected is not counted).
pub struct ArcosBridge<L: Link> {
    open: Opener<L>,
    cfg: ArcosConfig,
    session: Option<ArcosSession<L>>,
    odom: OdometryIntegrator,
    retry_at: Instant,
    /// Wait between reconnection attempts.
    pub retry_period: Duration,
    /// Successful connections so far.
    pub connections: u64,
}

impl<L: Link> ArcosBridge<L> {
    /// A bridge; nothing is opened until the first poll.
    pub fn new(open: Opener<L>, cfg: ArcosConfig) -> Self {
        let odom = OdometryIntegrator::new(cfg.factors);
        Self {
            open,
            cfg,
            session: None,
            odom,
            retry_at: Instant::now(),
            retry_period: Duration::from_millis(500),
            connections: 0,
        }
    }

    /// Whether a session is up.
    pub fn is_connected(&self) -> bool {
        self.session.as_ref().is_some_and(|s| s.is_open())
    }

    /// The current session.
    pub fn session(&mut self) -> Option<&mut ArcosSession<L>> {
        self.session.as_mut()
    }

    /// Connects if needed (when the retry time has come), then polls the session.
    /// `Ok(None)`: no new SIP (or not connected yet).
    pub fn poll(&mut self, max_wait: Duration) -> Result<Option<Odometry>, ArcosError> {
        if self.session.is_none() {
            if Instant::now() < self.retry_at {
                std::thread::sleep(max_wait.min(self.retry_at - Instant::now()));
                return Ok(None);
            }
            self.retry_at = after(self.retry_period);
            let link = (self.open)()?;
            let s = ArcosSession::connect_with_odometry(link, self.cfg.clone(), self.odom.clone())?;
            self.connections += 1;
            self.session = Some(s);
        }
        let Some(s) = self.session.as_mut() else {
            return Ok(None);
        };
        match s.poll(max_wait) {
            Ok(o) => {
                self.odom = s.odometry().clone();
                Ok(o)
            }
            Err(e) => {
                self.session = None;
                self.retry_at = after(self.retry_period);
                Err(e)
            }
        }
    }

    /// Commands a velocity on the current session.
    pub fn set_velocity(
        &mut self,
        v_m_s: f64,
        omega_rad_s: f64,
    ) -> Result<CommandedVelocity, ArcosError> {
        let s = self.session.as_mut().ok_or(ArcosError::NotConnected)?;
        let r = s.set_velocity(v_m_s, omega_rad_s);
        if r.is_err() && !s.is_open() {
            self.session = None;
        }
        r
    }

    /// Stops and closes the current session.
    pub fn shutdown(&mut self) -> Result<(), ArcosError> {
        match self.session.take() {
            Some(s) => s.shutdown(),
            None => Ok(()),
        }
    }
}

/// Command number of the packets that the session sends (for tests and logs).
pub fn command_name(n: u8) -> &'static str {
    match n {
        number::PULSE => "PULSE/SYNC0",
        number::OPEN => "OPEN/SYNC1",
        number::CLOSE => "CLOSE/SYNC2",
        number::ENABLE => "ENABLE",
        number::VEL => "VEL",
        number::RVEL => "RVEL",
        number::VEL2 => "VEL2",
        number::E_STOP => "E_STOP",
        number::STOP => "STOP",
        _ => "other",
    }
}

#[cfg(test)]
mod tests {
    use super::diffuse;

    /// Sends `x` (held) `n` times, carrying the residual; returns what was sent.
    fn held(x: f64, n: usize) -> Vec<i32> {
        let mut carry = 0.0;
        (0..n)
            .map(|_| {
                let (q, c) = diffuse(x, carry, 500.0);
                carry = c;
                q
            })
            .collect()
    }

    #[test]
    fn a_request_under_half_a_unit_is_obeyed_on_average() {
        // 0.3 °/s held for 10 commands: plain rounding would send 0 every time.
        let sent = held(0.3, 10);
        assert_eq!(sent.iter().sum::<i32>(), 3, "{sent:?}");
        assert!(sent.iter().all(|&q| q == 0 || q == 1), "{sent:?}");
        assert_eq!(held(-0.3, 10).iter().sum::<i32>(), -3);
        // Any held request: the sum sent stays within half a unit of the sum requested.
        for x in [0.05, 0.49, 0.5, 0.51, 1.7, -2.25, 12.6] {
            let n = 40;
            let total: i32 = held(x, n).iter().sum();
            assert!(
                (f64::from(total) - x * n as f64).abs() <= 0.5 + 1e-9,
                "{x}: {total}"
            );
        }
    }

    #[test]
    fn a_stop_is_exact_and_drops_the_residual() {
        assert_eq!(diffuse(0.0, 0.4, 500.0), (0, 0.0));
        // After the stop, the next request starts afresh: 0.3 sends 0 (not 0.3 + 0.4 → 1).
        assert_eq!(diffuse(0.3, 0.0, 500.0).0, 0);
    }

    #[test]
    fn the_limit_holds_and_the_residual_stays_bounded() {
        let (q, c) = diffuse(900.0, 0.4, 500.0);
        assert_eq!(q, 500);
        assert_eq!(
            c, 0.5,
            "the residual stays within half a unit when the limit cuts in"
        );
        let (q, c) = diffuse(-900.0, -0.4, 500.0);
        assert_eq!((q, c), (-500, -0.5));
        // Plain rounding when nothing is carried.
        assert_eq!(diffuse(2.4, 0.0, 500.0).0, 2);
        assert_eq!(diffuse(2.6, 0.0, 500.0).0, 3);
    }
}
