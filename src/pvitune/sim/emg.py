"""Raw surface EMG: band-limited noise whose RMS follows the muscle's activation (plus the amplifier's floor)."""

from __future__ import annotations

import math
import random


class EmgChannel:
    """One electrode: white noise high-passed at `highpass_hz` (as the sensor's 20 Hz band-pass edge), sampled at
    `rate_hz`, scaled so that its RMS is sqrt((gain * activation)^2 + floor^2)."""

    def __init__(self, rng: random.Random, rate_hz: float, gain: float, floor: float, highpass_hz: float) -> None:
        rc = 1.0 / (2.0 * math.pi * highpass_hz)
        dt = 1.0 / rate_hz
        self._alpha = rc / (rc + dt)
        self._unit = math.sqrt((1.0 + self._alpha) / 2.0) / self._alpha  # output variance 2a^2/(1+a) -> 1
        self._gauss = rng.gauss
        self._gain = gain
        self._floor2 = floor * floor
        self._x = 0.0
        self._y = 0.0

    def sample(self, activation: float) -> float:
        """Next raw sample for a muscle activation (1.0 = a maximal voluntary contraction)."""
        x = self._gauss(0.0, 1.0)
        self._y = self._alpha * (self._y + x - self._x)
        self._x = x
        a = self._gain * activation
        return math.sqrt(a * a + self._floor2) * self._unit * self._y
