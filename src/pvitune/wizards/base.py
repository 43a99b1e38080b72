"""What every calibration wizard shares: the device protocol, the view the UI shows, and the push on accept."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol, Self

from ..control.telemetry import Mode
from ..profiles import CalibrationSteps
from ..result import Result
from .vocabulary import FINISHED_STEPS, Activity, Prompt, Step, WizardKind

NATURAL_WALK_INTENT = 0.3
"""Volitional intent the virtual patient walks with when walking naturally (the `sim` command's scale)."""

Sample = Mapping[str, Any]
"""One telemetry sample (the wire's JSON object)."""
DeviceReply = Mapping[str, Any]
"""A device's reply as it came over the wire (`{"ok": ..., "error": ..., "fields": ...}`)."""


class WizardDevice(Protocol):
    """The part of `DeviceClient` a wizard needs."""

    @property
    def last_config(self) -> Mapping[str, Any] | None:
        """The device's config message (`version`, `config`) as last heard."""

    def set_mode(self, mode: Mode, timeout: float | None = None) -> DeviceReply: ...

    def sim(self, activity: str | None = None, intent: float | None = None, speed: str | None = None,
            timeout: float | None = None) -> DeviceReply: ...

    def set_config(self, partial: Mapping[str, Any], expected_version: int | None = None,
                   timeout: float | None = None) -> DeviceReply: ...


@dataclass
class StepView:
    """Everything the UI shows of a wizard at one moment."""

    title: str
    step: Step
    instruction: str
    """The sentence for the clinician (and patient) right now."""
    progress: float = 0.0
    """0..1 of the whole wizard."""
    progress_text: str = ""
    """E.g. "strides 7 / 15" or "plantarflexion (GAS) 2 of 5 - contract! 2 s"."""
    result: dict[str, Any] = field(default_factory=dict)
    """Quality figures once computed."""
    error: str | None = None
    can_accept: bool = False
    can_redo: bool = False
    prompt: Prompt = ""
    """The one word a patient reads from across the room while recording."""
    seconds_left: float | None = None
    """Countdown of the current timed step (None when the step is not timed)."""
    can_finish: bool = False
    """Enough data to compute now (e.g. the minimum strides are in) although recording could go on."""

    @property
    def recording(self) -> bool:
        return self.step not in FINISHED_STEPS


@dataclass(frozen=True)
class HistoryNote:
    """What the profile's history keeps about an accepted calibration."""

    text: str
    emg_info: dict[str, Any] | None = None
    """For EMG calibrations: `emg.info` additions (the quality record)."""


def refusal_text(reply: Result) -> str:
    """The device's refusal as one sentence with its field errors."""
    detail = "; ".join(f"{k}: {v}" for k, v in reply.fields.items())
    return f"the device refused: {reply.message}" + (f" ({detail})" if detail else "")


NO_LOCK: AbstractContextManager[object] = nullcontext()


class Wizard(ABC):
    """One guided calibration: `start`, then `feed` + `poll` with every batch of telemetry until it leaves the
    recording steps, `view` for the screen, `accept` to push the result (`cancel` any time)."""

    kind: ClassVar[WizardKind]
    title: ClassVar[str]

    def __init__(self, device: WizardDevice) -> None:
        self.device = device
        self.step: Step = "idle"
        self.error: str | None = None
        self.pushed_version: int | None = None
        self.last_partial: dict[str, Any] | None = None
        """The partial config of the last accepted push (what the dashboard records in the profile)."""
        self._last_t: float | None = None

    @property
    def recording(self) -> bool:
        return self.step not in FINISHED_STEPS

    # --- what every wizard does ---
    @classmethod
    @abstractmethod
    def create(cls, device: WizardDevice, steps: CalibrationSteps, accepted: Mapping[WizardKind, Wizard]) -> Self:
        """A new run with the profile's `steps`; `accepted`: the wizards of this session whose result was accepted
        (a later calibration may build on an earlier one's result)."""

    @abstractmethod
    def start(self) -> None:
        """Put the device in passive (and prompt the virtual patient) and begin recording; RuntimeError or
        ValueError with the reason if it cannot."""

    @abstractmethod
    def feed(self, samples: Sequence[Sample]) -> None:
        """Telemetry that arrived since the last call, oldest first."""

    @abstractmethod
    def poll(self) -> None:
        """Advance in device time: next prompt, or compute the result when the recording is complete."""

    @abstractmethod
    def view(self) -> StepView: ...

    @abstractmethod
    def accept(self, commit: AbstractContextManager[object] = NO_LOCK) -> Result:
        """Push the result to the device (`push`); RuntimeError if there is nothing to accept."""

    @abstractmethod
    def history_note(self) -> HistoryNote:
        """What the profile's history says about the accepted result."""

    def accept_label(self) -> str:
        """What the Accept button does, in its own words (an MVA without slopes on the device pushes nothing)."""
        return "Accept and push to device"

    def finish(self) -> None:
        """Compute now on what was recorded, where the wizard allows it (`view().can_finish`)."""
        return  # only a wizard with a variable-length recording (phase: strides) can finish early

    def cancel(self) -> None:
        """Stop recording and forget this run (the patient is tired, the electrode fell off...)."""
        self.step, self.error = "idle", None

    # --- helpers for subclasses ---
    def _prepare(self, activity: Activity, intent: float = NATURAL_WALK_INTENT) -> None:
        """Passive mode for the patient's safety, and (virtual patient only) ask it to do the activity."""
        reply = Result.of_reply(self.device.set_mode("passive"))
        if not reply.ok:
            raise RuntimeError(f"the device refused passive mode: {reply.message}")
        self.device.sim(activity=activity, intent=intent)  # a real device refuses: the patient follows the prompt
        self.pushed_version = None

    def _observe_time(self, samples: Sequence[Sample]) -> None:
        if samples:
            self._last_t = float(samples[-1]["t"])

    def _device_config(self) -> Mapping[str, Any]:
        return (self.device.last_config or {}).get("config") or {}

    def push(self, partial: dict[str, Any], commit: AbstractContextManager[object] = NO_LOCK) -> Result:
        """Send `partial` guarded by the config version the dashboard last saw; record the outcome.

        The device is asked outside `commit`; the outcome is recorded inside it, so a caller that holds the same
        lock around `view()` sees the wizard before or after the push, never half-way (and never waits for the
        device)."""
        version = (self.device.last_config or {}).get("version")
        reply = Result.of_reply(self.device.set_config(partial, expected_version=version))
        with commit:
            if reply.ok:
                self.pushed_version = int(reply.data["version"])
                self.last_partial = partial
                self.step, self.error = "done", None
                return Result(True, f"Device applied config v{self.pushed_version}.", data=reply.data)
            # unconfirmed: no answer at all (the device may have applied it), not a refusal
            unconfirmed = bool(reply.data.get("unconfirmed"))
            self.error = reply.message if unconfirmed else refusal_text(reply)
            return Result(False, self.error if unconfirmed else self.error.capitalize(), reply.fields, reply.data)
