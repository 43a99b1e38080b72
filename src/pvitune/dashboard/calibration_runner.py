"""The calibration wizards as the dashboard runs them: one at a time, fed every telemetry sample, settings from the
active profile, and every accepted push recorded in that profile's history. No GUI (the Calibrate panel draws it;
tests drive it directly).

Threads: `observe` runs on the refresh thread (every poll), the actions on viser's callback threads, one action at
a time. The state lock, which the refresh thread takes to feed and draw the wizards, is never held while the device
or the disk is asked anything: an action reads under it, talks to the device outside it, and commits under it (as
`DeviceSession` does), so a slow link delays the action, never the drawing. The `sim` prompts a wizard sends when a
step changes (rest, contract, relax) are queued to a `LatestSender` and sent from its thread.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from ..control.telemetry import Mode
from ..link import ConfigMessage, DeviceClient, LinkError
from ..result import Result
from ..wizards import Muscle, MvaWizard, PhaseWizard, StepView, Wizard, WizardKind
from .delivery import deliver_config, not_confirmed
from .device_session import DeviceSession, Frame
from .latest_sender import LatestSender
from .profile_keeper import ProfileKeeper

log = logging.getLogger(__name__)

STATUS_TIMEOUT_S = 1.0
"""How long a Start waits for the device's status (is it emergency-stopped?) before using the last one heard."""


class WizardLink:
    """The `WizardDevice` a wizard talks to: the session's client, with link failures as refusals and the
    virtual-patient prompts sent in the background (latest wins, field by field)."""

    def __init__(self, client: DeviceClient) -> None:
        self._client = client
        self._prompts = LatestSender(self._send_prompt, "dashboard-wizard-sim")

    @property
    def last_config(self) -> ConfigMessage | None:
        return self._client.last_config

    def set_mode(self, mode: Mode, timeout: float | None = None) -> Mapping[str, Any]:
        return _answer(lambda: self._client.set_mode(mode, timeout=timeout))

    def set_config(self, partial: Mapping[str, Any], expected_version: int | None = None,
                   timeout: float | None = None) -> Mapping[str, Any]:
        """One request id, re-sent until the device answers (`deliver_config`): a reply lost on the Wi-Fi is
        neither applied twice nor shown as a refusal; unanswered, the reply says it is not confirmed."""
        reply = deliver_config(self._client, partial, expected_version, timeout).reply
        if reply is None:
            return {"ok": False, "unconfirmed": True, "error": not_confirmed("the calibration", "accepting")}
        return reply.data or {"ok": reply.ok, "error": reply.message}  # data: the device's reply as it came

    def sim(self, activity: str | None = None, intent: float | None = None, speed: str | None = None,
            timeout: float | None = None) -> Mapping[str, Any]:
        """Queued, not sent: returns at once (the wizard does not wait for a prompt)."""
        self._prompts.put({k: v for k, v in (("activity", activity), ("intent", intent), ("speed", speed))
                           if v is not None})
        return {"ok": True, "queued": True}

    def flush(self, timeout: float) -> bool:
        """Wait until the queued prompts have been answered by the device (False after `timeout` seconds)."""
        return self._prompts.flush(timeout)

    def close(self) -> None:
        self._prompts.close()

    def _send_prompt(self, fields: dict[str, Any]) -> None:
        reply = Result.of_reply(_answer(lambda: self._client.command("sim", fields)))
        if not reply.ok:
            log.debug("sim prompt not followed (a real patient follows the screen): %s", reply.message)


def _answer(ask: Callable[[], Mapping[str, Any]]) -> Mapping[str, Any]:
    """The device's reply, or a refusal that says why there was none."""
    try:
        return ask()
    except LinkError as exc:
        return {"ok": False, "error": f"{exc}. Is the device running and reachable?"}


class CalibrationRunner:
    """The wizards of one dashboard (`kinds`, in the order a new patient goes through them); at most one records
    at a time."""

    def __init__(self, session: DeviceSession, keeper: ProfileKeeper, kinds: Sequence[type[Wizard]]) -> None:
        self.session = session
        self.keeper = keeper
        self.link = WizardLink(session.client)
        self.kinds: dict[WizardKind, type[Wizard]] = {w.kind: w for w in kinds}
        self._lock = threading.Lock()
        """The state below; the refresh thread takes it. Never held across device or disk I/O."""
        self._acting = threading.Lock()
        """One action at a time (never taken by the refresh thread)."""
        self.wizards: dict[WizardKind, Wizard] = {}
        self.pushes: dict[WizardKind, Result] = {}
        """The device's answer to the last accept of each kind (acknowledgement or refusal), until that wizard
        starts again."""
        self.records: dict[WizardKind, Result] = {}
        """What the profile made of the last accepted push of each kind (kept and saved, or why not)."""
        self.revision = 0
        """Bumped by every action (the panel redraws the static parts on it)."""

    # ------------------------------------------------------------------ state
    @property
    def recording(self) -> WizardKind | None:
        """The kind of the wizard that is recording now, if any."""
        with self._lock:
            wizard = self._recording()
            return wizard.kind if wizard is not None else None

    def _recording(self) -> Wizard | None:
        return next((w for w in self.wizards.values() if w.recording), None)

    def view(self, kind: WizardKind) -> StepView | None:
        with self._lock:
            wizard = self.wizards.get(kind)
            return wizard.view() if wizard is not None else None

    def wizard(self, kind: WizardKind) -> Wizard | None:
        return self.wizards.get(kind)

    # ------------------------------------------------------------------ the refresh loop's side
    def observe(self, frame: Frame) -> None:
        with self._lock:
            wizard = self._recording()
            if wizard is None:
                return
            wizard.feed(frame.new_samples)
            wizard.poll()
            if not wizard.recording:
                self.revision += 1

    # ------------------------------------------------------------------ actions (GUI callbacks, tests)
    def start(self, kind: WizardKind) -> Result:
        """Start (or restart) `kind` with the current steps; a refusal says why it cannot start."""
        with self._acting:
            with self._lock:
                busy = self._recording()
                accepted = {k: w for k, w in self.wizards.items() if w.step == "done"}
            if busy is not None and busy.kind != kind:
                return Result.refused(f"the {busy.title} is still recording: finish or cancel it first")
            if kind not in self.kinds:
                return Result.refused(f"unknown calibration {kind!r}; known: {', '.join(self.kinds)}")
            if not self.session.client.connected:
                return Result.refused("the device is not connected")
            if self._status().get("estopped"):
                return Result.refused("the device is emergency-stopped; a calibration does not release it: choose "
                                      "Passive above when it is safe, then Start")
            try:
                wizard = self.kinds[kind].create(self.link, self.keeper.steps, accepted)
                wizard.start()  # asks the device for passive mode: not yet visible to the refresh thread
            except (RuntimeError, ValueError) as exc:
                return Result.refused(str(exc))
            with self._lock:
                self.wizards[kind] = wizard
                self.pushes.pop(kind, None)
                self.records.pop(kind, None)
                self.revision += 1
            return Result(True, f"{wizard.title} started.")

    def _status(self) -> Mapping[str, Any]:
        """The device's status now (one round trip), else the last one heard."""
        try:
            return self.session.client.status(timeout=STATUS_TIMEOUT_S)
        except LinkError:
            return self.session.client.last_status or {}

    def finish(self, kind: WizardKind) -> Result:
        """Calibrate on what was recorded so far, where the wizard allows it (phase: at least the minimum strides)."""
        return self._change(kind, lambda wizard: wizard.finish())

    def cancel(self, kind: WizardKind) -> Result:
        return self._change(kind, lambda wizard: wizard.cancel())

    def _change(self, kind: WizardKind, change: Callable[[Wizard], None]) -> Result:
        """An action that only changes the wizard (no I/O): done under the state lock."""
        with self._acting, self._lock:
            wizard = self.wizards.get(kind)
            if wizard is None:
                return Result.refused(f"the {kind} calibration has not been started")
            change(wizard)
            self.revision += 1
            return Result(True, wizard.view().instruction)

    def redo_contraction(self, muscle: Muscle, index: int) -> Result:
        with self._acting, self._lock:
            wizard = self.wizards.get("mva")
            if not isinstance(wizard, MvaWizard) or wizard.step not in ("review", "failed"):
                return Result.refused("redo a contraction after the MVA recording has finished")
            if self._recording() is not None:
                return Result.refused("another calibration is recording")
            try:
                wizard.redo_contraction(muscle, index)  # its prompts are queued, not sent: no I/O here
            except ValueError as exc:
                return Result.refused(str(exc))
            self.revision += 1
            return Result(True, f"Redoing {muscle} {index + 1}.")

    def use_fallback(self, kind: WizardKind) -> Result:
        """The clinician's explicit choice of heel-strike timing after a refused phase portrait (never automatic)."""
        with self._acting, self._lock:
            wizard = self.wizards.get(kind)
            if not isinstance(wizard, PhaseWizard) or wizard.fallback_offer is None:
                return Result.refused("heel-strike timing is offered only after a refused phase portrait")
            wizard.use_fallback()
            self.revision += 1
            return Result(True, wizard.view().instruction)

    def accept(self, kind: WizardKind) -> Result:
        """Push the result (expected_version = the version this dashboard last saw); on acceptance record it in
        the active profile's history and save it (`records[kind]` says how that went)."""
        with self._acting:
            with self._lock:
                wizard = self.wizards.get(kind)
                if wizard is None or not wizard.view().can_accept:
                    return Result.refused("nothing to accept yet")
            result = wizard.accept(commit=self._lock)  # the device is asked outside the lock
            record: Result | None = None
            if result.ok and "version" in result.data:  # pushed (an MVA without slopes on the device is only kept)
                note = wizard.history_note()
                record = self.keeper.record_push(wizard.last_partial or {}, self.session.device_id,
                                                 int(result.data["version"]), note.text, note.emg_info)
            with self._lock:
                self.pushes[kind] = result
                if record is not None:
                    self.records[kind] = record
                else:
                    self.records.pop(kind, None)
                self.revision += 1
            return result

    def close(self) -> None:
        """Stop the prompt sender (the wizards themselves hold no thread)."""
        self.link.close()
