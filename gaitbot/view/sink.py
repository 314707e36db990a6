"""The logging process behind ``DeployRecorder`` (``python -m gaitbot.view.sink``).

Reads, on stdin: one JSON header line (target, gait, robot, joints, schedule, ghost), then
lines ``r,<telemetry cells>``, ``t,<json [t_s, level, text]>`` and ``e,<json switch errors s>``;
says ``ready`` on stdout once the stream is open and the ghost logged. Rows are buffered and
sent as columns every ``FLUSH_S`` (a live viewer lags by that much, never more).
"""

from __future__ import annotations

import json
import os
import sys
import time

import numpy as np

from gaitbot.view import paths

FLUSH_S = 0.25


class RowLog:
    """Telemetry rows → joint series (commanded, present), load, pose events; sent in batches."""

    def __init__(self, rec, joints, schedule):
        self.rec, self.joints, self.schedule = rec, list(joints), schedule
        self.rows: list[list[float]] = []
        self.last_switch = -1

    def add(self, cells: list[str]) -> None:
        self.rows.append([float(c) if c else float("nan") for c in cells])

    def flush(self) -> None:
        import rerun as rr

        if not self.rows:
            return
        a = np.array(self.rows, dtype=float)
        self.rows = []
        n = len(self.joints)
        t = a[:, 0]
        times = [rr.TimeColumn(paths.TIMELINE, duration=t)]
        for k, j in enumerate(self.joints):
            self.rec.send_columns(paths.joint_path(j, paths.COMMANDED), indexes=times,
                                  columns=rr.Scalars.columns(scalars=a[:, 3 + k]))
            self.rec.send_columns(paths.joint_path(j, paths.PRESENT), indexes=times,
                                  columns=rr.Scalars.columns(scalars=a[:, 3 + n + k]))
            load = a[:, 3 + 2 * n + k]
            ok = ~np.isnan(load)
            if ok.any():
                self.rec.send_columns(paths.load_path(j), indexes=[rr.TimeColumn(paths.TIMELINE, duration=t[ok])],
                                      columns=rr.Scalars.columns(scalars=load[ok]))
        s = self.schedule
        switch = (a[:, 2] * s["n_poses"] + a[:, 1]).astype(int)  # the switch in force at each row
        new = sorted(set(int(i) for i in switch if i > self.last_switch))
        if new:
            self.last_switch = new[-1]
            self.rec.send_columns(paths.POSES, indexes=[rr.TimeColumn(paths.TIMELINE,
                                                                      duration=np.array(new) * s["period_s"])],
                                  columns=rr.TextLog.columns(text=[f"pose {i % s['n_poses']}, cycle {i // s['n_poses']}"
                                                                   for i in new], level=["INFO"] * len(new)))


def _ghost(rec, header) -> None:
    """The twin's replay of the same commands on the same timeline: 3D bodies and ``twin`` joint series."""
    from gaitbot.gait import Gait
    from gaitbot.twin.morphology import as_morphology
    from gaitbot.view.twin_log import log_replay

    gait = Gait.load(header["gait"])
    servo_params = None
    if header.get("robot"):
        from gaitbot.hil.servo_params import robot_twin_servos
        model, servo_params = robot_twin_servos(header["robot"])
        morph = as_morphology(model)
    else:
        from gaitbot.evolve.replay import gait_body
        morph, servo_params = gait_body(gait, path=header["gait"])
    s = header["schedule"]
    log_replay(rec, morph, gait, duration_s=s["n_switches"] * s["period_s"], servo_params=servo_params,
               pose_s=s["period_s"], series=paths.GHOST, commanded=False, pose_events=False)


def main() -> int:
    from pathlib import Path

    import rerun as rr

    from gaitbot.view.blueprint import default_blueprint
    from gaitbot.view.stream import Target, close_stream, open_stream
    from gaitbot.view.twin_log import log_text

    try:
        os.nice(10)  # the player comes first: this process only ever waits for it
    except OSError:
        pass
    header = json.loads(sys.stdin.buffer.readline())
    tg = header["target"]
    target = Target(record=Path(tg["record"]) if tg["record"] else None, view=tg["view"])
    rec = open_stream(target, header.get("application", "deploy"),
                      blueprint=default_blueprint(header["joints"], load=True))
    if rec is None:
        print("no display for --view and no --record", flush=True)
        return 0
    try:
        if header.get("ghost"):
            try:
                _ghost(rec, header)
            except Exception as exc:  # noqa: BLE001 - no ghost is a note, never a failed deploy
                log_text(rec, 0.0, f"no twin ghost: {exc}", "WARN")
        print("ready", flush=True)
        rows = RowLog(rec, header["joints"], header["schedule"])
        next_flush = time.monotonic() + FLUSH_S
        for raw in sys.stdin.buffer:
            kind, _, body = raw.decode().rstrip("\n").partition(",")
            if kind == "r":
                rows.add(body.split(","))
            elif kind == "t":
                rows.flush()
                t, level, text = json.loads(body)
                log_text(rec, float(t), text, level)
            elif kind == "e":
                errs = np.array(json.loads(body), dtype=float)
                if errs.size:
                    i = np.arange(errs.size)
                    rec.send_columns("timing/switch_error_ms",
                                     indexes=[rr.TimeColumn(paths.TIMELINE, duration=i * header["schedule"]["period_s"])],
                                     columns=rr.Scalars.columns(scalars=errs * 1000))
            if time.monotonic() >= next_flush:
                rows.flush()
                next_flush = time.monotonic() + FLUSH_S
        rows.flush()
    finally:
        close_stream(rec)
    return 0


if __name__ == "__main__":
    sys.exit(main())
