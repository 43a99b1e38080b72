"""Guided calibrations as headless step machines: the dashboard renders them, tests drive them directly.

Each wizard is fed telemetry sample dicts (`feed`) and advanced by `poll()`; durations are measured in the
device's own time (the samples' `t`), so link latency cannot shorten a contraction or a walk. Wizards talk to the
device only through the `WizardDevice` protocol, which `pvitune.link.DeviceClient` satisfies. Their settings are the
profile's `CalibrationSteps` sections (`pvitune.profiles`), so what the clinician edits is what the patient keeps.
"""

from .base import StepView, Wizard, WizardDevice, refusal_text
from .cocontraction import CocontractionWizard
from .mva import MUSCLES, MvaResult, MvaWizard
from .phase import PhaseWizard

__all__ = ["MUSCLES", "CocontractionWizard", "MvaResult", "MvaWizard", "PhaseWizard", "StepView", "Wizard",
           "WizardDevice", "refusal_text"]
