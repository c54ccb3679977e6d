"""MAVLink 2 signing on the ground-station link (`ballbot sitl --gcs-key FILE`, 64 hex digits).

Assumed counter: SYS_STATUS.errors_count2 = unsigned (or badly signed) frames the ground-station
link dropped since start. errors_count1 is the bad-frame counter (see test_bad_input.py).
Unsigned HEARTBEATs are still accepted (so a GCS is seen before it signs); every other unsigned
message is dropped and counted. The client accepts the autopilot's frames signed or not (the
test is about what the autopilot accepts)."""

import os

from conftest import mavlink


def key_file(tmp_path):
    key = os.urandom(32)
    path = tmp_path / "gcs.key"
    path.write_text(key.hex() + "\n")
    return key, path


def test_unsigned_command_is_dropped_and_counted_signed_one_is_answered(start_vehicle, tmp_path):
    key, path = key_file(tmp_path)
    v = start_vehicle(gcs_key=path)
    before = v.recv("SYS_STATUS", 3.0).errors_count2

    # unsigned: no answer at all within 1.5 s
    v.command_long(mavlink.MAV_CMD_REQUEST_MESSAGE, float(mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION))
    sent = v.sent_at
    answer = v.recv(["AUTOPILOT_VERSION", "COMMAND_ACK"], 1.5, fail=False)
    assert answer is None, f"an unsigned COMMAND_LONG was answered: {answer}"
    s = v.recv("SYS_STATUS", 5.0, cond=lambda m: m.errors_count2 > before,
               what=f"SYS_STATUS with errors_count2 above {before} (unsigned frames dropped)")
    assert s.errors_count2 >= before + 1

    # signed (pymavlink signs every frame after setup_signing)
    v.conn.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=lambda mav, msg_id: True)
    av = v.request_message(mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, "AUTOPILOT_VERSION")
    assert av.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    a = v.ack(mavlink.MAV_CMD_REQUEST_MESSAGE)
    assert a.result == mavlink.MAV_RESULT_ACCEPTED
    assert v.sent_at > sent
    # the signed command was not counted as dropped
    after = v.recv("SYS_STATUS", 3.0, since=v.sent_at).errors_count2
    assert after == s.errors_count2, "signed frames must not count as dropped"
