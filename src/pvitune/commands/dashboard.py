"""`pvitune dashboard`: the clinician's web dashboard for one device (viser, in the browser)."""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import threading
from pathlib import Path
from typing import TYPE_CHECKING

from ._errors import CommandError
from ._identity import identity_from

if TYPE_CHECKING:
    from ..dashboard.app import DashboardApp
    from ..dashboard.profile_keeper import ProfileKeeper
    from ..dashboard.server import Gate
    from ..keystore import Identity

READY_PREFIX = "pvitune dashboard: open "
"""First line on stdout once serving (`pvitune demo` reads the URL from it)."""


def register(subparsers: argparse._SubParsersAction) -> None:
    from ..link.keys import DEFAULT_ENDPOINT

    p = subparsers.add_parser("dashboard", help="the clinician's web dashboard: watch and tune a device",
                              description=__doc__)
    p.add_argument("--connect", action="append", metavar="ENDPOINT",
                   help=f"Zenoh endpoint of the device, repeatable (default {DEFAULT_ENDPOINT})")
    p.add_argument("--device", metavar="ID", help="device id (default: the only device found, else 'ankle')")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to serve the dashboard on (default 127.0.0.1: this computer only)")
    p.add_argument("--port", type=int, default=8080, help="HTTP port (default 8080; the next free one if busy)")
    p.add_argument("--log-level", default="WARNING", choices=("DEBUG", "INFO", "WARNING", "ERROR"))
    p.add_argument("--profiles", type=Path, default=Path("profiles"), metavar="DIR",
                   help="folder of patient profiles (default: profiles/ in the current directory)")
    p.add_argument("--profile", metavar="ID", help="open this patient's profile (DIR/ID.yaml) at start")
    p.add_argument("--keys", type=Path, metavar="FOLDER",
                   help="this dashboard's identity folder (`pvitune keys export KEYSTORE ME -o FOLDER`): connects "
                        "over mTLS (tls/ endpoints) as ME; needs --name")
    p.add_argument("--name", metavar="ME", help="this dashboard's name in the keystore (a clinician or a viewer)")
    p.add_argument("--trials", type=Path, default=None, metavar="DIR",
                   help="where the Session tab copies the trials it records (default: $XDG_STATE_HOME/pvitune/"
                        "dashboard-trials, else ~/.local/state/pvitune/dashboard-trials)")
    p.add_argument("--replay", type=Path, metavar="FILE",
                   help="play a recording (.parquet, .csv, .mcap) through the live panels instead of watching a "
                        "device: pause, speed and scrub; no device, no commands")
    p.add_argument("--https", action="store_true",
                   help="serve over HTTPS with a one-time login URL even on loopback (always so for a --host off "
                        "loopback; needs --keys: the certificate comes from the keystore)")
    p.set_defaults(run=run)


def _identity(args: argparse.Namespace, connect: list[str]) -> Identity | None:
    """The dashboard's identity from --keys/--name (a clinician's or a viewer's), checked before any socket."""
    return identity_from(args.keys, args.name, ("clinician", "viewer"),
                         "a dashboard runs as a clinician or a viewer", connect)


def _gate(args: argparse.Namespace, identity: Identity | None) -> Gate | None:
    """HTTPS and the one-time login, required to serve beyond this computer."""
    from ..dashboard.server import Gate
    from ..link.session import is_loopback_endpoint

    beyond = not is_loopback_endpoint(f"tcp/{args.host}:{args.port}")
    if not (beyond or args.https):
        return None
    if identity is None:
        raise CommandError(f"--host {args.host} serves the dashboard beyond this computer: that needs HTTPS with "
                           "the keystore's certificate and a login link, so give --keys FOLDER --name ME")
    return Gate(identity.certificate, identity.key)


def _device_id(args: argparse.Namespace, connect: list[str], identity: Identity | None) -> str:
    """The id asked for, else the only device present (looked for briefly), else the default id."""
    from ..link import DEFAULT_DEVICE_ID, AmbiguousDevice, DeviceClient, DiscoveryError, check_device_id

    if args.device is not None:
        try:
            return check_device_id(args.device)
        except ValueError as exc:
            raise CommandError(f"--device: {exc}") from None
    try:
        with DeviceClient(connect, None, wait=0, discover_timeout=1.5,
                          tls=identity.tls if identity else None) as probe:
            return probe.device_id
    except AmbiguousDevice as exc:
        raise CommandError(f"{exc} (with --device ID)") from None
    except DiscoveryError:
        return DEFAULT_DEVICE_ID


def _profile_keeper(args: argparse.Namespace) -> ProfileKeeper:
    """The profile folder (and the profile opened at start) for the Calibrate and Profiles tabs."""
    from ..dashboard.profile_keeper import ProfileKeeper

    if args.profiles.exists() and not args.profiles.is_dir():
        raise CommandError(f"--profiles: {args.profiles} is not a folder")
    try:
        return ProfileKeeper(args.profiles, args.profile)
    except ValueError as exc:
        raise CommandError(f"--profile: {exc}") from None


def trials_folder(args: argparse.Namespace) -> Path:
    """--trials, else a per-user state folder (the device's recordings folder's sibling)."""
    if args.trials is not None:
        return Path(args.trials)
    state = os.environ.get("XDG_STATE_HOME") or str(Path.home() / ".local" / "state")
    return Path(state) / "pvitune" / "dashboard-trials"


def _serve(app: DashboardApp, what: str) -> int:
    """Print the URL, then serve until SIGINT or SIGTERM."""
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    print(f"{READY_PREFIX}{app.login_url}  ({what})", flush=True)
    if app.gate is not None:
        print("pvitune dashboard: the link above logs in one browser, once; keep it to yourself", flush=True)
    try:
        while not stop.wait(0.5):
            pass
    finally:
        app.close()
    return 0


def _replay(args: argparse.Namespace) -> int:
    """`--replay FILE`: the recording plays through the live panels; no device, no Zenoh."""
    from ..dashboard.app import DashboardApp
    from ..dashboard.panels.replay_controls import ReplayControls
    from ..dashboard.replay import ReplaySession
    from ..recording import RecordingError

    if args.connect or args.device or args.keys or args.name or args.https or args.profile:
        raise CommandError("--replay plays a file without a device: --connect, --device, --keys, --name, --https "
                           "and --profile do not apply")
    if args.host != "127.0.0.1":
        raise CommandError("--replay serves on this computer only (no --host)")
    try:
        session = ReplaySession.open(args.replay)
    except RecordingError as exc:
        raise CommandError(f"--replay: {exc}") from None
    try:
        app = DashboardApp(session, args.host, args.port, extra_panels=(ReplayControls,))
    except OSError as exc:
        session.close()
        raise CommandError(f"cannot serve on {args.host}:{args.port}: {exc}") from None
    return _serve(app, f"replay of {args.replay}, {session.player.duration_s:.0f} s")


def run(args: argparse.Namespace) -> int:
    logging.basicConfig(stream=sys.stderr, level=args.log_level,
                        format="%(asctime)s pvitune dashboard %(levelname)s: %(message)s")
    if not 0 <= args.port <= 65535:
        raise CommandError(f"--port must be 0..65535, got {args.port}")
    if args.replay is not None:
        return _replay(args)
    import zenoh

    from ..dashboard.access import Access
    from ..dashboard.app import DashboardApp
    from ..dashboard.calibration import Calibration
    from ..dashboard.device_session import DeviceSession
    from ..dashboard.trials import SessionTrials, copy_into
    from ..link import DEFAULT_ENDPOINT, DeviceClient

    keeper = _profile_keeper(args)
    connect = args.connect or [DEFAULT_ENDPOINT]
    identity = _identity(args, connect)
    gate = _gate(args, identity)
    access = Access(identity.name, "viewer" if identity.role == "viewer" else "clinician") if identity else Access()
    try:
        device_id = _device_id(args, connect, identity)
        client = DeviceClient(connect, device_id, wait=0.5, tls=identity.tls if identity else None,
                              name=identity.name if identity else f"local-{os.getpid()}")
    except zenoh.ZError as exc:
        raise CommandError(f"cannot open the Zenoh session ({', '.join(connect)}): {exc}") from None
    session = DeviceSession(client)
    calibration = Calibration.build(session, keeper)  # the keeper and the wizard runner, once for both tabs
    trials = SessionTrials(session, copy_into(trials_folder(args) / device_id))
    try:
        app = DashboardApp(session, args.host, args.port, calibration, access=access, gate=gate, trials=trials)
    except OSError as exc:
        trials.close()
        calibration.close()
        session.close()
        raise CommandError(f"cannot serve on {args.host}:{args.port}: {exc}") from None
    return _serve(app, f"device {device_id!r} via {', '.join(connect)}, as {access.who}")
