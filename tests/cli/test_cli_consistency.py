"""Every subcommand behaves alike (issue 17): --help, an unwritable output, a closed stdout, Ctrl-C.

The subcommands come from the argparse parser itself, so a new command is covered the day it
is registered: it must be classified below (long-running or not, and how to reach its output
check), or the classification test fails naming it. Each check runs the real CLI in a
subprocess (``python -m gaitbot``).
"""

import argparse
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from gaitbot.cli import build_parser

ROOT = Path(__file__).resolve().parents[2]
GAIT = str(ROOT / "tests" / "hil" / "data" / "thesis-1.gait.json")
ROBOT = str(ROOT / "calibration" / "thesis-1-xl430.robot.toml")
UNWRITABLE = "/proc/gaitbot-no-such-folder"   # not writable, not even for root
OUTPUT_FLAGS = ("--out", "--telemetry", "--trace")   # flags that name a file or folder a command writes
NOT_A_PORT = "/dev/gaitbot-no-such-port"


def subcommands() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def output_flag(parser: argparse.ArgumentParser) -> str | None:
    flags = {s for a in parser._actions for s in a.option_strings}
    return next((f for f in OUTPUT_FLAGS if f in flags), None)


COMMANDS = subcommands()

# What else each command with an output flag needs for the output check to be reached (it comes
# before any file is read that is not named here, and before any port is opened).
OUTPUT_ARGS = {
    "export-mjcf": ["thesis-1"],
    "evolve": ["--generations", "1"],
    "repertoire": ["--evaluations", "10"],
    "adapt": ["--repertoire", "runs/none"],
    "experiment": ["thesis"],
    "render": [GAIT],
    "report": ["runs/none"],
    "calibrate": ["--robot", ROBOT, "--port", NOT_A_PORT],
    "compare": ["telemetry.csv", "--robot", ROBOT],
    "deploy": [GAIT, "--robot", ROBOT, "--port", NOT_A_PORT],
    "emulate": ["--robot", ROBOT],
    "fit-twin": ["telemetry.csv", "--robot", ROBOT],
    "transfer": [GAIT],
    "bench-servo": ["sts3215", "--goal", "goal.csv", "--mass", "0.5", "--arm-mass", "0.1", "--length", "0.1"],
    "import-robot": [str(ROOT / "calibration" / "pupper12" / "pupper12.xml"), "--servo", "sts3215"],
    "identify": ["--bench", "xl330-m288", "--log", "log.json"],
}

# Long-running commands: how to start one, and the line (on stdout or stderr) that says it is
# running. Ctrl-C must end each with exit code 130.
LONG_RUNNING = {
    "evolve": (["--model", "thesis-1", "--generations", "1000", "--duration", "0.2", "--threads", "1",
                "--plot-every", "0", "--no-render", "--out", "{tmp}/run"], "stderr", "gen 1/1000"),
    "experiment": (["thesis", "--models", "thesis-1", "--generations", "1000", "--seeds", "1", "--duration",
                    "0.2", "--threads", "1", "--out", "{tmp}/exp"], "stderr", "gen 1/1000"),
    "emulate": (["--servo", "xl430-w250:1"], "stdout", "/dev/"),
    "emulate --robot": (["--robot", ROBOT], "stdout", "/dev/"),  # a variant: the twin-driven servos
    "fit-twin": ([str(ROOT / "tests" / "hil" / "data" / "thesis-1.hidden.telemetry.csv"), "--robot", ROBOT,
                  "--workers", "1", "--out", "{tmp}/fitted.robot.toml"], "stderr", "fitting the twin of"),
    "repertoire": (["--model", "thesis-1", "--evaluations", "100000", "--duration", "0.2", "--threads", "1",
                    "--out", "{tmp}/rep"], "stderr", "batch 1/"),
}
# Commands that end by themselves in seconds (or wait on hardware, which the tests do not have).
SHORT = {"models", "export-mjcf", "simulate", "render", "report", "check-model", "calibrate", "deploy",
         "compare", "identify", "ports", "scan", "upload", "board", "transfer", "rerecord", "bench-servo", "set-id",
         "import-robot", "adapt"}


def gaitbot(*args, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "gaitbot", *map(str, args)], capture_output=True, text=True,
                          timeout=kw.pop("timeout", 120), cwd=kw.pop("cwd", ROOT), **kw)


def test_every_command_is_classified():
    unclassified = sorted(set(COMMANDS) - set(LONG_RUNNING) - SHORT)
    assert not unclassified, f"add {unclassified} to LONG_RUNNING or SHORT in this file"
    assert not (set(LONG_RUNNING) & SHORT)
    missing = sorted(name for name, p in COMMANDS.items() if output_flag(p) and name not in OUTPUT_ARGS)
    assert not missing, f"add {missing} to OUTPUT_ARGS: they have an output flag"


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_help_works(command):
    p = gaitbot(command, "--help")
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith(f"usage: gaitbot {command}") and not p.stderr


@pytest.mark.parametrize("command", sorted(c for c, p in COMMANDS.items() if output_flag(p)))
def test_an_unwritable_output_is_one_line_and_exit_2(command, tmp_path):
    flag = output_flag(COMMANDS[command])
    target = f"{UNWRITABLE}/{'out' if command in ('evolve', 'experiment', 'repertoire') else 'out.png'}"
    if command == "export-mjcf":
        target = f"{UNWRITABLE}/m.xml"
    p = gaitbot(command, *OUTPUT_ARGS[command], flag, target, cwd=tmp_path)
    assert p.returncode == 2, (p.stdout, p.stderr)
    assert p.stderr.count("\n") == 1 and "Traceback" not in p.stderr, p.stderr
    assert f"error: {flag} {target}: " in p.stderr and "not writable" in p.stderr
    assert list(tmp_path.iterdir()) == []                      # nothing made on the way


# Options whose default is None but means something a user must be told (issue 29).
DEFAULT_NAMED = {("adapt", "--threads"), ("evolve", "--threads"), ("scan", "--baud"), ("emulate", "--baud"),
                 ("set-id", "--baud")}


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_every_default_is_stated_in_the_help(command):
    quiet = (argparse._HelpAction, argparse._VersionAction, argparse._StoreTrueAction, argparse._StoreFalseAction)
    unstated = [a.option_strings[0] for a in COMMANDS[command]._actions
                if a.option_strings and a.help not in (None, argparse.SUPPRESS) and not isinstance(a, quiet)
                and (a.default not in (None, [], False) or (command, a.option_strings[0]) in DEFAULT_NAMED)
                and "default" not in a.help]
    assert not unstated, f"gaitbot {command}: say the default in the help of {unstated}"


def closed_stdout(*args, cwd=ROOT) -> subprocess.CompletedProcess:
    """Run with stdout a pipe whose reader is already gone: every write fails with EPIPE."""
    r, w = os.pipe()
    os.close(r)
    try:
        return subprocess.run([sys.executable, "-m", "gaitbot", *map(str, args)], stdout=w,
                              stderr=subprocess.PIPE, text=True, timeout=300, cwd=cwd)
    finally:
        os.close(w)


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_help_into_a_closed_pipe_is_quiet(command):
    p = closed_stdout(command, "--help")
    assert p.returncode in (0, 141) and p.stderr == "", p.stderr   # argparse itself ignores the closed pipe


@pytest.mark.parametrize("args", [
    ("simulate", GAIT, "--duration", "0.5"),
    ("deploy", GAIT, "--robot", ROBOT, "--dry-run"),
    ("models",),
    ("export-mjcf", "thesis-1", "--out", "-"),
], ids=lambda a: a[0])
def test_output_into_a_closed_pipe_exits_141_without_a_traceback(args):
    p = closed_stdout(*args)
    assert p.returncode == 141, p.stderr
    assert p.stderr == "", p.stderr


@pytest.mark.parametrize("command", [c
                                     for c in sorted(LONG_RUNNING)])
def test_ctrl_c_exits_130(command, tmp_path):
    args, stream, running = LONG_RUNNING[command]
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    p = subprocess.Popen([sys.executable, "-m", "gaitbot", command.split()[0], *args], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    try:
        watched = p.stdout if stream == "stdout" else p.stderr
        seen = []
        for line in watched:                   # blocks until the command says it is running
            seen.append(line)
            if running in line:
                break
        assert any(running in line for line in seen), "".join(seen)
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert "Traceback" not in err, err
    assert p.returncode == 130, err
