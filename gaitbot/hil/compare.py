"""The reality gap as a number: a deploy telemetry log replayed in the twin, joint by joint.

    from gaitbot.hil.compare import compare_telemetry, plot_comparison
    res = compare_telemetry("best.telemetry-….csv", cal)     # cal: the robot's Calibration
    print(res.table())                                       # per joint: RMS and max error, degrees
    plot_comparison(res, "compare.png")

The replay (our reading of "replays the commanded angles in the twin"):

1. The twin starts as the twin-driven emulator does: standing straight (every joint 180°),
   torque on; the goals ramp, in ticks, from 180° to the log's first commanded pose over
   ``max(RAMP_MIN_S, largest move / RAMP_SPEED_DEG_S)`` seconds in ``RAMP_STEP_S`` steps,
   as ``gaitbot deploy``'s default ramp does; t0 (the log's ``t_s = 0``) is ``T0_DELAY_S``
   after it, as in the player.
2. Pose switch i happens at ``t0 + i × pose_s``; switch i is the log's rows with
   ``cycle × n_poses + pose = i``; its command is their ``cmd_*_deg``, turned into ticks and
   back through the calibration like every goal the host sends. ``pose_s`` is the gait's
   period, read off the log (see ``infer_pose_s``) unless given (the log does not record it).
3. At each row's ``t_s`` the twin's joint angles are sampled; the error is the logged
   ``present_*_deg`` minus the twin's.

On the twin-driven emulator's own log the two run the same physics from the same start with
the same command times, so the error is tick quantization (±0.04° on 4096-tick servos) and
the physics step grid (a switch lands up to one 2.2 ms step apart). On a real robot the
error shows which joint the twin gets wrong (a weak servo, a slipping horn, a wrong mass).
Known limit: a real robot's start pose before the ramp is unknown; the replay starts from 180°.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gaitbot.errors import GaitbotError
from gaitbot.robot import Calibration

#: The player's default ramp (gaitbot.deploy.ramp), mirrored here: hil does not import deploy.
RAMP_SPEED_DEG_S = 30.0
RAMP_MIN_S = 2.0
RAMP_STEP_S = 0.02
#: The move to the standing pose when a play ends takes at least this long (gaitbot.deploy.stop).
STOP_MIN_S = 1.0
#: t0 follows the end of the ramp by this much in the player (``run_schedule``).
T0_DELAY_S = 0.01
#: ``Comparison.table`` marks the worst joint only above this RMS, degrees.
MARK_DEG = 0.5


class CompareError(GaitbotError):
    """A telemetry log that cannot be replayed; names the file and the problem."""


@dataclass(frozen=True)
class Comparison:
    """A telemetry log against the twin. Arrays: ``t_s`` (n,) seconds after t0;
    ``cmd_deg``, ``logged_deg``, ``twin_deg`` (n, n_joints) degrees; ``rms_deg``, ``max_deg``
    (n_joints,) degrees of |logged − twin|; ``pose_s`` the period used."""

    joints: tuple[str, ...]
    t_s: np.ndarray
    cmd_deg: np.ndarray
    logged_deg: np.ndarray
    twin_deg: np.ndarray
    rms_deg: np.ndarray
    max_deg: np.ndarray
    pose_s: float
    source: str = ""

    def table(self) -> str:
        """One line per joint: RMS and max tracking error, degrees; the worst joint marked when
        its RMS is above ``MARK_DEG`` (below that the gap is tick-sized noise)."""
        worst = int(np.nanargmax(self.rms_deg)) if len(self.joints) else -1
        w = max(len("joint"), *(len(j) for j in self.joints))
        lines = [f"{'joint':<{w}}  rms_deg  max_deg"]
        for k, j in enumerate(self.joints):
            mark = "  <- largest gap" if k == worst and self.rms_deg[k] > MARK_DEG else ""
            lines.append(f"{j:<{w}}  {self.rms_deg[k]:7.3f}  {self.max_deg[k]:7.3f}{mark}")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        return {"source": self.source, "pose_s": self.pose_s, "rows": int(self.t_s.size),
                "joints": {j: {"rms_deg": float(self.rms_deg[k]), "max_deg": float(self.max_deg[k])}
                           for k, j in enumerate(self.joints)}}


def read_log(path: str | os.PathLike, joints) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(t_s (n,), switch index (n,) int, cmd_deg (n, J), present_deg (n, J)) from a telemetry CSV."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except FileNotFoundError:
        raise CompareError(f"{path}: no such telemetry file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CompareError(f"{path}: cannot read telemetry ({exc})") from None
    if not lines:
        raise CompareError(f"{path}: empty; expected a gaitbot deploy telemetry CSV")
    header = lines[0].split(",")
    need = ["t_s", "pose", "cycle"] + [f"cmd_{j}_deg" for j in joints] + [f"present_{j}_deg" for j in joints]
    missing = [c for c in need if c not in header]
    if missing:
        raise CompareError(f"{path}: no column {missing[0]!r}; is this telemetry from this robot? "
                           f"(its joints: {', '.join(joints)})")
    col = {c: header.index(c) for c in need}
    rows = []
    for n, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        cells = line.split(",")
        if len(cells) != len(header):
            raise CompareError(f"{path}: line {n} has {len(cells)} cells, the header {len(header)}: "
                               "is not a row of numbers (a cut-off log? delete that line)")
        try:
            rows.append([float(cells[col[c]]) for c in need])
        except (ValueError, IndexError):
            raise CompareError(f"{path}: line {n} is not a row of numbers (a cut-off log? delete that line)") from None
    if not rows:
        raise CompareError(f"{path}: no rows; the deploy logged nothing (did it reach the first pose?)")
    a = np.array(rows)
    J = len(joints)
    pose, cycle = a[:, 1].astype(int), a[:, 2].astype(int)
    n_poses = int(pose.max()) + 1
    return a[:, 0], cycle * n_poses + pose, a[:, 3:3 + J], a[:, 3 + J:3 + 2 * J]


def infer_pose_s(t_s: np.ndarray, switch: np.ndarray) -> float:
    """The pose period, seconds: the smallest ``t_s / i`` over each switch i ≥ 1's first row.

    Switch i is written at ``i × period`` and its first read follows after a delay δ ≥ 0, so
    each ratio is ``period + δ / i`` ≥ period: the smallest is the tightest bound, off by
    δ / i_max (lockstep: exact; real time, δ ≈ 2 ms over 18 switches: +0.1 ms). (A least-squares
    slope was tried and is worse: δ varies from switch to switch on a loaded machine.)
    """
    best = math.inf
    for i in np.unique(switch):
        if i >= 1:
            best = min(best, float(t_s[switch == i].min()) / int(i))
    if not math.isfinite(best):
        raise CompareError("telemetry: only the first pose was logged; pass --pose-s")
    return best


def compare_telemetry(path: str | os.PathLike, calibration: Calibration, *, pose_s: float | None = None,
                      servo_params=None, held: bool = False) -> Comparison:
    """Replay the log at ``path`` in the twin of ``calibration.robot`` and measure the gap (see module doc)."""
    from gaitbot.hil.twin_servos import TwinServos

    joints = calibration.robot.joint_names
    t_s, switch, cmd, logged = read_log(path, joints)
    if pose_s is None:
        pose_s = infer_pose_s(t_s, switch)
    elif not (isinstance(pose_s, (int, float)) and pose_s > 0):
        raise CompareError(f"pose_s: {pose_s!r} must be a positive number of seconds")
    order = np.argsort(t_s, kind="stable")
    t_s, switch, cmd, logged = t_s[order], switch[order], cmd[order], logged[order]
    clock = _Clock()
    twin = TwinServos(calibration, clock=clock.now, held=held, servo_params=servo_params, background=False)
    # commands per switch, through the calibration (as the host sends them)
    cmd_of = {}
    for i in np.unique(switch):
        cmd_of[int(i)] = calibration.angles_to_ticks(cmd[switch == i][0], check=False)
    t0 = ramp_in(twin, clock, cmd_of[int(switch.min())])
    events = [(t0 + i * pose_s, 0, i) for i in cmd_of] + [(t0 + t, 1, n) for n, t in enumerate(t_s)]
    events.sort()
    twin_deg = np.empty_like(logged)
    for t, kind, i in events:
        clock.t = t
        if kind == 0:
            twin.set_goals(cmd_of[i])
        else:
            with twin.lock:
                twin.sync()
                twin_deg[i] = twin.joint_angles_deg()
    twin.close()
    err = np.abs(logged - twin_deg)
    return Comparison(joints=tuple(joints), t_s=t_s, cmd_deg=cmd, logged_deg=logged, twin_deg=twin_deg,
                      rms_deg=np.sqrt(np.nanmean(err ** 2, axis=0)), max_deg=np.nanmax(err, axis=0),
                      pose_s=float(pose_s), source=str(path))


class _Clock:
    t = 0.0

    def now(self) -> float:
        return self.t


def ramp_in(twin, clock: _Clock, first_ticks) -> float:
    """Torque on at ``clock.t = 0`` and the player's default ramp from where the servos are to
    ``first_ticks`` (n_joints,); returns t0, the time of the first pose switch."""
    clock.t = 0.0
    twin.set_torque(True)
    return ramp_goals(twin, clock, 0.0, first_ticks, min_s=RAMP_MIN_S) + T0_DELAY_S


def ramp_goals(twin, clock: _Clock, t_start: float, goal_ticks, *, min_s: float) -> float:
    """The player's ramp (``gaitbot.deploy.ramp.ramp_steps``, mirrored) from the twin's goals to
    ``goal_ticks`` (n_joints,), starting at clock time ``t_start``: step s written at
    ``t_start + (s − 1) × RAMP_STEP_S``; returns the time the ramp ends."""
    start = np.array(twin.goal_ticks, dtype=float)  # a copy: set_goals changes the goals
    goal = np.asarray(goal_ticks, dtype=float)
    tpd = np.abs(twin.ticks_per_deg)
    duration = max(min_s, float(np.max(np.abs(goal - start) / tpd)) / RAMP_SPEED_DEG_S)
    k = max(1, math.ceil(duration / RAMP_STEP_S - 1e-9))
    for s in range(1, k + 1):
        clock.t = t_start + (s - 1) * RAMP_STEP_S
        twin.set_goals(goal if s == k else start + np.rint(s / k * (goal - start)))
    return t_start + k * RAMP_STEP_S


def plot_comparison(res: Comparison, path: str | os.PathLike, *, title: str | None = None) -> Path:
    """A PNG: one panel per joint, logged present angle, twin angle and command over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(res.joints)
    cols = 2 if n > 3 else 1
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(6.5 * cols, 1.9 * rows + 0.8), sharex=True, squeeze=False)
    for k, j in enumerate(res.joints):
        ax = axes[k // cols][k % cols] if cols > 1 else axes[k][0]
        ax.step(res.t_s, res.cmd_deg[:, k], where="post", color="0.7", lw=1.0, label="commanded")
        ax.plot(res.t_s, res.logged_deg[:, k], color="tab:blue", lw=1.4, label="logged (telemetry)")
        ax.plot(res.t_s, res.twin_deg[:, k], color="tab:orange", lw=1.2, ls="--", label="twin replay")
        ax.set_title(f"{j}: rms {res.rms_deg[k]:.2f}°, max {res.max_deg[k]:.2f}°", fontsize=9)
        ax.set_ylabel("angle (°)", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    for k in range(n, rows * cols):
        axes[k // cols][k % cols].set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("time after the first pose switch (s)", fontsize=8)
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper right", ncol=3, fontsize=8)
    fig.suptitle(title or f"telemetry vs twin ({Path(res.source).name})", fontsize=10, x=0.02, ha="left")
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)
    return path
