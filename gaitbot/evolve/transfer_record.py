"""Write a gait's transfer figure beside it: transfer.json and transfer.png (docs/transfer.md).

``gaitbot transfer`` and the end of every ``gaitbot evolve --robot`` run use this; ``gaitbot
report`` shows it and ``gaitbot deploy`` reads its summary.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Callable

from gaitbot.evolve.plot import plot_transfer
from gaitbot.evolve.replay import gait_body, gait_world
from gaitbot.files import write_json_atomic
from gaitbot.gait import Gait
from gaitbot.gait_transfer import TRANSFER_JSON, TRANSFER_PNG
from gaitbot.twin.transfer import SUITE_VERSION, TransferResult, transfer

# What ``gaitbot evolve --robot R`` means: "for this physical robot". Each agent is scored in
# K = 6 worlds drawn from the training suite's ranges (``Randomize.transfer``: the nominal twin
# always the first of them, the same worlds for every agent of a generation) and ranked by the
# worst of them, so a gait must walk in all of its sampled neighbourhood, not in one exact
# simulation; at the end the best is chosen on held-out worlds (evolve.held_out). Measured side
# by side (docs/transfer.md, thesis-2 on XL430s, 40 generations, seed 9, distance fitness):
# ranked by the lower quartile, the best went 1.19 m and kept p10 0.40 under transfer-v1 (a
# cliff at servo speed −15 %); ranked by the worst, 1.98 m and p10 0.63 (0.94 under the issue's
# seven one-factor perturbations). Which worlds: ``Randomize.transfer``'s docstring (issue 31).
ROBOT_EVALUATION = {"trials": 6, "randomize": "transfer", "rank": "min"}


def measure_transfer(gait_path: str | os.PathLike, *, samples: int = 64, seed: int = 0,
                     nthread: int | None = None, suite: str = SUITE_VERSION, backend: Any = None,
                     progress: Callable[[int, int], None] | None = None,
                     robot: str | os.PathLike | None = None) -> TransferResult:
    """The transfer figure of a gait file, on the body and servos its run scored it on
    (``evolve.replay.gait_body``), centred on the world it was evolved in (``gait_world``), over the gait's own duration (provenance, else 20 s).
    ``backend``: a ``backends.RayBackend`` to score on (None or local: here, ``nthread`` threads).
    ``robot``: a robot file instead: its body, its servos and, centring the suite, its ``[world]``
    (a fitted robot file's)."""
    gait = Gait.load(gait_path)
    world = None
    if robot is not None:
        from gaitbot.hil.servo_params import robot_twin_servos
        from gaitbot.robot import load_robot
        from gaitbot.twin.morphology import as_morphology

        model, servo_params = robot_twin_servos(robot)
        morph, world = as_morphology(model), dict(load_robot(robot).world)
    else:
        morph, servo_params = gait_body(gait, path=gait_path)
        world = gait_world(gait) or None  # a run evolved in a fitted world: centred on it
    duration_s = float(gait.provenance.get("duration_s", 20.0))
    runner = None
    if backend is not None and backend.name != "local":
        runner = backend.transfer_runner(morph, gait, servo_params=servo_params, duration_s=duration_s, seed=seed)
    return transfer(morph, gait, servo_params=servo_params, samples=samples, seed=seed, suite=suite,
                    duration_s=duration_s, nthread=nthread, run_chunks=runner, progress=progress, world=world)


def write_transfer(gait_path: str | os.PathLike, out_dir: str | os.PathLike | None = None, *,
                   samples: int = 64, seed: int = 0, nthread: int | None = None, suite: str = SUITE_VERSION,
                   backend: Any = None, progress: Callable[[int, int], None] | None = None,
                   robot: str | os.PathLike | None = None) -> tuple[TransferResult, Path, Path]:
    """Measure the gait file's transfer figure; write it to ``out_dir`` (default: beside the file).
    ``progress(done, total)``: the simulations, as ``twin.transfer.transfer``'s; ``robot`` as
    ``measure_transfer``'s."""
    out = Path(out_dir) if out_dir is not None else Path(gait_path).parent
    r = measure_transfer(gait_path, samples=samples, seed=seed, nthread=nthread, suite=suite, backend=backend,
                         progress=progress, robot=robot)
    data = r.to_dict()
    data["gait"] = str(gait_path)
    out.mkdir(parents=True, exist_ok=True)
    js = write_json_atomic(out / TRANSFER_JSON, data)
    png = plot_transfer(data, out / TRANSFER_PNG, title=f"{gait_path} ({r.suite})")
    return r, js, png
