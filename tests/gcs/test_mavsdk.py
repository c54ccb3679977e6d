"""The ground-station endpoint against MAVSDK-Python 4.x (`mavsdk` on PyPI, 4.x: the native
binding on libcmavsdk through ctypes, with an asyncio API in `mavsdk.asyncio`; no mavsdk_server
process). Checked against the installed package: `Mavsdk(Configuration)`,
`add_any_connection(url)`, `first_autopilot(timeout_s)` returning a System or None, plugins
made from a System (`TelemetryAsync(system)`, ...), `subscribe_attitude_euler()` as the async
stream (`attitude_euler()` is the last value, polled), `ActionAsync.arm()/disarm()` raising
ActionError on failure, `ParamAsync.get_param_float(name)` returning the float."""

import asyncio

import pytest

from conftest import free_udp_port

mavsdk_asyncio = pytest.importorskip("mavsdk.asyncio")
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.asyncio.plugins.action import ActionAsync  # noqa: E402
from mavsdk.asyncio.plugins.param import ParamAsync  # noqa: E402
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync  # noqa: E402


async def within(what, seconds, awaitable):
    try:
        return await asyncio.wait_for(awaitable, seconds)
    except asyncio.TimeoutError:
        pytest.fail(f"MAVSDK: {what} did not finish within {seconds} s")


async def first_n(agen, n):
    out = []
    async for item in agen:
        out.append(item)
        if len(out) >= n:
            break
    await agen.aclose()
    return out


async def until(agen, pred):
    async for item in agen:
        if pred(item):
            await agen.aclose()
            return item


async def scenario(port):
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as drone:
        await drone.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await within("first_autopilot", 10.0, drone.first_autopilot(timeout_s=8.0))
        assert system is not None, "first_autopilot found no autopilot in 8 s"
        assert await system.get_system_id() == 1
        assert await system.has_autopilot()
        assert await system.is_connected()

        telemetry = TelemetryAsync(system)
        samples = await within("five attitude_euler samples", 5.0,
                               first_n(telemetry.subscribe_attitude_euler(), 5))
        for s in samples:
            assert abs(s.roll_deg) < 5.0 and abs(s.pitch_deg) < 5.0, vars(s)

        param = ParamAsync(system)
        kp = await within("get_param_float(BAL_KP)", 10.0, param.get_param_float("BAL_KP"))
        assert isinstance(kp, float) and kp == kp  # not NaN

        action = ActionAsync(system)
        await within("action.arm", 10.0, action.arm())  # raises ActionError unless ACCEPTED
        await within("armed in telemetry", 5.0, until(telemetry.subscribe_armed(), bool))
        await within("action.disarm", 10.0, action.disarm())
        await within("disarmed in telemetry", 5.0,
                     until(telemetry.subscribe_armed(), lambda armed: not armed))
        return kp


def test_mavsdk_connects_reads_arms_disarms(start_ballbot):
    port = free_udp_port()
    # MAVSDK binds udpin://127.0.0.1:PORT inside add_any_connection; the autopilot resends its
    # heartbeat every second, so the ones sent before that are not missed for long.
    ballbot = start_ballbot(port)
    try:
        kp = asyncio.run(asyncio.wait_for(scenario(port), 60.0))
    except asyncio.TimeoutError:
        pytest.fail("the MAVSDK scenario did not finish in 60 s")
    ballbot.check_alive()
    assert kp > 0.0
