"""Helpers for the hil tests: the twin-driven emulator as a subprocess, robots in a temp folder."""

from __future__ import annotations

import dataclasses
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np

from gaitbot.hil.clock import SharedClock
from gaitbot.robot import Calibration, load_robot_and_calibration

REPO = Path(__file__).resolve().parents[2]
CALIBRATION = REPO / "calibration"
DATA = Path(__file__).resolve().parent / "data"
#: Reply timeout allowance for the tests' pty links: the machine running CI may be loaded.
LATENCY_MS = 60.0


def copy_robot(name: str, dest: Path) -> Path:
    """Copy calibration/NAME.robot.toml and its calibration into ``dest``; the robot file's path."""
    dest.mkdir(parents=True, exist_ok=True)
    for suffix in (".robot.toml", ".calibration.toml"):
        shutil.copy(CALIBRATION / f"{name}{suffix}", dest / f"{name}{suffix}")
    return dest / f"{name}.robot.toml"


def mirrored_calibration(robot_path: Path, joint: str, out: Path) -> Path:
    """A calibration like the robot's but with ``joint``'s direction flipped: a mirrored servo
    that was never calibrated. Written to ``out``."""
    cal = load_robot_and_calibration(robot_path)
    joints = list(cal.joints)
    k = cal.robot.joint_names.index(joint)
    joints[k] = dataclasses.replace(joints[k], direction=-joints[k].direction)
    return Calibration(cal.robot, tuple(joints)).save(out)


class EmulatorProcess:
    """``python -m gaitbot.hil ROBOT --faster`` (or real time) in a subprocess."""

    def __init__(self, robot: Path, *, tmp: Path, faster: bool = True, held: bool = False,
                 calibration: Path | None = None) -> None:
        self.trace_path = tmp / "trace.csv"
        cmd = [sys.executable, "-m", "gaitbot.hil", str(robot), "--trace", str(self.trace_path)]
        self.clock = None
        if faster:
            clock_path = tmp / "clock.bin"
            self.clock = SharedClock(clock_path, create=True, start_s=1000.0)
            cmd += ["--faster", "--clock", str(clock_path)]
        if held:
            cmd.append("--held")
        if calibration is not None:
            cmd += ["--calibration", str(calibration)]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO,
                                     env={**os.environ, "PYTHONUNBUFFERED": "1"})
        line = self.proc.stdout.readline().strip()
        if not line.startswith("/dev/"):
            self.proc.kill()
            raise AssertionError(f"emulator did not print a pty path first: {line!r} {self.proc.stderr.read()}")
        self.port = line
        if faster:
            assert self.proc.stdout.readline().startswith("clock ")

    @property
    def now(self):
        return self.clock.now if self.clock else None

    def stop(self, timeout_s: float = 20.0) -> dict:
        """SIGTERM, wait; the exit lines parsed: travelled_m, upright, returncode, and the trace."""
        self.proc.send_signal(signal.SIGTERM)
        out, err = self.proc.communicate(timeout=timeout_s)
        if self.clock:
            self.clock.close()
        got = {"returncode": self.proc.returncode, "stdout": out, "stderr": err}
        for line in out.splitlines():
            if line.startswith("travelled "):
                got["travelled_m"] = float(line.split()[1])
            if line.startswith("upright "):
                got["upright"] = line.split()[1] == "yes"
        from gaitbot.hil.twin_servos import read_trace

        got["trace"] = read_trace(self.trace_path) if self.trace_path.exists() else np.zeros((0, 6))
        return got

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


class VirtualClock:
    """A clock that moves only when slept on: an in-process deploy in lockstep with the twin."""

    def __init__(self, start_s: float = 1000.0) -> None:
        self.t = start_s

    def now(self) -> float:
        return self.t

    def sleep(self, dt_s: float) -> None:
        if dt_s > 0:
            self.t += dt_s


def deploy_on_world(robot: Path, gait: Path, *, world: dict, duration_s: float, telemetry: Path | None = None):
    """``gaitbot deploy`` of ``gait`` for ``duration_s`` to the twin-driven emulator playing
    ``world`` (in memory, virtual clock: deterministic); returns (PlayResult, the emulator's report)."""
    from gaitbot.deploy.session import deploy, prepare
    from gaitbot.hil.twin_servos import TwinServos
    from gaitbot.servo.bus import open_bus

    cal = load_robot_and_calibration(robot)
    clock = VirtualClock()
    twin = TwinServos(cal, clock=clock.now, background=False, world=world)
    plan = prepare(gait, robot, duration_s=duration_s)
    result = deploy(plan, "memory", telemetry_path=telemetry, say=lambda s: None, clock=clock.now,
                    sleep=clock.sleep, open_bus=lambda port, **kw: open_bus(port_handler=twin.emulator.memory_port(), **kw))
    with twin.lock:
        twin.sync()
    return result, twin.report()
