"""What a set of curves will do: the expected torque along the able-bodied reference kinematics (paper Fig. 3c)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..control.curves import PeriodicCurve
from ..control.impedance import CURVE_NAMES, ImpedanceModel, expected_torque
from ..reference import ReferenceChoice, load_choice
from .curve_draft import Curves

DEFAULT_STRIDE_S = 1.25


@dataclass(frozen=True)
class ReferenceKinematics:
    """One reference (data set and band) on a gait-% grid, with the ankle velocity the torque law needs."""

    pct: np.ndarray
    ankle_deg: np.ndarray
    ankle_sd_deg: np.ndarray
    ankle_velocity_dps: np.ndarray
    torque_nm_per_kg: np.ndarray
    power_w_per_kg: np.ndarray
    toe_off_pct: float


@lru_cache(maxsize=16)
def reference_kinematics(choice: ReferenceChoice = ReferenceChoice(),
                         stride_s: float = DEFAULT_STRIDE_S) -> ReferenceKinematics:
    ref = load_choice(choice)
    # d(angle)/d(gait %) x (100 % per stride) / (s per stride); periodic ends so 0 % and 100 % agree.
    dpct = np.gradient(ref.ankle_deg, ref.pct)
    return ReferenceKinematics(ref.pct, ref.ankle_deg, ref.ankle_sd_deg, dpct * 100.0 / stride_s,
                               ref.torque_nm_per_kg, ref.power_w_per_kg, ref.toe_off_pct)


def model_from_curves(curves: Curves) -> ImpedanceModel | None:
    """The impedance model of these knots, or None while they are invalid (e.g. a typed value out of order)."""
    try:
        return ImpedanceModel(*(PeriodicCurve(*curves[name]) for name in CURVE_NAMES))
    except ValueError:
        return None


def expected_torque_per_kg(curves: Curves, kin: ReferenceKinematics) -> np.ndarray:
    """Nm/kg on `kin.pct`; NaN everywhere while the knots are invalid."""
    model = model_from_curves(curves)
    if model is None:
        return np.full_like(kin.pct, np.nan)
    return expected_torque(model, kin.pct, kin.ankle_deg, kin.ankle_velocity_dps)
