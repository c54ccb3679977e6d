#!/usr/bin/env python3
"""The time-domain peer of the identification benchmark: the simulation-error fit
(ID_METHOD = 0; the same closed-loop grey-box model as `bench/identify_scipy.py`: ZOH plant in
p1..p8, one sample of input delay, the trackball speed measurement, the inner PID as it ran,
the tilt offset) with the loop simulated the way a user would vectorise it: the closed loop as
one discrete state-space model, diagonalised, one first-order `scipy.signal.lfilter` per mode
(`identify_lines_scipy.simulate`, exact to rounding; the earlier `ss2tf` + `lfilter` version
lost p1 to the transfer function's rounding), fitted with `scipy.optimize.least_squares` from
the same start on the same data. Runs our identification in the same run (both methods,
through `ballbot identify` with ID_METHOD 0 and 1) and, with --slow, the plain-loop peer of
`bench/identify_scipy.py`; prints the times, the ratios, and every answer against the plant's
truth. The fair peer of the default method (the lines fit) is `bench/identify_lines_scipy.py`.

    cargo build --release -p autopilot --bin ballbot
    ./target/release/ballbot sitl --identify y --seed 1 --duration 215 --experiment E --gcs none --log none
    /tmp/venv-bench/bin/python bench/identify_scipy_fast.py --experiment E [--slow] [--repeat 3]
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as bench/identify_lines_scipy.py

import argparse  # noqa: E402
import json  # noqa: E402
import pathlib  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from scipy.optimize import least_squares  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import identify_lines_scipy  # noqa: E402  (the modal simulation)
import identify_scipy  # noqa: E402  (the plain-loop peer, for --slow)

ROOT = pathlib.Path(__file__).resolve().parents[1]
EXPERIMENT = ROOT / "target" / "identify-bench-experiment.json"
BALLBOT = ROOT / "target" / "release" / "ballbot"

DATA = None  # the record as numpy arrays (identify_lines_scipy.arrays)


# The default plant's linearization in the autopilot's units (`ballbot sitl` report, truth.y).
def truth_of_plant():
    with tempfile.TemporaryDirectory() as out:
        rep = pathlib.Path(out) / "r.json"
        subprocess.run([str(BALLBOT), "sitl", "--balance", "pid", "--duration", "1", "--gcs", "none",
                        "--log", "none", "--report", str(rep)], check=True, capture_output=True)
        lin = json.loads(rep.read_text())["truth"]["y"]
    a, b = lin["A"], lin["B"]
    return np.array([a[2][1], a[2][2], b[2], a[3][1], a[3][2], b[3], a[2][3], a[3][3]])


def simulate_modal(p, x0, offset, rec, ctrl, ts, r, start, n):
    return identify_lines_scipy.simulate(p, x0, offset, DATA, ctrl, ts, r, start, n)


def ours(experiment, method):
    with tempfile.TemporaryDirectory() as out:
        params = pathlib.Path(out) / "p.toml"
        params.write_text(f"ID_METHOD = {method}\n")
        subprocess.run([str(BALLBOT), "identify", str(experiment), "--out", out, "--params", str(params)],
                       check=True, capture_output=True)
        return json.loads((pathlib.Path(out) / "identification.json").read_text())[0]


def main():
    global EXPERIMENT, BALLBOT, DATA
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
    DATA = identify_lines_scipy.arrays(rec)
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
    fast = simulate_modal(np.array(p0), start[8:11], start[11], rec, ctrl, ts, r, 1, n - 1)
    agreement = np.abs(fast - ref).max() / np.abs(ref).max()

    def residuals_with(sim):
        def residuals(v):
            y = sim(v[:8], v[8:11], v[11], rec, ctrl, ts, r, 1, n - 1)
            return ((y[skip:] - measured[skip:]) / scale).ravel()
        return residuals

    peers = {
        "modal, least_squares trf": lambda: least_squares(residuals_with(simulate_modal), start),
        "modal, least_squares trf x_scale=jac": lambda: least_squares(
            residuals_with(simulate_modal), start, x_scale="jac"),
        "modal, least_squares lm (MINPACK)": lambda: least_squares(
            residuals_with(simulate_modal), start, method="lm"),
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
          f"modal simulation = plain loop within {agreement:.1e} (relative)")
    print(f"{'who':58s} {'time':>10s}  evals  max |p err| vs truth  |p1 err|")
    for m, label in ((1, "ours, ID_METHOD 1 (the excited lines)"), (0, "ours, ID_METHOD 0 (simulation error)")):
        t = statistics.median(i["seconds"] for i in runs[m])
        e = err(runs[m][0]["p"])
        print(f"{label:58s} {t * 1e3:8.1f} ms  {runs[m][0]['iterations']:5d}  {100 * e.max():8.2f} %  {100 * e[0]:8.2f} %")
    for name, (t, fit) in results.items():
        e = err(fit.x)
        print(f"{name:58s} {t * 1e3:8.1f} ms  {fit.nfev:5d}  {100 * e.max():8.2f} %  {100 * e[0]:8.2f} %")
    fair = min(t for name, (t, _) in results.items() if "plain" not in name)
    t = statistics.median(i["seconds"] for i in runs[0])
    line = f"ratio ours (ID_METHOD 0, the same estimator) / fastest modal peer: {t / fair:.4f}"
    if args.slow:
        slow = results["plain loop, least_squares lm (bench/identify_scipy.py)"][0]
        line += f"; / plain-loop peer: {t / slow:.5f}"
    print(line + " (the lines fit's peer: bench/identify_lines_scipy.py)")
    same = max(np.abs((fit.x[:8] - runs[0][0]["p"]) / runs[0][0]["p"]).max()
               for name, (_, fit) in results.items())
    print(f"the peers' p against ours (ID_METHOD 0, the same fit): within {100 * same:.3f} %")


if __name__ == "__main__":
    main()
