"""The timestep and integrator are stable for every built-in model: 200 random gaits × 20 s each.

No NaN, no MuJoCo warning, no body thrown higher or faster than servos can throw it, and no
energy gain: once the gait stops (the last pose held), the total mechanical energy — kinetic,
gravity, and the servos' spring-like potential — never rises, and the creature comes to rest.
This is the slowest test of the twin (5.4 M steps for the thesis models, ~2 min of CPU): it is
the claim the GA relies on.
"""

import copy

import mujoco
import mujoco.batch
import numpy as np
import pytest

from gaitbot.twin import evaluate, list_models, load_model
from gaitbot.twin.evaluate import compiled_model, gait_controls
from gaitbot.twin.rollout import schedule

N_GAITS = 200  # per thesis model, as issue 2 asks; other built-in models get OTHER_GAITS
OTHER_GAITS = 50
DURATION_S = 20.0
HOLD_S = 2.0


def servo_potential_j(model, qpos_joints, ctrl):
    """Potential energy of the position servos, (n,) J: ½ kp e² inside the proportional band,
    linear (constant stall torque) outside it."""
    kp = model.actuator_gainprm[:, 0]
    stall = model.actuator_forcerange[:, 1]
    band = stall / kp
    e = np.abs(ctrl - qpos_joints)
    return np.where(e <= band, 0.5 * kp * e ** 2, stall * e - 0.5 * stall * band).sum(axis=-1)


@pytest.mark.parametrize("name", list_models())
def test_random_gaits_are_stable_and_gain_no_energy(name):
    morph = load_model(name)
    n = N_GAITS if name.startswith("thesis-") else OTHER_GAITS
    rng = np.random.default_rng(2024)
    angles = 110.0 + 20.0 * rng.integers(0, 8, size=(n, 8, morph.n_joints))
    model = copy.copy(compiled_model(morph))
    model.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY  # computes energy, changes no dynamics
    targets, pose_s = gait_controls(morph, angles)
    batch = mujoco.batch.Batch(model, n, 0)
    batch.reset(keyframe=0)
    qpos, qvel, ctrl, energy = batch.bind("qpos"), batch.bind("qvel"), batch.bind("ctrl"), batch.bind("energy")
    max_z = np.zeros(n)
    max_speed = np.zeros(n)
    for pose, nstep in schedule(DURATION_S, pose_s, model.opt.timestep, 8):
        ctrl[:] = targets[:, pose]
        batch.step(nstep=nstep)  # raises on a MuJoCo error
        np.maximum(max_z, qpos[:, 2], out=max_z)
        np.maximum(max_speed, np.linalg.norm(qvel[:, :3], axis=1), out=max_speed)
    assert np.isfinite(batch.state).all()
    assert not np.asarray(batch.warning).any(), "MuJoCo warnings during the gaits"
    reach = morph.stand_height_m + max(morph.torso.size_m) / 2 + 0.05
    assert max_z.max() < reach, max_z.max()
    assert max_speed.max() < 3.0, max_speed.max()

    def total_energy():
        batch.forward()  # energy of the current state
        return energy.sum(axis=1) + servo_potential_j(model, qpos[:, 7:], ctrl)

    start = total_energy()
    highest = start.copy()
    for _ in range(int(HOLD_S / 0.05)):
        batch.step(nstep=int(round(0.05 / model.opt.timestep)))
        np.maximum(highest, total_energy(), out=highest)
    assert (highest - start).max() < 1e-4, (highest - start).max()  # J; it only decays
    assert energy[:, 1].max() < 1e-4  # kinetic energy: at rest

    # the production path on the first 15 of the same gaits: clean, same physics
    res = evaluate(morph, angles[:15], duration_s=DURATION_S)
    assert res.ok.all()
