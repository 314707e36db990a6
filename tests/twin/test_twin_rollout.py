"""The one rollout: the batched path equals a plain ``mj_step`` loop bit for bit, and each
per-simulation condition (latency, target offset, target noise) does what it says."""

import mujoco
import numpy as np
import pytest

from gaitbot.errors import GaitbotError
from gaitbot.twin import load_model
from gaitbot.twin.build import HOME_KEY
from gaitbot.twin.evaluate import compiled_model, gait_controls
from gaitbot.twin.rollout import Torso, pose_in_force, replay, rollout, schedule, step_edges, switch_steps

MODEL = load_model("thesis-1")
DURATION_S = 1.5
POSE_S = 1.0 / 3.0


def _ctrl(n=3, seed=4):
    angles = np.random.default_rng(seed).uniform(110.0, 250.0, size=(n, 8, MODEL.n_joints))
    return gait_controls(MODEL, angles)[0]


def _plain(model, ctrl_poses, *, delay=0, offset=None, total=None):
    """An independent loop: one MjData, one mj_step at a time, the pose in force worked out
    from the documented schedule (pose k commanded at round(k·pose_s/dt), arriving delay later)."""
    dt = model.opt.timestep
    total = int(round(DURATION_S / dt)) if total is None else total
    d = mujoco.MjData(model)
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, HOME_KEY)
    mujoco.mj_resetDataKeyframe(model, d, key)
    home = model.key_ctrl[key].copy()
    table = ctrl_poses if offset is None else ctrl_poses + offset
    for s in range(total):
        since = s - delay
        if since < 0:
            d.ctrl[:] = home
        else:
            k = 0
            while int(round((k + 1) * POSE_S / dt)) <= since:
                k += 1
            d.ctrl[:] = table[k % table.shape[0]]
        mujoco.mj_step(model, d)
    return d.qpos.copy()


def test_the_batched_rollout_equals_a_plain_loop_bit_for_bit_at_any_thread_count():
    model = compiled_model(MODEL)
    ctrl = _ctrl()
    plain = np.stack([_plain(model, ctrl[i]) for i in range(len(ctrl))])
    for nthread in (1, 2):
        run = rollout(model, ctrl, duration_s=DURATION_S, pose_s=POSE_S, sample_steps=15,
                      measures=[Torso()], nthread=nthread)
        assert run.ok.all()
        assert np.array_equal(run.measured["end_pos_m"], plain[:, 0:3])
    # the plain-loop generator of the same schedule ends in the same state
    for i in range(len(ctrl)):
        *_, (steps, data) = replay(model, ctrl[i], duration_s=DURATION_S, pose_s=POSE_S, sample_steps=15)
        assert steps == run.steps and np.array_equal(data.qpos, plain[i])


def test_latency_and_offsets_are_the_plain_loop_with_late_or_shifted_commands():
    model = compiled_model(MODEL)
    ctrl = _ctrl(2)
    delay = np.array([0, 9, 0, 9])
    offset = np.zeros((4, 8, model.nu))
    offset[2:] = np.deg2rad(1.5) * np.sign(np.random.default_rng(1).standard_normal((2, 8, model.nu)))
    run = rollout(model, ctrl, duration_s=DURATION_S, pose_s=POSE_S, sample_steps=3, measures=[Torso()],
                  gait_of=np.array([0, 0, 1, 1]), delay_steps=delay, offset_rad=offset, nthread=2)
    for i, g in enumerate([0, 0, 1, 1]):
        want = _plain(model, ctrl[g], delay=int(delay[i]), offset=offset[i])
        assert np.array_equal(run.measured["end_pos_m"][i], want[0:3]), i
    assert not np.array_equal(run.measured["end_pos_m"][0], run.measured["end_pos_m"][1])


def test_target_noise_is_seeded_and_zero_noise_is_no_noise():
    model = compiled_model(MODEL)
    ctrl = _ctrl(1)
    kw = dict(duration_s=DURATION_S, pose_s=POSE_S, sample_steps=3, measures=[Torso()])
    clean = rollout(model, ctrl, **kw).measured["end_pos_m"]
    zero = rollout(model, ctrl, noise_rad=np.zeros(1), rng=np.random.default_rng(3), **kw).measured["end_pos_m"]
    a = rollout(model, ctrl, noise_rad=np.full(1, 0.02), rng=np.random.default_rng(3), **kw).measured["end_pos_m"]
    b = rollout(model, ctrl, noise_rad=np.full(1, 0.02), rng=np.random.default_rng(3), **kw).measured["end_pos_m"]
    c = rollout(model, ctrl, noise_rad=np.full(1, 0.02), rng=np.random.default_rng(4), **kw).measured["end_pos_m"]
    assert np.array_equal(clean, zero) and np.array_equal(a, b)
    assert not np.array_equal(a, clean) and not np.array_equal(a, c)
    with pytest.raises(GaitbotError, match="rng"):
        rollout(model, ctrl, noise_rad=np.full(1, 0.02), **kw)


def test_block_edges_hold_every_switch_delayed_switch_and_sample():
    switches = switch_steps(450, POSE_S, 1 / 450)
    edges = step_edges(450, switches, sample_steps=15, delays=[0, 7])
    assert {0, 150, 300, 450, 157, 307, 7} <= set(edges) and set(range(0, 450, 15)) <= set(edges)
    assert edges == sorted(set(edges))
    blocks = schedule(1.0, POSE_S, 1 / 450, 8)
    assert sum(n for _, n in blocks) == 450 and [p for p, _ in blocks][::10][:3] == [0, 1, 2]
    pose, arrived = pose_in_force(160, np.array([0, 20]), switches, 8)
    assert pose.tolist() == [1, 0] and arrived.all()
