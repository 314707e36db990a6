"""The new bodies (hexapod, quad-3seg) and the worked example of docs/beyond.md."""

import re
from pathlib import Path

import numpy as np
import pytest

from gaitbot.gait import THESIS_LEVELS_DEG, genome_length
from gaitbot.twin import list_models, load_model
from gaitbot.twin.check import check_model
from gaitbot.twin.evaluate import evaluate

DOCS = Path(__file__).resolve().parents[2] / "docs" / "beyond.md"


def test_new_models_are_built_in_with_the_expected_shape():
    assert {"hexapod", "quad-3seg"} <= set(list_models())
    hexa, quad = load_model("hexapod"), load_model("quad-3seg")
    assert len(hexa.legs) == 6 and all(len(leg.segments) == 2 for leg in hexa.legs)
    assert len(quad.legs) == 4 and all(len(leg.segments) == 3 for leg in quad.legs)
    assert hexa.n_joints == quad.n_joints == 12
    assert genome_length(12) == 288
    assert quad.joint_names[:3] == ("fl_hip", "fl_knee", "fl_ankle")


@pytest.mark.parametrize("name", ["hexapod", "quad-3seg"])
def test_new_models_stand_still_and_stay_stable_under_random_gaits(name):
    m = load_model(name)
    rng = np.random.default_rng(11)
    angles = np.asarray(THESIS_LEVELS_DEG)[rng.integers(0, 8, (12, 8, m.n_joints))]
    angles[0] = 180.0  # standing straight
    res = evaluate(m, angles, duration_s=6.0, nthread=1)
    assert res.ok.all()  # no MuJoCo warning, finite state
    assert res.distance_m[0] < 1e-6 and res.upright[0]
    assert abs(res.min_height_m[0] - m.stand_height_m) < 0.005
    assert res.distance_m[1:].max() > 0.05  # the random gaits do move it


def worked_example() -> str:
    text = DOCS.read_text(encoding="utf-8")
    blocks = re.findall(r"```toml\n(.*?)```", text, flags=re.S)
    assert blocks, "docs/beyond.md has no ```toml block"
    return blocks[0]


def test_the_worked_example_in_the_docs_loads_and_passes_check(tmp_path):
    path = tmp_path / "my-bot.toml"
    path.write_text(worked_example(), encoding="utf-8")
    m = load_model(path)
    assert m.name == "my-bot" and m.n_joints == 8
    assert m.mass_kg == pytest.approx(0.95, abs=0.01)
    report = check_model(m)
    assert report.ok, [f.message for f in report.errors]
