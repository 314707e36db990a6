"""One angle → tick mapping (issue 18): every path that turns a joint angle into a servo tick
gives the tick exact arithmetic gives, for every servo model of the catalog, at exactly
half-tick angles too.

The paths: the calibration (``Calibration.angles_to_ticks``, ``JointCalibration.tick``, its
soft limits), deploy's player (``plan``'s goal ticks), the board's gait table (encoded and
decoded as uploaded), ``gaitbot identify``'s goal writes and the hil twin's present ticks (both
over an emulated bus). The oracle is ``exact_tick``: rationals, no floating point.

A seeded numpy sweep: per model, gaits whose per-joint grids are angles exactly half a tick
from neutral (``(2k + 1) × span / (2 × resolution)`` degrees, exact in binary), random angles
and the thesis grid, on a robot with mixed directions and neutrals off mid-range.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from gaitbot.board import GaitTable, table_from_calibration
from gaitbot.deploy import plan
from gaitbot.gait import ANGLE_MAX_DEG, ANGLE_MIN_DEG, THESIS_LEVELS_DEG, Gait
from gaitbot.robot import (
    DEFAULT_SOFT_MARGIN_DEG,
    Calibration,
    JointServo,
    Robot,
    TickLimitError,
    calibration_from_neutrals,
    starter_robot,
)
from gaitbot.servo.catalog import SERVOS, Reg, ServoModel
from gaitbot.twin.morphology import load_model

MODEL = "thesis-1"
JOINTS = load_model(MODEL).joint_names
N_LEVELS = len(THESIS_LEVELS_DEG)


def exact_tick(angle_deg: float, neutral: int, direction: int, m: ServoModel) -> int:
    """neutral + round(direction × (angle − 180) × resolution / span), halves away from zero,
    in exact rationals (the float ``angle_deg`` taken at its exact binary value)."""
    x = direction * (Fraction(angle_deg) - 180) * m.resolution / Fraction(m.span_deg)
    sign = 1 if x >= 0 else -1
    return neutral + sign * int(abs(x) + Fraction(1, 2))


def exact_ticks(cal: Calibration, angles_deg: np.ndarray) -> np.ndarray:
    """``exact_tick`` of a table (..., n_joints) on ``cal``."""
    a = np.asarray(angles_deg, dtype=float)
    out = np.empty(a.shape, dtype=np.int64)
    for idx in np.ndindex(a.shape):
        jc, js = cal.joints[idx[-1]], cal.robot.joints[idx[-1]]
        out[idx] = exact_tick(float(a[idx]), jc.neutral_tick, jc.direction, js.servo_model)
    return out


def robot_of(m: ServoModel) -> Robot:
    baud = 1_000_000 if 1_000_000 in m.baud_codes else max(m.baud_codes)
    return Robot(name=f"sweep-{m.name}", model=MODEL, joints=tuple(JointServo(j, k + 1, m.name)
                                                                  for k, j in enumerate(JOINTS)),
                 protocol=m.protocol, baud=baud)


def calibration_of(m: ServoModel, rng: np.random.Generator) -> Calibration:
    """Mixed directions (two mirrored joints at least) and neutrals up to 10° off mid-range."""
    robot = robot_of(m)
    mid = (m.max_tick + 1) // 2
    off = int(10 * m.ticks_per_rev / 360)
    neutrals = {j: mid + int(rng.integers(-off, off + 1)) for j in JOINTS}
    directions = {j: (1, -1)[k % 2] if k < 4 else int(rng.choice((1, -1))) for k, j in enumerate(JOINTS)}
    return calibration_from_neutrals(robot, neutrals, directions)


def half_tick_grid(m: ServoModel, jc, rng: np.random.Generator) -> list[float]:
    """``N_LEVELS`` gait angles in 110°..250° each exactly half a tick from ``jc``'s neutral."""
    step = m.span_deg / (2 * m.resolution)          # half a tick in degrees, exact in binary
    top = int((ANGLE_MAX_DEG - 180.0) / step) // 2 - 1
    ks = rng.choice(np.arange(-top, top), size=N_LEVELS, replace=False)
    angles = sorted(180.0 + (2 * int(k) + 1) * step for k in ks)
    for a in angles:                                 # the premise: exactly half a tick, in range
        x = jc.direction * (Fraction(a) - 180) * m.resolution / Fraction(m.span_deg)
        assert x.denominator == 2 and ANGLE_MIN_DEG <= a <= ANGLE_MAX_DEG
    return angles


def sweep_gaits(cal: Calibration, rng: np.random.Generator) -> list[Gait]:
    """Gaits of ``N_LEVELS`` poses (a board table's size): half-tick grids, random grids, the thesis's."""
    gaits = []
    models = [js.servo_model for js in cal.robot.joints]
    for kind in ("half", "half", "half", "random", "thesis"):
        if kind == "half":
            grids = [half_tick_grid(m, jc, rng) for m, jc in zip(models, cal.joints)]
        elif kind == "random":
            grids = [sorted(rng.uniform(ANGLE_MIN_DEG, ANGLE_MAX_DEG, N_LEVELS).tolist()) for _ in JOINTS]
        else:
            grids = [list(THESIS_LEVELS_DEG) for _ in JOINTS]
        levels = np.array([rng.permutation(N_LEVELS) for _ in JOINTS]).T   # (poses, joints): every level once
        angles = np.array([[grids[j][levels[p, j]] for j in range(len(JOINTS))] for p in range(N_LEVELS)])
        gaits.append(Gait(model=MODEL, joints=JOINTS, angles_deg=angles, levels_deg=grids))
    return gaits


@pytest.fixture(scope="module", params=sorted(SERVOS), ids=sorted(SERVOS))
def sweep(request):
    m = SERVOS[request.param]
    rng = np.random.default_rng(18)
    cal = calibration_of(m, rng)
    return m, cal, sweep_gaits(cal, rng)


def test_the_calibration_gives_the_exact_ticks(sweep):
    m, cal, gaits = sweep
    for g in gaits:
        want = exact_ticks(cal, g.angles_deg)
        assert cal.angles_to_ticks(g.angles_deg).tolist() == want.tolist()
        one_by_one = [[jc.tick(a) for jc, a in zip(cal.joints, row)] for row in g.angles_deg]
        assert one_by_one == want.tolist()
        mirrored = want - np.array([jc.neutral_tick for jc in cal.joints])
        # a mirrored joint's tick is the exact mirror of its twin's about neutral
        for k, jc in enumerate(cal.joints):
            other = Calibration(robot=cal.robot, joints=tuple(
                type(j)(j.joint, j.servo_id, j.neutral_tick, -j.direction, j.min_tick, j.max_tick, j.ticks_per_rev)
                if i == k else j for i, j in enumerate(cal.joints)))
            flipped = other.angles_to_ticks(g.angles_deg, check=False)[:, k] - jc.neutral_tick
            assert flipped.tolist() == (-mirrored[:, k]).tolist()


def test_the_soft_limits_are_the_exact_ticks_of_their_angles(sweep):
    m, cal, _ = sweep
    for jc in cal.joints:
        lo = exact_tick(180.0 - DEFAULT_SOFT_MARGIN_DEG, jc.neutral_tick, 1, m)
        hi = exact_tick(180.0 + DEFAULT_SOFT_MARGIN_DEG, jc.neutral_tick, 1, m)
        assert (jc.min_tick, jc.max_tick) == (max(0, lo), min(m.max_tick, hi))
    limits = {j: (-61.5, 47.25) for j in JOINTS}
    _, starter, _ = starter_robot("s", MODEL, JOINTS, m.name, limits_deg=limits)
    mid = (m.max_tick + 1) // 2
    for jc in starter.joints:
        assert jc.min_tick == max(0, exact_tick(180.0 - 61.5, mid, 1, m))
        assert jc.max_tick == min(m.max_tick, exact_tick(180.0 + 47.25, mid, 1, m))
    jc = cal.joints[0]
    beyond = jc.limits_deg[1] + 2.0
    with pytest.raises(TickLimitError, match=f"joint {jc.joint}: .* outside its soft limits"):
        jc.tick(beyond)
    assert jc.tick(beyond, check=False) == exact_tick(beyond, jc.neutral_tick, jc.direction, m)


def test_deploy_and_the_board_table_give_the_exact_ticks(sweep):
    m, cal, gaits = sweep
    for g in gaits:
        want = exact_ticks(cal, g.angles_deg).tolist()
        assert plan(g, cal, cycles=1).goal_ticks.tolist() == want
        table = table_from_calibration(g, cal)
        sent = GaitTable.from_bytes(table.to_bytes())    # what the board stores and plays
        assert [list(row) for row in sent.ticks] == want
        assert list(sent.watch.stand) == [jc.neutral_tick for jc in cal.joints]


def test_identify_and_the_hil_twin_give_the_exact_ticks(sweep, tmp_path):
    from gaitbot.hil.clock import SharedClock
    from gaitbot.hil.identify import run_steps
    from gaitbot.hil.twin_servos import TwinServos
    from gaitbot.servo.bus import open_bus
    from gaitbot.twin.build import angle_to_qpos_rad

    m, cal, gaits = sweep
    clock = SharedClock(tmp_path / "clock", create=True, start_s=1.0)  # lockstep: sleep moves it on
    twin = TwinServos(cal, clock=clock.now, held=True)
    bus = open_bus(protocol=cal.robot.protocol, baud=cal.robot.baud, servos=cal.robot.servos,
                   port_handler=twin.emulator.memory_port())
    k = 1  # a mirrored joint
    assert cal.joints[k].direction == -1
    written: list[int] = []
    twin.servos[k].listeners.append(lambda s, reg, v: written.append(v) if reg == Reg.GOAL_POSITION else None)
    steps = list(gaits[0].levels_deg[k])              # half-tick angles
    run_steps(bus, cal, JOINTS[k], steps_deg=steps, hold_s=0.02, sample_s=0.01, clock=clock.now, sleep=clock.sleep)
    jc = cal.joints[k]
    assert written[-len(steps):] == [exact_tick(a, jc.neutral_tick, jc.direction, m) for a in steps]

    # the twin's present ticks: joint angles set in the twin, read back over the bus
    exact_back = 0
    for g in gaits:
        for row in g.angles_deg:
            twin.data.qpos[twin._qadr] = angle_to_qpos_rad(row)
            twin._push_state()
            held = twin.joint_angles_deg()
            exact_back += int(np.sum(held == row))
            got = bus.sync_read(Reg.PRESENT_POSITION, list(cal.robot.servo_ids))
            assert [got[j.servo_id] for j in cal.joints] == exact_ticks(cal, held).tolist()
    assert exact_back > len(gaits) * N_LEVELS  # many half-tick angles survive degrees → radians → degrees
    twin.close()
    clock.close()
