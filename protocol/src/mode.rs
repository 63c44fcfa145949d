//! Enumerations that travel as `u32` on the wire, with string forms for command lines.

use core::fmt;
use core::str::FromStr;

use crate::ProtocolError;

/// Estimator operating mode (`Estimate::mode`, `StateHeader::mode`, `ModeRequest::mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum EstimatorMode {
    /// Known map, estimate the pose only.
    Localization = 0,
    /// Full EKF-SLAM from an empty map.
    Slam = 1,
    /// SLAM seeded with a prior map.
    PriorSlam = 2,
}

/// Data association used by the estimator (`ModeRequest::association`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum Association {
    /// Keep whatever association is currently active (requests only).
    Keep = 0,
    /// Landmark ids from the sensor are trusted.
    Known = 1,
    /// Individual-compatibility nearest neighbour.
    NearestNeighbor = 2,
    /// Joint compatibility branch and bound.
    Jcbb = 3,
}

/// The kind of control an `Odometry` message carries (`Odometry::model`): which fields hold it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum ControlKind {
    /// `v_mps` + `omega_radps`.
    Unicycle = 0,
    /// `v_mps` + `steer_rad` (front-wheel steering angle).
    Ackermann = 1,
}

/// Generates `u32` conversions, `FromStr` and `Display` from one name table, so the wire
/// value, the CLI spelling and the error message cannot drift apart.
macro_rules! wire_enum {
    ($ty:ident, $what:literal, $expected:literal, { $($variant:ident = $text:literal),+ $(,)? }) => {
        impl $ty {
            /// All values in wire order.
            pub const ALL: &'static [$ty] = &[$($ty::$variant),+];

            /// The value stored in messages.
            pub const fn as_u32(self) -> u32 {
                self as u32
            }

            /// The command-line / JSON spelling.
            pub const fn as_str(self) -> &'static str {
                match self { $($ty::$variant => $text),+ }
            }
        }

        impl From<$ty> for u32 {
            fn from(v: $ty) -> u32 {
                v as u32
            }
        }

        impl TryFrom<u32> for $ty {
            type Error = ProtocolError;
            fn try_from(value: u32) -> Result<Self, Self::Error> {
                $ty::ALL
                    .iter()
                    .copied()
                    .find(|v| *v as u32 == value)
                    .ok_or(ProtocolError::InvalidWireValue { what: $what, value })
            }
        }

        impl FromStr for $ty {
            type Err = ProtocolError;
            fn from_str(s: &str) -> Result<Self, Self::Err> {
                $ty::ALL
                    .iter()
                    .copied()
                    .find(|v| v.as_str().eq_ignore_ascii_case(s.trim()))
                    .ok_or_else(|| ProtocolError::UnknownValue {
                        what: $what,
                        value: s.to_owned(),
                        expected: $expected,
                    })
            }
        }

        impl fmt::Display for $ty {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.as_str())
            }
        }
    };
}

wire_enum!(EstimatorMode, "mode", "localization, slam, prior-slam", {
    Localization = "localization",
    Slam = "slam",
    PriorSlam = "prior-slam",
});

wire_enum!(Association, "association", "keep, known, nn, jcbb", {
    Keep = "keep",
    Known = "known",
    NearestNeighbor = "nn",
    Jcbb = "jcbb",
});

wire_enum!(ControlKind, "motion model", "unicycle, ackermann", {
    Unicycle = "unicycle",
    Ackermann = "ackermann",
});

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mode_parses_and_displays() {
        for m in EstimatorMode::ALL {
            assert_eq!(m.to_string().parse::<EstimatorMode>().ok(), Some(*m));
            assert_eq!(EstimatorMode::try_from(m.as_u32()).ok(), Some(*m));
        }
        assert_eq!(
            "prior-slam".parse::<EstimatorMode>().ok(),
            Some(EstimatorMode::PriorSlam)
        );
        assert_eq!(
            " SLAM ".parse::<EstimatorMode>().ok(),
            Some(EstimatorMode::Slam)
        );
        assert_eq!(EstimatorMode::Localization.as_u32(), 0);
        assert_eq!(EstimatorMode::Slam.as_u32(), 1);
        assert_eq!(EstimatorMode::PriorSlam.as_u32(), 2);
        assert!("mapping".parse::<EstimatorMode>().is_err());
        assert!(EstimatorMode::try_from(3).is_err());
    }

    #[test]
    fn association_parses() {
        assert_eq!(
            "nn".parse::<Association>().ok(),
            Some(Association::NearestNeighbor)
        );
        assert_eq!("jcbb".parse::<Association>().ok(), Some(Association::Jcbb));
        assert_eq!(Association::Keep.as_u32(), 0);
        assert_eq!(Association::Jcbb.as_u32(), 3);
        let err = "foo".parse::<Association>().err().map(|e| e.to_string());
        assert!(err.is_some_and(|e| e.contains("keep, known, nn, jcbb")));
    }

    #[test]
    fn control_kind_values() {
        assert_eq!(ControlKind::try_from(1).ok(), Some(ControlKind::Ackermann));
        assert_eq!(
            "unicycle".parse::<ControlKind>().ok(),
            Some(ControlKind::Unicycle)
        );
    }
}
