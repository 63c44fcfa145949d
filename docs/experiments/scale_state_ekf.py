"""Prototype (not part of kalmap; numpy): EKF SLAM on MRCLAM with the omega scale (optionally v scale) in the state.

Mirrors kalmap's previous MRCLAM defaults (ranges as reported, omega scale 0.91) with single
updates: control delay 0.2 s, measurement delay 0.05 s, v_scale 0.93, spectral-density odometry
noise, sigma_r 0.5, sigma_b 0.0124, chi2 gate 0.999, Cauchy half-weight NIS 1, OC-EKF (FEJ propagation + projected observation Jacobians)
or the plain EKF. Known association, landmark subjects 6-20. The README's paragraph on
estimating the scales in the state quotes its output:

    python3 docs/experiments/scale_state_ekf.py                          # scales fixed
    python3 docs/experiments/scale_state_ekf.py --est-w 1 --est-v 1      # both in the state
    python3 docs/experiments/scale_state_ekf.py --ds Dataset9 --start-gt 0 --est-w 1 --est-v 1
"""
import numpy as np, gzip, argparse, math, os

# data/mrclam of this repository, wherever the script is run from.
DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', '..', 'data', 'mrclam')

CHI2_999 = 13.815510557964274

# The scales that can be states, with the index of the control each multiplies (u = (v, w)).
CONTROLS = {'w': 1, 'v': 0}


def load(ds, r):
    base = os.path.join(DATA, ds)
    bc = np.loadtxt(f'{base}/Barcodes.dat', comments='#')
    bar2sub = {int(b): int(s) for s, b in bc}
    lm = np.loadtxt(f'{base}/Landmark_Groundtruth.dat', comments='#')
    lmap = {int(row[0]): row[1:3] for row in lm}
    if ds == 'Dataset1' and 11 in lmap and 17 in lmap:  # the erratum kalmap corrects
        lmap[11], lmap[17] = lmap[17], lmap[11]
    o = np.loadtxt(gzip.open(f'{base}/Robot{r}_Odometry.dat.gz'), comments='#')
    o = o[np.argsort(o[:, 0], kind='stable')]
    m = np.loadtxt(gzip.open(f'{base}/Robot{r}_Measurement.dat.gz'), comments='#')
    m = m[np.argsort(m[:, 0], kind='stable')]
    sub = np.array([bar2sub.get(int(b), -1) for b in m[:, 1]])
    keep = (sub >= 6) & (sub <= 20)
    m = m[keep]
    sub = sub[keep]
    try:
        g = np.loadtxt(gzip.open(f'{base}/Robot{r}_Groundtruth.dat.gz'), comments='#')
        g = g[np.argsort(g[:, 0], kind='stable')]
    except FileNotFoundError:
        g = None
    return o, m, sub, g, lmap


def wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def gt_at(g, t):
    x = np.interp(t, g[:, 0], g[:, 1])
    y = np.interp(t, g[:, 0], g[:, 2])
    c = np.interp(t, g[:, 0], np.cos(g[:, 3]))
    s = np.interp(t, g[:, 0], np.sin(g[:, 3]))
    return np.array([x, y, math.atan2(s, c)])


def arc(phi):
    if abs(phi) < 1e-2:
        p2 = phi * phi
        a = 1 - p2 / 6 * (1 - p2 / 20)
        b = phi / 2 * (1 - p2 / 12)
        da = -phi / 3 * (1 - p2 / 10)
        db = 0.5 - p2 / 8 * (1 - p2 / 18)
    else:
        s, c = math.sin(phi), math.cos(phi)
        a = s / phi
        b = (1 - c) / phi
        da = (phi * c - s) / phi**2
        db = (phi * s - (1 - c)) / phi**2
    return a, b, da, db


class Filter:
    def __init__(self, a, pose0, t0):
        self.a = a
        # calibration states after the pose, in this order: s_w, s_v (each if estimated)
        self.cal = [c for c in CONTROLS if getattr(a, f'est_{c}')]
        self.nc = len(self.cal)
        self.L = 3 + self.nc
        self.x = np.zeros(self.L)
        self.x[:3] = pose0
        self.P = np.zeros((self.L, self.L))
        self.P[:3, :3] = np.diag([0.01**2] * 3)
        for k, c in enumerate(self.cal):
            self.x[3 + k] = getattr(a, f'{c}_scale')
            self.P[3 + k, 3 + k] = getattr(a, f'{c}_sigma')**2
        self.slot = {}
        self.first = {}
        self.prev_pred = pose0.copy()  # FEJ: the propagated pose at the last step
        self.t = t0

    def scale(self, c):
        if c in self.cal:
            return self.x[3 + self.cal.index(c)]
        return getattr(self.a, f'{c}_scale')

    def predict(self, t, u):
        dt = t - self.t
        if dt <= 0:
            return
        self.t = t
        a = self.a
        sv, sw = self.scale('v'), self.scale('w')
        v, w = u[0] * sv, u[1] * sw
        th = self.x[2]
        st, ct = math.sin(th), math.cos(th)
        phi = w * dt
        dist = v * dt
        aa, bb, da, db = arc(phi)
        ux = ct * aa - st * bb
        uy = st * aa + ct * bb
        dx, dy = dist * ux, dist * uy
        new = np.array([self.x[0] + dx, self.x[1] + dy, wrap(th + phi)])
        if a.oc:
            # FEJ: Jacobian between the propagated estimates
            ex, ey = new[0] - self.prev_pred[0], new[1] - self.prev_pred[1]
        else:
            ex, ey = dx, dy
        F = np.array([[1, 0, -ey], [0, 1, ex], [0, 0, 1.0]])
        G = np.array([[dt * ux, dist * dt * (ct * da - st * db)],
                      [dt * uy, dist * dt * (st * da + ct * db)],
                      [0, dt]])
        var_v = 1e-6 + 0.01086 * v * v + 0.00211 * w * w
        var_w = 0.00055 + 0.0676 * w * w
        Q = np.diag([var_v / dt, var_w / dt])
        L = self.L
        n = len(self.x)
        Phi = np.eye(L)
        Phi[:3, :3] = F
        for k, c in enumerate(self.cal):
            # d pose / d scale = G[:, j] * u_j
            j = CONTROLS[c]
            Phi[:3, 3 + k] = G[:, j] * u[j]
        P = self.P
        Pll = P[:L, :L]
        P[:L, :L] = Phi @ Pll @ Phi.T
        P[:3, :3] += G @ Q @ G.T
        if n > L:
            P[:L, L:] = Phi @ P[:L, L:]
            P[L:, :L] = P[:L, L:].T
        for k, c in enumerate(self.cal):
            P[3 + k, 3 + k] += getattr(a, f'{c}_drift') * dt
        self.x[:3] = new
        self.prev_pred = new.copy()

    def observe(self, lid, z):
        a = self.a
        R = np.diag([a.sr**2, a.sb**2])
        x = self.x
        if lid not in self.slot:
            r, b = z
            th = x[2]
            lx = x[0] + r * math.cos(th + b)
            ly = x[1] + r * math.sin(th + b)
            n = len(x)
            Gp = np.array([[1, 0, -r * math.sin(th + b)], [0, 1, r * math.cos(th + b)]])
            Gz = np.array([[math.cos(th + b), -r * math.sin(th + b)],
                           [math.sin(th + b), r * math.cos(th + b)]])
            Pn = np.zeros((n + 2, n + 2))
            Pn[:n, :n] = self.P
            cross = Gp @ self.P[:3, :]
            Pn[n:, :n] = cross
            Pn[:n, n:] = cross.T
            Pn[n:, n:] = Gp @ self.P[:3, :3] @ Gp.T + Gz @ R @ Gz.T
            self.P = Pn
            self.x = np.concatenate([x, [lx, ly]])
            self.slot[lid] = n
            self.first[lid] = np.array([lx, ly])
            return 'init'
        i = self.slot[lid]
        dxl, dyl = x[i] - x[0], x[i + 1] - x[1]
        q = dxl * dxl + dyl * dyl
        rr = math.sqrt(q)
        zh = np.array([rr, wrap(math.atan2(dyl, dxl) - x[2])])
        Hp = np.array([[-dxl / rr, -dyl / rr, 0], [dyl / q, -dxl / q, -1]])
        Hl = np.array([[dxl / rr, dyl / rr], [-dyl / q, dxl / q]])
        if a.oc:
            # project [Hp Hl] off the null space at the predicted pose and the first estimate
            p = x[:3]
            f = self.first[lid]
            N = np.array([[1, 0, -p[1]], [0, 1, p[0]], [0, 0, 1], [1, 0, -f[1]], [0, 1, f[0]]])
            H5 = np.hstack([Hp, Hl])
            H5 = H5 - H5 @ N @ np.linalg.solve(N.T @ N, N.T)
            Hp, Hl = H5[:, :3], H5[:, 3:]
        nu = z - zh
        nu[1] = wrap(nu[1])
        idx = [0, 1, 2, i, i + 1]
        Hs = np.hstack([Hp, Hl])
        PHt = self.P[:, idx] @ Hs.T
        S = Hs @ PHt[idx, :] + R
        nis = nu @ np.linalg.solve(S, nu)
        if nis > CHI2_999:
            return 'gated'
        if a.cauchy > 0:
            S = S + R * (nis / a.cauchy)
        K = PHt @ np.linalg.inv(S)
        self.x = self.x + K @ nu
        self.x[2] = wrap(self.x[2])
        self.P = self.P - K @ S @ K.T
        self.P = 0.5 * (self.P + self.P.T)
        return 'fused'


def run(a, ds, r):
    o, m, sub, g, lmap = load(ds, r)
    t0 = o[0, 0] + 0.2
    if g is not None and a.start_gt:
        if g[0, 0] > t0:
            t0 = g[0, 0]
        pose0 = gt_at(g, t0)
    else:
        pose0 = np.zeros(3)
    f = Filter(a, pose0, t0)
    # events: (time, kind, payload); controls at stamp + 0.2, sightings at stamp - 0.05
    ctrl_t = o[:, 0] + 0.2
    u_now = o[np.searchsorted(ctrl_t, t0, side='right') - 1, 1:3] if ctrl_t[0] <= t0 else np.zeros(2)
    ev = []
    for k in range(len(o)):
        if ctrl_t[k] > t0:
            ev.append((ctrl_t[k], 0, k))
    for k in range(len(m)):
        tm = m[k, 0] - 0.05
        if tm > t0:
            ev.append((tm, 1, k))
    # outputs at odometry stamps
    for k in range(len(o)):
        if o[k, 0] > t0:
            ev.append((o[k, 0], 2, k))
    ev.sort(key=lambda e: (e[0], e[1]))
    traj = []
    stats = {'init': 0, 'fused': 0, 'gated': 0}
    last_out = None
    for (t, kind, k) in ev:
        f.predict(t, u_now)
        if kind == 0:
            u_now = o[k, 1:3]
        elif kind == 1:
            stats[f.observe(int(sub[k]), m[k, 2:4].copy())] += 1
        else:
            if last_out != t:
                traj.append((t, f.x[0], f.x[1], f.x[2], *[f.x[3 + j] for j in range(f.nc)]))
                last_out = t
    traj = np.array(traj)
    out = {'stats': stats}
    if f.nc:
        out['cal'] = f.cal
        out['scale_final'] = f.x[3:3 + f.nc].copy()
        out['scale_sigma'] = np.sqrt(np.diag(f.P)[3:3 + f.nc])
    if g is not None:
        inside = (traj[:, 0] >= g[0, 0]) & (traj[:, 0] <= g[-1, 0])
        tt = traj[inside]
        gx = np.interp(tt[:, 0], g[:, 0], g[:, 1])
        gy = np.interp(tt[:, 0], g[:, 0], g[:, 2])
        out['pos_rmse'] = math.sqrt(np.mean((tt[:, 1] - gx)**2 + (tt[:, 2] - gy)**2))
    ids = sorted(f.slot)
    est = np.array([f.x[f.slot[i]:f.slot[i] + 2] for i in ids])
    tru = np.array([lmap[i] for i in ids])
    out['lm_rmse'] = math.sqrt(np.mean(np.sum((est - tru)**2, axis=1)))
    # rigid alignment
    ce, ct = est.mean(0), tru.mean(0)
    A = (est - ce).T @ (tru - ct)
    ang = math.atan2(A[0, 1] - A[1, 0], A[0, 0] + A[1, 1])
    Rm = np.array([[math.cos(ang), -math.sin(ang)], [math.sin(ang), math.cos(ang)]])
    al = (Rm @ (est - ce).T).T + ct
    out['aligned'] = math.sqrt(np.mean(np.sum((al - tru)**2, axis=1)))
    out['map_rot_deg'] = -math.degrees(ang)
    return out


def main():
    p = argparse.ArgumentParser(description='EKF SLAM on MRCLAM with the odometry scales optionally in the state (prototype).')
    p.add_argument('--ds', default='Dataset6', help='MRCLAM dataset folder under data/mrclam')
    p.add_argument('--robots', default='1,2,3,4,5', help='robots to run')
    p.add_argument('--oc', type=int, default=1, help='1: OC-EKF, 0: Jacobians at the current estimate')
    for c, name, scale in [('w', 'omega', 0.91), ('v', 'v', 0.93)]:
        p.add_argument(f'--est-{c}', type=int, default=0, help=f'1: the {name} scale is a state')
        p.add_argument(f'--{c}-scale', type=float, default=scale,
                       help=f'{name} scale (the prior mean when estimated)')
        p.add_argument(f'--{c}-sigma', type=float, default=0.05, help=f'prior sigma of the {name} scale')
        p.add_argument(f'--{c}-drift', type=float, default=0.0,
                       help=f'random-walk density of the {name} scale, 1/s')
    p.add_argument('--sr', type=float, default=0.5, help='range sigma, m')
    p.add_argument('--sb', type=float, default=0.0124, help='bearing sigma, rad')
    p.add_argument('--cauchy', type=float, default=1.0, help='Cauchy half-weight NIS (0: no loss)')
    p.add_argument('--start-gt', type=int, default=1, help='1: start from ground truth, 0: at the origin')
    a = p.parse_args()
    for r in [int(x) for x in a.robots.split(',')]:
        out = run(a, a.ds, r)
        s = f"r{r}: pos {out.get('pos_rmse', float('nan')):.3f} lm {out['lm_rmse']:.3f} aligned {out['aligned']:.3f} rot {out['map_rot_deg']:+.2f}deg"
        if 'scale_final' in out:
            s += ''.join(f' {c}_scale {v:.4f}±{e:.4f}' for c, v, e in zip(out['cal'], out['scale_final'], out['scale_sigma']))
        s += f" {out['stats']}"
        print(s, flush=True)


if __name__ == '__main__':
    main()
