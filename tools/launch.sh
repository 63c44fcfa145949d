#!/usr/bin/env bash
# Build all kalmap binaries (release) and run the launcher with the given arguments:
#   tools/launch.sh [CONFIG.toml] [--stop-after SECONDS] [--domain NAME]
# Without a config the built-in tools/launch/configs/sim.toml is used. `exec` hands the
# terminal's Ctrl-C directly to the launcher, which stops the children in order.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
target="${CARGO_TARGET_DIR:-$root/target}"
cargo build --quiet --release --workspace --bins --manifest-path "$root/Cargo.toml"
exec "$target/release/kalmap-launch" "$@"
