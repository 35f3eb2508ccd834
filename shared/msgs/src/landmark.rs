//! [`LandmarkObservation`]: the detector's reading of the landmark.

use crate::enums::{LandmarkStatus, LostReason, UnknownVariant};
use crate::header::Header;
use crate::sample::impl_sample;
use iceoryx2::prelude::ZeroCopySend;

/// The landmark (a cylinder) as seen in one scan: its centre in the robot frame, or why it was
/// not found.
///
/// - Service `lodestar/landmarks/detections` ([`topics::LANDMARK`](crate::topics::LANDMARK)).
/// - Publisher: role `landmarks` (the detector), one per [`Scan`](crate::Scan) (10 Hz on the
///   URG-04LX; the paper's robot ran its loop at 12.5 Hz). A lost landmark is published too.
/// - Frame: REP-103 body frame (x forward, y left, metres; bearing counter-clockwise from
///   forward). The paper's reduced space `(x, y)` is `(−y_m, x_m)` here: convert only through
///   [`convert`](crate::convert) (`LandmarkObservation::reduced`).
/// - Header: derived from the scan (`source_stamp_ns` = the scan's); `scan_seq` = its `seq`.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("lodestar.LandmarkObservation.v1")]
pub struct LandmarkObservation {
    /// Common header.
    pub header: Header,
    /// `seq` of the scan this was detected in.
    pub scan_seq: u64,
    /// Landmark centre, forward of the robot's centre, metres (body frame).
    pub x_m: f64,
    /// Landmark centre, left of the robot's centre, metres (body frame).
    pub y_m: f64,
    /// Distance from the robot's centre to the landmark centre, metres (the paper's ρ).
    pub range_m: f64,
    /// Bearing of the landmark centre, counter-clockwise from forward, radians (= −ϕ of the paper).
    pub bearing_rad: f64,
    /// Fitted landmark radius, metres.
    pub radius_m: f64,
    /// RMS distance of the fitted beams' points from the fitted circle, metres.
    pub fit_residual_m: f64,
    /// Valid beams on the landmark used by the fit.
    pub beam_count: u32,
    /// [`LandmarkStatus`] as a `u8`.
    pub status: u8,
    /// [`LostReason`] as a `u8` (`None` when detected).
    pub lost_reason: u8,
    /// Zero.
    pub reserved: [u8; 2],
}

const _: () = assert!(size_of::<LandmarkObservation>() == 216);
const _: () = assert!(align_of::<LandmarkObservation>() == 8);

/// A reading (its [`LandmarkStatus`] as a `u8`, its body-frame centre) is a usable detection:
/// status detected and finite coordinates. For the observation and the estimate that carries it.
pub(crate) fn is_detection(status: u8, x_m: f64, y_m: f64) -> bool {
    status == LandmarkStatus::Detected as u8 && x_m.is_finite() && y_m.is_finite()
}

impl_sample!(
    LandmarkObservation,
    "lodestar.LandmarkObservation.v1",
    LandmarkObservation {
        header: Header::ZEROED,
        scan_seq: 0,
        x_m: 0.0,
        y_m: 0.0,
        range_m: 0.0,
        bearing_rad: 0.0,
        radius_m: 0.0,
        fit_residual_m: 0.0,
        beam_count: 0,
        status: 0,
        lost_reason: 0,
        reserved: [0; 2],
    }
);

impl LandmarkObservation {
    /// Detected or lost.
    pub fn status(&self) -> Result<LandmarkStatus, UnknownVariant> {
        LandmarkStatus::try_from(self.status)
    }

    /// Why it was lost (`None` when detected).
    pub fn lost_reason(&self) -> Result<LostReason, UnknownVariant> {
        LostReason::try_from(self.lost_reason)
    }

    /// Whether this holds a usable detection (status detected and finite coordinates).
    pub fn is_detected(&self) -> bool {
        is_detection(self.status, self.x_m, self.y_m)
    }

    /// Marks the observation lost for `reason` (position fields zeroed).
    pub fn set_lost(&mut self, reason: LostReason) {
        self.status = LandmarkStatus::Lost.into();
        self.lost_reason = reason.into();
        self.x_m = 0.0;
        self.y_m = 0.0;
        self.range_m = 0.0;
        self.bearing_rad = 0.0;
        self.radius_m = 0.0;
        self.fit_residual_m = 0.0;
        self.beam_count = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Sample;
    use core::mem::offset_of;

    #[test]
    fn layout_is_stable() {
        assert_eq!(size_of::<LandmarkObservation>(), 216);
        assert_eq!(offset_of!(LandmarkObservation, scan_seq), 152);
        assert_eq!(offset_of!(LandmarkObservation, x_m), 160);
        assert_eq!(offset_of!(LandmarkObservation, y_m), 168);
        assert_eq!(offset_of!(LandmarkObservation, range_m), 176);
        assert_eq!(offset_of!(LandmarkObservation, bearing_rad), 184);
        assert_eq!(offset_of!(LandmarkObservation, fit_residual_m), 200);
        assert_eq!(offset_of!(LandmarkObservation, beam_count), 208);
        assert_eq!(offset_of!(LandmarkObservation, status), 212);
        assert_eq!(offset_of!(LandmarkObservation, lost_reason), 213);
    }

    #[test]
    fn lost_and_detected() {
        let mut o = LandmarkObservation::ZEROED;
        assert!(!o.is_detected());
        assert!(o.status().is_err());
        o.status = LandmarkStatus::Detected.into();
        o.lost_reason = LostReason::None.into();
        o.x_m = 2.0;
        assert!(o.is_detected());
        o.y_m = f64::NAN;
        assert!(!o.is_detected());
        o.set_lost(LostReason::Gated);
        assert_eq!(o.status(), Ok(LandmarkStatus::Lost));
        assert_eq!(o.lost_reason(), Ok(LostReason::Gated));
        assert!(!o.is_detected());
        assert_eq!(o.y_m, 0.0);
    }
}
