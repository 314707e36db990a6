"""gaitbot transfer: the suite perturbs what it says, the nominal world is the twin (issue 14)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gaitbot.gait import Gait
from gaitbot.twin.evaluate import compiled_model, evaluate
from gaitbot.twin.morphology import load_model
from gaitbot.twin.transfer import (
    NOMINAL,
    PROBE,
    SUITE_VERSION,
    SUITES,
    backlash_offsets,
    condition_distances,
    perturbed_model,
    probe,
    probe_model,
    transfer,
)

RUN = Path(__file__).resolve().parents[2] / "docs" / "results" / "thesis" / "thesis-2" / "seed4"


def _arrays(m):
    return {f: getattr(m, f) for f in ("pair_friction", "body_mass", "body_inertia", "body_ipos",
                                       "actuator_forcerange", "actuator_gainprm", "actuator_biasprm",
                                       "dof_damping", "dof_armature", "pair_solref", "dof_frictionloss")}


def test_the_nominal_condition_is_the_twin_bit_for_bit():
    base = compiled_model(load_model("thesis-2"))
    m = perturbed_model(base, NOMINAL)
    for name, a in _arrays(base).items():
        assert np.array_equal(a, _arrays(m)[name]), name
    assert np.array_equal(m.opt.gravity, base.opt.gravity)


@pytest.mark.parametrize("factor,value,field", [
    ("friction", 0.7, "pair_friction"), ("mass", 1.1, "body_mass"), ("com_x_m", 0.005, "body_ipos"),
    ("torque", 0.85, "actuator_forcerange"), ("speed", 1.15, "dof_damping"), ("kp", 1.3, "actuator_gainprm"),
    ("contact_damping", 0.5, "pair_solref"), ("deadband_deg", 0.5, "dof_frictionloss")])
def test_each_factor_changes_its_own_field(factor, value, field):
    base = compiled_model(load_model("thesis-2"))
    m = perturbed_model(base, {factor: value})
    changed = {name for name, a in _arrays(m).items() if not np.array_equal(a, _arrays(base)[name])}
    assert field in changed
    if factor == "kp":  # stiffness without more torque
        assert np.array_equal(m.actuator_forcerange, base.actuator_forcerange)


def test_tilt_keeps_gravity_magnitude():
    base = compiled_model(load_model("thesis-2"))
    m = perturbed_model(base, {"tilt_deg": 3.0})
    assert np.linalg.norm(m.opt.gravity) == pytest.approx(np.linalg.norm(base.opt.gravity))
    assert m.opt.gravity[0] > 0 and m.opt.gravity[2] < 0


def test_transfer_nominal_is_the_replay_and_samples_are_seeded():
    gait = Gait.load(RUN / "best.json")
    r = transfer("thesis-2", gait, samples=3, seed=5, duration_s=3.0)
    assert r.nominal_m == evaluate("thesis-2", [gait], duration_s=3.0, nthread=1).distance_m[0]
    names = [f["name"] for f in r.factors]
    assert names == [f.name for f in SUITES[SUITE_VERSION]]
    assert transfer("thesis-2", gait, samples=3, seed=5, duration_s=3.0).to_dict() == r.to_dict()
    other = transfer("thesis-2", gait, samples=3, seed=6, duration_s=3.0)
    assert other.samples != r.samples
    s = r.summary()
    assert 0 <= s["p10_kept"] <= s["median_kept"] and 0 <= s["share_keeping_80"] <= 1


def test_a_sample_with_a_factor_at_its_end_equals_the_one_factor_run():
    """The joint samples and the one-at-a-time rows run through the same machinery."""
    gait = Gait.load(RUN / "best.json")
    d, _ = condition_distances("thesis-2", gait, [{"friction": 0.7}], duration_s=3.0, seed=0, nthread=1)
    r = transfer("thesis-2", gait, samples=1, duration_s=3.0)
    row = next(f for f in r.factors if f["name"] == "friction")
    assert row["kept_low"] == d[0] / r.nominal_m


def test_deadband_is_kp_times_the_band_of_dry_friction_and_contact_damping_scales_the_floor():
    base = compiled_model(load_model("thesis-2"))
    m = perturbed_model(base, {"deadband_deg": 0.5})
    dofs = base.jnt_dofadr[base.actuator_trnid[:, 0]]
    assert np.allclose(m.dof_frictionloss[dofs], base.actuator_gainprm[:, 0] * np.radians(0.5))
    other = np.setdiff1d(np.arange(base.nv), dofs)
    assert np.array_equal(m.dof_frictionloss[other], base.dof_frictionloss[other])  # the free joint: none
    c = perturbed_model(base, {"contact_damping": 0.5})
    assert np.array_equal(c.pair_solref[:, 1], base.pair_solref[:, 1] * 0.5)
    assert np.array_equal(c.pair_solref[:, 0], base.pair_solref[:, 0])


def test_backlash_lags_half_the_play_against_the_last_move():
    ctrl = np.radians([[0.0, 10.0], [20.0, 10.0], [20.0, 0.0], [5.0, 0.0]])  # 4 poses, 2 joints
    off = np.degrees(backlash_offsets(ctrl, 1.0))
    # joint 0: 5→0 (down, pose 0 after the last), up, hold (keeps up), down
    assert off[:, 0].tolist() == [0.5, -0.5, -0.5, 0.5]
    # joint 1: 0→10 at pose 0 (up), hold, down, hold (keeps down)
    assert off[:, 1].tolist() == [-0.5, -0.5, 0.5, 0.5]
    assert not backlash_offsets(np.zeros((3, 2)), 1.0).any()  # a joint that never moves: no offset


def test_each_control_factor_moves_the_gait_and_its_zero_end_is_the_twin():
    gait = Gait.load(RUN / "best.json")
    kw = dict(duration_s=3.0, seed=0, nthread=1)
    nominal = condition_distances("thesis-2", gait, [{}], **kw)[0][0]
    assert nominal == evaluate("thesis-2", [gait], duration_s=3.0, nthread=1).distance_m[0]
    for name, end in (("backlash_deg", 1.0), ("noise_deg", 0.3), ("deadband_deg", 0.5), ("contact_damping", 0.5)):
        at_zero = condition_distances("thesis-2", gait, [{name: NOMINAL[name]}], **kw)[0][0]
        moved = condition_distances("thesis-2", gait, [{name: end}], **kw)[0][0]
        assert at_zero == nominal and moved != nominal, name


def test_a_chunk_of_the_suite_scores_as_the_whole_suite_does():
    """What the Ray backend relies on: each condition's noise is seeded by its index in the suite,
    and every chunk uses the whole suite's latencies as block edges."""
    gait = Gait.load(RUN / "best.json")
    conds = [{}, {"noise_deg": 0.3}, {"latency_s": 0.02, "noise_deg": 0.2}, {"backlash_deg": 1.0, "noise_deg": 0.1}]
    lat = [c.get("latency_s", 0.0) for c in conds]
    kw = dict(duration_s=2.0, seed=3, all_latencies_s=lat, nthread=2)
    whole, up = condition_distances("thesis-2", gait, conds, **kw)
    parts = [condition_distances("thesis-2", gait, conds[a:b], first=a, **kw)[0] for a, b in ((0, 1), (1, 3), (3, 4))]
    assert np.array_equal(np.concatenate(parts), whole)
    again = condition_distances("thesis-2", gait, conds, **{**kw, "seed": 4})[0]
    assert again[0] == whole[0] and not np.array_equal(again[1:], whole[1:])  # the noise follows the seed


def test_transfer_v1_is_kept_and_v2_adds_the_servo_controller_factors():
    v1 = [f.name for f in SUITES["transfer-v1"]]
    v2 = [f.name for f in SUITES["transfer-v2"]]
    assert SUITE_VERSION == "transfer-v2" and set(v1) < set(v2)
    assert set(v2) - set(v1) == {"contact_damping", "deadband_deg", "backlash_deg", "noise_deg"}
    gait = Gait.load(RUN / "best.json")
    r = transfer("thesis-2", gait, samples=1, duration_s=2.0, suite="transfer-v1")
    assert r.suite == "transfer-v1" and [f["name"] for f in r.factors] == v1


def test_probe_damping_moves_only_the_servo_joints_damping():
    base = compiled_model(load_model("thesis-2"))
    m = probe_model(base, "damping", 1.2)
    changed = {name for name, a in _arrays(m).items() if not np.array_equal(a, _arrays(base)[name])}
    assert changed == {"dof_damping"}
    dofs = base.jnt_dofadr[base.actuator_trnid[:, 0]]
    assert np.allclose(m.dof_damping[dofs], 1.2 * base.dof_damping[dofs])
    others = np.setdiff1d(np.arange(base.nv), dofs)
    assert np.array_equal(m.dof_damping[others], base.dof_damping[others])


def test_probe_columns_are_the_named_one_factor_runs():
    """issue 14's seven: the nominal is the replay, and each column is its perturbation alone."""
    gait = Gait.load(RUN / "best.json")
    morph = load_model("thesis-2")
    base = compiled_model(morph)
    nominal, kept = probe("thesis-2", [gait, gait], duration_s=3.0, nthread=1)
    assert [label for label, _, _ in PROBE][0] == "timestep ×0.5" and kept.shape == (2, 7)
    assert nominal[0] == evaluate("thesis-2", [gait], duration_s=3.0, nthread=1).distance_m[0]
    assert np.array_equal(kept[0], kept[1])
    r = transfer("thesis-2", gait, samples=1, duration_s=3.0)
    rows = {f["name"]: f for f in r.factors}
    col = {f"{f}={v}": i for i, (_, f, v) in enumerate(PROBE)}
    assert kept[0, col["timestep=0.5"]] == rows["timestep"]["kept_low"]
    assert kept[0, col["friction=0.7"]] == rows["friction"]["kept_low"]
    assert kept[0, col["torque=0.85"]] == rows["torque"]["kept_low"]
    for factor, value in (("friction", 0.9), ("mass", 1.1), ("damping", 1.2)):
        d, _ = condition_distances(morph, gait, [{}], duration_s=3.0, seed=0, nthread=1,
                                   base=probe_model(base, factor, value))
        assert kept[0, col[f"{factor}={value}"]] == d[0] / nominal[0], factor
    d, _ = condition_distances(morph, gait, [{"latency_s": 0.02}], duration_s=3.0, seed=0, nthread=1)
    assert kept[0, col["latency_s=0.02"]] == d[0] / nominal[0]
    assert len(set(kept[0].tolist())) > 3  # the perturbations do move the gait


def test_cli_prints_the_table_and_writes_json_and_figure(tmp_path):
    run = tmp_path / "seed4"
    shutil.copytree(RUN, run)
    proc = subprocess.run([sys.executable, "-m", "gaitbot", "transfer", str(run / "best.json"), "--samples", "2"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "median kept" in proc.stdout and "friction" in proc.stdout
    lines = proc.stderr.splitlines()
    assert lines[0].startswith("replaying") and lines[-1].startswith("  simulation ") and len(lines) >= 3
    done, total = lines[-1].split()[1::2]
    assert done == total
    data = json.loads((run / "transfer.json").read_text())
    assert data["suite"] == SUITE_VERSION and len(data["samples"]) == 2
    assert (run / "transfer.png").read_bytes()[:4] == b"\x89PNG"


def test_cli_refuses_bad_samples(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "gaitbot", "transfer", str(RUN / "best.json"), "--samples", "0"],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "--samples" in proc.stderr and "Traceback" not in proc.stderr
    assert proc.stderr.count("\n") == 1 and "replaying" not in proc.stderr  # refused before the progress line


def test_progress_counts_every_simulation_and_chunks_score_as_one_call():
    gait = Gait.load(RUN / "best.json")
    seen = []
    r = transfer("thesis-2", gait, samples=20, seed=5, duration_s=1.0, nthread=1,
                 progress=lambda done, total: seen.append((done, total)))
    total = 1 + 2 * sum(f.kind != "integrator" for f in SUITES[SUITE_VERSION]) + 20 + sum(
        f.kind == "integrator" for f in SUITES[SUITE_VERSION])
    assert len(seen) >= 3 and seen[-1] == (total, total) and [d for d, _ in seen] == sorted({d for d, _ in seen})
    assert r.to_dict() == transfer("thesis-2", gait, samples=20, seed=5, duration_s=1.0, nthread=1).to_dict()


def test_robot_worlds_hold_the_nominal_twin_as_the_first_trial():
    """Randomize.transfer(): trial 1 of every K is the twin itself, bit for bit; the rest vary."""
    from gaitbot.twin.trials import Randomize, evaluate_trials

    gait = Gait.load(RUN / "best.json")
    r = Randomize.parse("transfer")
    assert r.nominal_trial and r.torque == (0.85, 1.15)  # the training suite's ranges (TRAINING_SUITE)
    res = evaluate_trials("thesis-2", [gait, gait], duration_s=3.0, trials=3, randomize=r, seed=1, nthread=1)
    nominal = evaluate("thesis-2", [gait], duration_s=3.0, nthread=1).distance_m[0]
    assert res.per_trial[0, 0] == res.per_trial[1, 0] == nominal
    assert res.per_trial[0, 1] != nominal and res.per_trial[0, 2] != nominal
    noisy = evaluate_trials("thesis-2", [gait, gait], duration_s=3.0, trials=3, randomize=r, seed=1,
                            nthread=1, common=False)
    assert noisy.per_trial[0, 0] == noisy.per_trial[1, 0] == nominal  # per agent, too
    assert "nominal_trial" not in Randomize.default().to_dict()  # old runs' records unchanged
