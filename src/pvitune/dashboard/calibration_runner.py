"""The calibration wizards as the dashboard runs them: one at a time, fed every telemetry sample, settings from the
active profile, and every accepted push recorded in that profile's history. No GUI (the Calibrate panel draws it;
tests drive it directly).

Threads: `observe` runs on the refresh thread (every poll), the actions on viser's callback threads; one lock keeps
the wizard consistent. The `sim` prompts a wizard sends when a step changes (rest, contract, relax) go through one
worker thread, so a slow or absent device never stalls the refresh loop.
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass
from typing import Any

from ..link import LinkError
from ..wizards import CocontractionWizard, MvaWizard, PhaseWizard, StepView, Wizard, refusal_text
from .device_session import DeviceSession, Frame
from .profile_keeper import Outcome, ProfileKeeper

log = logging.getLogger(__name__)

KINDS = ("phase", "mva", "cocontraction")


class WizardLink:
    """The `WizardDevice` a wizard talks to: the session's client, with link failures as refusals and the
    virtual-patient prompts sent in the background (latest wins)."""

    def __init__(self, session: DeviceSession) -> None:
        self._client = session.client
        self._wanted: dict[str, Any] | None = None
        self._wanted_lock = threading.Lock()
        self._wake = threading.Event()
        threading.Thread(target=self._send_prompts, name="dashboard-wizard-sim", daemon=True).start()

    @property
    def last_config(self) -> dict | None:
        return self._client.last_config

    def _call(self, fn, *args, **kwargs) -> dict:
        try:
            return fn(*args, **kwargs)
        except LinkError as exc:
            return {"ok": False, "error": f"{exc}. Is the device running and reachable?"}

    def set_mode(self, mode: str, timeout: float | None = None) -> dict:
        return self._call(self._client.set_mode, mode, timeout=timeout)

    def set_config(self, partial: dict, expected_version: int | None = None, timeout: float | None = None) -> dict:
        return self._call(self._client.set_config, partial, expected_version=expected_version, timeout=timeout)

    def sim(self, activity: str | None = None, intent: float | None = None, speed: str | None = None,
            timeout: float | None = None) -> dict:
        asked = {k: v for k, v in (("activity", activity), ("intent", intent), ("speed", speed)) if v is not None}
        with self._wanted_lock:  # not yet sent: merged, the latest value of each wins
            self._wanted = {**(self._wanted or {}), **asked}
        self._wake.set()
        return {"ok": True, "queued": True}

    def _send_prompts(self) -> None:
        while True:
            self._wake.wait()
            self._wake.clear()
            with self._wanted_lock:
                wanted, self._wanted = self._wanted, None
            if wanted:
                reply = self._call(self._client.command, "sim", wanted)
                if not reply.get("ok"):
                    log.debug("sim prompt not followed (a real patient follows the screen): %s", reply.get("error"))


@dataclass(frozen=True)
class AcceptResult:
    """The device's answer to an accepted calibration, and what the profile made of it."""

    ok: bool
    message: str
    fields: dict[str, str]
    profile: Outcome | None = None


class CalibrationRunner:
    """The three wizards of one dashboard; at most one records at a time."""

    def __init__(self, session: DeviceSession, keeper: ProfileKeeper) -> None:
        self.session = session
        self.keeper = keeper
        self.link = WizardLink(session)
        self._lock = threading.RLock()
        self.wizards: dict[str, Wizard] = {}
        self.results: dict[str, AcceptResult] = {}
        """The last accept of each kind (acknowledgement or refusal), until that wizard starts again."""
        self.revision = 0
        """Bumped by every action (the panel redraws the static parts on it)."""

    # ------------------------------------------------------------------ state
    @property
    def recording(self) -> str | None:
        """The kind of the wizard that is recording now, if any."""
        with self._lock:
            return next((k for k, w in self.wizards.items() if w.recording), None)

    def view(self, kind: str) -> StepView | None:
        with self._lock:
            wizard = self.wizards.get(kind)
            return wizard.view() if wizard is not None else None

    def wizard(self, kind: str) -> Wizard | None:
        return self.wizards.get(kind)

    def _new(self, kind: str) -> Wizard:
        steps = self.keeper.steps
        if kind == "phase":
            return PhaseWizard(self.link, steps.phase)
        if kind == "mva":
            return MvaWizard(self.link, steps.mva)
        if kind == "cocontraction":
            mva = self.wizards.get("mva")
            accepted = mva.result if isinstance(mva, MvaWizard) and mva.step == "done" else None
            return CocontractionWizard(self.link, accepted, steps.cocontraction)
        raise ValueError(f"unknown calibration {kind!r}; known: {', '.join(KINDS)}")

    # ------------------------------------------------------------------ the refresh loop's side
    def observe(self, frame: Frame) -> None:
        with self._lock:
            kind = self.recording
            if kind is None:
                return
            wizard = self.wizards[kind]
            wizard.feed(frame.new_samples)
            wizard.poll()
            if not wizard.recording:
                self.revision += 1

    # ------------------------------------------------------------------ actions (GUI callbacks, tests)
    def start(self, kind: str) -> str | None:
        """Start (or restart) `kind` with the current steps; the reason if it cannot start."""
        with self._lock:
            busy = self.recording
            if busy is not None and busy != kind:
                return f"the {self.wizards[busy].title} is still recording: finish or cancel it first"
            if not self.session.client.connected:
                return "the device is not connected"
            if self._status().get("estopped"):
                return ("the device is emergency-stopped; a calibration does not release it: choose Passive above "
                        "when it is safe, then Start")
            try:
                wizard = self._new(kind)
                wizard.start()
            except (RuntimeError, ValueError) as exc:
                return str(exc)
            self.wizards[kind] = wizard
            self.results.pop(kind, None)
            self.revision += 1
            return None

    def _status(self) -> dict:
        """The device's status now (one round trip), else the last one heard."""
        try:
            return self.session.client.status(timeout=1.0)
        except LinkError:
            return self.session.client.last_status or {}

    def finish(self, kind: str) -> None:
        """Phase only: calibrate on the strides so far (at least the minimum)."""
        with self._lock:
            wizard = self.wizards.get(kind)
            if isinstance(wizard, PhaseWizard):
                wizard.finish()
                self.revision += 1

    def cancel(self, kind: str) -> None:
        with self._lock:
            wizard = self.wizards.get(kind)
            if wizard is not None:
                wizard.cancel()
                self.revision += 1

    def redo_contraction(self, muscle: str, index: int) -> str | None:
        with self._lock:
            wizard = self.wizards.get("mva")
            if not isinstance(wizard, MvaWizard) or wizard.step not in ("review", "failed"):
                return "redo a contraction after the MVA recording has finished"
            if self.recording is not None:
                return "another calibration is recording"
            try:
                wizard.redo_contraction(muscle, index)
            except ValueError as exc:
                return str(exc)
            self.revision += 1
            return None

    def accept(self, kind: str) -> AcceptResult:
        """Push the result (expected_version = the version this dashboard last saw); on acceptance record it in
        the active profile's history and save it."""
        with self._lock:
            wizard = self.wizards.get(kind)
            if wizard is None or not wizard.view().can_accept:
                return AcceptResult(False, "nothing to accept yet", {})
            reply = wizard.accept()
            self.revision += 1
            if reply is None:  # MVA without slopes on the device: kept for the co-contraction step
                result = AcceptResult(True, "MVA kept: the co-contraction step will push it with the slopes.", {})
            elif not reply.get("ok"):
                result = AcceptResult(False, refusal_text(reply).capitalize(), dict(reply.get("fields") or {}))
            else:
                version = int(reply["version"])
                note, info = _history_note(kind, wizard)
                outcome = self.keeper.record_push(wizard.last_partial or {}, self.session.device_id, version, note,
                                                  info)
                result = AcceptResult(True, f"Device applied config v{version}.", {}, outcome)
            self.results[kind] = result
            return result


def _history_note(kind: str, wizard: Wizard) -> tuple[str, dict[str, Any] | None]:
    """The history note and (EMG calibrations) the quality record kept in the profile."""
    view = wizard.view().result
    if kind == "phase":
        return (f"phase calibration: {view.get('strides')} strides, cross-validated error "
                f"{view.get('cv_mean_error_pct', float('nan')):.2f} %, reversal "
                f"{100 * view.get('reversal_fraction', float('nan')):.1f} %"), None
    if kind == "mva" and isinstance(wizard, MvaWizard) and wizard.result is not None:
        r = wizard.result
        return (f"MVA calibration: GAS {r.mva_gas:.4g}, TA {r.mva_ta:.4g}"), {"quality": r.quality()}
    if isinstance(wizard, CocontractionWizard) and wizard.calibration is not None:
        c = wizard.calibration
        quality: dict[str, Any] = dict(wizard.mva_result.quality()) if wizard.mva_result else {}
        quality.update(walk_s=wizard.steps.walk_s, gas_samples=view.get("gas_samples"),
                       ta_samples=view.get("ta_samples"))
        return (f"co-contraction calibration: m_GAS {c.m_gas:.4g}, m_TA {c.m_ta:.4g}, m0 {c.m0:.4g}"
                + (", with this session's MVA" if wizard.mva_result else "")), {"quality": quality}
    return wizard.title, None
