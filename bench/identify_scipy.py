#!/usr/bin/env python3
"""The identification benchmark against scipy: the same closed-loop grey-box model (ZOH plant
in p1..p8, one sample of input delay, the trackball speed measurement, the inner PID as it ran,
the tilt offset) fitted with scipy.optimize.least_squares (MINPACK's Levenberg-Marquardt) from
the same starting point as ours, on the same data. Prints both times, both answers, the ratio.

    cargo bench -p autopilot --bench identify          # writes target/identify-bench-experiment.json
    cargo build --release -p autopilot
    python3 -m venv .venv-bench && .venv-bench/bin/pip install -r bench/requirements.txt
    .venv-bench/bin/python bench/identify_scipy.py
"""

import json
import pathlib
import subprocess
import sys
import tempfile
import time

import numpy as np
from scipy.linalg import expm
from scipy.optimize import least_squares

ROOT = pathlib.Path(__file__).resolve().parents[1]
EXPERIMENT = ROOT / "target" / "identify-bench-experiment.json"
BALLBOT = ROOT / "target" / "release" / "ballbot"


def zoh(p, ts):
    a = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [0, p[0], p[1], p[6]], [0, p[3], p[4], p[7]]], float)
    b = np.array([0, 0, p[2], p[5]], float)
    m = np.zeros((5, 5))
    m[:4, :4] = a * ts
    m[:4, 4] = b * ts
    e = expm(m)
    return e[:4, :4].tolist(), e[:4, 4].tolist()


def simulate(p, x0, offset, rec, ctrl, ts, r, start, n):
    a, b = zoh(p, ts)
    k = ctrl["k"]
    inner = ctrl["inner"]
    pid = inner["kind"] == "pid"
    kp = inner["kp"]
    ki = inner.get("ki", 0.0)
    kd = inner.get("kd", 0.0)
    umax = ctrl["u_max"]
    d = rec["d"]
    u_prev = rec["u"][start - 1]
    integ = rec["integral"][start - 1]
    e_prev = rec["error"][start - 1]
    x0_, x1, x2, x3 = 0.0, x0[0], x0[1], x0[2]
    surf_prev = (x0_ - r * x1) - ts * (x2 - r * x3)
    out = np.empty((n, 3))
    for i in range(n):
        surf = x0_ - r * x1
        speed = (surf - surf_prev) / ts + r * x3
        surf_prev = surf
        tilt = x1 + offset
        out[i, 0] = tilt
        out[i, 1] = speed
        out[i, 2] = x3
        e = k[0] * x0_ + k[1] * tilt + (k[2] - 1.0) * speed + k[3] * x3 + d[start + i]
        if pid:
            integ += e * ts
            u = kp * e + ki * integ + kd * (e - e_prev) / ts
            e_prev = e
        else:
            u = kp * e
        u = max(-umax, min(umax, u))
        n0 = a[0][0] * x0_ + a[0][1] * x1 + a[0][2] * x2 + a[0][3] * x3 + b[0] * u_prev
        n1 = a[1][0] * x0_ + a[1][1] * x1 + a[1][2] * x2 + a[1][3] * x3 + b[1] * u_prev
        n2 = a[2][0] * x0_ + a[2][1] * x1 + a[2][2] * x2 + a[2][3] * x3 + b[2] * u_prev
        n3 = a[3][0] * x0_ + a[3][1] * x1 + a[3][2] * x2 + a[3][3] * x3 + b[3] * u_prev
        x0_, x1, x2, x3 = n0, n1, n2, n3
        u_prev = u
    return out


def main():
    if not EXPERIMENT.exists():
        sys.exit(f"{EXPERIMENT} is missing: run `cargo bench -p autopilot --bench identify` first")
    exp = json.loads(EXPERIMENT.read_text())
    rec = exp["planes"][0]
    ts, r, period = exp["ts"], exp["ball_radius"], exp["period"]
    n = round(period / ts)

    # Ours, through the command line; its report holds the compute time and the start point.
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        subprocess.run([str(BALLBOT), "identify", str(EXPERIMENT), "--out", out], check=True,
                       capture_output=True)
        ours_wall = time.perf_counter() - t0
        ours = json.loads((pathlib.Path(out) / "identification.json").read_text())[0]

    measured = np.array([[x[1], x[2], x[3]] for x in rec["x"][1:n]])
    scale = measured.std(axis=0)
    skip = round(1.0 / ts)
    start = list(ours["p_initial"]) + [measured[0, 0] - measured[:, 0].mean(), measured[0, 1],
                                       measured[0, 2], measured[:, 0].mean()]

    def residuals(v):
        sim = simulate(v[:8], v[8:11], v[11], rec, rec["controller"], ts, r, 1, n - 1)
        return ((sim[skip:] - measured[skip:]) / scale).ravel()

    t0 = time.perf_counter()
    fit = least_squares(residuals, start, method="lm", xtol=1e-8, ftol=1e-8)
    scipy_time = time.perf_counter() - t0

    print(f"data: {len(rec['d'])} samples at {1 / ts:.0f} Hz, estimation on the first {period:.0f} s")
    print(f"ours  (ballbot identify): {ours['seconds'] * 1e3:8.1f} ms compute "
          f"({ours_wall * 1e3:.0f} ms wall with process start, JSON and plots), {ours['iterations']} iterations")
    print(f"scipy least_squares (lm): {scipy_time * 1e3:8.1f} ms, {fit.nfev} evaluations, status {fit.status}")
    print(f"ratio ours / scipy: {ours['seconds'] / scipy_time:.4f}")
    print("p       ours            scipy           difference")
    for i in range(8):
        a, b = ours["p"][i], fit.x[i]
        print(f"p{i + 1}  {a:14.6g}  {b:14.6g}  {100 * (a - b) / b:+.4f} %")


if __name__ == "__main__":
    main()
