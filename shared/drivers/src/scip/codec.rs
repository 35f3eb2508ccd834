//! SCIP 2.0 byte-level codec: the checksum, the 2/3/4-character encodings, the 64-character data
//! blocks, request encoders and parsers, and the reply parsers (SCIP2.md §3–§5, §7, §10).
//!
//! Everything here is pure (bytes in, values out) so that the golden vectors and the emulator
//! drive the same code.

use super::ScipError;

/// Largest number of data characters on one data line (§5.4).
pub const DATA_LINE_CHARS: usize = 64;

/// The SCIP checksum ("sum") of a line's payload (§4): `(Σ bytes AND 0x3F) + 0x30`.
pub fn sum(payload: &[u8]) -> u8 {
    let total = payload
        .iter()
        .fold(0u32, |a, &b| a.wrapping_add(u32::from(b)));
    (total & 0x3F) as u8 + 0x30
}

/// Character width of an encoded value (§5).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Encoding {
    /// 2 characters, 12 bits, max 4095 (GS/MS distances).
    Two,
    /// 3 characters, 18 bits, max 262143 (GD/MD distances).
    Three,
    /// 4 characters, 24 bits (timestamps).
    Four,
}

impl Encoding {
    /// Number of characters per value.
    pub const fn width(self) -> usize {
        match self {
            Encoding::Two => 2,
            Encoding::Three => 3,
            Encoding::Four => 4,
        }
    }

    /// Largest value that fits.
    pub const fn max_value(self) -> u32 {
        (1u32 << (6 * self.width() as u32)) - 1
    }
}

/// Appends `value` encoded with `enc` (big-endian 6-bit groups + 0x30).
///
/// Values larger than [`Encoding::max_value`] are an error.
pub fn encode_value(value: u32, enc: Encoding, out: &mut Vec<u8>) -> Result<(), ScipError> {
    if value > enc.max_value() {
        return Err(ScipError::ValueTooLarge {
            value,
            width: enc.width(),
        });
    }
    for k in (0..enc.width()).rev() {
        out.push(((value >> (6 * k)) & 0x3F) as u8 + 0x30);
    }
    Ok(())
}

/// Decodes one value from its characters (any width 1..=4). Characters outside `0x30..=0x6F`
/// are an error.
pub fn decode_value(chars: &[u8]) -> Result<u32, ScipError> {
    if chars.is_empty() || chars.len() > 4 {
        return Err(ScipError::Malformed("encoded value of bad width"));
    }
    let mut v = 0u32;
    for &c in chars {
        if !(0x30..=0x6F).contains(&c) {
            return Err(ScipError::BadCharacter(c));
        }
        v = (v << 6) | u32::from(c - 0x30);
    }
    Ok(v)
}

/// Encodes values into data lines: concatenated, cut into lines of 64 characters, each with its
/// sum and `LF` (§5.4). The empty end-of-reply line is not included.
pub fn encode_data_block(values: &[u32], enc: Encoding) -> Result<Vec<u8>, ScipError> {
    let mut chars = Vec::with_capacity(values.len() * enc.width());
    for &v in values {
        encode_value(v, enc, &mut chars)?;
    }
    let mut out = Vec::with_capacity(chars.len() + 2 * chars.len().div_ceil(DATA_LINE_CHARS));
    for line in chars.chunks(DATA_LINE_CHARS) {
        out.extend_from_slice(line);
        out.push(sum(line));
        out.push(b'\n');
    }
    Ok(out)
}

/// Decodes data lines (each: up to 64 data characters then its sum; no `LF`): every sum is
/// verified, the sums stripped, the characters concatenated and then decoded in groups of
/// `enc.width()` (a value may straddle two lines).
pub fn decode_data_lines<L: AsRef<[u8]>>(
    lines: &[L],
    enc: Encoding,
) -> Result<Vec<u32>, ScipError> {
    let mut chars = Vec::with_capacity(lines.len() * DATA_LINE_CHARS);
    for (i, line) in lines.iter().enumerate() {
        let line = line.as_ref();
        if line.len() < 2 || line.len() > DATA_LINE_CHARS + 1 {
            return Err(ScipError::Malformed("data line of bad length"));
        }
        let (data, s) = line.split_at(line.len() - 1);
        let want = sum(data);
        if s[0] != want {
            return Err(ScipError::Checksum {
                line: i,
                got: s[0],
                want,
            });
        }
        chars.extend_from_slice(data);
    }
    if chars.len() % enc.width() != 0 {
        return Err(ScipError::Malformed(
            "data characters not a multiple of the value width",
        ));
    }
    chars.chunks(enc.width()).map(decode_value).collect()
}

/// Checks a 4-character timestamp line (`tttt` + sum) and returns the raw 24-bit sensor time, ms.
pub fn decode_timestamp_line(line: &[u8]) -> Result<u32, ScipError> {
    if line.len() != 5 {
        return Err(ScipError::Malformed(
            "timestamp line is not 4 characters + sum",
        ));
    }
    let want = sum(&line[..4]);
    if line[4] != want {
        return Err(ScipError::Checksum {
            line: 0,
            got: line[4],
            want,
        });
    }
    decode_value(&line[..4])
}

/// A two-character status of a reply (§10): `00` accepted, `99` scan data, others errors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Status(pub [u8; 2]);

impl Status {
    /// `00`.
    pub const OK: Status = Status(*b"00");
    /// `99`: the frame carries scan data (MD/MS).
    pub const SCAN_DATA: Status = Status(*b"99");
    /// `0E`: undefined command (2); also the reply to `SCIP2.0` when already in 2.0.
    pub const UNDEFINED: Status = Status(*b"0E");
    /// `02` from `BM`: laser already on.
    pub const ALREADY: Status = Status(*b"02");
    /// `10` from GD/GS: laser is off.
    pub const LASER_OFF: Status = Status(*b"10");

    /// The status as text (two ASCII characters, or `?` for non-ASCII bytes).
    pub fn as_str(&self) -> String {
        self.0
            .iter()
            .map(|&b| if b.is_ascii_graphic() { b as char } else { '?' })
            .collect()
    }

    /// The status line bytes: two characters, their sum, `LF`.
    pub fn line(&self) -> [u8; 4] {
        [self.0[0], self.0[1], sum(&self.0), b'\n']
    }

    /// A short description (§10).
    pub fn describe(&self) -> &'static str {
        match &self.0 {
            b"00" => "accepted",
            b"99" => "scan data",
            b"98" => "resumed after confirming normal laser operation",
            b"0A" => "unable to create transmission data",
            b"0B" => "buffer shortage or command already being processed",
            b"0C" | b"0F" => "insufficient parameters",
            b"0D" | b"0E" => "undefined command",
            b"0G" => "tag longer than 16 characters",
            b"0H" => "tag has invalid characters",
            b"0I" => "sensor in firmware-update mode",
            b"10" => "laser is off",
            [b'0', b'1'..=b'7'] => "parameter error",
            [b'2'..=b'4', b'0'..=b'9'] => "processing stopped to verify an error",
            [b'5'..=b'9', b'0'..=b'9'] => "hardware trouble",
            _ => "unknown status",
        }
    }
}

impl std::fmt::Display for Status {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} ({})", self.as_str(), self.describe())
    }
}

/// Parses a status line (two characters + sum; without `LF`). `one_char_ok` accepts the SCIP 1.1
/// style one-character status (`0`) that answers `SCIP2.0` on a sensor switching from 1.1 (§2):
/// `0` is returned as [`Status::OK`], another character `c` as `Status([b'1', c])`.
pub fn parse_status_line(line: &[u8], one_char_ok: bool) -> Result<Status, ScipError> {
    match line.len() {
        1 if one_char_ok => {
            if line[0] == b'0' {
                Ok(Status::OK)
            } else {
                Ok(Status([b'1', line[0]]))
            }
        }
        3 => {
            let want = sum(&line[..2]);
            if line[2] != want {
                return Err(ScipError::Checksum {
                    line: 0,
                    got: line[2],
                    want,
                });
            }
            Ok(Status([line[0], line[1]]))
        }
        _ => Err(ScipError::Malformed("status line of bad length")),
    }
}

/// Parses a `NAME:value;sum` field line of VV/PP/II (§4, §7.2–7.4). The sum is accepted if it
/// matches the text before the `;` or the text including it (vendor library tolerance).
pub fn parse_field_line(line: &[u8]) -> Result<(String, String), ScipError> {
    if line.len() < 4 || line[line.len() - 2] != b';' {
        return Err(ScipError::Malformed("field line without ';sum'"));
    }
    let payload = &line[..line.len() - 2];
    let got = line[line.len() - 1];
    let want = sum(payload);
    if got != want && got != sum(&line[..line.len() - 1]) {
        return Err(ScipError::Checksum { line: 0, got, want });
    }
    let colon = payload
        .iter()
        .position(|&b| b == b':')
        .ok_or(ScipError::Malformed("field line without ':'"))?;
    let text = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
    Ok((text(&payload[..colon]), text(&payload[colon + 1..])))
}

/// Encodes a field line `NAME:value;sum\n` (sum over `NAME:value`).
pub fn encode_field_line(name: &str, value: &str, out: &mut Vec<u8>) {
    let start = out.len();
    out.extend_from_slice(name.as_bytes());
    out.push(b':');
    out.extend_from_slice(value.as_bytes());
    let s = sum(&out[start..]);
    out.push(b';');
    out.push(s);
    out.push(b'\n');
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn worked_sums() {
        assert_eq!(sum(b"00"), b'P');
        assert_eq!(sum(b"99"), b'b');
        assert_eq!(sum(b"DMIN:20"), b'4');
        let table = [
            ("00", 'P'),
            ("01", 'Q'),
            ("02", 'R'),
            ("03", 'S'),
            ("04", 'T'),
            ("05", 'U'),
            ("0C", 'c'),
            ("0D", 'd'),
            ("0E", 'e'),
            ("10", 'Q'),
            ("98", 'a'),
            ("99", 'b'),
        ];
        for (s, c) in table {
            assert_eq!(sum(s.as_bytes()), c as u8, "{s}");
        }
    }

    #[test]
    fn worked_encodings() {
        let enc = |v, e| {
            let mut o = Vec::new();
            encode_value(v, e, &mut o).unwrap();
            o
        };
        assert_eq!(enc(1234, Encoding::Two), b"CB");
        assert_eq!(enc(5432, Encoding::Three), b"1Dh");
        assert_eq!(enc(16_000_000, Encoding::Four), b"m2@0");
        assert_eq!(enc(1234, Encoding::Three), b"0CB");
        assert_eq!(enc(19, Encoding::Three), b"00C");
        assert_eq!(decode_value(b"m2@0").unwrap(), 16_000_000);
        assert_eq!(decode_value(b"1Dh").unwrap(), 5432);
        assert!(encode_value(4096, Encoding::Two, &mut Vec::new()).is_err());
        assert!(matches!(
            decode_value(b"0p"),
            Err(ScipError::BadCharacter(b'p'))
        ));
    }

    #[test]
    fn straddling_values_decode() {
        // 22 three-character values = 66 characters: the 22nd straddles lines 1 and 2.
        let values: Vec<u32> = (0..22).map(|i| 1000 + 37 * i).collect();
        let block = encode_data_block(&values, Encoding::Three).unwrap();
        let lines: Vec<&[u8]> = block
            .split(|&b| b == b'\n')
            .filter(|l| !l.is_empty())
            .collect();
        assert_eq!(lines.len(), 2);
        assert_eq!(lines[0].len(), 65);
        assert_eq!(decode_data_lines(&lines, Encoding::Three).unwrap(), values);
    }

    #[test]
    fn field_line_sum_tolerance() {
        assert_eq!(
            parse_field_line(b"DMIN:20;4").unwrap(),
            ("DMIN".into(), "20".into())
        );
        // Sum including the ';' is accepted too.
        let s = sum(b"DMIN:20;");
        let mut l = b"DMIN:20;".to_vec();
        l.push(s);
        assert!(parse_field_line(&l).is_ok());
        assert!(matches!(
            parse_field_line(b"DMIN:21;4"),
            Err(ScipError::Checksum { .. })
        ));
    }
}
