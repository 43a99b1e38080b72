"""Telemetry ring and stride cutting on synthetic samples with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pvitune.dashboard.live_data import GRID_PCT, StrideTracker, TelemetryRing

RATE = 220.0


def walk(seconds: float, stride_s: float = 1.2, est_offset: float = 0.0, start_seq: int = 1) -> list[dict]:
    """Samples of a perfectly periodic walk: stride counter steps at every stride_s, ankle = gait % / 10."""
    out = []
    for i in range(int(seconds * RATE)):
        t = i / RATE
        true = 100.0 * (t % stride_s) / stride_s
        out.append({"t": t, "seq": start_seq + i, "stride": int(t // stride_s), "gait_pct": (true + est_offset) % 100,
                    "ankle_angle_deg": true / 10.0, "torque_nm": -true, "power_w": 1.0, "mode": "pvic",
                    "tibia_angle_deg": None})
    return out


def test_ring_keeps_the_last_capacity_samples_in_order_and_nulls_as_nan():
    ring = TelemetryRing(capacity=100)
    samples = walk(1.0)  # 220 samples: wraps twice
    ring.extend(samples[:150])
    ring.extend(samples[150:])
    last = ring.last(1000)
    assert last["seq"].size == 100
    np.testing.assert_array_equal(last["seq"], np.arange(121, 221))
    assert np.isnan(last["tibia_angle_deg"]).all()
    assert ring.latest["seq"] == 220 and ring.lost == 0


def test_ring_counts_samples_missing_by_seq():
    ring = TelemetryRing()
    samples = walk(0.2)
    ring.extend([s for s in samples if s["seq"] not in (5, 6, 30)])
    assert ring.lost == 3


def test_since_returns_each_sample_once():
    ring = TelemetryRing(capacity=64)
    samples = walk(0.5)
    seen, cursor = [], 0
    for chunk in (samples[:10], samples[10:50], samples[50:60]):
        ring.extend(chunk)
        cols, cursor = ring.since(cursor)
        seen += cols["seq"].tolist()
    assert seen == [s["seq"] for s in samples[:60]]


def test_window_is_the_last_seconds_of_device_time():
    ring = TelemetryRing()
    ring.extend(walk(5.0))
    w = ring.window(2.0)
    assert w["t"][-1] - w["t"][0] == pytest.approx(2.0, abs=1.0 / RATE)


def test_strides_are_resampled_on_gait_pct_with_the_gait_error():
    tracker = StrideTracker()
    ring = TelemetryRing()
    ring.extend(walk(6.1, stride_s=1.2, est_offset=3.0))
    cols, _ = ring.since(0)
    tracker.update(cols)
    # strides 1..4 completed (stride 0 has no heel strike at its start); 4 kept
    assert [s.number for s in tracker.strides] == [1, 2, 3, 4]
    last = tracker.strides[-1]
    assert last.duration_s == pytest.approx(1.2, abs=1.5 / RATE)
    np.testing.assert_allclose(last.curves["ankle_angle_deg"][:100], GRID_PCT[:100] / 10.0, atol=0.06)
    assert last.gait_error_mean_pct == pytest.approx(3.0, abs=0.1)
    assert last.gait_error_max_pct == pytest.approx(3.0, abs=0.6)


def test_current_stride_is_drawn_up_to_where_it_is():
    tracker = StrideTracker()
    ring = TelemetryRing()
    ring.extend(walk(3.0, stride_s=1.2))  # 0.6 s into stride 2: half way
    tracker.update(ring.since(0)[0])
    cur = tracker.current()
    assert cur is not None
    reached = GRID_PCT[np.isfinite(cur["ankle_angle_deg"])]
    assert reached.max() == pytest.approx(50.0, abs=1.0)


def test_heel_strike_truth_exists_only_for_completed_strides():
    tracker = StrideTracker()
    ring = TelemetryRing()
    ring.extend(walk(3.0, stride_s=1.2))
    cols = ring.since(0)[0]
    tracker.update(cols)
    truth = tracker.truth(cols["t"], cols["stride"])
    in_stride_1 = cols["stride"] == 1
    expected = 100.0 * (cols["t"][in_stride_1] - 1.2) / 1.2
    np.testing.assert_allclose(truth[in_stride_1], expected, atol=1e-6)
    assert np.isnan(truth[cols["stride"] == 0]).all() and np.isnan(truth[cols["stride"] == 2]).all()


def test_a_lost_sample_does_not_merge_strides():
    samples = [s for s in walk(4.0, stride_s=1.2) if s["seq"] % 37 != 0]
    tracker = StrideTracker()
    ring = TelemetryRing()
    ring.extend(samples)
    tracker.update(ring.since(0)[0])
    assert all(math.isclose(s.duration_s, 1.2, abs_tol=3 / RATE) for s in tracker.strides)
