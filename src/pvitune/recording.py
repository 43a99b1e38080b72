"""Recordings: telemetry columns in CSV or Parquet, plus metadata (device id, start time, profile in force).

CSV keeps its metadata in a first comment line `# pvitune-meta: {json}`; Parquet in the file's schema metadata
under the key `pvitune`. Files written by other tools (no metadata) read fine: their metadata is empty.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

META_PREFIX = "# pvitune-meta: "


class RecordingError(ValueError):
    """A recording that cannot be used; the message names the file and the problem."""


@dataclass
class Recording:
    data: pd.DataFrame
    meta: dict[str, Any] = field(default_factory=dict)

    def column(self, name: str) -> np.ndarray:
        """A numeric column as floats; missing or non-numeric columns are a RecordingError naming them."""
        if name not in self.data.columns:
            raise RecordingError(f"missing column {name!r}")
        raw = self.data[name]
        values = pd.to_numeric(raw, errors="coerce").to_numpy(dtype=float)
        text = np.flatnonzero(np.isnan(values) & raw.notna().to_numpy())
        if text.size:
            raise RecordingError(f"non-numeric value {raw.iloc[int(text[0])]!r} in column {name!r} "
                                 f"at row {int(text[0]) + 1}")
        return values

    def finite_column(self, name: str) -> np.ndarray:
        values = self.column(name)
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise RecordingError(f"non-finite value in column {name!r} at row {int(bad[0]) + 1}")
        return values


def read_recording(path: str | Path) -> Recording:
    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"{path}: no such file")
    try:
        if path.suffix.lower() in (".parquet", ".pq"):
            import pyarrow.parquet as pq

            table = pq.read_table(path)
            raw = (table.schema.metadata or {}).get(b"pvitune")
            return Recording(table.to_pandas(), json.loads(raw) if raw else {})
        meta: dict[str, Any] = {}
        with path.open("r", encoding="utf-8") as f:
            first = f.readline()
        skip = 0
        if first.startswith(META_PREFIX):
            meta = json.loads(first[len(META_PREFIX):])
            skip = 1
        return Recording(pd.read_csv(path, skiprows=skip), meta)
    except (OSError, ValueError, json.JSONDecodeError) as exc:
        raise RecordingError(f"{path}: cannot read recording ({exc})") from exc


def write_recording(path: str | Path, rec: Recording) -> Path:
    """Write CSV or Parquet by suffix, atomically (temporary file, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    if path.suffix.lower() in (".parquet", ".pq"):
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.Table.from_pandas(rec.data, preserve_index=False)
        table = table.replace_schema_metadata({**(table.schema.metadata or {}),
                                               b"pvitune": json.dumps(rec.meta).encode()})
        pq.write_table(table, tmp)
    else:
        with tmp.open("w", encoding="utf-8", newline="") as f:
            f.write(META_PREFIX + json.dumps(rec.meta) + "\n")
            rec.data.to_csv(f, index=False)
    tmp.replace(path)
    return path
