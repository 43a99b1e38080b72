"""`pvitune fetch`: copy recordings from a device into a folder as `<id>.parquet`, resumably, each checked against
what the device says it holds (size, SHA-256, sample count)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import TextIO

from ..link.recording_copy import CopyError, Progress, copy_recording, finished_recordings
from ._errors import CommandError
from ._identity import identity_from
from .device import DEFAULT_TLS_ENDPOINT


def register(subparsers: argparse._SubParsersAction) -> None:
    from ..link.keys import DEFAULT_ENDPOINT
    from ..link.messages import MAX_CHUNK

    p = subparsers.add_parser("fetch", help="copy recordings from a device (Parquet), resumable and checked",
                              description=__doc__)
    p.add_argument("ids", nargs="*", metavar="ID", help="recordings to fetch (default: every finished one)")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="DIR", help="folder to write <id>.parquet into")
    p.add_argument("--connect", action="append", metavar="ENDPOINT",
                   help=f"Zenoh endpoint of the device, repeatable (default {DEFAULT_ENDPOINT}; with --keys "
                        f"{DEFAULT_TLS_ENDPOINT})")
    p.add_argument("--device", metavar="ID", help="device id (default: the only device found)")
    p.add_argument("--keys", type=Path, metavar="FOLDER", help="your identity folder (mTLS; needs --name)")
    p.add_argument("--name", metavar="ME", help="your name in the keystore (a clinician's)")
    p.add_argument("--chunk-kb", type=int, default=MAX_CHUNK // 1024, metavar="KB",
                   help=f"bytes per request, in kB (default and at most {MAX_CHUNK // 1024}; less on a slow link)")
    p.add_argument("--wait", type=float, default=15.0, metavar="S", help="how long to wait for the device")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..link import DEFAULT_ENDPOINT, DeviceClient, DiscoveryError, LinkError
    from ..link.messages import MAX_CHUNK, RECORDING_ID

    if not 1 <= args.chunk_kb * 1024 <= MAX_CHUNK:
        raise CommandError(f"--chunk-kb must be 1..{MAX_CHUNK // 1024}, got {args.chunk_kb}")
    bad = [i for i in args.ids if not RECORDING_ID.fullmatch(i)]
    if bad:
        raise CommandError(f"{bad[0]!r} is not a recording id (they look like 20270115-093012-pvic-v7)")
    connect = args.connect or [DEFAULT_TLS_ENDPOINT if args.keys else DEFAULT_ENDPOINT]
    identity = identity_from(args.keys, args.name, ("clinician",),
                             "only a clinician may fetch recordings (patient data)", connect)
    tls = identity.tls if identity else None
    try:
        args.output.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CommandError(f"-o: cannot create {args.output} ({exc.strerror or exc})") from None
    import zenoh

    try:
        client = DeviceClient(connect, args.device, wait=0, tls=tls, discover_timeout=args.wait)
    except DiscoveryError as exc:
        raise CommandError(f"{exc} at {', '.join(connect)}") from None
    except ValueError as exc:  # a malformed --device
        raise CommandError(f"--device: {exc}") from None
    except zenoh.ZError as exc:
        raise CommandError(f"cannot open the Zenoh session ({', '.join(connect)}): {exc}") from None
    with client:
        if not client.wait_connected(args.wait):
            raise CommandError(f"device {client.device_id!r} did not answer at {', '.join(connect)} within "
                               f"{args.wait:g} s")
        try:
            entries = finished_recordings(client, args.ids,
                                          lambda rid: print(f"{rid}: skipped, still being recorded", flush=True))
            for entry in entries:
                print(copy_recording(client, entry, args.output, args.chunk_kb * 1024, _progress(sys.stderr)),
                      flush=True)
        except CopyError as exc:
            raise CommandError(str(exc)) from None
        except LinkError as exc:
            raise CommandError(f"{exc}; run the same command again to resume") from None
    return 0


class Lines(Progress):
    """Plain lines: one when a recording starts and none after (what a log file or a pipe wants)."""

    def __init__(self, out: TextIO) -> None:
        self.out = out
        self.rid, self.start, self.total, self.t0 = "", 0, 0, 0.0

    def begin(self, rid: str, offset: int, total: int) -> None:
        self.rid, self.start, self.total, self.t0 = rid, offset, total, time.monotonic()
        resumed = f", resuming at {offset} bytes" if offset else ""
        print(f"{rid}: fetching {total} bytes{resumed}", file=self.out, flush=True)


class Bar(Lines):
    """A bar redrawn in place on a terminal."""

    WIDTH = 30

    def begin(self, rid: str, offset: int, total: int) -> None:
        self.rid, self.start, self.total, self.t0 = rid, offset, total, time.monotonic()
        self.update(offset)

    def update(self, done: int) -> None:
        share = done / self.total if self.total else 1.0
        filled = int(share * self.WIDTH)
        elapsed = time.monotonic() - self.t0
        rate = (done - self.start) / elapsed / 1e6 if elapsed > 0 else 0.0
        self.out.write(f"\r{self.rid} [{'#' * filled}{'.' * (self.WIDTH - filled)}] {share:4.0%} "
                       f"{done / 1e6:.1f}/{self.total / 1e6:.1f} MB {rate:.2f} MB/s")
        self.out.flush()

    def end(self) -> None:
        self.out.write("\n")
        self.out.flush()


def _progress(out: TextIO) -> Progress:
    return Bar(out) if out.isatty() else Lines(out)
