//! Markdown tables that put our numbers beside the paper's.
//!
//! A cell that has a published counterpart is written `ours (paper)`, e.g. `0.027 (0.027)`; the
//! table's caption says so. Numbers are formatted by [`fmt_num`], the same way everywhere, so that
//! a run is byte-for-byte reproducible.

/// A markdown table with a caption.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Table {
    /// One line written in bold above the table (e.g. `Table 1 — ...`).
    pub title: String,
    /// The column headers; the first one heads the row labels.
    pub header: Vec<String>,
    /// The rows, each as long as `header`.
    pub rows: Vec<Vec<String>>,
    /// Lines written in italics under the table (model, units, frames, how to read the cells).
    pub notes: Vec<String>,
}

impl Table {
    /// An empty table with a title and its headers.
    pub fn new(title: impl Into<String>, header: &[&str]) -> Self {
        Self {
            title: title.into(),
            header: header.iter().map(|s| s.to_string()).collect(),
            rows: Vec::new(),
            notes: Vec::new(),
        }
    }

    /// Appends a row: the label, then the cells.
    pub fn row(&mut self, label: impl Into<String>, cells: Vec<String>) -> &mut Self {
        let mut r = Vec::with_capacity(cells.len() + 1);
        r.push(label.into());
        r.extend(cells);
        self.rows.push(r);
        self
    }

    /// Appends a note written under the table.
    pub fn note(&mut self, note: impl Into<String>) -> &mut Self {
        self.notes.push(note.into());
        self
    }

    /// The table as GitHub-flavoured markdown, ending with a newline.
    pub fn to_markdown(&self) -> String {
        let mut s = String::new();
        if !self.title.is_empty() {
            s.push_str(&format!("**{}**\n\n", self.title));
        }
        let line = |cells: &[String]| {
            let cells: Vec<String> = cells.iter().map(|c| escape(c)).collect();
            format!("| {} |\n", cells.join(" | "))
        };
        s.push_str(&line(&self.header));
        let sep: Vec<String> = self
            .header
            .iter()
            .enumerate()
            .map(|(i, _)| if i == 0 { "---".into() } else { "---:".into() })
            .collect();
        s.push_str(&line(&sep));
        for r in &self.rows {
            s.push_str(&line(r));
        }
        if !self.notes.is_empty() {
            s.push('\n');
            for n in &self.notes {
                s.push_str(&format!("_{n}_\n"));
            }
        }
        s
    }
}

/// Escapes the characters that would break a table cell (`|`).
fn escape(cell: &str) -> String {
    cell.replace('|', "\\|")
}

/// Formats a number with three significant digits: fixed point for magnitudes in `[1e-3, 1e4)`,
/// scientific (`3.85e-7`) otherwise, `0` for zero, `NaN`/`inf` as such.
pub fn fmt_num(x: f64) -> String {
    if x.is_nan() {
        return "NaN".into();
    }
    if x.is_infinite() {
        return if x > 0.0 { "inf".into() } else { "-inf".into() };
    }
    if x == 0.0 {
        return "0".into();
    }
    let a = x.abs();
    if (1e-3..1e4).contains(&a) {
        let digits = (2 - a.log10().floor() as i32).max(0) as usize;
        format!("{x:.digits$}")
    } else {
        let s = format!("{x:.2e}");
        // `3.85e-7`: Rust writes the exponent without a plus sign or padding already.
        s
    }
}

/// A cell `ours (paper)`; without a published value just `ours`.
pub fn cell(ours: f64, paper: Option<f64>) -> String {
    match paper {
        Some(p) => format!("{} ({})", fmt_num(ours), fmt_num(p)),
        None => fmt_num(ours),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_have_three_significant_digits() {
        assert_eq!(fmt_num(0.0), "0");
        assert_eq!(fmt_num(0.16), "0.160");
        assert_eq!(fmt_num(2.64), "2.64");
        assert_eq!(fmt_num(12.345), "12.3");
        assert_eq!(fmt_num(0.0461), "0.0461");
        assert_eq!(fmt_num(3.85e-7), "3.85e-7");
        assert_eq!(fmt_num(-2.7e-5), "-2.70e-5");
        assert_eq!(fmt_num(f64::NAN), "NaN");
        assert_eq!(fmt_num(123456.0), "1.23e5");
    }

    #[test]
    fn markdown_has_header_separator_rows_and_notes() {
        let mut t = Table::new("T", &["metric", "a", "b"]);
        t.row("x", vec![cell(0.5, Some(0.25)), cell(1.0, None)]);
        t.row("max |e|", vec![String::new(), String::new()]);
        t.note("ours (paper)");
        let md = t.to_markdown();
        assert_eq!(
            md,
            "**T**\n\n| metric | a | b |\n| --- | ---: | ---: |\n| x | 0.500 (0.250) | 1.00 |\n| max \\|e\\| |  |  |\n\n_ours (paper)_\n"
        );
    }
}
