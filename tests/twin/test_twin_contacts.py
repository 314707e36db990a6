"""Thesis physics: restitution through MuJoCo contact parameters, and a tolerance that changes nothing."""

import mujoco
import numpy as np
import pytest
from twin_rigs import drop_box_model

from gaitbot.twin import build_model, load_model, physics


def _bounce_ratio(model):
    """Drop the box; its vertical speed just after the first bounce over just before it."""
    data = mujoco.MjData(model)
    before = after = None
    touching = False
    while data.time < 2.0:
        vz = data.qvel[2]
        mujoco.mj_step(model, data)
        if data.nefc and not touching:  # first step in contact
            touching, before = True, vz
        elif touching and not data.nefc:  # contact over: moving up freely
            after = data.qvel[2]
            break
    assert before is not None and after is not None
    return after / -before


@pytest.mark.parametrize("body_e, what", [(physics.RESTITUTION_TORSO, "torso"), (physics.RESTITUTION_LEG, "leg"),
                                          (1.0, "floor alone")])
@pytest.mark.parametrize("height_m", [0.05, 0.3])
def test_bounce_ratio_matches_combined_restitution(body_e, what, height_m):
    target = physics.combined_restitution(body_e, physics.RESTITUTION_FLOOR)
    ratio = _bounce_ratio(drop_box_model(body_e, height_m=height_m))
    assert abs(ratio - target) <= 0.1, (what, ratio, target)


def test_combination_is_the_product():
    assert physics.combined_restitution(0.6, 0.9) == pytest.approx(0.54)
    assert physics.combined_restitution(0.3, 0.9) == pytest.approx(0.27)


def test_bounce_keeps_less_energy_than_it_had():
    # the negative solref form never gains energy: highest point after the bounce below the drop
    model = drop_box_model(1.0, height_m=0.3)
    data = mujoco.MjData(model)
    peak, bounced = 0.0, False
    while data.time < 1.5:
        mujoco.mj_step(model, data)
        bounced |= bool(data.nefc)
        if bounced:
            peak = max(peak, data.qpos[2] - 0.025)
    assert 0.0 < peak < 0.3 * 0.95


def test_box_at_rest_sits_at_its_true_height_with_the_tolerance_on():
    model = drop_box_model(physics.RESTITUTION_TORSO, height_m=0.0)
    assert (model.pair_gap == physics.DETECTION_TOLERANCE_M).all() and physics.DETECTION_TOLERANCE_M == 0.05
    data = mujoco.MjData(model)
    while data.time < 2.0:
        mujoco.mj_step(model, data)
    bottom = data.qpos[2] - 0.025
    assert abs(data.qvel[2]) < 1e-6
    # resting on the floor within the contact's static sink (g/k ≈ 0.4 mm), not hovering 5 cm up
    assert -1e-3 < bottom <= 0.0


def test_tolerance_detects_contacts_5cm_early_without_force():
    model = drop_box_model(physics.RESTITUTION_TORSO, height_m=0.03)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    assert data.ncon == 4  # the four bottom corners, 3 cm up, are already in the contact list
    assert data.nefc == 0  # but generate no constraint, hence no force
    far = drop_box_model(physics.RESTITUTION_TORSO, height_m=0.06)
    data = mujoco.MjData(far)
    mujoco.mj_forward(far, data)
    assert data.ncon == 0


@pytest.mark.parametrize("name", ["thesis-1", "thesis-2", "thesis-3"])
def test_creature_settles_standing_at_its_true_height(name):
    morph = load_model(name)
    model = build_model(morph)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    while data.time < 1.0:
        mujoco.mj_step(model, data)
    assert np.abs(data.qvel).max() < 1e-3
    assert data.qpos[2] == pytest.approx(morph.stand_height_m, abs=2e-3)


def test_world_options_are_the_thesis_world():
    model = build_model(load_model("thesis-1"))
    np.testing.assert_allclose(model.opt.gravity, [0, 0, -9.81])
    np.testing.assert_allclose(model.pair_friction[:, :2], 0.8)
    pose_steps = (1 / 3) / model.opt.timestep
    assert pose_steps == pytest.approx(round(pose_steps), abs=1e-9)  # a pose switch lands on a step
    assert 0.3 / model.opt.timestep == pytest.approx(round(0.3 / model.opt.timestep), abs=1e-9)
