"""kill -9 (and SIGSTOP) of each of the device's processes, with real processes and a real client."""

from __future__ import annotations

import os
import signal
import time

from pvitune.link import new_request_id

from ..common import wait_for
from .procs import alive, children


def test_the_network_side_killed_is_restarted_and_the_loop_never_stopped(start_device, connect):
    device = start_device()
    client = connect(device)
    push = new_request_id()
    assert client.set_config({"body_mass_kg": 90.0}, expected_version=1, request_id=push)["version"] == 2
    assert client.set_mode("passive")["ok"]
    pids = wait_for(lambda: (c := children(device.process.pid)) and len(c) == 2 and c, 10, "both children")
    before = wait_for(lambda: client.latest_telemetry, 5, "telemetry")
    os.kill(pids["network"], signal.SIGKILL)
    wait_for(lambda: not client.connected, 5, "the client to notice the link loss")
    wait_for(lambda: client.connected, 20, "the link to come back")
    new = wait_for(lambda: (c := children(device.process.pid)).get("network") not in (None, pids["network"]) and c,
                   5, "a new network process")
    assert new["control"] == pids["control"], "the control process is the same one"
    status = client.status()
    assert status["instance"] == client.last_status["instance"]
    assert status["config_version"] == 2 and client.config()["config"]["body_mass_kg"] == 90.0
    # The push retried across the restart (its reply lost with the old process) is answered, not applied again.
    again = client.set_config({"body_mass_kg": 90.0}, expected_version=1, request_id=push)
    assert again["ok"] and again["duplicate"] is True and again["version"] == 2, again
    assert client.status()["config_version"] == 2
    time.sleep(0.5)
    client.drain_telemetry()
    after = wait_for(lambda: client.drain_telemetry()[-100:], 5, "telemetry again")
    assert [s["seq"] for s in after] == list(range(after[0]["seq"], after[0]["seq"] + len(after)))
    # The control loop ran on through the restart: as many ticks as the wall clock says, none skipped.
    ticks, seconds = after[-1]["seq"] - before["seq"], after[-1]["t_unix"] - before["t_unix"]
    assert seconds > 0.5 and abs(ticks - 220 * seconds) < 0.03 * 220 * seconds, (ticks, seconds)
    assert client.set_config({"body_mass_kg": 91.0}, expected_version=2)["ok"] is True
    assert device.stop() == 0


def test_the_control_side_killed_puts_the_actuator_safe_and_the_status_says_why(start_device, connect):
    device = start_device()
    client = connect(device)
    events: list[dict] = []
    client.on_event(events.append)
    pids = wait_for(lambda: (c := children(device.process.pid)) and len(c) == 2 and c, 10, "both children")
    os.kill(pids["control"], signal.SIGKILL)
    fault = wait_for(lambda: next((e for e in events if e["kind"] == "control_fault"), None), 5,
                     "the control_fault event")
    assert "died" in fault["reason"] and "SIGKILL" in fault["reason"]
    status = client.status()
    assert status["mode"] == "off" and status["mode_requested"] == "off" and status["estopped"] is True
    assert device.stop() == 1, "a run whose control process failed does not end well"


def test_a_stalled_control_side_is_killed_by_the_watchdog(start_device, connect):
    device = start_device()
    client = connect(device)
    events: list[dict] = []
    client.on_event(events.append)
    pids = wait_for(lambda: (c := children(device.process.pid)) and len(c) == 2 and c, 10, "both children")
    os.kill(pids["control"], signal.SIGSTOP)
    fault = wait_for(lambda: next((e for e in events if e["kind"] == "control_fault"), None), 5,
                     "the control_fault event")
    assert "stalled" in fault["reason"]
    assert wait_for(lambda: not alive(pids["control"]), 5, "the stalled process to be killed")
    assert client.status()["mode"] == "off"


def test_the_supervisor_killed_takes_both_sides_with_it(start_device, connect):
    device = start_device()
    client = connect(device)
    pids = wait_for(lambda: (c := children(device.process.pid)) and len(c) == 2 and c, 10, "both children")
    device.kill()
    wait_for(lambda: not alive(pids["network"]) and not alive(pids["control"]), 5, "both children to end")
    wait_for(lambda: not client.connected, 5, "the device to vanish from the network")
