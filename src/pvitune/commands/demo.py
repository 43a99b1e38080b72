"""`pvitune demo`: the virtual patient and the dashboard on this computer, as two processes talking over Zenoh.

Exactly what a clinic runs, with the simulator instead of the prosthesis: `pvitune device --backend sim` and
`pvitune dashboard`, on loopback only, on a free Zenoh port. Ctrl-C stops both. `--secure`: the same over mTLS,
with a temporary keystore (a device and one clinician), removed when the demo stops.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import webbrowser
from pathlib import Path

from ..data_files import EXAMPLE_PROFILE, data_file
from ._errors import CommandError
from .device import check_gait

DEMO_DEVICE_ID = "demo"
START_TIMEOUT_S = 30.0
STOP_TIMEOUT_S = 5.0


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("demo", help="the virtual patient and the dashboard together, on this computer",
                              description=__doc__)
    p.add_argument("--port", type=int, default=8080, help="dashboard HTTP port (default 8080; next free if busy)")
    p.add_argument("--no-browser", action="store_true", help="do not open a browser")
    p.add_argument("--profile", type=Path, metavar="FILE",
                   help="patient profile for the device (default: the example profile, fully calibrated)")
    p.add_argument("--new-patient", action="store_true",
                   help="start uncalibrated (passive only until the calibrations are done)")
    p.add_argument("--secure", action="store_true",
                   help="run the link over mTLS with a temporary keystore (device 'demo', clinician "
                        "'demo-clinician'), as on the clinic's network")
    p.add_argument("--gait", default="typical", metavar="NAME",
                   help="the virtual patient's walk: typical (default), or stance-loop (the shank rotates 10 deg "
                        "back in loading response: a stance loop the paper's CPC refuses; with --new-patient, to "
                        "see what the phase calibration does with it)")
    p.add_argument("--profiles", type=Path, default=None, metavar="DIR",
                   help="the dashboard's folder of patient profiles (default: $XDG_STATE_HOME/pvitune/demo-profiles, "
                        "else ~/.local/state/pvitune/demo-profiles); the device's patient is copied there and opened")
    p.set_defaults(run=run)


def _die_with_parent() -> None:
    """Linux: the child gets SIGTERM if the demo dies without stopping it (e.g. SIGKILL)."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _pvitune(*args: str) -> list[str]:
    return [sys.executable, "-m", "pvitune", *args]


def _free_port() -> int:
    from ..dashboard.server import free_port

    return free_port("127.0.0.1")


def _stop(processes: list[subprocess.Popen]) -> None:
    """SIGTERM all (both stop cleanly: the device fades the torque out), then wait, then kill what is left."""
    for proc in processes:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + STOP_TIMEOUT_S
    for proc in processes:
        try:
            proc.wait(max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _wait_for_url(dashboard: subprocess.Popen, device: subprocess.Popen) -> str:
    """The URL the dashboard prints once it serves; its further output is passed through."""
    from .dashboard import READY_PREFIX

    found: list[str] = []
    ready = threading.Event()

    def pump() -> None:
        assert dashboard.stdout is not None
        for line in dashboard.stdout:
            if not found and line.startswith(READY_PREFIX):
                found.append(line[len(READY_PREFIX):].split()[0])
                ready.set()
            else:
                sys.stdout.write(line)
                sys.stdout.flush()
        ready.set()

    threading.Thread(target=pump, name="demo-dashboard-output", daemon=True).start()
    deadline = time.monotonic() + START_TIMEOUT_S
    while not ready.wait(0.2):
        if device.poll() is not None:
            raise CommandError(f"the virtual patient's device process exited (status {device.returncode})")
        if time.monotonic() > deadline:
            raise CommandError(f"the dashboard did not start within {START_TIMEOUT_S:g} s")
    if not found:
        raise CommandError(f"the dashboard exited (status {dashboard.wait()})")
    return found[0]


def _open_browser(url: str) -> None:
    """A graphical browser only: without a display, `webbrowser` may start a text browser in this terminal."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        print("pvitune demo: no display here; open the URL in a browser yourself", flush=True)
        return
    webbrowser.open(url)


DEMO_CLINICIAN = "demo-clinician"


def _active_profile(profile: Path, folder: Path) -> str | None:
    """The id the dashboard opens so that the device's patient is the active profile: the profile itself when it is
    in the dashboard's folder, else a copy put there (never over an existing file, which is opened instead)."""
    from ..profiles import ProfileError, load_profile

    try:
        user_id = load_profile(profile).user.id
    except (ProfileError, OSError):
        return None  # a bare controller config: the device runs it, the dashboard has no profile for it
    target = folder / f"{user_id}.yaml"
    if target.resolve() == data_file(EXAMPLE_PROFILE).resolve():
        return None  # the shipped example itself: opening it would save every push into the source tree
    if profile.resolve() != target.resolve() and not target.exists():
        folder.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(profile, target)
        print(f"pvitune demo: copied the patient's profile to {target} (the dashboard saves there)", flush=True)
    return user_id


def demo_profiles_folder() -> Path:
    """The demo's own per-user folder of profiles, so a demo never writes into a source checkout or a clinic's."""
    state = os.environ.get("XDG_STATE_HOME") or str(Path.home() / ".local" / "state")
    return Path(state) / "pvitune" / "demo-profiles"


def _temporary_keystore(folder: Path) -> tuple[Path, Path]:
    """A CA, the demo's device and one clinician in `folder`: (device's identity folder, clinician's)."""
    from ..keystore import Keystore

    store = Keystore(folder / "keystore")
    store.init()
    store.add(DEMO_DEVICE_ID, "device")
    store.add(DEMO_CLINICIAN, "clinician")
    device = store.export(DEMO_DEVICE_ID, folder / "device").folder
    return device, store.export(DEMO_CLINICIAN, folder / "laptop").folder


def run(args: argparse.Namespace) -> int:
    if not 0 <= args.port <= 65535:
        raise CommandError(f"--port must be 0..65535, got {args.port}")
    if args.profile is not None and args.new_patient:
        raise CommandError("--profile and --new-patient contradict each other")
    profile = args.profile or (data_file(EXAMPLE_PROFILE) if not args.new_patient else None)
    if profile is not None and not profile.is_file():
        raise CommandError(f"--profile: {profile} does not exist")
    check_gait(args.gait)
    keys_folder = Path(tempfile.mkdtemp(prefix="pvitune-demo-keys-")) if args.secure else None
    if keys_folder is not None:
        device_keys, laptop_keys = _temporary_keystore(keys_folder)
        endpoint = f"tls/127.0.0.1:{_free_port()}"
        device_identity: tuple[str, ...] = ("--keys", str(device_keys), "--name", DEMO_DEVICE_ID)
        dashboard_identity: tuple[str, ...] = ("--keys", str(laptop_keys), "--name", DEMO_CLINICIAN)
    else:
        endpoint = f"tcp/127.0.0.1:{_free_port()}"
        device_identity, dashboard_identity = ("--id", DEMO_DEVICE_ID), ()
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    device_cmd = _pvitune("device", "--backend", "sim", *device_identity, "--listen", endpoint, "--gait", args.gait,
                          *(("--profile", str(profile)) if profile else ()))
    profiles = args.profiles or demo_profiles_folder()
    opened = _active_profile(profile, profiles) if profile else None
    dashboard_cmd = _pvitune("dashboard", "--connect", endpoint, "--device", DEMO_DEVICE_ID, *dashboard_identity,
                             "--host", "127.0.0.1", "--port", str(args.port), "--profiles", str(profiles),
                             *(("--profile", opened) if opened else ()))
    # Own sessions: a Ctrl-C in the terminal reaches only us, and we stop the children cleanly; should we die
    # without doing so, they are told to stop too.
    preexec = _die_with_parent if sys.platform.startswith("linux") else None
    processes: list[subprocess.Popen] = []
    interrupted = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: interrupted.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        device = subprocess.Popen(device_cmd, env=env, start_new_session=True, preexec_fn=preexec)
        processes.append(device)
        dashboard = subprocess.Popen(dashboard_cmd, env=env, stdout=subprocess.PIPE, text=True, start_new_session=True,
                                     preexec_fn=preexec)
        processes.append(dashboard)
        url = _wait_for_url(dashboard, device)
        who = f"profile {profile.name}" if profile else "a new, uncalibrated patient"
        link = f"over mTLS as {DEMO_CLINICIAN} (clinician)" if keys_folder else "on loopback, no keys"
        print(f"pvitune demo: dashboard at {url}\n  virtual patient ({who}) on {endpoint}, device id "
              f"{DEMO_DEVICE_ID!r}, {link}\n  Ctrl-C stops both.", flush=True)
        if not args.no_browser:
            _open_browser(url)
        while not interrupted.wait(0.3):
            for name, proc in (("device", device), ("dashboard", dashboard)):
                if proc.poll() is not None:
                    print(f"pvitune demo: the {name} process exited (status {proc.returncode}); stopping",
                          file=sys.stderr)
                    return 1
        print("pvitune demo: stopping…", file=sys.stderr, flush=True)
        return 0
    finally:
        _stop(processes)
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if keys_folder is not None:
            shutil.rmtree(keys_folder, ignore_errors=True)
