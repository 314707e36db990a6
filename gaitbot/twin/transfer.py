"""The transfer figure of a gait: how much of its distance it keeps in worlds near the twin.

A gait evolved in one exact simulation may be an artefact of it: the twin is chaotic, and a
real bench differs from it by more than any one of these perturbations. ``transfer`` replays
a gait under a versioned suite of perturbations of the world, the servos and the integrator
(``SUITES``, data below): each factor alone at both ends of its range, then ``samples``
worlds with every continuous factor drawn at once (uniform in its range, from ``seed``). It
reports the distance *kept*, perturbed ÷ nominal, per condition, and the summary a user can
act on: median kept, 10th percentile kept, share of samples keeping ≥ 80 %, share ending
upright.

Suite ``transfer-v2`` (the default; ranges centred on the twin where the truth may lie
either side, one-sided where the twin is the ideal and a real servo can only be worse):

| factor | low | high | why this range |
|---|---|---|---|
| ``friction`` | 0.7 | 1.3 | floor μ factor: printed feet on wood, tile, paper differ by tens of % |
| ``mass`` | 0.9 | 1.1 | every body's mass and inertia: printed parts, cables, screws |
| ``com_x_m`` | −0.005 | 0.005 | every body's centre of mass shifted along x (m): wiring, infill |
| ``tilt_deg`` | −3 | 3 | floor pitched about y (degrees): a bench is rarely level |
| ``contact_damping`` | 0.5 | 1.5 | the floor contact's damping (restitution): ×0.5 bounces more, ×1.5 is deader; rubber, PLA and wood feet differ |
| ``torque`` | 0.85 | 1.15 | stall torque per servo: supply voltage, temperature, wear (±15 %) |
| ``speed`` | 0.85 | 1.15 | no-load speed per servo (damping and armature × 1/speed) |
| ``kp`` | 0.7 | 1.3 | position-control stiffness: firmware gains differ from the model's |
| ``deadband_deg`` | 0 | 0.5 | the servo does not push until its error exceeds the deadband: dry friction of kp × deadband on each servo joint |
| ``backlash_deg`` | 0 | 1 | gear play: each pose's target lags half the play behind, against the direction the joint last moved |
| ``noise_deg`` | 0 | 0.3 | position-sensor noise (σ, degrees): the servo acts on a target off by fresh Gaussian noise every 1/150 s |
| ``latency_s`` | 0 | 0.03 | command latency (s): USB adapter latency timer, bus load |
| ``timestep`` | ½ | — | the integrator at half the timestep (a numerical artefact test) |
| ``rounded`` | 6 digits | — | the model's numbers rounded as MuJoCo's XML writer rounds them |

Where the servo ranges come from (our reading, no datasheet states them): magnetic-encoder
servos (Dynamixel X, Feetech STS) resolve 4096 ticks per turn (0.088°) and hold within a tick
or two, so a deadband up to 0.5° and sensor noise up to 0.3° cover them and the worse
potentiometer servos; printed-gear and cheap metal-gear hobby servos show up to about 1° of
play at the horn. ``transfer-v1`` (the first ten rows above without contact damping,
deadband, backlash and noise) stays available as ``suite="transfer-v1"``; a transfer.json
records its ``suite`` so figures of different suites are never compared.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Callable, Mapping, Sequence

import mujoco
import numpy as np

from gaitbot.errors import GaitbotError
from gaitbot.gait import Gait
from gaitbot.gait_transfer import summary_text
from gaitbot.protections import UPRIGHT_MIN_COS
from gaitbot.twin.build import build_spec
from gaitbot.twin.evaluate import compiled_model, default_nthread, gait_controls
from gaitbot.twin.fitness import planar_distance_m
from gaitbot.twin.morphology import Morphology, as_morphology
from gaitbot.twin.perturb import centred, model_part, perturbed_model
from gaitbot.twin.rollout import Torso, rollout
from gaitbot.world import NOMINAL as WORLD_NOMINAL

SUITE_VERSION = "transfer-v2"  # the default suite; also "transfer-v1"
TRAINING_SUITE = "transfer-v2"  # the ranges --randomize transfer trains on (Randomize.transfer; issue 31)
KEEP_SHARE = 0.8  # a sample "keeps" the gait when it goes ≥ 80 % of the nominal distance


@dataclass(frozen=True)
class Factor:
    """One perturbation: its name, range (low, high) and unit; ``kind`` is how it is applied."""

    name: str
    low: float
    high: float
    unit: str
    kind: str  # "model" (a changed MjModel), "control" (latency, backlash, noise), or "integrator"
    #            (one-at-a-time only)


_V1 = (
    Factor("friction", 0.7, 1.3, "×", "model"),
    Factor("mass", 0.9, 1.1, "×", "model"),
    Factor("com_x_m", -0.005, 0.005, "m", "model"),
    Factor("tilt_deg", -3.0, 3.0, "°", "model"),
    Factor("torque", 0.85, 1.15, "×", "model"),
    Factor("speed", 0.85, 1.15, "×", "model"),
    Factor("kp", 0.7, 1.3, "×", "model"),
    Factor("latency_s", 0.0, 0.03, "s", "control"),
    Factor("timestep", 0.5, 0.5, "×", "integrator"),
    Factor("rounded", 6.0, 6.0, "digits", "integrator"),
)
SUITES: Mapping[str, tuple[Factor, ...]] = MappingProxyType({
    "transfer-v1": _V1,
    "transfer-v2": _V1[:4] + (Factor("contact_damping", 0.5, 1.5, "×", "model"),) + _V1[4:7] + (
        Factor("deadband_deg", 0.0, 0.5, "°", "model"),
        Factor("backlash_deg", 0.0, 1.0, "°", "control"),
        Factor("noise_deg", 0.0, 0.3, "°", "control"),
    ) + _V1[7:],
})
#: Every factor's nominal value (``gaitbot.world``'s), and "damping": the servo joints' damping
#: alone (the probe's; in no suite).
NOMINAL = MappingProxyType({**WORLD_NOMINAL, "damping": 1.0})
NOISE_STEPS = 3  # sensor noise is drawn anew every 3 steps (1/150 s at the twin's 1/450 s)


class TransferError(GaitbotError):
    """A bad transfer request (unknown suite, no samples, a gait that does not move)."""


def backlash_offsets(ctrl_rad: np.ndarray, backlash_deg: float) -> np.ndarray:
    """Target offsets (n_poses, nu) radians of gear play ``backlash_deg``: each pose's target lags
    half the play behind, against the direction its joint last moved (cyclically through the
    gait; a joint that never moves keeps no offset)."""
    ctrl_rad = np.asarray(ctrl_rad, dtype=float)
    half = math.radians(backlash_deg) / 2.0
    step = ctrl_rad - np.roll(ctrl_rad, 1, axis=0)  # pose k minus pose k−1 (pose 0: the last)
    side = np.zeros(ctrl_rad.shape[1])
    out = np.zeros_like(ctrl_rad)
    for _ in range(2):  # twice round the cycle: a hold inherits the side of the last move
        for k in range(ctrl_rad.shape[0]):
            side = np.where(step[k] != 0, np.sign(step[k]), side)
            out[k] = -side * half
    return out


@dataclass(frozen=True)
class TransferResult:
    """The transfer figure of one gait (plain data in ``to_dict``; distances in metres)."""

    suite: str
    nominal_m: float
    nominal_upright: bool
    factors: list[dict[str, Any]]   # name, unit, low, high, kept_low, kept_high (kept: ÷ nominal)
    samples: list[dict[str, Any]]   # the drawn values, distance_m, kept, upright
    seed: int
    duration_s: float
    world: Mapping[str, float] = field(default_factory=dict)  # the world the suite is centred on ({}: the twin's)

    @property
    def sample_kept(self) -> np.ndarray:
        return np.array([s["kept"] for s in self.samples])

    def summary(self) -> dict[str, float]:
        kept = self.sample_kept
        every = np.concatenate([kept, [k for f in self.factors for k in (f["kept_low"], f["kept_high"])
                                       if k is not None]])
        return {"median_kept": float(np.median(every)), "p10_kept": float(np.percentile(every, 10)),
                "share_keeping_80": float(np.mean(kept >= KEEP_SHARE)),
                "share_upright": float(np.mean([s["upright"] for s in self.samples]))}

    def summary_text(self) -> str:
        """The summary as one line a person reads."""
        return summary_text(self.summary(), len(self.samples))

    def to_dict(self) -> dict[str, Any]:
        d = {"format": "gaitbot.transfer/1", "suite": self.suite, "seed": self.seed,
             "duration_s": self.duration_s, "nominal_m": self.nominal_m,
             "nominal_upright": self.nominal_upright, "summary": self.summary(),
             "factors": self.factors, "samples": self.samples}
        if self.world:
            d["world"] = dict(self.world)  # centred on a robot file's world (absent: the twin's)
        return d


def condition_distances(model: Any, gait: Gait, conditions: Sequence[Mapping[str, float]], *,
                        servo_params: Mapping[str, Mapping[str, Any]] | None = None, duration_s: float,
                        seed: int, first: int = 0, all_latencies_s: Sequence[float] | None = None,
                        nthread: int | None = None, base: mujoco.MjModel | None = None
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Distance (m) and upright flag of ``gait`` in each condition (``NOMINAL`` keys), one
    simulation each, through the one rollout. ``first``: the index of ``conditions[0]`` in the
    whole suite, which seeds each condition's sensor noise, and ``all_latencies_s`` the whole
    suite's latencies (block edges): a chunk of the suite scores exactly as the whole does.
    ``base``: the compiled model to perturb (default: the twin of ``model`` and ``servo_params``)."""
    morph = as_morphology(model)
    base = compiled_model(morph, servo_params) if base is None else base
    ctrl, pose_s = gait_controls(morph, [gait])
    timestep = float(base.opt.timestep)
    full = [{**NOMINAL, **c} for c in conditions]
    delay = np.array([int(round(c["latency_s"] / timestep)) for c in full])
    edges = None if all_latencies_s is None else np.round(np.asarray(all_latencies_s) / timestep).astype(int)
    offsets = np.stack([backlash_offsets(ctrl[0], c["backlash_deg"]) for c in full])
    noise = np.radians([c["noise_deg"] for c in full])
    rngs = [np.random.default_rng([int(seed), 0x7EA5, 1, first + i]) for i in range(len(full))]
    run = rollout(base, ctrl, duration_s=duration_s, pose_s=pose_s, sample_steps=NOISE_STEPS,
                  measures=[Torso()], nthread=default_nthread() if nthread is None else nthread,
                  gait_of=np.zeros(len(full), dtype=int), models=[perturbed_model(base, c) for c in full],
                  delay_steps=delay, edge_delays=edges, offset_rad=offsets,
                  noise_rad=noise if noise.any() else None, rng=rngs if noise.any() else None)
    dist = np.where(run.ok, planar_distance_m(run.measured["start_pos_m"], run.measured["end_pos_m"]), 0.0)
    return dist, (run.measured["up_z"] >= UPRIGHT_MIN_COS) & run.ok


def check_samples(samples: Any) -> int:
    """``samples``, a transfer's number of joint draws, or a one-line ``TransferError``."""
    if isinstance(samples, bool) or not isinstance(samples, int) or not 1 <= samples <= 10_000:
        raise TransferError(f"--samples: {samples!r}; expected a whole number from 1 to 10000")
    return samples


def _suite_conditions(continuous: Sequence[Factor], samples: int,
                      seed: int) -> tuple[list[dict[str, float]], list[dict[str, float]]]:
    """(all conditions: nominal, each factor at low then high, then the draws; the ``samples`` draws)."""
    rng = np.random.default_rng([int(seed), 0x7EA5])
    conditions: list[dict[str, float]] = [{}]
    for f in continuous:
        conditions += [{f.name: f.low}, {f.name: f.high}]
    drawn = [{f.name: float(rng.uniform(f.low, f.high)) for f in continuous} for _ in range(samples)]
    return conditions + drawn, drawn


def _add_integrator_rows(rows: list[dict[str, Any]], morph: Morphology, gait: Gait, factors: Sequence[Factor],
                         kept: Callable[[float], float], *, servo_params, duration_s: float, seed: int,
                         world: Mapping[str, float], progress: Callable[[int, int], None] | None,
                         done: int, total: int) -> None:
    """Append a row per integrator factor (its own compiled model, so its own call) to ``rows``."""
    for f in factors:
        if f.kind != "integrator":
            continue
        if f.name == "timestep":
            spec = build_spec(morph, servo_params=servo_params)
            spec.option.timestep = spec.option.timestep * f.low
            other = spec.compile()
        else:  # "rounded": the model as MuJoCo's own XML writer (6 significant digits) prints it
            other = mujoco.MjModel.from_xml_string(build_spec(morph, servo_params=servo_params).to_xml())
        if world:
            other = perturbed_model(other, model_part(world))
        d, _ = condition_distances(morph, gait, [centred({}, world)] if world else [{}], duration_s=duration_s,
                                   seed=seed, nthread=1, base=other)
        rows.append({"name": f.name, "unit": f.unit, "low": f.low, "high": None,
                     "kept_low": kept(d[0]), "kept_high": None})
        if progress is not None:
            progress(done + sum(r["high"] is None for r in rows), total)


def transfer(model: Any, gait: Gait, *, servo_params: Mapping[str, Mapping[str, Any]] | None = None,
             samples: int = 64, seed: int = 0, suite: str = SUITE_VERSION, duration_s: float = 20.0,
             nthread: int | None = None, run_chunks: Callable[..., tuple[np.ndarray, np.ndarray]] | None = None,
             progress: Callable[[int, int], None] | None = None,
             world: Mapping[str, float] | None = None) -> TransferResult:
    """Replay ``gait`` on ``model`` (a ``Morphology``, name or .toml; with ``servo_params`` as
    ``twin.evaluate.evaluate``) under ``suite``: every factor alone at both ends, then
    ``samples`` joint draws (from ``seed``). Distance fitness over ``duration_s`` seconds.

    ``run_chunks(conditions, all_latencies_s=...)``: scores the suite's conditions elsewhere
    (the Ray backend cuts them into chunks, each scored by ``condition_distances`` with its
    ``first`` index: the same numbers as here); None: here, on ``nthread`` threads.
    ``progress(done, total)``: called as the simulations finish (here they then run in chunks,
    which score exactly as one call does). ``gaitbot.evolve.transfer_record.measure_transfer``
    finds a gait file's body and servos.
    ``world``: centre the suite on this world (``gaitbot.world``'s factors, a fitted robot
    file's): the nominal is the twin in that world, factors multiply and offsets add to it.
    """
    if suite not in SUITES:
        raise TransferError(f"suite: {suite!r}; known suites: {', '.join(SUITES)}")
    check_samples(samples)
    morph = as_morphology(model)
    factors = SUITES[suite]
    continuous = [f for f in factors if f.kind != "integrator"]

    # one call: the nominal world, each continuous factor at both ends, then the joint samples
    conditions, drawn = _suite_conditions(continuous, samples, seed)
    world = dict(world or {})
    base = None
    if world:
        if run_chunks is not None:
            raise TransferError("a world to centre on is scored here only; use --backend local with --robot")
        base = perturbed_model(compiled_model(morph, servo_params), model_part(world))
        conditions = [centred(c, world) for c in conditions]
    lat = [c.get("latency_s", 0.0) for c in conditions]
    total = len(conditions) + sum(f.kind == "integrator" for f in factors)
    if run_chunks is None:
        threads = default_nthread() if nthread is None else nthread
        size = len(conditions) if progress is None else max(16, 4 * threads)
        parts = []
        for first in range(0, len(conditions), size):
            parts.append(condition_distances(morph, gait, conditions[first:first + size], servo_params=servo_params,
                                             duration_s=duration_s, seed=seed, first=first, all_latencies_s=lat,
                                             nthread=threads, base=base))
            if progress is not None:
                progress(min(first + size, len(conditions)), total)
        dist, upright = np.concatenate([d for d, _ in parts]), np.concatenate([u for _, u in parts])
    else:
        dist, upright = run_chunks(conditions, all_latencies_s=lat)
        if progress is not None:
            progress(len(conditions), total)
    nominal = float(dist[0])
    if not nominal > 0:
        raise TransferError("the gait does not move in the nominal twin (distance 0): nothing to keep")

    def kept(d: float) -> float:
        return float(d) / nominal

    rows = []
    for i, f in enumerate(continuous):
        lo, hi = dist[1 + 2 * i], dist[2 + 2 * i]
        rows.append({"name": f.name, "unit": f.unit, "low": f.low, "high": f.high,
                     "kept_low": kept(lo), "kept_high": kept(hi)})
    # the integrator factors: other timesteps, so their own calls
    _add_integrator_rows(rows, morph, gait, factors, kept, servo_params=servo_params, duration_s=duration_s,
                         seed=seed, world=world, progress=progress, done=len(conditions), total=total)
    first = 1 + 2 * len(continuous)
    sample_rows = [{**c, "distance_m": float(dist[first + j]), "kept": kept(dist[first + j]),
                    "upright": bool(upright[first + j])} for j, c in enumerate(drawn)]
    return TransferResult(suite=suite, nominal_m=nominal, nominal_upright=bool(upright[0]), factors=rows,
                          samples=sample_rows, seed=int(seed), duration_s=float(duration_s), world=world)


# --- issue 14's probe: seven one-factor perturbations --------------------------------------

#: The seven one-factor perturbations issue 14 first measured gaits under (docs/transfer.md's
#: last column; ``benchmarks/bench_optimizers.py``): (label, factor, value). ``timestep`` is the
#: integrator at that share of the twin's step; ``damping`` multiplies every servo joint's
#: damping alone (``perturbed_model``'s ``speed`` would move the armature too); the others are
#: ``perturbed_model``'s factors (``torque`` as transfer-v1's: no-load speed kept).
PROBE = (("timestep ×0.5", "timestep", 0.5), ("friction ×0.7", "friction", 0.7),
         ("friction ×0.9", "friction", 0.9), ("mass ×1.1", "mass", 1.1), ("torque ×0.85", "torque", 0.85),
         ("damping ×1.2", "damping", 1.2), ("latency 0.02 s", "latency_s", 0.02))


def probe_model(base: mujoco.MjModel, factor: str, value: float) -> mujoco.MjModel:
    """A copy of ``base`` under one of ``PROBE``'s model factors (not ``timestep``: a new compile)."""
    return perturbed_model(base, {} if factor == "latency_s" else {factor: value})


def probe(model: Any, gaits: list[Gait], *, servo_params: Mapping[str, Mapping[str, Any]] | None = None,
          duration_s: float = 20.0, nthread: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Replay ``gaits`` in the nominal twin and under each of ``PROBE``'s perturbations.

    Returns ``(nominal_m, kept)``: (n,) nominal distances and (n, 7) distance kept (÷ nominal,
    ``nan`` for a gait that does not move), columns in ``PROBE``'s order.
    """
    morph = as_morphology(model)
    conds = [{}] + [{f: v} for _, f, v in PROBE if f != "timestep"]
    lat = [c.get("latency_s", 0.0) for c in conds]
    share = dict((f, v) for _, f, v in PROBE)["timestep"]
    spec = build_spec(morph, servo_params=servo_params)
    spec.option.timestep = spec.option.timestep * share
    half = spec.compile()
    nominal, per = [], []
    for g in gaits:
        d, _ = condition_distances(morph, g, conds, servo_params=servo_params, duration_s=duration_s, seed=0,
                                   all_latencies_s=lat, nthread=nthread)
        t, _ = condition_distances(morph, g, [{}], duration_s=duration_s, seed=0, nthread=1, base=half)
        by = dict(zip([f"{f}={v}" for _, f, v in PROBE if f != "timestep"], d[1:]))
        by[f"timestep={share}"] = t[0]
        nominal.append(d[0])
        per.append([by[f"{f}={v}"] for _, f, v in PROBE])
    nominal_m, per_m = np.array(nominal), np.array(per)
    with np.errstate(divide="ignore", invalid="ignore"):
        kept = np.where(nominal_m[:, None] > 0, per_m / nominal_m[:, None], np.nan)
    return nominal_m, kept
