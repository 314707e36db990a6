"""``emulate --robot --record/--view``: the emulator's hidden world, the twin the servos live in,
watched while a client (deploy, identify, a test) drives it: bodies in 3D, every joint's goal and
present angle, load and temperature as the emulated servos report them.

A thread samples the twin ``FRAME_HZ`` times a second of the twin's clock (under the
emulator's lock, copies only) and sends what it gathered every ``SEND_S``; the emulator is a
test tool, so logging in its process is fine (deploy's own recorder is a separate process).
"""

from __future__ import annotations

import threading

import numpy as np

from gaitbot.view import paths
from gaitbot.view.blueprint import default_blueprint
from gaitbot.view.scene import Frames, log_shapes
from gaitbot.view.stream import Target, close_stream, open_stream

FRAME_HZ = 30.0
SEND_S = 0.5


class TwinWatch:
    """Watch a ``gaitbot.hil.twin_servos.TwinServos``; ``close()`` stops and finishes the file."""

    def __init__(self, target: Target, twin):
        self.twin = twin
        joints = twin.robot.joint_names
        self.rec = open_stream(target, "emulate", blueprint=default_blueprint(joints, load=True, temperature=True))
        self._stop = threading.Event()
        self._thread = None
        if self.rec is None:
            return
        log_shapes(self.rec, twin.model)
        self.frames = Frames(twin.model, joints)
        self.extra_t: list[float] = []
        self.load: list[np.ndarray] = []
        self.temp: list[np.ndarray] = []
        self._last_t = -1.0
        self._thread = threading.Thread(target=self._run, name="twin watch", daemon=True)
        self._thread.start()

    def sample(self) -> None:
        """One frame of the twin now (nothing when its clock has not moved a frame since the last)."""
        tw = self.twin
        with tw.lock:
            t = tw.steps * tw.dt_s
            if t - self._last_t < 1.0 / FRAME_HZ - 1e-9:
                return
            self._last_t = t
            self.frames.add(t, tw.data)
            self.load.append(tw.data.actuator_force[tw._act] / tw._stall * 100.0)
            self.temp.append(np.asarray(tw.temperature_c, dtype=float).copy())
            self.extra_t.append(t)

    def send(self) -> None:
        import rerun as rr

        self.frames.send(self.rec)
        if not self.extra_t:
            return
        times = [rr.TimeColumn(paths.TIMELINE, duration=np.asarray(self.extra_t))]
        load, temp = np.asarray(self.load), np.asarray(self.temp)
        for k, j in enumerate(self.twin.robot.joint_names):
            self.rec.send_columns(paths.load_path(j), indexes=times, columns=rr.Scalars.columns(scalars=load[:, k]))
            self.rec.send_columns(f"{paths.TEMPERATURE}/{paths.clean(j)}", indexes=times,
                                  columns=rr.Scalars.columns(scalars=temp[:, k]))
        self.extra_t, self.load, self.temp = [], [], []

    def _run(self) -> None:
        next_send = 0.0
        import time
        while not self._stop.wait(1.0 / FRAME_HZ / 2):
            self.sample()
            if time.monotonic() >= next_send:
                self.send()
                next_send = time.monotonic() + SEND_S

    def close(self) -> None:
        if self._thread is None:
            return
        self._stop.set()
        self._thread.join(timeout=5.0)
        self.sample()
        self.send()
        close_stream(self.rec)
        self._thread = None
