"""`pvitune device`: the controller (a supervisor over a real-time control process and a network process)."""

from __future__ import annotations

import argparse
import json
import logging
import os
import signal
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from ._errors import CommandError
from ._identity import identity_from

if TYPE_CHECKING:
    from ..device.runtime_options import DeviceOptions
    from ..keystore import Identity

DEFAULT_RATE_HZ = 220.0
DEFAULT_TLS_ENDPOINT = "tls/127.0.0.1:7447"


def register(subparsers: argparse._SubParsersAction) -> None:
    from ..device.backends import BACKENDS, DEFAULT_BACKEND
    from ..link.keys import DEFAULT_ENDPOINT

    p = subparsers.add_parser("device", help="run the controller: real-time loop, backend, Zenoh node",
                              description=__doc__)
    p.add_argument("--backend", choices=tuple(BACKENDS), default=DEFAULT_BACKEND,
                   help="; ".join(f"{name}: {spec.description}{' (default)' if name == DEFAULT_BACKEND else ''}"
                                  for name, spec in BACKENDS.items()))
    default_ids = ", ".join(f"{spec.default_id} for the {name} backend" for name, spec in BACKENDS.items())
    p.add_argument("--id", dest="device_id", metavar="ID",
                   help=f"device id [a-z0-9-]{{1,32}}, the key prefix pvitune/<id>/ (default: {default_ids})")
    p.add_argument("--listen", action="append", metavar="ENDPOINT",
                   help=f"Zenoh endpoint to listen on, repeatable (default {DEFAULT_ENDPOINT}; with --keys "
                        f"{DEFAULT_TLS_ENDPOINT}). Off loopback only with --keys (or --insecure-network)")
    p.add_argument("--keys", type=Path, metavar="DIR",
                   help="the device's identity folder (`pvitune keys export KEYSTORE NAME -o DIR`): TLS with "
                        "client certificates and access control by role; needs --name")
    p.add_argument("--name", metavar="NAME", help="the device's name in the keystore; it is also its device id")
    p.add_argument("--insecure-network", action="store_true",
                   help="allow plain TCP off loopback without keys: anyone on the network can drive the "
                        "prosthesis (every status and the dashboard say so)")
    p.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                   help="Zenoh endpoint to connect to, repeatable (retried in the background)")
    p.add_argument("--rate", type=float, default=DEFAULT_RATE_HZ, metavar="HZ",
                   help="control rate, up to 1000 Hz (default 220)")
    p.add_argument("--profile", type=Path, metavar="FILE",
                   help="start with this user's config (a pvitune profile, or a YAML controller config)")
    p.add_argument("--duration", type=float, metavar="S", help="stop cleanly after S seconds")
    p.add_argument("--stats-json", action="store_true", help="print the loop statistics as one JSON object at exit")
    p.add_argument("--seed", type=int, default=0, help="virtual patient seed (sim backend)")
    p.add_argument("--gait", default="typical", metavar="NAME",
                   help="the virtual patient's walk (sim backend): typical (default), or stance-loop (the shank "
                        "rotates 10 deg back in loading response: a stance loop the paper's CPC refuses)")
    p.add_argument("--osl-config", type=Path, metavar="FILE", help="OSL hardware settings YAML (osl backend)")
    p.add_argument("--record-dir", type=Path, metavar="DIR",
                   help="where recordings (cmd/record_start) are written (default $XDG_STATE_HOME/pvitune/recordings, "
                        "else ~/.local/state/pvitune/recordings; created when the first one starts)")
    p.add_argument("--record-max-mb", type=float, default=2048.0, metavar="N",
                   help="size limit of the recordings folder in MB (default 2048): the oldest recordings are "
                        "deleted first, never the one being written nor the newest")
    p.add_argument("--rt-priority", type=int, default=50, metavar="N",
                   help="SCHED_FIFO priority of the control thread, 1-99 (default 50; the other threads run one "
                        "below); 0: normal scheduler. Needs root or CAP_SYS_NICE, else the device warns and runs "
                        "anyway")
    p.add_argument("--cpu", type=int, metavar="N",
                   help="CPU the control process is pinned to (default: the last one); see `pvitune doctor`")
    p.add_argument("--watchdog-ms", type=float, default=500.0, metavar="MS",
                   help="no control tick for this long and the watchdog puts the actuator in its safe state "
                        "(default 500)")
    p.add_argument("--log-level", default="INFO", choices=("DEBUG", "INFO", "WARNING", "ERROR"))
    p.set_defaults(run=run)


def _identity(args: argparse.Namespace) -> Identity | None:
    """The device's identity from --keys/--name, checked before anything opens (CommandError naming the flag)."""
    identity = identity_from(args.keys, args.name, ("device",), "the device runs as a device's identity")
    if identity is None:
        return None
    if identity.roster is None:
        raise CommandError(f"--keys: {args.keys} has no roster.yaml (export the device with `pvitune keys export "
                           f"KEYSTORE {args.name} -o {args.keys}`): without it nobody could be allowed in")
    if args.device_id is not None and args.device_id != args.name:
        raise CommandError(f"--id {args.device_id} differs from --name {args.name}: with keys the device id is NAME")
    return identity


def _check_network(listen: list[str], connect: list[str], identity: Identity | None, insecure: bool) -> None:
    """Refuse a plaintext listener or connection off loopback unless the user said --insecure-network."""
    from ..link.session import check_tls_endpoints, is_loopback_endpoint

    if identity is not None:
        try:
            check_tls_endpoints([*listen, *connect])
        except ValueError as exc:
            raise CommandError(str(exc)) from None
        return
    exposed = [e for e in [*listen, *connect] if not is_loopback_endpoint(e)]
    if exposed and not insecure:
        raise CommandError(f"{exposed[0]} is not on loopback: use --keys DIR --name NAME and a tls/ endpoint (see "
                           "docs/device.md, \"On the clinic's network\"), or --insecure-network to accept an "
                           "unencrypted, unauthenticated link")


def check_gait(gait: str, backend: str = "sim") -> None:
    """`--gait`: a walk of the virtual patient, so only with the sim backend (the simulator is imported only then)."""
    if backend != "sim":
        if gait != "typical":
            raise CommandError(f"--gait {gait}: the virtual patient's walk, only with --backend sim")
        return
    from ..sim.params import GAITS

    if gait not in GAITS:
        raise CommandError(f"--gait: must be one of {', '.join(GAITS)}, got {gait!r}")


def _options(args: argparse.Namespace) -> DeviceOptions:
    from ..device.backends import BACKENDS
    from ..device.rt_loop import MAX_RATE_HZ
    from ..device.runtime_options import DeviceOptions
    from ..link.keys import DEFAULT_ENDPOINT, check_device_id

    identity = _identity(args)
    if identity is not None:
        args.device_id = identity.name
    if args.device_id is None:
        args.device_id = BACKENDS[args.backend].default_id
    try:
        check_device_id(args.device_id)
    except ValueError as exc:
        raise CommandError(str(exc)) from None
    if not 1.0 <= args.rate <= MAX_RATE_HZ:
        raise CommandError(f"--rate must be between 1 and {MAX_RATE_HZ:g} Hz, got {args.rate:g}")
    if not 0 <= args.rt_priority <= 99:
        raise CommandError(f"--rt-priority must be between 0 and 99, got {args.rt_priority}")
    if args.cpu is not None and args.cpu not in os.sched_getaffinity(0):
        raise CommandError(f"--cpu {args.cpu}: not a CPU this process may use "
                           f"({', '.join(map(str, sorted(os.sched_getaffinity(0))))})")
    if not 10.0 <= args.watchdog_ms <= 10000.0:
        raise CommandError(f"--watchdog-ms must be between 10 and 10000, got {args.watchdog_ms:g}")
    if args.duration is not None and not args.duration > 0:
        raise CommandError(f"--duration must be > 0 s, got {args.duration:g}")
    if not args.record_max_mb > 0:
        raise CommandError(f"--record-max-mb must be > 0, got {args.record_max_mb:g}")
    if args.record_dir is not None and args.record_dir.exists() and not args.record_dir.is_dir():
        raise CommandError(f"--record-dir: {args.record_dir} is not a folder")
    check_gait(args.gait, args.backend)
    listen = args.listen or [DEFAULT_TLS_ENDPOINT if identity else DEFAULT_ENDPOINT]
    _check_network(listen, args.connect, identity, args.insecure_network)
    return DeviceOptions(backend=args.backend, device_id=args.device_id, listen=listen, connect=args.connect,
                         rate_hz=args.rate, profile=args.profile, duration_s=args.duration, seed=args.seed,
                         gait=args.gait, osl_config=args.osl_config, rt_priority=args.rt_priority, identity=identity,
                         insecure_network=args.insecure_network, record_dir=args.record_dir,
                         record_max_mb=args.record_max_mb, cpu=args.cpu,
                         watchdog_s=args.watchdog_ms / 1000.0)


def run(args: argparse.Namespace) -> int:
    logging.basicConfig(stream=sys.stderr, level=args.log_level,
                        format="%(asctime)s pvitune device %(levelname)s: %(message)s")
    options = _options(args)
    from ..defaults import default_config_dict
    from ..device.backend import BackendError
    from ..device.profile_loader import ProfileLoadError, load_start
    from ..device.supervisor import NetworkError, Supervisor

    try:
        start = load_start(options.profile) if options.profile else None
    except ProfileLoadError as exc:
        raise CommandError(str(exc)) from None
    config = start.config if start else None
    if start is not None:
        options.on_link_loss, options.profile_id, options.patient = \
            start.on_link_loss, start.profile_id, start.patient
    if options.insecure_network:
        logging.getLogger("pvitune.device").warning(
            "--insecure-network: the link is unencrypted and unauthenticated; anyone on the network can drive "
            "this prosthesis")
    early: list[str] = []
    device: Supervisor | None = None

    def on_signal(signum: int, _frame: object) -> None:
        name = signal.Signals(signum).name
        if device is None:
            early.append(name)  # while starting: stop as soon as it runs
        else:
            device.request_stop(name)

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        device = Supervisor(options, config or default_config_dict(), args.log_level)
    except BackendError as exc:
        message = str(exc)
        raise CommandError(message if message.startswith(f"{options.backend} backend") else
                           f"{options.backend} backend: {message}") from None
    except NetworkError as exc:
        raise CommandError(str(exc)) from None
    finally:
        if device is None:
            for s, handler in previous.items():
                signal.signal(s, handler)
    for name in early:
        device.request_stop(name)
    try:
        stats, fault = device.run(options.duration_s)
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    if args.stats_json:
        print(json.dumps(stats), flush=True)
    if fault is not None:
        print(f"pvitune: {fault}; the actuator was put in its safe state", file=sys.stderr)
        return 1
    return 0
