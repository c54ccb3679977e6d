"""The ground-station endpoint against pymavlink: identity, modes, parameters, arming,
message intervals, commands, AUTOPILOT_VERSION, and a local mission."""

import math
import time

import pytest

from conftest import BALANCE, COMPID, FALLEN, IDLE, SYSID, TRACK, armed, mavlink


def test_heartbeat_identity(vehicle):
    hb = vehicle.heartbeat(2.0)
    assert hb.get_srcSystem() == SYSID and hb.get_srcComponent() == COMPID
    assert hb.type == mavlink.MAV_TYPE_GROUND_ROVER
    assert hb.autopilot == mavlink.MAV_AUTOPILOT_GENERIC
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not armed(hb)
    assert hb.custom_mode == IDLE
    assert vehicle.conn.mavlink20(), "the autopilot should speak MAVLink 2"


def test_available_modes(vehicle):
    vehicle.command_long(mavlink.MAV_CMD_REQUEST_MESSAGE,
                         float(mavlink.MAVLINK_MSG_ID_AVAILABLE_MODES), 0.0)
    first = vehicle.recv("AVAILABLE_MODES", 3.0, since=vehicle.sent_at)
    total = first.number_modes
    modes = {first.mode_index: first}
    deadline = time.monotonic() + 5.0
    while len(modes) < total:
        m = vehicle.recv("AVAILABLE_MODES", max(0.1, deadline - time.monotonic()),
                         since=vehicle.sent_at,
                         what=f"AVAILABLE_MODES {sorted(set(range(1, total + 1)) - set(modes))}"
                              f" of {total}")
        assert m.number_modes == total
        modes[m.mode_index] = m
    # mode_index is 1-based (common.xml: "indexed from 1")
    assert set(modes) == set(range(1, total + 1))
    by_name = {m.mode_name: m for m in modes.values()}
    for name in ("IDLE", "BALANCE", "IDENTIFY", "LQR", "TRACK"):
        assert name in by_name, f"no mode named {name} in {sorted(by_name)}"
    assert by_name["BALANCE"].custom_mode == BALANCE
    assert by_name["TRACK"].custom_mode == TRACK
    for name in ("BALANCE", "IDENTIFY", "LQR", "TRACK"):
        assert not by_name[name].properties & mavlink.MAV_MODE_PROPERTY_NOT_USER_SELECTABLE, name
    assert "FALLEN" in by_name, f"no mode named FALLEN in {sorted(by_name)}"
    assert by_name["FALLEN"].custom_mode == FALLEN
    assert by_name["FALLEN"].properties & mavlink.MAV_MODE_PROPERTY_NOT_USER_SELECTABLE


def fetch_all_params(vehicle, timeout=15.0):
    vehicle.conn.param_fetch_all()  # PARAM_REQUEST_LIST
    vehicle.sent_at = time.monotonic()
    first = vehicle.recv("PARAM_VALUE", 3.0, since=vehicle.sent_at,
                         what="PARAM_VALUE after PARAM_REQUEST_LIST")
    count = first.param_count
    got = {first.param_index: first}
    deadline = time.monotonic() + timeout
    while len(got) < count:
        left = deadline - time.monotonic()
        m = vehicle.recv("PARAM_VALUE", left, since=vehicle.sent_at, fail=False) if left > 0 else None
        if m is None:
            missing = sorted(set(range(count)) - set(got))
            pytest.fail(f"param list incomplete after {timeout} s: {len(got)} of {count}, "
                        f"missing indices {missing[:20]}")
        assert m.param_count == count, "param_count changed during the list"
        got[m.param_index] = m
    return count, got


def test_param_fetch_all(vehicle):
    count, got = fetch_all_params(vehicle)
    assert count > 0
    assert set(got) == set(range(count)), "indices must be exactly 0..count-1"
    names = [m.param_id for m in got.values()]
    assert len(set(names)) == count, "parameter names must be unique"
    for name in ("BAL_KP", "LOOP_HZ", "FS_GCS_TO", "FS_GCS_ACT", "MPC_SPEED_MAX"):
        assert name in names
    for m in got.values():
        assert len(m.param_id) <= 16
        assert m.param_type == mavlink.MAV_PARAM_TYPE_REAL32, m.param_id
    # pymavlink keeps what it saw
    assert set(vehicle.conn.params) >= set(names)


def test_param_set_is_echoed(vehicle):
    old = vehicle.param_read("BAL_KP").param_value
    new = old * 1.05 if old != 0 else 0.1
    echo = vehicle.param_set("BAL_KP", new)
    assert echo.param_value == pytest.approx(new, rel=1e-6)
    assert vehicle.param_read("BAL_KP").param_value == pytest.approx(new, rel=1e-6)


def test_out_of_range_param_set_is_refused(vehicle):
    old = vehicle.param_read("FS_GCS_ACT").param_value
    t = time.monotonic()
    echo = vehicle.param_set("FS_GCS_ACT", 7.0)  # actions are 0, 1, 2
    assert echo.param_value == old, "an out-of-range PARAM_SET must leave the value unchanged"
    text = vehicle.statustext_matching(lambda t: "FS_GCS_ACT" in t, 3.0,
                                       "STATUSTEXT naming FS_GCS_ACT's range", since=t)
    assert any(ch.isdigit() for ch in text), f"STATUSTEXT should give the range: {text!r}"
    assert vehicle.param_read("FS_GCS_ACT").param_value == old


def test_param_read_by_index(vehicle):
    by_name = vehicle.param_read("BAL_KP")
    by_index = vehicle.param_read(index=by_name.param_index)
    assert by_index.param_id == "BAL_KP"
    assert by_index.param_index == by_name.param_index
    assert by_index.param_value == by_name.param_value
    zero = vehicle.param_read(index=0)
    assert zero.param_index == 0 and zero.param_count == by_name.param_count


def test_arm_enters_balance_and_disarm(vehicle):
    hb = vehicle.arm()
    assert hb.custom_mode == BALANCE
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    cm = vehicle.recv("CURRENT_MODE", 3.0, cond=lambda m: m.custom_mode == BALANCE,
                      what="CURRENT_MODE showing BALANCE")
    assert cm.custom_mode == BALANCE
    hb = vehicle.disarm()
    assert not armed(hb)
    assert hb.custom_mode == IDLE


def test_attitude_at_50_hz(vehicle):
    vehicle.command_accepted(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                             float(mavlink.MAVLINK_MSG_ID_ATTITUDE), 20000.0)
    # GET_MESSAGE_INTERVAL (510) is answered with MESSAGE_INTERVAL
    vehicle.command_long(mavlink.MAV_CMD_GET_MESSAGE_INTERVAL,
                         float(mavlink.MAVLINK_MSG_ID_ATTITUDE))
    mi = vehicle.recv("MESSAGE_INTERVAL", 3.0, since=vehicle.sent_at,
                      cond=lambda m: m.message_id == mavlink.MAVLINK_MSG_ID_ATTITUDE,
                      what="MESSAGE_INTERVAL for ATTITUDE")
    assert mi.interval_us == 20000
    # let the new rate settle, then measure on the autopilot's clock over ~3 s
    vehicle.collect("ATTITUDE", 0.5)
    samples = vehicle.collect("ATTITUDE", 3.2)
    assert len(samples) > 10, f"only {len(samples)} ATTITUDE in 3.2 s"
    t0, t1 = samples[0].time_boot_ms, samples[-1].time_boot_ms
    assert t1 > t0
    rate = (len(samples) - 1) / ((t1 - t0) / 1000.0)
    assert 45.0 <= rate <= 55.0, f"ATTITUDE at {rate:.1f} Hz on time_boot_ms, asked 50 Hz"


def test_message_interval_of_a_default_stream(vehicle):
    vehicle.command_long(mavlink.MAV_CMD_GET_MESSAGE_INTERVAL,
                         float(mavlink.MAVLINK_MSG_ID_HEARTBEAT))
    mi = vehicle.recv("MESSAGE_INTERVAL", 3.0, since=vehicle.sent_at,
                      cond=lambda m: m.message_id == mavlink.MAVLINK_MSG_ID_HEARTBEAT,
                      what="MESSAGE_INTERVAL for HEARTBEAT")
    assert mi.interval_us == 1_000_000
    a = vehicle.ack(mavlink.MAV_CMD_GET_MESSAGE_INTERVAL)
    assert a.result == mavlink.MAV_RESULT_ACCEPTED


def test_unknown_command_is_unsupported(vehicle):
    vehicle.command_long(31337, 1.0)
    a = vehicle.ack(31337)
    assert a.result == mavlink.MAV_RESULT_UNSUPPORTED


REQUIRED_CAPS = (mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2,
                 mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT,
                 mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT,
                 mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT,
                 mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED)


@pytest.mark.parametrize("use_int", [False, True], ids=["command_long", "command_int"])
def test_autopilot_version(vehicle, use_int):
    av = vehicle.request_message(mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, "AUTOPILOT_VERSION",
                                 use_int=use_int)
    for cap in REQUIRED_CAPS:
        assert av.capabilities & cap, f"capability {mavlink.enums['MAV_PROTOCOL_CAPABILITY'][cap].name} missing"
    assert not av.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_FTP, \
        "FTP must not be advertised (no FTP server)"
    a = vehicle.ack(mavlink.MAV_CMD_REQUEST_MESSAGE)
    assert a.result == mavlink.MAV_RESULT_ACCEPTED


# -- missions ---------------------------------------------------------------------------


def local_item(seq, x, y, current=0):
    """A MAV_FRAME_LOCAL_NED NAV_WAYPOINT as MISSION_ITEM_INT: x, y in metres * 1e4 (common.xml:
    "local: x position in meters * 1e4")."""
    return mavlink.MAVLink_mission_item_int_message(
        SYSID, COMPID, seq, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_CMD_NAV_WAYPOINT,
        current, 1, 0.0, 0.0, 0.0, float("nan"), int(round(x * 1e4)), int(round(y * 1e4)),
        0.0, mavlink.MAV_MISSION_TYPE_MISSION)


def upload(vehicle, items, timeout=5.0):
    vehicle.sent_at = t0 = time.monotonic()
    vehicle.mav.mission_count_send(SYSID, COMPID, len(items), mavlink.MAV_MISSION_TYPE_MISSION)
    sent = set()
    while True:
        m = vehicle.recv(["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], timeout,
                         since=t0,
                         what=f"MISSION_REQUEST_INT/MISSION_ACK during upload (sent {sorted(sent)})")
        if m.get_type() == "MISSION_ACK":
            assert m.type == mavlink.MAV_MISSION_ACCEPTED, f"upload refused: MISSION_ACK {m.type}"
            assert sent == set(range(len(items))), f"ACK before every item was asked: {sent}"
            return
        assert 0 <= m.seq < len(items)
        vehicle.mav.send(items[m.seq])
        sent.add(m.seq)


def download(vehicle, timeout=5.0):
    t0 = time.monotonic()
    vehicle.mav.mission_request_list_send(SYSID, COMPID, mavlink.MAV_MISSION_TYPE_MISSION)
    count = vehicle.recv("MISSION_COUNT", timeout, since=t0).count
    items = []
    for seq in range(count):
        t = time.monotonic()
        vehicle.mav.mission_request_int_send(SYSID, COMPID, seq, mavlink.MAV_MISSION_TYPE_MISSION)
        items.append(vehicle.recv("MISSION_ITEM_INT", timeout, cond=lambda m: m.seq == seq, since=t,
                                  what=f"MISSION_ITEM_INT {seq}"))
    vehicle.mav.mission_ack_send(SYSID, COMPID, mavlink.MAV_MISSION_ACCEPTED,
                                 mavlink.MAV_MISSION_TYPE_MISSION)
    return items


def square(x0, y0, side=0.3):
    corners = [(x0 + side, y0), (x0 + side, y0 + side), (x0, y0 + side), (x0, y0)]
    return [local_item(i, x, y) for i, (x, y) in enumerate(corners)]


def test_mission_upload_and_download(vehicle):
    items = square(0.0, 0.0)
    upload(vehicle, items)
    back = download(vehicle)
    assert len(back) == len(items)
    for a, b in zip(items, back):
        assert (b.seq, b.frame, b.command, b.x, b.y, b.autocontinue) == \
            (a.seq, a.frame, a.command, a.x, a.y, a.autocontinue)
        assert b.mission_type == mavlink.MAV_MISSION_TYPE_MISSION


def test_mission_is_flown(tracking_vehicle):
    v = tracking_vehicle
    v.arm()
    p = v.recv("LOCAL_POSITION_NED", 3.0)
    wps = [(p.x + dx, p.y + dy) for dx, dy in ((0.3, 0.0), (0.3, 0.3), (0.0, 0.3), (0.0, 0.0))]
    items = [local_item(i, x, y) for i, (x, y) in enumerate(wps)]
    upload(v, items)
    assert [(b.x, b.y) for b in download(v)] == [(a.x, a.y) for a in items]
    v.command_accepted(mavlink.MAV_CMD_MISSION_START, 0.0, float(len(items) - 1))
    v.heartbeat(10.0, cond=lambda m: m.custom_mode == TRACK and armed(m),
                what="HEARTBEAT showing TRACK after MISSION_START")

    closest = [math.inf] * len(wps)
    reached = []
    # The closest approach is seen through the position samples: between two of them the ball
    # moves up to `step`, so a sample can be up to half of it farther than the ball came.
    step, last = 0.0, None
    deadline = time.monotonic() + 90.0
    while len(reached) < len(wps):
        left = deadline - time.monotonic()
        m = v.recv(["LOCAL_POSITION_NED", "MISSION_ITEM_REACHED", "HEARTBEAT"], max(left, 0.01),
                   fail=False) if left > 0 else None
        if m is None:
            pytest.fail(f"mission not finished in 90 s: MISSION_ITEM_REACHED {reached}, "
                        f"closest approach (m) {closest}")
        t = m.get_type()
        if t == "LOCAL_POSITION_NED":
            if last is not None:
                step = max(step, math.hypot(m.x - last.x, m.y - last.y))
            last = m
            for i, (x, y) in enumerate(wps):
                closest[i] = min(closest[i], math.hypot(m.x - x, m.y - y))
        elif t == "MISSION_ITEM_REACHED":
            if m.seq not in reached:
                reached.append(m.seq)
        else:
            assert armed(m) and m.custom_mode != FALLEN, f"left the mission: mode {m.custom_mode}"
    # the last LOCAL_POSITION_NED samples around the final waypoint
    for m in v.collect("LOCAL_POSITION_NED", 1.0):
        x, y = wps[-1]
        closest[-1] = min(closest[-1], math.hypot(m.x - x, m.y - y))
    assert reached == list(range(len(wps))), f"MISSION_ITEM_REACHED in order: {reached}"
    # Within MIS_ACC_RAD (5 cm), to the resolution of the samples.
    for i, d in enumerate(closest):
        assert d <= 0.05 + step / 2, \
            f"waypoint {i} {wps[i]} passed at {d * 100:.1f} cm (closest approach; samples " \
            f"{step * 100:.1f} cm apart at most)"
    hb = v.disarm()
    assert hb.custom_mode == IDLE


def test_a_mission_faster_than_the_speed_bound_is_slowed_and_says_so(tracking_vehicle):
    """A DO_CHANGE_SPEED above MPC_SPEED_MAX: the path is flown slowed along its legs, and a
    STATUSTEXT says by how much (issue 13: never followed off the path in silence)."""
    v = tracking_vehicle
    v.arm()
    p = v.recv("LOCAL_POSITION_NED", 3.0)
    speed = mavlink.MAVLink_mission_item_int_message(
        SYSID, COMPID, 0, mavlink.MAV_FRAME_MISSION, mavlink.MAV_CMD_DO_CHANGE_SPEED, 0, 1,
        1.0, 0.4, -1.0, 0.0, 0, 0, 0.0, mavlink.MAV_MISSION_TYPE_MISSION)
    # Legs long enough (0.8 m) to reach 0.4 m/s at the legs' 0.25 m/s^2.
    items = [speed, local_item(1, p.x + 0.8, p.y), local_item(2, p.x + 0.8, p.y + 0.8)]
    upload(v, items)
    t0 = time.monotonic()
    v.command_accepted(mavlink.MAV_CMD_MISSION_START, 0.0, float(len(items) - 1))
    text = v.statustext_matching(lambda t: t.startswith("path slowed"), 5.0,
                                 "STATUSTEXT saying the path was slowed", since=t0)
    # 0.4 m/s asked of an axis, 0.9 * MPC_SPEED_MAX = 0.135 allowed: 2.96 times slower.
    assert text == "path slowed 2.96x: asks 0.400 m/s, allows 0.135", text
    v.heartbeat(5.0, cond=lambda m: m.custom_mode == TRACK and armed(m),
                what="HEARTBEAT showing TRACK after MISSION_START")
    v.disarm()


def test_arm_disarm_arm_is_carried_out_each_time(vehicle):
    """The same command again after another one is a new command, not a retry."""
    v = vehicle
    v.arm()
    v.disarm()
    hb = v.arm()
    assert armed(hb) and hb.custom_mode == BALANCE
    v.disarm()


def test_a_parameter_set_is_echoed_once(vehicle):
    v = vehicle
    echo = v.param_set("MIS_SPEED", 0.12)
    assert abs(echo.param_value - 0.12) < 1e-6
    more = v.collect("PARAM_VALUE", 1.0, cond=lambda m: m.param_id == "MIS_SPEED")
    assert not more, f"PARAM_VALUE for one PARAM_SET came {1 + len(more)} times"
    # A range limit that float32 cannot hold exactly is the limit, not out of range.
    assert abs(v.param_set("MIS_ACC_RAD", 0.005).param_value - 0.005) < 1e-9
