"""The twin's commands: models, export-mjcf, simulate (same number as evaluate)."""

import json

import mujoco
import numpy as np
import pytest

from gaitbot.cli import main
from gaitbot.gait import Gait
from gaitbot.twin import evaluate, list_models, load_model


def test_models_lists_every_builtin(capsys):
    assert main(["models"]) == 0
    out = capsys.readouterr().out
    for name in list_models():
        assert name in out
    assert "8 joints" in out and "xl430-w250" in out


def test_models_describes_one(capsys):
    assert main(["models", "thesis-3"]) == 0
    out = capsys.readouterr().out
    assert "fl_hip, fl_knee, fr_hip, fr_knee, r_hip, r_knee" in out


def test_unknown_model_is_a_one_line_error(capsys):
    assert main(["models", "nope"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "built-in models: " in err


def test_export_mjcf_writes_a_loadable_file(tmp_path, capsys):
    out = tmp_path / "t2.xml"
    assert main(["export-mjcf", "thesis-2", "-o", str(out)]) == 0
    model = mujoco.MjModel.from_xml_path(str(out))
    assert model.nu == 8 and model.npair == 9
    assert str(out) in capsys.readouterr().out


def test_export_mjcf_default_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["export-mjcf", "thesis-1"]) == 0
    assert (tmp_path / "thesis-1.xml").exists()


@pytest.fixture
def gait_file(tmp_path):
    morph = load_model("thesis-1")
    angles = 110.0 + 20.0 * np.random.default_rng(11).integers(0, 8, size=(8, morph.n_joints))
    gait = Gait(model=morph.name, joints=morph.joint_names, angles_deg=angles)
    return gait, gait.save(tmp_path / "g.json")


@pytest.mark.parametrize("kind", ["distance", "forward"])
def test_simulate_prints_exactly_what_evaluate_gives(gait_file, capsys, kind):
    gait, path = gait_file
    assert main(["simulate", str(path), "--duration", "2", "--fitness", kind]) == 0
    out = capsys.readouterr().out
    line = next(ln for ln in out.splitlines() if ln.startswith("fitness: "))
    printed = float(line.split()[1])
    expected = evaluate("thesis-1", [gait], duration_s=2.0, fitness=kind)
    assert printed == expected.fitness[0]  # bit-exact through repr
    assert f"upright: {'yes' if expected.upright[0] else 'no'}" in out


def test_simulate_json(gait_file, capsys):
    gait, path = gait_file
    assert main(["simulate", str(path), "--duration", "1", "--json"]) == 0
    row = json.loads(capsys.readouterr().out)
    res = evaluate("thesis-1", [gait], duration_s=1.0)
    assert row["fitness"] == res.fitness[0] and row["upright"] == bool(res.upright[0])
    assert row["fitness_version"] == "distance-v1" and row["model"] == "thesis-1"


def test_simulate_on_a_model_the_gait_does_not_fit(gait_file, capsys):
    _, path = gait_file
    assert main(["simulate", str(path), "--model", "thesis-3", "--duration", "1"]) == 2
    err = capsys.readouterr().err
    assert f"{path}: a gait for model thesis-1" in err and "does not fit model thesis-3" in err


def test_simulate_bad_file(tmp_path, capsys):
    p = tmp_path / "bad.json"
    p.write_text('{"format": "nope"}')
    assert main(["simulate", str(p)]) == 2
    assert "format" in capsys.readouterr().err
