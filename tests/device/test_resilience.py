"""The link under stress: crashing and slow clients, a vanishing device, a device restart."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import textwrap
import time

from pvitune.device.launch import free_tcp_port

SUBSCRIBER = textwrap.dedent("""
    import sys, time, zenoh
    from pvitune.link.session import open_session, wait_for_peer
    endpoint, key, delay = sys.argv[1], sys.argv[2], float(sys.argv[3])
    session = open_session(connect=[endpoint])
    assert wait_for_peer(session, 10)
    session.declare_subscriber(key, lambda sample: time.sleep(delay))  # a callback that blocks Zenoh's receive path
    print("ready", flush=True)
    time.sleep(60)
""")


def run_subscriber(endpoint: str, key: str, delay_s: float) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-c", SUBSCRIBER, endpoint, key, str(delay_s)], stdout=subprocess.PIPE)
    assert proc.stdout.readline().strip() == b"ready"
    return proc


def test_loop_statistics_stay_sane_under_a_slow_subscriber(start_device):
    device = start_device("--duration", "4", "--stats-json", stdout=subprocess.PIPE)
    slow = run_subscriber(device.endpoint, f"pvitune/{device.device_id}/**", 0.05)
    try:
        out, _ = device.process.communicate(timeout=40)
    finally:
        slow.kill()
        slow.wait()
    assert device.process.returncode == 0
    stats = json.loads(out)
    # The loop neither stalled nor slowed: the network side absorbed the back-pressure.
    assert abs(stats["rate_hz"] - 220.0) < 220.0 * 0.05, stats
    assert stats["ticks"] >= 0.9 * 220 * 4, stats
    assert stats["tick_us_median"] < 1e6 / 220, stats


def test_a_client_that_crashes_does_not_disturb_the_device(start_device, connect, wait_for):
    device = start_device()
    client = connect(device)
    crasher = run_subscriber(device.endpoint, f"pvitune/{device.device_id}/telemetry", 0.0)
    time.sleep(0.3)
    client.drain_telemetry()
    crasher.send_signal(signal.SIGKILL)
    crasher.wait()
    samples: list[dict] = []
    assert wait_for(lambda: samples.extend(client.drain_telemetry()) or len(samples) > 300, 10)
    seqs = [s["seq"] for s in samples]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))
    assert client.set_mode("passive")["ok"] is True
    assert client.status()["loop"]["ticks"] > 0


def test_client_notices_a_silent_device_and_resynchronises_after_a_restart(start_device, connect, wait_for,
                                                                               tmp_path):
    port = free_tcp_port()
    first = start_device(device_id="restart", port=port)
    client = connect(first)
    changes: list[bool] = []
    client.on_connection(changes.append)
    first_instance = client.last_status["instance"]
    assert client.set_config({"body_mass_kg": 90.0})["version"] == 2

    # A frozen device (no FIN, no keep-alives) is noticed through the 1 s lease.
    first.process.send_signal(signal.SIGSTOP)
    assert wait_for(lambda: not client.connected, 5.0), "a silent device was not noticed"
    first.process.send_signal(signal.SIGCONT)
    first.kill()

    profile = tmp_path / "user.yaml"
    profile.write_text("config:\n  body_mass_kg: 81.0\n")
    second = start_device("--profile", str(profile), device_id="restart", port=port)
    assert client.wait_connected(15.0), "did not reconnect to the restarted device"
    assert wait_for(lambda: client.last_status["instance"] != first_instance, 5.0)
    assert client.last_config["version"] == 1
    assert client.last_config["config"]["body_mass_kg"] == 81.0
    assert client.resyncs >= 2
    assert changes[:1] == [False] and True in changes
    assert wait_for(lambda: (client.latest_telemetry or {}).get("seq", 10**9) < 10_000, 5.0)
    assert client.set_config({"body_mass_kg": 82.0}, expected_version=1)["ok"] is True
    second.stop()
