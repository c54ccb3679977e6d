#!/usr/bin/env python3
"""The MPC benchmark against OSQP (the paper's solver): the QPs our MPC solved during SITL runs,
exported with `ballbot sitl --export-qps`, solved again with OSQP (warm-started from the last
QP of the same plane, eps 1e-7) and compared: median and p99 solve times, their ratio, and
the largest difference in the first input relative to its bound, over all QPs and over those
whose bounds bind. Both solve the same softened QP.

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
    # Followed as given (the bounds bind): by default it is slowed to the bound.
    ("1 m smooth step in 3 s, as given (bounds bind)",
     ["--track", "smooth-step:y:1.0", "--params", str(ROOT / "bench" / "as-given.toml")]),
    ("1 m square at 10 cm/s", ["--track", "square:1.0:0.1"]),
]


def export(args, out):
    qps = out / "qps.json"
    report = out / "report.json"
    subprocess.run([str(BALLBOT), "sitl", *args, "--export-qps", str(qps), "--report", str(report)],
                   check=True, capture_output=True)
    return json.loads(qps.read_text()), json.loads(report.read_text())


def softened(structure, qp):
    """The QP we solve, in the variables [U, sigma] with sigma = sqrt(softness) * slack (the same
    scaling our active-set solver uses): minimise U'HU/2 + f'U + |sigma|^2/2 + sqrt(softness)
    sum(sigma) subject to |G U + offset| <= bound + sigma / sqrt(softness), sigma >= 0,
    |U - u_centre| <= u_max. Returned in OSQP's form l <= A x <= u."""
    h = np.array(structure["h"])
    g = np.array(structure["g"])
    bound = np.array(structure["bound"])
    n, m = h.shape[0], g.shape[0]
    root = np.sqrt(structure["softness"])
    p = sparse.block_diag([sparse.csc_matrix(h), sparse.eye(m)], format="csc")
    a = sparse.vstack([
        sparse.hstack([sparse.csc_matrix(g), -sparse.eye(m) / root]),
        sparse.hstack([sparse.csc_matrix(g), sparse.eye(m) / root]),
        sparse.hstack([sparse.csc_matrix((m, n)), sparse.eye(m)]),
        sparse.hstack([sparse.eye(n), sparse.csc_matrix((n, m))]),
    ], format="csc")
    return sparse.triu(p, format="csc"), a, n, m, root


def data_vectors(structure, qp, n, m, root):
    bound = np.array(structure["bound"])
    offset = np.array(qp["offset"])
    inf = np.inf * np.ones(m)
    q = np.concatenate([np.array(qp["f"]), root * np.ones(m)])
    centre = np.array(qp.get("u_centre", np.zeros(n)))
    lo = np.concatenate([-inf, -bound - offset, np.zeros(m), centre - structure["u_max"]])
    hi = np.concatenate([bound - offset, inf, inf, centre + structure["u_max"]])
    return q, lo, hi


def solve_all(data):
    """Solves each QP with OSQP, warm-started from the last QP of the same plane. Returns, per
    QP: OSQP's solve time (us), ours (the tick that ran it), our kind, the first-input
    difference relative to the bound, and OSQP's status."""
    structures = {s["plane"]: s for s in data["structure"]}
    solvers = {}
    rows = []
    for qp in data["qps"]:
        s = structures[qp["plane"]]
        if qp["plane"] not in solvers:
            p, a, n, m, root = softened(s, qp)
            q, lo, hi = data_vectors(s, qp, n, m, root)
            solver = osqp.OSQP()
            solver.setup(p, q, a, lo, hi, eps_abs=1e-7, eps_rel=1e-7, polishing=False,
                         warm_starting=True, verbose=False, max_iter=20000)
            solvers[qp["plane"]] = (solver, n, m, root)
        else:
            solver, n, m, root = solvers[qp["plane"]]
            q, lo, hi = data_vectors(s, qp, n, m, root)
            solver.update(q=q, l=lo, u=hi)
        t0 = time.perf_counter()
        result = solver.solve()
        elapsed = (time.perf_counter() - t0) * 1e6
        solved = result.info.status_val in (1, 2)  # solved, solved inaccurate
        diff = abs(result.x[0] - qp["u0"]) / s["u_max"] if solved else np.nan
        rows.append((elapsed, qp["tick_us"], qp["kind"], diff, result.info.status))
    return rows


def summary(label, rows):
    if not rows:
        print(f"  {label}: none")
        return
    theirs = np.array([r[0] for r in rows])
    ours = np.array([r[1] for r in rows], dtype=float)
    diffs = np.array([r[3] for r in rows])
    unsolved = int(np.isnan(diffs).sum())
    print(f"  {label}: {len(rows)} QPs")
    print(f"    OSQP warm-started: median {np.median(theirs):8.1f} us, p99 {np.percentile(theirs, 99):8.1f} us"
          + (f" ({unsolved} not solved)" if unsolved else ""))
    print(f"    ours (the tick that ran the solve): median {np.median(ours):8.1f} us, "
          f"p99 {np.percentile(ours, 99):8.1f} us")
    print(f"    ratio of medians ours / OSQP: {np.median(ours) / np.median(theirs):.3f}")
    if unsolved < len(rows):
        print(f"    largest first-input difference: {np.nanmax(diffs):.2e} of the bound")


def main():
    if not BALLBOT.exists():
        sys.exit(f"{BALLBOT} is missing: run `cargo build --release -p autopilot` first")
    with tempfile.TemporaryDirectory() as tmp:
        out = pathlib.Path(tmp)
        for name, args in RUNS:
            data, report = export(args, out)
            rows = solve_all(data)
            ours = report["mpc"]
            print(f"{name}: {ours['solves']} solves, {ours['constrained']} constrained "
                  f"({ours['clarabel']} by clarabel), {ours['failures']} failed")
            summary("all", rows)
            summary("constrained (active set or clarabel)",
                    [r for r in rows if r[2] != "Unconstrained"])


if __name__ == "__main__":
    main()
