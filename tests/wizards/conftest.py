"""An in-process device for fast wizard tests: the real controller, virtual patient and command handler, stepped
synchronously (the Zenoh transport is exercised by the end-to-end test)."""

from __future__ import annotations

import json

import pytest

from pvitune.control.controller import Controller
from pvitune.control.telemetry import as_dict
from pvitune.defaults import default_config
from pvitune.device.command_handler import CommandHandler
from pvitune.sim import VirtualPatient

RATE = 220.0


class LocalDevice:
    def __init__(self, seed: int = 3) -> None:
        cfg = default_config(75.0)
        self.controller = Controller(cfg, RATE, "passive")
        self.patient = VirtualPatient(rate_hz=RATE, seed=seed, body_mass_kg=75.0)
        self.handler = CommandHandler(self.controller, _NoSimBackend(), cfg.to_dict(), lambda *_: None)
        self.last_config = {"v": 1, **self.handler.config_message()}

    def _cmd(self, name: str, payload: dict) -> dict:
        reply = self.handler.handle(name, json.dumps({"v": 1, **payload}).encode())
        self.last_config = {"v": 1, **self.handler.config_message()}
        return reply

    def set_mode(self, mode, timeout=None):
        return self._cmd("set_mode", {"mode": mode})

    def set_config(self, partial, expected_version=None, timeout=None):
        body = {"config": partial}
        if expected_version is not None:
            body["expected_version"] = expected_version
        return self._cmd("set_config", body)

    def sim(self, activity=None, intent=None, speed=None, timeout=None):
        self.patient.set_activity(activity, intent, speed)
        return {"v": 1, "ok": True}

    def run(self, seconds: float) -> list[dict]:
        out = []
        for _ in range(int(seconds * RATE)):
            s = self.patient.read()
            tau, rec = self.controller.tick(s, s.t)
            self.patient.write_torque(tau, *self.controller.gains)
            out.append(as_dict(rec))
        return out


class _NoSimBackend:
    name = "local"

    def sim_state(self):
        return None


def drive(device: LocalDevice, wizard, max_seconds: float, until=("review", "failed", "done")) -> None:
    """Feed the wizard 0.05 s of telemetry at a time (as the dashboard does at 20 Hz) until it reaches one of the
    steps `until` (or `until()` is true)."""
    done = until if callable(until) else lambda: wizard.step in until
    t = 0.0
    while not done() and t < max_seconds:
        wizard.feed(device.run(0.05))
        wizard.poll()
        t += 0.05


@pytest.fixture
def device():
    return LocalDevice()


@pytest.fixture(name="drive")
def drive_fixture():
    return drive
