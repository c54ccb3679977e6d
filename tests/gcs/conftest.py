"""Fixtures for the ground-station interop tests: start `ballbot sitl` with its MAVLink
ground-station endpoint pointed at a free local UDP port, and talk to it as a ground station.

The system under test is `$BALLBOT_BIN_DIR/ballbot` (default `<repo>/target/debug`), run as

    ballbot sitl --speed 1.0 --idle --gcs udpout:127.0.0.1:PORT [--gcs-key FILE] [--params FILE]

It sends MAVLink 2 as system 1, component 1 to PORT, where the client listens (`udpin`), and
answers whoever talks to it. Its stdout and stderr go to files; a failing test shows them.
The process is killed at teardown.
"""

import os

# Before pymavlink is imported: use the MAVLink 2 dialect from the start (AVAILABLE_MODES,
# CURRENT_MODE and the 24-bit message ids need it, and signing set up before the first v2
# frame would otherwise be dropped by pymavlink's v1 -> v2 switch).
os.environ.setdefault("MAVLINK20", "1")

import pathlib  # noqa: E402
import socket  # noqa: E402
import subprocess  # noqa: E402
import time  # noqa: E402
import tomllib  # noqa: E402

import pytest  # noqa: E402
from pymavlink import mavutil  # noqa: E402

# pymavlink 2.4.50 has AVAILABLE_MODES (435) and CURRENT_MODE (436) in development.xml, not in
# common.xml; the development dialect includes common.
mavutil.set_dialect("development")
mavlink = mavutil.mavlink

ROOT = pathlib.Path(__file__).resolve().parents[2]
HERE = pathlib.Path(__file__).resolve().parent
BIN_DIR = pathlib.Path(os.environ.get("BALLBOT_BIN_DIR", ROOT / "target" / "debug"))
BALLBOT = BIN_DIR / "ballbot"
MODEL_FILE = HERE / "model.toml"

SYSID = 1
COMPID = 1
GCS_SYSID = 255
GCS_COMPID = mavlink.MAV_COMP_ID_MISSIONPLANNER  # 190

# custom_mode numbers of the autopilot's modes
IDLE, BALANCE, IDENTIFY, LQR, TRACK, FALLEN = 0, 1, 2, 3, 4, 5
MODE_NAMES = {IDLE: "IDLE", BALANCE: "BALANCE", IDENTIFY: "IDENTIFY", LQR: "LQR",
              TRACK: "TRACK", FALLEN: "FALLEN"}


def free_udp_port():
    """A UDP port nobody listens on right now (bound to port 0 and released)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def stop_process(proc):
    """Ends a child process: SIGTERM, then SIGKILL after 5 s."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)


def tail(path, limit=8000):
    try:
        text = pathlib.Path(path).read_text(errors="replace")
    except OSError as e:
        return f"<cannot read {path}: {e}>"
    return text if len(text) <= limit else "...\n" + text[-limit:]


class Ballbot:
    """One `ballbot sitl` process."""

    def __init__(self, port, workdir, gcs_key=None, params=None, extra=()):
        if not BALLBOT.exists():
            pytest.fail(f"no autopilot binary at {BALLBOT} (set BALLBOT_BIN_DIR)")
        self.port = port
        self.args = [str(BALLBOT), "sitl", "--speed", "1.0", "--idle",
                     "--gcs", f"udpout:127.0.0.1:{port}"]
        if gcs_key is not None:
            self.args += ["--gcs-key", str(gcs_key)]
        if params is not None:
            self.args += ["--params", str(params)]
        self.args += list(extra)
        self.stdout_path = pathlib.Path(workdir) / f"ballbot-{port}.stdout"
        self.stderr_path = pathlib.Path(workdir) / f"ballbot-{port}.stderr"
        self._stdout = open(self.stdout_path, "wb")
        self._stderr = open(self.stderr_path, "wb")
        self.started = time.monotonic()
        self.proc = subprocess.Popen(self.args, stdin=subprocess.DEVNULL, stdout=self._stdout,
                                     stderr=self._stderr, cwd=workdir)

    def check_alive(self):
        code = self.proc.poll()
        if code is not None:
            pytest.fail(f"ballbot exited with code {code}\nargs: {self.args}\n"
                        f"stderr:\n{tail(self.stderr_path)}")

    def stop(self):
        stop_process(self.proc)
        self._stdout.close()
        self._stderr.close()

    def report(self):
        return (f"args: {' '.join(self.args)}\nexit code: {self.proc.poll()}\n"
                f"--- stderr ---\n{tail(self.stderr_path)}\n"
                f"--- stdout ---\n{tail(self.stdout_path, 3000)}")


class Gcs:
    """A pymavlink ground station listening on PORT for one ballbot.

    Every wait goes through `recv`, which also sends this ground station's HEARTBEAT once a
    second while `self.heartbeats` is true (the failsafe test turns it off)."""

    BACKLOG_S = 5.0

    def __init__(self, port, ballbot=None):
        self.port = port
        self.ballbot = ballbot
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}",
                                               source_system=GCS_SYSID,
                                               source_component=GCS_COMPID,
                                               dialect="development")
        self.conn.target_system = SYSID
        self.conn.target_component = COMPID
        self.mav = self.conn.mav
        self.heartbeats = True
        self._last_hb_sent = 0.0
        self.peer_known = False
        self.statustexts = []  # (receive time, text) of every STATUSTEXT seen
        self.backlog = []  # (receive time, msg) passed over by waits, for `since`
        self.sent_at = 0.0  # when the last command/param/mission message was sent

    # -- sending --------------------------------------------------------------------------

    def send_heartbeat(self):
        self.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                mavlink.MAV_STATE_ACTIVE)
        self._last_hb_sent = time.monotonic()

    def _pump(self):
        if self.heartbeats and self.peer_known and time.monotonic() - self._last_hb_sent >= 1.0:
            self.send_heartbeat()

    def command_long(self, command, *params, confirmation=0):
        self.sent_at = time.monotonic()
        p = list(params) + [0.0] * (7 - len(params))
        self.mav.command_long_send(SYSID, COMPID, command, confirmation, *p)

    def command_int(self, command, p1=0.0, p2=0.0, p3=0.0, p4=0.0, x=0, y=0, z=0.0,
                    frame=mavlink.MAV_FRAME_GLOBAL):
        self.sent_at = time.monotonic()
        self.mav.command_int_send(SYSID, COMPID, frame, command, 0, 0, p1, p2, p3, p4, x, y, z)

    # -- receiving ------------------------------------------------------------------------

    def recv(self, types, timeout, cond=None, what=None, fail=True, since=None):
        """The next message of `types` (a name or list of names) from the autopilot for which
        `cond(msg)` holds, within `timeout` seconds; fails saying what never came.

        With `since` (a time.monotonic() value, e.g. `self.sent_at`), a matching message that
        arrived after that time but was passed over by an earlier wait (say a COMMAND_ACK that
        came before the MESSAGE_INTERVAL we waited for) is taken from the backlog first."""
        if isinstance(types, str):
            types = [types]
        if since is not None:
            for i, (t, msg) in enumerate(self.backlog):
                if t >= since and msg.get_type() in types and (cond is None or cond(msg)):
                    del self.backlog[i]
                    return msg
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                break
            self._pump()
            msg = self.conn.recv_match(blocking=True, timeout=min(left, 0.2))
            if self.ballbot is not None:
                self.ballbot.check_alive()
            if msg is None or msg.get_type() == "BAD_DATA":
                continue
            if msg.get_srcSystem() != SYSID or msg.get_srcComponent() != COMPID:
                continue
            now = time.monotonic()
            if not self.peer_known:
                self.peer_known = True
                self.send_heartbeat()
            if msg.get_type() == "STATUSTEXT":
                self.statustexts.append((now, msg.text))
            if msg.get_type() in types and (cond is None or cond(msg)):
                return msg
            self.backlog.append((now, msg))
            while self.backlog and now - self.backlog[0][0] > self.BACKLOG_S:
                self.backlog.pop(0)
        if fail:
            extra = f"\n{self.ballbot.report()}" if self.ballbot is not None else ""
            pytest.fail(f"no {what or '/'.join(types)} within {timeout} s{extra}")
        return None

    def collect(self, types, duration, cond=None):
        """Every message of `types` that arrives within `duration` seconds."""
        out = []
        deadline = time.monotonic() + duration
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                return out
            m = self.recv(types, left, cond=cond, fail=False)
            if m is not None:
                out.append(m)

    def heartbeat(self, timeout=3.0, cond=None, what=None):
        return self.recv("HEARTBEAT", timeout, cond=cond, what=what)

    def wait_connected(self, timeout=2.0):
        return self.heartbeat(timeout, what="HEARTBEAT from system 1 component 1")

    def ack(self, command, timeout=3.0):
        return self.recv("COMMAND_ACK", timeout, cond=lambda m: m.command == command,
                         since=self.sent_at,
                         what=f"COMMAND_ACK for command {command}")

    def command_accepted(self, command, *params, timeout=3.0):
        self.command_long(command, *params)
        a = self.ack(command, timeout)
        assert a.result == mavlink.MAV_RESULT_ACCEPTED, \
            f"command {command} answered with result {a.result}, not ACCEPTED"
        return a

    def request_message(self, msg_id, msg_type, p2=0.0, timeout=3.0, use_int=False):
        if use_int:
            self.command_int(mavlink.MAV_CMD_REQUEST_MESSAGE, float(msg_id), p2)
        else:
            self.command_long(mavlink.MAV_CMD_REQUEST_MESSAGE, float(msg_id), p2)
        return self.recv(msg_type, timeout, since=self.sent_at,
                         what=f"{msg_type} after REQUEST_MESSAGE({msg_id})")

    def statustext_matching(self, pred, timeout, what, since=0.0):
        """A STATUSTEXT received after `since` whose text satisfies `pred`."""
        deadline = time.monotonic() + timeout
        while True:
            for t, text in self.statustexts:
                if t >= since and pred(text):
                    return text
            left = deadline - time.monotonic()
            if left <= 0:
                seen = [text for t, text in self.statustexts if t >= since]
                pytest.fail(f"no {what} within {timeout} s; STATUSTEXT seen: {seen}")
            self.recv("STATUSTEXT", left, fail=False)

    # -- parameters -----------------------------------------------------------------------

    def param_read(self, name=None, index=-1, timeout=3.0):
        pid = name.encode() if name is not None else b""
        self.sent_at = time.monotonic()
        self.mav.param_request_read_send(SYSID, COMPID, pid, index)
        if name is not None:
            cond = lambda m: m.param_id == name  # noqa: E731
        else:
            cond = lambda m: m.param_index == index  # noqa: E731
        return self.recv("PARAM_VALUE", timeout, cond=cond, since=self.sent_at,
                         what=f"PARAM_VALUE for {name if name is not None else index}")

    def param_set(self, name, value, timeout=3.0):
        self.sent_at = time.monotonic()
        self.mav.param_set_send(SYSID, COMPID, name.encode(), float(value),
                                mavlink.MAV_PARAM_TYPE_REAL32)
        return self.recv("PARAM_VALUE", timeout, cond=lambda m: m.param_id == name,
                         since=self.sent_at, what=f"PARAM_VALUE echo of PARAM_SET {name}")

    # -- arming ---------------------------------------------------------------------------

    def arm(self, timeout=5.0):
        self.command_accepted(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
        return self.heartbeat(timeout, cond=lambda m: armed(m) and m.custom_mode == BALANCE,
                              what="HEARTBEAT showing armed in BALANCE")

    def disarm(self, timeout=5.0):
        self.command_accepted(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0.0)
        return self.heartbeat(timeout, cond=lambda m: not armed(m),
                              what="HEARTBEAT showing disarmed")

    def close(self):
        self.conn.close()


def armed(hb):
    return bool(hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)


# -- fixtures ---------------------------------------------------------------------------


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    if report.failed:
        for b in getattr(item, "_ballbots", []):
            report.sections.append((f"ballbot on port {b.port}", b.report()))


@pytest.fixture
def start_ballbot(request, tmp_path):
    """Factory: start_ballbot(port, gcs_key=None, params=None) -> Ballbot, killed at teardown."""
    started = []
    request.node._ballbots = started

    def start(port, **kw):
        b = Ballbot(port, tmp_path, **kw)
        started.append(b)
        return b

    yield start
    for b in started:
        b.stop()


@pytest.fixture
def start_vehicle(start_ballbot):
    """Factory: start_vehicle(**ballbot_kw) -> Gcs connected to a fresh ballbot (heartbeat
    seen within 2 s of its start)."""
    gcss = []

    def start(**kw):
        port = free_udp_port()
        gcs = Gcs(port)  # listen before the autopilot starts sending
        gcss.append(gcs)
        gcs.ballbot = start_ballbot(port, **kw)
        gcs.wait_connected(timeout=2.0)
        return gcs

    yield start
    for g in gcss:
        g.close()


@pytest.fixture
def vehicle(start_vehicle):
    """A ballbot in IDLE (disarmed) with a pymavlink ground station connected to it."""
    return start_vehicle()


def model_params():
    """The model parameters from tests/gcs/model.toml (supplied by the autopilot engineers),
    with MDL_USE = 1; skips the test when the file is not there yet."""
    if not MODEL_FILE.exists():
        pytest.skip(f"{MODEL_FILE} is not there yet: the tracking tests need a saved model "
                    "(the MDL_* parameters) to reach TRACK without identifying first")
    with open(MODEL_FILE, "rb") as f:
        params = tomllib.load(f)
    params["MDL_USE"] = 1
    return params


@pytest.fixture
def model_file(tmp_path):
    """A parameter file: tests/gcs/model.toml plus MDL_USE = 1."""
    params = model_params()
    path = tmp_path / "model-params.toml"
    path.write_text("".join(f"{k} = {float(v)!r}\n" for k, v in params.items()))
    return path


@pytest.fixture
def tracking_vehicle(start_vehicle, model_file):
    """A ballbot started with the model parameters (`--params FILE`, MDL_USE = 1), so that it
    can go to TRACK (missions) without identifying first."""
    return start_vehicle(params=model_file)
