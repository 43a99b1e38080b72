"""One controller tick in hvc mode, and one phase calibration on 20 strides; prints one JSON object.

Baseline in the same run: the tick of the paper's passive controller (the least work a tick can do), so that the
ratio hvc/passive is comparable across machines. Medians over repeated batches (shared, noisy machines).
"""

from __future__ import annotations

import json
import statistics
import time
from dataclasses import replace

import numpy as np

from pvitune.control.config import config_from_dict, merge
from pvitune.control.controller import Controller, SensorSample
from pvitune.control.cpc import Strides, calibrate_phase
from pvitune.control.volitional import EmgCalibration
from pvitune.defaults import default_config_dict
from pvitune.reference import load_reference

RATE = 220.0


def walk(strides: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Reference shank strides with 2 % period variability and sensor noise."""
    ref = load_reference("Slow")
    rng = np.random.default_rng(seed)
    t, th, starts, t0 = [], [], [], 0.0
    for _ in range(strides):
        n = int(1.25 * (1 + 0.02 * rng.standard_normal()) * RATE)
        starts.append(sum(len(x) for x in th))
        th.append(np.interp(np.linspace(0, 100, n, endpoint=False), ref.pct, ref.shank_deg))
        t.append(t0 + np.arange(n) / RATE)
        t0 += n / RATE
    tt, theta = np.concatenate(t), np.concatenate(th) + 0.3 * rng.standard_normal(sum(map(len, th)))
    vel = np.convolve(np.gradient(theta, tt), np.ones(15) / 15, mode="same")
    return tt, theta, vel, np.array(starts)


def tick_times(ctl: Controller, samples: list[SensorSample], passes: int = 10) -> list[float]:
    """Microseconds of every single tick over several passes (timer overhead ~0.1 us included).

    Each pass is the walk again, later in time: a clock that stepped back would stop the heel-strike detector,
    and the estimator would time its map-only path."""
    out = []
    clock = time.perf_counter_ns
    span = samples[-1].t - samples[0].t + 1.0 / RATE
    for k in range(passes):
        later = [replace(s, t=s.t + k * span) for s in samples]
        for s in later:
            t0 = clock()
            ctl.tick(s)
            out.append((clock() - t0) / 1e3)
    return out


def main() -> None:
    t, theta, vel, strikes = walk(21)
    cal = calibrate_phase(Strides.from_recording(t, theta, vel, strikes))
    emg = EmgCalibration.from_slopes(1.0, 1.0, 4.0, 0.25).to_dict()
    cfg = config_from_dict(merge(default_config_dict(), {"phase": cal.to_phase_config().to_dict(), "emg": emg}))
    rng = np.random.default_rng(1)
    samples = [SensorSample(float(a), float(b), float(c), 0.8 if (i % 275) < 90 else 0.0, 0.3,
                            float(rng.normal(0, 0.4)), float(rng.normal(0, 0.3)), 2.0, 10.0)
               for i, (a, b, c) in enumerate(zip(t[:2000], theta[:2000], vel[:2000]))]
    hvc = tick_times(Controller(cfg, RATE, "hvc"), samples)
    passive = tick_times(Controller(cfg, RATE, "passive"), samples)
    strides = Strides.from_recording(t, theta, vel, strikes)
    cal_ms, fused_ms = [], []
    for _ in range(7):  # alternating: the paper's calibration, then the fused one (+ its cross-validation)
        for centre, times in (("paper", cal_ms), ("monotone", fused_ms)):
            t0 = time.perf_counter()
            calibrate_phase(strides, centre)
            times.append((time.perf_counter() - t0) * 1e3)
    print(json.dumps({
        "tick_us_median": round(statistics.median(hvc), 3),
        "tick_us_p99": round(float(np.percentile(hvc, 99)), 3),
        "calibration_ms_median": round(statistics.median(cal_ms), 2),
        "fused_calibration_ms_median": round(statistics.median(fused_ms), 2),
        "ratio_fused_over_paper_calibration": round(statistics.median(fused_ms) / statistics.median(cal_ms), 2),
        "baseline_passive_tick_us_median": round(statistics.median(passive), 3),
        "ratio_hvc_over_passive": round(statistics.median(hvc) / statistics.median(passive), 3),
        "calibration_strides": len(strides),
        "period_us_at_220hz": round(1e6 / RATE, 1),
    }))


if __name__ == "__main__":
    main()
