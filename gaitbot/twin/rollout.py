"""One rollout: n simulations stepped through a gait's pose schedule, measured between blocks.

Every simulation of the twin — ``evaluate`` (the thesis's score), ``trials.evaluate_trials``
(randomized worlds, the walk fitness), ``transfer`` (perturbed worlds), ``render.trace`` and
``check`` — steps through this one schedule:

* the run lasts ``round(duration_s / timestep)`` steps;
* pose k (cycling through the gait's poses) is commanded at step ``round(k · pose_s /
  timestep)``, exact whenever the timestep divides the pose period (1/450 s: 150 steps per
  1/3 s); with a latency of d steps it reaches the servos d steps later, and until the first
  command arrives they hold the home pose;
* the control is constant between block edges: every commanded switch (and, with latency,
  every delayed switch), every ``sample_steps`` steps, and the end. Measures sample the
  state after every block.

``rollout`` runs the simulations batched (``mujoco.batch``: in C on ``nthread`` threads,
bit-identical to a plain loop at any thread count); ``replay`` is the plain loop over one
``MjData`` with the same schedule, yielding the live data (``render`` draws it). The batched
path is tested bit-exact against ``replay`` (tests/twin/test_twin_rollout.py).

Two simulations of the twin step on their own, by decision: ``gaitbot identify``'s servo fit
(``hil/identify.py``) replays a *measured* goal log at the log's own instants, not a pose
period, hundreds of times per fit, through MuJoCo's C ``rollout`` (every control known in
advance, no Python between steps); and the twin-driven servo emulator (``hil/twin_servos.py``)
steps as commands arrive on the bus, which no schedule can know in advance.

Conditions a rollout can apply per simulation, besides its compiled model (``models``):
``delay_steps`` (command latency), ``offset_rad`` (a fixed offset of each pose's targets, the
backlash of ``transfer``), ``noise_rad`` (Gaussian noise on the targets, drawn anew every
block from ``rng``: a position sensor's noise as the servo acts on it), ``start_qpos`` /
``start_qvel`` (a start state other than standing at home).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterator, Mapping, Protocol, Sequence

import mujoco
import mujoco.batch
import numpy as np

from gaitbot.errors import GaitbotError
from gaitbot.protections import NONE, READ_PERIOD_S, TRIP_NAMES, StallLimits, StallWatch, load_pct
from gaitbot.twin.build import HOME_KEY
from gaitbot.twin.fitness import heading_xy, planar_distance_m, up_z


def run_steps(duration_s: float, timestep_s: float) -> int:
    """Steps of a run of ``duration_s`` seconds (at least one, else a one-line error)."""
    if isinstance(duration_s, bool) or not isinstance(duration_s, (int, float)) or not duration_s > 0:
        raise GaitbotError(f"duration_s: {duration_s!r}, expected a positive number of seconds")
    total = int(round(duration_s / timestep_s))
    if total < 1:
        raise GaitbotError(f"duration_s: {duration_s!r} s is shorter than one timestep ({timestep_s:g} s)")
    return total


def switch_steps(total_steps: int, pose_s: float, timestep_s: float) -> np.ndarray:
    """Steps at which poses 0, 1, 2, … are commanded (through and past the end of the run)."""
    return np.array([int(round(p * pose_s / timestep_s))
                     for p in range(int(total_steps * timestep_s / pose_s) + 2)])


def step_edges(total_steps: int, switches: np.ndarray, *, sample_steps: int,
               delays: Sequence[int] | np.ndarray = (0,)) -> list[int]:
    """Block edges, sorted: 0, the end, every ``sample_steps``, every switch delayed by each of ``delays``."""
    edges = {0, total_steps}
    edges.update(range(0, total_steps, max(1, int(sample_steps))))
    for d in np.unique(np.asarray(delays, dtype=int)):
        edges.update(int(s) + int(d) for s in switches if int(s) + int(d) < total_steps)
    return sorted(e for e in edges if 0 <= e <= total_steps)


def pose_in_force(step: int, delay_steps: np.ndarray | int, switches: np.ndarray,
                  n_poses: int) -> tuple[np.ndarray, np.ndarray]:
    """Pose index each simulation's servos hold at ``step`` when commands arrive ``delay_steps`` late.

    ``switches``: the steps at which poses 0, 1, 2, … are commanded. Returns (pose index,
    arrived): ``arrived`` is False before the first command reached the servos (they hold the
    start pose).
    """
    since = step - np.asarray(delay_steps)
    count = np.searchsorted(switches, since, side="right")  # commands issued by then
    return (count - 1) % n_poses, since >= 0


def schedule(duration_s: float, pose_s: float, timestep_s: float, n_poses: int, *,
             sample_s: float = 1.0 / 30.0) -> list[tuple[int, int]]:
    """The blocks of a run without latency: ``[(pose_index, n_steps), …]`` in order, summing to
    the run's steps; a block ends at every pose switch and every multiple of ``sample_s``."""
    total = run_steps(duration_s, timestep_s)
    switches = switch_steps(total, pose_s, timestep_s)
    edges = step_edges(total, switches, sample_steps=int(round(sample_s / timestep_s)))
    return [(int(pose_in_force(a, 0, switches, n_poses)[0]), b - a) for a, b in zip(edges[:-1], edges[1:])]


class Measure(Protocol):
    """What a rollout measures. ``start`` sees the state before the first step, ``sample`` after
    every block (``dt_s``: the block's length, seconds), ``finish`` the end state; all get the
    ``Sims`` of the rollout. ``finish`` returns name → (nsim, …) arrays."""

    def start(self, sims: "Sims") -> None: ...

    def sample(self, sims: "Sims", dt_s: float) -> None: ...

    def finish(self, sims: "Sims") -> Mapping[str, np.ndarray]: ...


@dataclass(frozen=True)
class Sims:
    """The live state of a rollout's simulations: ``qpos`` (nsim, nq), ``qvel`` (nsim, nv) and
    ``bind(name)`` for any other ``MjData`` field, (nsim, …), views into the batch."""

    batch: Any
    model: mujoco.MjModel
    qpos: np.ndarray
    qvel: np.ndarray

    def bind(self, name: str) -> np.ndarray:
        return self.batch.bind(name)


class Torso:
    """The torso's start and end: ``start_pos_m``, ``end_pos_m`` (nsim, 3), ``heading_xy`` (nsim, 2)
    (the start heading), ``min_height_m`` (lowest sampled centre height), ``up_z`` (the end)."""

    def start(self, sims: Sims) -> None:
        self.p0 = sims.qpos[:, 0:3].copy()
        self.h0 = heading_xy(sims.qpos[:, 3:7])
        self.min_z = self.p0[:, 2].copy()

    def sample(self, sims: Sims, dt_s: float) -> None:
        np.minimum(self.min_z, sims.qpos[:, 2], out=self.min_z)

    def finish(self, sims: Sims) -> dict[str, np.ndarray]:
        return {"start_pos_m": self.p0, "end_pos_m": sims.qpos[:, 0:3].copy(), "heading_xy": self.h0,
                "min_height_m": self.min_z.copy(), "up_z": up_z(sims.qpos[:, 3:7])}


class ProtectionMeasure:
    """The robot's protections (``gaitbot.protections``) applied to every sample of every
    simulation: each servo's load (actuator force over its force range, %, as the emulator's
    present-load register reports it), its goal (the control in force) and its position
    (degrees). ``finish`` gives, (nsim,) each: ``trip`` the first trip's code (0 none, 1 stall,
    2 overload), ``trip_joint`` (actuator index, -1 none), ``trip_s`` (seconds from the start;
    the run's length where none) and ``reach_m``, the torso's planar distance from its start at
    the trip (at the end where none): a trip ends that world's run there; ``end_up_z`` the
    torso's up axis z at the end (the flip rule's input)."""

    def __init__(self, limits: StallLimits, *, period_s: float = READ_PERIOD_S) -> None:
        self.limits, self.period_s = limits, period_s  # applied at the first sample after every period_s

    def start(self, sims: Sims) -> None:
        m = sims.model
        n = sims.qpos.shape[0]
        self.qadr = m.jnt_qposadr[m.actuator_trnid[:, 0]]
        self.force = sims.bind("actuator_force")
        self.ctrl = sims.bind("ctrl")
        self.limit = m.actuator_forcerange[:, 1].copy()
        self.watch = StallWatch((n, m.nu), self.limits)
        self.t_s, self.next_s = 0.0, 0.0
        self.trip = np.zeros(n, dtype=np.int8)
        self.joint = np.full(n, -1)
        self.at_s = np.full(n, np.inf)
        self.p0 = sims.qpos[:, 0:3].copy()
        self.pos = np.zeros((n, 3))

    def sample(self, sims: Sims, dt_s: float) -> None:
        self.t_s += dt_s
        if not self.limits.enabled or self.t_s < self.next_s - 1e-9:
            return
        self.next_s += self.period_s * max(1, int((self.t_s - self.next_s) // self.period_s) + 1)
        code = self.watch.update(self.t_s, load_pct(self.force, self.limit), np.degrees(self.ctrl),
                                 np.degrees(sims.qpos[:, self.qadr]))
        new = (code != NONE).any(axis=1) & (self.trip == NONE)
        if new.any():
            rows = np.flatnonzero(new)
            first = np.argmax(code[rows] != NONE, axis=1)
            self.trip[rows] = code[rows, first]
            self.joint[rows] = first
            self.at_s[rows] = self.t_s
            self.pos[rows] = sims.qpos[rows, 0:3]

    def finish(self, sims: Sims) -> dict[str, np.ndarray]:
        pos = np.where((self.trip != NONE)[:, None], self.pos, sims.qpos[:, 0:3])
        return {"trip": self.trip.astype(float), "trip_joint": self.joint.astype(float),
                "trip_s": np.where(np.isfinite(self.at_s), self.at_s, self.t_s), "reach_m": planar_distance_m(self.p0, pos),
                "end_up_z": up_z(sims.qpos[:, 3:7])}


def trip_kind(code: float) -> str | None:
    """The protection a ``ProtectionMeasure`` code names ("stall", "overload"), None for none."""
    return TRIP_NAMES.get(int(code))


@dataclass(frozen=True)
class RolloutResult:
    """``ok``: (nsim,) the simulation ran clean (no MuJoCo warning or error, finite state);
    ``measured``: every measure's ``finish`` merged, name → (nsim, …)."""

    ok: np.ndarray
    measured: Mapping[str, np.ndarray]
    timestep_s: float
    steps: int


def rollout(model: mujoco.MjModel, ctrl_rad: np.ndarray, *, duration_s: float, pose_s: float,
            sample_steps: int, measures: Sequence[Measure] = (), nthread: int = 1,
            gait_of: np.ndarray | None = None, models: Sequence[mujoco.MjModel] | None = None,
            delay_steps: np.ndarray | None = None, edge_delays: np.ndarray | None = None,
            offset_rad: np.ndarray | None = None, noise_rad: np.ndarray | None = None,
            rng: np.random.Generator | Sequence[np.random.Generator] | None = None, start_qpos: np.ndarray | None = None,
            start_qvel: np.ndarray | None = None, qpos_offset: np.ndarray | None = None,
            forward: bool = False) -> RolloutResult:
    """Step simulations through the pose schedule of ``ctrl_rad`` and measure them.

    Args:
      model: the compiled twin (key ``home`` is the start; its timestep sets the schedule).
      ctrl_rad: servo targets, radians, (n_gaits, n_poses, nu).
      duration_s: simulated seconds. pose_s: seconds per pose.
      sample_steps: a block edge every this many steps (measures sample after every block).
      measures: objects with ``start`` / ``sample`` / ``finish`` (``Measure``).
      nthread: threads of the batch.
      gait_of: (nsim,) the gait each simulation plays (default: one simulation per gait).
      models: (nsim,) compiled models, one per simulation, same structure and timestep as
        ``model`` (default: ``model`` for all).
      delay_steps: (nsim,) command latency, steps (default 0).
      edge_delays: latencies (steps) whose delayed switches are also block edges (default:
        ``delay_steps``'s own); a chunk of a larger call passes the whole call's so its
        samples fall where the whole call's do.
      offset_rad: (nsim, n_poses, nu) added to each pose's targets (default none).
      noise_rad: (nsim,) standard deviation of Gaussian noise on the targets, radians, drawn
        anew at every block edge that is a multiple of ``sample_steps`` (held in between) from
        ``rng``: one generator for all, or a sequence of one per simulation (then a
        simulation's noise does not depend on the others in the batch).
      start_qpos, start_qvel: (nsim, nq) / (nsim, nv) start state instead of key ``home``
        (rows broadcast). qpos_offset: (nsim, nq) added to the start positions (the initial
        jitter of randomized trials). forward: recompute derived quantities after setting them.

    Returns:
      A ``RolloutResult``. A simulation that fails stops there (``ok`` False) while the others
      go on; results do not depend on ``nthread`` or on what else is in the batch.
    """
    ctrl_rad = np.asarray(ctrl_rad, dtype=float)
    n_gaits, n_poses, nu = ctrl_rad.shape
    gait_of = np.arange(n_gaits) if gait_of is None else np.asarray(gait_of)
    nsim = gait_of.shape[0]
    timestep = float(model.opt.timestep)
    total = run_steps(duration_s, timestep)
    delay = np.zeros(nsim, dtype=int) if delay_steps is None else np.asarray(delay_steps, dtype=int)
    switches = switch_steps(total, pose_s, timestep)
    edges = step_edges(total, switches, sample_steps=sample_steps,
                       delays=delay if edge_delays is None else np.concatenate([delay, edge_delays]))
    if noise_rad is not None and rng is None:
        raise GaitbotError("rollout: noise_rad needs rng, the generator its noise is drawn from")

    batch = mujoco.batch.Batch(model, nsim, max(1, min(int(nthread), nsim)))
    if models is not None:
        batch.set_models(list(models))
    keyid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, HOME_KEY)
    batch.reset(keyframe=keyid)
    sims = Sims(batch, model, batch.bind("qpos"), batch.bind("qvel"))
    ctrl = batch.bind("ctrl")
    if qpos_offset is not None:
        sims.qpos[:] = sims.qpos + np.asarray(qpos_offset, dtype=float)
    if start_qpos is not None:
        sims.qpos[:] = np.broadcast_to(np.asarray(start_qpos, dtype=float), sims.qpos.shape)
    if start_qvel is not None:
        sims.qvel[:] = np.broadcast_to(np.asarray(start_qvel, dtype=float), sims.qvel.shape)
    if forward:
        batch.forward()
    for m in measures:
        m.start(sims)

    home = model.key_ctrl[keyid].copy() if model.nkey else np.zeros(model.nu)
    table = ctrl_rad[gait_of]  # (nsim, n_poses, nu)
    if offset_rad is not None:
        table = table + np.asarray(offset_rad, dtype=float)
    rows = np.arange(nsim)
    ok = np.ones(nsim, dtype=bool)
    ids = None  # all simulations, until one fails
    current = None
    noise = np.zeros((nsim, nu))
    per_sim = noise_rad is not None and not isinstance(rng, np.random.Generator)
    for a, b in zip(edges[:-1], edges[1:]):
        pose, arrived = pose_in_force(a, delay, switches, n_poses)
        held = (pose.tobytes(), arrived.tobytes())
        if noise_rad is not None:
            if a % max(1, int(sample_steps)) == 0:
                draw = (np.stack([g.standard_normal(nu) for g in rng]) if per_sim
                        else rng.standard_normal((nsim, nu)))
                noise = draw * np.asarray(noise_rad, dtype=float)[:, None]
            ctrl[:] = np.where(arrived[:, None], table[rows, pose], home[None, :]) + noise
        elif held != current:
            ctrl[:] = np.where(arrived[:, None], table[rows, pose], home[None, :])
            current = held
        try:
            batch.step(ids, nstep=b - a)
        except mujoco.batch.SimulationError as exc:
            ok[exc.ids] = False  # simulation ids, global
            ids = np.flatnonzero(ok)
            if ids.size == 0:
                break
        for m in measures:
            m.sample(sims, (b - a) * timestep)
    warned = np.asarray(batch.warning).reshape(nsim, -1).any(axis=1)
    ok &= ~warned & np.isfinite(batch.state).all(axis=1)
    measured: dict[str, np.ndarray] = {}
    for m in measures:
        measured.update(m.finish(sims))
    return RolloutResult(ok=ok, measured=measured, timestep_s=timestep, steps=total)


def replay(model: mujoco.MjModel, ctrl_rad: np.ndarray, *, duration_s: float, pose_s: float,
           sample_steps: int, data: mujoco.MjData | None = None) -> Iterator[tuple[int, mujoco.MjData]]:
    """The plain loop of one simulation: yield ``(steps_done, data)`` at the start and after every
    block of ``rollout``'s schedule (no latency). ``ctrl_rad``: (n_poses, nu) radians. The
    yielded ``MjData`` is live (copy what you keep); ``data``: one to reuse (it is reset)."""
    ctrl_rad = np.asarray(ctrl_rad, dtype=float)
    timestep = float(model.opt.timestep)
    total = run_steps(duration_s, timestep)
    switches = switch_steps(total, pose_s, timestep)
    edges = step_edges(total, switches, sample_steps=sample_steps)
    data = mujoco.MjData(model) if data is None else data
    mujoco.mj_resetDataKeyframe(model, data, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, HOME_KEY))
    mujoco.mj_forward(model, data)
    yield 0, data
    for a, b in zip(edges[:-1], edges[1:]):
        pose, _ = pose_in_force(a, 0, switches, ctrl_rad.shape[0])
        data.ctrl[:] = ctrl_rad[int(pose)]
        for _ in range(b - a):
            mujoco.mj_step(model, data)
        yield b, data
