"""The virtual patient's physical and sensor parameters, in one place (docs/sim.md explains each choice)."""

from __future__ import annotations

from dataclasses import dataclass

from .activities import WALK_TONIC

STRIDE_S = {"Very Slow": 1.45, "Slow": 1.25, "Free": 1.08}
"""Mean stride period per speed band, s (about 1.25 s at 0.8 m/s)."""


@dataclass(frozen=True)
class GaitVariability:
    """Stride-to-stride variability of the walking pattern (one draw per stride)."""

    stride_cv: float = 0.02
    """Coefficient of variation of the stride period (healthy: 1-3 %)."""
    warp: float = 0.07
    """SD of the within-stride time warp w(tau) = tau + a (1 - cos 2 pi tau) / (2 pi); |a| < 1 keeps it monotone."""
    shank_scale_sd: float = 0.03
    """SD of the relative amplitude of the tibia angle trajectory."""
    shank_offset_sd_deg: float = 0.6
    ankle_offset_sd_deg: float = 0.5
    """SD of the offset of the body's loaded ankle trajectory."""
    torque_scale_sd: float = 0.04
    """SD of the relative size of the body's load moment."""
    emg_scale_sd: float = 0.15
    """SD of the relative amplitude of each muscle's burst."""


@dataclass(frozen=True)
class Mechanics:
    """The prosthetic ankle in closed loop (see docs/sim.md for the model)."""

    inertia_kgm2: float = 0.10
    """Foot, footshell and the actuator's reflected rotor inertia about the ankle axis."""
    contact_stiffness: float = 0.40
    """Compliance of the body-foot-ground chain in stance, Nm/deg/kg: how hard the body's load pushes the ankle
    toward its loaded trajectory."""
    contact_damping: float = 0.012
    """Nm s/deg/kg, the damping of that chain."""
    toe_lever_m: float = 0.16
    """Ankle axis to the forefoot contact: the largest dorsiflexing ground moment is load x g x this."""
    heel_lever_m: float = 0.06
    """Ankle axis to the heel contact: the largest plantarflexing ground moment is load x g x this."""
    contact_fade_deg: float = 3.0
    """A heel (forefoot) leaves the ground over this much plantarflexion (dorsiflexion) beyond foot flat."""
    foot_flat_offset_deg: float = 0.5
    """Ankle angle of a flat sole with a vertical tibia: foot flat is offset - tibia angle (fit to the reference
    in mid-stance)."""
    foot_mass_kg: float = 1.2
    foot_com_m: float = 0.06
    """Distance of the foot's centre of mass ahead of the ankle axis (its weight plantarflexes a free foot)."""
    hard_stop_deg: float = 16.0
    """Mechanical end stops of the OSL v1 ankle."""
    hard_stop_nm_per_deg: float = 60.0
    substeps: int = 4
    """Integration steps per control period (semi-implicit Euler)."""
    tibia_feedback_gain: float = 250.0
    """deg/s^2 of tibia acceleration per Nm/kg of ankle torque beyond the body's own moment, in stance: an
    ankle that plantarflexes harder holds the shank back (the paper saw actuation change the tibia kinematics)."""
    tibia_feedback_hz: float = 1.5
    """Natural frequency of the body's return to its own tibia trajectory."""
    tibia_feedback_damping_ratio: float = 0.8
    transition_s: float = 0.3
    """Time constant of the body's blend from one activity's posture into the next."""


@dataclass(frozen=True)
class Sensors:
    """Noise of what a hardware backend would deliver."""

    tibia_angle_noise_deg: float = 0.15
    gyro_noise_dps: float = 1.5
    gyro_bias_sd_dps: float = 0.8
    """Each seed draws one constant gyro bias with this SD."""
    ankle_angle_noise_deg: float = 0.03
    ankle_velocity_noise_dps: float = 0.4
    torque_noise_nm: float = 0.3
    pressure_noise: float = 0.01
    fsr_knee: float = 0.3
    """Force-sensing resistors respond steeply to light loads and flatten toward full load: a sensor reads
    f (1 + knee) / (f + knee) for a load f in body weights (1.0 at one body weight)."""
    heel_gain: float = 1.0
    """Heel sensor output at one body weight on the heel (normalised units)."""
    toe_gain: float = 1.0
    emg_gain: float = 1.0
    """Raw EMG RMS at a maximal contraction (sensor units)."""
    emg_floor: float = 0.01
    """RMS of the amplifier noise present with the muscle at rest."""
    emg_highpass_hz: float = 20.0


@dataclass(frozen=True)
class Habits:
    """How this patient walks and what their electrodes pick up, beyond the reference gait (sim/cohort.py draws
    them per patient; the defaults are the paper-like patient)."""

    stride_scale: float = 1.0
    """Stride period relative to STRIDE_S at every speed band."""
    push_off: float = 1.0
    """Forefoot load and plantarflexor moment from mid-stance to toe-off relative to the reference (< 1: the
    patient hands more of their weight to the other leg, so the forefoot lifts off under a smaller push)."""
    toe_off_shift_pct: float = 0.0
    """The patient's toe-off comes this much later (earlier if negative) than the reference's, % of the stride."""
    stance_dorsiflexion_deg: float = -1.5
    """Change of the body's mid-stance dorsiflexion at its peak (tibia progression over the flat foot); the
    paper-like patient's -1.5: the paper saw "slightly less dorsiflexion than desired in stance" (bypass adapter,
    treadmill handrail)."""
    socket_lean_deg_per_nm_kg: float = 0.0
    """Extra forward lean of the pylon in the socket per Nm/kg of plantarflexor moment (a softer socket or
    residual limb than the paper-like patient's): dorsiflexes the ankle and tilts the tibia IMU."""
    loading_rollback_deg: float = 0.0
    """Backward rotation of the shank in loading response, at its peak (vaulting, or a knee that hyperextends over
    a stiff heel), with the foot flat: a second bump in the stance tibia velocity, and a loop in the phase portrait
    when large (8-11 deg: the portraits the paper's CPC refuses; docs/phase-calibration.md)."""
    coactivation: float = WALK_TONIC
    """Tonic activation of both muscles while walking, fraction of MVC (baseline co-activation)."""
    crosstalk: float = 0.0
    """Fraction of each muscle's raw EMG that the other muscle's electrode picks up (volume conduction)."""


GAITS: dict[str, Habits] = {
    "typical": Habits(),
    "stance-loop": Habits(loading_rollback_deg=10.0),
}
"""The virtual patient's walks a clinician can choose (`pvitune demo --gait`, `pvitune device --gait`): the paper-like
patient, and one whose shank rotates 10 deg back in loading response, a stance loop the paper's CPC refuses and
the moved centre calibrates (what the phase wizard does with it is the point)."""
