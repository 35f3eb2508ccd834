//! [`HeadingEstimate`]: the estimated heading θ̂.

use crate::enums::{HeadingQuality, HeadingSource, LandmarkStatus, UnknownVariant};
use crate::header::Header;
use crate::landmark::LandmarkObservation;
use crate::sample::impl_sample;
use iceoryx2::prelude::ZeroCopySend;

/// The robot's estimated heading relative to the start.
///
/// - Service `lodestar/orientation/estimate` ([`topics::HEADING`](crate::topics::HEADING)).
/// - Publisher: role `orientation` (the estimator), one per landmark observation.
/// - Frame: REP-103 start frame: yaw counter-clockwise from the start heading, 0 at the start
///   (the paper's θ̂ − π/2; convert through [`convert`](crate::convert)). Continuous, not wrapped.
/// - Header: derived from the landmark observation that produced it.
/// - It carries that observation's reading (`landmark_*`, body frame as in
///   [`LandmarkObservation`]): the controller needs the pair
///   (reading, θ̂) of one scan, and one sample holds it whole, so no consumer has to match two
///   topics by stamp.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("lodestar.HeadingEstimate.v2")]
pub struct HeadingEstimate {
    /// Common header.
    pub header: Header,
    /// Estimated yaw, counter-clockwise from the start heading, radians (not wrapped).
    pub yaw_rad: f64,
    /// The increment of this update (Δθ of the paper), radians.
    pub delta_yaw_rad: f64,
    /// The reading this estimate derives from: landmark centre forward of the robot's centre,
    /// metres (body frame; 0 when lost).
    pub landmark_x_m: f64,
    /// The reading: landmark centre left of the robot's centre, metres (body frame; 0 when
    /// lost).
    pub landmark_y_m: f64,
    /// Updates since the start (0 = the initial value).
    pub update_count: u32,
    /// [`HeadingSource`] as a `u8`.
    pub source: u8,
    /// [`HeadingQuality`] as a `u8`.
    pub quality: u8,
    /// The reading's [`LandmarkStatus`] as a `u8`.
    pub landmark_status: u8,
    /// Zero.
    pub reserved: u8,
}

const _: () = assert!(size_of::<HeadingEstimate>() == 192);
const _: () = assert!(align_of::<HeadingEstimate>() == 8);

impl_sample!(
    HeadingEstimate,
    "lodestar.HeadingEstimate.v2",
    HeadingEstimate {
        header: Header::ZEROED,
        yaw_rad: 0.0,
        delta_yaw_rad: 0.0,
        landmark_x_m: 0.0,
        landmark_y_m: 0.0,
        update_count: 0,
        source: 0,
        quality: 0,
        landmark_status: 0,
        reserved: 0,
    }
);

impl HeadingEstimate {
    /// Where the estimate comes from.
    pub fn source(&self) -> Result<HeadingSource, UnknownVariant> {
        HeadingSource::try_from(self.source)
    }

    /// How far it can be trusted.
    pub fn quality(&self) -> Result<HeadingQuality, UnknownVariant> {
        HeadingQuality::try_from(self.quality)
    }

    /// The status of the reading this estimate derives from.
    pub fn landmark_status(&self) -> Result<LandmarkStatus, UnknownVariant> {
        LandmarkStatus::try_from(self.landmark_status)
    }

    /// Whether the reading is a usable detection (status detected, finite coordinates), as
    /// [`LandmarkObservation::is_detected`] says of the observation.
    pub fn landmark_detected(&self) -> bool {
        crate::landmark::is_detection(self.landmark_status, self.landmark_x_m, self.landmark_y_m)
    }

    /// Copies the reading (status and centre) of `obs`, the observation this estimate derives
    /// from.
    pub fn set_landmark(&mut self, obs: &LandmarkObservation) {
        self.landmark_x_m = obs.x_m;
        self.landmark_y_m = obs.y_m;
        self.landmark_status = obs.status;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::mem::offset_of;

    #[test]
    fn layout_is_stable() {
        assert_eq!(offset_of!(HeadingEstimate, yaw_rad), 152);
        assert_eq!(offset_of!(HeadingEstimate, delta_yaw_rad), 160);
        assert_eq!(offset_of!(HeadingEstimate, landmark_x_m), 168);
        assert_eq!(offset_of!(HeadingEstimate, landmark_y_m), 176);
        assert_eq!(offset_of!(HeadingEstimate, update_count), 184);
        assert_eq!(offset_of!(HeadingEstimate, source), 188);
        assert_eq!(offset_of!(HeadingEstimate, quality), 189);
        assert_eq!(offset_of!(HeadingEstimate, landmark_status), 190);
    }

    #[test]
    fn carries_the_reading_it_derives_from() {
        use crate::Sample;
        let mut obs = LandmarkObservation::ZEROED;
        obs.status = LandmarkStatus::Detected.into();
        obs.x_m = 2.0;
        obs.y_m = -0.5;
        let mut h = HeadingEstimate::ZEROED;
        assert!(!h.landmark_detected());
        assert!(h.landmark_status().is_err());
        h.set_landmark(&obs);
        assert!(h.landmark_detected());
        assert_eq!((h.landmark_x_m, h.landmark_y_m), (2.0, -0.5));
        obs.set_lost(crate::LostReason::Gated);
        h.set_landmark(&obs);
        assert_eq!(h.landmark_status(), Ok(LandmarkStatus::Lost));
        assert!(!h.landmark_detected());
        h.landmark_status = LandmarkStatus::Detected.into();
        h.landmark_x_m = f64::NAN;
        assert!(!h.landmark_detected());
    }
}
