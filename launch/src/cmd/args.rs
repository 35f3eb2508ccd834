//! Argument helpers shared by the subcommands: one style of options across the CLI.

use std::process::ExitCode;

/// Exit code for bad arguments or bad input.
pub const EXIT_USAGE: u8 = 2;

/// Prints `lodestar: error: {msg}` to stderr and returns exit code 2.
pub fn usage_error(msg: impl std::fmt::Display) -> ExitCode {
    eprintln!("lodestar: error: {msg}");
    ExitCode::from(EXIT_USAGE)
}

/// Parses a comma-separated list of exactly `N` finite numbers, e.g. `--goal 1,2,90`.
pub fn parse_floats<const N: usize>(s: &str) -> Result<[f64; N], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != N {
        return Err(format!(
            "expected {N} comma-separated numbers, got {} in {s:?}",
            parts.len()
        ));
    }
    let mut out = [0.0; N];
    for (o, p) in out.iter_mut().zip(parts) {
        let v: f64 = p
            .parse()
            .map_err(|_| format!("{p:?} is not a number (in {s:?})"))?;
        if !v.is_finite() {
            return Err(format!("{p:?} is not a finite number (in {s:?})"));
        }
        *o = v;
    }
    Ok(out)
}

/// Parses one finite number that must be > 0.
pub fn parse_positive(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a number"))?;
    if !v.is_finite() || v <= 0.0 {
        return Err(format!("{s:?} must be a finite number > 0"));
    }
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floats() {
        assert_eq!(parse_floats::<3>("1, 2,3").unwrap(), [1.0, 2.0, 3.0]);
        assert!(parse_floats::<3>("1,2").is_err());
        assert!(parse_floats::<2>("1,nan").is_err());
        assert!(parse_floats::<2>("1,x").is_err());
        assert!(parse_positive("0").is_err());
        assert!(parse_positive("inf").is_err());
        assert_eq!(parse_positive("0.5").unwrap(), 0.5);
    }
}
