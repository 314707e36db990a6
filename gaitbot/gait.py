"""The gait value, the binary genome codec and the gait file.

A gait (THESIS.md §3) is a table of poses × joints of target angles in degrees, played
pose after pose, each held for ``pose_s`` seconds, the last followed by the first, forever.

The genome (THESIS.md §4) is a string of bits: pose-major, then joint, then the bits of one
angle most significant first; the value k of an angle's bits maps to level k of the angle
grid. The thesis grid is 8 levels, 110°, 130°, …, 250° (3 bits each), so 8 joints × 8 poses
is a 192-bit genome. The codec works for any number of joints and poses and any
power-of-two number of levels spread evenly over 110°–250°.

The gait file is JSON::

    {"format": "gaitbot.gait/1", "model": "thesis-1",
     "joints": ["fl_hip", ...], "angles_deg": [[170, 190, ...], ...],
     "pose_s": 0.3333333333333333, "genome": "010011...",
     "levels_deg": [110, 130, ...],          # optional, the thesis grid if absent
                                             # (or one grid per joint, a list of lists: an
                                             # imported body's joints spread their levels
                                             # over their own usable range, docs/import.md)
     "fitness": 1.23, "provenance": {...}}  # optional

This module imports nothing else of gaitbot but its error type.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from gaitbot.errors import GaitbotError
from gaitbot.files import write_json_atomic

FORMAT = "gaitbot.gait/1"
ANGLE_MIN_DEG = 110.0
ANGLE_MAX_DEG = 250.0
STRAIGHT_DOWN_DEG = 180.0
THESIS_LEVELS = 8
THESIS_POSES = 8
THESIS_POSE_S = 1.0 / 3.0


class GaitError(GaitbotError):
    """A gait or genome that is malformed or inconsistent; the message names the field."""


def angle_levels_deg(n_levels: int = THESIS_LEVELS) -> tuple[float, ...]:
    """The angle grid: ``n_levels`` angles evenly from 110° to 250° (thesis: 8, 20° apart)."""
    if n_levels < 2 or n_levels & (n_levels - 1):
        raise GaitError(f"levels: {n_levels} angle levels is not a power of two ≥ 2 (thesis: 8)")
    step = (ANGLE_MAX_DEG - ANGLE_MIN_DEG) / (n_levels - 1)
    return tuple(ANGLE_MIN_DEG + step * k for k in range(n_levels))


THESIS_LEVELS_DEG = angle_levels_deg(THESIS_LEVELS)


def bits_per_angle(n_levels: int) -> int:
    """Bits that encode one angle of an ``n_levels`` grid (thesis: 3)."""
    angle_levels_deg(n_levels)  # validates
    return n_levels.bit_length() - 1


def genome_length(n_joints: int, n_poses: int = THESIS_POSES, n_levels: int = THESIS_LEVELS) -> int:
    """Bits in a genome: joints × poses × bits per angle (thesis: 8 × 8 × 3 = 192)."""
    return n_joints * n_poses * bits_per_angle(n_levels)


def _as_bits(genome: str | Sequence[int] | np.ndarray) -> np.ndarray:
    if isinstance(genome, str):
        if set(genome) - {"0", "1"}:
            bad = sorted(set(genome) - {"0", "1"})
            raise GaitError(f"genome: characters {bad!r} are not bits; a genome is a string of 0 and 1")
        return np.frombuffer(genome.encode("ascii"), dtype=np.uint8) - ord("0")
    bits = np.asarray(genome)
    if bits.ndim != 1 or (bits.size and not np.isin(bits, (0, 1)).all()):
        raise GaitError("genome: expected a 1-D sequence of 0/1 values")
    return bits.astype(np.uint8)


def genome_to_levels(genome: str | Sequence[int] | np.ndarray, n_joints: int,
                     n_poses: int = THESIS_POSES, n_levels: int = THESIS_LEVELS) -> np.ndarray:
    """Decode a genome into level indices, shape (n_poses, n_joints), values 0..n_levels-1."""
    bits = _as_bits(genome)
    b = bits_per_angle(n_levels)
    want = n_joints * n_poses * b
    if bits.size != want:
        raise GaitError(f"genome: {bits.size} bits, expected {want} "
                        f"({n_poses} poses × {n_joints} joints × {b} bits)")
    groups = bits.reshape(n_poses, n_joints, b).astype(np.int64)
    weights = 1 << np.arange(b - 1, -1, -1)  # most significant bit first
    return groups @ weights


def levels_to_genome(levels: np.ndarray, n_levels: int = THESIS_LEVELS) -> str:
    """Encode level indices of shape (n_poses, n_joints) as a genome string."""
    levels = np.asarray(levels, dtype=np.int64)
    b = bits_per_angle(n_levels)
    if levels.ndim != 2 or (levels.size and (levels.min() < 0 or levels.max() >= n_levels)):
        raise GaitError(f"levels: expected a poses × joints table of integers 0..{n_levels - 1}")
    shifts = np.arange(b - 1, -1, -1)
    bits = (levels[..., None] >> shifts) & 1
    return "".join("1" if x else "0" for x in bits.ravel())


def decode_genome(genome: str | Sequence[int] | np.ndarray, n_joints: int,
                  n_poses: int = THESIS_POSES, n_levels: int = THESIS_LEVELS,
                  levels_deg: Sequence[Any] | None = None) -> np.ndarray:
    """Decode a genome into angles in degrees, shape (n_poses, n_joints).

    ``levels_deg``: None for the thesis grid (``angle_levels_deg(n_levels)``), or one grid per
    joint, shape (n_joints, n_levels) in degrees.
    """
    grid = np.asarray(angle_levels_deg(n_levels) if levels_deg is None else levels_deg, dtype=float)
    levels = genome_to_levels(genome, n_joints, n_poses, n_levels)
    return _grid_values(grid, levels)


def _grid_values(grid: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Angles of level indices ``idx`` (poses × joints) on a shared (L,) or per-joint (J, L) grid."""
    if grid.ndim == 1:
        return grid[idx]
    return grid[np.arange(grid.shape[0])[None, :], idx]


def angles_to_levels(angles_deg: np.ndarray, levels_deg: Sequence[Any] = THESIS_LEVELS_DEG) -> np.ndarray:
    """Level index of every angle; raises naming the first angle that is off the grid.

    ``levels_deg``: a shared grid (L,) or one per joint (n_joints, L), degrees.
    """
    angles = np.asarray(angles_deg, dtype=float)
    grid = np.asarray(levels_deg, dtype=float)
    idx = np.abs(angles[..., None] - grid).argmin(axis=-1)
    off = np.abs(_grid_values(grid, idx) - angles) > 1e-6
    if off.any():
        p, j = (int(v) for v in np.argwhere(off)[0])
        row = grid if grid.ndim == 1 else grid[j]
        raise GaitError(f"angles_deg[{p}][{j}]: {angles[p, j]:g}° is off the angle grid; use one of "
                        f"{', '.join(f'{float(g):g}' for g in row)}°")
    return idx


def encode_genome(angles_deg: np.ndarray, n_levels: int = THESIS_LEVELS) -> str:
    """Encode an angle table (n_poses, n_joints) in degrees, every angle on the grid, as bits."""
    return levels_to_genome(angles_to_levels(angles_deg, angle_levels_deg(n_levels)), n_levels)


@dataclass(frozen=True)
class Gait:
    """A gait: ``angles_deg[pose][joint]`` in degrees, each pose held ``pose_s`` seconds.

    ``model`` names the body the gait was evolved for; ``joints`` names the table's columns
    in the model's joint order. ``fitness`` and ``provenance`` are optional records of where
    the gait came from (a run, a generation, a seed).
    """

    model: str
    joints: tuple[str, ...]
    angles_deg: np.ndarray
    pose_s: float = THESIS_POSE_S
    levels_deg: tuple[Any, ...] = THESIS_LEVELS_DEG  # shared grid, or one tuple per joint
    fitness: float | None = None
    provenance: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        angles = np.array(self.angles_deg, dtype=float)
        angles.setflags(write=False)
        object.__setattr__(self, "angles_deg", angles)
        object.__setattr__(self, "joints", tuple(self.joints))
        object.__setattr__(self, "levels_deg", _levels_tuple(self.levels_deg))
        _validate(self)

    @property
    def n_poses(self) -> int:
        return int(self.angles_deg.shape[0])

    @property
    def n_joints(self) -> int:
        return int(self.angles_deg.shape[1])

    @property
    def cycle_s(self) -> float:
        """Seconds for one cycle through every pose."""
        return self.n_poses * self.pose_s

    @property
    def genome(self) -> str:
        """The genome string of this gait (every angle is on the grid, so it always exists)."""
        return levels_to_genome(angles_to_levels(self.angles_deg, self.levels_deg), self.n_levels)

    @property
    def n_levels(self) -> int:
        """Levels per angle (thesis: 8)."""
        return int(np.asarray(self.levels_deg).shape[-1])

    @classmethod
    def from_genome(cls, genome: str | Sequence[int] | np.ndarray, *, model: str, joints: Sequence[str],
                    n_poses: int = THESIS_POSES, pose_s: float = THESIS_POSE_S,
                    n_levels: int = THESIS_LEVELS, fitness: float | None = None,
                    provenance: Mapping[str, Any] | None = None,
                    levels_deg: Sequence[Any] | None = None) -> "Gait":
        """Build the gait a genome encodes for a model with the given joint names
        (``levels_deg``: per-joint grids, as ``decode_genome``; None: the thesis grid)."""
        angles = decode_genome(genome, len(joints), n_poses, n_levels, levels_deg)
        return cls(model=model, joints=tuple(joints), angles_deg=angles, pose_s=pose_s,
                   levels_deg=angle_levels_deg(n_levels) if levels_deg is None else levels_deg, fitness=fitness,
                   provenance=dict(provenance or {}))

    def pose_index_at(self, t_s: float) -> int:
        """Index of the pose in force at ``t_s`` seconds after the gait started."""
        return int(math.floor(t_s / self.pose_s + 1e-9)) % self.n_poses

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready data, the gait file's content."""
        out: dict[str, Any] = {
            "format": FORMAT,
            "model": self.model,
            "joints": list(self.joints),
            "angles_deg": [[_num(a) for a in row] for row in self.angles_deg.tolist()],
            "pose_s": self.pose_s,
            "genome": self.genome,
        }
        if self.levels_deg != THESIS_LEVELS_DEG:
            out["levels_deg"] = [[_num(a) for a in row] if isinstance(row, tuple) else _num(row)
                                 for row in self.levels_deg]
        if self.fitness is not None:
            out["fitness"] = self.fitness
        if self.provenance:
            out["provenance"] = dict(self.provenance)
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "Gait":
        """Parse gait-file content; raises ``GaitError`` naming the bad field."""
        if not isinstance(data, Mapping):
            raise GaitError("gait file: expected a JSON object at the top level")
        fmt = data.get("format")
        if fmt != FORMAT:
            raise GaitError(f"format: {fmt!r} is not a gait file format this version reads (expected {FORMAT!r})")
        for key, kind in (("model", str), ("joints", list), ("angles_deg", list)):
            if key not in data:
                raise GaitError(f"{key}: missing")
            if not isinstance(data[key], kind):
                raise GaitError(f"{key}: expected a {kind.__name__}, got {type(data[key]).__name__}")
        joints = data["joints"]
        if not joints or not all(isinstance(j, str) and j for j in joints):
            raise GaitError("joints: expected a non-empty list of joint names")
        rows = data["angles_deg"]
        if not rows:
            raise GaitError("angles_deg: expected at least one pose")
        for p, row in enumerate(rows):
            if not isinstance(row, list) or len(row) != len(joints):
                n = len(row) if isinstance(row, list) else "not a list"
                raise GaitError(f"angles_deg[{p}]: {n} angles, expected one per joint ({len(joints)})")
            for j, a in enumerate(row):
                if isinstance(a, bool) or not isinstance(a, (int, float)) or not math.isfinite(a):
                    raise GaitError(f"angles_deg[{p}][{j}]: {a!r} is not a finite number of degrees")
        pose_s = data.get("pose_s", THESIS_POSE_S)
        if isinstance(pose_s, bool) or not isinstance(pose_s, (int, float)):
            raise GaitError(f"pose_s: {pose_s!r} is not a number of seconds")
        levels = data.get("levels_deg", THESIS_LEVELS_DEG)
        flat = [x for row in levels for x in (row if isinstance(row, list) else [row])] \
            if isinstance(levels, (list, tuple)) else None
        if flat is None or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in flat):
            raise GaitError("levels_deg: expected a list of angles in degrees (or one such list per joint)")
        fitness = data.get("fitness")
        if fitness is not None and (isinstance(fitness, bool) or not isinstance(fitness, (int, float))):
            raise GaitError(f"fitness: {fitness!r} is not a number")
        provenance = data.get("provenance", {})
        if not isinstance(provenance, Mapping):
            raise GaitError("provenance: expected a JSON object")
        gait = cls(model=data["model"], joints=tuple(joints), angles_deg=np.array(rows, dtype=float),
                   pose_s=float(pose_s), levels_deg=tuple(levels), fitness=fitness, provenance=dict(provenance))
        if "genome" in data:
            genome = data["genome"]
            if not isinstance(genome, str):
                raise GaitError("genome: expected a string of 0 and 1")
            if genome != gait.genome:
                _as_bits(genome)
                raise GaitError(f"genome: disagrees with angles_deg (angles_deg encodes {gait.genome[:24]}…); "
                                "fix one or delete the genome field")
        return gait

    def save(self, path: str | os.PathLike) -> Path:
        """Write the gait file atomically (temp file, then rename); returns the path."""
        return write_json_atomic(path, self.to_dict())

    @classmethod
    def load(cls, path: str | os.PathLike) -> "Gait":
        """Read and validate a gait file; every problem is a one-line ``GaitError``."""
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise GaitError(f"{path}: no such gait file") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise GaitError(f"{path}: cannot read gait file ({exc})") from None
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise GaitError(f"{path}: not valid JSON (line {exc.lineno}: {exc.msg})") from None
        try:
            return cls.from_dict(data)
        except GaitError as exc:
            raise GaitError(f"{path}: {exc}") from None


def _num(x: float) -> float | int:
    """An angle as an int when it is whole, so files read 170 not 170.0."""
    return int(x) if float(x).is_integer() else float(x)


def _validate(g: Gait) -> None:
    if not isinstance(g.model, str) or not g.model:
        raise GaitError("model: expected the name of the model the gait is for")
    if g.angles_deg.ndim != 2 or g.angles_deg.shape[0] < 1:
        raise GaitError("angles_deg: expected a table of poses × joints")
    if g.angles_deg.shape[1] != len(g.joints):
        raise GaitError(f"angles_deg: {g.angles_deg.shape[1]} columns, expected one per joint ({len(g.joints)})")
    if len(set(g.joints)) != len(g.joints):
        raise GaitError("joints: a joint name appears twice")
    if not (math.isfinite(g.pose_s) and g.pose_s > 0):
        raise GaitError(f"pose_s: {g.pose_s!r} must be a positive number of seconds (thesis: 1/3)")
    if g.levels_deg and isinstance(g.levels_deg[0], tuple):
        _validate_joint_grids(g)
    else:
        n_levels = len(g.levels_deg)
        try:
            expected = angle_levels_deg(n_levels)
        except GaitError as exc:
            raise GaitError(f"levels_deg: {exc}") from None
        if not np.allclose(g.levels_deg, expected, atol=1e-6):
            raise GaitError(f"levels_deg: expected {n_levels} angles evenly from 110° to 250°")
    angles_to_levels(g.angles_deg, g.levels_deg)


def _levels_tuple(levels: Sequence[Any]) -> tuple[Any, ...]:
    """A grid as plain floats: a tuple of floats (shared), or a tuple of tuples (per joint)."""
    if len(levels) and isinstance(levels[0], (list, tuple, np.ndarray)):
        return tuple(tuple(float(x) for x in row) for row in levels)
    return tuple(float(x) for x in levels)


def joint_levels_deg(lo_deg: float, hi_deg: float, n_levels: int = THESIS_LEVELS) -> tuple[float, ...]:
    """One joint's grid: ``n_levels`` angles evenly from ``lo_deg`` to ``hi_deg`` (within 110°–250°)."""
    angle_levels_deg(n_levels)  # validates the count
    step = (hi_deg - lo_deg) / (n_levels - 1)
    return tuple(lo_deg + step * k for k in range(n_levels))


def _validate_joint_grids(g: Gait) -> None:
    """Per-joint grids: one row per joint, a power-of-two count, increasing, within 110°–250°."""
    rows = g.levels_deg
    if len(rows) != g.n_joints or len({len(r) for r in rows}) != 1:
        raise GaitError(f"levels_deg: expected one grid per joint ({g.n_joints}), all of one length")
    try:
        angle_levels_deg(len(rows[0]))
    except GaitError as exc:
        raise GaitError(f"levels_deg: {exc}") from None
    for j, row in enumerate(rows):
        r = np.asarray(row)
        if not (np.all(np.diff(r) > 0) and r[0] >= ANGLE_MIN_DEG - 1e-9 and r[-1] <= ANGLE_MAX_DEG + 1e-9):
            raise GaitError(f"levels_deg[{j}]: expected increasing angles within "
                            f"{ANGLE_MIN_DEG:g}°–{ANGLE_MAX_DEG:g}°")
