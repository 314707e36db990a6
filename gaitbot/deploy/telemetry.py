"""The telemetry CSV: what the player commanded and what the servos reported, for comparing with the twin.

One row per read between pose switches::

    t_s,pose,cycle,cmd_fl_hip_deg,...,present_fl_hip_deg,...,load_fl_hip_pct,...

``t_s``: seconds after the first pose switch (t0) when the present positions were read;
``pose``: the pose in force; ``cycle``: how many whole cycles had been played;
``cmd_*_deg``: the commanded joint angle (the gait's); ``present_*_deg``: the servo's present
tick turned back into a joint angle through the calibration; ``load_*_pct``: present load in
% of the servo's maximum (empty when not read).

``on_row``: a callback given each row's cells (strings, as written) — how ``--record`` gets
the same numbers without this floor knowing Rerun; ``path`` None writes no file, only calls it.

It is a log, not a saved document: rows are appended and flushed as they come (a crash loses
at most the row being written, never an earlier one) and the file is fsynced on close.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from gaitbot.errors import GaitbotError


def telemetry_header(joint_names: Sequence[str]) -> list[str]:
    """The CSV's column names for these joints."""
    return (["t_s", "pose", "cycle"] + [f"cmd_{j}_deg" for j in joint_names]
            + [f"present_{j}_deg" for j in joint_names] + [f"load_{j}_pct" for j in joint_names])


class TelemetryWriter:
    """Appends telemetry rows to a CSV file; use as a context manager or call ``close``.

    The file is made with the first row: a deploy refused before anything moved (preflight,
    a refused tempo) writes nothing, and an existing file given with --force is kept."""

    def __init__(self, path: str | os.PathLike | None, joint_names: Sequence[str], *,
                 on_row: Callable[[list[str]], None] | None = None):
        self.path = None if path is None else Path(path)
        self.joint_names = tuple(joint_names)
        self.rows = 0
        self.on_row = on_row
        self._fh = None

    def _open(self):
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            fh = open(self.path, "w", encoding="utf-8", newline="")
        except OSError as exc:
            raise GaitbotError(f"telemetry: cannot write {self.path} ({exc.strerror}); "
                               "pass --telemetry FILE in a writable folder") from None
        fh.write(",".join(telemetry_header(self.joint_names)) + "\n")
        return fh

    def write(self, t_s: float, pose: int, cycle: int, cmd_deg: np.ndarray, present_deg: np.ndarray,
              load_pct: np.ndarray | None = None) -> None:
        """One row: time in s, pose index, cycle, and three (n_joints,) arrays (load may be None)."""
        n = len(self.joint_names)
        load = [""] * n if load_pct is None else [f"{x:.1f}" for x in load_pct]
        cells = ([f"{t_s:.6f}", str(pose), str(cycle)] + [f"{x:.3f}" for x in cmd_deg]
                 + [f"{x:.3f}" for x in present_deg] + load)
        if self.path is not None:
            if self._fh is None:
                self._fh = self._open()
            self._fh.write(",".join(cells) + "\n")
            self._fh.flush()
        if self.on_row is not None:
            self.on_row(cells)
        self.rows += 1

    def close(self) -> None:
        if self._fh is None or self._fh.closed:
            return
        self._fh.flush()
        try:
            os.fsync(self._fh.fileno())
        finally:
            self._fh.close()

    def __enter__(self) -> "TelemetryWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def read_telemetry(path: str | os.PathLike) -> tuple[list[str], np.ndarray]:
    """(column names, rows as a float array of shape (n_rows, n_columns); empty loads are NaN)."""
    lines = Path(path).read_text(encoding="utf-8").splitlines()
    header = lines[0].split(",")
    rows = [[float(c) if c else float("nan") for c in line.split(",")] for line in lines[1:] if line]
    return header, np.array(rows, dtype=float).reshape(len(rows), len(header))
