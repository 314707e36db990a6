"""Servo files: a servo's physics as measured, plain data on a catalog base (``NAME.servo.toml``).

A servo file is what ``gaitbot identify --bench`` writes, and it is accepted wherever a
catalog servo name is (``get_servo`` below reads either): the bench, a robot
file's per-joint ``servo``, ``import-robot --servo``, ``emulate``, ``check-model``,
``transfer``, ``evolve``. Its base catalog model gives everything that is not physics
(protocol, model number, control table, ranges, factory gain); the file gives the
``ServoPhysics`` figures (a figure it leaves out is the base's) and keeps where they came
from::

    format = "gaitbot.servo/1"
    name = "xl330-m288-bench"          # what messages and the twin's MJCF class call it
    base = "xl330-m288"                # a catalog model

    [physics]                          # ServoPhysics fields, SI units (gaitbot.servo.catalog)
    kt_nm_per_a = 0.31
    duty_knee = 0.2                    # optional: the duty → torque knee (gaitbot.servo.law)
    knee_slope = 0.5
    stiction_load_ratio = 0.13         # optional: load-dependent stiction (gaitbot.servo.law)
    stiction_speed_rad_s = 0.7
    friction_external_weight = 1.0     # optional: those terms on the gearbox torque (gaitbot.servo.law)

    [provenance]                       # free to read, never used by the physics
    command = "gaitbot identify --bench xl330-m288 --log ... --out xl330-m288-bench.servo.toml"
    fitted = ["kt_nm_per_a", ...]
    [[provenance.logs]]                # one per log: its bench, gain, supply and error
    path = "..."
    kp = 400.0
    vin_v = 7.4
    mass_kg = 0.49
    arm_mass_kg = 0.0
    length_m = 0.1
    mae_before_mrad = 85.5             # with the base's figures
    mae_after_mrad = 31.2              # with this file's

Reading is cached by path and modification time: a file named again (every joint of a robot
names it) is read once.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

from gaitbot.errors import GaitbotError
from gaitbot.files import load_toml, toml_value, write_text_atomic
from gaitbot.servo.catalog import SERVOS, ServoModel, ServoPhysics, catalog_servo, is_servo_file

FORMAT = "gaitbot.servo/1"
SUFFIX = ".servo.toml"
#: Where a servo file's figures came from (``ServoPhysics.source``): its law is BAM's m1 with
#: the file's figures (and its knee, if it has one).
SERVO_FILE = "servo-file"
#: The physics fields a file may set (everything of ``ServoPhysics`` but its source and cite).
PHYSICS_FIELDS = tuple(f.name for f in dataclasses.fields(ServoPhysics) if f.name not in ("source", "cite"))
#: Fields that may be 0 (friction), and those that may be left out to mean "none" (the knee).
_MAY_BE_ZERO = ("friction_coulomb_nm", "friction_viscous_nm_s_per_rad", "knee_slope", "friction_load_ratio",
                "stiction_load_ratio", "friction_external_weight")
_NAME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_.-]*$")
_TOP = ("format", "name", "base", "physics", "provenance")


class ServoFileError(GaitbotError):
    """A malformed servo file: names the file, the field and the fix."""


@dataclass(frozen=True)
class LogRecord:
    """One bench log a servo file was fitted to (or checked on): its bench and its error."""

    path: str
    kp: float
    vin_v: float
    mass_kg: float
    arm_mass_kg: float
    length_m: float
    mae_before_mrad: float
    mae_after_mrad: float
    held_out: bool = False  # checked on, not fitted to


@dataclass(frozen=True)
class Provenance:
    """Where a servo file's figures came from (plain data, written and read back as is)."""

    command: str = ""
    fitted: tuple[str, ...] = ()
    logs: tuple[LogRecord, ...] = ()


def _number(where: str, v: Any, *, zero_ok: bool) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0 or (v == 0 and not zero_ok):
        raise ServoFileError(f"{where}: {v!r} must be a {'number ≥ 0' if zero_ok else 'positive number'}")
    return float(v)


def physics_from_table(base: ServoModel, table: Mapping[str, Any], *, where: str, cite: str) -> ServoPhysics:
    """The base's physics with ``table``'s figures in place (each checked)."""
    if not isinstance(table, Mapping):
        raise ServoFileError(f"{where}: [physics] must be a table of {', '.join(PHYSICS_FIELDS)}")
    unknown = sorted(set(table) - set(PHYSICS_FIELDS))
    if unknown:
        raise ServoFileError(f"{where}: physics.{unknown[0]}: unknown figure; a servo file's physics has "
                             f"{', '.join(PHYSICS_FIELDS)}")
    figures = {k: _number(f"{where}: physics.{k}", v, zero_ok=k in _MAY_BE_ZERO) for k, v in table.items()}
    p = dataclasses.replace(base.physics, **figures, source=SERVO_FILE, cite=cite)
    if p.max_duty > 1.0:
        raise ServoFileError(f"{where}: physics.max_duty: {p.max_duty!r} must be at most 1 (full PWM)")
    if p.duty_knee is not None and p.duty_knee > p.max_duty:
        raise ServoFileError(f"{where}: physics.duty_knee: {p.duty_knee!r} is above max_duty {p.max_duty!r}; "
                             "lower it or leave the knee out")
    return p


def _provenance(table: Any, where: str) -> Provenance:
    if not isinstance(table, Mapping):
        raise ServoFileError(f"{where}: [provenance] must be a table")
    logs = []
    for i, row in enumerate(table.get("logs", [])):
        if not isinstance(row, Mapping):
            raise ServoFileError(f"{where}: provenance.logs[{i}] must be a table")
        try:
            logs.append(LogRecord(**row))
        except TypeError:
            names = ", ".join(f.name for f in dataclasses.fields(LogRecord))
            raise ServoFileError(f"{where}: provenance.logs[{i}]: expected the fields {names}") from None
    fitted = table.get("fitted", [])
    if not isinstance(fitted, list) or not all(isinstance(f, str) for f in fitted):
        raise ServoFileError(f"{where}: provenance.fitted must be a list of figure names")
    return Provenance(command=str(table.get("command", "")), fitted=tuple(fitted), logs=tuple(logs))


def read_servo_file(path: str | os.PathLike) -> tuple[ServoModel, Provenance]:
    """The servo a servo file describes (its ``file`` the absolute path) and its provenance."""
    path = Path(path)
    where = str(path)
    if not path.name.endswith(".toml"):
        raise ServoFileError(f"{where}: a servo file is NAME{SUFFIX}")
    if not path.is_file():
        raise ServoFileError(f"{where}: no such servo file; give a catalog servo ({', '.join(SERVOS)}) "
                             f"or a NAME{SUFFIX} written by `gaitbot identify --bench`")
    data = load_toml(path, "servo file")
    if data.get("format") != FORMAT:
        raise ServoFileError(f"{where}: format {data.get('format')!r} is not {FORMAT!r}; is this a servo file?")
    unknown = sorted(set(data) - set(_TOP))
    if unknown:
        raise ServoFileError(f"{where}: {unknown[0]}: unknown field; a servo file has {', '.join(_TOP)}")
    name = data.get("name")
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise ServoFileError(f"{where}: name: {name!r} must be a name (letters, digits, '_', '-', '.')")
    base_name = data.get("base")
    if not isinstance(base_name, str) or base_name.lower() not in SERVOS:
        raise ServoFileError(f"{where}: base: {base_name!r} is not a catalog servo; known: {', '.join(SERVOS)}")
    base = catalog_servo(base_name)
    prov = _provenance(data.get("provenance", {}), where)
    physics = physics_from_table(base, data.get("physics", {}), where=where,
                                 cite=f"servo file {path.name} ({', '.join(prov.fitted) or 'figures'} on {base.name})")
    model = dataclasses.replace(base, name=name, measured=physics, file=str(path.resolve()))
    return model, prov


def file_base(path: str | os.PathLike) -> tuple[str, dict[str, float]]:
    """A servo file's base catalog model and its own [physics] figures (checked)."""
    model, _ = read_servo_file(path)
    data = load_toml(path, "servo file")
    return catalog_servo(data["base"]).name, {k: getattr(model.physics, k) for k in data.get("physics", {})}


_CACHE: dict[tuple[str, int, int], ServoModel] = {}


def load_servo_file(path: str | os.PathLike) -> ServoModel:
    """``read_servo_file``'s servo, read once per path and modification."""
    p = Path(path).resolve()
    try:
        st = p.stat()
    except OSError:
        return read_servo_file(path)[0]  # raises naming the file
    key = (str(p), st.st_mtime_ns, st.st_size)
    if key not in _CACHE:
        _CACHE[key] = read_servo_file(p)[0]
    return _CACHE[key]


def get_servo(name: str | ServoModel) -> ServoModel:
    """The servo ``name`` names: a catalog model (case-insensitive), or the servo of a servo
    file (``NAME.servo.toml``; a relative path from the working directory). A ``ServoModel``
    is returned as it is; anything else raises one line listing the known models."""
    if isinstance(name, str) and is_servo_file(name):
        return load_servo_file(name)
    return catalog_servo(name)


def resolve_servo_ref(name: str, base_dir: str | os.PathLike | None) -> str:
    """A servo named in a file at ``base_dir``: a catalog name as it is (lower case), a
    servo file's path made absolute from ``base_dir`` (the file is read and checked)."""
    if not is_servo_file(name):
        return catalog_servo(name).ref
    p = Path(name)
    if not p.is_absolute() and base_dir is not None:
        p = Path(base_dir) / p
    return load_servo_file(p).ref


def servo_file_text(name: str, base: str, figures: Mapping[str, float | None], provenance: Provenance) -> str:
    """The text of a servo file (``figures``: physics fields; a None is left out)."""
    if not _NAME_RE.match(name):
        raise ServoFileError(f"name {name!r}: use letters, digits, '_', '-', '.'")
    lines = ["# A servo as measured (gaitbot.servo.servo_file); accepted wherever a catalog servo name is.",
             f'format = "{FORMAT}"', f"name = {toml_value(name)}", f"base = {toml_value(catalog_servo(base).name)}",
             "", "[physics]"]
    lines += [f"{k} = {toml_value(float(v))}" for k, v in figures.items() if v is not None]
    lines += ["", "[provenance]", f"command = {toml_value(provenance.command)}",
              f"fitted = {toml_value(list(provenance.fitted))}"]
    for log in provenance.logs:
        lines += ["", "[[provenance.logs]]"]
        lines += [f"{f.name} = {toml_value(getattr(log, f.name))}" for f in dataclasses.fields(LogRecord)]
    return "\n".join(lines) + "\n"


def write_servo_file(path: str | os.PathLike, name: str, base: str, figures: Mapping[str, float | None],
                     provenance: Provenance) -> Path:
    """Write a servo file atomically; it is read back (and so checked) before it is returned."""
    text = servo_file_text(name, base, figures, provenance)
    try:
        out = write_text_atomic(Path(path), text)
    except OSError as exc:
        raise ServoFileError(f"{path}: cannot write ({exc.strerror}); choose another --out") from None
    read_servo_file(out)
    return out


def default_name(path: str | os.PathLike) -> str:
    """``dir/NAME.servo.toml`` → ``NAME``."""
    n = Path(path).name
    for suffix in (SUFFIX, ".toml"):
        if n.endswith(suffix):
            return n[: -len(suffix)]
    return n


__all__: Sequence[str] = ("FORMAT", "SERVO_FILE", "PHYSICS_FIELDS", "LogRecord", "Provenance", "ServoFileError",
                          "get_servo", "read_servo_file", "load_servo_file", "resolve_servo_ref", "write_servo_file",
                          "servo_file_text", "default_name", "physics_from_table", "file_base")
