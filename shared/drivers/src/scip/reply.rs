//! SCIP 2.0 replies: line splitting, reply assembly with resynchronisation, and the typed
//! replies (VV, PP, II, GD/GS/MD/MS scan frames) with every checksum verified (SCIP2.md §3.2,
//! §7, §8, §12).

use super::ScipError;
use super::codec::{self, Encoding, Status};
use super::command::ScanRange;

/// Longest line the splitter accepts (a data line is 66 bytes with its `LF`; echoes with tags
/// are under 40). Longer runs without `LF` are garbage.
pub const MAX_LINE: usize = 256;

/// Most lines in one reply (a full-range 3-character scan has 35).
pub const MAX_REPLY_LINES: usize = 64;

/// Splits a byte stream into lines (without `LF`; a trailing `CR` is dropped).
#[derive(Debug, Default)]
pub struct LineSplitter {
    buf: Vec<u8>,
    discarding: bool,
}

impl LineSplitter {
    /// An empty splitter.
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends received bytes.
    pub fn push(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
    }

    /// Bytes buffered without a complete line.
    pub fn pending(&self) -> usize {
        self.buf.len()
    }

    /// Drops everything buffered.
    pub fn clear(&mut self) {
        self.buf.clear();
        self.discarding = false;
    }

    /// The next complete line, or `Err(LineTooLong)` once for a run of more than [`MAX_LINE`]
    /// bytes without `LF` (those bytes are dropped up to the next `LF`).
    pub fn next_line(&mut self) -> Option<Result<Vec<u8>, ScipError>> {
        loop {
            match self.buf.iter().position(|&b| b == b'\n') {
                Some(p) => {
                    let mut line: Vec<u8> = self.buf.drain(..=p).collect();
                    line.pop();
                    if self.discarding {
                        self.discarding = false;
                        continue;
                    }
                    if line.len() > MAX_LINE {
                        return Some(Err(ScipError::LineTooLong));
                    }
                    if line.last() == Some(&b'\r') {
                        line.pop();
                    }
                    return Some(Ok(line));
                }
                None => {
                    if self.buf.len() > MAX_LINE {
                        self.buf.clear();
                        if !self.discarding {
                            self.discarding = true;
                            return Some(Err(ScipError::LineTooLong));
                        }
                    }
                    return None;
                }
            }
        }
    }
}

/// A complete reply: the echo line, the status line, the body lines (without the final empty
/// line).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawReply {
    /// The echo of the request (without terminator).
    pub echo: Vec<u8>,
    /// The status line (status characters and sum; one character for the SCIP 1.1 answer).
    pub status_line: Vec<u8>,
    /// The lines after the status line.
    pub body: Vec<Vec<u8>>,
}

/// Collects lines into replies. Lines are ignored until one is accepted as the echo of the
/// expected request; then lines are collected up to the empty line. A new echo in the middle
/// restarts the reply (resynchronisation after a truncated reply).
#[derive(Debug, Default)]
pub struct ReplyAssembler {
    lines: Vec<Vec<u8>>,
    skipped: u64,
}

impl ReplyAssembler {
    /// An empty assembler.
    pub fn new() -> Self {
        Self::default()
    }

    /// Lines dropped so far while looking for an echo (garbage, other replies).
    pub fn skipped_lines(&self) -> u64 {
        self.skipped
    }

    /// Forgets a partial reply.
    pub fn reset(&mut self) {
        self.lines.clear();
    }

    /// Feeds one line. Returns a reply when the empty line ends it; `Err` for a reply that
    /// cannot be a reply (too many lines, no status line).
    pub fn push_line(
        &mut self,
        line: Vec<u8>,
        is_echo: impl Fn(&[u8]) -> bool,
    ) -> Option<Result<RawReply, ScipError>> {
        if is_echo(&line) {
            if !self.lines.is_empty() {
                self.skipped += self.lines.len() as u64;
            }
            self.lines.clear();
            self.lines.push(line);
            return None;
        }
        if self.lines.is_empty() {
            self.skipped += 1;
            return None;
        }
        if line.is_empty() {
            let mut lines = std::mem::take(&mut self.lines).into_iter();
            let echo = lines.next().unwrap_or_default();
            let Some(status_line) = lines.next() else {
                return Some(Err(ScipError::Malformed("reply without a status line")));
            };
            return Some(Ok(RawReply {
                echo,
                status_line,
                body: lines.collect(),
            }));
        }
        if self.lines.len() >= MAX_REPLY_LINES {
            self.lines.clear();
            return Some(Err(ScipError::Malformed("reply has too many lines")));
        }
        self.lines.push(line);
        None
    }
}

impl RawReply {
    /// The reply's status (its sum verified). `one_char_ok`: accept the SCIP 1.1 one-character
    /// status (only for `SCIP2.0`).
    pub fn status(&self, one_char_ok: bool) -> Result<Status, ScipError> {
        codec::parse_status_line(&self.status_line, one_char_ok)
    }

    /// The body as `NAME:value` fields (VV, PP, II), every sum verified.
    pub fn fields(&self) -> Result<Vec<(String, String)>, ScipError> {
        self.body
            .iter()
            .map(|l| codec::parse_field_line(l))
            .collect()
    }

    /// The body as a scan frame: the timestamp line, then data lines holding exactly
    /// `range.value_count()` values.
    pub fn scan(&self, range: &ScanRange, encoding: Encoding) -> Result<ScanFrame, ScipError> {
        let status = self.status(false)?;
        let (ts, data) = self
            .body
            .split_first()
            .ok_or(ScipError::Malformed("scan reply without a timestamp"))?;
        let timestamp_ms = codec::decode_timestamp_line(ts)?;
        let values = codec::decode_data_lines(data, encoding)?;
        let want = range.value_count();
        if values.len() != want {
            return Err(ScipError::ValueCount {
                got: values.len(),
                want,
            });
        }
        Ok(ScanFrame {
            status,
            timestamp_ms,
            values,
        })
    }
}

/// The decoded body of a GD/GS/MD/MS scan reply.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ScanFrame {
    /// `00` (GD/GS) or `99` (MD/MS).
    pub status: Status,
    /// Raw 24-bit sensor time at step 0 of the scan, ms (§9).
    pub timestamp_ms: u32,
    /// The decoded values (distances in mm, or error codes below DMIN), one per cluster.
    pub values: Vec<u32>,
}

fn field<'a>(fields: &'a [(String, String)], key: &'static str) -> Result<&'a str, ScipError> {
    fields
        .iter()
        .find(|(k, _)| k == key)
        .map(|(_, v)| v.as_str())
        .ok_or(ScipError::MissingField(key))
}

fn number(fields: &[(String, String)], key: &'static str) -> Result<u32, ScipError> {
    let v = field(fields, key)?;
    // `SCAN:600` or II-style `Initial(600[rpm])…`: take the first run of digits.
    let digits: String = v
        .chars()
        .skip_while(|c| !c.is_ascii_digit())
        .take_while(char::is_ascii_digit)
        .collect();
    digits.parse().map_err(|_| ScipError::BadField(key))
}

/// The `VV` reply (§7.2).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct VersionInfo {
    /// `VEND`.
    pub vendor: String,
    /// `PROD`.
    pub product: String,
    /// `FIRM`.
    pub firmware: String,
    /// `PROT`, e.g. `SCIP 2.0`.
    pub protocol: String,
    /// `SERI`: unique per unit, the identity of a sensor.
    pub serial: String,
}

impl VersionInfo {
    /// From the fields of a `VV` reply.
    pub fn from_fields(f: &[(String, String)]) -> Result<Self, ScipError> {
        Ok(Self {
            vendor: field(f, "VEND")?.to_owned(),
            product: field(f, "PROD")?.to_owned(),
            firmware: field(f, "FIRM")?.to_owned(),
            protocol: field(f, "PROT")?.to_owned(),
            serial: field(f, "SERI")?.to_owned(),
        })
    }

    /// The fields in the sensor's order (for the emulator).
    pub fn to_fields(&self) -> Vec<(&'static str, String)> {
        vec![
            ("VEND", self.vendor.clone()),
            ("PROD", self.product.clone()),
            ("FIRM", self.firmware.clone()),
            ("PROT", self.protocol.clone()),
            ("SERI", self.serial.clone()),
        ]
    }
}

/// The `PP` reply (§6, §7.3).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SensorParams {
    /// `MODL`.
    pub model: String,
    /// `DMIN`: smallest valid distance, mm (smaller values are error codes).
    pub dmin_mm: u32,
    /// `DMAX`: largest distance, mm.
    pub dmax_mm: u32,
    /// `ARES`: steps per full turn.
    pub ares: u32,
    /// `AMIN`: first measurable step.
    pub amin: u32,
    /// `AMAX`: last measurable step.
    pub amax: u32,
    /// `AFRT`: the step on the sensor's front axis.
    pub afrt: u32,
    /// `SCAN`: motor speed, rpm.
    pub scan_rpm: u32,
}

impl SensorParams {
    /// The URG-04LX values (G4).
    pub fn urg04lx() -> Self {
        Self {
            model: "URG-04LX(Hokuyo Automatic Co.,Ltd.)".into(),
            dmin_mm: 20,
            dmax_mm: 5600,
            ares: 1024,
            amin: 44,
            amax: 725,
            afrt: 384,
            scan_rpm: 600,
        }
    }

    /// From the fields of a `PP` reply; ARES and SCAN must be non-zero, AMIN ≤ AFRT ≤ AMAX.
    pub fn from_fields(f: &[(String, String)]) -> Result<Self, ScipError> {
        let p = Self {
            model: field(f, "MODL")?.to_owned(),
            dmin_mm: number(f, "DMIN")?,
            dmax_mm: number(f, "DMAX")?,
            ares: number(f, "ARES")?,
            amin: number(f, "AMIN")?,
            amax: number(f, "AMAX")?,
            afrt: number(f, "AFRT")?,
            scan_rpm: number(f, "SCAN")?,
        };
        if p.ares == 0
            || p.scan_rpm == 0
            || p.amin > p.amax
            || p.amax > u32::from(super::command::MAX_REQUEST_STEP)
        {
            return Err(ScipError::BadField("ARES/SCAN/AMIN/AMAX"));
        }
        Ok(p)
    }

    /// The fields in the sensor's order (for the emulator).
    pub fn to_fields(&self) -> Vec<(&'static str, String)> {
        vec![
            ("MODL", self.model.clone()),
            ("DMIN", self.dmin_mm.to_string()),
            ("DMAX", self.dmax_mm.to_string()),
            ("ARES", self.ares.to_string()),
            ("AMIN", self.amin.to_string()),
            ("AMAX", self.amax.to_string()),
            ("AFRT", self.afrt.to_string()),
            ("SCAN", self.scan_rpm.to_string()),
        ]
    }

    /// The full measurable range, no clustering.
    pub fn full_range(&self) -> ScanRange {
        ScanRange {
            start: self.amin as u16,
            end: self.amax as u16,
            cluster: 1,
        }
    }

    /// Angle of a step in the sensor frame (§6): `(step − AFRT) × 2π / ARES`, radians,
    /// counter-clockwise positive seen from above, 0 on the sensor's front axis.
    pub fn step_angle_rad(&self, step: u32) -> f64 {
        (f64::from(step) - f64::from(self.afrt)) * std::f64::consts::TAU / f64::from(self.ares)
    }

    /// One revolution, seconds (`60 / SCAN`).
    pub fn scan_period_s(&self) -> f64 {
        60.0 / f64::from(self.scan_rpm)
    }

    /// Classifies a decoded value (§8).
    pub fn reading(&self, raw: u32) -> Reading {
        Reading::classify(raw, self.dmin_mm, self.dmax_mm)
    }
}

/// Why a beam carries no distance (§8; URG-04LX error-code table).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum InvalidReason {
    /// Code 0: no return (object possibly at 22 m).
    NoReturn = 0,
    /// Codes 1, 2: low intensity of the reflected light.
    LowIntensity = 1,
    /// Code 7: errors on the preceding and succeeding steps.
    NeighbourErrors = 2,
    /// Code 8: intensity difference of two waves.
    IntensityDifference = 3,
    /// Code 9: the same step had an error in the last two scans.
    RepeatedError = 4,
    /// Code 18: strongly reflective object.
    StrongReflection = 5,
    /// Code 19: non-measurable step.
    NonMeasurable = 6,
    /// Codes 3–6, 10–17: other errors.
    Other = 7,
    /// A value above DMAX.
    BeyondMax = 8,
}

impl InvalidReason {
    /// The reason for an error code (a value below DMIN).
    pub fn from_code(code: u32) -> Self {
        match code {
            0 => Self::NoReturn,
            1 | 2 => Self::LowIntensity,
            7 => Self::NeighbourErrors,
            8 => Self::IntensityDifference,
            9 => Self::RepeatedError,
            18 => Self::StrongReflection,
            19 => Self::NonMeasurable,
            _ => Self::Other,
        }
    }
}

/// One decoded beam value (§8).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reading {
    /// A distance in DMIN..=DMAX, mm.
    Range {
        /// Millimetres.
        mm: u32,
    },
    /// No distance.
    Invalid {
        /// The decoded value (the error code, or the distance above DMAX).
        raw: u32,
        /// Why.
        reason: InvalidReason,
    },
}

impl Reading {
    /// Classifies a decoded value: `< dmin` is an error code, `> dmax` out of range.
    pub fn classify(raw: u32, dmin_mm: u32, dmax_mm: u32) -> Self {
        if raw < dmin_mm {
            Reading::Invalid {
                raw,
                reason: InvalidReason::from_code(raw),
            }
        } else if raw > dmax_mm {
            Reading::Invalid {
                raw,
                reason: InvalidReason::BeyondMax,
            }
        } else {
            Reading::Range { mm: raw }
        }
    }

    /// The distance in metres, if valid.
    pub fn range_m(&self) -> Option<f64> {
        match *self {
            Reading::Range { mm } => Some(f64::from(mm) / 1000.0),
            Reading::Invalid { .. } => None,
        }
    }
}
