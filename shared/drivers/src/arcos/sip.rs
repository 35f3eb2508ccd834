//! Server information packets (ARCOS.md §6), the SYNC2 identity (§4), and odometry in SI units
//! and REP-103.
//!
//! # Frames
//! ARCOS's odometry frame is x forward (along the heading at the odometry origin), y to the
//! left, θ counter-clockwise (`HEAD`/`RVEL` are "+ = ccw", §5; MobileSim and ARIA agree): it
//! *is* the REP-103 convention, so the conversion at this boundary is units only (mm → m,
//! 4096 units/turn → rad) — no axis change. [`OdometryIntegrator`] additionally re-origins the
//! pose at the first SIP of the session (the robot's pose there is `(0, 0, 0)`), so the output is
//! the REP-103 start frame that `lodestar_algo::geometry::frames` converts to the paper's frame.

use super::ArcosError;
use super::packet::Packet;
use lodestar_algo::geometry::Pose;
use lodestar_algo::geometry::frames::{Rep103Pose, pose_from_rep103};
use lodestar_algo::profile::ArcosFactors;
use std::time::Instant;

/// Packet type of a SYNC2 reply.
pub const TYPE_SYNC2: u8 = 0x02;
/// Standard SIP, motors stopped.
pub const TYPE_SIP_STOPPED: u8 = 0x32;
/// Standard SIP, robot moving.
pub const TYPE_SIP_MOVING: u8 = 0x33;
/// Controller reset.
pub const TYPE_RESET: u8 = 0xFF;
/// Controller reset with data.
pub const TYPE_RESET_DATA: u8 = 0xFE;

/// Whether a packet type is a standard SIP.
pub fn is_sip(kind: u8) -> bool {
    kind == TYPE_SIP_STOPPED || kind == TYPE_SIP_MOVING
}

/// The robot's identity from the SYNC2 reply.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RobotIdentity {
    /// Robot name (`MobileSim` for the simulator).
    pub name: String,
    /// Class (`Pioneer`).
    pub class: String,
    /// Subclass (`p3dx-sh`, `p3dx`).
    pub subclass: String,
}

impl RobotIdentity {
    /// Parses a SYNC2 reply: three NUL-terminated strings (a missing last NUL is tolerated).
    pub fn parse(p: &Packet) -> Result<Self, ArcosError> {
        if p.kind != TYPE_SYNC2 {
            return Err(ArcosError::Malformed("not a SYNC2 reply"));
        }
        let mut parts = p.data.split(|&b| b == 0);
        let mut next = || {
            parts
                .next()
                .map(|s| String::from_utf8_lossy(s).into_owned())
                .ok_or(ArcosError::Malformed("SYNC2 reply lacks a string"))
        };
        Ok(Self {
            name: next()?,
            class: next()?,
            subclass: next()?,
        })
    }

    /// The SYNC2 reply packet.
    pub fn packet(&self) -> Packet {
        let mut data = Vec::new();
        for s in [&self.name, &self.class, &self.subclass] {
            data.extend_from_slice(s.as_bytes());
            data.push(0);
        }
        Packet::new(TYPE_SYNC2, data)
    }
}

/// One sonar reading of a SIP.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SonarReading {
    /// Disc number.
    pub disc: u8,
    /// Range, mm.
    pub range_mm: u16,
}

/// A standard SIP with raw ARCOS units (§6). Fields of the tail are `None` when the firmware
/// does not send them; a present field implies all earlier ones are present.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Sip {
    /// Type 0x33 (moving) rather than 0x32.
    pub moving: bool,
    /// XPOS (only the low 15 bits are meaningful).
    pub xpos: u16,
    /// YPOS (low 15 bits).
    pub ypos: u16,
    /// THPOS, angular units.
    pub thpos: i16,
    /// Left wheel velocity, velocity units.
    pub left_vel: i16,
    /// Right wheel velocity.
    pub right_vel: i16,
    /// Battery, 0.1 V.
    pub battery_dv: u8,
    /// Stall and bumper bits.
    pub stall_bumpers: u16,
    /// Heading setpoint.
    pub control: i16,
    /// FLAGS (bit 0 motors enabled).
    pub flags: u16,
    /// Compass, 2° units.
    pub compass: u8,
    /// Sonar readings.
    pub sonar: Vec<SonarReading>,
    /// Gripper state.
    pub grip_state: Option<u8>,
    /// Selected analog port.
    pub anport: Option<u8>,
    /// Analog input.
    pub analog: Option<u8>,
    /// Digital inputs.
    pub digin: Option<u8>,
    /// Digital outputs.
    pub digout: Option<u8>,
    /// Battery, 0.1 V, 16-bit.
    pub battery_x10: Option<u16>,
    /// Charge state.
    pub charge_state: Option<u8>,
    /// Rotational velocity, 0.1 deg/s.
    pub rotvel: Option<i16>,
    /// Fault flags.
    pub fault_flags: Option<u16>,
    /// Lateral velocity, mm/s.
    pub latvel: Option<i16>,
    /// Temperature, °C (−127 unknown).
    pub temperature: Option<i8>,
    /// State of charge, %.
    pub soc: Option<u8>,
    /// Any bytes after the known fields.
    pub extra: Vec<u8>,
}

/// FLAGS bit: motors enabled.
pub const FLAG_MOTORS_ENABLED: u16 = 1;

struct Reader<'a> {
    d: &'a [u8],
}

impl Reader<'_> {
    fn u8(&mut self) -> Result<u8, ArcosError> {
        let (&b, rest) = self
            .d
            .split_first()
            .ok_or(ArcosError::Malformed("SIP too short"))?;
        self.d = rest;
        Ok(b)
    }
    fn u16(&mut self) -> Result<u16, ArcosError> {
        Ok(u16::from_le_bytes([self.u8()?, self.u8()?]))
    }
    fn i16(&mut self) -> Result<i16, ArcosError> {
        Ok(self.u16()? as i16)
    }
    fn opt_u8(&mut self) -> Option<u8> {
        self.u8().ok()
    }
    fn opt_u16(&mut self) -> Option<u16> {
        if self.d.len() >= 2 {
            self.u16().ok()
        } else {
            None
        }
    }
}

impl Sip {
    /// Parses a standard SIP packet (type 0x32/0x33). The tail is read defensively.
    pub fn parse(p: &Packet) -> Result<Sip, ArcosError> {
        if !is_sip(p.kind) {
            return Err(ArcosError::Malformed("not a SIP"));
        }
        let mut r = Reader { d: &p.data };
        let mut s = Sip {
            moving: p.kind == TYPE_SIP_MOVING,
            xpos: r.u16()?,
            ypos: r.u16()?,
            thpos: r.i16()?,
            left_vel: r.i16()?,
            right_vel: r.i16()?,
            battery_dv: r.u8()?,
            stall_bumpers: r.u16()?,
            control: r.i16()?,
            flags: r.u16()?,
            compass: r.u8()?,
            ..Sip::default()
        };
        let k = r.u8()?;
        for _ in 0..k {
            s.sonar.push(SonarReading {
                disc: r.u8()?,
                range_mm: r.u16()?,
            });
        }
        s.grip_state = r.opt_u8();
        s.anport = s.grip_state.and_then(|_| r.opt_u8());
        s.analog = s.anport.and_then(|_| r.opt_u8());
        s.digin = s.analog.and_then(|_| r.opt_u8());
        s.digout = s.digin.and_then(|_| r.opt_u8());
        s.battery_x10 = s.digout.and_then(|_| r.opt_u16());
        s.charge_state = s.battery_x10.and_then(|_| r.opt_u8());
        s.rotvel = s.charge_state.and_then(|_| r.opt_u16()).map(|v| v as i16);
        s.fault_flags = s.rotvel.and_then(|_| r.opt_u16());
        s.latvel = s.fault_flags.and_then(|_| r.opt_u16()).map(|v| v as i16);
        s.temperature = s.latvel.and_then(|_| r.opt_u8()).map(|v| v as i8);
        s.soc = s.temperature.and_then(|_| r.opt_u8());
        if s.soc.is_some() {
            s.extra = r.d.to_vec();
        }
        Ok(s)
    }

    /// The SIP packet (tail fields up to the first `None`, then `extra` if the tail is whole).
    pub fn packet(&self) -> Result<Packet, ArcosError> {
        let mut d = Vec::with_capacity(64);
        let w16 = |d: &mut Vec<u8>, v: u16| d.extend_from_slice(&v.to_le_bytes());
        w16(&mut d, self.xpos);
        w16(&mut d, self.ypos);
        w16(&mut d, self.thpos as u16);
        w16(&mut d, self.left_vel as u16);
        w16(&mut d, self.right_vel as u16);
        d.push(self.battery_dv);
        w16(&mut d, self.stall_bumpers);
        w16(&mut d, self.control as u16);
        w16(&mut d, self.flags);
        d.push(self.compass);
        if self.sonar.len() > 255 {
            return Err(ArcosError::PacketTooLong(self.sonar.len()));
        }
        d.push(self.sonar.len() as u8);
        for s in &self.sonar {
            d.push(s.disc);
            w16(&mut d, s.range_mm);
        }
        'tail: {
            for v in [
                self.grip_state,
                self.anport,
                self.analog,
                self.digin,
                self.digout,
            ] {
                let Some(v) = v else { break 'tail };
                d.push(v);
            }
            let Some(v) = self.battery_x10 else {
                break 'tail;
            };
            w16(&mut d, v);
            let Some(v) = self.charge_state else {
                break 'tail;
            };
            d.push(v);
            let Some(v) = self.rotvel else { break 'tail };
            w16(&mut d, v as u16);
            let Some(v) = self.fault_flags else {
                break 'tail;
            };
            w16(&mut d, v);
            let Some(v) = self.latvel else { break 'tail };
            w16(&mut d, v as u16);
            let Some(v) = self.temperature else {
                break 'tail;
            };
            d.push(v as u8);
            let Some(v) = self.soc else { break 'tail };
            d.push(v);
            d.extend_from_slice(&self.extra);
        }
        let kind = if self.moving {
            TYPE_SIP_MOVING
        } else {
            TYPE_SIP_STOPPED
        };
        let p = Packet::new(kind, d);
        p.encode()?;
        Ok(p)
    }

    /// Whether the motors are enabled (FLAGS bit 0).
    pub fn motors_enabled(&self) -> bool {
        self.flags & FLAG_MOTORS_ENABLED != 0
    }

    /// Left wheel stalled (bit 0 of STALL AND BUMPERS).
    pub fn left_stalled(&self) -> bool {
        self.stall_bumpers & 0x0001 != 0
    }

    /// Right wheel stalled (bit 8).
    pub fn right_stalled(&self) -> bool {
        self.stall_bumpers & 0x0100 != 0
    }
}

/// Odometry in SI units, REP-103 start frame (x forward, y left, yaw CCW), from SIPs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Odometry {
    /// When the SIP was received (host clock).
    pub stamp: Instant,
    /// Pose relative to the robot's pose at the session's first SIP.
    pub pose: Rep103Pose,
    /// Forward speed, m/s.
    pub v_m_s: f64,
    /// Yaw rate, rad/s (CCW positive).
    pub omega_rad_s: f64,
    /// Left wheel ground speed, m/s.
    pub left_m_s: f64,
    /// Right wheel ground speed, m/s.
    pub right_m_s: f64,
    /// Battery, volts.
    pub battery_v: f64,
    /// FLAGS bit 0.
    pub motors_enabled: bool,
    /// Either wheel stalled.
    pub stalled: bool,
    /// Raw FLAGS.
    pub flags: u16,
}

impl Odometry {
    /// The pose in the paper's realistic space (for the estimator's odometry source), through
    /// `lodestar_algo::geometry::frames`.
    pub fn paper_pose(&self) -> Pose {
        pose_from_rep103(self.pose)
    }
}

/// Accumulates SIP positions into odometry (ARIA's method, §6): XPOS/YPOS deltas with the 15-bit
/// wrap, THPOS deltas modulo 4096, each × the profile's conversion factor.
#[derive(Debug, Clone)]
pub struct OdometryIntegrator {
    f: ArcosFactors,
    last: Option<(u16, u16, i16)>,
    x_mm: f64,
    y_mm: f64,
    th_rad: f64,
    th0_rad: Option<f64>,
}

/// Units per turn of THPOS (the P3-DX-SH: 2π / 0.001534 ≈ 4096).
const TH_UNITS: i32 = 4096;

impl OdometryIntegrator {
    /// An integrator with the profile's ARCOS factors.
    pub fn new(factors: ArcosFactors) -> Self {
        Self {
            f: factors,
            last: None,
            x_mm: 0.0,
            y_mm: 0.0,
            th_rad: 0.0,
            th0_rad: None,
        }
    }

    /// Forgets the last raw reference (after a reconnection the next SIP only initialises it,
    /// so motion while disconnected is not counted) but keeps the accumulated pose.
    pub fn reset_reference(&mut self) {
        self.last = None;
    }

    /// Adds one SIP received at `stamp` and returns the odometry.
    pub fn update(&mut self, sip: &Sip, stamp: Instant) -> Odometry {
        let raw = (sip.xpos & 0x7FFF, sip.ypos & 0x7FFF, sip.thpos);
        let wrap15 = |d: i32| {
            if d > 0x1000 {
                d - 0x8000
            } else if d < -0x1000 {
                d + 0x8000
            } else {
                d
            }
        };
        match self.last {
            None => {
                if self.th0_rad.is_none() {
                    self.th0_rad = Some(f64::from(sip.thpos) * self.f.angle_conv_rad_per_unit);
                }
            }
            Some((x, y, th)) => {
                let dx = wrap15(i32::from(raw.0) - i32::from(x));
                let dy = wrap15(i32::from(raw.1) - i32::from(y));
                let mut dth = (i32::from(raw.2) - i32::from(th)).rem_euclid(TH_UNITS);
                if dth > TH_UNITS / 2 {
                    dth -= TH_UNITS;
                }
                self.x_mm += f64::from(dx) * self.f.dist_conv_mm_per_unit;
                self.y_mm += f64::from(dy) * self.f.dist_conv_mm_per_unit;
                self.th_rad += f64::from(dth) * self.f.angle_conv_rad_per_unit;
            }
        }
        self.last = Some(raw);
        let th0 = self.th0_rad.unwrap_or(0.0);
        let (s, c) = th0.sin_cos();
        let pose = Rep103Pose::new(
            (c * self.x_mm + s * self.y_mm) / 1000.0,
            (-s * self.x_mm + c * self.y_mm) / 1000.0,
            self.th_rad,
        );
        let left = f64::from(sip.left_vel) * self.f.vel_conv_mm_s_per_unit;
        let right = f64::from(sip.right_vel) * self.f.vel_conv_mm_s_per_unit;
        let omega = match sip.rotvel {
            Some(r) => (f64::from(r) / 10.0).to_radians(),
            None => (right - left) / 2.0 * self.f.diff_conv_per_mm,
        };
        Odometry {
            stamp,
            pose,
            v_m_s: (left + right) / 2.0 / 1000.0,
            omega_rad_s: omega,
            left_m_s: left / 1000.0,
            right_m_s: right / 1000.0,
            battery_v: f64::from(sip.battery_x10.unwrap_or(u16::from(sip.battery_dv))) / 10.0,
            motors_enabled: sip.motors_enabled(),
            stalled: sip.left_stalled() || sip.right_stalled(),
            flags: sip.flags,
        }
    }
}
