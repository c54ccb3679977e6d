#!/usr/bin/env python3
"""Prints the tracking table of docs/tracking.md: `ballbot sitl --track SPEC` for each path
(default: issue 13's, seed 4), as a Markdown table of the figures the run report gives.

    cargo build --release -p autopilot --bin ballbot
    python3 scripts/tracking_table.py                          # issue 13's table, defaults
    python3 scripts/tracking_table.py --params params/paper-mpc.toml
    python3 scripts/tracking_table.py --set MPC_EST=0 --set MPC_R=0.3 circle:0.5:30

Standard library only. Cross-track error is the distance to the path (closed paths and
waypoints) or to the reference (steps, hold) from the path's start, one second into TRACK;
speed and tilt are the plant's own (SITL), speed per axis (what MPC_SPEED_MAX bounds).
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

PATHS = [
    "square:1.0:0.1",
    "circle:0.5:30",
    "figure-eight:0.5:40",
    "waypoints:0.1:1:0.5,0:0.8,0.4:0.2,0.6",
    "waypoints:0.13:0:0.3,0.1:0.5,-0.2:0.9,0.4:0.1,0.5",
    "figure-eight:1.0:40",
    "square:1.0:0.3",
    "circle:0.5:10",
    "circle:0.1:5",
    "figure-eight:0.1:5",
]


def run(binary, spec, seed, params, plant):
    with tempfile.TemporaryDirectory() as tmp:
        report = os.path.join(tmp, "report.json")
        cmd = [binary, "sitl", "--track", spec, "--seed", str(seed), "--gcs", "none",
               "--log", "none", "--report", report]
        if params:
            cmd += ["--params", params]
        if plant:
            cmd += ["--plant", plant]
        done = subprocess.run(cmd, capture_output=True, text=True)
        if done.returncode != 0:
            sys.exit(f"{' '.join(cmd)} failed:\n{done.stderr[:2000]}")
        with open(report) as f:
            return json.load(f)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("paths", nargs="*", default=PATHS)
    ap.add_argument("--seed", type=int, default=4)
    ap.add_argument("--params", help="parameter file (TOML)")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="a parameter on top of --params (repeatable)")
    ap.add_argument("--plant", help="plant file (TOML)")
    ap.add_argument("--bin", default=os.path.join(ROOT, "target", "release", "ballbot"))
    args = ap.parse_args()
    params = args.params
    tmp = None
    if args.set:
        # NAME = value lines, those of --set replacing the file's.
        values = {}
        if params:
            with open(params) as f:
                for line in f:
                    line = line.split("#", 1)[0].strip()
                    if "=" in line:
                        name, _, value = line.partition("=")
                        values[name.strip()] = value.strip()
        for item in args.set:
            name, _, value = item.partition("=")
            values[name.strip()] = value.strip()
        tmp = tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False)
        tmp.write("".join(f"{k} = {v}\n" for k, v in values.items()))
        tmp.close()
        params = tmp.name
    print("| path | RMS cross-track | max | max speed (axis) | max tilt | slowed |")
    print("|---|---|---|---|---|---|")
    try:
        for spec in args.paths:
            r = run(args.bin, spec, args.seed, params, args.plant)
            t = r["tracking"][-1]
            slowed = r.get("slowed_references", [])
            note = "-"
            if slowed:
                s = slowed[0]
                by_speed = s["allowed_mps"] > 0 and \
                    s["asked_mps"] / s["allowed_mps"] >= s["factor"] * (1 - 1e-12)
                asks = (f"{s['asked_mps']:.3f} m/s" if by_speed
                        else f"{s.get('asked_mps2', float('nan')):.3f} m/s^2")
                note = (f"{s['factor']:.2f}x (asks {asks})" if s["factor"] > 1
                        else f"as given (asks {s['asked_mps']:.3f} m/s)")
            print(f"| `{spec}` | {t['rms_error_m'] * 1e3:.2f} mm | {t['max_error_m'] * 1e3:.2f} mm "
                  f"| {t.get('max_plane_speed_mps', float('nan')):.3f} m/s "
                  f"| {t['max_abs_tilt_deg']:.2f} deg | {note} |", flush=True)
    finally:
        if tmp:
            os.unlink(tmp.name)


if __name__ == "__main__":
    main()
