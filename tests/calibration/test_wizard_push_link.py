"""An accepted calibration on a lossy link: pushed with one request id until answered (applied once, confirmed),
and, when no answer comes at all, reported as not confirmed rather than as a refusal."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from pvitune.dashboard import delivery
from pvitune.dashboard.calibration_runner import WizardLink
from pvitune.link import NoReply
from pvitune.result import Result
from pvitune.wizards.base import Wizard

from ..common import Dashboard, FirstReplyLost


class _NeverAnswers(FirstReplyLost):
    """A link on which no `set_config` reply ever arrives."""

    def command(self, name, payload=None, timeout=None, request_id=None):  # type: ignore[no-untyped-def]
        self.sent.append((name, request_id))
        raise NoReply(f"{name}: no reply (the test's link lost it)")


def test_a_calibration_push_whose_reply_is_lost_is_applied_once_and_confirmed(dashboard: Dashboard):
    client = dashboard.client
    before = client.config()
    lossy = FirstReplyLost(client)
    link = WizardLink(lossy)  # type: ignore[arg-type]  # the client's interface, with the first reply lost
    try:
        mass = before["config"]["body_mass_kg"] + 1.0
        reply = Result.of_reply(link.set_config({"body_mass_kg": mass}, expected_version=before["version"]))
    finally:
        link.close()
    assert reply.ok, reply.message
    assert [n for n, _ in lossy.sent] == ["set_config", "set_config"], lossy.sent
    assert lossy.sent[0][1] and lossy.sent[0][1] == lossy.sent[1][1], "re-sent with one request id"
    assert reply.data.get("duplicate") is True, "the second answer is the device's memory of the first"
    after = client.config()
    assert after["version"] == before["version"] + 1, "applied once, not twice"
    assert after["config"]["body_mass_kg"] == mass


def test_an_unanswered_calibration_push_is_not_confirmed_not_refused(dashboard: Dashboard,
                                                                      monkeypatch: pytest.MonkeyPatch):
    monkeypatch.setattr(delivery, "CONFIG_DEADLINE_S", 1.5)
    client = dashboard.client
    before = client.config()["version"]
    silent = _NeverAnswers(client)
    link = WizardLink(silent)  # type: ignore[arg-type]
    wizard = SimpleNamespace(device=link)  # what `Wizard.push` uses of a wizard
    try:
        outcome = Wizard.push(wizard, {"body_mass_kg": 70.0})  # type: ignore[arg-type]
    finally:
        link.close()
    assert not outcome.ok
    assert outcome.message.startswith("Not confirmed: the device did not answer within 1.5 s"), outcome.message
    assert "refused" not in outcome.message and "check the config version" in outcome.message
    assert len(silent.sent) >= 2 and len({rid for _, rid in silent.sent}) == 1, "retried with one request id"
    assert client.config()["version"] == before, "nothing reached the device"
