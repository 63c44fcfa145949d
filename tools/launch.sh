#!/usr/bin/env bash
# Build all kalmap binaries (release) and run the launcher with the given arguments:
#   tools/launch.sh [CONFIG.toml | NAME] [--stop-after SECONDS] [--domain NAME]
# Without a config the built-in tools/launch/configs/sim.toml is used. A bare NAME is one of
# the configs in tools/launch/configs (e.g. `mrclam`: MRCLAM Dataset6 robot 1 through the
# group; its data paths are relative, run it from the repository root). `exec` hands the
# terminal's Ctrl-C directly to the launcher, which stops the children in order.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
target="${CARGO_TARGET_DIR:-$root/target}"
if [[ $# -gt 0 && "$1" != -* && "$1" != */* && "$1" != *.toml ]]; then
    named="$root/tools/launch/configs/$1.toml"
    if [[ ! -f "$named" ]]; then
        echo "launch.sh: no config named $1 in tools/launch/configs" >&2
        exit 2
    fi
    set -- "$named" "${@:2}"
fi
cargo build --quiet --release --workspace --bins --manifest-path "$root/Cargo.toml"
exec "$target/release/kalmap-launch" "$@"
