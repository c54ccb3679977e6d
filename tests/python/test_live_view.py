"""The live view: a Foxglove WebSocket client (the `websockets` package speaking the protocol,
subprotocol foxglove.sdk.v1) subscribes to /state/y during a run and receives its messages,
and a client offering only the old foxglove.websocket.v1 is refused."""

import asyncio
import json
import os
import pathlib
import struct
import subprocess
import time

import pytest
import websockets

ROOT = pathlib.Path(__file__).resolve().parents[2]
BIN_DIR = pathlib.Path(os.environ.get("BALLBOT_BIN_DIR", ROOT / "target" / "debug"))


@pytest.fixture
def live_run(tmp_path):
    proc = subprocess.Popen(
        [str(BIN_DIR / "ballbot"), "sitl", "--balance", "pid", "--speed", "1.0",
         "--duration", "30", "--gcs", "none", "--log", "none", "--live", "127.0.0.1:0"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 30
        address = None
        while address is None:
            assert time.monotonic() < deadline, "no live view address on stderr"
            line = proc.stderr.readline()
            assert line or proc.poll() is None, "ballbot exited before serving"
            if "live view on ws://" in line:
                address = line.split("ws://", 1)[1].split()[0]
        yield f"ws://{address}"
    finally:
        proc.kill()
        proc.wait()


async def subscribe_and_receive(url, topic, wanted):
    async with websockets.connect(url, subprotocols=["foxglove.sdk.v1"], max_size=None,
                                  open_timeout=10) as ws:
        assert ws.subprotocol == "foxglove.sdk.v1"
        channel = None
        async with asyncio.timeout(10):
            while channel is None:
                message = await ws.recv()
                if isinstance(message, str):
                    op = json.loads(message)
                    if op.get("op") == "advertise":
                        for c in op["channels"]:
                            if c["topic"] == topic:
                                channel = c
        assert channel["encoding"] == "json"
        assert channel["schemaEncoding"] == "jsonschema"
        assert json.loads(channel["schema"])["title"] == "ballbot.PlanarState"
        await ws.send(json.dumps({"op": "subscribe",
                                  "subscriptions": [{"id": 7, "channelId": channel["id"]}]}))
        received = []
        async with asyncio.timeout(10):
            while len(received) < wanted:
                message = await ws.recv()
                if isinstance(message, bytes) and message[0] == 0x01:
                    sub, log_time = struct.unpack_from("<IQ", message, 1)
                    assert sub == 7
                    received.append((log_time, json.loads(message[13:])))
        return received


def test_a_foxglove_client_receives_state_y_during_a_run(live_run):
    received = asyncio.run(subscribe_and_receive(live_run, "/state/y", 50))
    times = [t for t, _ in received]
    assert times == sorted(times)
    for log_time, payload in received:
        assert set(payload) == {"time_us", "pos", "tilt", "pos_rate", "tilt_rate", "tilt_deg"}
        assert payload["time_us"] * 1000 == log_time


def test_a_client_of_the_old_subprotocol_only_is_refused(live_run):
    async def old():
        async with websockets.connect(live_run, subprotocols=["foxglove.websocket.v1"],
                                      open_timeout=10):
            pass
    with pytest.raises((websockets.exceptions.InvalidHandshake,
                        websockets.exceptions.InvalidStatus, websockets.exceptions.ConnectionClosed)):
        asyncio.run(old())
