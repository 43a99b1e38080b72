"""Held-out check of `pvitune phase calibrate` / `phase evaluate` on independently generated walkers.

Why: issue 2 judges the phase estimators on recordings the project has not seen (other walkers, speeds, noise).
Each walker of each scenario (tests/heldout/walkers.py, numpy/pandas only) is calibrated on its own 15-stride walk
and evaluated on a separate 32-40 s trial, by running the CLI as a user would, once with `--method paper` and once
with the default `fused`. Prints one JSON object: per scenario and overall the median over walkers of the mean and
max circular error (and the worst walker), CLI failures, stride-count mismatches, and the fraction of scenarios
meeting the targets (fused: mean <= 1.0 %, max <= 4 %; paper: mean <= 1.6 %; a scenario where a calibration
was refused does not meet them).

    .venv/bin/python benchmarks/phase_heldout.py [--walkers 8] [--scenarios clean raw_100hz ...] [--jobs 2]
        [--irregular-walkers 3] [--irregular-only]

Issue 15 adds the irregular-gait scenarios of tests/heldout/irregular.py (stance loops, double bumps, small slow
portraits, asymmetric and 10 %-varying strides, early/late heel-strike detection, day-to-day changes of speed, shoe
and IMU mounting, a speed change within the walk): each patient is calibrated on 15 strides of the calibration day and
evaluated on 35 s of the use day, in-process through `pvitune.phase_io` (the code the CLI runs), with `--method paper`
(the paper's CPC and map(phi), the baseline) and `fused` (the moved centre and the fused estimator). Per scenario: the
refusal rate of each method and, over the patients it calibrated, the median and worst mean/max error; the share of
calibrated patients meeting mean <= 1.0 % and max <= 4 %; the machine's load average. Overall, as the independent
check on real recordings counts legs: patients left without an estimate, and patients with one whose max error exceeds
4 %. And how well the calibration's own figure of the fused estimator (cross-validated on the calibration walk, what
the Calibrate tab shows as "expected on the device") foretold the use day's (`expected_against_measured`: medians
[expected, measured], correlations, and the patients over 4 % max by either).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

ROOT = Path(__file__).resolve().parents[1]
PVITUNE = ROOT / ".venv" / "bin" / "pvitune"
METHODS = ("paper", "fused")
TARGETS = {"fused_mean_pct": 1.0, "fused_max_pct": 4.0, "paper_mean_pct": 1.6}


def load_walkers():
    """tests/heldout/walkers.py as a module (it is not an installed package)."""
    spec = importlib.util.spec_from_file_location("heldout_walkers", ROOT / "tests" / "heldout" / "walkers.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


walkers = load_walkers()


@dataclass
class MethodResult:
    """One method on one walker: the CLI's figures or why it failed."""

    mean: float | None = None
    max: float | None = None
    strides: int | None = None
    calibration_strides: int | None = None
    """strides the calibration says it used (phase.info.quality.strides)."""
    rescored: tuple[float, float] | None = None
    """(mean, max) without strides longer than 1.5 x the median (a missed heel strike's double stride, whose
    time-normalised ground truth is wrong), duration-weighted from per_stride; None when there are none."""
    error: str | None = None


@dataclass
class WalkerResult:
    scenario: str
    index: int
    calibration_strides: int
    evaluation_strides: int
    """complete strides the sensor registered (a missed strike makes one double stride)."""
    methods: dict[str, MethodResult] = field(default_factory=dict)


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(PVITUNE), *args], capture_output=True, text=True, timeout=300)


def rescore_without_long_strides(per_stride: list[dict], durations: np.ndarray) -> tuple[float, float] | None:
    """Mean/max over strides of normal length, weighting stride means by duration (samples per stride)."""
    if len(per_stride) != durations.size:
        return None
    keep = durations <= 1.5 * np.median(durations)
    if keep.all() or not keep.any():
        return None
    means = np.array([s["mean_abs_error_pct"] for s in per_stride])[keep]
    maxes = np.array([s["max_abs_error_pct"] for s in per_stride])[keep]
    return float(np.average(means, weights=durations[keep])), float(maxes.max())


def run_method(cal: Path, ev: Path, method: str, filter_ms: float | None, folder: Path,
               durations: np.ndarray | None) -> MethodResult:
    """Calibrate with `--method` and evaluate the held-out trial with it."""
    extra = [] if filter_ms is None else ["--filter-velocity-ms", str(filter_ms)]
    yaml_path = folder / f"cal_{method}.yaml"
    done = run_cli("phase", "calibrate", str(cal), "-o", str(yaml_path), "--method", method, *extra)
    if done.returncode != 0:
        return MethodResult(error=f"calibrate rc={done.returncode}: {done.stderr.strip()[-300:]}")
    done = run_cli("phase", "evaluate", str(ev), "--calibration", str(yaml_path), "--json", "--method", method, *extra)
    if done.returncode != 0:
        return MethodResult(error=f"evaluate rc={done.returncode}: {done.stderr.strip()[-300:]}")
    try:
        report = json.loads(done.stdout)
        used = yaml.safe_load(yaml_path.read_text())["phase"]["info"]["quality"]["strides"]
        rescored = None if durations is None else rescore_without_long_strides(report["per_stride"], durations)
        return MethodResult(float(report["mean_abs_error_pct"]), float(report["max_abs_error_pct"]),
                            int(report["strides"]), int(used), rescored)
    except (ValueError, KeyError, TypeError) as exc:
        return MethodResult(error=f"evaluate --json unreadable ({exc}): {done.stdout[:200]!r}")


def run_walker(scenario: str, index: int, keep: Path | None) -> WalkerResult:
    case = walkers.make_case(scenario, index)
    with tempfile.TemporaryDirectory(prefix="pvitune_heldout_") as tmp:
        folder = (keep or Path(tmp)) / scenario / str(index)
        written = walkers.write_case(case, folder, seed=1000 * index + 17)
        ev = written.evaluation
        frame = pd.read_parquet(ev) if ev.suffix == ".parquet" else pd.read_csv(ev)
        durations = np.diff(frame.t.to_numpy()[walkers.strike_rows(frame)]) if "heel_strike" in frame else None
        result = WalkerResult(scenario, index, min(written.calibration_strides, 15), written.evaluation_strides)
        for method in METHODS:
            result.methods[method] = run_method(written.calibration, ev, method, case.filter_ms, folder, durations)
    return result


def summarise(results: list[WalkerResult], rescored: bool = True) -> dict:
    """Medians (and worst) over walkers per method, failures counted; with `rescored`, also the medians without
    double strides where a scenario has them."""
    out: dict = {"walkers": len(results)}
    for method in METHODS:
        ok = [r.methods[method] for r in results if r.methods[method].error is None]
        means = np.array([m.mean for m in ok])
        maxes = np.array([m.max for m in ok])
        out[method] = {
            "mean_pct_median": round(float(np.median(means)), 3) if ok else None,
            "max_pct_median": round(float(np.median(maxes)), 3) if ok else None,
            "mean_pct_worst": round(float(means.max()), 3) if ok else None,
            "max_pct_worst": round(float(maxes.max()), 3) if ok else None,
            "failed": len(results) - len(ok),
        }
        figures = [m.rescored for m in ok if m.rescored is not None]
        if rescored and figures:
            out[method]["without_double_strides"] = {
                "mean_pct_median": round(float(np.median([f[0] for f in figures])), 3),
                "max_pct_median": round(float(np.median([f[1] for f in figures])), 3),
            }
    return out


def meets(summary: dict) -> dict[str, bool]:
    fused, paper = summary["fused"], summary["paper"]
    fused_ok = (fused["failed"] == 0 and fused["mean_pct_median"] is not None
                and fused["mean_pct_median"] <= TARGETS["fused_mean_pct"]
                and fused["max_pct_median"] <= TARGETS["fused_max_pct"])
    paper_ok = (paper["failed"] == 0 and paper["mean_pct_median"] is not None
                and paper["mean_pct_median"] <= TARGETS["paper_mean_pct"])
    return {"fused": bool(fused_ok), "paper": bool(paper_ok)}


def problems(results: list[WalkerResult]) -> list[str]:
    """CLI failures, and calibrations/evaluations using a different number of strides than the recording holds."""
    found = []
    for r in results:
        for method, m in r.methods.items():
            name = f"{r.scenario}[{r.index}] {method}"
            if m.error is not None:
                found.append(f"{name}: {m.error}")
                continue
            if m.calibration_strides != r.calibration_strides:
                found.append(f"{name}: calibrated on {m.calibration_strides} strides, "
                             f"the walk has {r.calibration_strides} complete strides")
            if m.strides != r.evaluation_strides:
                found.append(f"{name}: scored {m.strides} strides, the trial has {r.evaluation_strides}")
    return found


def load_irregular():
    spec = importlib.util.spec_from_file_location("heldout_irregular", ROOT / "tests" / "heldout" / "irregular.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def data(frame: pd.DataFrame):
    """A generated recording as `phase_io.WalkData` (what `pvitune phase` reads from a CSV)."""
    from pvitune.control.gait import strikes_from_flags
    from pvitune.phase_io import WalkData

    t = frame.t.to_numpy()
    return WalkData(t, frame.tibia_angle_deg.to_numpy(), frame.tibia_velocity_dps.to_numpy(),
                    strikes_from_flags(frame.heel_strike.to_numpy()), 220.0)


def run_irregular(scenarios: list[str], patients: int) -> dict:
    """Both methods on `patients` generated patients per irregular scenario (in-process, as the CLI computes)."""
    import os

    from pvitune.control.calibration_error import CalibrationError
    from pvitune.phase_io import calibrate_recording, evaluate

    irregular = load_irregular()
    load_before = os.getloadavg()
    out: dict = {}
    for scenario in scenarios:
        rows: dict[str, list] = {m: [] for m in METHODS}
        outcomes: dict[str, list[str]] = {m: [] for m in METHODS}
        for i in range(patients):
            case = irregular.make_case(scenario, i)
            cal = data(irregular.record(case.patient, case.calibration_day, 15, 1000 * i + 17))
            ev = data(irregular.record(case.patient, case.use_day, None, 1000 * i + 18))
            for method in METHODS:
                try:
                    phase = calibrate_recording(cal, None, method)
                    result = evaluate(ev, phase)
                    q = phase.info["quality"]
                    rows[method].append((result.mean_abs_error_pct, result.max_abs_error_pct,
                                         q.get("fused_cv_mean_error_pct"), q.get("fused_cv_max_error_pct")))
                    outcomes[method].append(phase.info.get("outcome", "")[:60])
                except (CalibrationError, ValueError) as exc:
                    rows[method].append(None)
                    outcomes[method].append(f"refused: {str(exc)[:60]}")
        summary: dict = {}
        for method in METHODS:
            ok = [r for r in rows[method] if r is not None]
            summary[method] = {
                "refusal_rate": round(1 - len(ok) / patients, 3),
                "mean_pct_median": round(float(np.median([r[0] for r in ok])), 3) if ok else None,
                "max_pct_median": round(float(np.median([r[1] for r in ok])), 3) if ok else None,
                "mean_pct_worst": round(max(r[0] for r in ok), 3) if ok else None,
                "max_pct_worst": round(max(r[1] for r in ok), 3) if ok else None,
                "meeting_targets": round(sum(r[0] <= 1.0 and r[1] <= 4.0 for r in ok) / len(ok), 3) if ok else None,
                "per_patient": [None if r is None else [round(r[0], 3), round(r[1], 3)] for r in rows[method]],
            }
            expected = [r for r in ok if r[3] is not None]
            if expected:  # what the calibration said the device would do (cross-validated on its own walk)
                summary[method] |= {
                    "expected_mean_pct_median": round(float(np.median([r[2] for r in expected])), 3),
                    "expected_max_pct_median": round(float(np.median([r[3] for r in expected])), 3),
                    "expected_over_4pct_max": sum(r[3] > 4.0 for r in expected),
                    "per_patient_expected": [None if r is None or r[3] is None else [round(r[2], 3), round(r[3], 3)]
                                             for r in rows[method]]}
        out[scenario] = summary
    overall = {}
    for method in METHODS:
        cells = [p for s in out.values() for p in s[method]["per_patient"]]
        ok = [c for c in cells if c is not None]
        overall[method] = {"refusal_rate": round(1 - len(ok) / len(cells), 3),
                           "patients": len(cells), "without_estimate": len(cells) - len(ok),
                           "with_estimate_over_4pct_max": sum(c[1] > 4.0 for c in ok),
                           "mean_pct_median": round(float(np.median([c[0] for c in ok])), 3) if ok else None,
                           "max_pct_median": round(float(np.median([c[1] for c in ok])), 3) if ok else None,
                           "meeting_targets": round(sum(c[0] <= 1.0 and c[1] <= 4.0 for c in ok) / len(ok), 3)
                           if ok else None}
        pairs = [(c, e) for s in out.values()
                 for c, e in zip(s[method]["per_patient"], s[method].get("per_patient_expected", []))
                 if c is not None and e is not None]
        if len(pairs) > 2:  # how well the calibration's own figure foretold the use day's
            measured, expected = np.array([c for c, _ in pairs]), np.array([e for _, e in pairs])
            overall[method]["expected_against_measured"] = {
                "patients": len(pairs),
                "median_mean_pct": [round(float(np.median(expected[:, 0])), 3),
                                    round(float(np.median(measured[:, 0])), 3)],
                "median_max_pct": [round(float(np.median(expected[:, 1])), 3),
                                   round(float(np.median(measured[:, 1])), 3)],
                "correlation_mean": round(float(np.corrcoef(expected[:, 0], measured[:, 0])[0, 1]), 2),
                "correlation_max": round(float(np.corrcoef(expected[:, 1], measured[:, 1])[0, 1]), 2),
                "over_4pct_measured_and_expected": int(np.sum((measured[:, 1] > 4) & (expected[:, 1] > 4))),
                "over_4pct_measured_not_expected": int(np.sum((measured[:, 1] > 4) & (expected[:, 1] <= 4))),
                "over_4pct_expected_not_measured": int(np.sum((measured[:, 1] <= 4) & (expected[:, 1] > 4)))}
    return {"patients_per_scenario": patients, "scenarios": out, "overall": overall,
            "load_average_before": [round(x, 2) for x in load_before],
            "load_average_after": [round(x, 2) for x in os.getloadavg()]}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--walkers", type=int, default=8)
    parser.add_argument("--scenarios", nargs="*", default=list(walkers.SCENARIOS), choices=walkers.SCENARIOS)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--keep", type=Path, default=None, help="keep recordings and calibrations here")
    parser.add_argument("--irregular-walkers", type=int, default=3, help="patients per irregular scenario")
    parser.add_argument("--irregular-scenarios", nargs="*", default=None)
    parser.add_argument("--irregular-only", action="store_true", help="skip the CLI held-out walkers")
    args = parser.parse_args(argv)
    irregular_scenarios = args.irregular_scenarios or list(load_irregular().SCENARIOS)
    if args.irregular_only:
        print(json.dumps({"irregular": run_irregular(irregular_scenarios, args.irregular_walkers)}, indent=1))
        return 0

    jobs = [(s, i) for s in args.scenarios for i in range(args.walkers)]
    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        results = list(pool.map(lambda job: run_walker(*job, args.keep), jobs))

    per_scenario = {}
    for scenario in args.scenarios:
        summary = summarise([r for r in results if r.scenario == scenario])
        summary["meets_targets"] = meets(summary)
        per_scenario[scenario] = summary
    report = {
        "targets": TARGETS,
        "walkers_per_scenario": args.walkers,
        "scenarios": per_scenario,
        "overall": summarise(results, rescored=False),
        "fraction_of_scenarios_meeting": {
            method: round(sum(s["meets_targets"][method] for s in per_scenario.values()) / len(per_scenario), 3)
            for method in METHODS
        },
        "per_walker": {f"{r.scenario}[{r.index}]": {m: [v.mean, v.max, v.strides] if v.error is None else v.error
                                                    for m, v in r.methods.items()} for r in results},
        "problems": problems(results),
        "irregular": run_irregular(irregular_scenarios, args.irregular_walkers),
    }
    print(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
