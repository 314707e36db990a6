"""``serve_robot``: the twin-driven emulator on a pty until Ctrl-C / SIGTERM (``gaitbot emulate --robot``).

Output, on ``out``: the pty path first (flushed, so a script can read it and connect); with
``faster`` the virtual clock's file next (``clock PATH``); on exit ``travelled X.XX m`` and
``upright yes`` / ``upright no``.
"""

from __future__ import annotations

import os
import signal
import sys
import tempfile
import threading
from pathlib import Path
from typing import Mapping, TextIO

from gaitbot.hil.clock import SharedClock
from gaitbot.hil.servo_params import load_servo_params
from gaitbot.hil.twin_servos import TwinServos
from gaitbot.robot import load_robot_and_calibration
from gaitbot.world import world_text


def serve_robot(robot_path: str | os.PathLike, *, calibration: str | os.PathLike | None = None,
                faster: bool = False, clock_path: str | os.PathLike | None = None, held: bool = False,
                baud: int | None = None, trace_path: str | os.PathLike | None = None,
                out: TextIO = sys.stdout, err: TextIO = sys.stderr,
                stop: threading.Event | None = None, world: Mapping[str, float] | None = None,
                seed: int = 0, watch=None) -> int:
    """Serve ``robot_path``'s servos, moved by its MuJoCo twin, on a new pty; returns the exit code 0.

    ``calibration``: how the servos are mounted on the twin (default: the robot's calibration
    file beside it). ``faster``: run on a virtual clock the client advances (lockstep, faster
    than real time; see ``gaitbot.hil.clock``), in ``clock_path`` (default a new temp file;
    printed on the second line). ``held``: the robot held in the air (for ``gaitbot
    identify``). ``baud``: bit/s (default the robot file's). ``trace_path``: write the torso
    trace CSV there on exit. ``stop``: an event that ends serving (tests; else SIGTERM/Ctrl-C).
    Servo parameters measured by ``gaitbot identify`` (the robot file's ``[servo_params]``) are used.
    ``world``: factors (``gaitbot.world``) that make the twin's world differ: the robot file's
    ``[world]`` with these replacing or adding to it (a hidden world to fit against); ``seed``:
    its sensor noise's. ``watch``: called with the ``TwinServos`` before serving; what it returns
    is ``close()``d at the end (``emulate --record/--view``: ``gaitbot.view.emulate.TwinWatch``).
    """
    cal = load_robot_and_calibration(robot_path, calibration)
    params = load_servo_params(robot_path, cal.robot.joint_names)
    clock = None
    made_clock = None
    if faster:
        if clock_path is None:
            fd, made = tempfile.mkstemp(prefix="gaitbot-clock-", suffix=".bin")
            os.close(fd)
            clock_path = made_clock = made
        clock = SharedClock(clock_path, create=not Path(clock_path).exists() or made_clock is not None)
    played = {**cal.robot.world, **(world or {})}
    twin = TwinServos(cal, clock=clock.now if clock else None, held=held, servo_params=params,
                      baud=baud, background=not faster, world=played, seed=seed)
    watcher = watch(twin) if watch is not None else None
    stop = stop or threading.Event()
    in_main = threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGTERM, lambda *_: stop.set()) if in_main else None
    try:
        path = twin.emulator.start_pty()
        print(path, file=out, flush=True)
        if clock is not None:
            print(f"clock {clock.path}", file=out, flush=True)
        r = cal.robot
        mode = "virtual clock (lockstep)" if faster else "real time"
        print(f"twin of {r.name} ({twin.morphology.name}{', held in the air' if held else ''}): "
              f"{len(r.joints)} {r.protocol.value} servos at {baud or r.baud} bit/s, {mode}"
              + (f", measured servo parameters for {', '.join(params)}" if params else "")
              + (f", world {world_text(twin.world)}" if twin.world else "")
              + "; Ctrl-C stops", file=err, flush=True)
        code = 0  # stopped by SIGTERM or ``stop``: a clean stop
        try:
            while not stop.wait(0.2):
                pass
        except KeyboardInterrupt:
            code = 130  # stopped by Ctrl-C, as every gaitbot command (emulate --servo too)
    finally:
        twin.close()
        with twin.lock:
            twin.sync()  # up to the clock's last time
        rep = twin.report()
        if watcher is not None:
            watcher.close()
        if trace_path is not None:
            twin.write_trace(trace_path)
        if old is not None:
            signal.signal(signal.SIGTERM, old)
        if clock is not None:
            clock.close()
        if made_clock is not None:
            os.unlink(made_clock)
    print(f"travelled {rep['travelled_m']:.2f} m", file=out, flush=True)
    print(f"upright {'yes' if rep['upright'] else 'no'}", file=out, flush=True)
    return code
