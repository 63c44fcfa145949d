#!/usr/bin/env bash
# Memory at scale (issue 7, target 6): robot, sensor and estimator in a domain of their own on a
# simulated world of LANDMARKS landmarks (default 2000), slam mode, --rate max, for WALL_S
# seconds of wall time (default 600). Every SAMPLE_S (default 10) + 2 seconds it samples the
# estimator's /proc status (VmRSS, VmHWM, RssAnon, RssShmem) and the domain's /dev/shm files
# (apparent size = what the segments reserve; allocated blocks = tmpfs pages written), then
# prints the figures at the start, when the map is full, and at the end, and the growth from
# map-full to the end.
#
#   tools/memory_run.sh                # 600 s, 2000 landmarks
#   tools/memory_run.sh 120 500        # 2 minutes, 500 landmarks
#
# No logger: at 2,000 landmarks every full state is 122 MiB of f64 (hundreds of MiB of JSON in
# a recording). Builds in release first (KALMAP_NO_BUILD=1 skips it; KALMAP_BIN picks the
# binaries). Holds the machine-wide lock for multi-process runs while the group runs.
set -euo pipefail
cd "$(dirname "$0")/.."
WALL_S="${1:-600}"
LANDMARKS="${2:-2000}"
SAMPLE_S="${SAMPLE_S:-10}"
BIN="${KALMAP_BIN:-${CARGO_TARGET_DIR:-target}/release}"
if [[ -z "${KALMAP_NO_BUILD:-}" ]]; then
    cargo build --release --workspace --bins
fi

DOMAIN="mem$$"
WORK="$(mktemp -d)"
PIDS=()
cleanup() {
    # Producers first, the estimator last; SIGINT, then SIGKILL after 30 s.
    for pid in "${PIDS[@]}"; do
        kill -INT "$pid" 2>/dev/null || true
        for _ in $(seq 300); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
        kill -KILL "$pid" 2>/dev/null || true
        wait "$pid" 2>/dev/null || true
    done
    PIDS=()
    rm -f /dev/shm/"$DOMAIN".*
    rm -rf "/tmp/kalmap/$DOMAIN" "$WORK"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

# A 100 m × 60 m rectangle (320 m a lap, 3 m/s), the landmarks alternating 5 m left and right
# of the path every 320/LANDMARKS m: a scan (9 m, the half plane ahead) sees about 9 m of
# them, so the map is full after one lap and the rest of the run holds all of them.
python3 - "$LANDMARKS" >"$WORK/world.toml" <<'EOF'
import sys
n = int(sys.argv[1])
corners = [(0.0, 0.0), (100.0, 0.0), (100.0, 60.0), (0.0, 60.0)]
lengths = [100.0, 60.0, 100.0, 60.0]
marks = []
for k in range(n):
    s, side = 320.0 * k / n, 0
    while s > lengths[side]:
        s -= lengths[side]
        side += 1
    (ax, ay), (bx, by) = corners[side], corners[(side + 1) % 4]
    ux, uy = (bx - ax) / lengths[side], (by - ay) / lengths[side]
    off = 5.0 if k % 2 == 0 else -5.0
    marks.append(f"[{k + 1}, {ax + ux * s - uy * off:.3f}, {ay + uy * s + ux * off:.3f}]")
print(f'''name = "memory"
control_period_s = 0.1
max_duration_s = 1000000
initial_pose = [0.0, 0.0, 0.0]

[world]
landmarks = [{", ".join(marks)}]

[path]
waypoints = [[100.0, 0.0], [100.0, 60.0], [0.0, 60.0], [0.0, 0.0]]
laps = 100000
speed_mps = 3.0

[sensor]
max_range_m = 9.0
fov_rad = 3.14159
range_sigma_m = 0.1
bearing_sigma_rad = 0.01
period_s = 0.2
clutter_per_scan = 0.0
miss_probability = 0.0
hide_ids = false''')
EOF
DATASET="sim:$WORK/world.toml"

exec 9>/tmp/kalmap-systest.lock
echo "memory_run: waiting for /tmp/kalmap-systest.lock" >&2
flock 9
LOCKED_AT=$(date +%s)
echo "memory_run: $LANDMARKS landmarks, $WALL_S s, domain $DOMAIN; load: $(uptime)"

start() { "$BIN/$1" --domain "$DOMAIN" --dataset "$DATASET" "${@:2}" >"$WORK/$1.log" 2>&1 & }
start kalmap-estimator --mode slam --stall-timeout-ms 3000
ESTIMATOR=$!
start kalmap-sensor
SENSOR=$!
sleep 1
start kalmap-robot --rate max
ROBOT=$!
PIDS=("$ROBOT" "$SENSOR" "$ESTIMATOR")

status_field() { grep "^$1:" "/proc/$ESTIMATOR/status" | awk '{print $2}'; }
shm_kib() { du -ck "$@" /dev/shm/"$DOMAIN".* 2>/dev/null | tail -1 | cut -f1; }
landmarks() {
    local n
    n=$("$BIN/kalmap" status --domain "$DOMAIN" --window-s 2 --json 2>/dev/null |
        jq -r '.estimator.landmarks // 0' 2>/dev/null) || true
    echo "${n:-0}"
}

mkdir -p runs
SAMPLES="runs/memory-$(date -u +%Y%m%d-%H%M%S).txt"
printf '%6s %9s %8s %8s %8s %8s %6s %11s %12s\n' t_s landmarks rss_mib hwm_mib anon_mib \
    shmem_mib files shm_res_mib shm_used_mib | tee "$SAMPLES"
t0=$(date +%s)
while :; do
    t=$(($(date +%s) - t0))
    if ! kill -0 "$ESTIMATOR" 2>/dev/null; then
        echo "memory_run: the estimator died:" >&2
        cat "$WORK/kalmap-estimator.log" >&2
        exit 1
    fi
    files=$(find /dev/shm -maxdepth 1 -name "$DOMAIN.*" | wc -l)
    echo "$t $(landmarks) $(status_field VmRSS) $(status_field VmHWM) $(status_field RssAnon)" \
        "$(status_field RssShmem) $files $(shm_kib --apparent-size) $(shm_kib)" |
        awk '{ printf "%6d %9d %8.1f %8.1f %8.1f %8.1f %6d %11.1f %12.1f\n",
               $1, $2, $3/1024, $4/1024, $5/1024, $6/1024, $7, $8/1024, $9/1024 }' |
        tee -a "$SAMPLES"
    ((t >= WALL_S)) && break
    sleep "$SAMPLE_S"
done
cleanup
echo "memory_run: lock held $(($(date +%s) - LOCKED_AT)) s; load: $(uptime); samples in $SAMPLES"

awk -v n="$LANDMARKS" 'NR == 1 { next }
    NR == 2 { start = $0 }
    { last = $0 }
    !full && $2 >= n { full = $0; rss_full = $3; used_full = $9 }
    full { if ($3 > rss_max) rss_max = $3; if ($9 > used_max) used_max = $9 }
    END {
        print "start:    " start
        print "map full: " (full ? full : "never (the map did not reach " n " landmarks)")
        print "end:      " last
        if (full) printf "from map-full to the end: RSS %.1f -> max %.1f MiB, shm written %.1f -> max %.1f MiB\n", rss_full, rss_max, used_full, used_max
    }' "$SAMPLES"
