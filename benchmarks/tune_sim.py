"""`pvitune tune-sim`: how long it takes, and how far the knobs can take each virtual patient at all.

Three measurements, each printing one JSON object (with the load average before and after: the machine may be
shared):

- `time`: `tune_cohort` on patients S..S+N-1, `--runs` times; the baseline, measured in the same run, is the same
  patients calibrated and walked as many 20-stride walks as tune-sim walked them, with no assistant. The ratio is
  the assistant's share of the time (the rest is simulated walking).
- `reach`: per patient, a seeded random search over the six curve knobs (`--settings` settings drawn uniformly in a
  box about neutral, `--strides`-stride walks) and the best three re-walked; says whether any setting meets the
  targets on the re-walk. This is the evidence of what the suggestion engine could at best achieve.
- `floor`: per patient at neutral knobs, one long walk: the per-stride RMSE split into the mean curve's bias
  against the reference and the stride-to-stride spread about that mean (RMSE^2 = bias^2 + spread^2), and the same
  walk's RMSEs with the controller fed the true gait % instead of its estimate (is the phase estimate the limit?).

Usage: python benchmarks/tune_sim.py time [--patients 10] [--seed 0] [--runs 3]
       python benchmarks/tune_sim.py reach [--patients 0 3 4 9] [--settings 60] [--strides 30]
       python benchmarks/tune_sim.py floor [--patients 0 9] [--strides 60]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

BOX = {"push_off_strength_pct": (70.0, 140.0), "push_off_timing_pct": (-6.0, 3.0),
       "heel_stiffness_pct": (50.0, 160.0), "midstance_resistance_pct": (60.0, 160.0),
       "toe_clearance_deg": (-3.0, 5.0), "swing_damping_pct": (40.0, 250.0)}
"""Where `reach` draws each curve knob (inside the knobs' ranges; the HVC gain does nothing in PVIC)."""


def _metrics(rec: Any) -> tuple[float, float]:
    from pvitune.analysis import analyse

    m = analyse(rec, "pvic").metrics
    return round(m.angle_rmse_deg, 3), round(m.torque_rmse_nm_per_kg, 4)


def _met(angle: float, torque: float) -> bool:
    from pvitune.tuning.virtual_clinic import TARGETS

    return angle <= TARGETS["angle_rmse_deg"] and torque <= TARGETS["torque_rmse_nm_per_kg"]


def _bare(job: tuple[int, int]) -> None:
    """Calibrate patient job[0] and walk job[1] + 1 walks of 20 strides on the base config (the baseline)."""
    from pvitune.sim.protocol import ProtocolSettings, start_session
    from pvitune.tuning.virtual_clinic import WALK_STRIDES

    session = start_session(ProtocolSettings(patient=job[0], seed=0))
    for _ in range(job[1] + 1):
        session.walk(session.config, strides=WALK_STRIDES, mode="pvic")
    session.patient.close()


def measure_time(patients: list[int], runs: int) -> dict[str, Any]:
    from pvitune.tuning.virtual_clinic import tune_cohort

    rows = []
    for _ in range(runs):
        t0 = time.perf_counter()
        result, summary = tune_cohort(patients)
        tuned = time.perf_counter() - t0
        t0 = time.perf_counter()
        with ProcessPoolExecutor(min(2, os.cpu_count() or 1)) as pool:
            list(pool.map(_bare, [(r.patient, r.iterations) for r in result]))
        bare = time.perf_counter() - t0
        rows.append({"tune_sim_s": round(tuned, 2), "bare_walks_s": round(bare, 2),
                     "ratio": round(tuned / bare, 3), "met": summary["met"]})
    return {"patients": patients, "runs": rows,
            "median": {k: statistics.median(r[k] for r in rows) for k in ("tune_sim_s", "bare_walks_s", "ratio")}}


def _reach_one(job: tuple[int, int, int]) -> dict[str, Any]:
    from pvitune.sim.protocol import ProtocolSettings, start_session
    from pvitune.tuning.knobs import KnobSettings, apply_knobs
    from pvitune.tuning.virtual_clinic import TARGETS

    patient, settings, strides = job
    session = start_session(ProtocolSettings(patient=patient, seed=0))
    base = session.config
    rng = np.random.default_rng(patient)

    def walk(k: KnobSettings) -> tuple[float, float]:
        return _metrics(session.walk(apply_knobs(base, k), strides=strides, mode="pvic"))

    def cost(a: float, t: float) -> float:
        return (a / TARGETS["angle_rmse_deg"]) ** 2 + (t / TARGETS["torque_rmse_nm_per_kg"]) ** 2

    tried = [(KnobSettings(), walk(KnobSettings()))]
    for _ in range(settings - 1):
        k = KnobSettings(**{n: float(rng.uniform(*b)) for n, b in BOX.items()})
        tried.append((k, walk(k)))
    best = sorted(tried, key=lambda kt: cost(*kt[1]))[:3]
    rewalked = [(k, first, walk(k)) for k, first in best]
    return {"patient": patient, "neutral": tried[0][1],
            "best": [{"knobs": {n: round(v, 1) for n, v in k.changed().items()}, "first": first, "rewalk": again,
                      "met": _met(*again)} for k, first, again in rewalked],
            "any_met": any(_met(*again) for _, _, again in rewalked)}


def _floor_one(job: tuple[int, int]) -> dict[str, Any]:
    from pvitune.analysis import GRID_PCT, analyse
    from pvitune.analysis.metrics import reference_of
    from pvitune.reference import load_choice
    from pvitune.sim.protocol import ProtocolSettings, start_session

    patient, strides = job
    session = start_session(ProtocolSettings(patient=patient, seed=0))
    rec = session.walk(session.config, strides=strides, mode="pvic")
    a = analyse(rec, "pvic")
    ref = load_choice(reference_of(rec))
    out: dict[str, Any] = {"patient": patient, "strides": a.metrics.strides}
    for name, column in (("ankle_deg", ref.ankle_deg), ("torque_nm_per_kg", ref.torque_nm_per_kg)):
        curves, target = a.curves[name], np.interp(GRID_PCT, ref.pct, column)
        mean = np.nanmean(curves, axis=0)
        out[name] = {"rmse": round(float(np.sqrt(np.nanmean((curves - target) ** 2))), 4),
                     "bias": round(float(np.sqrt(np.mean((mean - target) ** 2))), 4),
                     "spread": round(float(np.sqrt(np.nanmean((curves - mean) ** 2))), 4)}
    # The same patient with a controller told the true gait % (what no estimator can beat).
    ctl = session.loop.controller
    truth = session.patient

    class TrueGait:
        def update(self, t: float, phi: float, strike: bool) -> float | None:
            return truth.read().true_gait_pct

    ctl._estimator = TrueGait()  # type: ignore[assignment]  # benchmark only: the controller's own slot
    out["true_gait_pct"] = dict(zip(("angle_rmse_deg", "torque_rmse_nm_per_kg"),
                                    _metrics(session.walk(None, strides=strides, mode="pvic"))))
    out["estimated_gait_pct"] = {"angle_rmse_deg": round(a.metrics.angle_rmse_deg, 3),
                                 "torque_rmse_nm_per_kg": round(a.metrics.torque_rmse_nm_per_kg, 4)}
    return out


def _pool_map(fn: Any, jobs: list[Any]) -> list[Any]:
    with ProcessPoolExecutor(min(2, os.cpu_count() or 1, len(jobs))) as pool:
        return list(pool.map(fn, jobs))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("what", choices=("time", "reach", "floor"))
    p.add_argument("--patients", type=int, nargs="+", default=None, help="patient seeds (time: how many)")
    p.add_argument("--seed", type=int, default=0, help="time: first patient seed")
    p.add_argument("--runs", type=int, default=3)
    p.add_argument("--settings", type=int, default=60, help="reach: knob settings tried per patient")
    p.add_argument("--strides", type=int, default=None, help="strides per walk (reach 30, floor 60)")
    args = p.parse_args(argv)
    before = os.getloadavg()
    t0 = time.perf_counter()
    if args.what == "time":
        n = (args.patients or [10])[0]
        result = measure_time(list(range(args.seed, args.seed + n)), args.runs)
    elif args.what == "reach":
        rows = _pool_map(_reach_one, [(pt, args.settings, args.strides or 30) for pt in args.patients or [0, 3, 4, 9]])
        result = {"box": BOX, "patients": rows, "met_somewhere": sum(r["any_met"] for r in rows)}
    else:
        result = {"patients": _pool_map(_floor_one, [(pt, args.strides or 60) for pt in args.patients or [0, 9]])}
    print(json.dumps({"benchmark": f"tune_sim {args.what}", **result, "seconds": round(time.perf_counter() - t0, 1),
                      "loadavg_before": [round(x, 2) for x in before],
                      "loadavg_after": [round(x, 2) for x in os.getloadavg()]}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
