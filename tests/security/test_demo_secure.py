"""`pvitune demo --secure`: the whole demo over mTLS with a temporary keystore, as a user runs it."""

from __future__ import annotations

import time
from contextlib import contextmanager
from pathlib import Path

from pvitune.link import keys
from pvitune.link.session import close_session, open_session

from ..common import demo_process, new_page, wait_for


def test_the_secure_demo_connects_over_mtls_and_leaves_no_keys_behind(browser) -> None:  # type: ignore[no-untyped-def]
    before = set(Path("/tmp").glob("pvitune-demo-keys-*"))
    with contextmanager(demo_process)(["--secure"]) as demo:
        assert demo.endpoint.startswith("tls/127.0.0.1:"), demo.output
        assert "device id 'demo', over mTLS as demo-clinician" in demo.output, demo.output
        assert len(set(Path("/tmp").glob("pvitune-demo-keys-*")) - before) == 1
        plain = open_session(connect=[demo.endpoint.replace("tls/", "tcp/")])
        try:  # a peer without the demo's keys sees no device at all
            time.sleep(1.0)
            assert not list(plain.liveliness().get(keys.ALIVE_ANY, timeout=1.0))
        finally:
            close_session(plain)
        page = new_page(browser)
        try:
            page.goto(demo.url)
            page.locator("[data-testid=status-strip][data-connected='1']").wait_for()
        finally:
            page.close()
    wait_for(lambda: set(Path("/tmp").glob("pvitune-demo-keys-*")) == before, 5, "the temporary keystore removed")
