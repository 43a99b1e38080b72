"""Irregular gait for held-out checks of ``pvitune phase``: what patients' shank portraits look like, not a model's.

numpy/pandas only, no pvitune imports; the smooth base curve and the sensor model are ``walkers.py``'s (the
normative shank angle of Schwartz et al. 2008, blended by speed band, with per-walker shape and time warp). On top
of it, each *irregularity* is written from what the gait literature reports for people with lower-limb loss or
pathological gait (from memory of the papers, checked against their abstracts where a search found them):

- **stance loop / double bump** (``stance_bump_deg``): with a stiff prosthetic heel (SACH-like feet) or a
  short residual limb, the shank does not roll smoothly over the foot after heel strike: it is pushed back (a
  brief backward rotation, knee-flexion avoidance or hyperextension) before it rolls forward again, so the stance
  tibia velocity shows two dips with a hump between them that can cross the portrait's centre — a loop of the
  stance part of the phase portrait (phi runs backwards). Reduced and delayed shank rotation in early stance on
  the prosthetic side: Vanicek et al., JPO 2007 (prosthetic simulator); Barnett et al., Prosthet Orthot Int 2009
  (kinematic adaptations of transtibial amputees during rehabilitation); roll-over asymmetry, Curtze et al.,
  JRRD 2011. The hump here is a raised-cosine bump of the shank angle centred at 8-20 % of the stride.
- **small portraits of slow, stiff walkers** (``amplitude`` 0.45-0.65, stride 1.6-2.2 s): bilateral and
  dysvascular amputees walk slower with smaller joint excursions (Fiedler et al., JPO 2013; the bilateral
  transtibial cohort of PMC3778081); the shank then sweeps 15-25 deg at 50-150 deg/s, so sensor noise and bias
  are a larger share of the portrait.
- **asymmetric strides** (``stance_shift`` and ``alternation``): the prosthetic side has a shorter stance and a
  longer swing (Vanicek et al. 2007; Adamczyk & Kuo, IEEE TNSRE 2014, push-off deficiency), shown here as toe-off
  moved earlier by a time warp; a limp alternates longer and shorter strides of the same leg.
- **strides varying 10 % in length** (``stride_spread``): stride times spread uniformly within +-10 % of the mean
  (stride-time CV of amputees 3-6 %, against 1-3 % able-bodied).
- **heel contact detected early or late** (``strike_offset_s``, ``strike_jitter_s``): shank-gyro event detection is
  10-25 ms late on average (Aminian et al., J Biomech 2002; Catalfamo et al., Sensors 2010), up to ~100 ms in
  real time (Med Eng Phys 2015, PMID 25619613); a pre-loaded or dragging heel switch fires in late swing (early).
- **day-to-day** (``Day``): the use day differs from the calibration day in speed and cadence, the shoe (heel
  height changes the stance shank angle by 1-3 deg) and the IMU mounting (an angle offset of a few degrees after
  donning the socket again; a tilt out of the sagittal plane scales the measured sagittal rate by cos(tilt)) and
  the gyro bias.
- **a speed change within the walk** (``Day.period_step``): stride periods 12 % shorter or longer from the 8th
  stride on, ramped over two strides (people change speed within a walk; the shape is left as it was).

Every generated case is meant to be walkable; ``WALKABLE`` names the scenarios in which a person could walk.
Ground truth stays what the CLI scores: time normalised between the heel strikes of the recording's own column.
"""

from __future__ import annotations

import importlib.util
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd

HERE = Path(__file__).resolve().parent


def _walkers():
    name = "heldout_walkers"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, HERE / "walkers.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


W = _walkers()


@dataclass(frozen=True)
class Irregularity:
    """How one patient's gait departs from a smooth, regular, able-bodied stride (0 / 1 = none)."""

    stance_bump_deg: float = 0.0
    """backward shank rotation in early stance (deg): a double bump in the stance velocity, a loop when large."""
    bump_center_pct: float = 14.0
    bump_width_pct: float = 12.0
    amplitude: float = 1.0
    """scale of the whole shank excursion (small portraits < 1)."""
    stance_shift: float = 0.0
    """time warp moving toe-off earlier (> 0) as a fraction of the stride, e.g. 0.04 = 4 % shorter stance."""
    alternation: float = 0.0
    """stride periods alternate long/short by this fraction (a limp)."""
    stride_spread: float = 0.0
    """stride periods drawn uniformly within +- this fraction of the mean (on top of the walker's CV)."""
    strike_offset_s: float = 0.0
    """heel strike detected this late (> 0) or early (< 0)."""
    strike_jitter_s: float = 0.0


@dataclass(frozen=True)
class Day:
    """What differs on the day of the recording (calibration day = Day())."""

    period_scale: float = 1.0
    speed_shift: float = 0.0
    angle_offset_deg: float = 0.0
    """IMU mounting offset (the whole tibia angle)."""
    shoe_stance_deg: float = 0.0
    """shank-angle change in stance from another shoe (heel height)."""
    tilt_deg: float = 0.0
    """IMU tilt out of the sagittal plane: angle and rate scaled by cos(tilt)."""
    bias_shift_dps: float = 0.0
    period_step: float = 0.0
    """stride periods change by this share within the walk, from stride 8 on, ramped over 2 strides (walking
    faster < 0 or slower > 0 mid-walk)."""


@dataclass(frozen=True)
class Patient:
    walker: object
    irregularity: Irregularity
    sensor: object
    filter_ms: float | None = None


def _bump(q: np.ndarray, center: float, width: float) -> np.ndarray:
    """Raised-cosine bump (peak 1) of cycle fraction q, periodic."""
    d = (q - center + 0.5) % 1.0 - 0.5
    inside = np.abs(d) < width / 2
    return np.where(inside, 0.5 * (1 + np.cos(2 * np.pi * d / width)), 0.0)


def _stance_window(q: np.ndarray) -> np.ndarray:
    """Smooth periodic weight, 1 in mid-stance, 0 in mid-swing (late swing to toe-off)."""
    return _bump(q, 0.27, 0.75)


def _periods(patient: Patient, day: Day, n: int, rng: np.random.Generator) -> np.ndarray:
    walker, irr = patient.walker, patient.irregularity
    mean = walker.period_s * day.period_scale
    p = W._stride_periods(replace(walker, period_s=mean), mean, n, rng)
    if irr.stride_spread:
        p = p * (1 + rng.uniform(-irr.stride_spread, irr.stride_spread, size=n))
    if irr.alternation:
        p = p * (1 + irr.alternation * np.where(np.arange(n) % 2 == 0, 1.0, -1.0))
    if day.period_step:
        p = p * (1 + day.period_step * np.clip((np.arange(n) - 7) / 2, 0.0, 1.0))
    return p


def record(patient: Patient, day: Day, n_strides: int | None, seed: int, duration_s: float = 35.0,
           start_pct: float = 90.0) -> pd.DataFrame:
    """One recording: t, tibia_angle_deg, tibia_velocity_dps, heel_strike (one-sample pulses)."""
    rng = np.random.default_rng(seed)
    walker, irr, sensor = patient.walker, patient.irregularity, patient.sensor
    period = walker.period_s * day.period_scale
    n = (n_strides if n_strides is not None else int(duration_s / period * 1.3) + 2) + 4
    periods = _periods(patient, day, n, rng)
    strikes = np.concatenate([[0.0], np.cumsum(periods)])
    kin = W._kinematics(walker, float(np.clip(walker.speed + day.speed_shift, 0.0, 2.0)), n + 1, rng)
    kin = replace(kin, amplitude=kin.amplitude * irr.amplitude)
    bump_amp = irr.stance_bump_deg * (1 + 0.1 * rng.normal(size=n + 1))
    bump_c = irr.bump_center_pct / 100 + 0.01 * rng.normal(size=n + 1)

    def angle(times: np.ndarray) -> np.ndarray:
        phase = np.interp(times, strikes, np.arange(strikes.size, dtype=float))
        q = phase - np.floor(phase)
        i = np.clip(np.floor(phase).astype(int), 0, n)
        # asymmetric stance: a warp that reaches toe-off (~60 %) earlier by stance_shift, identity at 0 and 100 %
        qw = q + irr.stance_shift * np.sin(np.pi * q)
        base = kin.angle(np.floor(phase) + np.clip(qw, 0.0, 0.999999))
        bump = bump_amp[i] * _bump(q, bump_c[i], irr.bump_width_pct / 100)
        shoe = day.shoe_stance_deg * _stance_window(q)
        return base + bump + shoe

    t0 = start_pct / 100 * periods[0]
    if n_strides is not None:
        t_end = strikes[n_strides + 1] + 0.1 * periods[n_strides + 1]
    else:
        last = int(np.searchsorted(strikes, strikes[1] + duration_s)) + 1
        t_end = strikes[last] + 0.1 * periods[last]
    t = np.sort(t0 + np.arange(0, t_end - t0, 1 / sensor.rate_hz)
                + rng.normal(0, sensor.clock_jitter_s, size=int(np.ceil((t_end - t0) * sensor.rate_hz))))
    theta = angle(t)
    dt = 1e-4
    velocity = (angle(t + dt) - angle(t - dt)) / (2 * dt)
    gyro = velocity + sensor.gyro_bias_dps + day.bias_shift_dps + rng.normal(0, sensor.gyro_noise_dps, t.size)
    for s in strikes:
        ring = (t > s) & (t < s + 0.2)
        after = t[ring] - s
        gyro[ring] += sensor.impact_dps * np.exp(-after / 0.015) * np.sin(2 * np.pi * 35 * after)
    if sensor.velocity == "filtered":
        gyro = W._moving_average_causal(gyro, max(1, round(W.DEVICE_VELOCITY_FILTER_MS / 1000 * sensor.rate_hz)))
    scale = float(np.cos(np.deg2rad(day.tilt_deg)))
    measured = scale * (theta + rng.normal(0, sensor.angle_noise_deg, t.size)) + day.angle_offset_deg
    frame = pd.DataFrame({"t": t - t0, "tibia_angle_deg": measured, "tibia_velocity_dps": scale * gyro})
    flag = np.zeros(t.size, dtype=int)
    detected = strikes + irr.strike_offset_s + rng.normal(0, irr.strike_jitter_s, size=strikes.size)
    inside = detected[(detected >= t[0]) & (detected <= t[-1])]
    flag[np.minimum(np.searchsorted(t, inside), t.size - 1)] = 1
    frame["heel_strike"] = flag
    frame.attrs["complete_strides"] = max(int(flag.sum()) - 1, 0)
    return frame


# --- scenarios -------------------------------------------------------------------------------------------------

SCENARIOS = (
    "stance_loop", "double_bump", "small_slow_stiff", "asymmetric", "stride_spread_10pct", "strike_late",
    "strike_early", "day_speed", "day_shoe", "day_mounting", "combined", "stance_loop_large", "small_irregular",
    "walk_speed_change",
)
WALKABLE = SCENARIOS
"""Every scenario here is gait a person could walk (the figure eight of tests/core is not among them)."""


@dataclass(frozen=True)
class Case:
    scenario: str
    patient: Patient
    calibration_day: Day = Day()
    use_day: Day = Day()
    notes: dict[str, float] = field(default_factory=dict)


def _patient(rng: np.random.Generator, irr: Irregularity, **walker_changes: float) -> Patient:
    walker = replace(W.sample_walker(rng), **walker_changes)
    sensor = W.sample_sensor(rng)
    return Patient(walker, irr, sensor)


def make_case(scenario: str, index: int, base_seed: int = 15_2024) -> Case:
    """Deterministic case for (scenario, patient index)."""
    rng = np.random.default_rng([base_seed, SCENARIOS.index(scenario), index])
    irr = Irregularity()
    cal, use = Day(), Day(bias_shift_dps=float(rng.normal(0, 1.0)))
    walker: dict[str, float] = {}
    if scenario == "stance_loop":
        irr = replace(irr, stance_bump_deg=rng.uniform(5.0, 8.0), bump_center_pct=rng.uniform(10, 18),
                      bump_width_pct=rng.uniform(10, 14))
    elif scenario == "double_bump":
        irr = replace(irr, stance_bump_deg=rng.uniform(2.0, 4.5), bump_center_pct=rng.uniform(10, 18),
                      bump_width_pct=rng.uniform(9, 13))
    elif scenario == "small_slow_stiff":
        irr = replace(irr, amplitude=rng.uniform(0.45, 0.65), stance_bump_deg=rng.uniform(0.0, 2.0))
        walker = {"speed": rng.uniform(0.0, 0.5), "period_s": rng.uniform(1.6, 2.2)}
    elif scenario == "asymmetric":
        irr = replace(irr, stance_shift=rng.uniform(0.02, 0.05), alternation=rng.uniform(0.02, 0.05))
    elif scenario == "stride_spread_10pct":
        irr = replace(irr, stride_spread=0.10)
    elif scenario == "strike_late":
        irr = replace(irr, strike_offset_s=rng.uniform(0.03, 0.10), strike_jitter_s=0.008)
    elif scenario == "strike_early":
        irr = replace(irr, strike_offset_s=-rng.uniform(0.03, 0.08), strike_jitter_s=0.008)
    elif scenario == "day_speed":
        use = replace(use, period_scale=float(rng.choice([0.88, 1.12])), speed_shift=rng.uniform(-0.4, 0.4))
    elif scenario == "day_shoe":
        use = replace(use, shoe_stance_deg=float(rng.choice([-1, 1])) * rng.uniform(1.0, 3.0))
    elif scenario == "day_mounting":
        use = replace(use, angle_offset_deg=float(rng.choice([-1, 1])) * rng.uniform(1.5, 4.0),
                      tilt_deg=rng.uniform(5.0, 15.0), bias_shift_dps=float(rng.normal(0, 2.5)))
    elif scenario == "combined":
        irr = Irregularity(stance_bump_deg=rng.uniform(3.0, 6.0), bump_center_pct=rng.uniform(10, 18),
                           amplitude=rng.uniform(0.6, 0.85), stance_shift=rng.uniform(0.0, 0.04),
                           stride_spread=0.06, strike_offset_s=rng.uniform(-0.04, 0.06), strike_jitter_s=0.006)
        walker = {"period_s": rng.uniform(1.3, 1.9)}
        use = replace(use, period_scale=rng.uniform(0.92, 1.08), angle_offset_deg=rng.uniform(-2.0, 2.0),
                      tilt_deg=rng.uniform(0.0, 10.0))
    elif scenario == "stance_loop_large":
        # the real recordings' refusals: stance loops of 20-27 % of a turn around the paper's centre (vaulting, a
        # hyperextending knee over a stiff heel), a narrower and larger backward rotation than stance_loop
        irr = replace(irr, stance_bump_deg=rng.uniform(8.0, 11.0), bump_center_pct=rng.uniform(10, 16),
                      bump_width_pct=rng.uniform(8, 11), stride_spread=0.04)
    elif scenario == "small_irregular":
        # slow, stiff legs with small, irregular portraits whose heel strike is detected in late swing
        irr = replace(irr, amplitude=rng.uniform(0.35, 0.5), stance_bump_deg=rng.uniform(1.0, 3.0),
                      strike_offset_s=-rng.uniform(0.08, 0.16), strike_jitter_s=0.012, stride_spread=0.05)
        walker = {"speed": rng.uniform(0.0, 0.4), "period_s": rng.uniform(1.7, 2.3), "stride_variability": 1.5}
    elif scenario == "walk_speed_change":
        # the patient walks 12 % faster or slower from the 8th stride of the use day on (over two strides)
        use = replace(use, period_step=float(rng.choice([-0.12, 0.12])))
    else:
        raise ValueError(f"unknown scenario {scenario!r}")
    return Case(scenario, _patient(rng, irr, **walker), cal, use)


@dataclass(frozen=True)
class Written:
    calibration: Path
    evaluation: Path
    calibration_strides: int
    evaluation_strides: int


def write_case(case: Case, folder: Path, seed: int, calibration_strides: int = 15,
               evaluation_s: float = 35.0) -> Written:
    """The calibration walk (calibration day) and the evaluation trial (use day) of a case, as CSV."""
    cal = record(case.patient, case.calibration_day, calibration_strides, seed)
    ev = record(case.patient, case.use_day, None, seed + 1, duration_s=evaluation_s)
    return Written(W.write(cal, folder / "calibration.csv"), W.write(ev, folder / "evaluation.csv"),
                   cal.attrs["complete_strides"], ev.attrs["complete_strides"])
