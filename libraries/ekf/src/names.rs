//! The command-line names of the small enums (`--mode`, `--association`, `--linearisation`,
//! `--covariance`): one table per enum gives `as_str`, `Display`, `FromStr` and `ALL`.

/// `named_values!(Type, ErrorType, "what", { Variant => "name", ... })`: `Type::ALL`,
/// `Type::as_str`, `Display` (the name), `FromStr` (the name back), and `ErrorType`, the refusal
/// of any other string, which lists the names.
macro_rules! named_values {
    ($ty:ident, $error:ident, $what:literal, { $($variant:ident => $name:literal),+ $(,)? }) => {
        impl $ty {
            pub const ALL: [$ty; [$($name),+].len()] = [$($ty::$variant),+];

            pub fn as_str(self) -> &'static str {
                match self {
                    $($ty::$variant => $name),+
                }
            }
        }

        impl std::fmt::Display for $ty {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.as_str())
            }
        }

        #[doc = concat!("A string that names no ", $what, ".")]
        #[derive(Debug, Clone, PartialEq, Eq)]
        pub struct $error(pub String);

        impl std::fmt::Display for $error {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                let names = [$($name),+];
                let (last, rest) = names.split_last().expect("at least one name");
                if rest.is_empty() {
                    write!(f, "unknown {} {:?} (expected {last})", $what, self.0)
                } else {
                    let rest = rest.join(", ");
                    write!(f, "unknown {} {:?} (expected {rest} or {last})", $what, self.0)
                }
            }
        }

        impl std::error::Error for $error {}

        impl std::str::FromStr for $ty {
            type Err = $error;
            fn from_str(s: &str) -> Result<Self, Self::Err> {
                $ty::ALL
                    .into_iter()
                    .find(|v| v.as_str() == s)
                    .ok_or_else(|| $error(s.to_string()))
            }
        }
    };
}

pub(crate) use named_values;
