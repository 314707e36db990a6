"""Files that matter: atomic writes (temp file beside the target, fsync, rename) and TOML reads.

A reader, a crash or a Ctrl-C sees the old file or the new one, never half of one.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

from gaitbot.errors import GaitbotError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib


def write_json_atomic(path: str | os.PathLike, data: Any) -> Path:
    """Write ``data`` as JSON to ``path`` atomically: a temp file beside it, fsync, rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(data, indent=2, allow_nan=False) + "\n"
    write_text_atomic(path, text)
    return path


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically: a reader sees the old file or the new, never half."""
    return write_bytes_atomic(path, text.encode("utf-8"))


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically: temp file beside it, fsync, usual file mode, rename."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        give_usual_mode(tmp)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def give_usual_mode(path: str | os.PathLike) -> None:
    """mkstemp makes 0600; give a temp file the mode an ordinary new file gets (0666 less the umask)."""
    os.chmod(path, 0o666 & ~_UMASK)


def check_writable(path: str | os.PathLike, flag: str, *, folder: bool = False) -> Path:
    """Refuse, before any work, an output path that cannot be written: one line naming it and the fix.

    ``path``: the file (or, with ``folder``, the folder) a command will write; ``flag``: the option
    that named it (``--out``), for the message. Folders that do not exist yet are fine (the
    command makes them) when the nearest one that does exist is a folder we can write in. The
    test is a real one (a temp file made and removed there), since permission bits say nothing
    for root and nothing about read-only mounts or /proc.
    """
    path = Path(path)
    if not folder and path.is_dir():
        raise GaitbotError(f"{flag} {path}: is a folder; give a file name (in it or elsewhere)")
    if folder and path.exists() and not path.is_dir():
        raise GaitbotError(f"{flag} {path}: exists and is not a folder; choose another {flag}")
    where = path if folder else path.parent
    while not where.exists() and where != where.parent:
        where = where.parent
    if not where.is_dir():
        raise GaitbotError(f"{flag} {path}: {where} is a file, not a folder; choose another {flag}")
    try:
        fd, tmp = tempfile.mkstemp(prefix=".gaitbot-write-check.", dir=where)
    except OSError as exc:
        raise GaitbotError(f"{flag} {path}: {where} is not writable ({exc.strerror}); "
                           f"choose a {flag} in a folder you can write to") from None
    os.close(fd)
    os.unlink(tmp)
    return path


def _read_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


# Read once at import: os.umask can only be read by setting it, which races with other threads.
_UMASK = _read_umask()


def load_toml(path: str | os.PathLike, what: str = "file") -> dict[str, Any]:
    """Read a TOML file; a missing or malformed file is a one-line ``GaitbotError``."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise GaitbotError(f"{path}: no such {what}") from None
    except tomllib.TOMLDecodeError as exc:
        raise GaitbotError(f"{path}: not valid TOML ({exc})") from None
    except OSError as exc:
        raise GaitbotError(f"{path}: cannot read {what} ({exc.strerror})") from None


def toml_value(v: Any) -> str:
    """``v`` (a bool, int, float, str, or a list or tuple of them) as a TOML value; raises
    TypeError for anything else. Floats print as ``repr`` (round-trips; ``nan``/``inf`` as TOML
    spells them). The one writer of values for the TOML files gaitbot writes by hand."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(float(v))  # a numpy float too, as a plain number
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    raise TypeError(f"no TOML form for {v!r} ({type(v).__name__})")

