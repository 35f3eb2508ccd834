//! The paper's detector, as described in Section 9, kept as the baseline that lodestar's detector
//! is measured against: a **gap** is a range jump above a threshold between consecutive beams;
//! two gaps whose points are about one landmark diameter apart are the landmark. The paper does
//! not say how the centre is obtained; the baseline reports the nearest point of the segment
//! pushed back by the radius (the naive estimate).

use crate::geometry::Reduced;
use crate::geometry::frames::Rep103Point;
use crate::laser::{SCAN_CAPACITY, Scan};

/// Settings of the gap baseline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GapBaseline {
    /// Landmark diameter, metres.
    pub diameter_m: f64,
    /// Gap threshold (range jump), metres.
    pub jump_m: f64,
    /// Accepted relative difference between the segment's span and the diameter.
    pub span_tolerance: f64,
}

impl GapBaseline {
    /// Defaults: 5 cm jumps, span within 25 % of the diameter.
    pub fn new(diameter_m: f64) -> Self {
        Self {
            diameter_m,
            jump_m: 0.05,
            span_tolerance: 0.25,
        }
    }

    /// The landmark centre (reduced space) by the paper's method: among the segments bounded by
    /// gaps on both sides (a farther beam, or invalid beams), the one whose span is closest to
    /// the diameter (within the tolerance); `None` if there is none.
    pub fn detect(&self, scan: &Scan) -> Option<Reduced> {
        let n = scan.beam_count.min(SCAN_CAPACITY);
        let mut best: Option<(f64, Reduced)> = None;
        for s in scan.sensors() {
            if !s.ok || s.first_beam >= n {
                continue;
            }
            let (first, end) = (
                s.first_beam,
                s.first_beam.saturating_add(s.beam_count).min(n),
            );
            let point = |i: usize| {
                let (r, b) = (f64::from(scan.range_m[i]), f64::from(scan.bearing_rad[i]));
                (r * b.cos(), r * b.sin(), r)
            };
            // Segments of consecutive valid beams with no jump inside.
            let mut i = first;
            while i < end {
                if !scan.valid[i] {
                    i += 1;
                    continue;
                }
                let start = i;
                let mut j = i;
                while j + 1 < end
                    && scan.valid[j + 1]
                    && (scan.range_m[j + 1] - scan.range_m[j]).abs() as f64 <= self.jump_m
                {
                    j += 1;
                }
                // Gap on each side: the neighbour is farther by a jump, or not a valid beam.
                let side_ok = |k: Option<usize>, edge: usize| match k {
                    Some(k) if k >= first && k < end && scan.valid[k] => {
                        scan.range_m[k] - scan.range_m[edge] > self.jump_m as f32
                    }
                    Some(k) if k >= first && k < end => true,
                    _ => false, // the block's end: unknown
                };
                let left = side_ok(start.checked_sub(1), start);
                let right = side_ok(Some(j + 1), j);
                if left && right {
                    let (x0, y0, _) = point(start);
                    let (x1, y1, _) = point(j);
                    let span = (x1 - x0).hypot(y1 - y0);
                    let miss = (span / self.diameter_m - 1.0).abs();
                    if miss <= self.span_tolerance && best.is_none_or(|(m, _)| miss < m) {
                        let near = (start..=j)
                            .filter(|&k| scan.valid[k])
                            .min_by(|&a, &b| scan.range_m[a].total_cmp(&scan.range_m[b]))
                            .unwrap_or(start);
                        let (r, b) = (
                            f64::from(scan.range_m[near]),
                            f64::from(scan.bearing_rad[near]),
                        );
                        let d = r + 0.5 * self.diameter_m;
                        let c = Reduced::from_rep103(Rep103Point::new(d * b.cos(), d * b.sin()));
                        best = Some((miss, c));
                    }
                }
                i = j + 1;
            }
        }
        best.map(|(_, c)| c)
    }
}
