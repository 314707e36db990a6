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
from gaitbot.twin.transfer import NOMINAL, PROBE, SUITE_VERSION, SUITES, perturbed_model, probe, probe_model, transfer

RUN = Path(__file__).resolve().parents[2] / "docs" / "results" / "thesis" / "thesis-2" / "seed4"


def _arrays(m):
    return {f: getattr(m, f) for f in ("pair_friction", "body_mass", "body_inertia", "body_ipos",
                                       "actuator_forcerange", "actuator_gainprm", "actuator_biasprm",
                                       "dof_damping", "dof_armature")}


def test_the_nominal_condition_is_the_twin_bit_for_bit():
    base = compiled_model(load_model("thesis-2"))
    m = perturbed_model(base, NOMINAL)
    for name, a in _arrays(base).items():
        assert np.array_equal(a, _arrays(m)[name]), name
    assert np.array_equal(m.opt.gravity, base.opt.gravity)


@pytest.mark.parametrize("factor,value,field", [
    ("friction", 0.7, "pair_friction"), ("mass", 1.1, "body_mass"), ("com_x_m", 0.005, "body_ipos"),
    ("torque", 0.85, "actuator_forcerange"), ("speed", 1.15, "dof_damping"), ("kp", 1.3, "actuator_gainprm")])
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
    base = compiled_model(load_model("thesis-2"))
    from gaitbot.twin.transfer import _distances
    d, _ = _distances(load_model("thesis-2"), gait, [perturbed_model(base, {"friction": 0.7})], [0.0],
                      duration_s=3.0, nthread=1, servo_params=None)
    r = transfer("thesis-2", gait, samples=1, duration_s=3.0)
    row = next(f for f in r.factors if f["name"] == "friction")
    assert row["kept_low"] == d[0] / r.nominal_m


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
    from gaitbot.twin.transfer import _distances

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
        d, _ = _distances(morph, gait, [probe_model(base, factor, value)], [0.0], duration_s=3.0, nthread=1,
                          servo_params=None)
        assert kept[0, col[f"{factor}={value}"]] == d[0] / nominal[0], factor
    d, _ = _distances(morph, gait, [base], [0.02], duration_s=3.0, nthread=1, servo_params=None)
    assert kept[0, col["latency_s=0.02"]] == d[0] / nominal[0]
    assert len(set(kept[0].tolist())) > 3  # the perturbations do move the gait


def test_cli_prints_the_table_and_writes_json_and_figure(tmp_path):
    run = tmp_path / "seed4"
    shutil.copytree(RUN, run)
    proc = subprocess.run([sys.executable, "-m", "gaitbot", "transfer", str(run / "best.json"), "--samples", "2"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "median kept" in proc.stdout and "friction" in proc.stdout
    data = json.loads((run / "transfer.json").read_text())
    assert data["suite"] == SUITE_VERSION and len(data["samples"]) == 2
    assert (run / "transfer.png").read_bytes()[:4] == b"\x89PNG"


def test_cli_refuses_bad_samples(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "gaitbot", "transfer", str(RUN / "best.json"), "--samples", "0"],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "--samples" in proc.stderr and "Traceback" not in proc.stderr


def test_robot_worlds_hold_the_nominal_twin_as_the_first_trial():
    """Randomize.transfer(): trial 1 of every K is the twin itself, bit for bit; the rest vary."""
    from gaitbot.twin.trials import Randomize, evaluate_trials

    gait = Gait.load(RUN / "best.json")
    r = Randomize.parse("transfer")
    assert r.nominal_trial and r.torque == (0.85, 1.15)
    res = evaluate_trials("thesis-2", [gait, gait], duration_s=3.0, trials=3, randomize=r, seed=1, nthread=1)
    nominal = evaluate("thesis-2", [gait], duration_s=3.0, nthread=1).distance_m[0]
    assert res.per_trial[0, 0] == res.per_trial[1, 0] == nominal
    assert res.per_trial[0, 1] != nominal and res.per_trial[0, 2] != nominal
    noisy = evaluate_trials("thesis-2", [gait, gait], duration_s=3.0, trials=3, randomize=r, seed=1,
                            nthread=1, common=False)
    assert noisy.per_trial[0, 0] == noisy.per_trial[1, 0] == nominal  # per agent, too
    assert "nominal_trial" not in Randomize.default().to_dict()  # old runs' records unchanged
