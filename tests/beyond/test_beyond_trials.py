"""Walk fitness terms, randomized trials, noise and damage, measured in the twin."""

import json
import math
from dataclasses import replace

import mujoco
import numpy as np
import pytest

from gaitbot.gait import THESIS_LEVELS_DEG
from gaitbot.twin import load_model
from gaitbot.twin.build import angle_to_qpos_rad, build_model
from gaitbot.twin.evaluate import compiled_model, evaluate
from gaitbot.twin.rollout import pose_in_force
from gaitbot.twin.transfer import perturbed_model
from gaitbot.twin.trials import (
    Damage,
    Randomize,
    TrialError,
    WalkWeights,
    condition_model,
    damaged_model,
    evaluate_trials,
    trial_conditions,
)

M = load_model("thesis-1")
STAND = np.full((1, 8, M.n_joints), 180.0)


def random_angles(n, seed=0, model=M):
    rng = np.random.default_rng(seed)
    return np.asarray(THESIS_LEVELS_DEG)[rng.integers(0, 8, (n, 8, model.n_joints))]


def home_qpos():
    m = compiled_model(M)
    return m.key_qpos[0].copy(), m.nv


def test_plain_trials_equal_the_twins_evaluate_bit_for_bit():
    angles = random_angles(4, seed=2)
    e = evaluate(M, angles, duration_s=2.0, nthread=1)
    for kind, ref in (("distance", e.distance_m), ("forward", e.forward_m)):
        r = evaluate_trials(M, angles, duration_s=2.0, fitness=kind, nthread=1)
        assert np.array_equal(r.fitness, ref) and np.array_equal(r.fitness, np.where(e.ok, ref, 0.0))
        assert r.fitness_version == {"distance": "distance-v1", "forward": "forward-v1"}[kind]


def test_standing_still_scores_zero_on_every_term():
    r = evaluate_trials(M, STAND, duration_s=2.0, fitness="walk", nthread=1)
    t = {k: float(v[0]) for k, v in r.terms.items()}
    for k in ("low_s", "tilt_s", "flipped", "airborne_s"):
        assert t[k] == 0.0, k
    assert abs(t["forward_m"]) < 1e-6 and abs(t["lateral_m"]) < 1e-6 and abs(t["turn_rad"]) < 1e-6
    assert t["energy_j"] < 1e-3
    assert abs(r.fitness[0]) < 2e-3 and r.fitness_version == "walk-v1"


def test_a_creature_held_upside_down_scores_the_flip_penalty():
    qpos, nv = home_qpos()
    qpos[2] = 0.3
    qpos[3:7] = [0.0, 1.0, 0.0, 0.0]  # 180° about the forward axis
    r = evaluate_trials(M, STAND, duration_s=2.0, fitness="walk", start_qpos=qpos, nthread=1)
    t = {k: float(v[0]) for k, v in r.terms.items()}
    assert t["flipped"] == 1.0 and t["upright"] == 0.0
    assert t["tilt_s"] == pytest.approx(2.0, abs=0.02)  # tilted the whole time
    assert t["low_s"] > 1.5                            # lying on its back, torso near the floor
    w = WalkWeights()
    expected = (t["forward_m"] - w.low_w * t["low_s"] - w.tilt_w * t["tilt_s"] - w.flip_w - w.air_w * t["airborne_s"]
                - w.lateral_w * abs(t["lateral_m"]) - w.turn_w * abs(t["turn_rad"]) - w.energy_w * t["energy_j"])
    assert r.fitness[0] == pytest.approx(expected)
    assert r.fitness[0] < -2.0


def test_a_creature_that_jumps_gets_the_airborne_penalty():
    qpos, nv = home_qpos()
    qvel = np.zeros(nv)
    qvel[2] = 2.5  # thrown up at 2.5 m/s: about 0.5 s in the air
    r = evaluate_trials(M, STAND, duration_s=2.0, fitness="walk", start_qvel=qvel, nthread=1)
    air = float(r.terms["airborne_s"][0])
    flight = 2 * 2.5 / 9.81  # 0.51 s up and down; landing bounces may add a short second flight
    assert flight - 0.05 < air < flight + 0.3
    hop = np.zeros(nv)
    hop[2] = 0.4  # a 0.08 s hop: under airborne_max_s, not a jump
    r2 = evaluate_trials(M, STAND, duration_s=1.0, fitness="walk", start_qvel=hop, nthread=1)
    assert r2.terms["airborne_s"][0] == 0.0


def test_drift_and_turning_are_measured_across_the_heading():
    qpos, nv = home_qpos()
    slide = np.zeros(nv)
    slide[1] = 0.6  # pushed to its left
    r = evaluate_trials(M, STAND, duration_s=1.0, fitness="walk", start_qvel=slide, nthread=1)
    assert r.terms["lateral_m"][0] > 0.01 and abs(r.terms["forward_m"][0]) < 0.5 * r.terms["lateral_m"][0]
    spin = np.zeros(nv)
    spin[5] = 6.0  # yaw rate, rad/s
    r = evaluate_trials(M, STAND, duration_s=1.0, fitness="walk", start_qvel=spin, nthread=1)
    assert r.terms["turn_rad"][0] > 0.05


def test_energy_is_the_servos_work():
    angles = random_angles(3, seed=4)
    r = evaluate_trials(M, np.concatenate([STAND, angles]), duration_s=2.0, fitness="walk", nthread=1)
    e = r.terms["energy_j"]
    assert e[0] < 1e-3 and (e[1:] > 1.0).all()
    limp = Damage(disabled=M.joint_names)
    qpos, _ = home_qpos()
    qpos[7:] = np.deg2rad([-50.0, 100.0] * 4)  # knees bent: a limp body folds to the floor
    r = evaluate_trials(M, angles, duration_s=2.0, fitness="walk", damage=limp, start_qpos=qpos, nthread=1)
    assert (r.terms["energy_j"] == 0.0).all()  # limp servos do no work
    assert (r.terms["low_s"] > 1.0).all()       # and the body sinks to the floor
    held = evaluate_trials(M, STAND, duration_s=2.0, fitness="walk", start_qpos=qpos, nthread=1)
    assert held.terms["low_s"][0] < r.terms["low_s"].min() - 0.3  # working servos push it back up


def test_randomized_ranges_are_applied_to_the_built_models():
    rnd = Randomize(friction=(0.5, 1.0), mass=(0.8, 1.2), torque=(0.7, 0.9), speed=(0.6, 0.8),
                    latency_s=(0.0, 0.04), jitter_deg=5.0)
    base = compiled_model(M)
    cond = trial_conditions(M, 50, np.random.default_rng(0), rnd)
    fr, mass, kp, force, damp, arm = [], [], [], [], [], []
    for i in range(50):
        m = condition_model(base, cond, i)
        fr.append(m.pair_friction[:, 0] / base.pair_friction[:, 0])
        mass.append(m.body_mass[1:] / base.body_mass[1:])
        force.append(m.actuator_forcerange[:, 1] / base.actuator_forcerange[:, 1])
        kp.append(m.actuator_gainprm[:, 0] / base.actuator_gainprm[:, 0])
        speed_factor = (m.actuator_forcerange[:, 1] / base.actuator_forcerange[:, 1]) / (
            m.dof_damping[6:] / base.dof_damping[6:])
        damp.append(speed_factor)
        arm.append(m.dof_armature[6:] / m.dof_damping[6:] / (base.dof_armature[6:] / base.dof_damping[6:]))
    fr, mass, force, kp, damp, arm = map(np.array, (fr, mass, force, kp, damp, arm))
    assert fr.min() >= 0.5 and fr.max() <= 1.0 and fr.std() > 0.1 and np.ptp(fr, axis=1).max() == 0  # one μ per sim
    assert mass.min() >= 0.8 and mass.max() <= 1.2 and np.ptp(mass, axis=1).min() > 0  # per body
    assert force.min() >= 0.7 and force.max() <= 0.9 and np.allclose(force, kp)  # saturation angle kept
    assert damp.min() >= 0.6 - 1e-12 and damp.max() <= 0.8 + 1e-12  # no-load speed = torque / damping
    assert np.allclose(arm, 1.0)                                      # same time constant
    assert cond["latency_s"].min() >= 0 and cond["latency_s"].max() <= 0.04
    assert np.abs(cond["jitter_deg"]).max() <= 5.0 and cond["jitter_deg"].std() > 1.0
    # the untouched base model is unchanged
    assert np.array_equal(base.pair_friction[:, 0], np.full(base.npair, 0.8))


def test_latency_delays_every_command():
    switch = np.array([0, 150, 300, 450])
    idx0, arr0 = pose_in_force(200, np.array([0]), switch, 8)
    idx1, arr1 = pose_in_force(200, np.array([60]), switch, 8)
    assert (idx0[0], idx1[0]) == (1, 0)
    _, early = pose_in_force(10, np.array([18]), switch, 8)
    assert not early[0]  # before the first command arrives the servos hold the start pose
    angles = random_angles(1, seed=9)
    late = evaluate_trials(M, angles, duration_s=2.0, randomize=Randomize(latency_s=(0.04, 0.04)), nthread=1)
    now = evaluate_trials(M, angles, duration_s=2.0, nthread=1)
    assert late.fitness[0] != now.fitness[0]


def test_trials_are_seeded_common_and_deterministic():
    angles = random_angles(3, seed=5)
    kw = dict(duration_s=1.0, trials=3, randomize=Randomize.default(), nthread=2)
    a = evaluate_trials(M, angles, seed=7, **kw)
    b = evaluate_trials(M, angles, seed=7, **kw)
    c = evaluate_trials(M, angles, seed=8, **kw)
    assert np.array_equal(a.per_trial, b.per_trial) and not np.array_equal(a.per_trial, c.per_trial)
    lat = a.conditions["latency_s"].reshape(3, 3)
    assert (lat == lat[0]).all() and np.ptp(lat[0]) > 0  # the same 3 conditions for every gait
    noisy = evaluate_trials(M, angles, seed=7, common=False, **kw)
    assert np.ptp(noisy.conditions["latency_s"].reshape(3, 3), axis=0).max() > 0  # each its own
    assert a.fitness == pytest.approx(a.per_trial.mean(axis=1))
    q = evaluate_trials(M, angles, seed=7, rank="q25", **kw)
    assert np.array_equal(q.per_trial, a.per_trial)
    assert q.fitness == pytest.approx(np.quantile(a.per_trial, 0.25, axis=1))


def fixed_base_joint_after(damage, commanded_deg, joint="fl_knee", seconds=1.0):
    base = build_model(M, fixed_base=True)
    m = damaged_model(base, damage)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    d.ctrl[:] = angle_to_qpos_rad(commanded_deg)
    for _ in range(int(seconds / m.opt.timestep)):
        mujoco.mj_step(m, d)
    j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, joint)
    return math.degrees(d.qpos[m.jnt_qposadr[j]]) + 180.0, d


def test_a_disabled_joint_goes_limp_and_a_locked_one_stays_stuck():
    knee_only = np.full(M.n_joints, 180.0)
    knee_only[1] = 240.0  # fl_knee
    healthy, _ = fixed_base_joint_after(Damage(), knee_only)
    limp, _ = fixed_base_joint_after(Damage(disabled=("fl_knee",)), knee_only)
    stuck, _ = fixed_base_joint_after(Damage(locked={"fl_knee": 200.0}), np.full(M.n_joints, 130.0))
    assert abs(healthy - 240.0) < 3.0   # a working servo gets there
    assert abs(limp - 180.0) < 1.0      # limp: hangs straight down, deaf to its command
    assert abs(stuck - 200.0) < 0.6     # stuck where it jammed, whatever it is told
    other, _ = fixed_base_joint_after(Damage(disabled=("fl_knee",)), np.full(M.n_joints, 240.0), joint="fr_knee")
    assert abs(other - 240.0) < 3.0     # the others still work


def test_damage_changes_what_a_gait_does_in_the_twin():
    angles = random_angles(4, seed=1)
    intact = evaluate_trials(M, angles, duration_s=3.0, nthread=1)
    hurt = evaluate_trials(M, angles, duration_s=3.0, damage=Damage(disabled=("fl_knee", "fl_hip")), nthread=1)
    assert not np.array_equal(intact.fitness, hurt.fitness)


def test_bad_settings_name_the_problem():
    with pytest.raises(TrialError, match="not in model"):
        Damage(disabled=("fl_elbow",)).check(M)
    with pytest.raises(TrialError, match="JOINT=ANGLE"):
        Damage.parse(lock=["fl_knee"])
    with pytest.raises(TrialError, match="servo range"):
        Damage(locked={"fl_knee": 300.0}).check(M)
    with pytest.raises(TrialError, match="NAME=LOW:HIGH"):
        Randomize.parse("gravity=1:2")
    with pytest.raises(TrialError, match="latency"):
        Randomize.parse("latency=0:5")
    with pytest.raises(TrialError, match="trials"):
        evaluate_trials(M, STAND, trials=0)
    with pytest.raises(TrialError, match="known kinds"):
        evaluate_trials(M, STAND, fitness="run")
    assert Randomize.parse("friction=0.5:1,jitter=3") == Randomize(friction=(0.5, 1.0), jitter_deg=3.0)
    docs = "friction=0.5:1.1,mass=0.85:1.15,torque=0.75:1,speed=0.75:1,latency=0:0.04,jitter=5"
    assert Randomize.parse(docs) == Randomize.default() == Randomize.parse("default")


def test_a_ga_run_with_randomized_trials_resumes_to_the_same_bytes(tmp_path):
    from gaitbot.evolve.ga import GAConfig
    from gaitbot.evolve.run import Evaluation, create_run, deterministic_history, run_generations
    from gaitbot.evolve.twin_backend import TwinEvaluator

    codec = TwinEvaluator("thesis-3", duration_s=0.5)

    def trials(genomes):
        res = evaluate_trials(codec.morphology, codec.angles_deg(genomes), duration_s=0.5, trials=2,
                              randomize=Randomize.default(), rank="q25", seed=5, nthread=1)
        return Evaluation(res.fitness, {k: v for k, v in res.terms.items()})

    ga = GAConfig.from_dict({**GAConfig().to_dict(), "generations": 3})
    runs = []
    for name, stops in (("straight", None), ("resumed", 2)):
        d = tmp_path / name
        create_run(d, genome_bits=codec.genome_bits, seed=5, config=ga)
        if stops:
            run_generations(d, trials, generations=stops, plot_every=0)  # as if stopped after 2
        run_generations(d, trials, generations=3, plot_every=0)
        runs.append(((d / "lineage.jsonl").read_bytes(), deterministic_history(d)))
    assert runs[0] == runs[1] and runs[0][0].count(b"\n") == 3
    last = json.loads(runs[0][0].splitlines()[-1])["agents"]
    assert all({"energy_j", "flipped"} <= set(a["extras"]) for a in last)  # every term, nested
    assert all(isinstance(a["flipped"], list) for a in last if a["origin"] == "child")  # the bits kept


#: The robot default's worlds as they were before the tilt and the contact damping joined them.
FLAT = replace(Randomize.transfer(), tilt_deg=None, contact_damping=None, servos="each")


def test_a_tilted_floor_is_drawn_last_and_tilts_gravity_as_transfer_does():
    rnd = replace(FLAT, tilt_deg=(-3.0, 3.0))
    assert Randomize.parse("transfer,tilt=-3:3") == Randomize.transfer()  # the robot default has the tilt
    assert Randomize.from_dict(rnd.to_dict()) == rnd and "tilt_deg" not in FLAT.to_dict()
    plain = trial_conditions(M, 12, np.random.default_rng(4), FLAT, trials=6)
    tilted = trial_conditions(M, 12, np.random.default_rng(4), rnd, trials=6)
    for name in ("friction", "mass", "torque", "speed", "latency_s", "jitter_deg"):
        assert np.array_equal(plain[name], tilted[name])  # the other conditions are drawn as before
    assert not plain["tilt_deg"].any() and tilted["tilt_deg"][[0, 6]].tolist() == [0.0, 0.0]  # nominal trials
    assert np.abs(tilted["tilt_deg"]).max() <= 3.0 and np.ptp(tilted["tilt_deg"]) > 1.0
    base = compiled_model(M)
    i = 1
    m = condition_model(base, tilted, i)
    want = perturbed_model(base, {"tilt_deg": float(tilted["tilt_deg"][i]), "friction": float(tilted["friction"][i])})
    assert np.array_equal(m.opt.gravity, want.opt.gravity) and m.opt.gravity[0] != 0.0
    assert np.linalg.norm(m.opt.gravity) == pytest.approx(np.linalg.norm(base.opt.gravity))
    angles = random_angles(1, seed=3)
    flat = evaluate_trials(M, angles, duration_s=2.0, trials=2, randomize=FLAT, seed=1, nthread=1)
    slope = evaluate_trials(M, angles, duration_s=2.0, trials=2, randomize=rnd, seed=1, nthread=1)
    assert flat.per_trial[0, 0] == slope.per_trial[0, 0]  # the nominal trial is the level twin
    assert flat.per_trial[0, 1] != slope.per_trial[0, 1]
    with pytest.raises(TrialError, match="tilt"):
        Randomize.parse("tilt=-20:3")


def test_contact_damping_is_drawn_after_the_tilt_and_damps_the_floor_as_transfer_does():
    rnd = Randomize.parse("transfer,contact_damping=0.5:1.5")
    assert rnd == Randomize.transfer() and Randomize.from_dict(rnd.to_dict()) == rnd  # the robot default has it
    tilted = replace(FLAT, tilt_deg=(-3.0, 3.0))
    assert "contact_damping" not in tilted.to_dict()
    tilted = trial_conditions(M, 12, np.random.default_rng(4), tilted, trials=6)
    damped = trial_conditions(M, 12, np.random.default_rng(4), replace(rnd, servos="each"), trials=6)
    for name in ("friction", "mass", "torque", "speed", "latency_s", "jitter_deg", "tilt_deg"):
        assert np.array_equal(tilted[name], damped[name])  # the other conditions are drawn as before
    assert (tilted["contact_damping"] == 1.0).all() and damped["contact_damping"][[0, 6]].tolist() == [1.0, 1.0]
    assert 0.5 <= damped["contact_damping"].min() and damped["contact_damping"].max() <= 1.5
    base = compiled_model(M)
    m = condition_model(base, damped, 1)
    assert np.array_equal(m.pair_solref[:, 1], base.pair_solref[:, 1] * damped["contact_damping"][1])
    with pytest.raises(TrialError, match="contact_damping"):
        Randomize.parse("contact_damping=0:1")


def test_servos_all_draws_one_torque_and_speed_per_world_and_each_one_per_servo():
    each = trial_conditions(M, 12, np.random.default_rng(4), FLAT, trials=6)
    every = trial_conditions(M, 12, np.random.default_rng(4), replace(FLAT, servos="all"), trials=6)
    assert np.array_equal(each["friction"], every["friction"]) and np.array_equal(each["mass"], every["mass"])
    for name in ("torque", "speed"):
        assert (np.ptp(every[name], axis=1) == 0).all() and np.ptp(every[name][:, 0]) > 0.05  # one per world
        assert (np.ptp(each[name][1:6], axis=1) > 0).all()  # one per servo
        assert 0.85 <= every[name].min() and every[name].max() <= 1.15
    assert every["torque"][[0, 6]].tolist() == [[1.0] * M.n_joints] * 2  # the nominal trials stay nominal
    assert Randomize.transfer().servos == "all" and "servos" not in FLAT.to_dict()
    with pytest.raises(TrialError, match="servos=each or servos=all"):
        Randomize.parse("servos=some")
