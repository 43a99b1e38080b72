"""The prosthetic ankle's rigid-body dynamics under actuator, ground and end-stop torques.

(J + J_body) theta'' = tau_actuator + tau_ground + tau_stop + tau_foot_weight + J_body theta_b'', integrated
semi-implicitly (the stiff ground
contact, end stops and the actuator's own impedance loop are treated implicitly, so the step is stable however
stiff they are).

tau_ground = clip(Kc (theta_b - theta) + Bc (omega_b - omega), -F d_heel c_heel, +F d_toe c_toe): the body pushes
the ankle toward its target theta_b through the compliance of the body-foot-ground chain, and the centre of
pressure cannot leave the foot, so the ground moment is bounded by the load F times the heel or toe lever, and
only a contact that touches the ground can carry it. Contact follows from the foot-flat angle theta_ff (the ankle
angle at which the sole lies flat for the current tibia angle): plantarflexed beyond it the heel is up
(c_heel -> 0), dorsiflexed beyond it the forefoot is up (c_toe -> 0), each over `contact_fade_deg`.

In stance the body's mass, levered at the forefoot (J_body = F/g d_toe^2), moves with the foot: an ankle that
departs from the body's trajectory theta_b must accelerate the body too (a push-off beyond the body's own lifts it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .params import Mechanics

_G = 9.81
_DEG = math.pi / 180.0


@dataclass(slots=True)
class GroundLoad:
    """What the body imposes on the foot during one control period."""

    force_n: float
    """Vertical load on the foot."""
    target_deg: float
    """Ankle angle the body pushes toward (theta_b)."""
    target_rate_dps: float
    target_accel_dps2: float
    foot_flat_deg: float
    """Ankle angle at which the sole is flat on the ground for the current tibia angle."""
    stiffness_nm_per_deg: float
    damping_nms_per_deg: float


@dataclass(slots=True)
class StepResult:
    actuator_nm: float
    """Mean actuator torque over the period (what the torque sensor/current estimate sees)."""
    ground_nm: float
    """Mean ground moment over the period, dorsiflexing positive (sets the centre of pressure)."""
    heel_contact: float
    """Heel contact at the end of the period, 0 (lifted) .. 1."""
    toe_contact: float


class AnkleMechanics:
    """State: ankle angle (deg, dorsiflexion +) and velocity (deg/s)."""

    def __init__(self, params: Mechanics = Mechanics(), angle_deg: float = 0.0) -> None:
        self.p = params
        self.angle_deg = angle_deg
        self.velocity_dps = 0.0
        self.toe_contact = 0.0
        """Forefoot contact at the end of the last step (the body's inertia couples through it)."""
        self._inertia = params.inertia_kgm2 * _DEG  # Nm s^2/deg
        self._foot_weight_nm = params.foot_mass_kg * _G * params.foot_com_m

    def step(self, period_s: float, torque_nm: float, stiffness_nm_per_deg: float, damping_nms_per_deg: float,
             ground: GroundLoad | None) -> StepResult:
        """Advance one control period with the commanded torque held.

        stiffness/damping describe the actuator's onboard impedance loop around the sampled state (the OSL runs
        impedance on the actuator): within the period the torque is torque_nm - K (theta - theta_k) - B
        (omega - omega_k). Zero gains mean a plain zero-order-hold torque.
        """
        p = self.p
        n = p.substeps
        h = period_s / n
        j = self._inertia
        feedforward = 0.0
        if ground is not None and ground.force_n > 0.0 and self.toe_contact > 0.0:
            # The body's mass, levered at the forefoot, moves with the ankle about its loaded trajectory.
            j_body = self.toe_contact * ground.force_n / _G * p.toe_lever_m ** 2 * _DEG
            j += j_body
            feedforward = j_body * ground.target_accel_dps2
        th, om = self.angle_deg, self.velocity_dps
        th_k, om_k = th, om
        stop, k_stop = p.hard_stop_deg, p.hard_stop_nm_per_deg
        act_sum = ground_sum = 0.0
        c_heel = c_toe = 0.0
        fade = p.contact_fade_deg
        for _ in range(n):
            k_tot, b_tot = stiffness_nm_per_deg, damping_nms_per_deg
            tau_act = torque_nm - stiffness_nm_per_deg * (th - th_k) - damping_nms_per_deg * (om - om_k)
            tau = tau_act - self._foot_weight_nm + feedforward
            tau_g = 0.0
            if ground is not None and ground.force_n > 0.0:
                kc, bc = ground.stiffness_nm_per_deg, ground.damping_nms_per_deg
                tau_g = kc * (ground.target_deg - th) + bc * (ground.target_rate_dps - om)
                x = (th - ground.foot_flat_deg) / fade
                c_heel = 1.0 if x >= 0.0 else (0.0 if x <= -1.0 else 1.0 + x)
                c_toe = 1.0 if x <= 0.0 else (0.0 if x >= 1.0 else 1.0 - x)
                hi = ground.force_n * p.toe_lever_m * c_toe
                lo = -ground.force_n * p.heel_lever_m * c_heel
                if tau_g > hi:
                    tau_g = hi
                    if 0.0 < x < 1.0:
                        k_tot += ground.force_n * p.toe_lever_m / fade
                elif tau_g < lo:
                    tau_g = lo
                    if -1.0 < x < 0.0:
                        k_tot += ground.force_n * p.heel_lever_m / fade
                else:
                    k_tot += kc
                    b_tot += bc
                tau += tau_g
            if th > stop:
                tau -= k_stop * (th - stop) + (0.05 * k_stop * om if om > 0.0 else 0.0)
                k_tot += k_stop
            elif th < -stop:
                tau += k_stop * (-stop - th) - (0.05 * k_stop * om if om < 0.0 else 0.0)
                k_tot += k_stop
            om = om + h * (tau - k_tot * h * om) / (j + h * b_tot + h * h * k_tot)
            th = th + h * om
            act_sum += tau_act
            ground_sum += tau_g
        self.angle_deg, self.velocity_dps = th, om
        self.toe_contact = c_toe
        return StepResult(act_sum / n, ground_sum / n, c_heel, c_toe)
