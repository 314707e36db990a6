"""``check_model`` / ``gaitbot check-model``: each problem found on a body built to have it."""

import copy
import json

import pytest

from gaitbot.cli import main
from gaitbot.twin import load_model
from gaitbot.twin.check import check_model, stance_deg
from gaitbot.twin.morphology import Morphology

BASE = load_model("thesis-1").to_dict()


def variant(change):
    d = copy.deepcopy(BASE)
    change(d)
    return Morphology.from_dict(d)


@pytest.mark.parametrize("name", ["thesis-1", "thesis-2", "thesis-3", "hexapod", "quad-3seg"])
def test_built_in_models_have_no_errors(name):
    report = check_model(name)
    assert report.ok, [f.message for f in report.errors]
    assert set(report.load) == set(load_model(name).joint_names)
    assert all(v == 0.0 for v in report.clearance_m.values())
    assert all(not st["torso_on_floor"] for st in report.stances.values())


def test_a_heavy_body_is_too_much_for_the_servos():
    report = check_model(variant(lambda d: d["torso"].update(mass_kg=12.0)))
    assert "weak-servo" in report.codes() and not report.ok
    msg = next(f.message for f in report.errors if f.code == "weak-servo")
    assert "xl430-w250" in msg and "bent 30°" in msg and "stronger servo" in msg
    assert max(report.load.values()) >= 0.95
    # the same body on a servo three times as strong stands
    strong = check_model(variant(lambda d: d.update(servo="xm430-w350") or d["torso"].update(mass_kg=4.0)))
    assert "weak-servo" not in strong.codes()


def test_load_grows_with_mass_and_warns_before_it_fails():
    light = check_model("thesis-1")
    heavier = check_model(variant(lambda d: d["torso"].update(mass_kg=5.0)))
    assert max(heavier.load.values()) > 3 * max(light.load.values())
    weak = check_model(variant(lambda d: d.update(servo="scs0009")))
    assert "servo-margin" in weak.codes() and weak.ok  # a warning, not an error


def test_a_short_leg_cannot_reach_the_floor():
    def shorten(d):
        d["legs"][3]["segments"][1]["size_m"][2] = 0.06  # rr lower bar 9 → 6 cm

    report = check_model(variant(shorten))
    errs = [f for f in report.errors if f.code == "short-leg"]
    assert len(errs) == 1 and "'rr'" in errs[0].message and "3.0 cm" in errs[0].message
    assert report.clearance_m["rr"] == pytest.approx(0.03, abs=1e-3)
    assert report.clearance_m["fl"] == 0.0


def test_overlapping_legs_and_legs_that_meet_when_swung():
    report = check_model(variant(lambda d: d["legs"][2].update(attach_m=[0.08, 0.075, 0.0])))
    errs = [f for f in report.errors if f.code == "overlap"]
    assert len(errs) == 1 and "'fl'" in errs[0].message and "'rl'" in errs[0].message
    apart = check_model(variant(lambda d: [leg.update(attach_m=[leg["attach_m"][0] * 3, *leg["attach_m"][1:]])
                                           for leg in d["legs"]]))
    assert "legs-meet" not in apart.codes() and "overlap" not in apart.codes()
    assert "legs-meet" in check_model("thesis-1").codes()  # 18 cm legs, hips 18 cm apart


def test_a_body_without_rear_legs_tips_over():
    def front_only(d):
        d["legs"][2]["attach_m"] = [0.09, 0.0, 0.0]
        d["legs"][3]["attach_m"] = [0.05, 0.0, 0.0]

    report = check_model(variant(front_only))
    assert "tips-over" in report.codes()
    assert "leg-in-torso" in report.codes()  # attach points inside the torso box


def test_bent_stance_zigzags():
    m = load_model("quad-3seg")
    angles = stance_deg(m, 20.0).reshape(4, 3)
    assert angles.tolist() == [[160.0, 220.0, 140.0]] * 4


def test_cli_exit_codes(tmp_path, capsys):
    assert main(["check-model", "thesis-2"]) == 0
    out = capsys.readouterr().out
    assert "OK: 0 error(s)" in out and "stance bent 30°" in out
    assert out.splitlines()[-1] == "next: gaitbot evolve --model thesis-2 --generations 40 --out runs/thesis-2"
    d = copy.deepcopy(BASE)
    d["torso"]["mass_kg"] = 12.0
    bad = tmp_path / "heavy.toml"
    bad.write_text(_toml(d))
    assert main(["check-model", str(bad), "--json"]) == 1
    rep = json.loads(capsys.readouterr().out)
    assert rep["ok"] is False and any(f["code"] == "weak-servo" for f in rep["findings"])
    broken = tmp_path / "broken.toml"
    broken.write_text('name = "x"\n[torso]\nsize_m = [0.1, 0.1]\nmass_kg = 1\n')
    assert main(["check-model", str(broken)]) == 2
    assert "size_m" in capsys.readouterr().err


def _toml(d):
    lines = [f'name = "{d["name"]}"', f'servo = "{d["servo"]}"', "[torso]",
             f'size_m = {d["torso"]["size_m"]}', f'mass_kg = {d["torso"]["mass_kg"]}']
    for leg in d["legs"]:
        lines += ["[[legs]]", f'name = "{leg["name"]}"', f'attach_m = {leg["attach_m"]}', "segments = ["]
        lines += [f'  {{ name = "{s["name"]}", size_m = {s["size_m"]}, mass_kg = {s["mass_kg"]} }},'
                  for s in leg["segments"]]
        lines.append("]")
    return "\n".join(lines) + "\n"
