"""Batched evaluate: bit-exact against a plain mj_step loop, deterministic, validated inputs."""

import mujoco
import numpy as np
import pytest

from gaitbot.errors import GaitbotError
from gaitbot.gait import Gait
from gaitbot.twin import FITNESS_VERSIONS, EvalResult, build_model, evaluate, load_model
from gaitbot.twin.build import angle_to_qpos_rad
from gaitbot.twin.evaluate import SAMPLE_S
from gaitbot.twin.rollout import schedule


def random_angles(rng, n, n_joints, n_poses=8):
    return 110.0 + 20.0 * rng.integers(0, 8, size=(n, n_poses, n_joints))


def plain_loop(morph, angles_deg, *, duration_s, pose_s=1 / 3):
    """What a newcomer writes: one MjData, mj_step per step, the pose looked up every step."""
    model = build_model(morph)
    data = mujoco.MjData(model)
    out = []
    n_steps = round(duration_s / model.opt.timestep)
    for table in angles_deg:
        mujoco.mj_resetDataKeyframe(model, data, 0)
        mujoco.mj_forward(model, data)
        start = data.qpos[:3].copy()
        targets = angle_to_qpos_rad(table)
        for step in range(n_steps):
            pose = int(round(step * model.opt.timestep / pose_s * 1e9) // 1e9) % len(table)
            data.ctrl[:] = targets[pose]
            mujoco.mj_step(model, data)
        out.append((start, data.qpos[:7].copy()))
    return out


def test_bit_identical_to_a_plain_mj_step_loop():
    morph = load_model("thesis-1")
    angles = random_angles(np.random.default_rng(7), 3, morph.n_joints)
    res = evaluate(morph, angles, duration_s=1.5, nthread=2)
    for i, (start, end) in enumerate(plain_loop(morph, angles, duration_s=1.5)):
        d = end[:2] - start[:2]
        assert res.distance_m[i] == np.hypot(d[0], d[1])  # exact, not approx
        assert res.forward_m[i] == d[0]
        np.testing.assert_array_equal(res.final_pos_m[i], end[:3])


def test_same_bits_whatever_the_thread_count_and_batch():
    morph = load_model("thesis-3")
    angles = random_angles(np.random.default_rng(3), 15, morph.n_joints)
    full = evaluate(morph, angles, duration_s=2.0, nthread=2)
    one = evaluate(morph, angles, duration_s=2.0, nthread=1)
    alone = evaluate(morph, angles[[9]], duration_s=2.0)
    shuffled = evaluate(morph, angles[::-1], duration_s=2.0, nthread=2)
    for field in ("fitness", "forward_m", "min_height_m", "up_z", "final_pos_m"):
        np.testing.assert_array_equal(getattr(full, field), getattr(one, field))
        np.testing.assert_array_equal(getattr(full, field)[[9]], getattr(alone, field))
        np.testing.assert_array_equal(getattr(full, field), getattr(shuffled, field)[::-1])
    assert len(set(full.fitness.tolist())) == 15  # the gaits do differ


def test_result_shapes_and_meaning():
    morph = load_model("thesis-2")
    angles = random_angles(np.random.default_rng(1), 4, morph.n_joints)
    angles[0] = 180.0  # standing still
    res = evaluate(morph, angles, duration_s=2.0, fitness="forward")
    assert isinstance(res, EvalResult) and len(res) == 4
    for field in ("fitness", "distance_m", "forward_m", "upright", "min_height_m", "up_z", "ok"):
        assert getattr(res, field).shape == (4,), field
    assert res.fitness.dtype == np.float64 and res.upright.dtype == bool
    assert res.final_pos_m.shape == (4, 3)
    assert res.fitness_kind == "forward" and res.fitness_version == FITNESS_VERSIONS["forward"] == "forward-v1"
    np.testing.assert_array_equal(res.fitness, res.forward_m)
    assert (np.abs(res.forward_m) <= res.distance_m + 1e-15).all()
    assert res.ok.all()
    # the creature that stands still stays put, upright, at its standing height
    assert res.distance_m[0] < 1e-4 and res.upright[0] and res.up_z[0] > 0.9999
    assert res.min_height_m[0] == pytest.approx(morph.stand_height_m, abs=2e-3)
    assert (res.min_height_m <= morph.stand_height_m + 1e-9).all()
    dist = evaluate(morph, angles, duration_s=2.0)
    assert dist.fitness_version == "distance-v1"
    np.testing.assert_array_equal(dist.fitness, res.distance_m)


def test_gaits_and_angle_arrays_give_the_same_numbers():
    morph = load_model("thesis-1")
    angles = random_angles(np.random.default_rng(5), 2, morph.n_joints)
    gaits = [Gait(model=morph.name, joints=morph.joint_names, angles_deg=a) for a in angles]
    a = evaluate(morph, angles, duration_s=1.0)
    g = evaluate("thesis-1", gaits, duration_s=1.0)
    np.testing.assert_array_equal(a.fitness, g.fitness)


def test_pose_period_changes_the_outcome_and_is_respected():
    morph = load_model("thesis-1")
    angles = random_angles(np.random.default_rng(2), 2, morph.n_joints)
    a = evaluate(morph, angles, duration_s=1.0, pose_s=1 / 3)
    b = evaluate(morph, angles, duration_s=1.0, pose_s=0.3)
    assert not np.array_equal(a.fitness, b.fitness)
    gait = Gait(model=morph.name, joints=morph.joint_names, angles_deg=angles[0], pose_s=0.3)
    np.testing.assert_array_equal(evaluate(morph, [gait], duration_s=1.0).fitness, b.fitness[:1])


def test_schedule_switches_poses_on_exact_steps():
    blocks = schedule(2.0, 1 / 3, 1 / 450, 8)
    assert sum(n for _, n in blocks) == 900
    starts, step = {}, 0
    for pose, n in blocks:
        starts.setdefault((pose, step // 1200), step)
        step += n
    # pose k begins at step 150 k; a block never exceeds the sampling period
    poses_in_order, step = [], 0
    for pose, n in blocks:
        if not poses_in_order or poses_in_order[-1][0] != pose:
            poses_in_order.append((pose, step))
        step += n
    assert poses_in_order == [(k % 8, 150 * k) for k in range(6)]
    assert max(n for _, n in blocks) <= round(SAMPLE_S * 450)
    # 0.25 s poses on a 1/450 s step: each switch at the nearest step
    poses, step = [], 0
    for pose, n in schedule(1.0, 0.25, 1 / 450, 8):
        if not poses or poses[-1][0] != pose:
            poses.append((pose, step))
        step += n
    assert poses == [(0, 0), (1, 112), (2, 225), (3, 338)]


@pytest.mark.parametrize("angles, message", [
    (np.full((2, 8, 7), 180.0), "7 joints per pose, model 'thesis-1' has 8"),
    (np.full((8, 8), 180.0), "expected \\(n_gaits, n_poses, n_joints\\)"),
    (np.full((1, 8, 8), 260.0), "angles_deg\\[0\\]\\[0\\]\\[0\\]: 260.0° is outside the servo range 110°–250°"),
    (np.full((1, 8, 8), np.nan), "outside the servo range"),
])
def test_bad_angles_are_refused_naming_the_problem(angles, message):
    with pytest.raises(GaitbotError, match=message):
        evaluate("thesis-1", angles, duration_s=0.1)


def test_bad_options_are_refused():
    angles = np.full((1, 8, 8), 180.0)
    with pytest.raises(GaitbotError, match="unknown kind 'speed'; known kinds: distance, forward"):
        evaluate("thesis-1", angles, fitness="speed")
    with pytest.raises(GaitbotError, match="duration_s"):
        evaluate("thesis-1", angles, duration_s=0)
    with pytest.raises(GaitbotError, match="nthread"):
        evaluate("thesis-1", angles, duration_s=0.1, nthread=0)
    with pytest.raises(GaitbotError, match="pose_s"):
        evaluate("thesis-1", angles, duration_s=0.1, pose_s=-1)
    wrong = Gait(model="thesis-3", joints=load_model("thesis-3").joint_names, angles_deg=np.full((8, 6), 190.0))
    with pytest.raises(GaitbotError, match="do not match model 'thesis-1' joints"):
        evaluate("thesis-1", [wrong])


def test_an_unstable_body_is_flagged_and_scored_zero():
    # a strong servo with no inertia behind it on feather-light segments blows up explicitly
    d = load_model("thesis-1").to_dict()
    d["servo"] = "xm430-w350"
    d["servo_model"] = {"saturation_deg": 0.01, "time_constant_s": 1e-7}
    for leg in d["legs"]:
        for seg in leg["segments"]:
            seg["mass_kg"] = 1e-4
    from gaitbot.twin import Morphology
    angles = random_angles(np.random.default_rng(0), 3, 8)
    res = evaluate(Morphology.from_dict(d), angles, duration_s=2.0)
    assert not res.ok.any()
    np.testing.assert_array_equal(res.fitness, 0.0)
    assert not res.upright.any()
