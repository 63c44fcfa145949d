#!/usr/bin/env python3
"""Fits the MRCLAM cameras' range noise, sigma_r(r) = a + b*r, on Dataset6 at the Vicon poses.

Ranges are corrected by the fitted distortion (reported = r*(1 + D0 + D2*b^2)), measurement
stamps moved 0.05 s earlier (kalmap's measurement delay), the pose interpolated in the Vicon
track. The spread of each range bin is a robust one (1.4826 * MAD), so the outlier bursts the
filter's chi-square gate rejects do not set it; the line is a least-squares fit to the bins.

    python3 docs/experiments/mrclam_range_noise.py [data/mrclam/Dataset6]
"""
import bisect, gzip, math, statistics, sys

D0, D2, DELAY = 0.033, -0.4606, 0.05


def rows(path):
    opener = gzip.open if path.endswith(".gz") else open
    with opener(path, "rt") as f:
        for line in f:
            if line.strip() and not line.startswith("#"):
                yield [float(v) for v in line.split()]


def main(root):
    subject_of = {int(b): int(s) for s, b in rows(f"{root}/Barcodes.dat")}
    landmarks = {int(r[0]): (r[1], r[2]) for r in rows(f"{root}/Landmark_Groundtruth.dat")}
    res_r, res_b = [], []
    for robot in range(1, 6):
        gt = list(rows(f"{root}/Robot{robot}_Groundtruth.dat.gz"))
        ts = [g[0] for g in gt]
        for t, code, rng, brg in rows(f"{root}/Robot{robot}_Measurement.dat.gz"):
            lm = landmarks.get(subject_of.get(int(code), -1))
            t -= DELAY
            i = bisect.bisect_left(ts, t)
            if lm is None or i == 0 or i >= len(ts) or ts[i] - ts[i - 1] > 0.1:
                continue
            (t0, x0, y0, h0), (t1, x1, y1, h1) = gt[i - 1], gt[i]
            u = (t - t0) / (t1 - t0)
            dh = math.atan2(math.sin(h1 - h0), math.cos(h1 - h0))
            x, y, h = x0 + u * (x1 - x0), y0 + u * (y1 - y0), h0 + u * dh
            factor = 1 + D0 + D2 * brg * brg
            r_true = math.hypot(lm[0] - x, lm[1] - y)
            b_true = math.atan2(lm[1] - y, lm[0] - x) - h
            res_r.append((r_true, rng / factor - r_true))
            res_b.append(math.atan2(math.sin(brg - b_true), math.cos(brg - b_true)))
    bins = {}
    for r, e in res_r:
        bins.setdefault(int(r / 0.5), []).append(e)
    xs, ys, ws = [], [], []
    print("range bin (m)  n      median (m)  robust sigma (m)")
    for k in sorted(bins):
        e = bins[k]
        if len(e) < 30:
            continue
        med = statistics.median(e)
        mad = 1.4826 * statistics.median(abs(v - med) for v in e)
        print(f"{k * 0.5:4.1f}-{k * 0.5 + 0.5:4.1f}      {len(e):5d}  {med:+.3f}      {mad:.3f}")
        xs.append(k * 0.5 + 0.25), ys.append(mad), ws.append(len(e))
    sw = sum(ws)
    mx = sum(w * x for w, x in zip(ws, xs)) / sw
    my = sum(w * y for w, y in zip(ws, ys)) / sw
    b = sum(w * (x - mx) * (y - my) for w, x, y in zip(ws, xs, ys)) / sum(
        w * (x - mx) ** 2 for w, x in zip(ws, xs))
    a = my - b * mx
    med_b = statistics.median(res_b)
    mad_b = 1.4826 * statistics.median(abs(v - med_b) for v in res_b)
    print(f"sigma_r(r) = {a:.3f} m + {b:.4f} * r   ({len(res_r)} sightings)")
    print(f"bearing robust sigma {mad_b:.4f} rad")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "data/mrclam/Dataset6")
