"""The trials of one dashboard session, without the GUI: a named recording started and stopped on the device, each
stopped one copied to this computer in the background and analysed as the paper does, two compared, the visit report.

The device records (every tick, whatever the Wi-Fi does); the dashboard only starts, stops and then copies the file
with a fetcher, by default `copy_into(folder)`: `pvitune fetch`'s copy (`link/recording_copy.py`: resumable, checked
against the device's size, SHA-256 and sample count). Start and stop are `Delivery`s (sent at most once, re-sent
with their request id until the device answers), so a lost reply never starts two recordings. One worker thread
copies and analyses the stopped trials in order; the refresh thread only reads `snapshot()`, whose lock is never
held across I/O.
"""

from __future__ import annotations

import logging
import math
import queue
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

from typing_extensions import override

from ..analysis.metrics import TrialAnalysis, analyse
from ..analysis.visit_report import ReportTrial, render
from ..link import DeviceClient, LinkError
from ..link.messages import MAX_CHUNK, MAX_NAME
from ..link.recording_copy import CopyError, Progress, copy_recording, finished_recordings
from ..recording import RecordingError, config_history, read_recording
from ..reference import ReferenceChoice
from ..result import Result
from .delivery import Delivery
from .device_session import DeviceSession
from .vocabulary import mode_label

log = logging.getLogger(__name__)

Fetcher = Callable[[DeviceClient, str, Callable[[float], None]], Path]
"""Copy the device's finished recording `id` to this computer, calling `progress(fraction)` on the way; the file.
Raises `CopyError` (or a `LinkError`, an `OSError`) with a sentence saying why it could not."""
TrialState = Literal["starting", "recording", "stopping", "fetching", "analysing", "ready", "failed"]
STATE_WORDS: dict[TrialState, str] = {
    "starting": "starting…", "recording": "recording", "stopping": "stopping…",
    "fetching": "copying from the prosthesis", "analysing": "computing the results", "ready": "ready",
    "failed": "no results"}


NOT_RECORDING = "no recording is active"
"""The device's refusal of a record_stop when it records nothing (docs/protocol.md)."""


def copy_into(folder: Path) -> Fetcher:
    """The Session tab's fetcher: each recording copied into `folder` as `pvitune fetch` copies it."""

    class Share(Progress):
        """The fraction copied, to the trial's progress bar."""

        def __init__(self, report: Callable[[float], None]) -> None:
            self._report, self._total = report, 0

        @override
        def begin(self, rid: str, offset: int, total: int) -> None:
            self._total = total
            self.update(offset)

        @override
        def update(self, done: int) -> None:
            self._report(done / self._total if self._total else 1.0)

    def fetch(client: DeviceClient, recording: str, progress: Callable[[float], None]) -> Path:
        folder.mkdir(parents=True, exist_ok=True)
        copy_recording(client, finished_recordings(client, [recording])[0], folder, MAX_CHUNK, Share(progress))
        return folder / f"{recording}.parquet"

    return fetch


@dataclass
class Trial:
    """One trial of this session (a copy: `SessionTrials.snapshot()` hands out copies)."""

    number: int
    name: str
    started: float = field(default_factory=time.time)
    """Wall-clock time of the Start click."""
    state: TrialState = "starting"
    recording: str | None = None
    """The device's id of the recording."""
    samples: int | None = None
    """Ticks the device recorded (its record_stop answer)."""
    progress: float = 0.0
    """Fraction copied while fetching."""
    error: str = ""
    """Why the trial has no results (state failed)."""
    path: Path | None = None
    analysis: TrialAnalysis | None = None
    meta: dict[str, Any] = field(default_factory=dict)
    reference: ReferenceChoice | None = None
    """The patient profile's reference at Start, which the analysis uses; None: the recording's own (the virtual
    patient's band, else the default)."""

    @property
    def label(self) -> str:
        """"2. PVIC v7, Slow" (the dropdowns and the comparison)."""
        return f"{self.number}. {self.name}"

    @property
    def configs(self) -> list[dict[str, Any]]:
        """The configs in force during the trial, oldest first."""
        return [entry["config"] for entry in config_history(self.meta)]


def trial_name(status: Mapping[str, Any] | None, config_version: int | None) -> str:
    """The prefilled name: the mode, the config version and, on the virtual patient, the walking speed
    ("PVIC v7, Slow"; with PVI-HVC also the volitional intent)."""
    s = status or {}
    parts = [mode_label(s.get("mode") or "?") + (f" v{config_version}" if config_version is not None else "")]
    raw = s.get("sim")
    sim: Mapping[str, Any] = raw if isinstance(raw, dict) else {}
    if sim.get("speed"):
        parts.append(str(sim["speed"]))
    if s.get("mode") == "hvc" and isinstance(sim.get("intent"), (int, float)):
        parts.append(f"intent {sim['intent']:.1f}")
    return ", ".join(parts)


def name_problem(name: str) -> str | None:
    """Why `name` cannot name a trial (the device's rule: 1 to MAX_NAME printable characters), or None."""
    if not name.strip():
        return "Give the trial a name."
    if len(name) > MAX_NAME or not name.isprintable():
        return f"A trial name is at most {MAX_NAME} ordinary characters."
    return None


class SessionTrials:
    """The trials of this dashboard session on `session`'s device, fetched with `fetcher`."""

    def __init__(self, session: DeviceSession, fetcher: Fetcher) -> None:
        self._session = session
        self._fetcher = fetcher
        self._lock = threading.Lock()
        self._trials: list[Trial] = []
        self._command: Delivery | None = None
        """The start or stop being delivered (one at a time)."""
        self.message: Result | None = None
        """The last refusal (start or stop) to show; cleared by the next command."""
        self.revision = 0
        """Bumped on every change (the panel redraws when it moves)."""
        self._jobs: queue.SimpleQueue[Trial | None] = queue.SimpleQueue()
        self._worker = threading.Thread(target=self._work, name="dashboard-trials", daemon=True)
        self._worker.start()

    # ---- what the panel reads (refresh thread) ----
    def snapshot(self) -> list[Trial]:
        with self._lock:
            return [replace(t) for t in self._trials]

    @property
    def busy(self) -> bool:
        """A start or stop is waiting for the device's answer."""
        return self._command is not None and self._command.pending

    def active(self) -> Trial | None:
        """The trial being started, recorded or stopped."""
        with self._lock:
            return next((replace(t) for t in self._trials if t.state in ("starting", "recording", "stopping")),
                        None)

    def ready(self) -> list[Trial]:
        return [t for t in self.snapshot() if t.state == "ready"]

    # ---- commands (GUI callbacks) ----
    def start(self, name: str, reference: ReferenceChoice | None = None) -> Result:
        """Start recording trial `name` on the device (the answer arrives later: `snapshot()`); `reference`: what
        to analyse it against (None: the recording's own)."""
        name = name.strip()
        problem = name_problem(name)
        if problem:
            return self._refuse(problem)
        with self._lock:
            if self.busy or any(t.state in ("starting", "recording", "stopping") for t in self._trials):
                return Result.refused("A trial is already being recorded: stop it first.")
            trial = Trial(len(self._trials) + 1, name, reference=reference)
            self._trials.append(trial)
            self.message = None
            self.revision += 1
        self._command = self._session.deliver("record_start", {"name": name},
                                              on_answer=lambda d: self._started(trial, d))
        return Result(True)

    def stop(self) -> Result:
        """Stop the trial being recorded; once the device has closed its file, it is copied and analysed."""
        with self._lock:
            trial = next((t for t in self._trials if t.state == "recording"), None)
            if trial is None or self.busy:
                return Result.refused("No trial is being recorded.")
            trial.state = "stopping"
            self.message = None
            self.revision += 1
        self._command = self._session.deliver("record_stop", {}, on_answer=lambda d: self._stopped(trial, d))
        return Result(True)

    def retry(self, number: int) -> None:
        """Copy and analyse a failed trial again (the copy resumes where it stopped)."""
        with self._lock:
            trial = next((t for t in self._trials if t.number == number and t.state == "failed" and t.recording),
                         None)
            if trial is None:
                return
            trial.state, trial.error = "fetching", ""
            self.revision += 1
        self._jobs.put(trial)

    def _refuse(self, text: str) -> Result:
        result = Result.refused(text)
        with self._lock:
            self.message = result
            self.revision += 1
        return result

    # ---- the device's answers (delivery threads) ----
    def _started(self, trial: Trial, delivery: Delivery) -> None:
        reply = delivery.reply or Result.refused("no answer")
        with self._lock:
            if reply.ok:
                trial.state, trial.recording = "recording", str(reply.data.get("recording"))
            else:
                self._trials.remove(trial)
                self.message = Result.refused(f"The prosthesis did not start recording: {reply.message}",
                                              reply.fields)
            self.revision += 1

    def _stopped(self, trial: Trial, delivery: Delivery) -> None:
        reply = delivery.reply or Result.refused("no answer")
        with self._lock:
            self.revision += 1
            if not reply.ok and reply.fields.get("command") != NOT_RECORDING:
                trial.state = "recording"
                self.message = Result.refused(f"The prosthesis did not stop recording: {reply.message}",
                                              reply.fields)
                return
            # stopped, or no longer recording (the device restarted, someone stopped it): copy what it kept
            trial.recording = str(reply.data.get("recording") or trial.recording)
            trial.samples = reply.data.get("samples")
            trial.state = "fetching"
        self._jobs.put(trial)

    # ---- the worker: copy, then analyse ----
    def _work(self) -> None:
        while (trial := self._jobs.get()) is not None:
            try:
                self._fetch_and_analyse(trial)
            except Exception as exc:  # whatever goes wrong, the trial says so instead of staying "copying"
                log.exception("trial %s", trial.name)
                self._fail(trial, f"Something went wrong: {exc}")

    def _set(self, trial: Trial, **changes: Any) -> None:
        with self._lock:
            for key, value in changes.items():
                setattr(trial, key, value)
            self.revision += 1

    def _fail(self, trial: Trial, error: str) -> None:
        self._set(trial, state="failed", error=error)

    def _fetch_and_analyse(self, trial: Trial) -> None:
        assert trial.recording is not None
        last = [0.0]

        def progress(fraction: float) -> None:
            if fraction - last[0] >= 0.02 or fraction >= 1.0:  # a redraw per 2 %, not per chunk
                last[0] = fraction
                self._set(trial, progress=fraction)

        try:
            path = self._fetcher(self._session.client, trial.recording, progress)
        except (CopyError, LinkError, OSError) as exc:
            self._fail(trial, f"Could not copy the recording from the prosthesis: {exc}. Try again.")
            return
        self._set(trial, state="analysing", path=path, progress=1.0)
        try:
            rec = read_recording(path)
            ref = trial.reference
            analysis = analyse(rec, trial.name, band=ref.band if ref else None, dataset=ref.dataset if ref else None)
        except RecordingError as exc:
            self._fail(trial, f"Could not compute the results: {exc}")
            return
        if not analysis.metrics.strides:
            self._set(trial, meta=rec.meta, analysis=None, state="failed",
                      error="No complete steady strides in this trial: walk a little longer.")
            return
        self._set(trial, meta=rec.meta, analysis=analysis, state="ready")

    # ---- the report ----
    def report_html(self) -> str:
        """The visit report of every trial with results, in order (`pvitune report` of their files)."""
        trials = [ReportTrial(t.analysis, t.meta, t.path.name if t.path else t.name) for t in self.snapshot()
                  if t.state == "ready" and t.analysis is not None]
        if not trials:
            raise ValueError("No trial has results yet.")
        return render(trials)

    def close(self) -> None:
        self._jobs.put(None)
        self._worker.join(timeout=5.0)


def duration_s(trial: Trial) -> float:
    """Seconds the trial walked (from its analysis), NaN before."""
    if trial.analysis is None or trial.analysis.strides.t.size < 2:
        return math.nan
    t = trial.analysis.strides.t
    return float(t[-1] - t[0])
