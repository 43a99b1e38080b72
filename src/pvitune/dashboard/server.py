"""A viser server with safe defaults: loopback bind, own-Origin websockets only, no public share tunnel.

viser 1.1.1 checks no websocket `Origin`, so any page open in the clinician's browser could drive the dashboard (and
through it the prosthesis). viser has no option for it; its websocket server is built by
`websockets.asyncio.server.serve`, which does check an `origins` list. We wrap that function while `ViserServer()`
starts (it binds before the constructor returns) and give it the server's own http origins plus `None` (no Origin
header: a non-browser client, which no web page can impersonate). viser also serves a `ShareUrlRequest` from any
client by opening a public tunnel to share.viser.studio: that handler is removed and the method refuses.

Beyond loopback (a tablet in the clinic), `Gate` adds HTTPS with a certificate from the clinic's keystore and a
one-time login: the printed URL carries a random token; the first request with it gets a session cookie
(HttpOnly, Secure, SameSite=Strict) and a redirect, and every later request (page, assets, the websocket) needs that
cookie, else HTTP 403. Someone on the Wi-Fi who does not have the printed link gets nothing but the 403.
"""

from __future__ import annotations

import contextlib
import functools
import hmac
import http
import ipaddress
import logging
import secrets
import socket
import ssl
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from http.cookies import CookieError, SimpleCookie
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, urlsplit

import viser
import websockets.asyncio.server as ws_server
from typing_extensions import override
from viser import _messages

log = logging.getLogger(__name__)

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8080
_LOOPBACK_NAMES = ("127.0.0.1", "localhost", "[::1]")
_patch_lock = threading.Lock()


SESSION_COOKIE = "pvitune_session"


@dataclass
class Gate:
    """HTTPS and the one-time login in front of viser's HTTP and websocket handling."""

    certificate: Path
    key: Path
    login_token: str = field(default_factory=lambda: secrets.token_urlsafe(24))
    """In the printed URL; good for one login (the first browser to use it)."""
    _sessions: set[str] = field(default_factory=set)
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def ssl_context(self) -> ssl.SSLContext:
        context = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
        context.minimum_version = ssl.TLSVersion.TLSv1_2
        # No TLS 1.3 session tickets: with them, about one websocket opening in 200 stalled (the server never read
        # the upgrade request that followed the handshake, and closed the connection at its 10 s open timeout:
        # a dashboard that hangs before it connects); none in 1600 without. Resumption is all they would buy.
        context.num_tickets = 0
        context.load_cert_chain(str(self.certificate), str(self.key))
        return context

    def _has_session(self, header: str | None) -> bool:
        if not header:
            return False
        try:
            cookie = SimpleCookie(header)
        except CookieError:
            return False
        morsel = cookie.get(SESSION_COOKIE)
        with self._lock:
            return morsel is not None and any(hmac.compare_digest(morsel.value, s) for s in self._sessions)

    def _log_in(self, query: str) -> str | None:
        """A new session id if `query` carries the (still unused) login token."""
        offered = parse_qs(query).get("login", [""])[0]
        with self._lock:
            if not self.login_token or not hmac.compare_digest(offered, self.login_token):
                return None
            self.login_token = ""  # one time only
            session = secrets.token_urlsafe(32)
            self._sessions.add(session)
            return session

    def wrap(self, inner: Callable[..., Any] | None) -> Callable[..., Any]:
        """A websockets `process_request` that lets only logged-in browsers reach `inner` (viser's)."""

        def process_request(connection: Any, request: Any) -> Any:
            if self._has_session(request.headers.get("Cookie")):
                return inner(connection, request) if inner is not None else None
            session = self._log_in(urlsplit(request.path).query)
            if session is not None:
                response = connection.respond(http.HTTPStatus.SEE_OTHER, "logged in\n")
                response.headers["Location"] = "/"
                response.headers["Set-Cookie"] = (f"{SESSION_COOKIE}={session}; Path=/; Secure; HttpOnly; "
                                                  "SameSite=Strict")
                return response
            log.warning("refused a request without the dashboard's login (%s)", request.path.split("?")[0])
            return connection.respond(http.HTTPStatus.FORBIDDEN,
                                      "pvitune dashboard: open the login link printed where it was started.\n")

        return process_request


def own_origins(host: str, port: int, scheme: str = "http") -> list[str | None]:
    """The `Origin` values a browser sends for pages this server itself served, plus None (non-browser clients)."""
    names: list[str] = []
    if host in ("", "0.0.0.0", "::"):
        names += _LOOPBACK_NAMES
        hostname = socket.gethostname()
        names += [hostname, socket.getfqdn()]
        with contextlib.suppress(OSError):
            names += [_url_host(str(info[4][0])) for info in socket.getaddrinfo(hostname, None)]
    elif host == "localhost" or _is_loopback(host):
        names += _LOOPBACK_NAMES
        names.append(_url_host(host))
    else:
        names.append(_url_host(host))
    origins: list[str | None] = list(dict.fromkeys(f"{scheme}://{name}:{port}" for name in names))
    origins.append(None)
    return origins


def _is_loopback(host: str) -> bool:
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def _url_host(host: str) -> str:
    """An IPv6 literal goes in brackets in a URL."""
    return f"[{host}]" if ":" in host and not host.startswith("[") else host


def free_port(host: str = DEFAULT_HOST) -> int:
    """A currently free TCP port on `host` (the OS picks it)."""
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host.strip("[]"), 0))
        return int(s.getsockname()[1])


@contextlib.contextmanager
def _origin_checked_serve(gate: Gate | None = None) -> Iterator[None]:
    """While active, every `websockets.asyncio.server.serve(handler, host, port, ...)` call accepts only the own
    origins of the (host, port) it is asked to bind (and, with a `gate`, serves TLS to logged-in browsers only).
    Port attempts made by viser when a port is busy each get their own list, so the list always matches the port
    finally bound."""
    original = ws_server.serve

    @functools.wraps(original)
    def serve(handler: Any, host: str, port: int, *args: Any, **kwargs: Any) -> Any:
        kwargs["origins"] = own_origins(host, port, "https" if gate else "http")
        if gate is not None:
            kwargs["ssl"] = gate.ssl_context()
            kwargs["process_request"] = gate.wrap(kwargs.get("process_request"))
        return original(handler, host, port, *args, **kwargs)

    with _patch_lock:
        # `serve` is a class in websockets; a function that returns one stands in for it while viser starts.
        ws_server.serve = serve  # type: ignore[misc,assignment]
        try:
            yield
        finally:
            ws_server.serve = original  # type: ignore[misc]


class SecureViserServer(viser.ViserServer):
    """`viser.ViserServer` that never opens a share tunnel."""

    @override
    def request_share_url(self, verbose: bool = True) -> str | None:
        log.warning("share-tunnel request refused: the dashboard is never published to the internet")
        return None


def _refuse_share_request(client_id: int, message: Any) -> None:
    log.warning("client %s asked for a public share tunnel: refused", client_id)


def secure_viser_server(host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, label: str | None = None,
                        gate: Gate | None = None) -> SecureViserServer:
    """Start a viser server bound to `host` that refuses foreign-Origin websockets and share tunnels (and, with
    `gate`, serves HTTPS to browsers that opened its login URL only).

    Port 0 picks a free port. viser moves to the next port when the one asked for is busy: read the real one with
    `server.get_port()`.
    """
    if port == 0:
        port = free_port(host)
    with _origin_checked_serve(gate):
        server = SecureViserServer(host=host, port=port, label=label, verbose=False)
    websock = server._websock_server  # viser has no public API to replace an incoming-message handler
    websock.unregister_handler(_messages.ShareUrlRequest)
    websock.register_handler(_messages.ShareUrlRequest, _refuse_share_request)
    server.gui.configure_theme(show_share_button=False)
    return server
