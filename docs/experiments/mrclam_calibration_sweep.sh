#!/bin/bash
# Dataset N, every robot, one mode, with the MRCLAM calibration pushed 20 % off (speed, turn rate)
# and the two delays moved, the online odometry scales on or off. Run from the repository root
# after `cargo build --release -p kalmap-cli`:
#   docs/experiments/mrclam_calibration_sweep.sh 6 slam false
# Each cell: position RMSE / aligned landmark RMSE / time lost / recoveries.
DS=$1; MODE=$2; ON=$3; shift 3
here=$(dirname "$0"); tmp=$(mktemp -d)
for case in base "v_scale=0.744" "v_scale=1.116" "w_scale=0.776" "w_scale=1.164" "control_delay_s=0.0" "control_delay_s=0.4" "measurement_delay_s=0.25"; do
  f=$tmp/$case.toml
  printf "[calibration]\n" > $f
  [ "$case" != base ] && echo "$case" >> $f
  printf "[odometry_scale]\nenabled = $ON\n" >> $f
  line=$(printf "%-22s" "$case")
  for r in 1 2 3 4 5; do
    line="$line  $(target/release/kalmap eval --dataset mrclam:data/mrclam/Dataset$DS --robot $r --mode $MODE --json --dataset-config $f "$@" 2>/dev/null | python3 "$here/mrclam_calibration_sweep_fmt.py")"
  done
  echo "$line"
done
rm -rf "$tmp"
