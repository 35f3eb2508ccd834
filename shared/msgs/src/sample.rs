//! The [`Sample`] trait shared by every lodestar sample type, and in-place loans.
//!
//! Large samples (the [`Scan`](crate::Scan) is ~18 KB) should be written straight into the
//! publisher's shared memory instead of being built on the stack and copied:
//! [`loan_zeroed`] hands out a loaned sample whose payload is already zero-filled in place,
//! [`loan_copy`] one that holds a copy of a given value (one pass over the payload, when the
//! whole sample is written anyway).

use crate::header::Header;
use core::fmt::Debug;
use core::mem::MaybeUninit;
use iceoryx2::port::LoanError;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::ZeroCopySend;
use iceoryx2::sample_mut::SampleMut;
use iceoryx2::service::Service;

pub(crate) mod sealed {
    /// Only this crate's sample types are [`Sample`](super::Sample)s.
    pub trait Sealed {}
}

/// A lodestar sample type: `#[repr(C)]`, `Copy`, made only of integers, floats and arrays of
/// them (so all-zero bytes are a valid value), starting with a [`Header`].
///
/// Sealed: implemented by this crate's types only, which is what makes [`zero_in_place`] sound.
pub trait Sample: Copy + Debug + ZeroCopySend + sealed::Sealed + 'static {
    /// The versioned iceoryx2 type name, e.g. `"lodestar.Scan.v1"` (bumped on layout change).
    const TYPE_NAME: &'static str;

    /// The all-zero value (every enum field unset, every array empty).
    const ZEROED: Self;

    /// The common header.
    fn sample_header(&self) -> &Header;

    /// The common header, mutable.
    fn sample_header_mut(&mut self) -> &mut Header;
}

/// Implements [`Sample`] for a type whose first field is `header: Header`.
macro_rules! impl_sample {
    ($ty:ty, $name:literal, $zeroed:expr) => {
        impl $crate::sample::sealed::Sealed for $ty {}
        impl $crate::sample::Sample for $ty {
            const TYPE_NAME: &'static str = $name;
            const ZEROED: Self = $zeroed;
            fn sample_header(&self) -> &$crate::Header {
                &self.header
            }
            fn sample_header_mut(&mut self) -> &mut $crate::Header {
                &mut self.header
            }
        }
        const _: () = assert!(core::mem::offset_of!($ty, header) == 0);
    };
}
pub(crate) use impl_sample;

/// Zero-fills `slot` in place (no stack temporary) and returns it initialised.
#[allow(unsafe_code)]
pub fn zero_in_place<T: Sample>(slot: &mut MaybeUninit<T>) -> &mut T {
    // SAFETY: `slot` is valid for writes of one `T`. `T: Sample` is sealed to this crate's
    // `#[repr(C)]` types, which consist only of integers, floats and arrays thereof (enums are
    // stored as `u8`), so the all-zero bit pattern is a valid `T` and the slot is initialised
    // after `write_bytes`.
    unsafe {
        slot.as_mut_ptr().write_bytes(0, 1);
        slot.assume_init_mut()
    }
}

/// Loans a sample from `publisher` with its payload zero-filled in place, ready to be filled
/// through `payload_mut()` and sent. Never builds the payload on the stack.
#[allow(unsafe_code)]
pub fn loan_zeroed<S: Service, T: Sample>(
    publisher: &Publisher<S, T, ()>,
) -> Result<SampleMut<S, T, ()>, LoanError> {
    let mut sample = publisher.loan_uninit()?;
    zero_in_place(sample.payload_mut());
    // SAFETY: `zero_in_place` fully initialised the payload (see its safety comment).
    Ok(unsafe { sample.assume_init() })
}

/// Loans a sample from `publisher` holding a copy of `value`, copied straight into the shared
/// memory (one pass, no stack temporary, no zero-fill first).
#[allow(unsafe_code)]
pub fn loan_copy<S: Service, T: Sample>(
    publisher: &Publisher<S, T, ()>,
    value: &T,
) -> Result<SampleMut<S, T, ()>, LoanError> {
    let mut sample = publisher.loan_uninit()?;
    // SAFETY: the payload slot is valid for writes of one `T` and does not overlap `value` (it
    // is freshly loaned shared memory); after the copy it holds a valid `T` (`T: Copy`).
    unsafe {
        sample
            .payload_mut()
            .as_mut_ptr()
            .copy_from_nonoverlapping(value, 1);
        Ok(sample.assume_init())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_in_place_gives_the_zeroed_value() {
        let mut slot = MaybeUninit::<crate::Scan>::uninit();
        let s = zero_in_place(&mut slot);
        assert_eq!(s.beam_count, 0);
        assert!(s.range_m.iter().all(|&r| r == 0.0));
        assert_eq!(*s, crate::Scan::ZEROED);
        let mut slot = MaybeUninit::<crate::Plan>::uninit();
        assert_eq!(*zero_in_place(&mut slot), crate::Plan::ZEROED);
    }
}
