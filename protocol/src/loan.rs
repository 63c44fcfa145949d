//! Loaning big messages and initialising them in place.

use core::fmt::Debug;

use iceoryx2::port::LoanError;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::{PlacementDefault, ZeroCopySend};
use iceoryx2::sample_mut::SampleMut;

use crate::Ipc;

/// Loan a sample and default-initialise it directly in shared memory.
///
/// Use this for [`crate::Estimate`] (~112 KiB) and [`crate::Scan`]: `T::default()` followed by
/// `write_payload` would build the value on the stack first. Fill the fields through
/// `sample.payload_mut()`, then `sample.send()`.
pub fn loan_default<T, H>(
    publisher: &Publisher<Ipc, T, H>,
) -> Result<SampleMut<Ipc, T, H>, LoanError>
where
    T: Debug + ZeroCopySend + PlacementDefault,
    H: Debug + ZeroCopySend + Default,
{
    let mut sample = publisher.loan_uninit()?;
    // SAFETY: `placement_default` fully initialises the pointee (the iceoryx2
    // complex_data_types pattern); the pointer comes from a valid, exclusive loan.
    unsafe {
        T::placement_default(sample.payload_mut().as_mut_ptr());
        Ok(sample.assume_init())
    }
}
