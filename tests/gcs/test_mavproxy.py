"""The ground-station endpoint against MAVProxy 1.8.75, headless.

What MAVProxy shows as the mode (read in its source and pymavlink 2.4.50's): on every vehicle
HEARTBEAT pymavlink sets `flightmode = mavutil.mode_string_v10(msg)`, and MAVProxy's link
module prints "Mode <flightmode>" when it changes (at most every 2 s), "ARMED"/"DISARMED", and
"online system N" on the first heartbeat. For an autopilot that is not PX4 with
CUSTOM_MODE_ENABLED, mode_string_v10 looks custom_mode up in the ArduPilot table for the
MAV_TYPE alone (`mode_mapping_bynumber(msg.type)`), whatever `autopilot` says. For
MAV_TYPE_GROUND_ROVER that is ArduRover's table, so MAVProxy calls our modes by ArduRover's
names: IDLE (0) "MANUAL", BALANCE (1) "ACRO", IDENTIFY (2) "LEARNING", LQR (3) "STEERING",
TRACK (4) "HOLD", FALLEN (5) "LOITER". Neither MAVProxy 1.8.75 nor pymavlink reads
AVAILABLE_MODES or CURRENT_MODE (no reference in their sources), so it cannot learn our names.
The tests check what MAVProxy really prints, and that our mode's own name reaches it: every
mode change sends a STATUSTEXT ("mode BALANCE"), which MAVProxy prints.

`--cmd` commands run once at start-up, before the link has a peer (udpin learns the address from
the first packet), so arming is typed on MAVProxy's standard input (a pipe, no terminal).
"""

import os
import queue
import re
import subprocess
import sys
import threading
import time

import pytest

from conftest import free_udp_port, stop_process

MAVPROXY_NAME = {0: "MANUAL", 1: "ACRO", 2: "LEARNING", 3: "STEERING", 4: "HOLD", 5: "LOITER"}


def mavproxy_cmd():
    exe = os.path.join(os.path.dirname(sys.executable), "mavproxy.py")
    if not os.path.exists(exe):
        pytest.skip("mavproxy.py is not installed (pip install --no-deps -r "
                    "tests/gcs/requirements-nodeps.txt)")
    return [sys.executable, exe]


class MavProxy:
    def __init__(self, port, tmp_path, interactive):
        args = mavproxy_cmd() + [f"--master=udpin:127.0.0.1:{port}", "--no-state",
                                 "--state-basedir", str(tmp_path), "--source-system", "255"]
        if not interactive:
            args += ["--non-interactive"]
        env = dict(os.environ, PYTHONUNBUFFERED="1", MAVLINK20="1")
        self.proc = subprocess.Popen(args, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, cwd=tmp_path, env=env, text=True)
        self.lines = []
        self.matched = 0
        self._q = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.proc.stdout:
            self._q.put(line.rstrip("\n"))
        self._q.put(None)

    def expect(self, text, timeout):
        """The next line (after the last one matched) holding `text` as whole words."""
        pattern = re.compile(r"(?<![A-Za-z])" + re.escape(text) + r"(?![A-Za-z])")
        while self.matched < len(self.lines):
            line = self.lines[self.matched]
            self.matched += 1
            if pattern.search(line):
                return line
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                line = self._q.get(timeout=max(0.01, deadline - time.monotonic()))
            except queue.Empty:
                break
            if line is None:
                break
            self.lines.append(line)
            self.matched = len(self.lines)
            if pattern.search(line):
                return line
        out = "\n".join(self.lines[-60:])
        pytest.fail(f"MAVProxy never printed {text!r} within {timeout} s; its output:\n{out}")

    def send(self, command):
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()

    def stop(self):
        stop_process(self.proc)


@pytest.fixture
def mavproxy(tmp_path):
    started = []

    def start(port, interactive=False):
        m = MavProxy(port, tmp_path, interactive)
        started.append(m)
        return m

    yield start
    for m in started:
        m.stop()


def test_mavproxy_connects_headless_and_shows_the_mode(start_ballbot, mavproxy):
    port = free_udp_port()
    mp = mavproxy(port)  # listens first
    start_ballbot(port)
    mp.expect("online system 1", 20.0)
    mp.expect(f"Mode {MAVPROXY_NAME[0]}", 10.0)  # IDLE, by ArduRover's name for 0


def test_mavproxy_arms_and_shows_balance(start_ballbot, mavproxy):
    port = free_udp_port()
    mp = mavproxy(port, interactive=True)
    start_ballbot(port)
    mp.expect("online system 1", 20.0)
    mp.expect(f"Mode {MAVPROXY_NAME[0]}", 10.0)
    mp.send("arm throttle")  # COMMAND_LONG MAV_CMD_COMPONENT_ARM_DISARM, param1 = 1
    mp.expect("ARMED", 10.0)
    # Our own name comes in the STATUSTEXT every mode change sends (MAVProxy prints them).
    mp.expect("mode BALANCE", 10.0)
    mp.expect(f"Mode {MAVPROXY_NAME[1]}", 10.0)  # BALANCE, by ArduRover's name for 1
    mp.send("disarm")
    mp.expect("DISARMED", 10.0)
