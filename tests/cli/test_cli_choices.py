"""The command line's ``choices=`` and defaults are the library's tables, not copies that drift.

A command module imports only argparse at the top (docs/DEVELOPING.md: ``gaitbot --help`` loads
no MuJoCo), so its choices are written out there; this test ties each one to the table in the
library that owns the fact, and fails on a ``choices=`` it does not know (classify it here).
"""

from __future__ import annotations

import argparse
import re

from gaitbot.cli import build_parser
from gaitbot.deploy.stop import ON_EXIT
from gaitbot.evolve.backends import BACKENDS
from gaitbot.evolve.cmaes import ALGORITHMS
from gaitbot.evolve.ga import THESIS_GENERATIONS
from gaitbot.servo.catalog import Protocol
from gaitbot.servo.law import SERVO_MODELS
from gaitbot.twin.fitness import FITNESS_VERSIONS, PLAIN_KINDS
from gaitbot.twin.importer import COLLISION_MODES
from gaitbot.twin.trials import RANKS

PROTOCOLS = tuple(p.value for p in Protocol)

#: (command, option) → the library's table its choices must equal (as a set: order is the help's)
TABLES = {
    ("evolve", "--algorithm"): ALGORITHMS,
    ("evolve", "--fitness"): tuple(FITNESS_VERSIONS),
    ("evolve", "--backend"): BACKENDS,
    ("evolve", "--rank"): RANKS,
    ("simulate", "--fitness"): tuple(FITNESS_VERSIONS),
    ("experiment", "--fitness"): PLAIN_KINDS,   # an experiment's runs are plain evaluations
    ("experiment", "--backend"): BACKENDS,
    ("experiment", "name"): ("thesis",),        # the one experiment design (gaitbot.evolve.experiment)
    ("transfer", "--backend"): BACKENDS,
    ("deploy", "--on-exit"): ON_EXIT,
    ("set-id", "--protocol"): PROTOCOLS,
    ("scan", "--protocol"): PROTOCOLS,
    ("bench-servo", "--servo-model"): SERVO_MODELS,
    ("import-robot", "--collision"): COLLISION_MODES,
    ("board", "action"): ("play", "stop", "status"),  # the board command's own verbs
}


def _choices() -> dict[tuple[str, str], tuple]:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    found = {}
    for command, p in sub.choices.items():
        for a in p._actions:
            if a.choices is not None and not isinstance(a, argparse._SubParsersAction):
                found[(command, a.option_strings[0] if a.option_strings else a.dest)] = tuple(a.choices)
    return found


def test_every_choices_list_is_tied_to_a_library_table():
    found = _choices()
    assert set(found) == set(TABLES), f"classify in TABLES: {sorted(set(found) ^ set(TABLES))}"


def test_the_command_line_choices_are_the_library_tables():
    wrong = {k: (v, TABLES[k]) for k, v in _choices().items() if set(v) != set(TABLES[k])}
    assert not wrong, f"the CLI's choices differ from the library's: {wrong}"


def test_the_default_generations_in_the_help_are_the_library_default():
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for command in ("evolve", "experiment"):
        text = next(a.help for a in sub.choices[command]._actions if "--generations" in a.option_strings)
        assert re.search(r"default (\d+)", text).group(1) == str(THESIS_GENERATIONS), command
