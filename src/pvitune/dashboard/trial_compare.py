"""Two trials side by side: their ensembles (mean ± 1 SD over strides against gait %) with the able-bodied
reference, the change of each of the paper's metrics, and what was changed on the prosthesis between them.

The config differences are `analysis.configs.differences` (the same sentences as the visit report): from the config
in force at the end of the first trial to the one at the start of the second, plus the mode.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from ..analysis import configs
from ..analysis.report import ROWS, format_value
from ..analysis.strides import GRID_PCT
from ..analysis.visit_report import MODE_NAMES
from ..reference import ReferenceChoice, load_choice
from .trials import Trial

CURVES = (("ankle_deg", "ankle_deg"), ("torque_nm_per_kg", "torque_nm_per_kg"), ("power_w_per_kg", "power_w_per_kg"))
"""Ensemble key of `TrialAnalysis.curves` -> the reference's attribute."""


@dataclass(frozen=True)
class Ensemble:
    mean: np.ndarray
    sd: np.ndarray
    """On GRID_PCT."""


@dataclass(frozen=True)
class MetricChange:
    label: str
    first: str
    second: str
    change: str
    """second − first, signed, in the metric's unit ("-" when either is unknown)."""


@dataclass(frozen=True)
class Comparison:
    first: Trial
    second: Trial
    ensembles: dict[str, tuple[Ensemble, Ensemble]]
    reference: dict[str, np.ndarray]
    """The first trial's reference (data set and band), on GRID_PCT."""
    choice: ReferenceChoice
    metrics: list[MetricChange]
    changes: list[str]
    """What was changed between the trials, one sentence each (empty: nothing)."""


def ensemble(curves: np.ndarray | None) -> Ensemble:
    """Mean and SD over strides (rows), NaN where no stride has data."""
    if curves is None or not curves.size:
        empty = np.full(GRID_PCT.size, np.nan)
        return Ensemble(empty, empty)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # an all-NaN column: NaN is the right answer
        return Ensemble(np.nanmean(curves, axis=0), np.nanstd(curves, axis=0))


def _change(first: float | int | None, second: float | int | None, pattern: str) -> str:
    if first is None or second is None or not (math.isfinite(first) and math.isfinite(second)):
        return "-"
    text = pattern.format(second - first)
    return text if text.startswith("-") or float(text) == 0.0 else f"+{text}"


def config_changes(first: Trial, second: Trial) -> list[str]:
    """The mode and the config's curves, calibrations and settings that differ from `first` to `second`."""
    lines = []
    mode_a = first.analysis.mode if first.analysis else None
    mode_b = second.analysis.mode if second.analysis else None
    if mode_a != mode_b:
        lines.append(f"Mode: {MODE_NAMES.get(mode_a or '', mode_a or 'not recorded')} \u2192 "
                     f"{MODE_NAMES.get(mode_b or '', mode_b or 'not recorded')}")
    a, b = first.configs, second.configs
    if a and b:
        lines += configs.differences(a[-1], b[0])
    elif a or b:
        lines.append("Configuration: recorded for only one of the two trials; not compared")
    return lines


def compare(first: Trial, second: Trial) -> Comparison:
    """`first` and `second` must have results (`Trial.analysis`)."""
    if first.analysis is None or second.analysis is None:
        raise ValueError("both trials need results to be compared")
    ref = load_choice(first.analysis.reference)
    reference = {key: np.interp(GRID_PCT, ref.pct, getattr(ref, attr)) for key, attr in CURVES}
    ensembles = {key: (ensemble(first.analysis.curves.get(key)), ensemble(second.analysis.curves.get(key)))
                 for key, _ in CURVES}
    ma, mb = first.analysis.metrics.to_dict(), second.analysis.metrics.to_dict()
    metrics = [MetricChange(label[0].upper() + label[1:], format_value(ma[key], pattern),
                            format_value(mb[key], pattern), _change(ma[key], mb[key], pattern))
               for key, label, pattern in ROWS]
    return Comparison(first, second, ensembles, reference, first.analysis.reference, metrics,
                      config_changes(first, second))
