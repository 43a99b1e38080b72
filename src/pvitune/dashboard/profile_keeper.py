"""The dashboard's active patient profile: list, create, load, duplicate, save, apply to the device, record pushes.

No GUI: the Profiles and Calibrate panels call it from viser's threads, tests call it directly. Every change to the
active profile is kept as an operation until the next successful save. When another dashboard (or a hand edit)
saved the same file meanwhile, the save is refused (`ProfileConflict`) and nothing is overwritten; "reload and
reapply" then reads their version and replays the pending operations (a calibration's history entry, edited wizard
steps) on top of it, so neither write is lost.

Locks: the state lock (active profile, pending changes, conflict) is what the refresh thread takes to draw; it is
never held across disk or network I/O. Reading and writing files (a save may wait 5 s for another process's
directory lock) and pushing to the device happen outside it, one at a time (`_io`): read under the lock, act
outside, commit under the lock. A change made while a save was writing is replayed onto what was saved, so it stays
pending instead of being lost.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable, Mapping
from dataclasses import replace
from typing import Any

from ..control.config import ConfigError, config_from_dict, merge
from ..link import DeviceClient
from ..profiles import (
    CalibrationSteps,
    PatientReference,
    Profile,
    ProfileConflict,
    ProfileError,
    ProfileExists,
    ProfileListing,
    ProfileStore,
    changed_fields,
    check,
    config_dict,
    new_profile,
    updated_from_config,
)
from ..profiles.update import utc_now
from ..profiles.validate import profile_path
from ..result import Result
from .delivery import deliver_config, not_confirmed

Change = Callable[[Profile], Profile]
NO_PROFILE = Result.refused("No profile is loaded.")


class ProfileKeeper:
    """A profile directory and the one active profile of this dashboard (thread-safe)."""

    def __init__(self, directory: str | os.PathLike[str], active_id: str | None = None) -> None:
        self.store = ProfileStore(directory)
        self._lock = threading.RLock()
        """The state below: held briefly, never across I/O (the refresh thread takes it)."""
        self._io = threading.RLock()
        """One change at a time, with its file and device I/O (never taken by the refresh thread)."""
        self.active: Profile | None = None
        self._pending: list[tuple[str, Change]] = []
        self.conflict: str | None = None
        """Why the last save was refused (another writer), until a save succeeds or the profile is reloaded."""
        self.revision = 0
        """Bumped at every change, so panels redraw only when something happened."""
        self._loose_steps = CalibrationSteps()
        """Wizard steps edited while no profile is loaded (used, not kept)."""
        self._template: Profile | None = None
        if active_id is not None:
            result = self.load(active_id)
            if not result.ok:
                raise ValueError(result.message)

    # ------------------------------------------------------------------ reading
    @property
    def steps(self) -> CalibrationSteps:
        with self._lock:
            return self.active.steps if self.active is not None else self._loose_steps

    @property
    def pending(self) -> list[str]:
        """What was changed since the last save, in words."""
        with self._lock:
            return [what for what, _ in self._pending]

    def listing(self) -> list[ProfileListing]:
        return self.store.list() if self.store.directory.is_dir() else []

    # ------------------------------------------------------------------ choosing the active profile
    def create(self, user_id: str, display_name: str, body_mass_kg: float) -> Result:
        """A new patient file (default impedance model, no calibrations), made the active profile."""
        with self._io:
            try:
                profile = self.store.create(user_id.strip(), display_name.strip(), body_mass_kg)
            except ValueError as exc:  # ProfileError is one: both name the field
                return _refused(exc)
            except ProfileExists as exc:
                return Result.refused(str(exc))
            return self._activate(profile, f"Created profile {profile.user.id!r}: {profile.user.display_name}, "
                                           f"{profile.body_mass_kg:g} kg, no calibrations yet.")

    def load(self, user_id: str) -> Result:
        """Make `user_id` the active profile (unsaved changes of the previous one are dropped: the panel asks)."""
        with self._io:
            try:
                profile = self.store.load(user_id)
            except (ValueError, FileNotFoundError) as exc:
                return _refused(exc)
            except OSError as exc:
                return Result.refused(f"cannot read {user_id!r}: {exc.strerror or exc}")
            return self._activate(profile, f"Loaded {profile.user.display_name} ({profile.user.id}), revision "
                                           f"{profile.revision}.")

    def duplicate(self, new_id: str, display_name: str | None = None) -> Result:
        """Copy the active profile (as saved) under `new_id` and make the copy active."""
        with self._io:
            with self._lock:
                if self.active is None:
                    return Result.refused("No profile is loaded: load the one to duplicate first.")
                source = self.active.user.id
            try:
                copy = self.store.duplicate(source, new_id.strip(), display_name)
            except ValueError as exc:
                return _refused(exc)
            except (ProfileExists, FileNotFoundError) as exc:
                return Result.refused(str(exc))
            return self._activate(copy, f"Duplicated {source!r} as {copy.user.id!r} (same config and steps, fresh "
                                        "history).")

    def _activate(self, profile: Profile, message: str) -> Result:
        with self._lock:
            self.active, self._pending, self.conflict = profile, [], None
            self.revision += 1
        return Result(True, message)

    # ------------------------------------------------------------------ changing and saving
    def change(self, what: str, op: Change, *, save: bool = False) -> Result:
        """Apply `op` to the active profile (validated as it would be saved); kept as pending until saved."""
        with self._io:
            with self._lock:
                if self.active is None:
                    return NO_PROFILE
                try:
                    changed = op(self.active)
                    check(changed, f"profile {self.active.user.id!r}")
                except (ProfileError, ConfigError) as exc:
                    return _refused(exc)
                self.active = changed
                self._pending.append((what, op))
                self.revision += 1
            return self.save() if save else Result(True, f"Changed {what} (not saved yet).")

    def set_steps(self, steps: CalibrationSteps) -> Result:
        """New wizard settings: into the active profile (pending), or used loose while none is loaded."""
        with self._io:
            if self.active is not None:
                return self.change("calibration steps", lambda p: replace(p, steps=steps))
            try:
                check(replace(self._template_profile(), steps=steps))
            except ProfileError as exc:
                return _refused(exc)
            with self._lock:
                self._loose_steps = steps
                self.revision += 1
            return Result(True, "Wizard settings changed (no profile loaded: they are not kept).")

    def set_reference(self, reference: PatientReference | None) -> Result:
        """The patient's walking (leg length, speed, data set) that chooses their reference, or None to remove it:
        into the active profile, pending until saved; refused (naming the field, nothing changed) if invalid."""
        what = "patient reference" if reference is not None else "patient reference removed"
        return self.change(what, lambda p: replace(p, reference=reference))

    def _template_profile(self) -> Profile:
        if self._template is None:
            self._template = new_profile("template", "template", 75.0)
        return self._template

    def save(self, force: bool = False) -> Result:
        """Write the active profile (atomic, backed up); a file changed by someone else is never overwritten
        unless `force`."""
        with self._io:
            with self._lock:
                profile, n = self.active, len(self._pending)
            if profile is None:
                return NO_PROFILE
            try:
                saved = self.store.save(profile, force=force)  # may wait for another process's directory lock
            except ProfileConflict as exc:  # also a lock timeout: another save in progress
                with self._lock:
                    self.conflict = str(exc)
                    self.revision += 1
                return Result(False, f"Not saved: {exc}", conflict=True)
            except (ProfileError, OSError) as exc:
                return Result.refused(f"Not saved: {exc}")
            with self._lock:
                self.active, self._pending, self.conflict = saved, [], None
                self.revision += 1
            return Result(True, f"Saved {saved.user.id}.yaml, revision {saved.revision}"
                                + (f" ({n} change{'s' if n != 1 else ''})." if n else "."))

    def reload_and_reapply(self) -> Result:
        """After a conflict: read the file as the other writer left it, replay this dashboard's pending changes
        on top, and save."""
        with self._io:
            with self._lock:
                if self.active is None:
                    return NO_PROFILE
                user_id, pending = self.active.user.id, list(self._pending)
            loaded = self.load(user_id)
            if not loaded.ok:
                return loaded
            for what, op in pending:
                result = self.change(what, op)
                if not result.ok:
                    return Result.refused(f"Reloaded, but {what} no longer applies: {result.message}", result.fields)
            return self.save()

    def discard_changes(self) -> Result:
        """Reload the active profile from disk, dropping the unsaved changes."""
        with self._io:
            with self._lock:
                if self.active is None:
                    return NO_PROFILE
                user_id = self.active.user.id
            return self.load(user_id)

    # ------------------------------------------------------------------ the device
    def record_push(self, partial: Mapping[str, Any], device_id: str, config_version: int, note: str,
                    emg_info: dict[str, Any] | None = None) -> Result:
        """The device accepted `partial` as `config_version` (a calibration): put it into the profile's config,
        append the history entry and save. Without an active profile nothing is kept (and it says so)."""
        with self._lock:
            if self.active is None:
                return Result.refused("Not kept in a profile: none is loaded (Profiles tab).")
        when = utc_now()

        def op(p: Profile) -> Profile:
            return updated_from_config(p, merge(config_dict(p), dict(partial)), event="push", device_id=device_id,
                                       config_version=config_version, note=note, emg_info=emg_info, now=when)

        return self.change(f"{note} (config v{config_version})", op, save=True)

    def apply_to_device(self, client: DeviceClient) -> Result:
        """Push the active profile's whole controller config (body mass included) in one `set_config`, guarded by
        the version this dashboard last saw; on acceptance record it in the history and save."""
        with self._io:
            with self._lock:
                profile = self.active
            if profile is None:
                return NO_PROFILE
            device_msg: Mapping[str, Any] = client.last_config or {}
            expected = device_msg.get("version")
            reply = deliver_config(client, config_dict(profile), expected).reply
            if reply is None:  # every attempt unanswered: the device may have applied it, so say so
                return Result.refused(not_confirmed("the profile", "applying"))
            if not reply.ok:
                fields = {profile_path(k): str(v) for k, v in reply.fields.items()}
                return Result.refused(f"The device refused the profile (sent against v{expected}): {reply.message}",
                                      fields)
            version = int(reply.data["version"])
            try:
                changed = changed_fields(config_from_dict(device_msg["config"]), profile.config)
            except (KeyError, TypeError, ConfigError):
                changed = ["user.body_mass_kg", "phase", "emg", "impedance", "controller"]
            when = utc_now()
            note = f"applied profile {profile.user.id}"
            saved = self.change(f"{note} (config v{version})", lambda p: updated_from_config(
                p, p.config, event="push", device_id=client.device_id, config_version=version, note=note,
                changed=changed, now=when), save=True)
            head = f"Device applied {profile.user.display_name}'s config as v{version}"
            head += f" ({len(changed)} field{'s' if len(changed) != 1 else ''} changed)." if changed else \
                " (it already ran these values)."
            return Result(saved.ok, f"{head} {saved.message}", saved.fields, conflict=saved.conflict)

    def device_differences(self, device_config: Mapping[str, Any] | None) -> list[str] | None:
        """Profile paths where the device's config differs from the active profile's (None if unknown)."""
        with self._lock:
            profile = self.active
        if profile is None or device_config is None:
            return None
        try:
            return changed_fields(config_from_dict(dict(device_config)), profile.config)
        except ConfigError:
            return None


def _refused(exc: Exception) -> Result:
    fields = dict(getattr(exc, "fields", {}) or {})
    text = str(exc)
    if isinstance(exc, ProfileError) and exc.problems:
        text = "; ".join(str(p) for p in exc.problems[:4])
    elif isinstance(exc, ConfigError):
        fields = {profile_path(k): v for k, v in fields.items()}
    return Result.refused(text, fields)
