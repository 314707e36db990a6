"""What ``--resume`` may change: the rule shared by ``gaitbot evolve`` and ``gaitbot experiment``.

The settings of a run (or an experiment) are fixed when it starts and recorded in its
folder. Given again with ``--resume``, a flag must carry the recorded value: the same value
is accepted (so a command line can be repeated with ``--out`` swapped for ``--resume``), a
different one is refused in one line naming the flag and the recorded value. ``--generations``
(and an experiment's ``--seeds``) may only grow. Flags that only say how this call runs
(``--threads``, ``--backend``, ``--address``, ``--plot-every``, …) are free on every call.

A command lists its fixed flags in a table of ``Fixed`` rows; a new flag is one more row.
Not a command module (it is not in ``COMMANDS``): imports the library inside functions only.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import Any, Callable


def same(value: Any) -> Any:
    return value


@dataclass(frozen=True)
class Fixed:
    """A flag fixed for a run's life.

    ``attr``: its ``args`` attribute, None when the flag was not given (argparse default
    None). ``recorded(record)``: its value as the run's folder recorded it (``record``:
    a run's settings as ``gaitbot.evolve.run.recorded_settings`` reads them from config.json,
    or an experiment's design, experiment.json). ``given(value)``: the given value in that
    same form (default: the value as parsed). ``shown(value)``: how the run was started, in
    words, for the message (default: "with FLAG VALUE").
    """

    flag: str
    attr: str
    recorded: Callable[[dict], Any]
    given: Callable[[Any], Any] = same
    shown: Callable[[Any], str] | None = None

    def started(self, value: Any) -> str:
        if self.shown is not None:
            return self.shown(value)
        if isinstance(value, (list, tuple)):
            text = ",".join(str(v) for v in value) if value else "(none)"
        elif isinstance(value, float):
            text = f"{value:g}"
        else:
            text = str(value)
        return f"with {self.flag} {text}"


def _plain(value: Any) -> Any:
    """JSON's view of a value (tuples as lists, 5 == 5.0), so recorded and given compare alike."""
    import json

    return json.loads(json.dumps(value))


def check_fixed(table: tuple[Fixed, ...], args: argparse.Namespace, record: dict, *,
                what: str = "run") -> None:
    """Refuse any flag of ``table`` given with a value other than the one ``record`` holds."""
    from gaitbot.errors import GaitbotError

    for row in table:
        value = getattr(args, row.attr)
        if value is None:
            continue
        want = row.recorded(record)
        if _plain(row.given(value)) != _plain(want):
            raise GaitbotError(f"{row.flag}: the {what} was started {row.started(want)}, and its settings are "
                               f"fixed; leave {row.flag} out with --resume, or start a new {what} with --out")


def check_grows(flag: str, given: int | None, target: int, what: str) -> None:
    """``--generations`` (or ``--seeds``) with ``--resume``: at least the recorded ``target``."""
    from gaitbot.errors import GaitbotError

    if given is not None and given < target:
        raise GaitbotError(f"{flag} {given}: {what} is already {target}, and {flag} may only grow; "
                           f"give more than {target} to extend it, or leave {flag} out")


def at_most(flag: str, value: int | None, maximum: int, why: str) -> None:
    """A count flag: refuse a value above ``maximum`` (a typo, not a plan), saying ``why``."""
    from gaitbot.errors import GaitbotError

    if value is not None and value > maximum:
        raise GaitbotError(f"{flag}: {value}; must be ≤ {maximum} ({why})")


def at_least(flag: str, value: int | None, minimum: int, default: str = "") -> None:
    """A count flag (``--threads``, ``--generations``): refuse a value below ``minimum``."""
    from gaitbot.errors import GaitbotError

    if value is not None and value < minimum:
        raise GaitbotError(f"{flag}: {value}; must be ≥ {minimum}" + (f" (default: {default})" if default else ""))
