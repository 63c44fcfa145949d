//! Isolation domains: a name selects the iceoryx2 file prefix and root directory.
//!
//! Two process groups with different domains never see each other (verified pattern:
//! own `global.prefix` *and* own root path). The prefix is `<name>.`: the `.` cannot occur
//! in a domain name, so no domain's prefix is a prefix of another's and
//! [`remove_domain_files`] cannot touch a neighbour (`a.` vs `a_b.`).

use std::path::PathBuf;

use iceoryx2::config::Config;
use iceoryx2::prelude::{FileName, Node, NodeBuilder, NodeName, Path, SemanticString};

use crate::{Ipc, ProtocolError};

/// Domain used when neither `--domain` nor [`DOMAIN_ENV`] is given.
pub const DEFAULT_DOMAIN: &str = "kalmap";
/// Environment variable every binary reads for `--domain` (clap `env`).
pub const DOMAIN_ENV: &str = "KALMAP_DOMAIN";
/// Parent of all domain root directories.
pub const ROOT_BASE: &str = "/tmp/kalmap";
/// Maximum domain name length (it is part of every shm file name).
pub const MAX_DOMAIN_LEN: usize = 32;

/// Check that `name` is 1..=32 chars of `[A-Za-z0-9_-]` starting with a letter or digit.
pub fn validate_domain_name(name: &str) -> Result<(), ProtocolError> {
    let bad = |reason| ProtocolError::InvalidDomain {
        name: name.to_owned(),
        reason,
    };
    if name.is_empty() {
        return Err(bad("empty"));
    }
    if name.len() > MAX_DOMAIN_LEN {
        return Err(bad("longer than 32 characters"));
    }
    if !name.starts_with(|c: char| c.is_ascii_alphanumeric()) {
        return Err(bad("must start with a letter or digit"));
    }
    if !name
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    {
        return Err(bad("only A-Z a-z 0-9 _ - are allowed"));
    }
    Ok(())
}

/// iceoryx2 file prefix of a domain (`<name>.`).
pub fn domain_prefix(name: &str) -> Result<String, ProtocolError> {
    validate_domain_name(name)?;
    Ok(format!("{name}."))
}

/// iceoryx2 root directory of a domain (`/tmp/kalmap/<name>/`).
pub fn domain_root_path(name: &str) -> Result<PathBuf, ProtocolError> {
    validate_domain_name(name)?;
    Ok(PathBuf::from(ROOT_BASE).join(name))
}

/// A hermetic iceoryx2 config for the domain: defaults (no config file is read, so a stray
/// `config/iceoryx2.toml` cannot leak in) plus the domain's prefix and root path.
pub fn domain_config(name: &str) -> Result<Config, ProtocolError> {
    let cfg_err = |detail: String| ProtocolError::Config {
        domain: name.to_owned(),
        detail,
    };
    let prefix = domain_prefix(name)?;
    // iceoryx2 wants a trailing slash on directory paths.
    let root = format!("{}/", domain_root_path(name)?.display());
    let mut config = Config::default();
    config.global.prefix =
        FileName::new(prefix.as_bytes()).map_err(|e| cfg_err(format!("prefix: {e:?}")))?;
    config
        .global
        .set_root_path(&Path::new(root.as_bytes()).map_err(|e| cfg_err(format!("root: {e:?}")))?);
    Ok(config)
}

/// Create a node named `name` in `domain`.
///
/// Signal handling stays iceoryx2's default (`HandleTerminationRequests`): waits return
/// `Interrupt` / `TerminationRequest` and the caller leaves its loop and returns from `main`.
pub fn create_node(domain: &str, name: &str) -> Result<Node<Ipc>, ProtocolError> {
    let config = domain_config(domain)?;
    let node_err = |detail: String| ProtocolError::Node {
        name: name.to_owned(),
        detail,
    };
    let node_name = NodeName::new(name).map_err(|e| node_err(format!("{e:?}")))?;
    let node = NodeBuilder::new()
        .name(&node_name)
        .config(&config)
        .create::<Ipc>()
        .map_err(|e| node_err(format!("{e:?}")))?;
    restrict_shared_memory(domain)?;
    Ok(node)
}

/// Makes every shared-memory file of the domain private to its owner (mode 0600).
///
/// iceoryx2 creates its per-domain node counter (`…_node.<version>.global_mgmt`, 16 bytes)
/// world-writable so that other users could create nodes in the domain; a kalmap group is one
/// user's, so each process takes that away once its node exists (it only needs its own
/// access). Every other segment iceoryx2 already creates 0600 or 0400.
fn restrict_shared_memory(domain: &str) -> Result<(), ProtocolError> {
    use std::os::unix::fs::PermissionsExt;
    let prefix = domain_prefix(domain)?;
    let Ok(entries) = std::fs::read_dir("/dev/shm") else {
        return Ok(());
    };
    for entry in entries.flatten() {
        if !entry.file_name().to_string_lossy().starts_with(&prefix) {
            continue;
        }
        let Ok(meta) = entry.metadata() else { continue };
        let mode = meta.permissions().mode();
        if mode & 0o077 != 0 {
            let private = std::fs::Permissions::from_mode(mode & 0o700);
            match std::fs::set_permissions(entry.path(), private) {
                Ok(()) => {}
                // Gone meanwhile, or another user's file (opening its services fails clearly).
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::NotFound | std::io::ErrorKind::PermissionDenied
                    ) => {}
                Err(e) => return Err(e.into()),
            }
        }
    }
    Ok(())
}

/// Delete every file of a domain: `/dev/shm/<prefix>*` and the root directory.
///
/// For tests and scripts only, and only when no process of the domain runs (deleting shm
/// under live services corrupts them). Missing files are not an error.
pub fn remove_domain_files(name: &str) -> Result<(), ProtocolError> {
    let prefix = domain_prefix(name)?;
    match std::fs::read_dir("/dev/shm") {
        Ok(entries) => {
            for entry in entries.flatten() {
                if entry.file_name().to_string_lossy().starts_with(&prefix) {
                    ignore_missing(std::fs::remove_file(entry.path()))?;
                }
            }
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(e.into()),
    }
    ignore_missing(std::fs::remove_dir_all(domain_root_path(name)?))?;
    Ok(())
}

/// Whether any node of the domain is still alive (dead nodes' leftovers do not count).
pub fn domain_has_live_nodes(name: &str) -> Result<bool, ProtocolError> {
    use iceoryx2::prelude::{CallbackProgression, Node, NodeState};
    let config = domain_config(name)?;
    let mut alive = false;
    Node::<crate::Ipc>::list(&config, |state| {
        if matches!(state, NodeState::Alive(_)) {
            alive = true;
            return CallbackProgression::Stop;
        }
        CallbackProgression::Continue
    })
    .map_err(|e| ProtocolError::Config {
        domain: name.to_owned(),
        detail: format!("listing nodes: {e:?}"),
    })?;
    Ok(alive)
}

fn ignore_missing(r: std::io::Result<()>) -> Result<(), ProtocolError> {
    match r {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(e.into()),
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names() {
        for ok in ["kalmap", "t123x4", "a", "my-run_2", &"x".repeat(32)] {
            assert!(validate_domain_name(ok).is_ok(), "{ok}");
        }
        for bad in ["", "-x", "_x", "a.b", "a/b", "a b", "ü", &"x".repeat(33)] {
            assert!(validate_domain_name(bad).is_err(), "{bad}");
        }
        assert_eq!(domain_prefix("kalmap").ok().as_deref(), Some("kalmap."));
    }

    #[test]
    fn config_sets_prefix_and_root() {
        let c = domain_config("unit-dom").expect("valid domain");
        assert_eq!(c.global.prefix.to_string(), "unit-dom.");
        assert_eq!(c.global.root_path().to_string(), "/tmp/kalmap/unit-dom/");
    }
}
