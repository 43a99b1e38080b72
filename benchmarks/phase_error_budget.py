"""Where the fused estimator's error on an irregular-gait scenario comes from; prints one JSON object.

Why: on `small_irregular` (tests/heldout/irregular.py: slow, stiff legs with small portraits, heel strike detected in
late swing, strides varying 5 % on top of the walker's own spread) most patients miss max <= 4 %, and every tuning of
the estimator tried moved the misses from one patient to another (docs/phase-calibration.md). This regenerates each
patient's use-day walk with one source of stride-to-stride variation taken out at a time, the calibration walk and
every random draw otherwise unchanged, and scores the same calibration on it:

- `as_generated`: the walk as the tests and `phase_heldout.py` see it;
- `same_shape_every_stride`: no per-stride change of the shank's shape (offset, amplitude, timing warp: the walker's
  `stride_variability` 0);
- `no_extra_length_spread`: strides no longer drawn +-5 % around the walker's own AR(1) spread (`stride_spread` ~0);
- `no_strike_jitter`: heel strike detected at a fixed offset (`strike_jitter_s` 0);
- `same_shape_and_length`: the first two taken out;
- `none_of_these`: all three taken out; sensor noise, the stance bump and the walker's own stride CV remain.

Per variant: patients meeting mean <= 1.0 % and max <= 4 %, the median and worst max and mean error. The figures
are deterministic (seeded generator, causal estimator), so one run is the figure; the load average is printed to
show the machine was not the reason for a slow run.

    .venv/bin/python benchmarks/phase_error_budget.py [--scenario small_irregular] [--patients 12] [--jobs 2]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from phase_heldout import data, load_irregular

irregular = load_irregular()

TAKEN_OUT = 1e-12
"""What "taken out" sets a spread to: not 0, which the generator skips drawing for, so every later draw would change."""
VARIANTS = {
    "as_generated": {},
    "same_shape_every_stride": {"stride_variability": 0.0},
    "no_extra_length_spread": {"stride_spread": TAKEN_OUT},
    "no_strike_jitter": {"strike_jitter_s": 0.0},
    "same_shape_and_length": {"stride_variability": 0.0, "stride_spread": TAKEN_OUT},
    "none_of_these": {"stride_variability": 0.0, "stride_spread": TAKEN_OUT, "strike_jitter_s": 0.0},
}
WALKER_FIELDS = {"stride_variability"}


def without(patient, changes: dict[str, float]):
    """The patient with the named walker and irregularity fields replaced."""
    walker = {k: v for k, v in changes.items() if k in WALKER_FIELDS}
    irr = {k: v for k, v in changes.items() if k not in WALKER_FIELDS}
    return replace(patient, walker=replace(patient.walker, **walker),
                   irregularity=replace(patient.irregularity, **irr))


def score(job: tuple[str, int]) -> dict[str, tuple[float, float]]:
    """One patient: its calibration (as generated) scored on each variant of its use-day walk."""
    from pvitune.phase_io import calibrate_recording, evaluate

    scenario, i = job
    case = irregular.make_case(scenario, i)
    phase = calibrate_recording(data(irregular.record(case.patient, case.calibration_day, 15, 1000 * i + 17)))
    out = {}
    for name, changes in VARIANTS.items():
        walk = irregular.record(without(case.patient, changes), case.use_day, None, 1000 * i + 18)
        result = evaluate(data(walk), phase)
        out[name] = (result.mean_abs_error_pct, result.max_abs_error_pct)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="small_irregular", choices=irregular.SCENARIOS)
    parser.add_argument("--patients", type=int, default=12)
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args(argv)
    load_before = os.getloadavg()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        rows = list(pool.map(score, [(args.scenario, i) for i in range(args.patients)]))
    variants = {}
    for name in VARIANTS:
        cells = [row[name] for row in rows]
        variants[name] = {
            "meeting_targets": sum(mean <= 1.0 and peak <= 4.0 for mean, peak in cells),
            "max_pct_median": round(float(np.median([c[1] for c in cells])), 2),
            "max_pct_worst": round(max(c[1] for c in cells), 2),
            "mean_pct_median": round(float(np.median([c[0] for c in cells])), 2),
            "per_patient": [[round(mean, 2), round(peak, 2)] for mean, peak in cells],
        }
    print(json.dumps({"scenario": args.scenario, "patients": args.patients,
                      "targets": {"mean_pct": 1.0, "max_pct": 4.0}, "variants": variants,
                      "load_average_before": [round(x, 2) for x in load_before],
                      "load_average_after": [round(x, 2) for x in os.getloadavg()]}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
