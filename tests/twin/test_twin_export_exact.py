"""export-mjcf writes the twin itself: a gait replayed in plain MuJoCo from the exported file
goes the distance ``gaitbot simulate`` reports (issue 13), for every built-in model."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from gaitbot.gait import Gait
from gaitbot.twin.build import angle_to_qpos_rad, build_spec, to_mjcf
from gaitbot.twin.evaluate import evaluate
from gaitbot.twin.mjcf import ExportError, exact_xml
from gaitbot.twin.morphology import list_models, load_model

RESULTS = Path(__file__).resolve().parents[2] / "docs" / "results" / "thesis"
COMMITTED = {"thesis-1": "thesis-1/seed0", "thesis-2": "thesis-2/seed4", "thesis-3": "thesis-3/seed3"}


def _gait_angles(name: str) -> np.ndarray:
    """A committed evolved gait where there is one, else a seeded random grid gait (deg)."""
    if name in COMMITTED:
        return Gait.load(RESULTS / COMMITTED[name] / "best.json").angles_deg
    morph = load_model(name)
    levels = np.random.default_rng(13).integers(0, 8, size=(8, morph.n_joints))
    return 110.0 + 20.0 * levels


def _plain_replay(xml: str, angles_deg: np.ndarray, *, duration_s: float, pose_s: float) -> float:
    """Planar torso displacement (m) of a plain ``mj_step`` loop over the exported model.

    The documented schedule: start at key ``home``; pose k (cycling) is commanded from step
    round(k·pose_s/timestep); ctrl = hinge target in radians (angle − 180°).
    """
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    start = data.qpos[:2].copy()
    ctrl = angle_to_qpos_rad(angles_deg)
    dt = model.opt.timestep
    k = 0
    for step in range(int(round(duration_s / dt))):
        while int(round(k * pose_s / dt)) <= step:
            data.ctrl[:] = ctrl[k % len(ctrl)]
            k += 1
        mujoco.mj_step(model, data)
    return float(np.hypot(*(data.qpos[:2] - start)))


@pytest.mark.parametrize("name", list_models())
def test_exported_mjcf_replays_to_the_same_distance(name):
    angles = _gait_angles(name)
    duration = 20.0 if name in COMMITTED else 5.0
    ours = evaluate(name, angles[None], duration_s=duration, pose_s=1 / 3, nthread=1).distance_m[0]
    plain = _plain_replay(to_mjcf(name), angles, duration_s=duration, pose_s=1 / 3)
    assert abs(plain - ours) <= 1e-9, (name, plain, ours)
    assert ours > 0.05  # the gait moves: a frozen body would agree trivially


def test_mujocos_own_writer_is_not_exact():
    """The reason exact_xml exists: to_xml's 6 digits give another model (guards the test above)."""
    spec = build_spec("thesis-3")
    reference = spec.compile()
    rounded = mujoco.MjModel.from_xml_string(spec.to_xml())
    assert rounded.opt.timestep != reference.opt.timestep
    exact = mujoco.MjModel.from_xml_string(exact_xml(build_spec("thesis-3")))
    assert exact.opt.timestep == reference.opt.timestep


def test_export_refuses_text_that_reads_back_differently(monkeypatch):
    """If the rewrite missed a number, the read-back comparison names the field."""
    import gaitbot.twin.mjcf as mjcf

    monkeypatch.setattr(mjcf, "_rewrite", lambda *a, **k: None)  # MuJoCo's 6-digit text as is
    with pytest.raises(ExportError, match="does not read back"):
        mjcf.exact_xml(build_spec("thesis-1"))


def test_export_cli_writes_the_exact_file(tmp_path):
    out = tmp_path / "m.xml"
    proc = subprocess.run([sys.executable, "-m", "gaitbot", "export-mjcf", "thesis-2", "-o", str(out)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert out.read_text() == to_mjcf("thesis-2")
    assert 'timestep="0.0022222222222222222"' in out.read_text()


ROBOTS = sorted((Path(__file__).resolve().parents[2] / "calibration").glob("*.robot.toml"))


@pytest.mark.parametrize("robot", ROBOTS, ids=lambda p: p.stem)
def test_a_robots_twin_exports_exactly_too(robot):
    """Per-joint servos (bam-m1: friction, own damping) differ from their class in the last
    bits; the export must still be the twin itself."""
    from gaitbot.hil.servo_params import robot_twin_servos

    model, servo_params = robot_twin_servos(robot)
    angles = _gait_angles(load_model(model).name)
    ours = evaluate(model, angles[None], duration_s=5.0, pose_s=1 / 3, nthread=1,
                    servo_params=servo_params).distance_m[0]
    plain = _plain_replay(to_mjcf(model, servo_params=servo_params), angles, duration_s=5.0, pose_s=1 / 3)
    assert abs(plain - ours) <= 1e-9, (robot.name, plain, ours)
