#!/usr/bin/env python3
"""The fair peer for the identification benchmark: the estimator `ballbot identify` runs by
default (ID_METHOD = 1), written in numpy/scipy as a user would write it, fed the same
experiment file, timed in the same run as ours, both answers against the plant's truth.

The estimator (docs/identification.md, "Uncertainty, the fit on the excited lines"):

1. the FFT of the first excitation period (`np.fft.rfft`) of d and of the measured tilt, ball
   speed and tilt rate, and of the delayed command u(k-1);
2. the initial estimate: an equation-error fit of the discrete plant on the five excited lines
   (`np.linalg.lstsq`), mapped back to p1..p8 by `scipy.linalg.logm`;
3. at each line, a polynomial of degree 2 in the bin offset fitted to the 20 bins beside it
   (the local polynomial method): its residuals give the noise's 3x3 covariance, its value at
   the line the transient's leakage, which is removed from the line;
4. p1..p8 by `scipy.optimize.least_squares` on the lines' errors `Y_k - T_k(p) D_k`, each line
   whitened by the Cholesky factor of its noise covariance, `T_k` the closed loop as it ran
   (the ZOH plant by `scipy.linalg.expm`, one sample of delay, the trackball speed, the PID),
   evaluated at the five lines with one batched `np.linalg.solve`;
5. the covariance of p from least_squares' Jacobian at the optimum, each line's precision
   scaled by (dof - 3) / dof as ours.

`--whole` adds what `ballbot identify` does after the estimate, so that its time compares with
ours' `seconds`: the initial state and tilt offset with p held (linear in them: one
least-squares solve over five simulations), and the validation fits over the second period,
the closed loop simulated by a modal recursion (`np.linalg.eig`, one first-order
`scipy.signal.lfilter` per mode: C speed, exact to rounding, unlike `ss2tf` + `lfilter`).

Ours is `ballbot identify` (ID_METHOD = 1): its report's `fit_seconds` (the estimate: steps 1-5)
and `seconds` (the whole identification), the median of --repeat runs, alternating with the
peer's; the peer is timed from its arrays in memory (ours from its parsed file), with one BLAS
thread (below), with each of least_squares' methods (the fastest gives the ratio; the whole
identification uses the first, lm).

Three comparisons, each like with like but the last:
- warm against warm, the ratio: ours' second and later calls in one process (the example
  `identify_time`, the same `identify_plane` as `ballbot identify`, the median of its calls),
  the peer's second and later calls in this interpreter;
- first call against first call (`--cold`): ours in a fresh `ballbot identify` process, the
  peer in a fresh interpreter (a child of this script; the imports and the reading of the file
  not timed, as ours' are not), alternating;
- ours' first call (a fresh `ballbot identify`) against the peer's warm calls: a bound, not a
  ratio of like with like (a first call pays for the code's and the data's first touch).

Each is given from the medians and from the least times (the best of the runs, as `timeit`
advises: on a shared machine the higher times are other processes' doing; the two runs'
contention falls on ours, memory-bound, more than on the interpreted peer). Ours' warm median
is the median of each `identify_time` process's median of its warm calls; the peer's least
time is its least over its methods.

    cargo build --release -p autopilot --bin ballbot --example identify_time
    ./target/release/ballbot sitl --identify y --seed 1 --duration 215 --experiment E \\
        --gcs none --log none
    /tmp/venv-bench/bin/python bench/identify_lines_scipy.py --experiment E [--whole]
"""

import os

# One BLAS thread: the peer's matrices are 8x8 and smaller, and on this 2-core machine OpenBLAS's
# threads made its estimate 3-60 times slower (7.6 ms against 17-660 ms). A caller's setting
# wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import pathlib  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from scipy.linalg import expm, logm  # noqa: E402
from scipy.optimize import least_squares  # noqa: E402
from scipy.signal import lfilter  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
BALLBOT = ROOT / "target" / "release" / "ballbot"
IDENTIFY_TIME = ROOT / "target" / "release" / "examples" / "identify_time"
WARM_CALLS = 11
NEIGHBOURS = 10
DEGREE = 2


def truth_of_plant(ballbot):
    """The default plant's linearization (`ballbot sitl` report, truth.y) as p1..p8."""
    with tempfile.TemporaryDirectory() as out:
        rep = pathlib.Path(out) / "r.json"
        subprocess.run([str(ballbot), "sitl", "--balance", "pid", "--duration", "1", "--gcs", "none",
                        "--log", "none", "--report", str(rep)], check=True, capture_output=True)
        lin = json.loads(rep.read_text())["truth"]["y"]
    a, b = lin["A"], lin["B"]
    return np.array([a[2][1], a[2][2], b[2], a[3][1], a[3][2], b[3], a[2][3], a[3][3]])


def plant(p, ts):
    a = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [0, p[0], p[1], p[6]], [0, p[3], p[4], p[7]]], float)
    b = np.array([0, 0, p[2], p[5]], float)
    m = np.zeros((5, 5))
    m[:4, :4] = a * ts
    m[:4, 4] = b * ts
    return expm(m)


def closed_loop(p, ctrl, ts, r):
    """s+ = A s + B d, y = C s; s = [pos, tilt, pos', tilt', u_prev, integral, e_prev, surface_prev]."""
    e = plant(p, ts)
    k, inner = ctrl["k"], ctrl["inner"]
    speed = np.array([1 / ts, -r / ts, 0, r, 0, 0, 0, -1 / ts])
    err = (k[2] - 1.0) * speed
    err[[0, 1, 3]] += [k[0], k[1], k[3]]
    a = np.zeros((8, 8))
    b = np.zeros(8)
    a[:4, :4] = e[:4, :4]
    a[:4, 4] = e[:4, 4]
    unit = np.eye(8)
    if inner["kind"] == "pid":
        kp, ki, kd = inner["kp"], inner["ki"], inner["kd"]
        g = kp + ki * ts + kd / ts
        a[4] = g * err + ki * unit[5] - kd / ts * unit[6]
        b[4] = g
    else:
        a[4] = inner["kp"] * err
        b[4] = inner["kp"]
    a[5] = unit[5] + ts * err
    b[5] = ts
    a[6] = err
    b[6] = 1.0
    a[7] = unit[0] - r * unit[1]
    c = np.vstack([unit[1], speed, unit[3]])
    return a, b, c


def initial_estimate(y, u_delayed, bins, n, ts):
    """Equation error z S = Ad S + Bd U on the lines, p from logm of the discrete model."""
    z = np.exp(2j * np.pi * np.asarray(bins) / n)
    regressors = np.column_stack([y, u_delayed])  # (lines, 4)
    a = np.vstack([regressors.real, regressors.imag])
    ad = np.eye(4)
    for row in range(3):
        lhs = z * y[:, row]
        ad[row] = np.linalg.lstsq(a, np.concatenate([lhs.real, lhs.imag]), rcond=None)[0]
    c = logm(ad).real / ts
    return np.array([c[1, 0], c[1, 1], c[1, 3], c[2, 0], c[2, 1], c[2, 3], c[1, 2], c[2, 2]])


def lines(spectrum, bins, n):
    """Per line: the line with the leakage removed, its noise covariance, the dof."""
    n_bins = n // 2
    corrected, noise, dof = [], [], []
    for b in bins:
        beside = np.array([o for o in range(max(b - NEIGHBOURS, 1), min(b + NEIGHBOURS, n_bins - 1) + 1)
                           if o not in bins])
        x = np.vander((beside - b) / NEIGHBOURS, DEGREE + 1, increasing=True)
        coef, *_ = np.linalg.lstsq(x, spectrum[beside], rcond=None)
        resid = spectrum[beside] - x @ coef
        m = len(beside) - (DEGREE + 1)
        leverage = np.linalg.inv(x.T @ x)[0, 0]
        corrected.append(spectrum[b] - coef[0])
        noise.append((1 + leverage) * (resid.T @ resid.conj()) / m)
        dof.append(m)
    return np.array(corrected), np.array(noise), np.array(dof)


def arrays(rec):
    """The record as numpy arrays (the loading, not timed: ours is timed from its parsed file)."""
    return {key: np.asarray(rec[key], float) for key in ("d", "x", "u", "integral", "error")}


def estimate(data, ctrl, ts, r, n, bins, method):
    """Steps 1-5: p, its covariance and the initial estimate from the first period."""
    x, u = data["x"][:n], data["u"]
    d = np.fft.rfft(data["d"][:n])[bins]
    spectrum = np.fft.rfft(x[:, 1:4], axis=0)
    u_delayed = np.fft.rfft(np.concatenate([u[:1], u[: n - 1]]))[bins]
    p0 = initial_estimate(spectrum[bins], u_delayed, bins, n, ts)
    y, noise, dof = lines(spectrum, bins, n)
    whiten = np.linalg.inv(np.linalg.cholesky(noise))
    z = np.exp(2j * np.pi * np.asarray(bins) / n)
    eye = np.eye(8)

    def residuals(p):
        a, b, c = closed_loop(p, ctrl, ts, r)
        s = np.linalg.solve(z[:, None, None] * eye - a, np.broadcast_to(b, (len(bins), 8))[..., None])
        e = y - (s[..., 0] @ c.T) * d[:, None]
        w = np.einsum("kij,kj->ki", whiten, e)
        return np.concatenate([w.real, w.imag], axis=1).ravel()

    fit = least_squares(residuals, p0, method=method)
    if not fit.success:
        raise SystemExit(f"least_squares ({method}) failed: {fit.message}")
    # Rows of line k: 6 (3 real, 3 imaginary); information 2 sum_k c_k J_k^T J_k.
    scale = np.repeat((dof - 3) / dof, 6)
    info = 2 * fit.jac.T @ (fit.jac * scale[:, None])
    return fit, np.linalg.inv(info), p0


def simulate(p, x0, offset, data, ctrl, ts, r, start, length):
    """The closed loop from the plant state x0 at `start`, the controller state as recorded,
    the tilt offset (it enters the speed error as k_th times itself, as d does): a modal
    recursion, one first-order lfilter per eigenvalue."""
    a, b, c = closed_loop(p, ctrl, ts, r)
    s0 = np.zeros(8)
    s0[1:4] = x0
    s0[4] = data["u"][start - 1]
    s0[5] = data["integral"][start - 1]
    s0[6] = data["error"][start - 1]
    s0[7] = (s0[0] - r * s0[1]) - ts * (s0[2] - r * s0[3])
    lam, v = np.linalg.eig(a)
    vi = np.linalg.inv(v)
    drive = data["d"][start:start + length] + ctrl["k"][1] * offset
    bm = vi @ b
    zm0 = vi @ s0
    modes = np.empty((8, length), complex)
    for i in range(8):
        # z[k] = lam z[k-1] + bm d[k-1], z[0] = zm0: filter the input delayed by one sample.
        shifted = np.concatenate([[0.0], drive[:-1]]) * bm[i]
        modes[i], _ = lfilter([1.0], [1.0, -lam[i]], shifted, zi=[zm0[i]])
    y = (c @ v @ modes).real.T
    y[:, 0] += offset
    return y


def fit_percent(measured, model):
    err = np.linalg.norm(measured - model, axis=0)
    var = np.linalg.norm(measured - measured.mean(axis=0), axis=0)
    return 100 * (1 - err / var)


def whole(p, data, ctrl, ts, r, n):
    """What ballbot identify does after the estimate: x0 and offset with p held (linear in
    them: five simulations and one least-squares solve), the validation fits on period 2."""
    measured = data["x"][1:2 * n, 1:4]
    skip = round(1.0 / ts)
    est = measured[: n - 1]
    scale = est.std(axis=0)
    base = simulate(p, np.zeros(3), 0.0, data, ctrl, ts, r, 1, n - 1)
    columns = []
    for j in range(4):
        unit = np.zeros(4)
        unit[j] = 1.0
        columns.append(((simulate(p, unit[:3], unit[3], data, ctrl, ts, r, 1, n - 1) - base)[skip:]
                        / scale).ravel())
    rhs = ((est - base)[skip:] / scale).ravel()
    v = np.linalg.lstsq(np.column_stack(columns), rhs, rcond=None)[0]
    sim = simulate(p, v[:3], v[3], data, ctrl, ts, r, 1, 2 * n - 1)
    return fit_percent(measured[n - 1:], sim[n - 1:]), v


def load(experiment):
    """The experiment file's first plane: its record, controller, ts, ball radius, period,
    samples per period, excited bins and arrays."""
    exp = json.loads(experiment.read_text())
    rec = exp["planes"][0]
    ts, r, period = exp["ts"], exp["ball_radius"], exp["period"]
    bins = [round(f * period) for f in rec["multisine"]["frequencies"]]
    return rec, rec["controller"], ts, r, period, round(period / ts), bins, arrays(rec)


def first_call(experiment):
    """The child of --cold: the peer's first estimate and whole identification in this fresh
    interpreter, printed as JSON (seconds)."""
    _, ctrl, ts, r, _, n, bins, data = load(experiment)
    t0 = time.perf_counter()
    fit, _, _ = estimate(data, ctrl, ts, r, n, bins, "lm")
    t1 = time.perf_counter()
    whole(fit.x, data, ctrl, ts, r, n)
    t2 = time.perf_counter()
    print(json.dumps({"estimate": t1 - t0, "whole": t2 - t0}))


def peer_cold(experiment):
    out = subprocess.run([sys.executable, __file__, "--experiment", str(experiment), "--first-call"],
                         check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def ours(ballbot, experiment):
    with tempfile.TemporaryDirectory() as out:
        params = pathlib.Path(out) / "p.toml"
        params.write_text("ID_METHOD = 1\n")
        subprocess.run([str(ballbot), "identify", str(experiment), "--out", out, "--params", str(params)],
                       check=True, capture_output=True)
        return json.loads((pathlib.Path(out) / "identification.json").read_text())[0]


def ours_warm(example, experiment):
    """Ours' warm calls: the median of WARM_CALLS - 1 calls after the first, in one process."""
    out = subprocess.run([str(example), str(experiment), str(WARM_CALLS)], check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[0])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--experiment", required=True, help="the experiment file (ballbot sitl --experiment)")
    ap.add_argument("--ballbot", default=str(BALLBOT))
    ap.add_argument("--identify-time", default=str(IDENTIFY_TIME),
                    help="the example that times ours in one process")
    ap.add_argument("--repeat", type=int, default=5, help="runs of each (the median is reported)")
    ap.add_argument("--method", default="all", choices=["all", "trf", "lm", "dogbox"],
                    help="least_squares' method for the peer (all: each, the fastest gives the ratio)")
    ap.add_argument("--whole", action="store_true", help="also time the whole identification")
    ap.add_argument("--cold", action="store_true",
                    help="also time the peer's first call in a fresh interpreter, as ours runs")
    ap.add_argument("--first-call", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.first_call:
        return first_call(pathlib.Path(args.experiment))
    experiment = pathlib.Path(args.experiment)
    rec, ctrl, ts, r, period, n, bins, data = load(experiment)
    truth = truth_of_plant(args.ballbot)

    methods = ["lm", "dogbox", "trf"] if args.method == "all" else [args.method]
    peer = {m: [] for m in methods}
    answers = {}
    peer_whole = []
    runs = []
    warm_runs = []
    # The peer's first calls in this interpreter, not timed: its warm figures are its second and
    # later calls, as ours' are.
    for m in methods:
        warm_fit, _, _ = estimate(data, ctrl, ts, r, n, bins, m)
    if args.whole:
        whole(warm_fit.x, data, ctrl, ts, r, n)
    # Ours and the peer alternate, so that the machine's load falls on both alike.
    for _ in range(args.repeat):
        runs.append(ours(args.ballbot, experiment))
        warm_runs.append(ours_warm(args.identify_time, experiment))
        for m in methods:
            t0 = time.perf_counter()
            answers[m] = estimate(data, ctrl, ts, r, n, bins, m)
            peer[m].append(time.perf_counter() - t0)
        if args.whole:
            t0 = time.perf_counter()
            fit_w, _, _ = estimate(data, ctrl, ts, r, n, bins, methods[0])
            fits, _ = whole(fit_w.x, data, ctrl, ts, r, n)
            peer_whole.append(time.perf_counter() - t0)

    cold_runs, cold_peer = [], []
    if args.cold:
        for _ in range(args.repeat):
            cold_runs.append(ours(args.ballbot, experiment))
            cold_peer.append(peer_cold(experiment))

    mine = runs[0]
    p_ours, sd_ours = np.array(mine["p"]), np.array(mine["p_sigma"])
    ours_fit = statistics.median(i["fit_seconds"] for i in runs)
    ours_all = statistics.median(i["seconds"] for i in runs)
    warm_fit = statistics.median(i["fit_seconds"] for i in warm_runs)
    warm_all = statistics.median(i["seconds"] for i in warm_runs)
    least_fit = min(i["min_fit_seconds"] for i in warm_runs)
    least_all = min(i["min_seconds"] for i in warm_runs)
    least = {m: min(v) for m, v in peer.items()}
    times = {m: statistics.median(v) for m, v in peer.items()}
    fastest = min(times, key=times.get)

    def pct(v):
        return " ".join(f"{100 * x:+6.2f}" for x in v)

    print(f"data: {experiment}, {len(rec['d'])} samples at {1 / ts:.0f} Hz, the estimate on the "
          f"first {period:.0f} s; {args.repeat} runs of each, alternating, medians")
    p0 = answers[methods[0]][2]
    print(f"initial estimate: the peer's = ours within "
          f"{100 * np.abs((p0 - mine['p_initial']) / truth).max():.1e} % of truth")
    print(f"{'error against the truth, % of |truth|':44s}" + "".join(f"{f'p{i + 1}':>7s}" for i in range(8)))
    print(f"{'  ours (ballbot identify, ID_METHOD 1)':44s} {pct((p_ours - truth) / np.abs(truth))}")
    for m in methods:
        fit, cov, _ = answers[m]
        print(f"{f'  peer, least_squares {m}':44s} {pct((fit.x - truth) / np.abs(truth))}")
    print(f"{'predicted sd, % of |truth|: ours':44s} {pct(sd_ours / np.abs(truth))}")
    for m in methods:
        sd = np.sqrt(np.diag(answers[m][1]))
        print(f"{f'  peer, {m}':44s} {pct(sd / np.abs(truth))}")
    worst = max(np.abs((answers[m][0].x - p_ours) / sd_ours).max() for m in methods)
    print(f"the peers' p against ours: within {worst:.2g} of ours' sd")
    print(f"estimate (steps 1-5), warm: ours {warm_fit * 1e3:.2f} ms ({mine['iterations']} LM iterations); "
          "peer " + ", ".join(f"{m} {t * 1e3:.2f} ms ({answers[m][0].nfev} evaluations)" for m, t in times.items())
          + f"; ratio ours / fastest peer ({fastest}) {warm_fit / times[fastest]:.3f}; least times: "
          f"ours {least_fit * 1e3:.2f} ms, the peer {min(least.values()) * 1e3:.2f} ms, ratio "
          f"{least_fit / min(least.values()):.3f}")
    print(f"  ours' first call (a fresh ballbot identify) {ours_fit * 1e3:.2f} ms against the peer's warm "
          f"calls: {ours_fit / times[fastest]:.3f}")
    if args.whole:
        t_whole = statistics.median(peer_whole)
        print(f"whole identification, warm: ours {warm_all * 1e3:.2f} ms, peer ({methods[0]}) "
              f"{t_whole * 1e3:.2f} ms (validation fits {fits[0]:.2f} / {fits[1]:.2f} / {fits[2]:.2f} %, ours "
              f"{mine['fit_percent']['tilt']:.2f} / {mine['fit_percent']['pos_rate']:.2f} / "
              f"{mine['fit_percent']['tilt_rate']:.2f} %); ratio ours / peer {warm_all / t_whole:.3f}; "
              f"least times: ours {least_all * 1e3:.2f} ms, the peer {min(peer_whole) * 1e3:.2f} ms, ratio "
              f"{least_all / min(peer_whole):.3f}")
        print(f"  ours' first call {ours_all * 1e3:.2f} ms against the peer's warm calls: "
              f"{ours_all / t_whole:.3f}")
    if args.cold:
        ours_fit_c = statistics.median(i["fit_seconds"] for i in cold_runs)
        ours_all_c = statistics.median(i["seconds"] for i in cold_runs)
        peer_fit_c = statistics.median(c["estimate"] for c in cold_peer)
        peer_all_c = statistics.median(c["whole"] for c in cold_peer)
        print(f"first call in a fresh process, both: estimate ours {ours_fit_c * 1e3:.2f} ms, peer (lm) "
              f"{peer_fit_c * 1e3:.2f} ms, ratio {ours_fit_c / peer_fit_c:.3f}; whole ours "
              f"{ours_all_c * 1e3:.2f} ms, peer {peer_all_c * 1e3:.2f} ms, ratio {ours_all_c / peer_all_c:.3f}")
        lf = min(i["fit_seconds"] for i in cold_runs), min(c["estimate"] for c in cold_peer)
        la = min(i["seconds"] for i in cold_runs), min(c["whole"] for c in cold_peer)
        print(f"  least times: estimate ours {lf[0] * 1e3:.2f} ms, peer {lf[1] * 1e3:.2f} ms, ratio "
              f"{lf[0] / lf[1]:.3f}; whole ours {la[0] * 1e3:.2f} ms, peer {la[1] * 1e3:.2f} ms, ratio "
              f"{la[0] / la[1]:.3f}")


if __name__ == "__main__":
    sys.exit(main())
