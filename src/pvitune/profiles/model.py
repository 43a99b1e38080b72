"""The profile as the program sees it: typed, complete and valid (parse or construct, never half-checked).

The controller part is a `ControllerConfig` (already validated by `config_from_dict`); around it sit the user (and,
optionally, how they walk, which chooses their able-bodied reference), the device to push to, the settings of the
calibration wizards, notes and the history of pushes. The file layout is `to_document()`; the body mass is kept once,
in the config, and written under `user`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any, Literal, get_args

from ..control.config import ControllerConfig
from ..control.cpc import MIN_STRIDES
from ..control.gait import HEEL_THRESHOLD
from ..reference import DEFAULT_DATASET, ReferenceChoice, choose_reference, dimensionless_speed
from .migrations import CURRENT_SCHEMA

DEFAULT_DEVICE_ID = "sim"
DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
LinkLossPolicy = Literal["keep", "passive"]
LINK_LOSS_POLICIES: tuple[LinkLossPolicy, ...] = get_args(LinkLossPolicy)
EVENTS = ("push", "calibration", "edit")
"""History events: a config the device accepted, a calibration result kept, an edit saved without pushing."""
CONTROLLER_SECTIONS = ("passive", "limits", "filters", "gait")
"""Config sections kept under `controller:` in the file."""
LEG_LENGTH_RANGE_M = (0.3, 1.3)
WALKING_SPEED_RANGE_M_S = (0.1, 2.5)


def _setting(default: int | float, lo: float, hi: float, unit: str) -> Any:
    """A wizard setting with its allowed range [lo, hi] (checked when a profile is read) and unit."""
    return field(default=default, metadata={"range": (lo, hi), "unit": unit})


@dataclass(frozen=True)
class PhaseSteps:
    """The phase (CPC) wizard: how many strides to walk and when a heel strike counts."""

    strides_min: int = _setting(MIN_STRIDES, MIN_STRIDES, 100, "strides")
    """Strides needed before the calibration can be computed (the CPC fit needs at least 10)."""
    strides_max: int = _setting(20, MIN_STRIDES, 200, "strides")
    """The wizard stops recording after this many strides."""
    heel_threshold: float = _setting(HEEL_THRESHOLD, 0.01, 1.0, "body weight")
    """Normalised heel pressure above which a heel strike is counted during the walk."""


@dataclass(frozen=True)
class MvaSteps:
    """The rest-baseline and maximal-contraction wizard (the paper: 5 contractions per muscle)."""

    contractions: int = _setting(5, 1, 20, "per muscle")
    contract_s: float = _setting(3.0, 0.5, 30.0, "s")
    """Length of each "contract" prompt."""
    relax_s: float = _setting(5.0, 0.5, 120.0, "s")
    """Pause between contractions."""
    rest_s: float = _setting(10.0, 1.0, 300.0, "s")
    """Quiet rest recorded first, for the EMG baseline."""


@dataclass(frozen=True)
class CocontractionSteps:
    """The co-contraction wizard: a passive walk, then the mean slopes where one muscle dominates (paper: 0.5)."""

    walk_s: float = _setting(30.0, 5.0, 600.0, "s")
    threshold: float = _setting(0.5, 0.05, 0.95, "of MVA")
    """m_GAS uses samples with u_p above and u_d below it, m_TA the reverse (`cocontraction_slopes(threshold=)`)."""


@dataclass(frozen=True)
class CalibrationSteps:
    """Durations, counts and thresholds of the three wizards, edited in the dashboard and kept per patient."""

    phase: PhaseSteps = PhaseSteps()
    mva: MvaSteps = MvaSteps()
    cocontraction: CocontractionSteps = CocontractionSteps()

    def to_dict(self) -> dict[str, dict[str, int | float]]:
        return {f.name: {g.name: getattr(getattr(self, f.name), g.name) for g in fields(getattr(self, f.name))}
                for f in fields(self)}


@dataclass(frozen=True)
class User:
    id: str
    """`[a-z0-9][a-z0-9-]{0,31}`; also the file name, `profiles/<id>.yaml`."""
    display_name: str
    """How the dashboard names the patient; free text."""


@dataclass(frozen=True)
class PatientReference:
    """How the patient walks, which chooses what their curves and metrics are measured against: the band of
    `dataset` whose dimensionless speed v* = v / sqrt(g L) is nearest theirs (docs/reference.md), never a label."""

    leg_length_m: float
    """Leg length L (greater trochanter to floor), LEG_LENGTH_RANGE_M."""
    walking_speed_m_s: float
    """The patient's usual walking speed v, WALKING_SPEED_RANGE_M_S."""
    dataset: str = DEFAULT_DATASET
    """A data set of `pvitune.reference` (its file may be missing on this machine: the dashboard then says so and
    shows the shipped one)."""

    @property
    def dimensionless_speed(self) -> float:
        return dimensionless_speed(self.walking_speed_m_s, self.leg_length_m)

    @property
    def choice(self) -> ReferenceChoice:
        return choose_reference(self.dimensionless_speed, self.dataset)

    def to_dict(self) -> dict[str, float | str]:
        return {"leg_length_m": self.leg_length_m, "walking_speed_m_s": self.walking_speed_m_s,
                "dataset": self.dataset}


@dataclass(frozen=True)
class DeviceSettings:
    id: str = DEFAULT_DEVICE_ID
    """The device this patient's prosthesis runs as (`[a-z0-9-]{1,32}`, the Zenoh key prefix)."""
    endpoints: tuple[str, ...] = (DEFAULT_ENDPOINT,)
    """Zenoh endpoints the dashboard connects to, e.g. `tls/192.168.1.20:7447`."""
    on_link_loss: LinkLossPolicy = "keep"
    """What the device does when its last clinician's dashboard disappears: `keep` the current mode (a walking
    patient is never surprised) or fall back to `passive`. See docs/safety.md."""


@dataclass(frozen=True)
class HistoryEntry:
    """One change of the patient's controller: what changed, when, and (for a push) where and as which version."""

    at: str
    """ISO 8601 time, UTC (`2025-05-01T10:00:00Z`)."""
    event: str
    """One of EVENTS."""
    changed: tuple[str, ...] = ()
    """Profile field paths whose values changed, e.g. `impedance.stiffness.value`, `phase`."""
    device_id: str | None = None
    config_version: int | None = None
    """The version the device replied with when it accepted the config (pushes only)."""
    note: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {"at": self.at, "event": self.event, "changed": list(self.changed), "device_id": self.device_id,
                "config_version": self.config_version, "note": self.note}


@dataclass(frozen=True, eq=False)
class Profile:
    """A patient's profile. Compare two with `to_document()` (the config's curves have no value equality)."""

    user: User
    config: ControllerConfig
    """What the device runs: body mass, phase calibration, impedance curves, EMG calibration, controller settings."""
    device: DeviceSettings = DeviceSettings()
    reference: PatientReference | None = None
    """How the patient walks, choosing their reference (written under `user:`); None: not given, and the
    dashboard uses the virtual patient's band or slow walking in the default data set."""
    steps: CalibrationSteps = CalibrationSteps()
    emg_info: dict[str, Any] = field(default_factory=dict)
    """Record of the EMG calibration (`date`, `quality`, ...), kept in the file beside it; the phase calibration
    carries its own in `config.phase.info`."""
    notes: str = ""
    history: tuple[HistoryEntry, ...] = ()
    revision: int = 0
    """How many times the file has been saved; 0 for a profile not yet on disk."""
    loaded_digest: str | None = None
    """SHA-256 of the file bytes this profile was read from (or last saved as): a save refuses to overwrite a file
    that changed since. None for a profile not read from disk."""
    migrated_from: str | None = None
    """Schema of the file as read, when it was migrated to the current one (saving writes the current schema)."""

    @property
    def body_mass_kg(self) -> float:
        return self.config.body_mass_kg

    @property
    def last_push(self) -> HistoryEntry | None:
        return next((h for h in reversed(self.history) if h.event == "push"), None)


def to_document(profile: Profile) -> dict[str, Any]:
    """The profile in its file layout (plain dicts, lists and scalars, JSON-compatible)."""
    cfg = profile.config.to_dict()
    emg = cfg["emg"]
    if emg is not None and profile.emg_info:
        emg = {**emg, "info": dict(profile.emg_info)}
    return {
        "schema": CURRENT_SCHEMA,
        "revision": profile.revision,
        "user": {"id": profile.user.id, "display_name": profile.user.display_name,
                 "body_mass_kg": cfg["body_mass_kg"],
                 **({"reference": profile.reference.to_dict()} if profile.reference is not None else {})},
        "device": {"id": profile.device.id, "endpoints": list(profile.device.endpoints),
                   "on_link_loss": profile.device.on_link_loss},
        "notes": profile.notes,
        "phase": cfg["phase"],
        "emg": emg,
        "impedance": cfg["impedance"],
        "controller": {name: cfg[name] for name in CONTROLLER_SECTIONS},
        "calibration_steps": profile.steps.to_dict(),
        "history": [h.to_dict() for h in profile.history],
    }
