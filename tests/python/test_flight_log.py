"""The flight log (MCAP) against the real Python `mcap` package and `jsonschema`: every file the
autopilot writes reads, every channel has a JSON schema and every message validates; a run
killed with SIGKILL leaves a file that `ballbot log info` and `ballbot log recover` read; two
seeded runs give the same bytes; bad input gives a clear error, never a panic."""

import json
import struct
import xml.etree.ElementTree as ET
import zlib
import os
import pathlib
import random
import resource
import signal
import socket
import subprocess
import time

import jsonschema
import pytest
from mcap.reader import NonSeekingReader, make_reader
from mcap.writer import Writer

ROOT = pathlib.Path(__file__).resolve().parents[2]
BIN_DIR = pathlib.Path(os.environ.get("BALLBOT_BIN_DIR", ROOT / "target" / "debug"))
BALLBOT = str(BIN_DIR / "ballbot")

OUR_TOPICS = {
    "/sensors", "/state/x", "/state/y", "/control", "/mode", "/failsafe", "/excitation",
    "/mpc", "/reference", "/params", "/commands", "/identification", "/log", "/run", "/model",
    "/mission",
}


# The error a person sees, without the backtrace a developer's environment may ask for.
ENV = {k: v for k, v in os.environ.items() if k not in ("RUST_BACKTRACE", "RUST_LIB_BACKTRACE")}


def ballbot(*args, check=True, timeout=300):
    result = subprocess.run([BALLBOT, *map(str, args)], capture_output=True, text=True,
                            timeout=timeout, env=ENV)
    if check:
        assert result.returncode == 0, result.stderr + result.stdout
    return result


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """A short balance run, the --identify y run (identification, LQR) and the main job (the
    paper's pipeline: identification, LQR, TRACK), all logged."""
    out = tmp_path_factory.mktemp("logs")
    balance = out / "balance.mcap"
    ballbot("sitl", "--balance", "pid", "--duration", "15", "--gcs", "none",
            "--log", balance, "--report", out / "balance.json")
    identify = out / "identify.mcap"
    ballbot("sitl", "--identify", "y", "--seed", "7", "--gcs", "none",
            "--log", identify, "--report", out / "identify.json")
    pipeline = out / "pipeline.mcap"
    ballbot("sitl", "--gcs", "none", "--log", pipeline, "--report", out / "pipeline.json")
    return {"balance": balance, "identify": identify, "pipeline": pipeline, "dir": out}


def read_all(path):
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        messages = [(schema, channel, message) for schema, channel, message in reader.iter_messages()]
    return summary, messages


def test_the_report_names_the_log(logs):
    report = json.loads((logs["dir"] / "balance.json").read_text())
    assert report["log"] == str(logs["balance"])


@pytest.mark.parametrize("name", ["balance", "identify", "pipeline"])
def test_every_channel_has_a_json_schema_and_every_message_validates(logs, name):
    summary, messages = read_all(logs[name])
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count == len(messages) > 0
    validators = {}
    seen = set()
    for schema, channel, message in messages:
        seen.add(channel.topic)
        if channel.topic.startswith("/mavlink/"):
            # The raw traffic of a link: no schema, one MAVLink 2 frame a message.
            assert channel.message_encoding == "mavlink2" and schema is None, channel.topic
            assert message.data[0] == 0xFD, channel.topic
            continue
        assert channel.message_encoding == "json", channel.topic
        assert schema is not None and schema.encoding == "jsonschema", channel.topic
        if schema.id not in validators:
            document = json.loads(schema.data)
            jsonschema.Draft202012Validator.check_schema(document)
            validators[schema.id] = jsonschema.Draft202012Validator(document)
        # Log time is vehicle time, and publish time too.
        assert message.log_time == message.publish_time
        payload = json.loads(message.data)
        validators[schema.id].validate(payload)
        if "time_us" in payload:
            assert payload["time_us"] * 1000 == message.log_time, channel.topic
    assert {"/sensors", "/state/x", "/state/y", "/control", "/mode", "/params",
            "/commands", "/log", "/run"} <= seen
    if name != "balance":
        assert {"/excitation", "/identification"} <= seen
    if name == "pipeline":
        assert {"/mpc", "/reference", "/mission"} <= seen
        steps = [json.loads(m.data) for _, c, m in messages if c.topic == "/mission"]
        calls = [s["call"] for s in steps if s["kind"] == "step"]
        assert any(c.startswith("identify(") for c in calls), calls
        assert any(c.startswith("smooth_step(") for c in calls), calls
        assert steps[-1]["kind"] == "end" and steps[-1]["outcome"] == "completed", steps[-1]
        solves = [json.loads(m.data) for _, c, m in messages if c.topic == "/mpc"]
        # The predicted trajectory over the whole horizon (MPC_N = 40), and no wall time in a
        # log that repeats for its seed.
        assert all(len(s["predicted"]) == 40 and s["tick_us"] is None for s in solves)
        # It starts where the ball is: the first predicted step (0.1 s on) is within a step's
        # travel at the speed bound of the position logged at that tick.
        states = {(c.topic[-1], json.loads(m.data)["time_us"]): json.loads(m.data)["pos"]
                  for _, c, m in messages if c.topic in ("/state/x", "/state/y")}
        assert solves
        for s in solves:
            here = states[(s["plane"], s["time_us"])]
            assert abs(s["predicted"][0] - here) < 0.15 * s["dt"] + 0.005, (s, here)
    assert seen <= OUR_TOPICS
    for schema_id, channel in summary.channels.items():
        if channel.message_encoding == "mavlink2":
            assert channel.topic.startswith("/mavlink/") and channel.schema_id == 0
            continue
        assert channel.topic in OUR_TOPICS
        assert summary.schemas[channel.schema_id].encoding == "jsonschema"
    log_schema = next(s for s in summary.schemas.values() if s.name == "foxglove.Log")
    assert json.loads(log_schema.data)["title"] == "foxglove.Log"


def test_log_info_and_export_read_the_log(logs):
    info = ballbot("log", "info", logs["identify"]).stdout
    assert "/state/y" in info and "IDENTIFY" in info and "accepted" in info
    lines = ballbot("log", "export", logs["balance"], "--topic", "/state/y").stdout.splitlines()
    assert len(lines) > 2900
    first = json.loads(lines[0])
    assert set(first) == {"time_us", "pos", "tilt", "pos_rate", "tilt_rate", "tilt_deg"}
    csv = ballbot("log", "export", logs["balance"], "--topic", "/control", "--csv").stdout
    header = csv.splitlines()[0].split(",")
    assert header[0] == "t_s" and "motor.2" in header


def test_a_ground_station_links_traffic_is_logged_frame_for_frame(tmp_path):
    """pymavlink talks to `ballbot sitl` over UDP: what it sent is on `/mavlink/gcs/0/in`, what
    it received on `/mavlink/gcs/0/out`, one MAVLink 2 frame a message that pymavlink parses
    (CRC included), stamped with vehicle time."""
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil
    mavutil.set_dialect("development")
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    path = tmp_path / "gcs.mcap"
    address = f"udpout:127.0.0.1:{port}"
    client = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255,
                                        source_component=190)
    proc = subprocess.Popen([BALLBOT, "sitl", "--idle", "--speed", "1.0", "--duration", "8",
                             "--gcs", address, "--log", str(path)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    try:
        heartbeat = client.recv_match(type="HEARTBEAT", blocking=True, timeout=20)
        assert heartbeat is not None, "no HEARTBEAT from the vehicle within 20 s"
        client.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS,
                                  mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        client.mav.param_request_read_send(1, 1, b"LOOP_HZ", -1)
        value = client.recv_match(type="PARAM_VALUE", blocking=True, timeout=10)
        assert value is not None and value.param_id == "LOOP_HZ", "no PARAM_VALUE within 10 s"
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
        client.close()
    assert proc.returncode == 0, err + out
    summary, messages = read_all(path)
    parser = mavutil.mavlink.MAVLink(None)

    def frames(topic):
        parsed = []
        for _, channel, message in messages:
            if channel.topic != topic:
                continue
            assert channel.message_encoding == "mavlink2" and channel.schema_id == 0
            assert channel.metadata["address"] == address
            assert 0 <= message.log_time <= 8.1e9, message.log_time
            got = parser.parse_buffer(message.data)
            assert got is not None and len(got) == 1, (topic, message.data.hex())
            assert got[0].get_type() != "BAD_DATA", (topic, message.data.hex())
            parsed.append(got[0])
        return parsed

    received = frames("/mavlink/gcs/0/in")
    sent = frames("/mavlink/gcs/0/out")
    assert any(m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 255 for m in received)
    assert any(m.get_type() == "PARAM_REQUEST_READ" for m in received), \
        sorted({m.get_type() for m in received})
    assert any(m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1 for m in sent)
    assert any(m.get_type() == "PARAM_VALUE" and m.param_id == "LOOP_HZ" for m in sent)
    # `ballbot log export` gives the frames as JSON lines with their header fields.
    lines = ballbot("log", "export", path, "--topic", "/mavlink/gcs/0/in").stdout.splitlines()
    first = json.loads(lines[0])
    assert set(first) == {"time_us", "sequence", "system_id", "component_id", "message_id",
                          "signed", "frame"}
    assert len(lines) == len(received)


def test_identify_takes_every_identify_period_of_a_log(tmp_path):
    """A mission that excites y twice: `ballbot identify LOG` identifies both periods, each in a
    folder of its own, and `--period 2` only the second; a period the log lacks is refused."""
    mission = tmp_path / "twice.rhai"
    mission.write_text("wait(0.2);\narm();\nwait(1.8);\n"
                       "let first = identify(excite(#{ plane: \"y\" }));\n"
                       "let second = identify(excite(#{ plane: \"y\" }));\n")
    log = tmp_path / "twice.mcap"
    ballbot("sitl", "--mission", mission, "--seed", "5", "--gcs", "none", "--log", log)
    out = ballbot("identify", log, "--out", tmp_path / "id").stdout
    assert "2 IDENTIFY period(s)" in out, out
    assert "IDENTIFY period 1 of 2" in out and "IDENTIFY period 2 of 2" in out, out
    first = json.loads((tmp_path / "id" / "period-1" / "identification.json").read_text())
    second = json.loads((tmp_path / "id" / "period-2" / "identification.json").read_text())
    assert first[0]["plane"] == second[0]["plane"] == "y"
    assert first[0]["p"] != second[0]["p"], "two recordings, two estimates"
    only = ballbot("identify", log, "--period", "2").stdout
    assert "IDENTIFY period 2 of 2" in only and "period 1 of 2" not in only, only
    refused = ballbot("identify", log, "--period", "3", check=False)
    assert refused.returncode != 0
    assert "--period 3, but the log has 2 IDENTIFY period(s)" in refused.stderr, refused.stderr


def test_a_recorder_that_fails_mid_run_is_reported_and_the_run_goes_on(tmp_path):
    """The process may write files of at most 300 kB (RLIMIT_FSIZE, SIGXFSZ ignored): the
    log's writes fail mid-run with "File too large". SITL at --speed max waits for its
    recorder, so a recorder gone must not hold the run: it ends on time, its report names the
    failure, and the command fails after it."""
    def limit_file_size():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (300_000, 300_000))

    log = tmp_path / "big.mcap"
    report = tmp_path / "report.json"
    result = subprocess.run([BALLBOT, "sitl", "--balance", "pid", "--duration", "20",
                             "--gcs", "none", "--log", str(log), "--report", str(report)],
                            capture_output=True, text=True, env=ENV, timeout=120,
                            preexec_fn=limit_file_size)
    assert result.returncode == 1, result.stdout + result.stderr
    assert "the recorder thread failed: the flight log stopped" in result.stderr, result.stderr
    r = json.loads(report.read_text())
    assert r["sim_seconds"] >= 19.9 and not r["fallen"], r["sim_seconds"]
    [failure] = r["thread_failures"]
    assert failure["thread"] == "recorder" and "File too large" in failure["message"], failure
    assert 0 < failure["t"] < 20
    assert r["log"] is None
    # What was written before is a log that `ballbot log recover` makes whole.
    recovered = tmp_path / "recovered.mcap"
    ballbot("log", "recover", log, "--out", recovered)
    summary, messages = read_all(recovered)
    assert len(messages) > 1000


def test_a_mission_the_run_outlasts_is_logged_to_its_end(tmp_path):
    """The run ends (--duration 5) while the mission waits for 60 s: `/mission` still has the
    steps so far and the mission's end, aborted because the run ended."""
    mission = tmp_path / "long.rhai"
    mission.write_text("wait(0.2);\narm();\nwait(60);\n")
    log = tmp_path / "long.mcap"
    ballbot("sitl", "--mission", mission, "--duration", "5", "--gcs", "none", "--log", log)
    _, messages = read_all(log)
    steps = [json.loads(m.data) for _, c, m in messages if c.topic == "/mission"]
    calls = [(s["call"], s["outcome"]) for s in steps if s["kind"] == "step"]
    assert calls[0] == ("arm()", "ok"), calls
    # The wait the run cut short is journaled with its abort.
    assert calls[1][0] == "wait(60)" and "the run has ended" in calls[1][1], calls
    assert steps[-1]["kind"] == "end", steps
    assert steps[-1]["outcome"].startswith("aborted: the run has ended"), steps[-1]


def test_two_seeded_runs_give_byte_identical_logs(logs, tmp_path):
    again = tmp_path / "pipeline-again.mcap"
    ballbot("sitl", "--gcs", "none", "--log", again)
    assert again.read_bytes() == logs["pipeline"].read_bytes()


def test_replay_reproduces_every_motor_command_of_the_main_job(logs):
    out = ballbot("replay", logs["pipeline"]).stdout
    assert "every motor command matches the log" in out
    ticks = int(out.split(" ticks replayed")[0].rsplit(" ", 1)[1])
    report = json.loads((logs["dir"] / "pipeline.json").read_text())
    assert ticks == round(report["sim_seconds"] * 200) + 1


def test_replay_finds_a_changed_motor_command(logs, tmp_path):
    """A log whose one motor command was changed: the replay names the first difference."""
    changed = tmp_path / "changed.mcap"
    with open(logs["balance"], "rb") as f, open(changed, "wb") as g:
        reader = make_reader(f)
        writer = Writer(g)
        writer.start(profile="", library="test")
        ids = {}
        n = 0
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if channel.id not in ids:
                sid = writer.register_schema(schema.name, schema.encoding, schema.data)
                ids[channel.id] = writer.register_channel(channel.topic, channel.message_encoding, sid)
            data = message.data
            if channel.topic == "/control":
                n += 1
                if n == 1000:
                    payload = json.loads(data)
                    payload["motor"][0] += 1.0
                    data = json.dumps(payload).encode()
            writer.add_message(ids[channel.id], message.log_time, data, message.publish_time)
        writer.finish()
    result = ballbot("replay", changed, check=False)
    assert result.returncode != 0
    assert "differ first at 4.995 s (tick 999)" in result.stderr, result.stderr


def test_identify_on_the_log_gives_the_runs_p(logs, tmp_path):
    ballbot("identify", logs["identify"], "--plane", "y", "--out", tmp_path)
    offline = json.loads((tmp_path / "identification.json").read_text())
    run = json.loads((logs["dir"] / "identify.json").read_text())["identification"]
    assert [e["plane"] for e in run] == ["y"]
    assert offline[0]["plane"] == "y"
    assert offline[0]["p"] == run[0]["p"]


FIGURES = ["y_reference", "xy_path", "u_mpc", "tilt", "identification_y_fit"]


def png_pixels(path):
    """The decompressed scanlines of a PNG, after checking its signature and chunks' CRCs."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    pos, idat, size = 8, b"", None
    while pos < len(data):
        length, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + length]
        (crc,) = struct.unpack(">I", data[pos + 8 + length:pos + 12 + length])
        assert zlib.crc32(kind + body) == crc, (path, kind)
        if kind == b"IHDR":
            size = struct.unpack(">II", body[:8])
        elif kind == b"IDAT":
            idat += body
        pos += 12 + length
    assert size is not None and size[0] >= 400 and size[1] >= 400, (path, size)
    return zlib.decompress(idat)


def test_log_plot_writes_the_papers_figures(logs, tmp_path):
    ballbot("log", "plot", logs["pipeline"], "--out", tmp_path)
    for name in FIGURES:
        pixels = png_pixels(tmp_path / f"{name}.png")
        # Not blank: a white page has one byte value (and the filter bytes).
        assert len(set(pixels)) > 16, name
        svg = ET.parse(tmp_path / f"{name}.svg").getroot()
        assert svg.tag.endswith("svg"), name
        drawn = [e for e in svg.iter() if e.tag.split("}")[-1] in ("polyline", "path", "line")]
        assert len(drawn) > 5, name
        assert any(e.tag.split("}")[-1] == "text" for e in svg.iter()), name


def last_log_time_s(path):
    """The vehicle time of the last whole message, read as the Python package can (the file
    may end in a torn chunk)."""
    last = None
    with open(path, "rb") as f:
        try:
            # In file order: sorting by log time would read to the end before yielding.
            for _, _, message in NonSeekingReader(f).iter_messages(log_time_order=False):
                last = message.log_time
        except Exception:  # the torn tail of a killed writer
            pass
    return None if last is None else last / 1e9


def test_a_run_killed_after_10_s_leaves_a_readable_file(tmp_path):
    path = tmp_path / "killed.mcap"
    proc = subprocess.Popen(
        [BALLBOT, "sitl", "--balance", "pid", "--speed", "1.0", "--duration", "60",
         "--gcs", "none", "--log", str(path)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 30
        while not path.exists():
            assert proc.poll() is None, proc.stderr.read()
            assert time.monotonic() < deadline, "the log file never appeared"
            time.sleep(0.01)
        # The file is made just before the first frame: from here vehicle time runs with the
        # wall clock (--speed 1.0). Ten seconds of running are what this test is about.
        started = time.monotonic()
        while time.monotonic() - started < 10.0:
            assert proc.poll() is None, proc.stderr.read()
            time.sleep(0.05)
        proc.send_signal(signal.SIGKILL)
        ran = time.monotonic() - started
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == -signal.SIGKILL
    kept = last_log_time_s(path)
    assert kept is not None, "nothing readable in the killed file"
    assert ran - kept <= 1.5, f"ran {ran:.2f} s, the file keeps {kept:.2f} s"

    info = ballbot("log", "info", path).stdout
    assert "not finished" in info
    recovered = tmp_path / "recovered.mcap"
    ballbot("log", "recover", path, "--out", recovered)
    summary, messages = read_all(recovered)
    assert summary is not None and summary.statistics.message_count == len(messages)
    assert abs(messages[-1][2].log_time / 1e9 - kept) < 1e-9
    assert "not finished" not in ballbot("log", "info", recovered).stdout


def write_foreign_mcap(path):
    with open(path, "wb") as f:
        writer = Writer(f)
        writer.start(profile="", library="another-program")
        schema = writer.register_schema("Point", "jsonschema", b'{"type":"object"}')
        channel = writer.register_channel("/points", "json", schema)
        for i in range(10):
            writer.add_message(channel, log_time=i, publish_time=i, data=b'{"x": 1}')
        writer.finish()


@pytest.mark.parametrize("kind", ["empty", "truncated", "random", "text", "foreign", "missing"])
def test_bad_input_gives_a_clear_error_naming_the_file(logs, tmp_path, kind):
    path = tmp_path / f"{kind}.mcap"
    if kind == "empty":
        path.write_bytes(b"")
    elif kind == "truncated":
        path.write_bytes(logs["balance"].read_bytes()[:40])
    elif kind == "random":
        path.write_bytes(random.Random(3).randbytes(5000))
    elif kind == "text":
        path.write_text("time,tilt\n0,0.1\n")
    elif kind == "foreign":
        write_foreign_mcap(path)
    for args in (["log", "info", path], ["log", "export", path, "--topic", "/state/y"],
                 ["log", "recover", path, "--out", tmp_path / "out.mcap"]):
        if kind == "foreign" and args[1] == "recover":
            continue  # any MCAP recovers: it is not ours to refuse
        result = ballbot(*args, check=False)
        assert result.returncode != 0, (args, result.stdout)
        assert "panicked" not in result.stderr, result.stderr
        assert str(path) in result.stderr, result.stderr
        assert len(result.stderr.strip().splitlines()) <= 4, result.stderr
