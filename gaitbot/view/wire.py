"""What one gaitbot process hands another to log: a JSON header line, then the arrays as one
``.npz`` (numpy's own format, read with ``allow_pickle=False``: no pickle crosses the pipe).

``simulate --record`` uses it: the scoring process replays the gait in the twin it already
loaded and sends shapes (``scene.shape_list``) and frames (``scene.Frames.arrays``); the
logging process imports only Rerun and numpy (docs/view.md, "Speed").
"""

from __future__ import annotations

import io
import json
from typing import BinaryIO

import numpy as np


def pack_shapes(shapes: list[dict]) -> tuple[list[dict], dict[str, np.ndarray]]:
    """``scene.shape_list``'s shapes as (JSON-able dicts, arrays keyed ``shape<i>.<field>``)."""
    plain, arrays = [], {}
    for i, sh in enumerate(shapes):
        plain.append({k: v for k, v in sh.items() if not isinstance(v, np.ndarray)})
        arrays.update({f"shape{i}.{k}": v for k, v in sh.items() if isinstance(v, np.ndarray)})
    return plain, arrays


def unpack_shapes(plain: list[dict], arrays: dict[str, np.ndarray]) -> list[dict]:
    """The inverse of ``pack_shapes``."""
    out = []
    for i, sh in enumerate(plain):
        prefix = f"shape{i}."
        out.append({**sh, **{k[len(prefix):]: v for k, v in arrays.items() if k.startswith(prefix)}})
    return out


def send(stream: BinaryIO, header: dict, arrays: dict[str, np.ndarray]) -> None:
    """Write ``header`` (one JSON line) and ``arrays`` (an .npz) to ``stream``."""
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    stream.write(json.dumps(header).encode() + b"\n")
    stream.write(buf.getbuffer())
    stream.flush()


def receive(stream: BinaryIO) -> tuple[dict, dict[str, np.ndarray]] | None:
    """What ``send`` wrote, or None when the stream ended before a header (the sender gave up)."""
    line = stream.readline()
    if not line.strip():
        return None
    header = json.loads(line)
    with np.load(io.BytesIO(stream.read()), allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    return header, arrays
