"""The dashboard beyond loopback: HTTPS with the keystore's certificate, and only for the browser that opened the
one-time login URL (its cookie); anything else, the websocket included, gets HTTP 403. Served on 127.0.0.1 here
(`--https` forces the gate on loopback), with a real headless Chromium and a real websocket client."""

from __future__ import annotations

import ssl
import urllib.error
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import pytest
import viser
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from pvitune.dashboard.server import Gate, secure_viser_server
from pvitune.keystore import Identity, Keystore

from ..common import OPEN_TIMEOUT_S, new_page


@pytest.fixture(scope="module")
def gated(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[viser.ViserServer, Gate, Path]]:
    folder = tmp_path_factory.mktemp("keys")
    store = Keystore(folder)
    store.init()
    store.add("laptop", "clinician")
    identity = Identity.load(folder, "laptop")
    gate = Gate(identity.certificate, identity.key)
    server = secure_viser_server("127.0.0.1", 0, gate=gate)
    server.gui.add_markdown("pvitune-gated-page")
    yield server, gate, folder / "ca.pem"
    server.stop()


def _trusting(ca: Path) -> ssl.SSLContext:
    return ssl.create_default_context(cafile=str(ca))


def _get(url: str, ca: Path, cookie: str | None = None) -> tuple[int, dict[str, str]]:
    request = urllib.request.Request(url, headers={"Cookie": cookie} if cookie else {})

    class NoRedirect(urllib.request.HTTPRedirectHandler):
        def redirect_request(self, *args, **kwargs):  # type: ignore[no-untyped-def]
            return None

    opener = urllib.request.build_opener(NoRedirect, urllib.request.HTTPSHandler(context=_trusting(ca)))
    try:
        with opener.open(request, timeout=OPEN_TIMEOUT_S) as response:
            return response.status, dict(response.headers)
    except urllib.error.HTTPError as exc:
        return exc.code, dict(exc.headers)


def _websocket(port: int, ca: Path, cookie: str | None) -> str:
    """'open' or the HTTP status the server refused with (an opening that gets no HTTP answer at all raises)."""
    try:
        with connect(f"wss://127.0.0.1:{port}", ssl=_trusting(ca), origin=f"https://127.0.0.1:{port}",
                     additional_headers={"Cookie": cookie} if cookie else None, open_timeout=OPEN_TIMEOUT_S,
                     subprotocols=[f"viser-v{viser.__version__}"]):  # type: ignore[list-item]
            return "open"
    except InvalidStatus as exc:
        return f"HTTP {exc.response.status_code}"


def test_without_the_login_link_everything_is_refused(gated) -> None:  # type: ignore[no-untyped-def]
    server, gate, ca = gated
    port = server.get_port()
    assert _get(f"https://127.0.0.1:{port}/", ca)[0] == 403
    assert _get(f"https://127.0.0.1:{port}/?login=guess", ca)[0] == 403
    assert _websocket(port, ca, None) == "HTTP 403"
    assert _websocket(port, ca, "pvitune_session=forged") == "HTTP 403"


def test_every_websocket_opening_gets_an_answer(gated) -> None:  # type: ignore[no-untyped-def]
    """With TLS 1.3 session tickets about one opening in 200 stalled: the server never read the upgrade request
    that followed the handshake and closed at its 10 s open timeout (a dashboard hanging before it connects).
    300 openings, each answered: with the tickets back this fails about three times in four."""
    server, _, ca = gated
    port = server.get_port()
    answers = [_websocket(port, ca, "pvitune_session=forged") for _ in range(300)]
    assert answers == ["HTTP 403"] * 300


def test_the_login_link_works_once_and_its_cookie_opens_page_and_websocket(gated) -> None:  # type: ignore[no-untyped-def]
    server, gate, ca = gated
    port = server.get_port()
    token = gate.login_token
    status, headers = _get(f"https://127.0.0.1:{port}/?login={token}", ca)
    assert status == 303 and headers["Location"] == "/"
    cookie = headers["Set-Cookie"].split(";")[0]
    assert "HttpOnly" in headers["Set-Cookie"] and "Secure" in headers["Set-Cookie"]
    assert _get(f"https://127.0.0.1:{port}/", ca, cookie)[0] == 200
    assert _websocket(port, ca, cookie) == "open"
    assert _get(f"https://127.0.0.1:{port}/?login={token}", ca)[0] == 403, "the link is good for one login"


def test_a_browser_that_opens_the_link_gets_the_live_dashboard(tmp_path: Path, browser) -> None:  # type: ignore[no-untyped-def]
    store = Keystore(tmp_path / "keys")
    store.init()
    store.add("laptop", "clinician")
    identity = Identity.load(tmp_path / "keys", "laptop")
    gate = Gate(identity.certificate, identity.key)
    server = secure_viser_server("127.0.0.1", 0, gate=gate)
    server.gui.add_markdown("pvitune-gated-page")
    context = browser.new_context(ignore_https_errors=True)  # the clinic's CA is not in Chromium's store here
    try:
        page = new_page(context)
        port = server.get_port()
        response = page.goto(f"https://127.0.0.1:{port}/")
        assert response is not None and response.status == 403
        page.goto(f"https://127.0.0.1:{port}/?login={gate.login_token}")
        page.get_by_text("pvitune-gated-page").wait_for()  # drawn over the websocket (wss)
        other = new_page(browser.new_context(ignore_https_errors=True))
        assert other.goto(f"https://127.0.0.1:{port}/").status == 403, "another browser has no cookie"
    finally:
        context.close()
        server.stop()
