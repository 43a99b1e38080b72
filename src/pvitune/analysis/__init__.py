"""Recordings analysed as the paper does: strides, ensembles (mean +- 2 SD against gait %), metrics, Fig. 5."""

from .metrics import TrialAnalysis, TrialMetrics, analyse
from .strides import GRID_PCT, StrideSet, ensemble, segment

__all__ = ["GRID_PCT", "StrideSet", "TrialAnalysis", "TrialMetrics", "analyse", "ensemble", "segment"]
