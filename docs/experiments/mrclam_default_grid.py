"""How the MRCLAM defaults were chosen: a grid of configurations, each scored by `kalmap eval`
on every issue-4 target (not part of kalmap; needs a release build and Python 3).

    cargo build --release --workspace --bins
    python3 docs/experiments/mrclam_default_grid.py grid       # the 48 configurations
    python3 docs/experiments/mrclam_default_grid.py perturb    # one change at a time around the defaults

Each configuration is a `--dataset-config` file over the defaults. For every robot it runs
Dataset6 localization, slam and prior-slam (priors on 6, 9, 12, 15) and Datasets 1 and 9 slam,
and prints the figures and the targets missed: `loc`/`sp`/`lm` (Dataset6 localization, slam
position, slam landmarks against 1.1x / 1.5x / 1.5x the online smoother), `ps` (prior-slam not
between localization and slam), `d9_`/`d1_` (aligned map over 0.2 m). The README's "How they
were chosen" quotes its output.
"""
import argparse
import concurrent.futures
import itertools
import json
import os
import subprocess
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
KALMAP = os.path.join(ROOT, "target", "release", "kalmap")
DATA = os.path.join(ROOT, "data", "mrclam")
LOCALIZATION_TARGET_M = [0.187, 0.228, 0.176, 0.297, 0.174]
SLAM_POSITION_TARGET_M = [0.458, 0.587, 0.321, 0.648, 0.635]
SLAM_LANDMARK_TARGET_M = [0.288, 0.272, 0.263, 0.543, 0.788]


def evaluate(config_path, dataset, robot, mode):
    args = [KALMAP, "eval", "--dataset", f"mrclam:{os.path.join(DATA, dataset)}",
            "--robot", str(robot), "--mode", mode, "--dataset-config", config_path, "--json"]
    if mode == "prior-slam":
        args += ["--prior-subset", "6,9,12,15"]
    return json.loads(subprocess.run(args, capture_output=True, text=True, check=True).stdout)


def score(toml_text):
    """The figures of every target for one configuration, and the targets it misses."""
    with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False) as f:
        f.write(toml_text)
        path = f.name
    try:
        r = {}
        for robot in range(1, 6):
            r["loc", robot] = evaluate(path, "Dataset6", robot, "localization")["position_rmse_m"]
            slam = evaluate(path, "Dataset6", robot, "slam")
            r["sp", robot] = slam["position_rmse_m"]
            r["lm", robot] = slam["landmark_rmse_m"]
            r["ps", robot] = evaluate(path, "Dataset6", robot, "prior-slam")["position_rmse_m"]
            for n in (9, 1):
                r[f"d{n}", robot] = evaluate(path, f"Dataset{n}", robot,
                                             "slam")["aligned_landmark_rmse_m"]
    finally:
        os.unlink(path)
    missed = []
    for robot in range(1, 6):
        i = robot - 1
        if r["loc", robot] > LOCALIZATION_TARGET_M[i]:
            missed.append(f"loc{robot}")
        if r["sp", robot] > SLAM_POSITION_TARGET_M[i]:
            missed.append(f"sp{robot}")
        if r["lm", robot] > SLAM_LANDMARK_TARGET_M[i]:
            missed.append(f"lm{robot}")
        if not r["loc", robot] <= r["ps", robot] <= r["sp", robot]:
            missed.append(f"ps{robot}")
        for n in (9, 1):
            if r[f"d{n}", robot] > 0.2:
                missed.append(f"d{n}_{robot}")
    return r, missed


def toml_of(tables):
    return "".join(f"[{name}]\n" + "".join(f"{k} = {v}\n" for k, v in keys.items())
                   for name, keys in tables.items())


def grid():
    """Update, linearisation, loss, range correction and omega scale: 48 configurations."""
    for iterations, linearisation, cauchy, distortion, w_scale in itertools.product(
            [1, 5], ["first-estimates", "observability-constrained"], [0.0, 1.0],
            ["[0.0, 0.0]", "[0.033, -0.4606]"], [0.91, 0.94, 0.97]):
        name = (f"iterations {iterations}, {linearisation}, cauchy {cauchy}, "
                f"range {'fitted' if distortion != '[0.0, 0.0]' else 'raw'}, w {w_scale}")
        yield name, toml_of({
            "filter": {"update_iterations": iterations,
                       "linearisation": f'"{linearisation}"',
                       "cauchy_half_weight_nis": cauchy},
            "calibration": {"w_scale": w_scale, "range_distortion": distortion}})


def perturbations():
    """One key at a time around the defaults."""
    yield "defaults", ""
    for table, key, values in [
            ("calibration", "w_scale", [0.96, 0.98]),
            ("calibration", "v_scale", [0.92, 0.94]),
            ("calibration", "control_delay_s", [0.15, 0.25]),
            ("calibration", "measurement_delay_s", [0.03, 0.07]),
            ("filter", "range_sigma_m", [0.4, 0.6]),
            ("filter", "bearing_sigma_rad", [0.010, 0.015]),
            ("filter", "gate_probability", [0.99, 0.9999])]:
        for value in values:
            yield f"{key} {value}", toml_of({table: {key: value}})


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("what", choices=["grid", "perturb"],
                        help="grid: the 48 configurations; perturb: one change at a time")
    parser.add_argument("--jobs", type=int, default=2, help="configurations scored at once")
    args = parser.parse_args()
    if not os.path.exists(KALMAP):
        parser.error(f"{KALMAP} not found: run `cargo build --release --workspace --bins`")
    configs = list(grid() if args.what == "grid" else perturbations())
    with concurrent.futures.ThreadPoolExecutor(args.jobs) as pool:
        for (name, _), (r, missed) in zip(configs, pool.map(lambda c: score(c[1]), configs)):
            print(f"{name}: {len(missed)} missed {' '.join(missed)}")
            print("   " + "  ".join(
                f"{key} " + "/".join(f"{r[key, k]:.3f}" for k in range(1, 6))
                for key in ["loc", "ps", "sp", "lm", "d9", "d1"]), flush=True)


if __name__ == "__main__":
    main()
