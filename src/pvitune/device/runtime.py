"""The device's network side: the Zenoh node, the command handler and the recordings, fed by the control process
through shared memory (`shared.Region`).

`pvitune device` runs this in a process of its own under `supervisor.Supervisor`, which also starts the control
process and restarts this one if it dies. A library caller (and some tests) builds `DeviceRuntime(options)` alone:
then it creates the region, starts the control process itself and runs the watchdog on a thread of its own.

A ring reader thread takes every tick's record from the ring and hands it to the publisher (`TelemetryHandoff`)
and to the active recording (`Tap`), as the control thread did before the split; it also keeps what the monitor
needs (the last record, the fault bits seen, the mode changes), all derived from the records themselves.
"""

from __future__ import annotations

import json
import logging
import secrets
import threading
import time
from collections import deque
from dataclasses import asdict
from typing import Any

from .. import __version__
from ..control.config import config_from_dict
from ..control.telemetry import FIELD_INDEX, Fault, Mode, TelemetryRecord
from ..defaults import default_config_dict
from ..keystore.access import access_control
from ..link import keys
from ..link.messages import (
    LoopStats,
    NetworkInfo,
    NetworkSecurity,
    Status,
    TelemetryCounters,
)
from ..link.session import close_session, is_loopback_endpoint, open_session
from .backend import BackendError
from .command_handler import CommandHandler
from .control_host import ControlHost
from .control_link import BackendInfo, ControlLink, PatientLink
from .handoff import Tap, TelemetryHandoff
from .mailbox import MailboxWriter
from .node import DeviceNode, LoopState, ModeChange, ModeKey
from .recording_store import RecordingStore, default_folder
from .recordings import DeviceFacts, Recordings
from .regions import loop_stats, new_region, region_summary
from .ring import RingReader
from .runtime_options import FADE_S, DeviceOptions, make_backend
from .shared import STATE_MAX, Region

__all__ = ["FADE_S", "DeviceOptions", "DeviceRuntime", "make_backend"]

log = logging.getLogger("pvitune.device")

STATUS_WINDOW_S = 10.0
STATS_REFRESH_S = 1.0
SESSION_CLOSE_S = 2.0
KEPT_REQUESTS = 64
"""Replies to this many of the newest request ids survive a restart of the network process (docs/protocol.md)."""
READ_S = 0.002
"""The ring reader looks this often when the ring is empty."""
WATCH_S = 0.01
_MODE, _FAULTS, _VERSION, _REQUESTED = (FIELD_INDEX[k] for k in ("mode", "faults", "config_version",
                                                                 "mode_requested"))
_ESTOP = int(Fault.ESTOP)
# Additions pvitune.link does not declare yet are left out (clients check status against its types).


class DeviceRuntime:
    """The network side of one running device. `start()`, later `request_stop()`, then `shutdown()` returns the
    final loop stats.

    `region`: the supervisor's (the control process runs already; `restart`: a previous network process died,
    so the accepted config, version and mode come from the region's state box). None: this runtime makes the
    region, starts the control process and watches it itself.
    """

    def __init__(self, options: DeviceOptions, config: dict[str, Any] | None = None, region: Region | None = None,
                 instance: str | None = None, started: float | None = None) -> None:
        self.options = options
        keys.check_device_id(options.device_id)
        cfg = config_from_dict(config if config is not None else default_config_dict())
        self.instance = instance or secrets.token_hex(6)
        self.started = started if started is not None else time.monotonic()
        self.host: ControlHost | None = None
        if region is None:
            region = new_region(options)
            self.host = ControlHost(region, options, cfg.to_dict())
            try:
                self.host.wait_running()
            except BackendError:
                region.close()
                raise
        self.region = region
        facts = json.loads(region.facts())
        saved = region.state()
        state = json.loads(saved) if saved else {"version": 1, "config": cfg.to_dict(), "mode": facts["mode"],
                                                 "sim": facts["sim"]}
        self.restarted = saved is not None
        if self.restarted:
            cfg = config_from_dict(state["config"])
        self.mailbox = MailboxWriter(region)
        self.controller = ControlLink(self.mailbox, cfg, state["version"], state["mode"],
                                      lambda: self.control_fault is not None)
        self.backend = (PatientLink(facts["backend"], facts["can_walk"], self.mailbox, state["sim"])
                        if facts["sim"] is not None else BackendInfo(facts["backend"], facts["can_walk"]))
        self._patient = self.backend if isinstance(self.backend, PatientLink) else None
        self.stats = loop_stats(region)
        self._summary: tuple[float, LoopStats] | None = None
        self.handoff = TelemetryHandoff()
        self._delivered = 0
        self._reader = threading.Thread(target=self._read_ring, name="pvitune-ring", daemon=True)
        self._reader_stop = threading.Event()
        self.tap = Tap(lambda: self._delivered, self._reader.is_alive, 1.0 / options.rate_hz)
        """The active recording's hand-off, when there is one."""
        self.ring = RingReader(region)
        self.last_record: TelemetryRecord | None = None
        self._faults_seen = 0
        self._mode_key: ModeKey | None = None
        self._mode_changes: deque[ModeChange] = deque(maxlen=256)
        self._stopping = threading.Event()
        self._said_stopping = False
        self._said_fault = False
        self.error: BaseException | None = None
        try:
            identity = options.identity
            self.session = open_session(
                options.listen, options.connect, options.lease_ms, identity.tls if identity else None,
                access_control(options.device_id, identity.roster) if identity and identity.roster else None)
        except BaseException:
            if self.host is not None:
                self.host.stop("the network side could not start")
            raise
        store = RecordingStore(options.record_dir or default_folder(), int(options.record_max_mb * 1e6))
        device_facts = DeviceFacts(options.device_id, self.backend.name, self.instance, f"pvitune {__version__}",
                                   options.rate_hz, options.profile_id, options.patient)
        self.recordings = Recordings(store, self.tap, device_facts, lambda v: self.commands.config_of(v), self._emit)
        self.commands = CommandHandler(self.controller, self.backend, cfg.to_dict(), self._emit, self.recordings,
                                       self._save_state)
        self.commands.version, self.commands.mode_requested = state["version"], state["mode"]
        self.commands.requests.restore(state.get("requests", []))
        self.node = DeviceNode(self.session, options.device_id, self.handoff, self.commands, self._status,
                               self._take_loop_state, lambda: self.commands.clients_gone(options.on_link_loss),
                               self.recordings.note_event)
        self._watchdog = threading.Thread(target=self._watch, name="pvitune-watchdog", daemon=True)

    # ---- the ring reader ----
    def _read_ring(self) -> None:
        ring, handoff, tap = self.ring, self.handoff, self.tap
        lost = 0
        next_look = 0.0
        while True:
            items = ring.take()
            now = time.monotonic()
            if now >= next_look:
                self._look_at_supervisor()
                next_look = now + 0.05
            if ring.lost != lost:
                sink = tap.sink
                if sink is not None:
                    sink.dropped += ring.lost - lost  # the recording says it is not whole
                lost = ring.lost
            if not items:
                if self._reader_stop.is_set():
                    return
                time.sleep(READ_S)
                continue
            for item in items:
                handoff.put(item)
                sink = tap.sink
                if sink is not None:
                    sink.put(item)
                record = item[1]
                self._faults_seen |= record[_FAULTS]
                mode_key: ModeKey = (record[_MODE], record[_REQUESTED], bool(record[_FAULTS] & _ESTOP))
                if mode_key != self._mode_key:
                    if self._mode_key is not None:
                        self._mode_changes.append((item[0], mode_key, self._mode_key))
                    self._mode_key = mode_key
                self._delivered += 1
            self.last_record = items[-1][1]

    def _look_at_supervisor(self) -> None:
        """The supervisor's stop request and the watchdog's verdict, as events (once each)."""
        stop, reason, fault = self.region.supervisor()
        if stop and not self._said_stopping:
            self._said_stopping = True
            self._stopping.set()
            self._emit("stopping", {"reason": reason})
        if fault and not self._said_fault:
            self._said_fault = True
            self._emit("control_fault", {"reason": fault})

    def _save_state(self) -> None:
        """After every accepted change: what a restarted network process starts from, with the replies to the
        newest request ids (a push retried across a restart is answered, not applied twice); as many of them as
        fit the shared state box, newest kept."""
        sim = self._patient.sim_state() if self._patient is not None else None
        state = {"version": self.commands.version, "config": self.commands.config,
                 "mode": self.commands.mode_requested, "sim": sim}
        requests = self.commands.requests.export(KEPT_REQUESTS)
        while True:
            data = json.dumps({**state, "requests": requests}).encode()
            if len(data) <= STATE_MAX or not requests:
                break
            requests = requests[len(requests) // 2 + 1:]  # drop the older half
        self.region.save_state(data)

    # ---- the watchdog (only when this runtime started the control process) ----
    def _watch(self) -> None:
        host = self.host
        assert host is not None
        while not self._stopping.is_set() and host.fault is None:
            reason = host.check()
            if reason is not None:
                host.fail_safe(reason)
                return
            time.sleep(WATCH_S)

    # ---- node callbacks (other threads) ----
    def _emit(self, kind: str, data: dict[str, Any]) -> None:
        self.node.emit(kind, data)

    def _take_loop_state(self) -> LoopState:
        seen, self._faults_seen = self._faults_seen, 0
        changes: list[ModeChange] = []
        while self._mode_changes:
            changes.append(self._mode_changes.popleft())
        return LoopState(self.last_record, seen, changes)

    def _loop_summary(self) -> LoopStats:
        now = time.monotonic()
        if self._summary is None or now - self._summary[0] >= STATS_REFRESH_S:
            self._summary = (now, region_summary(self.stats, self.region, int(STATUS_WINDOW_S * self.options.rate_hz)))
        return self._summary[1]

    @property
    def control_fault(self) -> str | None:
        """Why the watchdog put the actuator in its safe state (None: it did not)."""
        return self.region.supervisor()[2] or None

    @property
    def _security(self) -> NetworkSecurity:
        if self.options.identity is not None:
            return "mtls"
        endpoints = [*self.options.listen, *self.options.connect]
        return "loopback" if all(is_loopback_endpoint(e) for e in endpoints) else "insecure"

    def _status(self, faults: list[str], fault_mask: int) -> dict[str, Any]:
        record, c = self.last_record, self.controller
        fault = self.control_fault
        mode: Mode = "off" if fault else record[_MODE] if record else c.mode
        status = Status(
            t=time.time(), device_id=self.options.device_id, instance=self.instance, backend=self.backend.name,
            can_walk=self.backend.can_walk, mode=mode,
            mode_requested="off" if fault else self.commands.mode_requested,
            estopped=bool(fault) or (bool(record[_FAULTS] & _ESTOP) if record else False),
            config_version=record[_VERSION] if record else c.version, faults=faults,
            fault_mask=fault_mask, uptime_s=round(time.monotonic() - self.started, 3), rate_hz=self.options.rate_hz,
            loop=self._loop_summary(),
            window_s=round(min(STATUS_WINDOW_S, self.stats.window_s()), 3),
            telemetry=TelemetryCounters(self.node.published, self.handoff.dropped + self.ring.lost),
            sim=self._patient.sim_state() if self._patient is not None else None, software=f"pvitune {__version__}",
            network=NetworkInfo(self._security, self.options.identity.name if self.options.identity else None,
                                self.node.clients, self.options.on_link_loss),
            recording=self.recordings.state(), control_fault=fault)
        return asdict(status)

    # ---- lifecycle ----
    def start(self) -> None:
        self._reader.start()
        self.node.open()
        if not self.restarted:
            self._emit("started", {"instance": self.instance, "backend": self.backend.name,
                                   "mode": self.controller.mode})
        if self.host is not None:
            self._watchdog.start()
        log.info("device %s (%s backend) at %g Hz, listening on %s%s%s", self.options.device_id, self.backend.name,
                 self.options.rate_hz, ", ".join(self.options.listen) or "nothing",
                 f", connecting to {', '.join(self.options.connect)}" if self.options.connect else "",
                 " (network side restarted)" if self.restarted else "")

    def request_stop(self, reason: str) -> None:
        """Begin the fade to zero torque (idempotent; safe from a signal handler's thread)."""
        if not self._stopping.is_set():
            _stop, _reason, fault = self.region.supervisor()
            self.region.set_supervisor(True, reason, fault)
            self._look_at_supervisor()

    @property
    def stopping(self) -> threading.Event:
        return self._stopping

    def shutdown(self) -> LoopStats:
        """Stop the control process (the fade), then the network side; the whole run's loop stats."""
        self.request_stop("shutdown")
        if self.host is not None and not self.host.stop("shutdown") and self.error is None:
            self.error = RuntimeError(self.host.fault or "the control process failed")
        self.close_network()
        self.stats.load(*self.region.tick()[:6])
        return self.stats.summary()

    def close_network(self) -> None:
        """Publish what the ring still holds (the fade's ticks), close the recording, the node, the session."""
        deadline = time.monotonic() + 1.0
        while self.ring.next < self.ring.written() and time.monotonic() < deadline and self._reader.is_alive():
            time.sleep(READ_S)
        self._reader_stop.set()
        self._reader.join(1.0)
        self.recordings.close()  # its last ticks are the fade's
        self.node.stop()
        if not close_session(self.session, SESSION_CLOSE_S):
            log.warning("Zenoh session did not close within %.1f s", SESSION_CLOSE_S)
