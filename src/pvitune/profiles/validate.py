"""Profile documents -> `Profile`, checking every field and naming each one at fault with its line.

The controller part is checked by `config_from_dict` itself (one source of truth with the device); its field paths
are translated to the profile's layout (`body_mass_kg` is `user.body_mass_kg`, `passive` is `controller.passive`).
"""

from __future__ import annotations

import datetime as dt
import math
import re
from dataclasses import fields
from typing import Any

from ..control.config import ConfigError, ControllerConfig, config_from_dict
from ..reference import DATASETS, DEFAULT_DATASET, available_datasets
from .errors import Problem, ProfileError
from .migrations import migrate, original_path
from .model import (
    CONTROLLER_SECTIONS,
    EVENTS,
    LEG_LENGTH_RANGE_M,
    LINK_LOSS_POLICIES,
    WALKING_SPEED_RANGE_M_S,
    CalibrationSteps,
    DeviceSettings,
    HistoryEntry,
    PatientReference,
    Profile,
    User,
)
from .yamldoc import LineMap, read_yaml

USER_ID = re.compile(r"^[a-z0-9][a-z0-9-]{0,31}$")
DEVICE_ID = re.compile(r"^[a-z0-9-]{1,32}$")
_IP_ENDPOINT = re.compile(r"^(tcp|udp|tls|quic|ws)/(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9.-]+):(\d{1,5})$")
_UNIX_ENDPOINT = re.compile(r"^unixsock-stream/\S+$")
TOP_LEVEL = ("schema", "revision", "user", "device", "notes", "phase", "emg", "impedance", "controller",
             "calibration_steps", "history")
CONFIG_TO_PROFILE = {"body_mass_kg": "user.body_mass_kg", **{s: f"controller.{s}" for s in CONTROLLER_SECTIONS}}
"""Config field path prefixes that sit elsewhere in the profile; phase, impedance and emg keep their names."""
_JSON_SCALARS = (str, int, float, bool, type(None))


def profile_path(config_path: str) -> str:
    """A config field path (as in ConfigError.fields) in the profile's layout."""
    for prefix, moved in CONFIG_TO_PROFILE.items():
        if config_path == prefix or config_path.startswith((prefix + ".", prefix + "[")):
            return moved + config_path[len(prefix):]
    return config_path


def _join(path: str, key: Any) -> str:
    return f"{path}.{key}" if path else str(key)


def _kind(value: Any) -> str:
    return {bool: "a boolean", int: "a number", float: "a number", str: "text", list: "a list",
            dict: "a mapping", type(None): "empty"}.get(type(value), type(value).__name__)


class _Reader:
    """Reads fields out of plain dicts, collecting one problem per field path."""

    def __init__(self) -> None:
        self.problems: dict[str, str] = {}

    def add(self, path: str, message: str) -> None:
        self.problems.setdefault(path, message)

    def mapping(self, value: Any, path: str, missing_ok: bool = False) -> dict[str, Any] | None:
        if value is None and missing_ok:
            return {}
        if not isinstance(value, dict):
            self.add(path, "is required" if value is None else f"must be a mapping, not {_kind(value)}")
            return None
        return value

    def unknown(self, d: dict[str, Any], allowed: tuple[str, ...] | set[str], path: str) -> None:
        for key in d:
            if key not in allowed:
                self.add(_join(path, key), f"is not a known field (known here: {', '.join(allowed)})")

    def text(self, d: dict[str, Any], key: str, path: str, default: str | None = None,
             pattern: re.Pattern[str] | None = None,
             rule: str = "") -> str | None:
        p = _join(path, key)
        value = d.get(key)
        if value is None:
            if default is None:
                self.add(p, "is required")
            return default
        if not isinstance(value, str):
            self.add(p, f"must be text, not {_kind(value)} ({value!r}); put it in quotes")
            return None
        if pattern is not None and not pattern.fullmatch(value):
            self.add(p, f"{value!r} {rule}")
            return None
        return value

    def number(self, d: dict[str, Any], key: str, path: str, lo: float, hi: float | None, default: float | int,
               whole: bool = False) -> Any:
        p = _join(path, key)
        if key not in d:
            return default
        v = d[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            got = repr(v) if isinstance(v, float) else _kind(v)
            self.add(p, f"must be a {'whole' if whole else 'finite'} number, not {got}")
            return default
        if whole and not isinstance(v, int):
            self.add(p, f"must be a whole number, not {v!r}")
            return default
        if v < lo:
            self.add(p, f"must be >= {lo:g}")
        elif hi is not None and v > hi:
            self.add(p, f"must be <= {hi:g}")
        return v if whole else float(v)

    def timestamp(self, value: Any, path: str, date_ok: bool) -> str | None:
        """An ISO 8601 string kept as written; a time of day is required unless `date_ok`."""
        if isinstance(value, str) and (date_ok or "T" in value or " " in value.strip()):
            try:
                dt.datetime.fromisoformat(value)
                return value
            except ValueError:
                pass
        what = "an ISO 8601 date or time (2025-05-01 or 2025-05-01T10:00:00Z)" if date_ok else \
            "an ISO 8601 time, e.g. 2025-05-01T10:00:00Z"
        self.add(path, f"must be {what}, not {value!r}")
        return None


def _user(r: _Reader, value: Any) -> User | None:
    d = r.mapping(value, "user")
    if d is None:
        return None
    r.unknown(d, ("id", "display_name", "body_mass_kg", "reference"), "user")
    uid = r.text(d, "id", "user", pattern=USER_ID,
                 rule="is not a user id: 1 to 32 of a-z, 0-9 and '-', starting with a letter or digit")
    name = r.text(d, "display_name", "user")
    if name is not None and not name.strip():
        r.add("user.display_name", "must not be blank")
    return User(uid, name) if uid is not None and name is not None else None


REFERENCE_FIELDS = ("leg_length_m", "walking_speed_m_s", "dataset")


def _reference(r: _Reader, user: Any) -> PatientReference | None:
    """`user.reference`: leg length and walking speed (both, they make v*) and a data set pvitune knows."""
    path = "user.reference"
    value = user.get("reference") if isinstance(user, dict) else None
    if value is None:
        return None
    d = r.mapping(value, path)
    if d is None:
        return None
    r.unknown(d, REFERENCE_FIELDS, path)
    before = len(r.problems)
    numbers = []
    for key, (lo, hi) in (("leg_length_m", LEG_LENGTH_RANGE_M), ("walking_speed_m_s", WALKING_SPEED_RANGE_M_S)):
        if key not in d:
            r.add(f"{path}.{key}", "is required (leg length and walking speed together give the dimensionless "
                                   "speed that chooses the reference band)")
        numbers.append(r.number(d, key, path, lo, hi, default=math.nan))
    name = r.text(d, "dataset", path, default=DEFAULT_DATASET)
    if name is not None:
        problem = dataset_problem(name)
        if problem:
            r.add(f"{path}.dataset", problem)
    if len(r.problems) > before or name is None:
        return None
    return PatientReference(numbers[0], numbers[1], name)


def dataset_problem(name: str) -> str | None:
    """Why `name` cannot be a patient's reference data set (not one pvitune knows), or None. A known data set whose
    file is not on this machine is accepted: the profile must load on the prosthesis too, which never reads it;
    the dashboard says when it cannot show it (dashboard/patient_reference.py)."""
    if name not in DATASETS:
        here = available_datasets()
        return f"{name!r} is not a reference data set (known: {', '.join(DATASETS)}; readable here: {', '.join(here)})"
    return None


def endpoint_problem(endpoint: str) -> str | None:
    """Why `endpoint` is not a Zenoh endpoint this project uses (`tcp/host:port`, ...), or None."""
    m = _IP_ENDPOINT.fullmatch(endpoint)
    if m:
        return None if 1 <= int(m.group(3)) <= 65535 else "port must be 1..65535"
    if _UNIX_ENDPOINT.fullmatch(endpoint):
        return None
    return "is not a Zenoh endpoint such as tcp/127.0.0.1:7447 (protocols: tcp, udp, tls, quic, ws, unixsock-stream)"


def _device(r: _Reader, value: Any) -> DeviceSettings | None:
    d = r.mapping(value, "device", missing_ok=True)
    if d is None:
        return None
    r.unknown(d, ("id", "endpoints", "on_link_loss"), "device")
    default = DeviceSettings()
    did = r.text(d, "id", "device", default=default.id, pattern=DEVICE_ID,
                 rule="is not a device id: 1 to 32 of a-z, 0-9 and '-'")
    eps = d.get("endpoints", list(default.endpoints))
    if not isinstance(eps, list) or not eps:
        r.add("device.endpoints", "must be a non-empty list of Zenoh endpoints, e.g. [tcp/127.0.0.1:7447]")
        return None
    for i, ep in enumerate(eps):
        problem = f"must be text, not {_kind(ep)}" if not isinstance(ep, str) else endpoint_problem(ep)
        if problem:
            r.add(f"device.endpoints[{i}]", problem)
    policy = d.get("on_link_loss", default.on_link_loss)
    if policy not in LINK_LOSS_POLICIES:
        r.add("device.on_link_loss", f"must be one of {', '.join(LINK_LOSS_POLICIES)}, not {policy!r}")
        return None
    return DeviceSettings(did, tuple(eps), policy) if did is not None else None


def _steps(r: _Reader, value: Any) -> CalibrationSteps:
    d = r.mapping(value, "calibration_steps", missing_ok=True) or {}
    defaults = CalibrationSteps()
    r.unknown(d, tuple(f.name for f in fields(defaults)), "calibration_steps")
    sections: dict[str, Any] = {}
    for section in fields(defaults):
        path = f"calibration_steps.{section.name}"
        sec = r.mapping(d.get(section.name), path, missing_ok=True) or {}
        default = getattr(defaults, section.name)
        r.unknown(sec, tuple(f.name for f in fields(default)), path)
        settings = {}
        for f in fields(default):
            lo, hi = f.metadata["range"]
            fallback = getattr(default, f.name)
            settings[f.name] = r.number(sec, f.name, path, lo, hi, default=fallback, whole=isinstance(fallback, int))
        sections[section.name] = type(default)(**settings)
    steps = CalibrationSteps(**sections)
    if steps.phase.strides_max < steps.phase.strides_min:
        r.add("calibration_steps.phase.strides_max",
              f"must be >= calibration_steps.phase.strides_min ({steps.phase.strides_min})")
    return steps


def _history(r: _Reader, value: Any) -> tuple[HistoryEntry, ...]:
    if value is None:
        return ()
    if not isinstance(value, list):
        r.add("history", f"must be a list of entries, not {_kind(value)}")
        return ()
    entries = []
    for i, item in enumerate(value):
        path = f"history[{i}]"
        d = r.mapping(item, path)
        if d is None:
            continue
        r.unknown(d, ("at", "event", "changed", "device_id", "config_version", "note"), path)
        at = r.timestamp(d.get("at"), f"{path}.at", date_ok=False)
        event = d.get("event")
        if event not in EVENTS:
            r.add(f"{path}.event", f"must be one of {', '.join(EVENTS)}, not {event!r}")
        changed = d.get("changed", [])
        if not isinstance(changed, list) or not all(isinstance(c, str) for c in changed):
            r.add(f"{path}.changed", "must be a list of field paths")
            changed = []
        device_id = r.text(d, "device_id", path, default="", pattern=DEVICE_ID,
                           rule="is not a device id: 1 to 32 of a-z, 0-9 and '-'") or None
        version = d.get("config_version")
        if version is not None and (isinstance(version, bool) or not isinstance(version, int) or version < 0):
            r.add(f"{path}.config_version", f"must be a whole number >= 0, not {version!r}")
            version = None
        if event == "push":
            for key, present in (("device_id", device_id), ("config_version", version)):
                if present is None:
                    r.add(f"{path}.{key}", "is required for a push")
        note = r.text(d, "note", path, default="")
        if at is not None and event in EVENTS:
            entries.append(HistoryEntry(at, event, tuple(changed), device_id, version, note or ""))
    return tuple(entries)


def _plain_data_problem(value: Any) -> str | None:
    if isinstance(value, dict):
        bad = next((k for k in value if not isinstance(k, str)), None)
        if bad is not None:
            return f"keys must be text, not {bad!r}"
        return next((p for p in map(_plain_data_problem, value.values()) if p), None)
    if isinstance(value, list):
        return next((p for p in map(_plain_data_problem, value) if p), None)
    return None if isinstance(value, _JSON_SCALARS) else f"holds {_kind(value)}; only text, numbers, lists, mappings"


def _info(r: _Reader, value: Any, path: str) -> dict[str, Any]:
    """A calibration's record: free-form, but `date` must be a date and `quality` a mapping."""
    if value is None:
        return {}
    if not isinstance(value, dict):
        r.add(path, f"must be a mapping, not {_kind(value)}")
        return {}
    problem = _plain_data_problem(value)
    if problem:
        r.add(path, problem)
    if "date" in value:
        r.timestamp(value["date"], f"{path}.date", date_ok=True)
    if "quality" in value and not isinstance(value["quality"], dict):
        r.add(f"{path}.quality", f"must be a mapping of figures, not {_kind(value['quality'])}")
    return dict(value)


def _config(r: _Reader, doc: dict[str, Any]) -> ControllerConfig | None:
    user = doc.get("user")
    emg = doc.get("emg")
    if isinstance(emg, dict):
        emg = {k: v for k, v in emg.items() if k != "info"}
    cfg: dict[str, Any] = {"phase": doc.get("phase"), "emg": emg}
    if isinstance(user, dict) and "body_mass_kg" in user:
        cfg["body_mass_kg"] = user["body_mass_kg"]
    if "impedance" in doc:
        cfg["impedance"] = doc["impedance"]
    else:
        r.add("impedance", "is required (the stiffness, damping and theta_eq curves)")
    controller = r.mapping(doc.get("controller"), "controller", missing_ok=True) or {}
    r.unknown(controller, CONTROLLER_SECTIONS, "controller")
    cfg.update({k: v for k, v in controller.items() if k in CONTROLLER_SECTIONS})
    try:
        return config_from_dict(cfg)
    except ConfigError as exc:
        for path, message in exc.fields.items():
            r.add(profile_path(path), message)
        return None


def _under_reported(path: str, problems: dict[str, str]) -> bool:
    """True if a section containing `path` already has a problem (a missing `user` needs no `user.body_mass_kg`)."""
    return any(path.startswith((other + ".", other + "[")) for other in problems if other)


def profile_from_document(doc: Any, source: str = "<document>", lines: LineMap | None = None,
                          expected_id: str | None = None) -> Profile:
    """Check a whole profile document (any schema with a migration) and build it; ProfileError names every
    field at fault, with its line when `lines` is given. `expected_id`: user.id must be this (the file's stem)."""
    lines = lines or LineMap({})
    if not isinstance(doc, dict):
        raise ProfileError([Problem("", f"a profile is a mapping of sections (schema:, user:, impedance:, ...), "
                                        f"not {_kind(doc)}")], source)
    try:
        doc, applied = migrate(doc)
    except ProfileError as exc:
        raise ProfileError([Problem(p.path, p.message, lines.line(p.path)) for p in exc.problems], source) from None
    r = _Reader()
    r.unknown(doc, TOP_LEVEL, "")
    revision = r.number(doc, "revision", "", 0, None, default=0, whole=True)
    user = _user(r, doc.get("user"))
    reference = _reference(r, doc.get("user"))
    if user is not None and expected_id is not None and user.id != expected_id:
        r.add("user.id", f"is {user.id!r} but the file is {expected_id}.yaml; profiles are stored as <user id>.yaml")
    device = _device(r, doc.get("device"))
    notes = r.text(doc, "notes", "", default="")
    phase = doc.get("phase")
    if isinstance(phase, dict):
        _info(r, phase.get("info"), "phase.info")
    emg = doc.get("emg")
    emg_info = _info(r, emg.get("info"), "emg.info") if isinstance(emg, dict) else {}
    config = _config(r, doc)
    steps = _steps(r, doc.get("calibration_steps"))
    history = _history(r, doc.get("history"))
    if config is not None and steps.phase.heel_threshold <= config.gait.heel_hysteresis:
        r.add("calibration_steps.phase.heel_threshold",
              f"must be above controller.gait.heel_hysteresis ({config.gait.heel_hysteresis:g}), or a loaded heel "
              "never counts as unloaded again")
    if r.problems:
        raise ProfileError([Problem(p, m, lines.line(original_path(p, applied)))
                            for p, m in r.problems.items() if not _under_reported(p, r.problems)], source)
    assert user is not None and device is not None and config is not None and notes is not None
    return Profile(user=user, config=config, device=device, reference=reference, steps=steps, emg_info=emg_info,
                   notes=notes, history=history, revision=revision,
                   migrated_from=applied[0].source if applied else None)


def parse_profile(data: bytes | str, source: str = "<profile>", expected_id: str | None = None) -> Profile:
    """A profile from YAML text or bytes; ProfileError with field paths and lines for anything wrong."""
    doc, lines = read_yaml(data, source)
    return profile_from_document(doc, source, lines, expected_id)
