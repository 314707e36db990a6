"""Real bench logs in, servo files out (issue 32): BAM's log format, joint fits over gains, held-out logs."""

import dataclasses
import json

import bam_reference as ref
import numpy as np
import pytest

from gaitbot.cli import main
from gaitbot.errors import GaitbotError
from gaitbot.servo.servo_file import get_servo, read_servo_file
from gaitbot.twin.bench import GoalLog, Pendulum, read_bam_log, read_bench_log, run_bench


def _bam_log(path, t, goal, enable, q, *, kp, vin=7.4, mass=0.49, length=0.1, arm_mass=None):
    """A log in BAM's format (``bam/logs.py``; the files of ../shared/data/servo-logs)."""
    data = {"mass": mass, "length": length, "kp": kp, "vin": vin, "motor": "xl330", "trajectory": "x",
            "entries": [{"timestamp": float(a), "goal_position": float(b), "position": float(c),
                         "torque_enable": bool(e), "speed": 0.0, "load": 0.0, "input_volts": vin, "temp": 30.0}
                        for a, b, c, e in zip(t, goal, q, enable)]}
    if arm_mass is not None:
        data["arm_mass"] = arm_mass
    path.write_text(json.dumps(data), encoding="utf-8")
    return path


def test_a_bam_log_is_read_as_it_is(tmp_path):
    t = np.arange(0.0, 1.0, 0.005)
    p = _bam_log(tmp_path / "a.json", t, np.sin(t), t < 0.5, 0.9 * np.sin(t), kp=100)
    log = read_bam_log(p)
    assert (log.kp, log.vin_v) == (100.0, 7.4)
    assert log.pendulum == Pendulum(0.49, 0.0, 0.1)  # arm_mass absent = 0
    assert np.array_equal(log.goals.t_s, t) and np.array_equal(log.position_rad, 0.9 * np.sin(t))
    assert np.array_equal(log.goals.enable, t < 0.5)
    p2 = _bam_log(tmp_path / "b.json", t, np.sin(t), t < 0.5, np.sin(t), kp=400, arm_mass=0.02)
    assert read_bench_log(p2).pendulum.arm_mass_kg == 0.02
    with pytest.raises(GaitbotError, match="carries its own mass"):
        read_bench_log(p2, pendulum=Pendulum(0.1, 0.0, 0.1))


@pytest.mark.parametrize("text, match", [
    ("{", "not valid JSON"),
    ("[]", "a BAM log is a JSON object"),
    ('{"mass": 0.5, "length": 0.1, "entries": []}', "no 'kp'"),
    ('{"mass": 0.5, "length": 0.1, "kp": 32, "entries": [{"timestamp": 0}]}', "at least 2 entries"),
    ('{"mass": 0.5, "length": 0.1, "kp": 32, "entries": [{"timestamp": 0}, {"timestamp": 1}]}', "lacks a number"),
    ('{"mass": -1, "length": 0.1, "kp": 32, "entries": [' + ",".join(
        ['{"timestamp": %d, "goal_position": 0, "position": 0, "torque_enable": true}' % i for i in range(2)])
     + "]}", "mass: -1 must be a number"),
])
def test_a_bad_bam_log_is_one_line_and_exit_2(tmp_path, capsys, text, match):
    p = tmp_path / "bad.json"
    p.write_text(text, encoding="utf-8")
    assert main(["identify", "--bench", "xl330-m288", "--log", str(p), "--out", str(tmp_path / "x.servo.toml")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and match in err, err
    assert not (tmp_path / "x.servo.toml").exists()


def test_a_joint_fit_over_one_gain_improves_the_other_held_out(tmp_path, capsys):
    """Logs made by a servo with a duty → torque knee (the XL330's, issue 32), at kp 400 and kp 100:
    fitted on kp 400 only, the kp 100 log (held out) must come much closer than with the catalog's
    figures, and the file must record both gains' errors."""
    base = get_servo("xl330-m288")
    truth = dataclasses.replace(base.physics, kt_nm_per_a=0.31, resistance_ohm=2.9, duty_knee=0.22, knee_slope=0.45)
    pendulum = Pendulum(0.49, 0.0, 0.1)
    paths = {}
    for kp, name in ((400, "lift_and_drop"), (100, "sin_time_square")):
        t, g, e = ref.goal_rows(name, dt=0.01, duration=3.0)
        q = run_bench(base, GoalLog(t, g, e), pendulum, kp=kp, vin_v=7.4, measured=truth)
        paths[kp] = _bam_log(tmp_path / f"kp{kp}.json", t, g, e, q, kp=kp)
    out = tmp_path / "fit.servo.toml"
    argv = ["identify", "--bench", "xl330-m288", "--log", str(paths[400]), "--check", str(paths[100]),
            "--fit", "kt_nm_per_a,resistance_ohm,duty_knee,knee_slope", "--max-evals", "70", "--out", str(out)]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "held out" in printed and str(paths[100]) in printed
    model, prov = read_servo_file(out)
    (fitted,), (held,) = [r for r in prov.logs if not r.held_out], [r for r in prov.logs if r.held_out]
    assert (fitted.kp, held.kp) == (400.0, 100.0)
    assert fitted.mae_after_mrad < 0.5 * fitted.mae_before_mrad
    assert held.mae_after_mrad < 0.75 * held.mae_before_mrad  # generalises to the gain it never saw (20.1 -> 14.0)
    assert model.physics.duty_knee is not None
    assert (tmp_path / "fit.servo.png").stat().st_size > 10_000
    # and the file plays on the bench as any servo name does
    assert main(["bench-servo", str(out), "--goal", str(_goal_csv(tmp_path)), "--mass", "0.49", "--arm-mass", "0",
                 "--length", "0.1", "--kp", "100", "--vin", "7.4", "--out", str(tmp_path / "o.csv")]) == 0


def _goal_csv(tmp_path):
    p = tmp_path / "g.csv"
    p.write_text("t,goal_rad,torque_enable\n0,0,1\n0.5,-1.0,1\n1.0,-1.0,0\n")
    return p


def test_a_gearbox_friction_fitted_on_kp_100_carries_up_to_kp_400(tmp_path):
    """Logs made by a servo whose load-dependent friction and stiction act on BAM's gearbox torque
    |τ_ext − τ_drive| (``friction_external_weight`` 1, the XL330 file's, issue 32): fitted on kp 100
    only, with the weight among the figures (it starts at 1), the kp 400 log held out comes
    closer than with the same fit on the drive alone, and the file records the weight."""
    base = get_servo("xl330-m288")
    truth = dataclasses.replace(base.physics, friction_load_ratio=0.05, stiction_load_ratio=0.2,
                                friction_external_weight=1.0)
    pendulum = Pendulum(0.49, 0.0, 0.1)
    paths = {}
    for kp in (100, 400):
        t, g, e = ref.goal_rows("lift_and_drop", dt=0.01, duration=3.0)
        q = run_bench(base, GoalLog(t, g, e), pendulum, kp=kp, vin_v=7.4, measured=truth)
        paths[kp] = _bam_log(tmp_path / f"kp{kp}.json", t, g, e, q, kp=kp)
    held = {}
    for weight in ("", ",friction_external_weight"):
        out = tmp_path / f"fit{len(weight)}.servo.toml"
        argv = ["identify", "--bench", "xl330-m288", "--log", str(paths[100]), "--check", str(paths[400]),
                "--fit", "friction_load_ratio,stiction_load_ratio" + weight, "--max-evals", "60", "--out", str(out)]
        assert main(argv) == 0
        model, prov = read_servo_file(out)
        held[weight] = [r for r in prov.logs if r.held_out][0].mae_after_mrad
        assert (model.physics.friction_external_weight > 0.5) == bool(weight)
    assert held[",friction_external_weight"] < 0.7 * held[""], held
