//! A dataset's configuration as TOML: the documented defaults printed whole (`kalmap eval
//! --print-config`), and a file that overrides some of them (`--dataset-config FILE` on `kalmap
//! eval`, `kalmap-robot`, `kalmap-sensor` and `kalmap-estimator`). A key the file names
//! replaces that default; every key it leaves out keeps it, inside nested tables too (a file
//! with only `[filter] range_sigma_m = 0.3` keeps the update iterations and the loss). A key
//! the configuration does not have is an error, never ignored, and so is a value out of range
//! ([`CheckedConfig`]).

use super::config_check::CheckedConfig;
use kalmap_datasets::DatasetError;
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::path::Path;
use toml::{Table, Value};

/// Why a simulation refuses `--dataset-config` (its scenario file configures it).
pub const NOT_FOR_SIMULATION: &str = "--dataset-config configures a recorded dataset; a \
                                      simulation is configured by its scenario (sim:<file.toml>)";

/// `config` as a TOML document (every key, the tables after the plain values).
pub fn to_toml<T: Serialize>(config: &T) -> String {
    // Every dataset configuration is a struct of numbers, booleans, names and arrays.
    toml::to_string(config).expect("a dataset configuration serialises to TOML")
}

/// `defaults` with every key of the TOML document `text` (read from `path`) in its place.
pub fn apply<T: Serialize + DeserializeOwned + CheckedConfig>(
    defaults: &T,
    text: &str,
    path: &Path,
) -> Result<T, DatasetError> {
    let invalid = |reason: String| DatasetError::Invalid {
        path: path.to_path_buf(),
        reason,
    };
    let overrides: Table = text.parse().map_err(|e: toml::de::Error| {
        invalid(format!("not a TOML configuration: {}", e.message()))
    })?;
    let base = Table::try_from(defaults).expect("a dataset configuration is a table");
    let mut leaves = Vec::new();
    leaves_of(&base, &overrides, &mut Vec::new(), &mut leaves);
    let config: T = read(&base, &leaves).map_err(|message| {
        // Name the key: the first that fails on its own (a wrong type, an unknown name).
        let alone_fails = |leaf: &&Leaf| read::<T>(&base, std::slice::from_ref(*leaf)).is_err();
        invalid(match leaves.iter().find(alone_fails) {
            Some((key, _)) => format!("`{}`: {message}", key.join(".")),
            None => message,
        })
    })?;
    // Keys the configuration has no field for are dropped when it is read (structs that do not
    // refuse them, an optional field's value): every key of the file must survive the round
    // trip, or it was not used.
    let read_back = Table::try_from(&config).expect("a dataset configuration is a table");
    if let Some(key) = first_unused_key(&overrides, &read_back, "") {
        return Err(invalid(format!("unknown key `{key}`")));
    }
    config.check().map_err(invalid)?;
    Ok(config)
}

/// A key path and the value the file gives it.
type Leaf = (Vec<String>, Value);

/// The values of `overrides` to put into `base`: every value that is not a table within a
/// table of `base`, with its key path.
fn leaves_of(base: &Table, overrides: &Table, prefix: &mut Vec<String>, out: &mut Vec<Leaf>) {
    for (key, value) in overrides {
        prefix.push(key.clone());
        match (base.get(key), value) {
            (Some(Value::Table(inner)), Value::Table(over)) => leaves_of(inner, over, prefix, out),
            _ => out.push((prefix.clone(), value.clone())),
        }
        prefix.pop();
    }
}

/// `base` with `leaves` put in place, read as the configuration.
fn read<T: DeserializeOwned>(base: &Table, leaves: &[Leaf]) -> Result<T, String> {
    let mut merged = base.clone();
    for (key, value) in leaves {
        let Some((last, parents)) = key.split_last() else {
            continue;
        };
        let mut table = &mut merged;
        for parent in parents {
            // leaves_of only descends through tables of the base.
            let Some(Value::Table(inner)) = table.get_mut(parent) else {
                unreachable!("a leaf's parents are tables of the base");
            };
            table = inner;
        }
        table.insert(last.clone(), value.clone());
    }
    Value::Table(merged)
        .try_into()
        .map_err(|e: toml::de::Error| e.message().to_owned())
}

/// The first key path of `file` that `used` does not hold.
fn first_unused_key(file: &Table, used: &Table, prefix: &str) -> Option<String> {
    file.iter().find_map(|(key, value)| {
        let path = format!("{prefix}{key}");
        match (used.get(key), value) {
            (None, _) => Some(path),
            (Some(Value::Table(inner)), Value::Table(over)) => {
                first_unused_key(over, inner, &format!("{path}."))
            }
            _ => None,
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mrclam::MrclamConfig;
    use crate::victoria_park::VictoriaConfig;
    use kalmap_ekf::Linearisation;

    fn path() -> &'static Path {
        Path::new("my.toml")
    }

    #[test]
    fn the_printed_defaults_read_back_as_the_defaults() {
        let mrclam = MrclamConfig::default();
        assert_eq!(apply(&mrclam, &to_toml(&mrclam), path()).unwrap(), mrclam);
        let victoria = VictoriaConfig::default();
        assert_eq!(
            apply(&victoria, &to_toml(&victoria), path()).unwrap(),
            victoria
        );
        // And over other defaults: the printed file says every value.
        let mut other = mrclam;
        other.filter.range_sigma_m = 7.0;
        other.calibration.v_scale = 2.0;
        assert_eq!(apply(&other, &to_toml(&mrclam), path()).unwrap(), mrclam);
    }

    #[test]
    fn a_file_changes_only_the_keys_it_names() {
        let defaults = MrclamConfig::default();
        let text = "compressed = true\n[filter]\nrange_sigma_m = 0.3\nlinearisation = \"current\"\n\
                    [calibration]\ncontrol_delay_s = 0.1\n";
        let config = apply(&defaults, text, path()).unwrap();
        let mut expected = defaults;
        expected.compressed = true;
        expected.filter.range_sigma_m = 0.3;
        expected.filter.linearisation = Linearisation::Current;
        expected.calibration.control_delay_s = 0.1;
        assert_eq!(config, expected);
        assert_eq!(
            config.filter.bearing_sigma_rad, 0.0124,
            "a sibling key keeps its default"
        );
        assert_eq!(apply(&defaults, "", path()).unwrap(), defaults);
    }

    #[test]
    fn an_optional_key_absent_from_the_defaults_can_be_set() {
        let defaults = VictoriaConfig::default();
        assert!(defaults.association.view.is_none());
        let text = "[association.view]\nmax_range_m = 30.0\nfov_rad = 3.0\n";
        let config = apply(&defaults, text, path()).unwrap();
        let view = config.association.view.expect("the view is set");
        assert_eq!((view.max_range_m, view.fov_rad), (30.0, 3.0));
        // A key inside it that the view does not have is still refused.
        let e = apply(
            &defaults,
            "[association.view]\nmax_range_m = 30.0\nfov_rad = 3.0\nfov = 1.0\n",
            path(),
        );
        assert!(e.unwrap_err().to_string().contains("association.view.fov"));
    }

    #[test]
    fn unknown_keys_and_wrong_types_are_errors_naming_the_file_and_key() {
        let defaults = MrclamConfig::default();
        let refused = |text: &str, needle: &str| {
            let e = apply(&defaults, text, path()).expect_err(text).to_string();
            assert!(e.starts_with("my.toml: "), "{e}");
            assert!(e.contains(needle), "{text:?}: {e}");
        };
        refused("[filter]\nrange_sigma = 0.3\n", "range_sigma");
        refused("typo = 1\n", "typo");
        refused("[calibration]\nv_scale = \"fast\"\n", "v_scale");
        refused("[filter]\nlinearisation = \"sideways\"\n", "sideways");
        refused("initial_pose_sigma = [0.1, 0.1]\n", "initial_pose_sigma");
        refused("[filter\n", "not a TOML configuration");
        refused(
            "[filter]\nrange_sigma_m = -0.5\n",
            "`filter.range_sigma_m` = -0.5 must be",
        );
        refused(
            "[filter]\nrange_sigma_m = nan\n",
            "`filter.range_sigma_m` = NaN must be",
        );
        // end_s is a tuning knob of the code, not of the file.
        let e = apply(&VictoriaConfig::default(), "end_s = 100.0\n", path()).unwrap_err();
        assert!(e.to_string().contains("end_s"), "{e}");
    }

    /// Every key path of `table`, tables included.
    fn key_paths(table: &Table, prefix: &str, out: &mut Vec<String>) {
        for (key, value) in table {
            let path = format!("{prefix}{key}");
            if let Value::Table(inner) = value {
                key_paths(inner, &format!("{path}."), out);
            }
            out.push(path);
        }
    }

    fn any_value() -> impl proptest::strategy::Strategy<Value = Value> {
        use proptest::prelude::*;
        prop_oneof![
            any::<i64>().prop_map(Value::Integer),
            any::<f64>().prop_map(Value::Float),
            prop_oneof![Just(0.5), Just(1e-3), Just(3.0), Just(f64::NAN), Just(-1.0)]
                .prop_map(Value::Float),
            any::<bool>().prop_map(Value::Boolean),
            "[a-z-]{0,12}".prop_map(Value::String),
            proptest::collection::vec(any::<f64>(), 0..4)
                .prop_map(|v| Value::Array(v.into_iter().map(Value::Float).collect())),
            Just(Value::Table(Table::new())),
        ]
    }

    /// A document putting `value` at `path` (dotted) in `doc`, unless a scalar is in the way.
    fn put(doc: &mut Table, path: &str, value: Value) {
        let mut parts: Vec<&str> = path.split('.').collect();
        let Some(last) = parts.pop() else { return };
        let mut table = doc;
        for part in parts {
            let entry = table
                .entry(part.to_owned())
                .or_insert_with(|| Value::Table(Table::new()));
            let Value::Table(inner) = entry else { return };
            table = inner;
        }
        table.insert(last.to_owned(), value);
    }

    proptest::proptest! {
        /// Any document over the configuration's keys (and some it has not got), with values of
        /// any type: read without a panic, and what is accepted is in range and prints back to
        /// itself.
        #[test]
        fn any_document_is_read_or_refused_and_never_panics(
            picks in proptest::collection::vec((0usize..64, any_value()), 0..6),
            victoria in proptest::prelude::any::<bool>(),
        ) {
            fn check<T>(defaults: T, picks: &[(usize, Value)]) -> Result<(), String>
            where
                T: Serialize + DeserializeOwned + CheckedConfig + PartialEq + std::fmt::Debug,
            {
                let base = Table::try_from(&defaults).expect("a table");
                let mut keys = Vec::new();
                key_paths(&base, "", &mut keys);
                keys.extend(["typo".into(), "filter.typo".into(), "association.view.x".into()]);
                let mut doc = Table::new();
                for (k, v) in picks {
                    put(&mut doc, &keys[k % keys.len()], v.clone());
                }
                let text = toml::to_string(&doc).map_err(|e| e.to_string())?;
                if let Ok(config) = apply(&defaults, &text, path()) {
                    if config.check().is_err() {
                        return Err(format!("accepted out of range: {text}"));
                    }
                    let again = apply(&defaults, &to_toml(&config), path());
                    if again.ok().as_ref() != Some(&config) {
                        return Err(format!("does not print back: {text}"));
                    }
                }
                Ok(())
            }
            let result = if victoria {
                check(VictoriaConfig::default(), &picks)
            } else {
                check(MrclamConfig::default(), &picks)
            };
            proptest::prop_assert!(result.is_ok(), "{:?}", result);
        }
    }
}
