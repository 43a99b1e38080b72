"""The backends `pvitune device --backend NAME` can run: one entry each, read by the CLI (choices, help, default
device id) and by `runtime.make_backend`. Adding a backend is adding an entry.

Importing this module is cheap (the CLI builds its parser from it): each factory imports its backend's
dependencies (the simulator, the opensourceleg SDK) only when called.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from ..link.keys import DEFAULT_DEVICE_ID

if TYPE_CHECKING:
    from .backend import Backend
    from .runtime_options import DeviceOptions

DEFAULT_BACKEND = "sim"


@dataclass(frozen=True)
class BackendSpec:
    make: Callable[[DeviceOptions, float], Backend]
    """Builds the backend from the device's options and the config's body mass (kg); BackendError if it cannot."""
    default_id: str
    """The device id when `--id` is not given."""
    description: str
    """One line for `--help`."""
    safe_state: Callable[[DeviceOptions], None]
    """Puts the actuator in its safe state from another process once the control process is gone (the watchdog's
    last word): zero torque, motors off."""
    modules: tuple[str, ...] = ()
    """Imported by the supervisor before it forks the control process (so that starts at once)."""


def _sim(options: DeviceOptions, body_mass_kg: float) -> Backend:
    from .sim_backend import SimBackend

    return SimBackend(options.rate_hz, body_mass_kg, seed=options.seed, gait=options.gait)


def _sim_safe(_options: DeviceOptions) -> None:
    """Nothing: the virtual patient lived in the control process and went with it."""


def _osl_safe(options: DeviceOptions) -> None:
    from .osl_backend import load_osl_settings, safe_state

    safe_state(load_osl_settings(options.osl_config))


def _osl(options: DeviceOptions, body_mass_kg: float) -> Backend:
    from .osl_backend import OslBackend, load_osl_settings

    return OslBackend(load_osl_settings(options.osl_config), options.rate_hz, body_mass_kg)


BACKENDS: dict[str, BackendSpec] = {
    "sim": BackendSpec(_sim, DEFAULT_DEVICE_ID, "the virtual patient", _sim_safe,
                       ("pvitune.device.sim_backend", "pvitune.sim")),
    "osl": BackendSpec(_osl, "osl", "the Open-Source Leg via opensourceleg", _osl_safe,
                       ("pvitune.device.osl_backend", "opensourceleg.actuators.dephy", "opensourceleg.sensors.imu")),
}
