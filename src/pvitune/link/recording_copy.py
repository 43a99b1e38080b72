"""A recording copied from a device over the link: resumable, and checked against what the device says it holds.

`pvitune fetch` and the dashboard's Session tab both copy this way: `<id>.parquet.part` is written chunk by chunk
(continued from its size if an earlier copy was interrupted), each chunk asked again while the Wi-Fi stalls, then
its size, SHA-256 and sample count compared with the device's listing before it becomes `<id>.parquet`.
"""

from __future__ import annotations

import base64
import hashlib
import os
import time
from collections.abc import Callable
from pathlib import Path

from .client import DeviceClient
from .errors import NoReply
from .messages import RecordingEntryMessage

PART = ".part"
STALL_S = 30.0
"""A chunk is asked again and again (a stalled Wi-Fi link) until this long passes without progress."""
RETRY_S = 0.5


class CopyError(Exception):
    """A recording that could not be listed or copied, in one sentence (the partial copy is kept or removed, as
    the sentence says)."""


class Progress:
    """How far a copy has come; this one shows nothing (`pvitune fetch` prints, the Session tab draws a bar)."""

    def begin(self, rid: str, offset: int, total: int) -> None:
        """A copy of `total` bytes starts, `offset` of them already here."""

    def update(self, done: int) -> None:
        """`done` bytes of the recording are here."""

    def end(self) -> None:
        """The last byte is here (the checks follow)."""


def finished_recordings(client: DeviceClient, ids: list[str],
                        skipped: Callable[[str], None] = lambda rid: None) -> list[RecordingEntryMessage]:
    """The finished recordings asked for (all when none is named; `skipped` hears each one still being recorded);
    CopyError for an unknown or active one named."""
    reply = client.recordings()
    if not reply["ok"]:
        raise CopyError(f"the device refused to list its recordings: {reply.get('error')}")
    listed = {e["id"]: e for e in reply.get("recordings", [])}
    for rid in ids:
        if rid not in listed:
            raise CopyError(f"no recording {rid} on device {client.device_id!r} (it has "
                            f"{', '.join(listed) or 'none'})")
        if listed[rid]["active"]:
            raise CopyError(f"recording {rid} is still being recorded; stop it first")
    if ids:
        return [listed[rid] for rid in dict.fromkeys(ids)]
    for entry in listed.values():
        if entry["active"]:
            skipped(entry["id"])
    return [e for e in listed.values() if not e["active"]]


def _sha256(path: Path) -> str:
    with path.open("rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


def copy_recording(client: DeviceClient, entry: RecordingEntryMessage, folder: Path, chunk: int,
                   progress: Progress) -> str:
    """Copy one recording into `folder/<id>.parquet`; the line that says what was done. CopyError if the device
    refuses a chunk or the copy does not check out (then removed); NoReply if the link stays stalled (the part
    is kept: the next copy resumes it); OSError if the folder cannot be written."""
    import pyarrow.parquet as pq

    rid, total = entry["id"], entry["bytes"]
    final, part = folder / f"{rid}.parquet", folder / f"{rid}.parquet{PART}"
    if final.exists() and final.stat().st_size == total and _sha256(final) == entry["sha256"]:
        return f"{rid}: already here ({final})"
    offset = part.stat().st_size if part.exists() else 0
    if offset > total:
        part.unlink()
        offset = 0
    progress.begin(rid, offset, total)
    with part.open("ab") as f:
        while offset < total:
            data = _chunk(client, rid, offset, min(chunk, total - offset), total)
            f.write(data)
            f.flush()
            offset += len(data)
            progress.update(offset)
        os.fsync(f.fileno())
    progress.end()
    problem = None
    if _sha256(part) != entry["sha256"]:
        problem = "its SHA-256 differs from the device's"
    elif pq.read_metadata(part).num_rows != entry["samples"]:
        problem = f"it does not hold the device's {entry['samples']} samples"
    if problem:
        part.unlink()
        raise CopyError(f"{rid}: the copy was removed, {problem}; run the same command again to fetch it anew")
    part.replace(final)
    return f"{rid}: {entry['samples']} samples, {total} bytes, checked -> {final}"


def _chunk(client: DeviceClient, rid: str, offset: int, size: int, total: int) -> bytes:
    """One chunk, asked again (the same request: reading changes nothing) until STALL_S pass without an answer."""
    deadline = time.monotonic() + STALL_S
    while True:
        try:
            reply = client.recording_chunk(rid, offset, size)
            break
        except NoReply:  # immediate while the session reconnects, after the timeout while the link is stalled
            if time.monotonic() > deadline:
                raise
            time.sleep(RETRY_S)
    if not reply["ok"]:
        raise CopyError(f"{rid}: the device refused bytes {offset}..: {reply.get('error')}")
    data = base64.b64decode(reply.get("data", ""), validate=True)
    if reply.get("offset") != offset or reply.get("bytes") != total or not data:
        raise CopyError(f"{rid}: the device answered another part of the file than asked (offset {offset}, "
                        f"{total} bytes); it may have been deleted and made anew")
    return data
