//! ARCOS packet framing, checksum, commands and the streaming decoder (ARCOS.md §2, §3, §5).

use super::ArcosError;

/// The two header bytes of every packet.
pub const HEADER: [u8; 2] = [0xFA, 0xFB];

/// Largest byte count N the controller accepts in a command (§2).
pub const MAX_COMMAND_COUNT: usize = 204;

/// Argument type byte: non-negative integer.
pub const ARG_POSITIVE: u8 = 0x3B;
/// Argument type byte: negative integer (absolute value follows).
pub const ARG_NEGATIVE: u8 = 0x1B;
/// Argument type byte: string.
pub const ARG_STRING: u8 = 0x2B;

/// The ARCOS checksum (§3) over the bytes from the command/type byte to the end of the data.
pub fn checksum(body: &[u8]) -> u16 {
    let mut c: u16 = 0;
    let mut pairs = body.chunks_exact(2);
    for p in &mut pairs {
        c = c.wrapping_add(u16::from_be_bytes([p[0], p[1]]));
    }
    if let [last] = pairs.remainder() {
        c ^= u16::from(*last);
    }
    c
}

/// A decoded packet: its command number / packet type and its data (without header, count or
/// checksum).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Packet {
    /// Command number (client → robot) or packet type (robot → client).
    pub kind: u8,
    /// The bytes after the type byte, up to the checksum.
    pub data: Vec<u8>,
}

impl Packet {
    /// A packet.
    pub fn new(kind: u8, data: Vec<u8>) -> Self {
        Self { kind, data }
    }

    /// The bytes on the wire. Errors if N = data + 3 exceeds 255.
    pub fn encode(&self) -> Result<Vec<u8>, ArcosError> {
        let n = self.data.len() + 3;
        if n > 255 {
            return Err(ArcosError::PacketTooLong(n));
        }
        let mut out = Vec::with_capacity(n + 3);
        out.extend_from_slice(&HEADER);
        out.push(n as u8);
        out.push(self.kind);
        out.extend_from_slice(&self.data);
        let c = checksum(&out[3..]);
        out.extend_from_slice(&c.to_be_bytes());
        Ok(out)
    }

    /// Parses exactly one whole packet.
    pub fn parse(bytes: &[u8]) -> Result<Packet, ArcosError> {
        if bytes.len() < 6 || bytes[..2] != HEADER {
            return Err(ArcosError::Malformed("no packet header"));
        }
        let n = usize::from(bytes[2]);
        if n < 3 {
            return Err(ArcosError::Malformed("byte count below 3"));
        }
        if bytes.len() != n + 3 {
            return Err(ArcosError::Malformed(
                "length does not match the byte count",
            ));
        }
        let body = &bytes[3..n + 1];
        let got = u16::from_be_bytes([bytes[n + 1], bytes[n + 2]]);
        let want = checksum(body);
        if got != want {
            return Err(ArcosError::Checksum { got, want });
        }
        Ok(Packet {
            kind: body[0],
            data: body[1..].to_vec(),
        })
    }
}

/// Counters of a [`Decoder`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DecoderStats {
    /// Packets delivered.
    pub packets: u64,
    /// Packets dropped for a wrong checksum or an impossible count.
    pub bad_packets: u64,
    /// Bytes skipped while looking for a header.
    pub garbage_bytes: u64,
}

/// A streaming decoder: feed it bytes in any chunks, take packets out. It resynchronises on
/// garbage: bytes before `FA FB` are skipped; after a bad checksum, scanning resumes right after
/// the `FA FB` that began the bad packet (§2).
#[derive(Debug, Default)]
pub struct Decoder {
    buf: Vec<u8>,
    stats: DecoderStats,
}

impl Decoder {
    /// An empty decoder.
    pub fn new() -> Self {
        Self::default()
    }

    /// Counters so far.
    pub fn stats(&self) -> DecoderStats {
        self.stats
    }

    /// Forgets buffered bytes.
    pub fn clear(&mut self) {
        self.buf.clear();
    }

    /// Appends received bytes.
    pub fn push(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
    }

    /// The next complete valid packet, if any.
    pub fn next_packet(&mut self) -> Option<Packet> {
        loop {
            let start = self.buf.windows(2).position(|w| w == HEADER);
            let Some(start) = start else {
                // Keep a trailing 0xFA: it may begin a header.
                let keep = usize::from(self.buf.last() == Some(&HEADER[0]));
                let drop = self.buf.len() - keep;
                self.stats.garbage_bytes += drop as u64;
                self.buf.drain(..drop);
                return None;
            };
            if start > 0 {
                self.stats.garbage_bytes += start as u64;
                self.buf.drain(..start);
            }
            if self.buf.len() < 3 {
                return None;
            }
            let n = usize::from(self.buf[2]);
            if n < 3 {
                self.stats.bad_packets += 1;
                self.buf.drain(..2);
                continue;
            }
            if self.buf.len() < n + 3 {
                return None;
            }
            match Packet::parse(&self.buf[..n + 3]) {
                Ok(p) => {
                    self.buf.drain(..n + 3);
                    self.stats.packets += 1;
                    return Some(p);
                }
                Err(_) => {
                    self.stats.bad_packets += 1;
                    self.buf.drain(..2);
                }
            }
        }
    }
}

/// Command numbers (§5) and the SYNC packets (§4).
pub mod number {
    /// SYNC0 (same bytes as PULSE).
    pub const SYNC0: u8 = 0;
    /// SYNC1 (same bytes as OPEN).
    pub const SYNC1: u8 = 1;
    /// SYNC2 (same bytes as CLOSE).
    pub const SYNC2: u8 = 2;
    /// Watchdog reset.
    pub const PULSE: u8 = 0;
    /// Start the servers (SIPs).
    pub const OPEN: u8 = 1;
    /// Stop the servers, disable the motors.
    pub const CLOSE: u8 = 2;
    /// Enable (1) / disable (0) the motors.
    pub const ENABLE: u8 = 4;
    /// Translational acceleration (> 0) / deceleration (< 0), mm/s².
    pub const SETA: u8 = 5;
    /// Maximum translational velocity, mm/s.
    pub const SETV: u8 = 6;
    /// Reset odometry.
    pub const SETO: u8 = 7;
    /// Translate by ± mm.
    pub const MOVE: u8 = 8;
    /// Rotational velocity, deg/s (duplicate of RVEL).
    pub const ROTATE: u8 = 9;
    /// Maximum rotational velocity, deg/s.
    pub const SETRV: u8 = 10;
    /// Translational velocity, mm/s.
    pub const VEL: u8 = 11;
    /// Absolute heading, degrees.
    pub const HEAD: u8 = 12;
    /// Relative heading, degrees.
    pub const DHEAD: u8 = 13;
    /// Play a tune (string).
    pub const SAY: u8 = 15;
    /// Request a CONFIGpac.
    pub const CONFIG: u8 = 18;
    /// Encoder packets.
    pub const ENCODER: u8 = 19;
    /// Rotational velocity, deg/s.
    pub const RVEL: u8 = 21;
    /// Rotational acceleration (> 0) / deceleration (< 0), deg/s².
    pub const SETRA: u8 = 23;
    /// Sonar on/off.
    pub const SONAR: u8 = 28;
    /// Stop translation and rotation.
    pub const STOP: u8 = 29;
    /// Independent wheel velocities.
    pub const VEL2: u8 = 32;
    /// Stall on bumper contact.
    pub const BUMPSTALL: u8 = 44;
    /// HOST port baud.
    pub const HOSTBAUD: u8 = 50;
    /// Emergency stop.
    pub const E_STOP: u8 = 55;
    /// STOP button → stall behaviour.
    pub const E_STALL: u8 = 56;
    /// Buzzer on/off.
    pub const SOUNDTOG: u8 = 92;
}

/// A command argument (§2).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Arg {
    /// No argument.
    None,
    /// An integer, −65535..=65535 (sign in the type byte, magnitude little-endian).
    Int(i32),
    /// A string (at most 199 bytes).
    Str(Vec<u8>),
}

/// A client → robot command.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Command {
    /// Command number ([`number`]).
    pub number: u8,
    /// Argument.
    pub arg: Arg,
}

impl Command {
    /// A command without argument.
    pub const fn plain(number: u8) -> Self {
        Self {
            number,
            arg: Arg::None,
        }
    }

    /// A command with an integer argument.
    pub const fn int(number: u8, value: i32) -> Self {
        Self {
            number,
            arg: Arg::Int(value),
        }
    }

    /// `SYNC0`.
    pub const fn sync0() -> Self {
        Self::plain(number::SYNC0)
    }
    /// `SYNC1`.
    pub const fn sync1() -> Self {
        Self::plain(number::SYNC1)
    }
    /// `SYNC2`.
    pub const fn sync2() -> Self {
        Self::plain(number::SYNC2)
    }
    /// `PULSE`.
    pub const fn pulse() -> Self {
        Self::plain(number::PULSE)
    }
    /// `OPEN` (documented form, no argument).
    pub const fn open() -> Self {
        Self::plain(number::OPEN)
    }
    /// `CLOSE`.
    pub const fn close() -> Self {
        Self::plain(number::CLOSE)
    }
    /// `ENABLE 1` / `ENABLE 0`.
    pub const fn enable(on: bool) -> Self {
        Self::int(number::ENABLE, on as i32)
    }
    /// `VEL mm/s` (+ forward).
    pub const fn vel(mm_s: i32) -> Self {
        Self::int(number::VEL, mm_s)
    }
    /// `RVEL deg/s` (+ counter-clockwise).
    pub const fn rvel(deg_s: i32) -> Self {
        Self::int(number::RVEL, deg_s)
    }
    /// `ROTATE deg/s`.
    pub const fn rotate(deg_s: i32) -> Self {
        Self::int(number::ROTATE, deg_s)
    }
    /// `VEL2` with wheel speeds in Vel2Divisor units (§5.1): left in the high byte, right in
    /// the low byte, sent as a signed 16-bit integer.
    pub const fn vel2(left_units: i8, right_units: i8) -> Self {
        let packed = ((left_units as u8 as u16) << 8) | (right_units as u8 as u16);
        Self::int(number::VEL2, packed as i16 as i32)
    }
    /// `E_STOP`.
    pub const fn e_stop() -> Self {
        Self::plain(number::E_STOP)
    }
    /// `STOP`.
    pub const fn stop() -> Self {
        Self::plain(number::STOP)
    }
    /// `SETO`.
    pub const fn seto() -> Self {
        Self::plain(number::SETO)
    }
    /// `SETA` (> 0 acceleration, < 0 deceleration), mm/s².
    pub const fn seta(mm_s2: i32) -> Self {
        Self::int(number::SETA, mm_s2)
    }
    /// `SETV`, mm/s.
    pub const fn setv(mm_s: i32) -> Self {
        Self::int(number::SETV, mm_s)
    }
    /// `SETRV`, deg/s.
    pub const fn setrv(deg_s: i32) -> Self {
        Self::int(number::SETRV, deg_s)
    }
    /// `SETRA` (> 0 acceleration, < 0 deceleration), deg/s².
    pub const fn setra(deg_s2: i32) -> Self {
        Self::int(number::SETRA, deg_s2)
    }
    /// `MOVE mm`.
    pub const fn move_by(mm: i32) -> Self {
        Self::int(number::MOVE, mm)
    }
    /// `CONFIG 1`.
    pub const fn config() -> Self {
        Self::int(number::CONFIG, 1)
    }
    /// `SONAR 1/0`.
    pub const fn sonar(on: bool) -> Self {
        Self::int(number::SONAR, on as i32)
    }
    /// `HOSTBAUD code` (0=9600 … 4=115200).
    pub const fn hostbaud(code: i32) -> Self {
        Self::int(number::HOSTBAUD, code)
    }
    /// `SAY` with raw tune bytes.
    pub fn say(bytes: &[u8]) -> Self {
        Self {
            number: number::SAY,
            arg: Arg::Str(bytes.to_vec()),
        }
    }

    /// The integer argument, if any.
    pub fn int_arg(&self) -> Option<i32> {
        match self.arg {
            Arg::Int(v) => Some(v),
            _ => None,
        }
    }

    /// For `VEL2`: the (left, right) wheel speeds in Vel2Divisor units.
    pub fn vel2_wheels(&self) -> Option<(i8, i8)> {
        if self.number != number::VEL2 {
            return None;
        }
        let bits = self.int_arg()? as i16 as u16;
        Some(((bits >> 8) as u8 as i8, bits as u8 as i8))
    }

    /// The packet of this command.
    pub fn packet(&self) -> Result<Packet, ArcosError> {
        let mut data = Vec::new();
        match &self.arg {
            Arg::None => {}
            Arg::Int(v) => {
                if !(-65535..=65535).contains(v) {
                    return Err(ArcosError::ArgumentOutOfRange(*v));
                }
                data.push(if *v < 0 { ARG_NEGATIVE } else { ARG_POSITIVE });
                data.extend_from_slice(&(v.unsigned_abs() as u16).to_le_bytes());
            }
            Arg::Str(s) => {
                if s.len() > MAX_COMMAND_COUNT - 5 {
                    return Err(ArcosError::PacketTooLong(s.len() + 5));
                }
                data.push(ARG_STRING);
                data.push(s.len() as u8);
                data.extend_from_slice(s);
            }
        }
        Ok(Packet::new(self.number, data))
    }

    /// The bytes on the wire.
    pub fn encode(&self) -> Result<Vec<u8>, ArcosError> {
        self.packet()?.encode()
    }

    /// Decodes a client packet (for the emulator). Unknown argument types are an error.
    pub fn decode(p: &Packet) -> Result<Command, ArcosError> {
        let arg = match p.data.as_slice() {
            [] => Arg::None,
            [ARG_POSITIVE, lo, hi, ..] => Arg::Int(i32::from(u16::from_le_bytes([*lo, *hi]))),
            [ARG_NEGATIVE, lo, hi, ..] => Arg::Int(-i32::from(u16::from_le_bytes([*lo, *hi]))),
            [ARG_STRING, len, rest @ ..] if rest.len() >= usize::from(*len) => {
                Arg::Str(rest[..usize::from(*len)].to_vec())
            }
            _ => return Err(ArcosError::Malformed("unknown command argument")),
        };
        Ok(Command {
            number: p.kind,
            arg,
        })
    }
}
