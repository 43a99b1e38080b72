"""This stride's tibia-angle offset, read from the last stride's range, so phi can be taken about a centre that
moves with the walk.

Why: from stride to stride the whole shank portrait shifts by a degree or so (posture, trunk lean, a strap that
gives). Where the portrait passes close to the calibrated centre (a small portrait, a stance loop) one degree moves
phi by three or more, and where the map is flat that is several gait %: the largest single cause of the fused
estimator's worst strides on small, irregular portraits (docs/phase-calibration.md). The centre of the angle's range
over a stride (the mean of its most forward angle in late swing and its most backward one near toe-off) follows
that shift to a few tenths of a degree, while the walk's own running mean of it carries the day's offset (another
shoe, a re-donned sensor), which the map's online correction already learns. So each stride starts with the angle
shifted by the last stride's departure from the running mean, and the shift fades out linearly over the stride
(the offset wanders on; by the next heel strike the last stride says little). O(1) per tick.
"""

from __future__ import annotations

import math

from .cadence import running_gain
from .phase import CpcParams, phase_deg

LOW_WINDOW_PCT = (40.0, 90.0)
"""Progress (% of the expected period) within which the stride's most backward angle is sought (toe-off, 60-75 %;
to 90 % so that a late toe-off in a stride 8-10 % longer than expected stays inside)."""
HIGH_FROM_PCT = 70.0
"""Progress from which the stride's most forward angle is sought (late swing, until the heel strike)."""
CENTRE_GAIN = 0.2
"""Share of the way each regular stride moves the walk's running mean centre (1/n for the first strides)."""
MAX_SHIFT_DEG = 5.0
"""A larger departure is not an offset (a stumble, a turn): the stride starts unshifted."""


class PortraitCentre:
    """The last stride's angle offset against the walk's running mean centre; `phi` applies it."""

    __slots__ = ("_cpc", "_hi", "_lo", "_mean", "_shift", "_strides")

    def __init__(self, cpc: CpcParams) -> None:
        self._cpc = cpc
        self._mean = 0.0
        """Running mean of the strides' centres (deg)."""
        self._strides = 0
        self._shift = 0.0
        """This stride's offset at its heel strike (deg): the last stride's centre minus the running mean."""
        self._hi = -math.inf
        self._lo = math.inf

    def observe(self, progress: float, theta: float) -> None:
        """One sample `progress` % into the stride."""
        if progress >= HIGH_FROM_PCT and theta > self._hi:
            self._hi = theta
        if LOW_WINDOW_PCT[0] <= progress <= LOW_WINDOW_PCT[1] and theta < self._lo:
            self._lo = theta

    def end_stride(self, regular: bool) -> None:
        """A heel strike: a regular stride's range sets the next stride's shift; any other starts it unshifted."""
        shift = 0.0
        if regular and self._hi > -math.inf and self._lo < math.inf:
            centre = 0.5 * (self._hi + self._lo)
            self._strides += 1
            if self._strides > 1:
                shift = centre - self._mean
                shift = shift if -MAX_SHIFT_DEG < shift < MAX_SHIFT_DEG else 0.0
            self._mean += running_gain(self._strides, CENTRE_GAIN) * (centre - self._mean)
        self._shift = shift
        self._hi = -math.inf
        self._lo = math.inf

    def phi(self, phi: float, progress: float, theta: float, velocity_dps: float) -> float:
        """phi of the angle less this stride's offset, faded out by the end of the stride (`phi` itself if none)."""
        if self._shift == 0.0 or progress >= 100.0:
            return phi
        return phase_deg(theta - self._shift * (1.0 - 0.01 * progress), velocity_dps, self._cpc)
