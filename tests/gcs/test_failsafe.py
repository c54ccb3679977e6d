"""The ground-station-loss failsafe: FS_GCS_TO (s, 0 = off) without a GCS HEARTBEAT triggers
FS_GCS_ACT (0 continue, 1 hold, 2 disarm)."""

import time

from conftest import armed


def test_gcs_heartbeat_loss_disarms(vehicle):
    assert vehicle.param_set("FS_GCS_TO", 2.0).param_value == 2.0
    assert vehicle.param_set("FS_GCS_ACT", 2.0).param_value == 2.0
    vehicle.arm()  # our HEARTBEATs go out once a second meanwhile
    # still armed a while later, as long as we keep sending heartbeats
    vehicle.collect("HEARTBEAT", 3.0)
    hb = vehicle.heartbeat(2.0)
    assert armed(hb), "disarmed although the ground station kept sending HEARTBEAT"

    vehicle.heartbeats = False
    silent_since = vehicle._last_hb_sent
    limit = 2.0 + 2.0  # FS_GCS_TO + 2 s, from our last heartbeat
    hb = vehicle.heartbeat(max(0.1, silent_since + limit - time.monotonic()),
                           cond=lambda m: not armed(m),
                           what=f"HEARTBEAT showing disarmed within {limit} s of the last GCS "
                                "heartbeat")
    assert not armed(hb)
    vehicle.statustext_matching(lambda t: "failsafe" in t.lower(), 2.0,
                                "STATUSTEXT mentioning the failsafe", since=silent_since)


def test_no_failsafe_when_off(vehicle):
    assert vehicle.param_set("FS_GCS_TO", 0.0).param_value == 0.0
    # The action that would show: a disarm.
    assert vehicle.param_set("FS_GCS_ACT", 2.0).param_value == 2.0
    vehicle.arm()
    vehicle.heartbeats = False
    beats = vehicle.collect("HEARTBEAT", 4.5)
    assert beats and all(armed(m) for m in beats), "FS_GCS_TO = 0 must not trigger a failsafe"


def test_no_failsafe_while_heartbeats_come(vehicle):
    """FS_GCS_TO = 1 s and heartbeats every second (the fixture sends them while it waits):
    nothing fires in 4 s, and no failsafe STATUSTEXT comes."""
    assert vehicle.param_set("FS_GCS_TO", 1.5).param_value == 1.5
    assert vehicle.param_set("FS_GCS_ACT", 2.0).param_value == 2.0
    vehicle.arm()
    beats = vehicle.collect("HEARTBEAT", 4.0)
    assert beats and all(armed(m) for m in beats), "disarmed while the ground station beat"
    assert not [t for _, t in vehicle.statustexts if "failsafe" in t], vehicle.statustexts
