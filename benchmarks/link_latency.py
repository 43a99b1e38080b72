"""Telemetry one-way latency and loss at 220 and 1000 Hz, and command round trips, over loopback Zenoh.

A real `pvitune device` process and a `DeviceClient` in this process. One-way latency = arrival time in the
client's receiver thread (after JSON decoding) minus the sample's `t_unix` (taken at the start of the device's
tick, so it includes the tick's own work); both ends read the same host clock. Loss = sequence numbers missing
among those expected while subscribed. Round trip = `command()` call to decoded reply, for `ping` (no work) and
`set_mode passive` (validated and posted to the controller). Prints one JSON object.
Usage: python benchmarks/link_latency.py [--seconds S] [--commands N] [--rt-priority N]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

from pvitune.device.launch import spawn_device
from pvitune.link import DeviceClient

RATES = (220.0, 1000.0)


def percentiles_ms(values_s: list[float]) -> dict:
    a = np.asarray(values_s) * 1e3
    return {"p50_ms": round(float(np.percentile(a, 50)), 4), "p99_ms": round(float(np.percentile(a, 99)), 4),
            "max_ms": round(float(a.max()), 4), "n": int(a.size)}


def measure(rate: float, seconds: float, commands: int, rt_priority: int) -> dict:
    device = spawn_device(f"lat{int(rate)}", args=["--rate", str(rate), "--rt-priority", str(rt_priority)],
                          stderr=subprocess.DEVNULL)
    try:
        with DeviceClient([device.endpoint], device.device_id, wait=15, telemetry_buffer=1 << 16) as client:
            latencies: list[float] = []
            seqs: list[int] = []
            measuring = [False]

            def on_sample(sample: dict) -> None:
                if measuring[0]:
                    latencies.append(time.time() - sample["t_unix"])
                    seqs.append(sample["seq"])

            client.on_telemetry(on_sample)
            time.sleep(0.5)  # settle after connecting
            measuring[0] = True
            time.sleep(seconds)
            measuring[0] = False
            expected = seqs[-1] - seqs[0] + 1
            telemetry = {"target_hz": rate, "received": len(seqs), "expected": expected,
                         "lost": expected - len(set(seqs)), "loss_pct": round((expected - len(set(seqs))) / expected
                                                                            * 100, 4),
                         "one_way": percentiles_ms(latencies)}
            round_trips = {}
            for name, payload in (("ping", {}), ("set_mode", {"mode": "passive"})):
                times = []
                for _ in range(commands):
                    started = time.perf_counter()
                    reply = client.command(name, payload)
                    times.append(time.perf_counter() - started)
                    assert reply["ok"], reply
                    time.sleep(0.002)
                round_trips[name] = percentiles_ms(times)
    finally:
        device.stop()
    return {"telemetry": telemetry, "command_round_trip": round_trips}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--commands", type=int, default=300)
    parser.add_argument("--rt-priority", type=int, default=50,
                        help="SCHED_FIFO priority for the device and for this client (its threads inherit it); "
                             "0: normal scheduler")
    args = parser.parse_args()
    priority = args.rt_priority
    if priority:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except OSError:
            priority = 0
    result = {"scheduler": f"SCHED_FIFO {priority}" if priority else "default",
              "load_average_before": [round(x, 2) for x in os.getloadavg()]}
    result.update({f"{int(rate)}hz": measure(rate, args.seconds, args.commands, priority) for rate in RATES})
    json.dump(result, sys.stdout, indent=1)
    print()


if __name__ == "__main__":
    main()
