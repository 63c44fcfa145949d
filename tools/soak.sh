#!/usr/bin/env bash
# The soak (issue 8): --rate max, slam mode, many landmarks, a long simulated run; checks P
# (symmetric, smallest eigenvalue >= 0) every 1000 updates, the estimator's resident memory,
# that it is never restarted, and that every seq is recorded. Not part of CI's default run.
#
#   tools/soak.sh                 # 1 hour of simulated time, 500 landmarks
#   tools/soak.sh 600 500         # 600 s simulated, 500 landmarks
#
# Builds in release first. Holds the machine-wide lock for multi-process tests while it runs.
set -euo pipefail
cd "$(dirname "$0")/.."
export KALMAP_SOAK_SIM_S="${1:-3600}"
export KALMAP_SOAK_LANDMARKS="${2:-500}"
cargo build --release --workspace --bins
cargo test --release --test system --no-run
mkdir -p runs
echo "soak: load $(uptime)"
flock /tmp/kalmap-systest.lock \
    cargo test --release --test system soak -- --ignored --nocapture 2>&1 | tee "runs/soak-$(date -u +%Y%m%d-%H%M%S).log"
