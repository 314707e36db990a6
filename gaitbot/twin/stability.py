"""The step an imported body is stable at (``gaitbot import-robot``; issue 31).

The thesis's 1/450 s is a setting of the thesis's world, kept exactly for its box creatures
(``physics.TIMESTEP_S``). An imported body may run at a longer step if it is stable there:
``stable_timestep`` tries ``CANDIDATE_STEPS`` longest first and takes the first at which
``STABILITY_GAITS`` random gaits of its grid, played ``STABILITY_S`` seconds each through the
twin's schedule, all pass the checks of the twin's stability test
(tests/twin/test_twin_stability.py): no MuJoCo warning, a finite state, no body thrown higher
than ``THROW_HEIGHTS`` of its standing height above it, none moving faster than
``MAX_SPEED_M_S``. Both candidates divide the thesis's pose period of 1/3 s (150 and 75 steps).

Measured on the imported pupper (24 random gaits × 20 s, distances): 1/225 s against 1/450 s
moves a gait's distance by a median 12 % (correlation 0.90), about twice what halving 1/450 s
moves it (6 %, 0.94), and costs half the steps; 1/150 s was stable but moved distances by a
median 24 % (correlation 0.21), so it is not a candidate. Every evolved gait's transfer
figure still plays it at half its step (transfer-v2's ``timestep`` factor, 1/450 s here).
"""

from __future__ import annotations

import numpy as np

from gaitbot.twin import physics

CANDIDATE_STEPS = (2 * physics.TIMESTEP_S, physics.TIMESTEP_S)  # 1/225 s, then the thesis's 1/450 s
STABILITY_GAITS = 24
STABILITY_S = 20.0
THROW_HEIGHTS = 2.0  # a body thrown more than twice its standing height above it is unstable
MAX_SPEED_M_S = 3.0  # as the twin's stability test: no servo throws a small robot this fast
SEED = 2024


def random_gait_angles(levels_deg, n: int, seed: int = SEED) -> np.ndarray:
    """``n`` random gaits of 8 poses on each joint's grid, (n, 8, n_joints) degrees."""
    levels = np.asarray(levels_deg, dtype=float)  # (n_joints, n_levels)
    idx = np.random.default_rng(seed).integers(0, levels.shape[1], size=(n, 8, levels.shape[0]))
    return levels[np.arange(levels.shape[0])[None, None, :], idx]


def stability_problem(mj_model, morph, *, gaits: int = STABILITY_GAITS, duration_s: float = STABILITY_S,
                      nthread: int | None = None) -> str | None:
    """What goes wrong when random gaits play on ``mj_model`` (a compiled twin of ``morph``); None: stable."""
    import mujoco
    import mujoco.batch

    from gaitbot.twin.evaluate import default_nthread, gait_controls
    from gaitbot.twin.rollout import schedule

    angles = random_gait_angles(morph.levels_deg(8), gaits)
    targets, pose_s = gait_controls(morph, angles)
    batch = mujoco.batch.Batch(mj_model, gaits, max(1, min(gaits, nthread or default_nthread())))
    batch.reset(keyframe=mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_KEY, "home"))
    qpos, qvel, ctrl = batch.bind("qpos"), batch.bind("qvel"), batch.bind("ctrl")
    z0 = qpos[:, 2].copy()
    top = z0.copy()
    speed = np.zeros(gaits)
    for pose, nstep in schedule(duration_s, pose_s, mj_model.opt.timestep, 8):
        ctrl[:] = targets[:, pose]
        try:
            batch.step(nstep=nstep)
        except mujoco.batch.SimulationError as exc:
            return f"MuJoCo stopped {len(exc.ids)} of {gaits} random gaits"
        np.maximum(top, qpos[:, 2], out=top)
        np.maximum(speed, np.linalg.norm(qvel[:, :3], axis=1), out=speed)
    if np.asarray(batch.warning).any() or not np.isfinite(batch.state).all():
        return "MuJoCo warned (or the state went non-finite) during random gaits"
    if (top - z0).max() > THROW_HEIGHTS * morph.stand_height_m:
        return f"a random gait threw the body {(top - z0).max():.2f} m up"
    if speed.max() > MAX_SPEED_M_S:
        return f"a random gait moved the body at {speed.max():.1f} m/s"
    return None


def stable_timestep(body, *, nthread: int | None = None) -> tuple[float, list[str]]:
    """The longest of ``CANDIDATE_STEPS`` an imported ``body`` is stable at, and one line per step tried."""
    from dataclasses import replace

    from gaitbot.twin.body_build import body_spec

    notes = []
    for step in CANDIDATE_STEPS:
        trial = replace(body, timestep_s=step)
        problem = stability_problem(body_spec(trial).compile(), trial, nthread=nthread)
        if problem is None or step == physics.TIMESTEP_S:
            verdict = "stable" if problem is None else f"kept though {problem}"
            notes.append(f"timestep 1/{1 / step:.0f} s: {verdict} ({STABILITY_GAITS} random gaits × {STABILITY_S:g} s"
                         f"{', the thesis step' if step == physics.TIMESTEP_S else ', half the thesis steps'}); "
                         "written to the body file as timestep_s")
            return step, notes
        notes.append(f"timestep 1/{1 / step:.0f} s: not stable ({problem}); trying a shorter one")
    raise AssertionError("unreachable: the thesis step ends the list")
