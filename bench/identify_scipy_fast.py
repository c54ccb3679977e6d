#!/usr/bin/env python3
"""The identification benchmark against the scipy peer a user would write: the same
closed-loop grey-box model as `bench/identify_scipy.py` (ZOH plant in p1..p8, one sample of
input delay, the trackball speed measurement, the inner PID as it ran, the tilt offset), but
the loop written as one discrete state-space model and simulated with `scipy.signal.lfilter`
(C, no Python loop over the samples), fitted with `scipy.optimize.least_squares` from the same
start on the same data. Runs our identification in the same process run (both methods, through
`ballbot identify` with ID_METHOD 0 and 1), the fair peer at scipy's settings, and, with
--slow, the plain-loop peer of `bench/identify_scipy.py`; prints the times, the ratios, and
every answer against the plant's truth.

    cargo bench -p autopilot --bench identify          # writes target/identify-bench-experiment.json
    cargo build --release -p autopilot
    python3 -m venv .venv-bench && .venv-bench/bin/pip install -r bench/requirements.txt
    .venv-bench/bin/python bench/identify_scipy_fast.py [--slow] [--repeat 5]
"""

import argparse
import json
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
from scipy.linalg import expm
from scipy.optimize import least_squares
from scipy.signal import lfilter, ss2tf

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import identify_scipy  # noqa: E402  (the plain-loop peer, for --slow)

ROOT = pathlib.Path(__file__).resolve().parents[1]
EXPERIMENT = ROOT / "target" / "identify-bench-experiment.json"
BALLBOT = ROOT / "target" / "release" / "ballbot"

# The default plant's linearization in the autopilot's units (`ballbot sitl` report, truth.y).
def truth_of_plant():
    with tempfile.TemporaryDirectory() as out:
        rep = pathlib.Path(out) / "r.json"
        subprocess.run([str(BALLBOT), "sitl", "--balance", "pid", "--duration", "1", "--gcs", "none",
                        "--log", "none", "--report", str(rep)], check=True, capture_output=True)
        lin = json.loads(rep.read_text())["truth"]["y"]
    a, b = lin["A"], lin["B"]
    return np.array([a[2][1], a[2][2], b[2], a[3][1], a[3][2], b[3], a[2][3], a[3][3]])


def closed_loop(p, ctrl, ts, r):
    """s+ = A s + B d, y = C s: s = [pos, tilt, pos', tilt', u_prev, integral, e_prev, surface_prev]."""
    a = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [0, p[0], p[1], p[6]], [0, p[3], p[4], p[7]]], float)
    b = np.array([0, 0, p[2], p[5]], float)
    m = np.zeros((5, 5))
    m[:4, :4] = a * ts
    m[:4, 4] = b * ts
    e = expm(m)
    k = ctrl["k"]
    inner = ctrl["inner"]
    speed = np.array([1 / ts, -r / ts, 0, r, 0, 0, 0, -1 / ts])
    err = (k[2] - 1.0) * speed
    err[[0, 1, 3]] += [k[0], k[1], k[3]]
    A = np.zeros((8, 8))
    B = np.zeros(8)
    A[:4, :4] = e[:4, :4]
    A[:4, 4] = e[:4, 4]
    unit = np.eye(8)
    if inner["kind"] == "pid":
        kp, ki, kd = inner["kp"], inner["ki"], inner["kd"]
        g = kp + ki * ts + kd / ts
        A[4] = g * err + ki * unit[5] - kd / ts * unit[6]
        B[4] = g
    else:
        A[4] = inner["kp"] * err
        B[4] = inner["kp"]
    A[5] = unit[5] + ts * err
    B[5] = ts
    A[6] = err
    B[6] = 1.0
    A[7] = unit[0] - r * unit[1]
    C = np.vstack([unit[1], speed, unit[3]])
    return A, B, C


def simulate_lfilter(p, x0, offset, rec, ctrl, ts, r, start, n):
    A, B, C = closed_loop(p, ctrl, ts, r)
    s0 = np.zeros(8)
    s0[1:4] = x0
    s0[4] = rec["u"][start - 1]
    s0[5] = rec["integral"][start - 1]
    s0[6] = rec["error"][start - 1]
    s0[7] = (s0[0] - r * s0[1]) - ts * (s0[2] - r * s0[3])
    # The offset is on the tilt measurement: it enters the speed error as k_th times itself.
    b_off = ctrl["k"][1] * B
    # Inputs: d, a unit step (the offset) and an impulse that sets the initial state.
    inputs = np.column_stack([B, offset * b_off, A @ s0])
    feed = np.zeros((3, 3))
    feed[:, 2] = C @ s0
    feed[0, 1] = offset
    d = np.asarray(rec["d"][start:start + n])
    u = [d, np.ones(n), np.r_[1.0, np.zeros(n - 1)]]
    y = np.zeros((n, 3))
    for j in range(3):
        num, den = ss2tf(A, inputs, C, feed, input=j)
        for c in range(3):
            y[:, c] += lfilter(num[c], den, u[j])
    return y


def ours(experiment, method):
    with tempfile.TemporaryDirectory() as out:
        params = pathlib.Path(out) / "p.toml"
        params.write_text(f"ID_METHOD = {method}\n")
        subprocess.run([str(BALLBOT), "identify", str(experiment), "--out", out, "--params", str(params)],
                       check=True, capture_output=True)
        return json.loads((pathlib.Path(out) / "identification.json").read_text())[0]


def main():
    global EXPERIMENT, BALLBOT
    ap = argparse.ArgumentParser()
    ap.add_argument("--slow", action="store_true", help="also run the plain-loop peer (about a minute)")
    ap.add_argument("--repeat", type=int, default=3, help="runs of each (the median is reported)")
    ap.add_argument("--experiment", default=str(EXPERIMENT), help="the experiment file")
    ap.add_argument("--ballbot", default=str(BALLBOT))
    args = ap.parse_args()
    EXPERIMENT, BALLBOT = pathlib.Path(args.experiment), pathlib.Path(args.ballbot)
    if not EXPERIMENT.exists():
        sys.exit(f"{EXPERIMENT} is missing: run `cargo bench -p autopilot --bench identify` first")
    exp = json.loads(EXPERIMENT.read_text())
    rec = exp["planes"][0]
    ctrl = rec["controller"]
    ts, r, period = exp["ts"], exp["ball_radius"], exp["period"]
    n = round(period / ts)
    truth = truth_of_plant()

    runs = {m: [ours(EXPERIMENT, m) for _ in range(args.repeat)] for m in (0, 1)}
    measured = np.array([[x[1], x[2], x[3]] for x in rec["x"][1:n]])
    scale = measured.std(axis=0)
    skip = round(1.0 / ts)
    p0 = list(runs[0][0]["p_initial"])
    start = p0 + [measured[0, 0] - measured[:, 0].mean(), measured[0, 1], measured[0, 2],
                  measured[:, 0].mean()]

    # The fast simulation is the plain loop's to rounding.
    ref = identify_scipy.simulate(np.array(p0), start[8:11], start[11], rec, ctrl, ts, r, 1, n - 1)
    fast = simulate_lfilter(np.array(p0), start[8:11], start[11], rec, ctrl, ts, r, 1, n - 1)
    agreement = np.abs(fast - ref).max() / np.abs(ref).max()

    def residuals_with(sim):
        def residuals(v):
            y = sim(v[:8], v[8:11], v[11], rec, ctrl, ts, r, 1, n - 1)
            return ((y[skip:] - measured[skip:]) / scale).ravel()
        return residuals

    peers = {
        "lfilter, least_squares trf (diff_step 1e-5)": lambda: least_squares(residuals_with(simulate_lfilter), start, diff_step=1e-5),
        "lfilter, trf x_scale=jac (diff_step 1e-5)": lambda: least_squares(
            residuals_with(simulate_lfilter), start, x_scale="jac", diff_step=1e-5),
        "lfilter, lm MINPACK (diff_step 1e-5)": lambda: least_squares(
            residuals_with(simulate_lfilter), start, method="lm", diff_step=1e-5),
    }
    if args.slow:
        peers["plain loop, least_squares lm (bench/identify_scipy.py)"] = lambda: least_squares(
            residuals_with(identify_scipy.simulate), start, method="lm", xtol=1e-8, ftol=1e-8)
    results = {}
    for name, solve in peers.items():
        times = []
        for _ in range(1 if "plain" in name else args.repeat):
            t0 = time.perf_counter()
            fit = solve()
            times.append(time.perf_counter() - t0)
        results[name] = (statistics.median(times), fit)

    def err(p):
        return np.abs((np.asarray(p[:8]) - truth) / truth)

    print(f"data: {len(rec['d'])} samples at {1 / ts:.0f} Hz, estimation on the first {period:.0f} s; "
          f"lfilter simulation = plain loop within {agreement:.1e} (relative)")
    print(f"{'who':58s} {'time':>10s}  evals  max |p err| vs truth  p1 err")
    for m, label in ((1, "ours, ID_METHOD 1 (the excited lines)"), (0, "ours, ID_METHOD 0 (simulation error)")):
        t = statistics.median(i["seconds"] for i in runs[m])
        e = err(runs[m][0]["p"])
        print(f"{label:58s} {t * 1e3:8.1f} ms  {runs[m][0]['iterations']:5d}  {100 * e.max():8.2f} %  {100 * e[0]:+8.2f} %")
    for name, (t, fit) in results.items():
        e = err(fit.x)
        print(f"{name:58s} {t * 1e3:8.1f} ms  {fit.nfev:5d}  {100 * e.max():8.2f} %  {100 * e[0]:+8.2f} %")
    fair = min(t for name, (t, _) in results.items() if "plain" not in name)
    for m, label in ((1, "lines"), (0, "simulation")):
        t = statistics.median(i["seconds"] for i in runs[m])
        line = f"ratio ours ({label}) / fastest fair peer: {t / fair:.4f}"
        if args.slow:
            slow = results["plain loop, least_squares lm (bench/identify_scipy.py)"][0]
            line += f"; / plain-loop peer: {t / slow:.5f}"
        print(line)
    same = max(np.abs((fit.x[:8] - runs[0][0]["p"]) / runs[0][0]["p"]).max()
               for name, (_, fit) in results.items())
    print(f"the peers' p against ours (ID_METHOD 0, the same fit): within {100 * same:.3f} %")


if __name__ == "__main__":
    main()
