"""Deploy's recorder: telemetry rows piped to a logging process, so the play loop pays one
non-blocking pipe write per row and nothing else.

    rec = DeployRecorder(target, gait_path=..., robot_path=..., schedule=p.schedule, joints=...)
    deploy(p, port, on_row=rec.row, say=...)          # the deploy floor knows only a callback
    rec.finish(result)

Why a process, not a thread: Rerun's logging calls hold the GIL while they build their arrow
arrays, and a thread holding it when a pose switch is due delays the switch (by up to the
interpreter's 5 ms switch interval); a second process touches nothing of the player. The
child (``python -m gaitbot.view.sink``) imports Rerun and MuJoCo, replays the same commands
in the twin (the ghost) and says ``ready`` before the play starts, so none of that happens
while the servos move.

A row that finds the pipe full (the child fell behind by ~64 KiB, some hundreds of rows) is
dropped, counted, and reported — never waited for. The numbers logged are the telemetry CSV's
own cells, parsed in the child, so a recording and its telemetry.csv agree exactly.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from typing import Sequence

from gaitbot.errors import GaitbotError
from gaitbot.view.stream import Target

#: Seconds the child may take to import Rerun and MuJoCo and replay the ghost before the play.
READY_TIMEOUT_S = 180.0
#: Seconds the child may take to write the rest of the recording after the play.
FINISH_TIMEOUT_S = 120.0


class DeployRecorder:
    """The parent side: spawn the sink, hand it rows and events. ``dropped``: rows the pipe refused."""

    def __init__(self, target: Target, *, gait_path, robot_path, calibration_path=None, schedule,
                 joints: Sequence[str], ghost: bool = True, application: str = "deploy"):
        header = {"target": {"record": str(target.record) if target.record else None, "view": target.view},
                  "gait": str(gait_path), "robot": str(robot_path) if robot_path else None,
                  "calibration": str(calibration_path) if calibration_path else None,
                  "joints": list(joints), "ghost": bool(ghost), "application": application,
                  "schedule": {"n_poses": schedule.n_poses, "period_s": schedule.period_s,
                               "n_switches": schedule.n_switches}}
        self.dropped = 0
        self.last_t_s = 0.0
        self.rows = 0
        self._proc = subprocess.Popen([sys.executable, "-m", "gaitbot.view.sink"], stdin=subprocess.PIPE,
                                      stdout=subprocess.PIPE, text=False)
        self._fd = self._proc.stdin.fileno()
        self._write_all(json.dumps(header).encode() + b"\n")
        line = self._read_line(READY_TIMEOUT_S)
        if line.strip() != b"ready":
            self._proc.kill()
            self._proc.wait()
            raise GaitbotError(f"--record/--view: the recorder did not start ({line.decode(errors='replace').strip() or 'no reply'}); "
                               "run without --record/--view, or see the message above")
        os.set_blocking(self._fd, False)

    def _read_line(self, timeout_s: float) -> bytes:
        import select

        r, _, _ = select.select([self._proc.stdout], [], [], timeout_s)
        return self._proc.stdout.readline() if r else b""

    def _write_all(self, data: bytes) -> None:
        os.set_blocking(self._fd, True)
        try:
            view = memoryview(data)
            while view:
                n = os.write(self._fd, view)
                view = view[n:]
        except BrokenPipeError:
            pass

    def _send(self, line: str) -> bool:
        """One line, whole or not at all (a pipe write under PIPE_BUF is atomic); False when refused."""
        try:
            os.write(self._fd, line.encode())
            return True
        except (BlockingIOError, BrokenPipeError):
            return False

    def row(self, cells: Sequence[str]) -> None:
        """A telemetry row as the CSV has it (``t_s, pose, cycle, cmd…, present…, load…`` cells)."""
        self.last_t_s = float(cells[0])
        if self._send("r," + ",".join(cells) + "\n"):
            self.rows += 1
        else:
            self.dropped += 1

    def text(self, text: str, level: str = "INFO", t_s: float | None = None) -> None:
        """A line for the event log (what the command says; faults as ERROR), at ``t_s`` or the last row's time."""
        t = self.last_t_s if t_s is None else t_s
        self._send("t," + json.dumps([t, level, text]) + "\n")

    def finish(self, result=None) -> int:
        """Send the stop (reason, message, switch timing errors), close, wait for the file. Returns rows dropped."""
        if result is not None:
            from gaitbot.deploy.stop import FAULTS, FINISHED
            t0 = result.t0_s
            t = (result.fault_s - t0) if result.fault_s is not None and t0 is not None else self.last_t_s
            level = "INFO" if result.reason == FINISHED else "ERROR" if result.reason in FAULTS else "WARN"
            self._write_all(("t," + json.dumps([t, level, f"stopped: {result.reason}: {result.message}"]) + "\n").encode())
            errs = [float(e) for e in result.switch_errors_s]
            self._write_all(("e," + json.dumps(errs) + "\n").encode())
        self.close()
        return self.dropped

    def close(self) -> None:
        if self._proc.poll() is not None:
            return
        try:
            self._proc.stdin.close()
        except OSError:
            pass
        try:
            self._proc.wait(timeout=FINISH_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()
