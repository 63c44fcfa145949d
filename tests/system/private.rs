//! The group keeps to itself: every shared-memory file of its domain belongs to the user who
//! started it with mode 0600 (or stricter), and no process of the group holds a network socket
//! (TCP, UDP or raw, IPv4 or IPv6); iceoryx2's event sockets are Unix-domain ones in the
//! domain's root directory, also private.

use super::support::{GroupSpec, Proc, TestDomain, start_group, wait_until};
use std::collections::BTreeSet;
use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::time::Duration;

/// Socket inodes of every IP socket on the machine (any state, listening or not).
fn inet_socket_inodes() -> BTreeSet<u64> {
    let mut inodes = BTreeSet::new();
    for table in [
        "tcp", "tcp6", "udp", "udp6", "raw", "raw6", "udplite", "udplite6",
    ] {
        let Ok(text) = std::fs::read_to_string(format!("/proc/net/{table}")) else {
            continue;
        };
        for line in text.lines().skip(1) {
            // sl local rem st tx:rx tr:when retrnsmt uid timeout inode ...
            if let Some(inode) = line.split_whitespace().nth(9).and_then(|s| s.parse().ok()) {
                inodes.insert(inode);
            }
        }
    }
    inodes
}

/// Socket inodes a process holds open.
fn socket_inodes(pid: i32) -> BTreeSet<u64> {
    let mut inodes = BTreeSet::new();
    let Ok(fds) = std::fs::read_dir(format!("/proc/{pid}/fd")) else {
        return inodes;
    };
    for fd in fds.flatten() {
        if let Ok(target) = std::fs::read_link(fd.path()) {
            let t = target.to_string_lossy();
            if let Some(n) = t.strip_prefix("socket:[").and_then(|r| r.strip_suffix(']')) {
                inodes.extend(n.parse::<u64>().ok());
            }
        }
    }
    inodes
}

#[test]
fn shared_memory_is_private_and_no_process_holds_a_network_socket() {
    let _serial = super::support::exclusive();
    let domain = TestDomain::new("priv");
    let mut group = start_group(
        &domain,
        &GroupSpec {
            rate: "2",
            ..GroupSpec::default()
        },
    );
    let mut probe = super::support::EstimateProbe::new(&domain);
    wait_until("estimates", Duration::from_secs(20), || {
        probe.poll().count >= 10
    });
    // A tool joining the running group (its own node) must not widen anything.
    let mut status = Proc::spawn(&domain, "status", "kalmap", &["status", "--json"]);
    assert!(
        status.wait(Duration::from_secs(20)).success(),
        "{}",
        status.log()
    );

    let uid = std::fs::metadata("/proc/self").expect("/proc").uid();
    let prefix = kalmap_protocol::domain::domain_prefix(&domain.name).expect("prefix");
    let mut files = 0;
    for entry in std::fs::read_dir("/dev/shm").expect("/dev/shm").flatten() {
        if !entry.file_name().to_string_lossy().starts_with(&prefix) {
            continue;
        }
        let meta = entry.metadata().expect("stat");
        let mode = meta.permissions().mode() & 0o777;
        assert_eq!(meta.uid(), uid, "{:?} owned by the user", entry.path());
        assert_eq!(mode & 0o077, 0, "{:?} has mode {mode:o}", entry.path());
        files += 1;
    }
    assert!(files > 10, "the domain's segments were found ({files})");
    let root = kalmap_protocol::domain::domain_root_path(&domain.name).expect("root");
    let mut stack = vec![root];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).expect("root dir").flatten() {
            let meta = entry.metadata().expect("stat");
            assert_eq!(meta.uid(), uid, "{:?} owned by the user", entry.path());
            if meta.is_dir() {
                stack.push(entry.path());
            } else {
                let mode = meta.permissions().mode() & 0o777;
                assert_eq!(mode & 0o077, 0, "{:?} has mode {mode:o}", entry.path());
            }
        }
    }

    let inet = inet_socket_inodes();
    for p in [&group.logger, &group.estimator, &group.sensor, &group.robot] {
        let held = socket_inodes(p.pid());
        let network: Vec<_> = held.intersection(&inet).collect();
        assert!(
            network.is_empty(),
            "{} holds IP sockets {network:?}",
            p.name
        );
    }
    eprintln!(
        "{files} shared-memory files, all 0600/0400 and the user's; no IP socket in the group"
    );
    for p in [
        &mut group.robot,
        &mut group.sensor,
        &mut group.estimator,
        &mut group.logger,
    ] {
        p.kill9();
    }
}
