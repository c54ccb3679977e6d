#!/usr/bin/env python3
"""The MPC benchmark against OSQP (the paper's solver): the QPs our MPC solved during SITL runs,
exported with `ballbot sitl --export-qps`, solved again with OSQP (warm-started from the last
QP of the same plane, eps 1e-7) and compared: median and p99 solve times, their
ratio, and the largest difference in the first input relative to its bound.

    cargo build --release -p autopilot
    python3 -m venv .venv-bench && .venv-bench/bin/pip install -r bench/requirements.txt
    .venv-bench/bin/python bench/mpc_osqp.py
"""

import json
import pathlib
import subprocess
import sys
import tempfile
import time

import numpy as np
import osqp
from scipy import sparse

ROOT = pathlib.Path(__file__).resolve().parents[1]
BALLBOT = ROOT / "target" / "release" / "ballbot"
RUNS = [
    ("default pipeline: 20 cm smooth step", []),
    ("1 m smooth step in 3 s (speed bound active)", ["--track", "smooth-step:y:1.0"]),
    ("1 m square at 10 cm/s", ["--track", "square:1.0:0.1"]),
]


def export(args, out):
    qps = out / "qps.json"
    report = out / "report.json"
    subprocess.run([str(BALLBOT), "sitl", *args, "--export-qps", str(qps), "--report", str(report)],
                   check=True, capture_output=True)
    return json.loads(qps.read_text()), json.loads(report.read_text())


def solve_all(data):
    """Solves each QP with OSQP, warm-started per plane. OSQP gets the bounds as hard
    constraints; where they cannot all hold (our softened bounds let the slack take up a noisy
    state), OSQP reports the QP infeasible and the instance is counted apart."""
    structures = {s["plane"]: s for s in data["structure"]}
    solvers = {}
    times, diffs, kinds, infeasible = [], [], [], 0
    for qp in data["qps"]:
        s = structures[qp["plane"]]
        f = np.array(qp["f"])
        offset = np.array(qp["offset"])
        bound = np.array(s["bound"])
        n = len(f)
        lo = np.concatenate([-bound - offset, -s["u_max"] * np.ones(n)])
        hi = np.concatenate([bound - offset, s["u_max"] * np.ones(n)])
        if qp["plane"] not in solvers:
            h = sparse.triu(sparse.csc_matrix(np.array(s["h"]))).tocsc()
            a = sparse.vstack([sparse.csc_matrix(np.array(s["g"])), sparse.eye(n)]).tocsc()
            solver = osqp.OSQP()
            solver.setup(h, f, a, lo, hi, eps_abs=1e-7, eps_rel=1e-7, polishing=False,
                         warm_starting=True, verbose=False, max_iter=20000)
            solvers[qp["plane"]] = solver
        else:
            solver = solvers[qp["plane"]]
            solver.update(q=f, l=lo, u=hi)
        t0 = time.perf_counter()
        result = solver.solve()
        elapsed = time.perf_counter() - t0
        if result.info.status_val in (1, 2):  # solved, solved inaccurate
            times.append(elapsed)
            kinds.append(qp["kind"])
            diffs.append(abs(result.x[0] - qp["u0"]) / s["u_max"])
        else:
            infeasible += 1
    return np.array(times) * 1e6, np.array(diffs), kinds, infeasible


def main():
    if not BALLBOT.exists():
        sys.exit(f"{BALLBOT} is missing: run `cargo build --release -p autopilot` first")
    with tempfile.TemporaryDirectory() as tmp:
        out = pathlib.Path(tmp)
        for name, args in RUNS:
            data, report = export(args, out)
            times, diffs, kinds, infeasible = solve_all(data)
            ours = report["mpc"]
            constrained = sum(1 for k in kinds if k == "Constrained")
            print(f"{name}: {len(kinds) + infeasible} QPs, {ours['constrained']} needed our constrained solve; "
                  f"{infeasible} OSQP did not solve (infeasible as hard bounds, or not converged; ours softens them), "
                  f"compared on the other {len(kinds)} ({constrained} of them constrained)")
            print(f"  OSQP warm-started: median {np.median(times):8.1f} us, p99 {np.percentile(times, 99):8.1f} us")
            print(f"  ours (tick with the solve, in the SITL run): median {ours['solve_us_p50']:8.1f} us, "
                  f"p99 {ours['solve_us_p99']:8.1f} us")
            print(f"  ratio of medians ours / OSQP: {ours['solve_us_p50'] / np.median(times):.3f}")
            if len(diffs):
                print(f"  largest first-input difference: {diffs.max():.2e} of the bound")


if __name__ == "__main__":
    main()
