"""The memory the device's processes share: one anonymous file (memfd), mapped by each, laid out in fixed areas.

Why a memfd and not a named `multiprocessing.shared_memory` segment: it has no name to leak in /dev/shm when a
process is killed with -9, no resource tracker that unlinks it when the first attached process exits (Python 3.11
does), and it is freed when the last process holding it goes. The supervisor creates it and passes the descriptor
to each child (`pass_fds`), also to a network process it restarts.

Areas, each written by one process only (so no two writers ever race on a byte):

- `tick`: the control process's counters, rewritten after every tick in one `pack_into` (the heartbeat).
- `control`: its state and, on failure, why (written a few times per run).
- `supervisor`: the stop request and its reason, and why the watchdog put the actuator in its safe state.
- `facts`: what the control process tells once at start (backend name, can_walk, the virtual patient's state).
- the statistics windows (period and work per tick, float64), which `LoopStatsRecorder` writes in place.
- the telemetry ring (`ring.TelemetryRing`), the command mailbox and its reply (`mailbox.Mailbox`), and the
  network side's state box (the accepted config, for a restarted network process).
"""

from __future__ import annotations

import mmap
import os
import struct
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

MAGIC = 0x70766931  # "pvi1"
_STATIC = struct.Struct("<IIdII")  # magic, layout version, rate_hz, ring slots, stats window
TICK = struct.Struct("<qqqdddq")
"""ticks, overruns, skipped, first_start, last_start (perf_counter = CLOCK_MONOTONIC), max period error (s),
records written to the ring."""
CONTROL = struct.Struct("<iq256s")
"""state, pid, error text (UTF-8, NUL padded)."""
SUPERVISOR = struct.Struct("<i64s256s")
"""stop requested (0/1), its reason, why the actuator was put in its safe state (empty: it was not)."""
TEXT = struct.Struct("<I4092s")
"""A small JSON text written once or rarely: length, bytes."""
STATE_BOX = 1 << 16
STATE_MAX = STATE_BOX // 2 - 16
"""The largest network state `save_state` keeps (two halves, so a writer killed half-way leaves the old one)."""
MAILBOX = 1 << 18
REPLY = 1 << 14

_U32 = struct.Struct("<I")
NO_STATE = 0xFFFFFFFF

STARTING, RUNNING, STOPPING, STOPPED, FAILED = range(5)
"""Control process states (`CONTROL` area)."""


def _align(n: int) -> int:
    return (n + 63) & ~63


@dataclass(frozen=True)
class Layout:
    """Offsets of every area for a ring of `slots` records and a statistics window of `window` ticks."""

    slots: int
    window: int
    record_size: int

    @property
    def offsets(self) -> dict[str, int]:
        sizes = [("static", _STATIC.size), ("tick", TICK.size), ("control", CONTROL.size),
                 ("supervisor", SUPERVISOR.size), ("facts", TEXT.size), ("periods", 8 * self.window),
                 ("work", 8 * self.window), ("ring", self.slots * self.record_size), ("mailbox", MAILBOX),
                 ("reply", REPLY), ("state", STATE_BOX)]
        out, at = {}, 0
        for name, size in sizes:
            out[name] = at
            at = _align(at + size)
        out["end"] = at
        return out


class Region:
    """The mapped memory; `create` in the supervisor, `attach(fd)` in a child."""

    def __init__(self, fd: int, buf: mmap.mmap, layout: Layout) -> None:
        self.fd = fd
        self.buf = buf
        self.layout = layout
        self.at = layout.offsets

    @classmethod
    def create(cls, rate_hz: float, slots: int, window: int, record_size: int) -> Region:
        layout = Layout(slots, window, record_size)
        size = layout.offsets["end"]
        fd = os.memfd_create("pvitune-device", 0)  # not inheritable; children get it through pass_fds
        os.ftruncate(fd, size)
        buf = mmap.mmap(fd, size)
        _STATIC.pack_into(buf, 0, MAGIC, 1, rate_hz, slots, window)
        region = cls(fd, buf, layout)
        _U32.pack_into(buf, region.at["state"], NO_STATE)
        return region

    @classmethod
    def attach(cls, fd: int, record_size: int) -> Region:
        size = os.fstat(fd).st_size
        buf = mmap.mmap(fd, size)
        magic, _version, _rate, slots, window = _STATIC.unpack_from(buf, 0)
        if magic != MAGIC:
            raise RuntimeError(f"file descriptor {fd} is not a pvitune device region")
        return cls(fd, buf, Layout(slots, window, record_size))

    @property
    def rate_hz(self) -> float:
        rate: float = _STATIC.unpack_from(self.buf, 0)[2]
        return rate

    def array(self, name: str) -> NDArray[np.float64]:
        """A float64 statistics window, in place."""
        return np.frombuffer(self.buf, dtype=np.float64, count=self.layout.window, offset=self.at[name])

    # ---- small areas ----
    def tick(self) -> tuple[int, int, int, float, float, float, int]:
        values: tuple[int, int, int, float, float, float, int] = TICK.unpack_from(self.buf, self.at["tick"])
        return values

    def control(self) -> tuple[int, int, str]:
        state, pid, text = CONTROL.unpack_from(self.buf, self.at["control"])
        return state, pid, _text(text)

    def set_control(self, state: int, pid: int, error: str = "") -> None:
        CONTROL.pack_into(self.buf, self.at["control"], state, pid, error.encode()[:255])

    def supervisor(self) -> tuple[bool, str, str]:
        stop, reason, fault = SUPERVISOR.unpack_from(self.buf, self.at["supervisor"])
        return bool(stop), _text(reason), _text(fault)

    def set_supervisor(self, stop: bool, reason: str = "", fault: str = "") -> None:
        SUPERVISOR.pack_into(self.buf, self.at["supervisor"], int(stop), reason.encode()[:63], fault.encode()[:255])

    def facts(self) -> bytes:
        n, data = TEXT.unpack_from(self.buf, self.at["facts"])
        return bytes(data[:n])

    def set_facts(self, data: bytes) -> None:
        if len(data) > 4092:
            raise ValueError("facts: longer than 4092 bytes")
        TEXT.pack_into(self.buf, self.at["facts"], len(data), data)

    def save_state(self, data: bytes) -> None:
        """The network side's state (one writer): into the slot not in use, then switch to it, so a writer killed
        half-way leaves the previous state whole."""
        at, half = self.at["state"], STATE_BOX // 2
        if len(data) > STATE_MAX:
            raise ValueError(f"network state: {len(data)} bytes, at most {STATE_MAX}")
        current = _U32.unpack_from(self.buf, at)[0]
        slot = 1 if current == 0 else 0
        start = at + 16 + slot * half
        _U32.pack_into(self.buf, start - 4 if slot else at + 12, len(data))
        self.buf[start:start + len(data)] = data
        _U32.pack_into(self.buf, at, slot)

    def state(self) -> bytes | None:
        """What `save_state` last saved, None if nothing was."""
        at, half = self.at["state"], STATE_BOX // 2
        slot = _U32.unpack_from(self.buf, at)[0]
        if slot not in (0, 1):
            return None
        start = at + 16 + slot * half
        n = _U32.unpack_from(self.buf, start - 4 if slot else at + 12)[0]
        return bytes(self.buf[start:start + n])

    def close(self) -> None:
        """Close the descriptor (the mapping goes with the last view of it)."""
        os.close(self.fd)


def _text(raw: bytes) -> str:
    return raw.rstrip(b"\0").decode(errors="replace")
