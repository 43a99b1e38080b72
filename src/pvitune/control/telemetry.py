"""Telemetry record layout (DESIGN.md's fields, also a recording's columns) and fault flags."""

from __future__ import annotations

TELEMETRY_FIELDS: tuple[str, ...] = (
    "t", "seq", "mode", "config_version", "tibia_angle_deg", "tibia_velocity_dps", "phase_deg", "gait_pct",
    "heel_strike", "stride", "heel_pressure", "toe_pressure", "emg_gas", "emg_ta", "u_p", "u_d", "u",
    "ankle_angle_deg", "ankle_velocity_dps", "stiffness_nm_per_deg", "damping_nms_per_deg", "theta_eq_deg",
    "torque_pvic_nm", "torque_vc_nm", "torque_cmd_nm", "torque_nm", "power_w", "faults",
    # additions (documented in docs/protocol.md)
    "mode_requested", "gait_pct_true",
)
"""Order of the tuple `Controller.tick` returns. The first 28 are the wire contract and are never renamed."""

FIELD_INDEX = {name: i for i, name in enumerate(TELEMETRY_FIELDS)}

MODES = ("off", "passive", "pvic", "hvc")

FAULT_TIBIA = 1
"""Tibia angle or rate non-finite: phase unusable, passive."""
FAULT_ANKLE = 2
"""Ankle angle or velocity non-finite: no impedance can be computed, zero torque."""
FAULT_EMG = 4
"""EMG non-finite: hvc falls back to pvic."""
FAULT_PRESSURE = 8
"""Heel/toe pressure non-finite: heel strikes not detected."""
FAULT_STALE = 16
"""Sensor sample older than limits.stale_ms: passive."""
FAULT_TORQUE_CLAMPED = 32
FAULT_SOFT_STOP = 64
FAULT_ESTOP = 128

FAULT_NAMES = {
    FAULT_TIBIA: "tibia_nonfinite", FAULT_ANKLE: "ankle_nonfinite", FAULT_EMG: "emg_nonfinite",
    FAULT_PRESSURE: "pressure_nonfinite", FAULT_STALE: "sensor_stale", FAULT_TORQUE_CLAMPED: "torque_clamped",
    FAULT_SOFT_STOP: "soft_stop", FAULT_ESTOP: "estop",
}


def fault_names(mask: int) -> list[str]:
    return [name for bit, name in FAULT_NAMES.items() if mask & bit]


def as_dict(record: tuple) -> dict:
    return dict(zip(TELEMETRY_FIELDS, record))
