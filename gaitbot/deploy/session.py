"""One deployment from files, as ``gaitbot deploy`` runs it: load, check, (dry run or) open, play, close.

Everything that can be refused is refused before the port is opened: the gait file, the
robot file, the calibration, the gait against the robot (model, joints), every pose's ticks
against the soft limits, the schedule options and the telemetry file's folder.

Telemetry (our choice): by default a CSV next to the gait file named
``<gait stem>.telemetry-<UTC time>.csv`` (a new file per run, so no run overwrites another);
``telemetry_path`` sets it, ``telemetry=False`` turns it off.
"""

from __future__ import annotations

import datetime as _dt
import os
from pathlib import Path
from typing import Callable

from gaitbot.deploy.plan import Plan, plan
from gaitbot.deploy.player import play
from gaitbot.deploy.stop import PlayResult
from gaitbot.deploy.telemetry import TelemetryWriter
from gaitbot.errors import GaitbotError
from gaitbot.gait import Gait
from gaitbot.robot import load_robot_and_calibration


def default_telemetry_path(gait_path: str | os.PathLike, *, now: _dt.datetime | None = None) -> Path:
    """``runs/x/best.json`` → ``runs/x/best.telemetry-20261213T101500Z.csv`` (UTC)."""
    now = now or _dt.datetime.now(_dt.timezone.utc)
    p = Path(gait_path)
    return p.with_name(f"{p.stem}.telemetry-{now.strftime('%Y%m%dT%H%M%SZ')}.csv")


def prepare(gait_path: str | os.PathLike, robot_path: str | os.PathLike, *,
            calibration_path: str | os.PathLike | None = None, tempo: float = 1.0,
            cycles: int | None = None, duration_s: float | None = None, force: bool = False) -> Plan:
    """Load and check the gait, robot and calibration files; the plan. Opens no port."""
    gait = Gait.load(gait_path)
    cal = load_robot_and_calibration(robot_path, calibration_path)
    return plan(gait, cal, tempo=tempo, cycles=cycles, duration_s=duration_s, force=force)


def bus_opener(robot, port: str, *, latency_ms: float | None = None, open_bus=None) -> Callable[[], object]:
    """A function that opens ``port`` for ``robot``'s servos (protocol, baud, ids, adapter latency;
    ``latency_ms`` None: the catalog default; ``open_bus`` default ``gaitbot.servo.bus.open_bus``).
    A player calls it again to reopen a lost port, only to turn torque off."""
    if open_bus is None:
        from gaitbot.servo.bus import open_bus
    if latency_ms is None:
        from gaitbot.servo.catalog import DEFAULT_LATENCY_MS as latency_ms

    def _open():
        return open_bus(port, protocol=robot.protocol, baud=robot.baud, servos=robot.servos, latency_ms=latency_ms)
    return _open


def deploy(p: Plan, port: str, *, on_exit: str = "relax", telemetry_path: str | os.PathLike | None = None,
           latency_ms: float | None = None, say: Callable[[str], None] = print, open_bus=None,
           on_row: Callable[[list[str]], None] | None = None, **play_kw) -> PlayResult:
    """Open ``port`` for ``p``'s robot, play, close. ``open_bus`` defaults to ``gaitbot.servo.bus.open_bus``.

    ``telemetry_path`` None: no telemetry file. ``on_row``: called with every telemetry row's
    cells (``TelemetryWriter``), with or without a file (``--record``). The bus is reopened once after a lost port, only to
    turn torque off.
    """
    writer = None
    if telemetry_path is not None:
        tp = Path(telemetry_path)
        if not tp.parent.is_dir() or not os.access(tp.parent, os.W_OK):
            raise GaitbotError(f"telemetry: cannot write in {tp.parent}; pass --telemetry FILE in a writable "
                               "folder or --no-telemetry")
    robot = p.robot
    _open = bus_opener(robot, port, latency_ms=latency_ms, open_bus=open_bus)
    bus = _open()
    try:
        if telemetry_path is not None or on_row is not None:
            writer = TelemetryWriter(telemetry_path, robot.joint_names, on_row=on_row)
        return play(p, bus, on_exit=on_exit, telemetry=writer, say=say, reopen=_open, **play_kw)
    finally:
        if writer is not None:
            writer.close()
        try:
            bus.close()
        except Exception:  # noqa: BLE001 - the port may be gone; closing is best effort
            pass
