"""Reading a recording back with Rerun's own reader (``rerun.chunk.RrdReader``) and CLI (``rerun rrd verify``)."""

from __future__ import annotations

import functools
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np


def verify(path) -> None:
    """``rerun rrd verify FILE``: Rerun's own check that the file loads and is interpreted correctly."""
    exe = Path(sys.executable).parent / "rerun"
    proc = subprocess.run([str(exe), "rrd", "verify", str(path)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def columns(path) -> dict[str, dict[str, list]]:
    """Entity path → {column name → values concatenated over its chunks}; ``time`` in ns; ``static`` flag.
    Read once per file (and modification time); do not change what it returns."""
    p = Path(path)
    return _columns(str(p), p.stat().st_mtime_ns)


@functools.lru_cache(maxsize=8)
def _columns(path: str, mtime_ns: int) -> dict[str, dict[str, list]]:
    import pyarrow as pa
    from rerun.chunk import RrdReader

    out: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
    for chunk in RrdReader(str(path)).stream():
        rb = chunk.to_record_batch()
        cols = out[chunk.entity_path]
        cols["static"].append(chunk.is_static)
        for name in rb.schema.names:
            if name == "rerun.controls.RowId":
                continue
            col = rb.column(name)
            if pa.types.is_duration(col.type) or pa.types.is_timestamp(col.type):
                col = col.cast(pa.int64())  # nanoseconds
            cols[name] += col.to_pylist()
    return {k: dict(v) for k, v in out.items()}


def series(path, entity: str) -> tuple[np.ndarray, np.ndarray]:
    """(time s, value) of a Scalars entity, sorted by time."""
    c = columns(path)[entity]
    t = np.array(c["time"], dtype=np.int64)
    v = np.array([x[0] for x in c["Scalars:scalars"]], dtype=float)
    order = np.argsort(t, kind="stable")
    return t[order], v[order]
