//! Why the estimator refused an input, a part of one, or a mode request: one stable
//! snake_case name per reason and a counter per reason in every estimate.

use iceoryx2::prelude::{PlacementDefault, ZeroCopySend};
use serde::{Deserialize, Serialize};

/// Generates the reason enum and the counter struct from one table, so a reason's name, its
/// counter field and its description cannot drift apart.
macro_rules! rejections {
    ($( $(#[doc = $doc:literal])+ $variant:ident => $field:ident ),+ $(,)?) => {
        /// Why something was refused. Input reasons come first; a refused input never reaches
        /// the filter.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum Rejection {
            $( $(#[doc = $doc])+ $variant, )+
        }

        impl Rejection {
            /// Every reason, in counter order.
            pub const ALL: &'static [Rejection] = &[$(Rejection::$variant),+];

            /// The stable snake_case name (the counter's JSON key and `kalmap status` label).
            pub const fn as_str(self) -> &'static str {
                match self { $(Rejection::$variant => stringify!($field)),+ }
            }
        }

        /// How many times each [`Rejection`] happened since the estimator started. Scan
        /// observations are counted one by one; everything else per message or request.
        #[derive(
            Debug, Default, Clone, Copy, PartialEq, Eq, ZeroCopySend, PlacementDefault, Serialize,
            Deserialize,
        )]
        #[repr(C)]
        #[type_name("kalmap::RejectionCounts")]
        pub struct RejectionCounts {
            $( $(#[doc = $doc])+ pub $field: u64, )+
        }

        impl RejectionCounts {
            pub fn get(&self, reason: Rejection) -> u64 {
                match reason { $(Rejection::$variant => self.$field),+ }
            }

            fn slot(&mut self, reason: Rejection) -> &mut u64 {
                match reason { $(Rejection::$variant => &mut self.$field),+ }
            }
        }
    };
}

rejections! {
    /// A NaN or infinite number in a message.
    NonFinite => non_finite,
    /// An observation with a negative range.
    RangeNegative => range_negative,
    /// An observation with a zero range or one beyond the configured maximum.
    RangeOutOfLimits => range_out_of_limits,
    /// An observation bearing outside (−π, π].
    BearingOutOfRange => bearing_out_of_range,
    /// Stamped before an input the filter already processed (beyond the reorder window).
    StampTooOld => stamp_too_old,
    /// A `seq` that does not advance on its stream, at a stamp that does not advance either.
    DuplicateSeq => duplicate_seq,
    /// Stamped too far after every input so far (`--max-stamp-jump-s`), not confirmed by the
    /// next input.
    StampJump => stamp_jump,
    /// A control (|v| or |ω|) beyond the configured limits.
    ControlOutOfLimits => control_out_of_limits,
    /// Odometry whose motion model code is unknown or not the filter's model (unicycle).
    MotionModelMismatch => motion_model_mismatch,
    /// Known association: an observation without a landmark id.
    MissingLandmarkId => missing_landmark_id,
    /// Known association in localization: an id the fixed map does not have.
    UnknownLandmarkId => unknown_landmark_id,
    /// A scan with more observations than the configured maximum (the whole scan is refused).
    TooManyObservations => too_many_observations,
    /// A mode request with an unknown mode code.
    UnknownMode => unknown_mode,
    /// A mode request with an unknown association code.
    UnknownAssociation => unknown_association,
    /// A mode request naming a map or prior file that cannot be read.
    UnreadableFile => unreadable_file,
    /// A mode request naming a map or prior file with a malformed line.
    MalformedFile => malformed_file,
    /// A mode request whose map or prior has a covariance that is not positive semi-definite.
    NonPsdCovariance => non_psd_covariance,
    /// A mode request the filter cannot apply (no map or priors, map not applicable, …).
    ModeNotApplicable => mode_not_applicable,
}

impl RejectionCounts {
    /// Counts one more `reason`.
    pub fn add(&mut self, reason: Rejection) {
        let slot = self.slot(reason);
        *slot = slot.saturating_add(1);
    }

    /// Sum over every reason.
    pub fn total(&self) -> u64 {
        Rejection::ALL.iter().map(|r| self.get(*r)).sum()
    }

    /// `(name, count)` of the reasons that happened at least once.
    pub fn nonzero(&self) -> impl Iterator<Item = (&'static str, u64)> + '_ {
        Rejection::ALL
            .iter()
            .map(|r| (r.as_str(), self.get(*r)))
            .filter(|(_, n)| *n > 0)
    }
}

impl core::fmt::Display for Rejection {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.as_str())
    }
}

const _: () = assert!(size_of::<RejectionCounts>() == 18 * 8);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_the_json_keys_and_counts_add_up() {
        let mut c = RejectionCounts::default();
        for (k, r) in Rejection::ALL.iter().enumerate() {
            for _ in 0..=k {
                c.add(*r);
            }
        }
        let json = serde_json::to_value(c).expect("serialize");
        for (k, r) in Rejection::ALL.iter().enumerate() {
            assert_eq!(json[r.as_str()], k as u64 + 1, "{r}");
        }
        let n = Rejection::ALL.len() as u64;
        assert_eq!(c.total(), n * (n + 1) / 2);
        assert_eq!(
            json.as_object().map(|m| m.len()),
            Some(Rejection::ALL.len())
        );
    }
}
