"""What `pvitune device` is told (`DeviceOptions`) and the backend it makes: importable by the control process
without Zenoh."""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..keystore import Identity
from ..link import keys
from ..link.messages import LinkLossPolicy
from ..link.session import LEASE_MS
from .backend import Backend
from .backends import BACKENDS, DEFAULT_BACKEND
from .rt_loop import SPIN_S

log = logging.getLogger("pvitune.device")

FADE_S = 0.2
"""Torque (and the impedance gains sent with it) ramps from full to zero over this long when stopping."""


WATCHDOG_S = 0.5
"""Default stall deadline. A stalled loop leaves the last torque command applied, so shorter is safer; but this VM
shows single stalls of a few hundred ms even under SCHED_FIFO when several devices share it, and a false trip turns
the prosthesis off under the patient. On a Pi with one device, 0.1-0.2 s is a sensible `--watchdog-ms`."""


def last_cpu() -> int:
    """The highest-numbered CPU this process may run on (the default `--cpu`)."""
    return max(os.sched_getaffinity(0))


@dataclass
class DeviceOptions:
    """Everything `pvitune device` is told on its command line."""

    backend: str = DEFAULT_BACKEND
    """A name in `backends.BACKENDS`."""
    device_id: str = BACKENDS[DEFAULT_BACKEND].default_id
    listen: list[str] = field(default_factory=lambda: [keys.DEFAULT_ENDPOINT])
    connect: list[str] = field(default_factory=list)
    rate_hz: float = 220.0
    profile: Path | None = None
    duration_s: float | None = None
    seed: int = 0
    """Virtual patient seed (sim backend)."""
    gait: str = "typical"
    """The virtual patient's walk, a name in `sim.params.GAITS` (sim backend)."""
    osl_config: Path | None = None
    """YAML settings of the OSL backend (osl backend; see docs/device.md)."""
    spin_s: float = SPIN_S
    lease_ms: int = LEASE_MS
    identity: Identity | None = None
    """`--keys DIR --name NAME`: the device's certificate; the session is mTLS with access control by role."""
    insecure_network: bool = False
    """`--insecure-network`: plain TCP off loopback allowed (every status says so)."""
    on_link_loss: LinkLossPolicy = "keep"
    """The profile's `device.on_link_loss`."""
    record_dir: Path | None = None
    """Where recordings go (`--record-dir`); None: `recording_store.default_folder()`, created when first used."""
    record_max_mb: float = 2048.0
    """`--record-max-mb`: the folder's size limit in MB (10^6 bytes); the oldest recordings go first."""
    profile_id: str | None = None
    """The start profile's user id and display name (recordings' metadata)."""
    patient: str | None = None
    rt_priority: int = 0
    """SCHED_FIFO priority (1-99) of the control process; the supervisor runs one below. 0: the normal scheduler
    (the default here, so a library caller is left alone; `pvitune device`
    passes 50). Needs root or CAP_SYS_NICE; without, the device warns and runs anyway."""
    watchdog_s: float = WATCHDOG_S
    """`--watchdog-ms`: no tick for this long and the control process is judged stalled."""
    cpu: int | None = None
    """`--cpu N`: the CPU the control process is pinned to; None: the last one (`last_cpu()`)."""


def make_backend(options: DeviceOptions, body_mass_kg: float) -> Backend:
    spec = BACKENDS.get(options.backend)
    if spec is None:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, not {options.backend!r}")
    return spec.make(options, body_mass_kg)




@dataclass
class ControlSpec:
    """What the control process is told at start (pickled on its stdin by a trusted parent)."""

    options: DeviceOptions
    config: dict[str, Any]
    cpu: int | None
    """CPU to pin to (None: leave the affinity alone)."""
