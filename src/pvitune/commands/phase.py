"""`pvitune phase calibrate|evaluate`: the CPC phase calibration on recordings (a CLI contract; see docs)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ._errors import CommandError

METHODS = ("fused", "paper")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("phase", help="phase (CPC) calibration and evaluation on recordings")
    ps = p.add_subparsers(dest="phase_command", required=True, metavar="ACTION")

    c = ps.add_parser("calibrate", help="calibrate x0, y0, k and the phi -> gait %% map from a recording")
    c.add_argument("recording", type=Path, help="CSV or Parquet with t, tibia_angle_deg, tibia_velocity_dps "
                   "and heel_strike (0/1) or heel_pressure")
    c.add_argument("-o", "--output", type=Path, required=True, help="calibration YAML to write")
    c.add_argument("--strides", type=int, default=None, help="use the first N complete strides (default all)")
    c.add_argument("--filter-velocity-ms", type=float, default=None,
                   help="moving-average the velocity column first (default none: device recordings are filtered)")
    c.add_argument("--method", choices=METHODS, default="fused",
                   help="estimator stored in the calibration: fused (default; the centre is moved from the paper's "
                   "CPC when phi runs backwards) or the paper's map(phi) with the paper's CPC exactly")
    c.add_argument("--fallback", choices=("timing",), default=None,
                   help="when no phase variable can be mapped, write a heel-strike timing calibration (method "
                   "timing: gait %% = time since heel strike / stride period; needs every heel strike) instead of "
                   "refusing")
    c.set_defaults(run=_calibrate)

    e = ps.add_parser("evaluate", help="gait %% error of a calibration on a recording (heel-strike ground truth)")
    e.add_argument("recording", type=Path)
    e.add_argument("--calibration", type=Path, required=True)
    e.add_argument("--json", action="store_true", help="print one JSON object")
    e.add_argument("--filter-velocity-ms", type=float, default=None)
    e.add_argument("--method", choices=METHODS, default=None,
                   help="override the calibration's estimator (paper = the published method exactly)")
    e.set_defaults(run=_evaluate)


def _calibrate(args: argparse.Namespace) -> int:
    from ..control.calibration_error import CalibrationError
    from ..phase_io import calibrate_recording, save_calibration, walk_data
    from ..recording import RecordingError, read_recording

    if args.strides is not None and args.strides < 10:
        raise CommandError(f"--strides: must be at least 10, got {args.strides}")
    try:
        data = walk_data(read_recording(args.recording), args.filter_velocity_ms)
        phase = calibrate_recording(data, args.strides, args.method, args.fallback)
    except (RecordingError, CalibrationError) as exc:
        raise CommandError(str(exc)) from exc
    try:
        save_calibration(args.output, phase)
    except OSError as exc:
        raise CommandError(f"{args.output}: cannot write ({exc.strerror})") from exc
    q = phase.info["quality"]
    print(f"phase calibration from {q['strides']} strides -> {args.output}\n"
          f"  x0 = {phase.cpc.x0_deg:.3f} deg, y0 = {phase.cpc.y0_dps:.3f} deg/s, k = {phase.cpc.k_s:.5f} s\n"
          f"  map(phi) error: mean {q['mean_error_pct']:.2f} %, max {q['max_error_pct']:.2f} % "
          f"(leave-one-stride-out: mean {q['cv_mean_error_pct']:.2f} %, max {q['cv_max_error_pct']:.2f} %)\n"
          + (f"  fused estimator, cross-validated on the walk: mean {q['fused_cv_mean_error_pct']:.2f} %, "
             f"max {q['fused_cv_max_error_pct']:.2f} %\n" if phase.method == "fused" and "fused_cv_max_error_pct" in q
             else "")
          + f"  largest backward travel of phi in a stride: {100 * q['reversal_fraction']:.1f} % of a turn\n"
          f"  estimator: {phase.method}\n"
          f"  outcome: {phase.info.get('outcome', '')}")
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    import dataclasses

    from ..phase_io import evaluate, load_calibration, walk_data
    from ..recording import RecordingError, read_recording

    try:
        phase = load_calibration(args.calibration)
        if args.method:
            phase = dataclasses.replace(phase, method=args.method)
        result = evaluate(walk_data(read_recording(args.recording), args.filter_velocity_ms), phase)
    except RecordingError as exc:
        raise CommandError(str(exc)) from exc
    if args.json:
        print(json.dumps(result.to_dict()))
    else:
        print(f"{result.strides} strides, estimator {result.method}: mean error {result.mean_abs_error_pct:.2f} %, "
              f"max {result.max_abs_error_pct:.2f} %")
    return 0
