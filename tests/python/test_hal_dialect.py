"""The HAL dialect against the real pymavlink: mavgen accepts hal/mavlink/ballbot.xml (the
firmware's C headers come from it), and frames the emulated microcontroller sends decode with
the Python bindings mavgen makes, while motor commands pymavlink encodes drive it."""

import importlib.util
import os
import pathlib
import socket
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
XML = ROOT / "hal" / "mavlink" / "ballbot.xml"
BIN_DIR = pathlib.Path(os.environ.get("BALLBOT_BIN_DIR", ROOT / "target" / "debug"))


def mavgen(lang, output):
    subprocess.run(
        [sys.executable, "-m", "pymavlink.tools.mavgen", f"--lang={lang}",
         "--wire-protocol=2.0", f"--output={output}", str(XML)],
        check=True, capture_output=True, text=True)


@pytest.fixture(scope="module")
def dialect(tmp_path_factory):
    out = tmp_path_factory.mktemp("gen") / "ballbot.py"
    mavgen("Python3", out)
    spec = importlib.util.spec_from_file_location("ballbot_dialect", out)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_mavgen_generates_c_headers(tmp_path):
    mavgen("C", tmp_path)
    header = tmp_path / "ballbot" / "mavlink_msg_ballbot_sensor.h"
    assert header.exists()
    text = header.read_text()
    assert "MAVLINK_MSG_ID_BALLBOT_SENSOR 42000" in text
    assert (tmp_path / "ballbot" / "mavlink_msg_ballbot_motor.h").exists()


def test_the_emulator_speaks_the_dialect_pymavlink_generates(dialect):
    sim = subprocess.Popen(
        [str(BIN_DIR / "ballbot-hal-sim"), "--udp", "127.0.0.1:0", "--lockstep", "--seed", "3"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        address = sim.stdout.readline().strip()
        assert address.startswith("udpin:127.0.0.1:"), address
        port = int(address.rsplit(":", 1)[1])
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.settimeout(5.0)
        mav = dialect.MAVLink(None, srcSystem=1, srcComponent=1)
        heartbeat = mav.heartbeat_encode(dialect.MAV_TYPE_GROUND_ROVER, dialect.MAV_AUTOPILOT_GENERIC, 0, 0, 0)
        sock.sendto(heartbeat.pack(mav), ("127.0.0.1", port))
        times = []
        while len(times) < 20:
            data, _ = sock.recvfrom(1024)
            for msg in mav.parse_buffer(data) or []:
                if msg.get_type() != "BALLBOT_SENSOR":
                    continue
                assert msg.status & dialect.BALLBOT_SENSOR_STATUS_HELD, "held until the motors are on"
                assert msg.status & dialect.BALLBOT_SENSOR_STATUS_IMU_OK
                assert abs(msg.tilt_x) < 0.01 and abs(msg.tilt_y) < 0.01
                if not times or msg.time_usec != times[-1]:
                    times.append(msg.time_usec)
                    # Answer in lockstep: motors off; the emulator steps one frame.
                    reply = mav.ballbot_motor_encode(msg.time_usec, [0.0, 0.0, 0.0], 0)
                    sock.sendto(reply.pack(mav), ("127.0.0.1", port))
        steps = {b - a for a, b in zip(times, times[1:])}
        assert steps == {5000}, f"one 5 ms frame per answer, got steps {steps}"
    finally:
        sim.kill()
        sim.wait()
