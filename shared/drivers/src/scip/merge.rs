//! Merging the scans of the robot's URGs into one omnidirectional sweep (SCIP2.md §11).
//!
//! The sweep is `lodestar_algo::laser::Scan` — the same fixed-capacity (2048 beams) layout that
//! the laser simulation produces and the scan process publishes — built by the same
//! `lodestar_algo::laser::Merger`, so the real sensors and the simulation share one merge:
//! REP-103 body frame, polar about the robot's centre (bearing CCW from forward, range from the
//! centre, a validity flag per beam), one block per mount in the profile's order, each block in
//! increasing bearing, overlap sectors kept.
//!
//! Sensors are identified by their **serial number** (`SERI` of `VV`), never by device order:
//! a [`SweepMerger`] is built from the profile's mounts and a `mount name → serial` assignment,
//! and every scan is placed in its mount's block by its serial. A unit that delivered nothing
//! (recovering after an unplug) gives an all-invalid block with `ok == false`.

use super::command::ScanRange;
use super::reply::Reading;
use super::session::UrgScan;
use lodestar_algo::laser::merge::SweepTiming;
use lodestar_algo::laser::{Merger, Scan};
use lodestar_algo::profile::LaserMount;
use std::time::Instant;

/// Capacity of a sweep, beams.
pub const OMNI_CAPACITY: usize = lodestar_algo::laser::SCAN_CAPACITY;

/// Errors merging scans.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MergeError {
    /// A scan's serial number is assigned to no mount.
    #[error("no mount for sensor serial {0:?}")]
    UnknownSerial(String),
    /// Two scans from the same unit, or one serial assigned twice.
    #[error("sensor serial {0:?} appears twice")]
    DuplicateSerial(String),
    /// A serial assigned to a mount name the profile does not have.
    #[error("no laser mount named {0:?} in the profile")]
    UnknownMount(String),
    /// A scan of other steps than the merger's (or with clustering).
    #[error("scan of steps {got:?}, the merger expects {want:?}")]
    RangeMismatch {
        /// The scan's request.
        got: ScanRange,
        /// The merger's.
        want: ScanRange,
    },
    /// The algorithm library's merger refused the mounts or range.
    #[error(transparent)]
    Layout(#[from] lodestar_algo::laser::merge::MergeError),
}

/// Merges up to two URG scans, identified by serial, into a [`Scan`].
#[derive(Debug, Clone)]
pub struct SweepMerger {
    serials: Vec<String>,
    range: ScanRange,
    merger: Merger,
    raw: Vec<Vec<u16>>,
}

impl SweepMerger {
    /// A merger for the profile's `mounts` (block order), with `assignment` giving each mount's
    /// serial by mount name (e.g. `[("front", "H0614967"), ("rear", "H1620274")]`); every mount
    /// must be assigned. `range` is what the sessions request (cluster 1).
    pub fn new(
        mounts: &[LaserMount],
        assignment: &[(&str, &str)],
        range: ScanRange,
    ) -> Result<Self, MergeError> {
        for (name, _) in assignment {
            if !mounts.iter().any(|m| m.name == *name) {
                return Err(MergeError::UnknownMount((*name).to_owned()));
            }
        }
        let mut serials = Vec::with_capacity(mounts.len());
        for m in mounts {
            let serial = assignment
                .iter()
                .find(|(n, _)| *n == m.name)
                .map(|(_, s)| (*s).to_owned())
                .ok_or_else(|| MergeError::UnknownMount(m.name.clone()))?;
            if serials.contains(&serial) {
                return Err(MergeError::DuplicateSerial(serial));
            }
            serials.push(serial);
        }
        if range.cluster_count() != 1 {
            return Err(MergeError::RangeMismatch {
                got: range,
                want: ScanRange {
                    cluster: 1,
                    ..range
                },
            });
        }
        let merger = Merger::new(mounts, u32::from(range.start), u32::from(range.end))?;
        let steps = range.value_count();
        Ok(Self {
            raw: vec![vec![0; steps]; serials.len()],
            serials,
            range,
            merger,
        })
    }

    /// The block index of a serial.
    pub fn index_of(&self, serial: &str) -> Option<usize> {
        self.serials.iter().position(|s| s == serial)
    }

    /// Merges the scans (any order; a missing unit's block is invalid) into `out`, stamped
    /// `stamp_s` (seconds on the caller's clock; see [`earliest_stamp`], whose time `stamp_s`
    /// must be). Each block's beam times come from its unit's step-0 stamp and scan period
    /// (SCIP2 §6, the convention of `lodestar_algo::laser::urg::step_time_s`).
    pub fn merge(
        &mut self,
        scans: &[&UrgScan],
        stamp_s: f64,
        out: &mut Scan,
    ) -> Result<(), MergeError> {
        let mut present = vec![false; self.serials.len()];
        let earliest = earliest_stamp(scans);
        let mut timing = vec![
            SweepTiming {
                step0_s: stamp_s,
                scan_rate_hz: 10.0,
            };
            self.serials.len()
        ];
        for scan in scans {
            let k = self
                .index_of(&scan.serial)
                .ok_or_else(|| MergeError::UnknownSerial(scan.serial.clone()))?;
            if present[k] {
                return Err(MergeError::DuplicateSerial(scan.serial.clone()));
            }
            if scan.range != self.range || scan.readings.len() != self.raw[k].len() {
                return Err(MergeError::RangeMismatch {
                    got: scan.range,
                    want: self.range,
                });
            }
            present[k] = true;
            let after = earliest.map_or(0.0, |e| scan.stamp.duration_since(e).as_secs_f64());
            timing[k] = SweepTiming {
                step0_s: stamp_s + after,
                scan_rate_hz: 1.0 / scan.geometry.scan_period_s,
            };
            for (dst, r) in self.raw[k].iter_mut().zip(&scan.readings) {
                *dst = match *r {
                    Reading::Range { mm } => mm.min(u32::from(u16::MAX)) as u16,
                    // Error codes stay codes; beyond DMAX stays beyond (both invalid).
                    Reading::Invalid { raw, .. } => raw.min(u32::from(u16::MAX)) as u16,
                };
            }
        }
        let raw: Vec<Option<&[u16]>> = self
            .raw
            .iter()
            .zip(&present)
            .map(|(r, &p)| p.then_some(r.as_slice()))
            .collect();
        self.merger.merge_timed(&raw, &timing, stamp_s, out);
        Ok(())
    }
}

/// The earliest step-0 stamp of the scans (the sweep's time).
pub fn earliest_stamp(scans: &[&UrgScan]) -> Option<Instant> {
    scans.iter().map(|s| s.stamp).min()
}
