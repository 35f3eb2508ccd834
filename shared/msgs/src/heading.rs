//! [`HeadingEstimate`]: the estimated heading θ̂.

use crate::enums::{HeadingQuality, HeadingSource, UnknownVariant};
use crate::header::Header;
use crate::sample::impl_sample;
use iceoryx2::prelude::ZeroCopySend;

/// The robot's estimated heading relative to the start.
///
/// - Service `lodestar/orientation/estimate` ([`topics::HEADING`](crate::topics::HEADING)).
/// - Publisher: role `orientation` (the estimator), one per landmark observation.
/// - Frame: REP-103 start frame: yaw counter-clockwise from the start heading, 0 at the start
///   (the paper's θ̂ − π/2; convert through [`convert`](crate::convert)). Continuous, not wrapped.
/// - Header: derived from the landmark observation that produced it.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("lodestar.HeadingEstimate.v1")]
pub struct HeadingEstimate {
    /// Common header.
    pub header: Header,
    /// Estimated yaw, counter-clockwise from the start heading, radians (not wrapped).
    pub yaw_rad: f64,
    /// The increment of this update (Δθ of the paper), radians.
    pub delta_yaw_rad: f64,
    /// Updates since the start (0 = the initial value).
    pub update_count: u32,
    /// [`HeadingSource`] as a `u8`.
    pub source: u8,
    /// [`HeadingQuality`] as a `u8`.
    pub quality: u8,
    /// Zero.
    pub reserved: [u8; 2],
}

const _: () = assert!(size_of::<HeadingEstimate>() == 176);
const _: () = assert!(align_of::<HeadingEstimate>() == 8);

impl_sample!(
    HeadingEstimate,
    "lodestar.HeadingEstimate.v1",
    HeadingEstimate {
        header: Header::ZEROED,
        yaw_rad: 0.0,
        delta_yaw_rad: 0.0,
        update_count: 0,
        source: 0,
        quality: 0,
        reserved: [0; 2],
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::mem::offset_of;

    #[test]
    fn layout_is_stable() {
        assert_eq!(offset_of!(HeadingEstimate, yaw_rad), 152);
        assert_eq!(offset_of!(HeadingEstimate, delta_yaw_rad), 160);
        assert_eq!(offset_of!(HeadingEstimate, update_count), 168);
        assert_eq!(offset_of!(HeadingEstimate, source), 172);
        assert_eq!(offset_of!(HeadingEstimate, quality), 173);
    }
}
