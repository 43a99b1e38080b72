"""A periodic loop on absolute deadlines: tick k is due at t0 + k/rate, so sleep errors never accumulate."""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable

from .loop_stats import LoopStatsRecorder

MAX_RATE_HZ = 1000.0
SPIN_S = 0.0002
"""Busy-wait the last 0.2 ms before a deadline (capped at 5 % of the period): `time.sleep` overshoots by
~50-100 us on Linux."""
CATCH_UP_S = 0.25
"""After a stall shorter than this the missed ticks run at once (the tick count, and a lockstep simulation's clock,
stay true to wall time); after a longer one they are skipped (the data they would have used is stale anyway)."""


class RealtimeLoop:
    """Calls `step(start)` at `rate_hz` until `stop` is set, recording timing in `stats`."""

    def __init__(self, rate_hz: float, step: Callable[[float], None], stats: LoopStatsRecorder | None = None,
                 spin_s: float = SPIN_S, catch_up_s: float = CATCH_UP_S,
                 clock: Callable[[], float] = time.perf_counter) -> None:
        if not 0 < rate_hz <= MAX_RATE_HZ:
            raise ValueError(f"rate must be in (0, {MAX_RATE_HZ:g}] Hz, got {rate_hz:g}")
        self.rate_hz = rate_hz
        self.period_s = 1.0 / rate_hz
        self.step = step
        self.stats = stats or LoopStatsRecorder(rate_hz)
        self.spin_s = min(spin_s, 0.05 * self.period_s)
        self.catch_up_s = catch_up_s
        self.clock = clock

    def run(self, stop: threading.Event) -> None:
        clock, sleep, period, spin, catch_up = self.clock, time.sleep, self.period_s, self.spin_s, self.catch_up_s
        stats, step = self.stats, self.step
        deadline = clock()
        while not stop.is_set():
            wait = deadline - clock() - spin
            if wait > 0:
                sleep(wait)
            while clock() < deadline:
                pass
            start = clock()
            step(start)
            end = clock()
            stats.record(start, end - start)
            deadline += period
            late = end - deadline
            if late > 0:
                stats.overruns += 1
                if late > catch_up:
                    lost = math.floor(late / period)
                    deadline += lost * period
                    stats.skipped += lost
