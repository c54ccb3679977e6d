#!/usr/bin/env python3
"""The MPC's constrained ticks against DAQP and OSQP: the QPs our MPC solved during SITL runs of
the stress cases (the 1 m step in 3 s and in 1 s, a square and a circle faster than the speed
bound, a figure-eight; exported with `ballbot sitl --export-qps`), solved again with

- DAQP (a dual active-set method on the least-distance problem), warm-started through
  `daqp.Model.update`, timed by DAQP's own C timer (`info["solve_time"]`), in two set-ups:
  - on our QP exactly (the like-for-like peer): the slacks as variables, scaled as in
    `bench/mpc_osqp.py` (`sigma = sqrt(MPC_SOFT) slack`, `sigma >= 0` as simple bounds), every
    row hard; its first inputs agree with ours to about 1e-14 of the bound;
  - with the state bounds softened natively (`sense = 8`, `rho_soft = 1 / MPC_SOFT`): fewer
    variables, but a different QP. DAQP prices a soft row's violation quadratically only, where
    ours adds the linear term that keeps a feasible bound exact (an exact penalty), so its first
    inputs differ from ours and OSQP's by up to about 0.8 of the bound on some ticks; shown for
    reference, not as the ratio;
- OSQP (warm-started, eps 1e-7, the softened QP with the slacks as variables, as in
  `bench/mpc_osqp.py`), timed around `solve()`;

and compared with ours: the wall time of the control tick that ran the solves (both planes when
both solved). A tick's figure for DAQP and OSQP is the sum of its planes' solves. Ticks with a
constrained solve only (ours not unconstrained on some plane).

    cargo build --release -p autopilot
    python3 -m venv /tmp/venv-bench && /tmp/venv-bench/bin/pip install -r bench/requirements.txt
    /tmp/venv-bench/bin/python bench/mpc_daqp.py [--ballbot PATH]

On a shared machine a preemption can put milliseconds into one tick (ours) or one solve (DAQP's);
for the maximum, run the whole script at real-time priority, as a robot's control loop runs:
`chrt -f 50 /tmp/venv-bench/bin/python bench/mpc_daqp.py` (as root; SITL inherits it).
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
CASES = ["smooth-step:y:1.0", "smooth-step:y:1.0:1", "square:1.0:0.3", "circle:0.5:10", "figure-eight:1.0:20"]


def export(ballbot, spec, out):
    qps = out / "qps.json"
    report = out / "report.json"
    # Followed as given (MPC_REF_SPEED = 0): slowed to the bound, as by default, they would not
    # make the bounds bind.
    params = ROOT / "bench" / "as-given.toml"
    subprocess.run([str(ballbot), "sitl", "--track", spec, "--seed", "4", "--export-qps", str(qps),
                    "--report", str(report), "--gcs", "none", "--params", str(params)],
                   check=True, capture_output=True)
    return json.loads(qps.read_text()), json.loads(report.read_text())


class DaqpExact:
    """DAQP on our softened QP in the variables [U, sigma]: minimise U'HU/2 + f'U + |sigma|^2/2 +
    sqrt(softness) sum(sigma) subject to G U - sigma / sqrt(softness) <= bound - offset, G U +
    sigma / sqrt(softness) >= -bound - offset, |U - u_centre| <= u_max, sigma >= 0 (the last two
    as DAQP's simple bounds)."""

    def __init__(self, s):
        h = np.array(s["h"])
        self.g = np.array(s["g"])
        self.bound = np.array(s["bound"])
        self.n, self.m = h.shape[0], self.g.shape[0]
        self.u_max = s["u_max"]
        self.root = np.sqrt(s["softness"])
        n, m = self.n, self.m
        self.h = np.block([[h, np.zeros((n, m))], [np.zeros((m, n)), np.eye(m)]])
        self.a = np.vstack([np.hstack([self.g, -np.eye(m) / self.root]),
                            np.hstack([self.g, np.eye(m) / self.root])])
        self.model = None

    def data(self, qp):
        offset = np.array(qp["offset"])
        inf = 1e30 * np.ones(self.m)
        f = np.concatenate([np.array(qp["f"]), self.root * np.ones(self.m)])
        centre = np.array(qp.get("u_centre", np.zeros(self.n)))
        upper = np.concatenate([centre + self.u_max, inf, self.bound - offset, inf])
        lower = np.concatenate([centre - self.u_max, np.zeros(self.m), -inf,
                                -self.bound - offset])
        return f, upper, lower

    def solve(self, qp):
        f, upper, lower = self.data(qp)
        if self.model is None:
            self.model = daqp.Model()
            sense = np.zeros(len(upper), dtype=np.int32)
            self.model.setup(self.h, f, self.a, upper, lower, sense)
        else:
            self.model.update(f=f, bupper=upper, blower=lower)
        x, _, flag, info = self.model.solve()
        return x[0], flag, info["solve_time"] * 1e6


class DaqpNative:
    """DAQP with the state bounds as its own soft constraints (a different penalty, see above)."""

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
        centre = np.array(qp.get("u_centre", np.zeros(self.n)))
        upper = np.concatenate([centre + self.u_max, self.bound - offset])
        lower = np.concatenate([centre - self.u_max, -self.bound - offset])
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


PEERS = {"DAQP": DaqpExact, "DAQP native soft": DaqpNative, "OSQP": Osqp}
RATIO_PEERS = ("DAQP", "OSQP")  # the peers that solve our QP: their first inputs agree with ours


def run(data):
    structures = {s["plane"]: s for s in data["structure"]}
    solvers = {name: {p: peer(s) for p, s in structures.items()} for name, peer in PEERS.items()}
    ticks = collections.OrderedDict()
    for qp in data["qps"]:
        s = structures[qp["plane"]]
        tick = ticks.setdefault(qp["t"], {
            "ours": qp["tick_us"], "constrained": False, "kinds": set(),
            "peers": {name: {"us": 0.0, "diff": 0.0, "fail": 0} for name in PEERS}})
        tick["kinds"].add(qp["kind"])
        tick["constrained"] |= qp["kind"] != "Unconstrained"
        for name, planes in solvers.items():
            u, flag, us = planes[qp["plane"]].solve(qp)
            peer = tick["peers"][name]
            peer["us"] += us
            peer["diff"] = max(peer["diff"], abs(u - qp["u0"]) / s["u_max"])
            # DAQP: exit flag > 0 is solved; OSQP: status 1 solved, 2 solved inaccurate.
            peer["fail"] += (flag not in (1, 2)) if name == "OSQP" else (flag <= 0)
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
    kinds = collections.Counter(k for t in ticks for k in t["kinds"] if k != "Unconstrained")
    print(f"  ours: ticks by constrained solver {dict(kinds)}")
    print(f"  {'ours (tick)':17} median {ours[0]:7.1f} us, p99 {ours[1]:7.1f} us, "
          f"max {ours[2]:7.1f} us")
    for name in PEERS:
        fig = figures([t["peers"][name]["us"] for t in ticks])
        diff = max(t["peers"][name]["diff"] for t in ticks)
        failed = sum(t["peers"][name]["fail"] for t in ticks)
        line = (f"  {name:17} median {fig[0]:7.1f} us, p99 {fig[1]:7.1f} us, max {fig[2]:7.1f} us; "
                f"first input within {diff:.1e} of the bound")
        if name in RATIO_PEERS:
            line += f"; ours / {name}: median {ours[0] / fig[0]:.2f}, p99 {ours[1] / fig[1]:.2f}"
        if failed:
            line += f"; {failed} failed"
        print(line)


if __name__ == "__main__":
    main()
