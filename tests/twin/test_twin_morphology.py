import subprocess
import sys

import pytest

from gaitbot.errors import GaitbotError
from gaitbot.twin import Morphology, list_models, load_model
from gaitbot.twin.morphology import MorphologyError


def test_builtins_are_the_three_thesis_creatures():
    assert {"thesis-1", "thesis-2", "thesis-3"} <= set(list_models())
    assert list(list_models()) == sorted(list_models())
    m1, m2, m3 = (load_model(n) for n in ("thesis-1", "thesis-2", "thesis-3"))
    assert [len(m.legs) for m in (m1, m2, m3)] == [4, 4, 3]
    assert [m.n_joints for m in (m1, m2, m3)] == [8, 8, 6]
    # model 1: 8 identical bars; models 2 and 3: lower segments close to cubes
    segs1 = {(s.size_m, s.mass_kg) for leg in m1.legs for s in leg.segments}
    assert len(segs1) == 1
    for m in (m2, m3):
        for leg in m.legs:
            lower = leg.segments[-1].size_m
            assert max(lower) / min(lower) < 1.25, lower
    for m in (m1, m2, m3):
        assert m.servo == "xl430-w250"
        assert 0.5 <= m.mass_kg <= 1.5
        assert 0.20 <= m.torso.size_m[0] <= 0.30  # a 20–30 cm hobby quadruped


def test_joint_names_in_leg_then_segment_order():
    assert load_model("thesis-1").joint_names == (
        "fl_hip", "fl_knee", "fr_hip", "fr_knee", "rl_hip", "rl_knee", "rr_hip", "rr_knee")
    assert load_model("thesis-3").joint_names == ("fl_hip", "fl_knee", "fr_hip", "fr_knee", "r_hip", "r_knee")


@pytest.mark.parametrize("name", ["thesis-1", "thesis-2", "thesis-3"])
def test_to_dict_round_trips(name):
    m = load_model(name)
    d = m.to_dict()
    assert Morphology.from_dict(d) == m
    import json
    assert Morphology.from_dict(json.loads(json.dumps(d))) == m


def test_unknown_name_lists_builtins():
    with pytest.raises(GaitbotError, match="built-in models: " + ", ".join(list_models())):
        load_model("thesis-9")


def test_user_toml_file(tmp_path):
    p = tmp_path / "biped.toml"
    p.write_text('''
name = "biped"
servo = "sts3215"
[torso]
size_m = [0.1, 0.1, 0.04]
mass_kg = 0.3
[[legs]]
name = "l"
attach_m = [0.0, 0.06, 0.0]
segments = [{ name = "hip", size_m = [0.02, 0.02, 0.08], mass_kg = 0.05 }]
[[legs]]
name = "r"
attach_m = [0.0, -0.06, 0.0]
segments = [{ name = "hip", size_m = [0.02, 0.02, 0.08], mass_kg = 0.05 }]
''')
    m = load_model(p)
    assert m.name == "biped" and m.servo == "sts3215" and m.joint_names == ("l_hip", "r_hip")
    assert m.stand_height_m == pytest.approx(0.08)
    assert load_model(str(p)) == m


@pytest.mark.parametrize("edit, message", [
    (lambda d: d["torso"].pop("mass_kg"), "torso: mass_kg: missing"),
    (lambda d: d["torso"].update(size_m=[0.1, 0.1]), "torso: size_m"),
    (lambda d: d["legs"][0]["segments"][0].update(mass_kg=-1), "leg 'fl': segments\\[0\\]: mass_kg"),
    (lambda d: d["legs"][1].update(name="fl"), "used twice"),
    (lambda d: d.update(servo="mg996r"), "unknown servo model 'mg996r'; known models: xl430-w250"),
    (lambda d: d.update(colour="red"), "unknown field"),
    (lambda d: d.update(legs=[]), "legs"),
    (lambda d: d["legs"][0].update(attach_m=[0, 0, "x"]), "attach_m"),
])
def test_malformed_description_names_the_field(edit, message):
    d = load_model("thesis-1").to_dict()
    edit(d)
    with pytest.raises(MorphologyError, match=message):
        Morphology.from_dict(d, source="my.toml")


def test_malformed_toml_file_is_one_line_error(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("name = \n")
    with pytest.raises(GaitbotError, match="not valid TOML"):
        load_model(p)
    with pytest.raises(GaitbotError, match="no such model file"):
        load_model(tmp_path / "missing.toml")


def test_morphology_module_imports_no_mujoco():
    # gaitbot.robot reads joint names from it: the module itself stays plain data
    import ast

    import gaitbot.twin.morphology as mod
    tree = ast.parse(open(mod.__file__, encoding="utf-8").read())
    imported = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    imported |= {n.module.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
    assert "mujoco" not in imported and "gaitbot" in imported


def test_package_evaluate_is_the_function_even_after_importing_the_submodule():
    code = ("import sys, gaitbot.twin.evaluate, gaitbot.twin as t; from gaitbot.twin import evaluate; "
            "print(callable(evaluate), t.evaluate is sys.modules['gaitbot.twin.evaluate'].evaluate)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["True", "True"]
