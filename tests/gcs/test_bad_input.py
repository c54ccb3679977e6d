"""Garbage on the ground-station link: 1 MB of random bytes and 10,000 bad frames (bad CRC,
unknown message ids), sent from the ground station's own socket while the vehicle balances.

Assumed counter: SYS_STATUS.errors_count1 = frames the ground-station link threw away as bad
(bad CRC, unknown message id, bad length/magic while resynchronising) since start. It must grow;
the exact number is not asserted (UDP on loopback may drop datagrams when the autopilot's
receive buffer is full, and random bytes hold a varying number of false frame starts)."""

import math
import random
import struct
import threading
import time

from conftest import COMPID, SYSID, armed, mavlink
from pymavlink.generator import mavcrc


def v2_frame(msg_id, payload, seq, crc_extra, corrupt=False):
    header = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, seq & 0xFF, 255, 190,
                         msg_id & 0xFFFF, msg_id >> 16)
    crc = mavcrc.x25crc(header[1:] + payload)
    crc.accumulate(bytes([crc_extra]))
    value = crc.crc ^ 0x5A5A if corrupt else crc.crc
    return header + payload + struct.pack("<H", value)


def bad_frames(n, rng):
    """n frames: even ones a PARAM_REQUEST_READ with a wrong CRC, odd ones valid frames of
    message ids no dialect has."""
    good = mavlink.MAVLink_param_request_read_message(SYSID, COMPID, b"BAL_KP", -1)
    payload = good.pack(mavlink.MAVLink(None, srcSystem=255, srcComponent=190))[10:-2]
    out = []
    for i in range(n):
        if i % 2 == 0:
            out.append(v2_frame(mavlink.MAVLINK_MSG_ID_PARAM_REQUEST_READ, payload, i,
                                good.crc_extra,
                                corrupt=True))
        else:
            out.append(v2_frame(rng.randrange(60000, 0xFFFFFF), rng.randbytes(20), i,
                                rng.randrange(256)))
    return out


def flood(conn, stop_flag, rng):
    """1 MB random in 1 KB datagrams, then 10,000 bad frames, 10 per datagram; paced (about
    4 MB/s) so that the kernel's receive buffer is not the only thing tested."""
    blobs = [rng.randbytes(1024) for _ in range(1024)]
    frames = bad_frames(10_000, rng)
    blobs += [b"".join(frames[i:i + 10]) for i in range(0, len(frames), 10)]
    for i, blob in enumerate(blobs):
        if stop_flag.is_set():
            return
        conn.write(blob)
        if i % 16 == 15:
            time.sleep(0.004)


def test_garbage_does_not_disturb_the_vehicle(vehicle):
    v = vehicle
    v.arm()
    before = v.recv("SYS_STATUS", 3.0).errors_count1

    stop = threading.Event()
    done = threading.Event()
    rng = random.Random(1234)

    def run():
        try:
            flood(v.conn, stop, rng)
        finally:
            done.set()

    t = threading.Thread(target=run, daemon=True)
    t.start()
    attitude = []
    beats = []
    start = time.monotonic()
    try:
        while not done.is_set() and time.monotonic() - start < 30.0:
            m = v.recv(["ATTITUDE", "HEARTBEAT"], 1.0, fail=False)
            if m is None:
                continue
            (attitude if m.get_type() == "ATTITUDE" else beats).append(m)
    finally:
        stop.set()
        t.join(5.0)
    assert done.is_set(), "the flood did not finish in 30 s"
    attitude += v.collect("ATTITUDE", 2.0)

    # still answering
    hb = v.heartbeat(3.0, what="HEARTBEAT after the flood")
    assert armed(hb), "the vehicle disarmed during the flood"
    assert v.param_read("BAL_KP").param_id == "BAL_KP"
    s = v.recv("SYS_STATUS", 3.0, cond=lambda m: m.errors_count1 > before,
               what=f"SYS_STATUS with errors_count1 above {before} (bad frames counted)")
    assert s.errors_count1 > before

    # balancing undisturbed
    assert len(attitude) > 10, f"only {len(attitude)} ATTITUDE during and after the flood"
    worst = max(max(abs(a.roll), abs(a.pitch)) for a in attitude)
    assert math.degrees(worst) <= 2.0, f"tilt reached {math.degrees(worst):.2f} deg"
