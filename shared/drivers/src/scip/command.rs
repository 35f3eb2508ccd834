//! SCIP 2.0 requests (SCIP2.md §3.1, §7): encoders for every command, and the parser the
//! emulator uses.

use super::ScipError;
use super::codec::{Encoding, Status};

/// Highest step a request may name (§6).
pub const MAX_REQUEST_STEP: u16 = 768;

/// The step range and clustering of a scan request (§7.10).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ScanRange {
    /// First step (0..=768).
    pub start: u16,
    /// Last step (start..=768).
    pub end: u16,
    /// Cluster count 0..=99 (`0` behaves as `1`).
    pub cluster: u8,
}

impl ScanRange {
    /// The full URG-04LX range, 44..=725, no clustering.
    pub const URG04LX_FULL: ScanRange = ScanRange {
        start: 44,
        end: 725,
        cluster: 1,
    };

    /// The effective cluster count (`0` → `1`).
    pub fn cluster_count(&self) -> u16 {
        u16::from(self.cluster.max(1))
    }

    /// Number of values in a reply: `ceil((end − start + 1) / c)` (§5.4); 0 if `end < start`.
    pub fn value_count(&self) -> usize {
        if self.end < self.start {
            return 0;
        }
        usize::from(self.end - self.start + 1).div_ceil(usize::from(self.cluster_count()))
    }

    /// The first step of value number `i` (the vendor library's angle convention, §6).
    pub fn first_step_of(&self, i: usize) -> u32 {
        u32::from(self.start) + i as u32 * u32::from(self.cluster_count())
    }
}

/// `TM` control codes (§7.8).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeControl {
    /// `TM0`: enter time-adjust mode.
    Enter,
    /// `TM1`: read the sensor time.
    Read,
    /// `TM2`: leave time-adjust mode.
    Leave,
}

/// A SCIP 2.0 command (§7).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    /// `SCIP2.0`: switch protocol.
    Scip20,
    /// `VV`: version.
    Version,
    /// `PP`: parameters.
    Parameters,
    /// `II`: status.
    Status,
    /// `BM`: laser on.
    LaserOn,
    /// `QT`: laser off, stop streaming.
    Quit,
    /// `RS`: reset.
    Reset,
    /// `TM0/1/2`: time synchronisation.
    Time(TimeControl),
    /// `GD` (3-character) or `GS` (2-character): one scan.
    GetScan {
        /// Steps and clustering.
        range: ScanRange,
        /// `Three` for GD, `Two` for GS.
        encoding: Encoding,
    },
    /// `MD` (3-character) or `MS` (2-character): continuous scans.
    Stream {
        /// Steps and clustering.
        range: ScanRange,
        /// `Three` for MD, `Two` for MS.
        encoding: Encoding,
        /// Scans skipped between two transmitted scans (0..=9).
        interval: u8,
        /// Number of scans (1..=99), 0 = unlimited.
        count: u8,
    },
}

/// A request: a command and an optional tag (§3.1).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Request {
    /// The command.
    pub command: Command,
    /// The tag (at most 16 characters of letters, digits, space, `.`, `_`, `+`, `@`).
    pub tag: Option<String>,
}

fn tag_char_ok(c: u8) -> bool {
    c.is_ascii_alphanumeric() || matches!(c, b' ' | b'.' | b'_' | b'+' | b'@')
}

fn push_digits(out: &mut Vec<u8>, v: u32, width: usize) {
    out.extend_from_slice(format!("{v:0width$}").as_bytes());
}

impl Command {
    /// The request line without tag or terminator.
    pub fn encode(&self) -> Result<Vec<u8>, ScipError> {
        let mut out = Vec::with_capacity(16);
        match *self {
            Command::Scip20 => out.extend_from_slice(b"SCIP2.0"),
            Command::Version => out.extend_from_slice(b"VV"),
            Command::Parameters => out.extend_from_slice(b"PP"),
            Command::Status => out.extend_from_slice(b"II"),
            Command::LaserOn => out.extend_from_slice(b"BM"),
            Command::Quit => out.extend_from_slice(b"QT"),
            Command::Reset => out.extend_from_slice(b"RS"),
            Command::Time(c) => out.extend_from_slice(match c {
                TimeControl::Enter => b"TM0",
                TimeControl::Read => b"TM1",
                TimeControl::Leave => b"TM2",
            }),
            Command::GetScan { range, encoding } => {
                out.extend_from_slice(scan_letters(b'G', encoding)?);
                push_range(&mut out, range)?;
            }
            Command::Stream {
                range,
                encoding,
                interval,
                count,
            } => {
                out.extend_from_slice(scan_letters(b'M', encoding)?);
                push_range(&mut out, range)?;
                if interval > 9 || count > 99 {
                    return Err(ScipError::InvalidRequest(
                        "scan interval must be 0..=9 and scan count 0..=99",
                    ));
                }
                push_digits(&mut out, u32::from(interval), 1);
                push_digits(&mut out, u32::from(count), 2);
            }
        }
        Ok(out)
    }

    /// Whether a reply line `echo` is this command's echo (MD/MS data frames carry the remaining
    /// scan count instead of the requested one, so only the first 13 characters are compared).
    pub fn echo_matches(&self, sent: &[u8], echo: &[u8]) -> bool {
        match self {
            Command::Stream { .. } => {
                sent.len() == echo.len()
                    && sent.len() >= 15
                    && sent[..13] == echo[..13]
                    && sent[15..] == echo[15..]
            }
            _ => sent == echo,
        }
    }
}

fn scan_letters(first: u8, enc: Encoding) -> Result<&'static [u8], ScipError> {
    Ok(match (first, enc) {
        (b'G', Encoding::Three) => b"GD",
        (b'G', Encoding::Two) => b"GS",
        (b'M', Encoding::Three) => b"MD",
        (b'M', Encoding::Two) => b"MS",
        _ => {
            return Err(ScipError::InvalidRequest(
                "scans use 2- or 3-character encoding",
            ));
        }
    })
}

fn push_range(out: &mut Vec<u8>, r: ScanRange) -> Result<(), ScipError> {
    if r.start > MAX_REQUEST_STEP || r.end > MAX_REQUEST_STEP || r.end < r.start || r.cluster > 99 {
        return Err(ScipError::InvalidRequest(
            "scan range must satisfy start <= end <= 768 and cluster <= 99",
        ));
    }
    push_digits(out, u32::from(r.start), 4);
    push_digits(out, u32::from(r.end), 4);
    push_digits(out, u32::from(r.cluster), 2);
    Ok(())
}

impl Request {
    /// A request without tag.
    pub fn new(command: Command) -> Self {
        Self { command, tag: None }
    }

    /// The request line without terminator (the sensor's echo of it).
    pub fn line(&self) -> Result<Vec<u8>, ScipError> {
        let mut out = self.command.encode()?;
        if let Some(tag) = &self.tag {
            if tag.len() > 16 || !tag.bytes().all(tag_char_ok) {
                return Err(ScipError::InvalidRequest(
                    "tag must be at most 16 letters, digits, space, '.', '_', '+', '@'",
                ));
            }
            out.push(b';');
            out.extend_from_slice(tag.as_bytes());
        }
        Ok(out)
    }

    /// The bytes to send: the request line and `LF`.
    pub fn encode(&self) -> Result<Vec<u8>, ScipError> {
        let mut out = self.line()?;
        out.push(b'\n');
        Ok(out)
    }
}

/// Why the sensor rejects a request line: the status it answers (§7, §10).
pub type Rejection = Status;

fn digits(b: &[u8]) -> Option<u32> {
    if b.is_empty() || !b.iter().all(u8::is_ascii_digit) {
        return None;
    }
    Some(b.iter().fold(0u32, |a, &d| a * 10 + u32::from(d - b'0')))
}

/// Parses a request line as a sensor does (without terminator). Errors are the status the
/// sensor answers: `0E` unknown command, `0C` missing parameters, `0G`/`0H` bad tag, `01`–`07`
/// bad scan parameters (§7.10, §7.11).
pub fn parse_request(line: &[u8]) -> Result<Request, Rejection> {
    let (body, tag) = match line.iter().position(|&b| b == b';') {
        Some(p) => (&line[..p], Some(&line[p + 1..])),
        None => (line, None),
    };
    let tag = match tag {
        None => None,
        Some(t) if t.len() > 16 => return Err(Status(*b"0G")),
        Some(t) if !t.iter().all(|&c| tag_char_ok(c)) => return Err(Status(*b"0H")),
        Some(t) => Some(String::from_utf8_lossy(t).into_owned()),
    };
    let simple = |c| {
        Ok(Request {
            command: c,
            tag: tag.clone(),
        })
    };
    match body {
        b"SCIP2.0" => return simple(Command::Scip20),
        b"VV" => return simple(Command::Version),
        b"PP" => return simple(Command::Parameters),
        b"II" => return simple(Command::Status),
        b"BM" => return simple(Command::LaserOn),
        b"QT" => return simple(Command::Quit),
        b"RS" => return simple(Command::Reset),
        b"TM0" => return simple(Command::Time(TimeControl::Enter)),
        b"TM1" => return simple(Command::Time(TimeControl::Read)),
        b"TM2" => return simple(Command::Time(TimeControl::Leave)),
        _ => {}
    }
    if body.len() < 2 {
        return Err(Status(*b"0E"));
    }
    let (name, params) = body.split_at(2);
    let (encoding, stream) = match name {
        b"GD" => (Encoding::Three, false),
        b"GS" => (Encoding::Two, false),
        b"MD" => (Encoding::Three, true),
        b"MS" => (Encoding::Two, true),
        b"TM" => return Err(Status(*b"01")),
        _ => return Err(Status(*b"0E")),
    };
    let need = if stream { 13 } else { 10 };
    if params.len() != need {
        return Err(Status(*b"0C"));
    }
    let start = digits(&params[0..4]).ok_or(Status(*b"01"))?;
    let end = digits(&params[4..8]).ok_or(Status(*b"02"))?;
    let cluster = digits(&params[8..10]).ok_or(Status(*b"03"))?;
    if end > u32::from(MAX_REQUEST_STEP) {
        return Err(Status(*b"04"));
    }
    if end < start {
        return Err(Status(*b"05"));
    }
    let range = ScanRange {
        start: start as u16,
        end: end as u16,
        cluster: cluster as u8,
    };
    let command = if stream {
        let interval = digits(&params[10..11]).ok_or(Status(*b"06"))?;
        let count = digits(&params[11..13]).ok_or(Status(*b"07"))?;
        Command::Stream {
            range,
            encoding,
            interval: interval as u8,
            count: count as u8,
        }
    } else {
        Command::GetScan { range, encoding }
    };
    Ok(Request { command, tag })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encoders() {
        let l = |c: Command| Request::new(c).encode().unwrap();
        assert_eq!(l(Command::Scip20), b"SCIP2.0\n");
        assert_eq!(l(Command::Version), b"VV\n");
        assert_eq!(l(Command::Parameters), b"PP\n");
        assert_eq!(l(Command::Status), b"II\n");
        assert_eq!(l(Command::LaserOn), b"BM\n");
        assert_eq!(l(Command::Quit), b"QT\n");
        assert_eq!(l(Command::Reset), b"RS\n");
        assert_eq!(l(Command::Time(TimeControl::Read)), b"TM1\n");
        let gd = Command::GetScan {
            range: ScanRange::URG04LX_FULL,
            encoding: Encoding::Three,
        };
        assert_eq!(l(gd), b"GD0044072501\n");
        let md = Command::Stream {
            range: ScanRange::URG04LX_FULL,
            encoding: Encoding::Three,
            interval: 0,
            count: 0,
        };
        assert_eq!(l(md), b"MD0044072501000\n");
        let tagged = Request {
            command: Command::Version,
            tag: Some("ab.1".into()),
        };
        assert_eq!(tagged.encode().unwrap(), b"VV;ab.1\n");
        assert!(
            Request {
                command: Command::Version,
                tag: Some("x".repeat(17))
            }
            .encode()
            .is_err()
        );
        let bad = Command::GetScan {
            range: ScanRange {
                start: 10,
                end: 5,
                cluster: 1,
            },
            encoding: Encoding::Three,
        };
        assert!(bad.encode().is_err());
    }

    #[test]
    fn parser_statuses() {
        assert_eq!(parse_request(b"GD0044080001"), Err(Status(*b"04")));
        assert_eq!(parse_request(b"GD0100005001"), Err(Status(*b"05")));
        assert_eq!(parse_request(b"GDx044072501"), Err(Status(*b"01")));
        assert_eq!(parse_request(b"MD004407250100"), Err(Status(*b"0C")));
        assert_eq!(parse_request(b"XX"), Err(Status(*b"0E")));
        assert_eq!(parse_request(b"VV;a!"), Err(Status(*b"0H")));
        let r = parse_request(b"MD0044072501000;t1").unwrap();
        assert_eq!(r.tag.as_deref(), Some("t1"));
        assert_eq!(Request::new(r.command).line().unwrap(), b"MD0044072501000");
    }

    #[test]
    fn value_counts() {
        assert_eq!(ScanRange::URG04LX_FULL.value_count(), 682);
        let r = ScanRange {
            start: 44,
            end: 725,
            cluster: 3,
        };
        assert_eq!(r.value_count(), 228);
        assert_eq!(r.first_step_of(1), 47);
        let r0 = ScanRange { cluster: 0, ..r };
        assert_eq!(r0.value_count(), 682);
    }
}
