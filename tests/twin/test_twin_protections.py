"""The robot's protections in the twin (fitness robot-v1): a trip ends a world's run there; a flip fails it."""

import numpy as np

from gaitbot.gait import THESIS_LEVELS_DEG
from gaitbot.protections import STALL
from gaitbot.twin.fitness import FITNESS_VERSIONS
from gaitbot.twin.trials import Damage, evaluate_trials


def _gait(n_joints=8):
    rng = np.random.default_rng(3)
    return rng.choice(np.asarray(THESIS_LEVELS_DEG), size=(1, 8, n_joints))


def _blocked_knee_model():
    """thesis-2 with fl_knee's horn blocked at 110° (a locked joint) but its servo still driving."""
    from gaitbot.twin.evaluate import compiled_model
    from gaitbot.twin.morphology import as_morphology
    from gaitbot.twin.trials import damaged_model

    morph = as_morphology("thesis-2")
    base = compiled_model(morph)
    m = damaged_model(base, Damage.parse(lock=["fl_knee=110"]))
    for field in ("actuator_forcerange", "actuator_gainprm", "actuator_biasprm"):
        getattr(m, field)[1] = getattr(base, field)[1]
    return m


def test_a_blocked_knee_driven_away_from_its_block_trips_the_stall_guard():
    angles = _gait()
    angles[0, :, 1] = np.where(np.arange(8) % 2, 230.0, 250.0)  # goals swing; the horn stays at 110°
    res = evaluate_trials("thesis-2", angles, fitness="robot", models=[_blocked_knee_model()], duration_s=4.0)
    t = res.per_trial_terms
    assert t["trip"][0, 0] == STALL and t["trip_joint"][0, 0] == 1
    assert 0.75 < t["trip_s"][0, 0] < 0.95  # the twin trips a quarter early (protections.TWIN_MARGIN)
    assert res.fitness_version == FITNESS_VERSIONS["robot"] == "robot-v1"
    assert t["reach_m"][0, 0] <= t["distance_m"][0, 0] + 1e-12
    failed = t["end_up_z"][0, 0] - 0.5 - t["tilt_s"][0, 0] / 4.0
    assert res.fitness[0] == (t["reach_m"][0, 0] if t["upright"][0, 0] else failed)


def test_ending_upside_down_fails_and_distance_is_untouched():
    angles = _gait()
    import mujoco

    from gaitbot.twin.evaluate import compiled_model
    from gaitbot.twin.morphology import as_morphology
    m = compiled_model(as_morphology("thesis-2"))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    q = d.qpos.copy()
    q[2] += 0.3
    q[3:7] = [0.0, 1.0, 0.0, 0.0]  # upside down, dropped from above
    robot = evaluate_trials("thesis-2", angles, fitness="robot", start_qpos=q, duration_s=3.0)
    dist = evaluate_trials("thesis-2", angles, fitness="distance", start_qpos=q, duration_s=3.0)
    assert robot.terms["upright"][0] == 0.0 and -2.5 <= robot.fitness[0] < 0.0
    assert dist.fitness[0] > 0.0 and "trip" not in dist.terms
