#!/usr/bin/env python3
"""The MPC's constrained ticks against DAQP and OSQP: the QPs our MPC solved during SITL runs of
the stress cases (exported with `ballbot sitl --export-qps`), solved again with

- DAQP (a dual active-set method on the least-distance problem), warm-started through
  `daqp.Model.update`, the state bounds softened natively (`sense = 8`, `rho_soft =
  1 / MPC_SOFT`), timed by DAQP's own C timer (`info["solve_time"]`);
- OSQP (warm-started, eps 1e-7, the softened QP with the slacks as variables, as in
  `bench/mpc_osqp.py`), timed around `solve()`;

and compared with ours: the wall time of the control tick that ran the solves (both planes when
both solved). A tick's figure for DAQP and OSQP is the sum of its planes' solves. Ticks with a
constrained solve only (ours not unconstrained on some plane).

    cargo build --release -p autopilot
    python3 -m venv /tmp/venv-bench && /tmp/venv-bench/bin/pip install -r bench/requirements.txt
    /tmp/venv-bench/bin/python bench/mpc_daqp.py [--ballbot PATH]
"""

import argparse
import collections
import json
import pathlib
import subprocess
import sys
import tempfile
import time

import daqp
import numpy as np
import osqp

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from mpc_osqp import data_vectors, softened  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
W_SOFT = 0.0
CASES = ["smooth-step:y:1.0", "square:1.0:0.3", "circle:0.5:10", "figure-eight:1.0:20"]


def export(ballbot, spec, out):
    qps = out / "qps.json"
    report = out / "report.json"
    subprocess.run([str(ballbot), "sitl", "--track", spec, "--seed", "4", "--export-qps", str(qps),
                    "--report", str(report), "--gcs", "none"], check=True, capture_output=True)
    return json.loads(qps.read_text()), json.loads(report.read_text())


class Daqp:
    def __init__(self, s):
        self.h = np.array(s["h"])
        self.g = np.array(s["g"])
        self.bound = np.array(s["bound"])
        self.n, self.m = self.h.shape[0], self.g.shape[0]
        self.u_max = s["u_max"]
        self.model = None
        self.soft = s["softness"]

    def bounds(self, qp):
        offset = np.array(qp["offset"])
        upper = np.concatenate([self.u_max * np.ones(self.n), self.bound - offset])
        lower = np.concatenate([-self.u_max * np.ones(self.n), -self.bound - offset])
        return upper, lower

    def solve(self, qp):
        f = np.array(qp["f"])
        upper, lower = self.bounds(qp)
        if self.model is None:
            self.model = daqp.Model()
            sense = np.concatenate([np.zeros(self.n), 8 * np.ones(self.m)]).astype(np.int32)
            self.model.setup(self.h, f, self.g, upper, lower, sense)
            settings = self.model.settings  # a copy: set it back whole
            settings["rho_soft"] = 1.0 / self.soft
            settings["w_soft"] = W_SOFT * self.soft
            self.model.settings = settings
        else:
            self.model.update(f=f, bupper=upper, blower=lower)
        x, _, flag, info = self.model.solve()
        return x[0], flag, info["solve_time"] * 1e6


class Osqp:
    def __init__(self, s):
        self.s = s
        self.solver = None

    def solve(self, qp):
        if self.solver is None:
            p, a, self.n, self.m, self.root = softened(self.s, qp)
            q, lo, hi = data_vectors(self.s, qp, self.n, self.m, self.root)
            self.solver = osqp.OSQP()
            self.solver.setup(p, q, a, lo, hi, eps_abs=1e-7, eps_rel=1e-7, polishing=False,
                              warm_starting=True, verbose=False, max_iter=20000)
        else:
            q, lo, hi = data_vectors(self.s, qp, self.n, self.m, self.root)
            self.solver.update(q=q, l=lo, u=hi)
        t0 = time.perf_counter()
        result = self.solver.solve()
        elapsed = (time.perf_counter() - t0) * 1e6
        return result.x[0], result.info.status_val, elapsed


def run(data):
    structures = {s["plane"]: s for s in data["structure"]}
    daqps = {p: Daqp(s) for p, s in structures.items()}
    osqps = {p: Osqp(s) for p, s in structures.items()}
    ticks = collections.OrderedDict()
    for qp in data["qps"]:
        s = structures[qp["plane"]]
        u_d, flag_d, t_d = daqps[qp["plane"]].solve(qp)
        u_o, flag_o, t_o = osqps[qp["plane"]].solve(qp)
        tick = ticks.setdefault(qp["t"], {"ours": qp["tick_us"], "daqp": 0.0, "osqp": 0.0,
                                          "constrained": False, "diff_d": 0.0, "diff_o": 0.0,
                                          "fail_d": 0, "fail_o": 0, "kinds": set()})
        tick["kinds"].add(qp["kind"])
        tick["daqp"] += t_d
        tick["osqp"] += t_o
        tick["constrained"] |= qp["kind"] != "Unconstrained"
        tick["diff_d"] = max(tick["diff_d"], abs(u_d - qp["u0"]) / s["u_max"])
        tick["diff_o"] = max(tick["diff_o"], abs(u_o - qp["u0"]) / s["u_max"])
        tick["fail_d"] += flag_d <= 0
        tick["fail_o"] += flag_o not in (1, 2)
    return [t for t in ticks.values() if t["constrained"]]


def figures(values):
    v = np.array(values, dtype=float)
    return np.median(v), np.percentile(v, 99), v.max()


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--ballbot", default=str(ROOT / "target" / "release" / "ballbot"))
    args = parser.parse_args()
    ballbot = pathlib.Path(args.ballbot)
    if not ballbot.exists():
        sys.exit(f"{ballbot} is missing: run `cargo build --release -p autopilot` first")
    every = []
    with tempfile.TemporaryDirectory() as tmp:
        for spec in CASES:
            data, report = export(ballbot, spec, pathlib.Path(tmp))
            ticks = run(data)
            every += ticks
            mpc = report["mpc"]
            print(f"{spec}: {mpc['solves']} solves, {mpc['constrained']} constrained "
                  f"({mpc['clarabel']} by clarabel), {mpc['failures']} failed; "
                  f"{len(ticks)} constrained ticks")
            summary(ticks)
    print(f"all stress cases: {len(every)} constrained ticks")
    summary(every)


def summary(ticks):
    if not ticks:
        return
    ours = figures([t["ours"] for t in ticks])
    d = figures([t["daqp"] for t in ticks])
    o = figures([t["osqp"] for t in ticks])
    kinds = collections.Counter(k for t in ticks for k in t["kinds"] if k != "Unconstrained")
    print(f"  ours: ticks by constrained solver {dict(kinds)}")
    print(f"  ours (tick): median {ours[0]:7.1f} us, p99 {ours[1]:7.1f} us, max {ours[2]:7.1f} us")
    print(f"  DAQP:        median {d[0]:7.1f} us, p99 {d[1]:7.1f} us, max {d[2]:7.1f} us; "
          f"ours / DAQP: median {ours[0] / d[0]:.2f}, p99 {ours[1] / d[1]:.2f}; "
          f"first input within {max(t['diff_d'] for t in ticks):.1e} of the bound"
          + (f"; {sum(t['fail_d'] for t in ticks)} failed" if any(t['fail_d'] for t in ticks) else ""))
    print(f"  OSQP:        median {o[0]:7.1f} us, p99 {o[1]:7.1f} us, max {o[2]:7.1f} us; "
          f"ours / OSQP: median {ours[0] / o[0]:.3f}, p99 {ours[1] / o[1]:.3f}; "
          f"first input within {max(t['diff_o'] for t in ticks):.1e} of the bound"
          + (f"; {sum(t['fail_o'] for t in ticks)} not solved" if any(t['fail_o'] for t in ticks) else ""))


if __name__ == "__main__":
    main()
