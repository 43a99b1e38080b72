"""Synthetic walkers built from the reference shank curve: time warps, amplitude/offset and noise per stride."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
import pytest
from scipy.interpolate import CubicSpline

from pvitune.control.config import merge
from pvitune.control.cpc import Strides, calibrate_phase
from pvitune.control.filters import moving_average
from pvitune.control.volitional import EmgCalibration
from pvitune.defaults import default_config_dict
from pvitune.reference import load_reference


@dataclass
class Walk:
    t: np.ndarray
    theta: np.ndarray
    thetadot: np.ndarray
    heel_strike: np.ndarray
    strikes: np.ndarray

    def frame(self) -> pd.DataFrame:
        return pd.DataFrame({"t": self.t, "tibia_angle_deg": self.theta, "tibia_velocity_dps": self.thetadot,
                             "heel_strike": self.heel_strike})


def synthetic_walk(strides: int, seed: int = 0, band: str = "Slow", stride_s: float = 1.25, cv: float = 0.02,
                   rate_hz: float = 220.0, noise_deg: float = 0.3, gyro_noise: float = 5.0) -> Walk:
    ref = load_reference(band)
    shank = CubicSpline(ref.pct, np.r_[ref.shank_deg[:-1], ref.shank_deg[0]], bc_type="periodic")
    rng = np.random.default_rng(seed)
    t_parts, th_parts, hs_parts = [], [], []
    t0 = 0.0
    for _ in range(strides):
        period = stride_s * (1.0 + cv * rng.standard_normal())
        n = int(period * rate_hz)
        tt = np.arange(n) / rate_hz
        # smooth monotone time warp within the stride
        warp = 100.0 * (tt / period + 0.01 * rng.standard_normal() * np.sin(2 * np.pi * tt / period))
        th_parts.append(shank(warp) * (1 + 0.04 * rng.standard_normal()) + 0.8 * rng.standard_normal())
        t_parts.append(t0 + tt)
        hs = np.zeros(n, dtype=int)
        hs[0] = 1
        hs_parts.append(hs)
        t0 += n / rate_hz
    t = np.concatenate(t_parts)
    theta = np.concatenate(th_parts) + noise_deg * rng.standard_normal(t.size)
    vel = moving_average(np.gradient(theta, t) + gyro_noise * rng.standard_normal(t.size), 15)
    hs = np.concatenate(hs_parts)
    return Walk(t, theta, vel, hs, np.flatnonzero(hs))


@pytest.fixture
def walk():
    return synthetic_walk


@pytest.fixture(scope="module")
def full_config() -> dict:
    """A config with a phase calibration (paper estimator) and an EMG calibration."""
    w = synthetic_walk(15, seed=4)
    cal = calibrate_phase(Strides.from_recording(w.t, w.theta, w.thetadot, w.strikes))
    emg = EmgCalibration.from_slopes(1.0, 1.0, 4.0, 0.25).to_dict()
    return merge(default_config_dict(75.0), {"phase": cal.to_phase_config("paper").to_dict(), "emg": emg})
