"""What every calibration wizard shares: the device protocol, the view the UI shows, and the push on accept."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol


NATURAL_WALK_INTENT = 0.3
"""Volitional intent the virtual patient walks with when walking naturally (the `sim` command's scale)."""


class WizardDevice(Protocol):
    """The part of `DeviceClient` a wizard needs."""

    last_config: dict | None

    def set_mode(self, mode: str, timeout: float | None = None) -> dict: ...

    def sim(self, activity: str | None = None, intent: float | None = None, speed: str | None = None,
            timeout: float | None = None) -> dict: ...

    def set_config(self, partial: dict, expected_version: int | None = None, timeout: float | None = None) -> dict: ...


@dataclass
class StepView:
    """Everything the UI shows of a wizard at one moment."""

    title: str
    step: str
    """Machine-readable step: idle, walking, rest, relax, contract, review, failed, done."""
    instruction: str
    """The sentence for the clinician (and patient) right now."""
    progress: float = 0.0
    """0..1 of the whole wizard."""
    progress_text: str = ""
    """E.g. "strides 7 / 15" or "plantarflexion 2 of 5 - contract! 2 s"."""
    result: dict[str, Any] = field(default_factory=dict)
    """Quality figures once computed."""
    error: str | None = None
    can_accept: bool = False
    can_redo: bool = False


class Wizard:
    """Base: device handle, sample buffer of the current step, accept → push with expected_version."""

    title = "calibration"

    def __init__(self, device: WizardDevice) -> None:
        self.device = device
        self.step = "idle"
        self.error: str | None = None
        self.pushed_version: int | None = None
        self._last_t: float | None = None

    # --- helpers for subclasses ---
    def _prepare(self, activity: str, intent: float = NATURAL_WALK_INTENT) -> None:
        """Passive mode for the patient's safety, and (virtual patient only) ask it to do the activity."""
        reply = self.device.set_mode("passive")
        if not reply.get("ok"):
            raise RuntimeError(f"the device refused passive mode: {reply.get('error')}")
        self.device.sim(activity=activity, intent=intent)  # a real device refuses: the patient follows the prompt

    def _observe_time(self, samples: list[dict]) -> None:
        if samples:
            self._last_t = float(samples[-1]["t"])

    def push(self, partial: dict) -> dict:
        """Send `partial` guarded by the config version the dashboard last saw; record the outcome."""
        version = (self.device.last_config or {}).get("version")
        reply = self.device.set_config(partial, expected_version=version)
        if reply.get("ok"):
            self.pushed_version = int(reply["version"])
            self.step, self.error = "done", None
        else:
            fields = reply.get("fields") or {}
            detail = "; ".join(f"{k}: {v}" for k, v in fields.items())
            self.error = f"the device refused: {reply.get('error')}" + (f" ({detail})" if detail else "")
        return reply
