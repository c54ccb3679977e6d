"""Ground-station load against the control loop.

Runs the emulated microcontroller (`ballbot-hal-sim --udp`, real time) and `ballbot run` on it
balancing with the double loop, with two ground-station endpoints, twice: quiet (the two ground
stations only listen and send their heartbeats), and flooded (one of them sends 5,000
PARAM_REQUEST_READ a second, pymavlink-encoded, and reads the answers). Prints, for each run,
the control tick's p50/p99 from the run report and the HAL answer latency (frame sent to motor
command received, measured by the emulator), so the two can be compared as ratios.

    cargo build --release -p autopilot -p hal
    .venv/bin/python bench/gcs_load.py [--seconds 20]

Needs pymavlink (tests/gcs/requirements.txt). Every wait has a deadline.
"""

import argparse
import json
import os
import pathlib
import re
import socket
import subprocess
import sys
import tempfile
import threading
import time

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
BIN = pathlib.Path(os.environ.get("BALLBOT_BIN_DIR", ROOT / "target" / "release"))


def free_port():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def read_line(proc, what, timeout):
    """The first line of `proc`'s stdout, within `timeout` s."""
    out = []

    def reader():
        out.append(proc.stdout.readline())

    t = threading.Thread(target=reader, daemon=True)
    t.start()
    t.join(timeout)
    if not out or not out[0]:
        sys.exit(f"{what} printed nothing within {timeout} s")
    return out[0].strip()


class Station:
    """A pymavlink ground station on udpin:PORT that sends its heartbeat once a second and,
    if asked, floods PARAM_REQUEST_READ."""

    def __init__(self, port, flood_hz=0):
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255)
        self.flood_hz = flood_hz
        self.stop = threading.Event()
        self.sent = 0
        self.answers = 0
        self.thread = threading.Thread(target=self.run, daemon=True)

    def start(self):
        self.thread.start()

    def run(self):
        # Wait for the vehicle's first heartbeat (udpin learns the peer from it).
        if self.conn.wait_heartbeat(timeout=10) is None:
            print("no heartbeat from the vehicle in 10 s", file=sys.stderr)
            return
        next_beat = time.monotonic()
        period = 1.0 / self.flood_hz if self.flood_hz else None
        next_send = time.monotonic()
        while not self.stop.is_set():
            now = time.monotonic()
            if now >= next_beat:
                self.conn.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS,
                                             mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                next_beat += 1.0
            if period:
                # Send in bursts of 10 to keep Python's overhead off the rate.
                while next_send <= now:
                    for _ in range(10):
                        self.conn.mav.param_request_read_send(1, 1, b"BAL_KP", -1)
                    self.sent += 10
                    next_send += 10 * period
            while True:
                m = self.conn.recv_match(blocking=False)
                if m is None:
                    break
                if m.get_type() == "PARAM_VALUE":
                    self.answers += 1
            time.sleep(0.0005)

    def close(self):
        self.stop.set()
        self.thread.join(5)
        self.conn.close()


def one_run(seconds, flood_hz, workdir):
    sim = subprocess.Popen([str(BIN / "ballbot-hal-sim"), "--udp", "127.0.0.1:0",
                            "--duration", str(seconds + 5)],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    hal = read_line(sim, "ballbot-hal-sim", 10)
    hal = hal.replace("udpin:", "udp:")
    ports = [free_port(), free_port()]
    stations = [Station(ports[0], flood_hz), Station(ports[1])]
    for s in stations:
        s.start()
    report = pathlib.Path(workdir) / f"report-{flood_hz}.json"
    run = subprocess.run([str(BIN / "ballbot"), "run", "--hal", hal, "--balance", "pid",
                          "--duration", str(seconds), "--report", str(report),
                          "--gcs", f"udpout:127.0.0.1:{ports[0]}",
                          "--gcs", f"udpout:127.0.0.1:{ports[1]}"],
                         capture_output=True, text=True, timeout=seconds + 60)
    for s in stations:
        s.close()
    try:
        _, err = sim.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        sim.kill()
        _, err = sim.communicate()
    if run.returncode != 0:
        sys.exit(f"ballbot run failed:\n{run.stdout}\n{run.stderr}")
    r = json.loads(report.read_text())
    m = re.search(r"median (\d+) us, p99 (\d+) us, max (\d+) us", err)
    if not m:
        sys.exit(f"no latency line from the emulator:\n{err}")
    return {
        "tick_p50_us": r["tick"]["us_p50"],
        "tick_p99_us": r["tick"]["us_p99"],
        "answer_p50_us": int(m.group(1)),
        "answer_p99_us": int(m.group(2)),
        "answer_max_us": int(m.group(3)),
        "max_tilt_deg": r["balance"]["max_abs_tilt_deg"],
        "params_sent": stations[0].sent,
        "params_answered": stations[0].answers,
        "links": run.stdout.strip().splitlines()[-2:],
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--rate", type=float, default=5000.0, help="PARAM_REQUEST_READ per second")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        quiet = one_run(args.seconds, 0, tmp)
        flooded = one_run(args.seconds, args.rate, tmp)
    print(f"{'':28} {'quiet':>10} {'flooded':>10} {'ratio':>7}")
    for key in ("tick_p50_us", "tick_p99_us", "answer_p50_us", "answer_p99_us",
                "answer_max_us", "max_tilt_deg"):
        q, f = quiet[key], flooded[key]
        print(f"{key:28} {q:10.2f} {f:10.2f} {f / q if q else float('nan'):7.2f}")
    secs = args.seconds
    print(f"flood: {flooded['params_sent'] / secs:.0f} PARAM_REQUEST_READ/s sent, "
          f"{flooded['params_answered'] / secs:.0f} PARAM_VALUE/s received")
    for line in flooded["links"]:
        print(line)


if __name__ == "__main__":
    main()
