"""One controller tick: sensor sample in, torque command and telemetry record out (modes, safety, swap)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from .config import ControllerConfig, PhaseConfig
from .estimator import FusedEstimator, FusionNoise, PaperEstimator
from .filters import DEFAULT_RATE_HZ, MovingAverage
from .gait import HeelStrikeDetector
from .phase import RAW, CpcParams, phase_deg
from .telemetry import MODES, Fault, Mode, TelemetryRecord
from .volitional import decode, normalise

RECOVERY_TICKS = 22
"""Good samples (100 ms at 220 Hz) needed after a sensor fault before the requested mode resumes."""
_DEG2RAD = math.pi / 180.0
# Plain ints for the hot path (IntFlag arithmetic is a Python call per operation).
FAULT_TIBIA = int(Fault.TIBIA_NONFINITE)
FAULT_ANKLE = int(Fault.ANKLE_NONFINITE)
FAULT_EMG = int(Fault.EMG_NONFINITE)
FAULT_PRESSURE = int(Fault.PRESSURE_NONFINITE)
FAULT_STALE = int(Fault.SENSOR_STALE)
FAULT_TORQUE_CLAMPED = int(Fault.TORQUE_CLAMPED)
FAULT_SOFT_STOP = int(Fault.SOFT_STOP)
FAULT_ESTOP = int(Fault.ESTOP)


@dataclass(slots=True)
class SensorSample:
    """What every backend (virtual patient or OSL) delivers each tick."""

    t: float
    """Measurement time, s (monotonic clock of the backend)."""
    tibia_angle_deg: float
    tibia_rate_dps: float
    """Raw gyro rate; the controller filters it (70 ms)."""
    heel_pressure: float
    toe_pressure: float
    emg_gas: float
    """Raw (band-passed, unrectified) EMG; the controller rectifies and averages it (300 ms)."""
    emg_ta: float
    ankle_angle_deg: float
    ankle_velocity_dps: float
    torque_nm: float = math.nan
    """Measured or estimated ankle torque; NaN if the backend has none (the command is reported instead)."""
    true_gait_pct: float | None = None
    """Ground truth, only the virtual patient knows it."""


class ModeError(ValueError):
    """A mode change the current config does not allow."""


def mode_problem(mode: str, cfg: ControllerConfig) -> str | None:
    """Why `mode` cannot run with `cfg`, or None."""
    if mode not in MODES:
        return f"unknown mode {mode!r}; modes are {', '.join(MODES)}"
    if mode in ("pvic", "hvc") and cfg.phase is None:
        return f"{mode} needs a phase calibration; run the phase (CPC) calibration first"
    if mode == "hvc" and cfg.emg is None:
        return "hvc needs an EMG calibration; run the MVA and co-contraction calibrations first"
    return None


def make_estimator(phase: PhaseConfig | None) -> tuple[CpcParams, PaperEstimator | FusedEstimator | None]:
    """The centring constants and the gait-% estimator a phase config asks for (raw and none if uncalibrated)."""
    if phase is None:
        return RAW, None
    if phase.method == "paper":
        return phase.cpc, PaperEstimator(phase.phase_map)
    noise = FusionNoise(phase.phi_noise_deg, phase.stride_cv)
    return phase.cpc, FusedEstimator(phase.phase_map, phase.stride_s, noise, phase.velocity_template_dps,
                                      phase.velocity_spread_dps, phase.cpc)


def _phase_dict(phase: PhaseConfig | None) -> dict[str, Any] | None:
    return phase.to_dict() if phase else None


class Controller:
    """Off / passive / PVIC / PVI-HVC at a fixed rate. Not thread-safe except `apply`, `set_mode` and `estop`,
    which only post requests that the next tick picks up, so a config is never half-applied."""

    def __init__(self, config: ControllerConfig, rate_hz: float = DEFAULT_RATE_HZ, mode: Mode = "passive",
                 version: int = 1) -> None:
        self.rate_hz = rate_hz
        self.seq = 0
        self.stride = 0
        self._pending: tuple[ControllerConfig, int] | None = None
        self._pending_mode: Mode | None = None
        self._estop_request = False
        self.estopped = False
        self._good_ticks = RECOVERY_TICKS
        self.gains: tuple[float, float] = (0.0, 0.0)
        """Stiffness (Nm/deg) and damping (Nm s/deg) behind the last torque, for actuators that keep applying the
        impedance law between ticks (the virtual patient, an impedance-mode drive): zero when the torque is not an
        impedance law (off, estop, a fault zeroed it, or it was clamped); includes the soft stop's spring."""
        self._install(config, version)
        problem = mode_problem(mode, config)
        if problem:
            raise ModeError(problem)
        self.mode: Mode = mode

    # ---- requests from other threads (picked up at the start of the next tick) ----
    def apply(self, config: ControllerConfig, version: int) -> None:
        """Swap in a validated config between two ticks. Call `mode_problem` first if the mode must survive."""
        self._pending = (config, version)

    def set_mode(self, mode: Mode) -> None:
        """Request `mode` from the next tick on (clears a latched estop); ModeError if the config does not allow it."""
        problem = mode_problem(mode, self._pending[0] if self._pending else self.config)
        if problem:
            raise ModeError(problem)
        self._pending_mode = mode

    def estop(self) -> None:
        """Zero torque from the next tick on, latched until the next `set_mode`."""
        self._estop_request = True

    # ---- internals ----
    def _install(self, cfg: ControllerConfig, version: int) -> None:
        """Make `cfg` current; filters, heel-strike state and estimator survive when their settings did not change."""
        old = getattr(self, "config", None)
        self.config = cfg
        self.version = version
        rate = self.rate_hz
        if old is None or old.filters != cfg.filters:
            f = cfg.filters
            self._ma_vel = MovingAverage.from_ms(f.velocity_ms, rate)
            self._ma_heel = MovingAverage.from_ms(f.pressure_ms, rate)
            self._ma_toe = MovingAverage.from_ms(f.pressure_ms, rate)
            self._ma_gas = MovingAverage.from_ms(f.emg_ms, rate)
            self._ma_ta = MovingAverage.from_ms(f.emg_ms, rate)
            self._last = (0.0, 0.0, 0.0, 0.0, 0.0)  # filtered vel, heel, toe, gas, ta: held through faults
        if old is None or old.gait != cfg.gait:
            g = cfg.gait
            self._hs = HeelStrikeDetector(g.heel_threshold, g.heel_hysteresis, g.min_stride_s)
        if old is None or _phase_dict(old.phase) != _phase_dict(cfg.phase):
            self._cpc, self._estimator = make_estimator(cfg.phase)
        m = cfg.body_mass_kg
        imp = cfg.impedance
        self._k, self._b, self._theq = imp.stiffness, imp.damping, imp.theta_eq
        self._mass = m
        self._passive = (cfg.passive.stiffness * m, cfg.passive.damping * m, cfg.passive.theta_eq_deg)

    def _take_requests(self) -> None:
        if self._pending is not None:
            cfg, version = self._pending
            self._pending = None
            self._install(cfg, version)
            if mode_problem(self.mode, cfg):
                self.mode = "passive"
        if self._pending_mode is not None:
            self.mode = self._pending_mode
            self._pending_mode = None
            self.estopped = False
        if self._estop_request:
            self._estop_request = False
            self.estopped = True
            self.mode = "off"

    def tick(self, s: SensorSample, now: float | None = None) -> tuple[float, TelemetryRecord]:
        """Run one control step; returns (torque command in Nm, telemetry record in TELEMETRY_FIELDS order)."""
        if self._pending is not None or self._pending_mode is not None or self._estop_request:
            self._take_requests()
        cfg = self.config
        lim = cfg.limits
        isfinite = math.isfinite
        faults = 0
        theta, rate = s.tibia_angle_deg, s.tibia_rate_dps
        vel, heel, toe, env_gas, env_ta = self._last
        if isfinite(theta) and isfinite(rate):
            vel = self._ma_vel.update(rate)
        else:
            faults |= FAULT_TIBIA
        if isfinite(s.heel_pressure) and isfinite(s.toe_pressure):
            heel = self._ma_heel.update(s.heel_pressure)
            toe = self._ma_toe.update(s.toe_pressure)
        else:
            faults |= FAULT_PRESSURE
        if isfinite(s.emg_gas) and isfinite(s.emg_ta):
            env_gas = self._ma_gas.update(abs(s.emg_gas))
            env_ta = self._ma_ta.update(abs(s.emg_ta))
        else:
            faults |= FAULT_EMG
        self._last = (vel, heel, toe, env_gas, env_ta)
        if now is not None and now - s.t > lim.stale_ms * 1e-3:
            faults |= FAULT_STALE
        ankle, ankle_vel = s.ankle_angle_deg, s.ankle_velocity_dps
        if not (isfinite(ankle) and isfinite(ankle_vel)):
            faults |= FAULT_ANKLE

        strike = not faults & FAULT_PRESSURE and self._hs.update(s.t, heel)
        if strike:
            self.stride += 1
        phi = phase_deg(theta, vel, self._cpc) if not faults & FAULT_TIBIA else math.nan
        est = self._estimator
        gait = est.update(s.t, phi, strike, vel, theta) if est is not None and not faults & FAULT_TIBIA else None

        # Mode in effect: sensor faults fall back to passive until RECOVERY_TICKS good samples in a row.
        mode = self.mode
        if faults & (FAULT_TIBIA | FAULT_STALE):
            self._good_ticks = 0
        elif self._good_ticks < RECOVERY_TICKS:
            self._good_ticks += 1
        if mode in ("pvic", "hvc") and (self._good_ticks < RECOVERY_TICKS or gait is None):
            mode = "passive"
        if mode == "hvc" and faults & FAULT_EMG:
            mode = "pvic"

        up = ud = u = 0.0
        emg = cfg.emg
        if emg is not None:
            up, ud = normalise(env_gas, env_ta, emg)
            u = decode(up, ud, emg)
        tau_vc = 0.0
        if mode == "pvic" or mode == "hvc":
            assert gait is not None  # without an estimate the fallback above chose passive
            m = self._mass
            k = self._k(gait) * m
            b = self._b(gait) * m
            theq = self._theq(gait)
            if mode == "hvc":
                tau_vc = -k * (lim.theta_max_deg - abs(theq)) * u
        else:
            k, b, theq = self._passive
        gain_k, gain_b = 0.0, 0.0
        if faults & FAULT_ANKLE or mode == "off":
            tau_pvic = tau_vc = tau = 0.0
        else:
            gain_k, gain_b = k, b
            tau_pvic = -k * (ankle - theq) - b * ankle_vel
            tau = tau_pvic + tau_vc
            soft = lim.soft_stop_deg
            if ankle > soft:
                tau -= lim.soft_stop_nm_per_deg * (ankle - soft)
                faults |= FAULT_SOFT_STOP
                gain_k += lim.soft_stop_nm_per_deg
            elif ankle < -soft:
                tau += lim.soft_stop_nm_per_deg * (-soft - ankle)
                faults |= FAULT_SOFT_STOP
                gain_k += lim.soft_stop_nm_per_deg
            tmax = lim.torque_nm
            if tau > tmax or tau < -tmax:
                tau = tmax if tau > 0 else -tmax
                faults |= FAULT_TORQUE_CLAMPED
                gain_k = gain_b = 0.0
        if self.estopped:
            faults |= FAULT_ESTOP
        self.gains = (gain_k, gain_b)
        measured = s.torque_nm if isfinite(s.torque_nm) else tau
        power = measured * ankle_vel * _DEG2RAD if isfinite(ankle_vel) else 0.0
        self.seq += 1
        record = (s.t, self.seq, mode, self.version, theta, vel, phi, gait, 1 if strike else 0, self.stride,
                  heel, toe, env_gas, env_ta, up, ud, u, ankle, ankle_vel, k, b, theq, tau_pvic, tau_vc, tau,
                  measured, power, faults, self.mode, s.true_gait_pct)
        return tau, record
