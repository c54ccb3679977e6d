#!/usr/bin/env python3
"""Identification over many seeds: the spread of each identified p against its predicted
standard deviation, and the largest tilt the experiment caused.

For each seed, `ballbot sitl --identify y` records an experiment (the default plant, its noise
seeded), then `ballbot identify` identifies it again offline once per parameter file given with
--identify (so several methods see the very same data). Prints, per experiment design and
method: each p's mean error, its spread over the seeds (sample standard deviation over |truth|),
the mean predicted standard deviation (`p_sigma`), their ratio, and the tilt.

    cargo build --release -p autopilot
    python3 bench/identify_seeds.py --seeds 1-20
    python3 bench/identify_seeds.py --seeds 1-20 --sitl-params designed.toml \\
        --identify method0.toml --identify method1.toml
"""

import argparse
import json
import math
import pathlib
import statistics
import subprocess
import tempfile

ROOT = pathlib.Path(__file__).resolve().parents[1]


def truth_p(report):
    lin = report["truth"]["y"]
    a, b = lin["A"], lin["B"]
    return [a[2][1], a[2][2], b[2], a[3][1], a[3][2], b[3], a[2][3], a[3][3]]


def seeds_of(text):
    lo, _, hi = text.partition("-")
    return list(range(int(lo), int(hi or lo) + 1))


def run(cmd):
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{done.stderr}")
    return done


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", default="1-20")
    ap.add_argument("--ballbot", default=str(ROOT / "target" / "release" / "ballbot"))
    ap.add_argument("--sitl-params", help="parameter file for the recorded runs (the experiment)")
    ap.add_argument("--identify", action="append", default=[],
                    help="parameter file for the offline identification (repeatable; none: the defaults)")
    ap.add_argument("--duration", type=float, default=215.0)
    ap.add_argument("--json", help="write the per-seed results here")
    args = ap.parse_args()
    seeds = seeds_of(args.seeds)
    variants = args.identify or [None]
    rows = {v: [] for v in variants}
    tilts, truth = [], None
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        for seed in seeds:
            exp, rep = tmp / f"exp{seed}.json", tmp / f"rep{seed}.json"
            cmd = [args.ballbot, "sitl", "--identify", "y", "--seed", str(seed),
                   "--duration", str(args.duration), "--experiment", str(exp),
                   "--report", str(rep), "--gcs", "none", "--log", "none"]
            if args.sitl_params:
                cmd += ["--params", args.sitl_params]
            run(cmd)
            report = json.loads(rep.read_text())
            truth = truth_p(report)
            tilts.append(report["balance"]["max_abs_tilt_deg"])
            for v in variants:
                out = tmp / f"id{seed}"
                cmd = [args.ballbot, "identify", str(exp), "--out", str(out)]
                if v:
                    cmd += ["--params", v]
                run(cmd)
                rows[v].append(json.loads((out / "identification.json").read_text())[0])
    print(f"seeds {seeds[0]}-{seeds[-1]}, experiment: {args.sitl_params or 'defaults'}; "
          f"max tilt over the runs {max(tilts):.2f} deg (mean of each run's max {statistics.mean(tilts):.2f})")
    for v in variants:
        ids = rows[v]
        print(f"\nidentification: {v or 'defaults'} (method {ids[0].get('method', '?')}), "
              f"compute {statistics.median(i['seconds'] for i in ids) * 1e3:.1f} ms median, "
              f"{sum(i['accepted'] for i in ids)}/{len(ids)} accepted")
        print("| p | truth | mean error | spread (observed) | predicted sd (mean) | observed / predicted |")
        print("|---|---|---|---|---|---|")
        for k in range(8):
            est = [i["p"][k] for i in ids]
            t = abs(truth[k])
            spread = statistics.stdev(est) / t
            bias = (statistics.mean(est) - truth[k]) / t
            sig = [i["p_sigma"][k] for i in ids if i.get("p_sigma")]
            predicted = statistics.mean(sig) / t if sig else math.nan
            print(f"| p{k + 1} | {truth[k]:.5g} | {100 * bias:+.2f} % | {100 * spread:.2f} % | "
                  f"{100 * predicted:.2f} % | {spread / predicted:.2f} |")
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(
            {"seeds": seeds, "truth": truth, "max_tilt_deg": tilts,
             "identifications": {str(v): rows[v] for v in variants}}))


if __name__ == "__main__":
    main()
