"""The gait value, the genome codec (THESIS.md §4) and the gait file."""

import json

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from gaitbot.gait import (
    THESIS_LEVELS_DEG,
    Gait,
    GaitError,
    angle_levels_deg,
    decode_genome,
    encode_genome,
    genome_length,
)

JOINTS = [f"j{i}" for i in range(8)]


def test_thesis_grid_and_length():
    assert THESIS_LEVELS_DEG == (110, 130, 150, 170, 190, 210, 230, 250)
    assert genome_length(8) == 192
    assert angle_levels_deg(4) == pytest.approx((110, 110 + 140 / 3, 110 + 280 / 3, 250))


def test_bit_order_is_pose_major_joint_then_msb_first():
    # Pose 0, joint 1 = 0b001 (130°); pose 1, joint 0 = 0b100 (190°); everything else 0 (110°).
    bits = ["0"] * 192
    bits[3 + 2] = "1"
    bits[24 + 0] = "1"
    angles = decode_genome("".join(bits), 8)
    assert angles.shape == (8, 8)
    assert angles[0, 1] == 130 and angles[1, 0] == 190
    assert (np.delete(angles.ravel(), [1, 8]) == 110).all()


@given(st.integers(1, 12), st.integers(1, 10), st.sampled_from([2, 4, 8, 16]), st.data())
def test_codec_round_trips_any_shape(n_joints, n_poses, n_levels, data):
    n = genome_length(n_joints, n_poses, n_levels)
    bits = "".join(data.draw(st.lists(st.sampled_from("01"), min_size=n, max_size=n)))
    angles = decode_genome(bits, n_joints, n_poses, n_levels)
    assert encode_genome(angles, n_levels) == bits


def test_file_round_trip(tmp_path):
    rng = np.random.default_rng(1)
    bits = "".join(map(str, rng.integers(0, 2, 192)))
    g = Gait.from_genome(bits, model="thesis-1", joints=JOINTS, fitness=1.5, provenance={"seed": 3})
    path = g.save(tmp_path / "g.json")
    data = json.loads(path.read_text())
    assert data["format"] == "gaitbot.gait/1" and data["genome"] == bits
    back = Gait.load(path)
    assert back.genome == bits and back.fitness == 1.5 and back.provenance == {"seed": 3}
    assert np.array_equal(back.angles_deg, g.angles_deg)
    assert not list(tmp_path.glob(".*tmp"))  # no temp file left behind


def test_pose_index_wraps():
    g = Gait.from_genome("0" * 192, model="m", joints=JOINTS)
    assert [g.pose_index_at(t) for t in (0, 0.34, 1.0, 2.67, 2.68)] == [0, 1, 3, 0, 0]
    assert g.cycle_s == pytest.approx(8 / 3)


def _good():
    return Gait.from_genome("0" * 192, model="thesis-1", joints=JOINTS).to_dict()


@pytest.mark.parametrize("mutate, field", [
    (lambda d: d.update(format="gaitbot.gait/9"), "format"),
    (lambda d: d["angles_deg"][2].pop(), "angles_deg[2]"),
    (lambda d: d["angles_deg"][0].__setitem__(3, 175), "angles_deg[0][3]"),
    (lambda d: d["angles_deg"][0].__setitem__(3, "x"), "angles_deg[0][3]"),
    (lambda d: d.update(genome="1" + d["genome"][1:]), "genome"),
    (lambda d: d.update(genome="2" * 192), "genome"),
    (lambda d: d.update(pose_s=0), "pose_s"),
    (lambda d: d.pop("model"), "model"),
    (lambda d: d.update(joints=["a"] * 8), "joints"),
    (lambda d: d.update(levels_deg=[110, 120, 250]), "levels_deg"),
])
def test_bad_fields_are_named(mutate, field):
    d = _good()
    mutate(d)
    with pytest.raises(GaitError) as err:
        Gait.from_dict(d)
    assert str(err.value).startswith(field), str(err.value)
    assert "\n" not in str(err.value)


def test_load_errors_are_one_line(tmp_path):
    with pytest.raises(GaitError, match="no such gait file"):
        Gait.load(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(GaitError, match="not valid JSON"):
        Gait.load(bad)


def test_atomic_write_gives_the_usual_file_mode(tmp_path):
    import os
    path = Gait.from_genome("0" * 192, model="m", joints=JOINTS).save(tmp_path / "g.json")
    mask = os.umask(0)
    os.umask(mask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~mask
