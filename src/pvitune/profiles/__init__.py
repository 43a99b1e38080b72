"""Per-user profiles: `profiles/<user-id>.yaml`, schema `pvitune/profile/v1` (see docs/profiles.md).

Read: `load_profile(path)` or `ProfileStore(dir).load(id)` -> `Profile` (validated; ProfileError names each field
and line). Use: `config_dict(profile)` for the device. Change: `updated_from_config(profile, config, ...)` after a
calibration or an accepted push. Write: `ProfileStore(dir).save(profile)` (atomic, backed up, conflict-checked).
"""

from .errors import Problem, ProfileConflict, ProfileError, ProfileExists, ProfileLockTimeout
from .migrations import CURRENT_SCHEMA, MIGRATIONS, Migration
from .model import (
                    CalibrationSteps,
                    CocontractionSteps,
                    DeviceSettings,
                    HistoryEntry,
                    MvaSteps,
                    PatientReference,
                    PhaseSteps,
                    Profile,
                    User,
                    to_document,
)
from .store import ProfileListing, ProfileStore, backups, check, dump_profile, load_profile, profile_lock, save_profile
from .summary import summarize
from .update import changed_fields, config_dict, duplicated, new_profile, updated_from_config
from .validate import parse_profile, profile_from_document, profile_path

__all__ = [
    "CURRENT_SCHEMA", "MIGRATIONS", "CalibrationSteps", "CocontractionSteps", "DeviceSettings", "HistoryEntry",
    "Migration", "MvaSteps", "PatientReference", "PhaseSteps", "Problem", "Profile", "ProfileConflict",
    "ProfileError", "ProfileExists", "ProfileListing", "ProfileLockTimeout", "ProfileStore", "User", "backups",
    "changed_fields", "check", "config_dict", "dump_profile", "duplicated", "load_profile", "new_profile",
    "parse_profile", "profile_from_document", "profile_lock", "profile_path", "save_profile", "summarize",
    "to_document", "updated_from_config",
]
