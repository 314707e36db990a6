"""The transfer figure of a gait: how much of its distance it keeps in worlds near the twin.

A gait evolved in one exact simulation may be an artefact of it: the twin is chaotic, and a
real bench differs from it by more than any one of these perturbations. ``transfer`` replays
a gait under a versioned suite of perturbations of the world, the servos and the integrator
(``SUITES``, data below): each factor alone at both ends of its range, then ``samples``
worlds with every continuous factor drawn at once (uniform in its range, from ``seed``). It
reports the distance *kept*, perturbed ÷ nominal, per condition, and the summary a user can
act on: median kept, 10th percentile kept, share of samples keeping ≥ 80 %, share ending
upright.

Suite ``transfer-v1`` (ranges centred on the twin where the truth may lie either side):

| factor | low | high | why this range |
|---|---|---|---|
| ``friction`` | 0.7 | 1.3 | floor μ factor: printed feet on wood, tile, paper differ by tens of % |
| ``mass`` | 0.9 | 1.1 | every body's mass and inertia: printed parts, cables, screws |
| ``com_x_m`` | −0.005 | 0.005 | every body's centre of mass shifted along x (m): wiring, infill |
| ``tilt_deg`` | −3 | 3 | floor pitched about y (degrees): a bench is rarely level |
| ``torque`` | 0.85 | 1.15 | stall torque per servo: supply voltage, temperature, wear (±15 %) |
| ``speed`` | 0.85 | 1.15 | no-load speed per servo (damping and armature × 1/speed) |
| ``kp`` | 0.7 | 1.3 | position-control stiffness: firmware gains differ from the model's |
| ``latency_s`` | 0 | 0.03 | command latency (s): USB adapter latency timer, bus load |
| ``timestep`` | ½ | — | the integrator at half the timestep (a numerical artefact test) |
| ``rounded`` | 6 digits | — | the model's numbers rounded as MuJoCo's XML writer rounds them |

Not yet in v1 (they need a servo controller model, not MuJoCo's ideal position actuator):
deadband, backlash, position-sensor noise, restitution. A new suite gets a new version; old
transfer.json files stay comparable by their ``suite`` field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Mapping

import mujoco
import numpy as np

from gaitbot.errors import GaitbotError
from gaitbot.gait import Gait
from gaitbot.gait_transfer import summary_text
from gaitbot.twin.trials import scale_servos

SUITE_VERSION = "transfer-v1"
KEEP_SHARE = 0.8  # a sample "keeps" the gait when it goes ≥ 80 % of the nominal distance


@dataclass(frozen=True)
class Factor:
    """One perturbation: its name, range (low, high) and unit; ``kind`` is how it is applied."""

    name: str
    low: float
    high: float
    unit: str
    kind: str  # "model" (a changed MjModel), "latency", or "integrator" (one-at-a-time only)


SUITES: Mapping[str, tuple[Factor, ...]] = MappingProxyType({
    SUITE_VERSION: (
        Factor("friction", 0.7, 1.3, "×", "model"),
        Factor("mass", 0.9, 1.1, "×", "model"),
        Factor("com_x_m", -0.005, 0.005, "m", "model"),
        Factor("tilt_deg", -3.0, 3.0, "°", "model"),
        Factor("torque", 0.85, 1.15, "×", "model"),
        Factor("speed", 0.85, 1.15, "×", "model"),
        Factor("kp", 0.7, 1.3, "×", "model"),
        Factor("latency_s", 0.0, 0.03, "s", "latency"),
        Factor("timestep", 0.5, 0.5, "×", "integrator"),
        Factor("rounded", 6.0, 6.0, "digits", "integrator"),
    ),
})
NOMINAL = MappingProxyType({"friction": 1.0, "mass": 1.0, "com_x_m": 0.0, "tilt_deg": 0.0, "torque": 1.0,
                            "speed": 1.0, "kp": 1.0, "latency_s": 0.0})


class TransferError(GaitbotError):
    """A bad transfer request (unknown suite, no samples, a gait that does not move)."""


def perturbed_model(base: mujoco.MjModel, values: Mapping[str, float]) -> mujoco.MjModel:
    """A copy of the compiled twin ``base`` under one condition's model factors (``NOMINAL`` keys)."""
    v = {**NOMINAL, **values}
    m = base.__copy__()
    m.pair_friction[:, 0:2] = base.pair_friction[:, 0:2] * v["friction"]
    m.body_mass[1:] = base.body_mass[1:] * v["mass"]
    m.body_inertia[1:] = base.body_inertia[1:] * v["mass"]
    m.body_ipos[1:, 0] = base.body_ipos[1:, 0] + v["com_x_m"]
    g = float(np.linalg.norm(base.opt.gravity))
    t = math.radians(v["tilt_deg"])  # a floor pitched by t about y: gravity tilts the other way
    m.opt.gravity[:] = [g * math.sin(t), 0.0, -g * math.cos(t)]
    scale_servos(m, base, torque=v["torque"], speed=v["speed"], kp=v["kp"])
    return m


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
        return {"format": "gaitbot.transfer/1", "suite": self.suite, "seed": self.seed,
                "duration_s": self.duration_s, "nominal_m": self.nominal_m,
                "nominal_upright": self.nominal_upright, "summary": self.summary(),
                "factors": self.factors, "samples": self.samples}


def _distances(morph, gait: Gait, models, latencies, *, duration_s: float, nthread: int | None,
               servo_params) -> tuple[np.ndarray, np.ndarray]:
    """Distance (m) and upright flag of ``gait`` in each of ``models`` (one trial each; the
    models share one timestep, which sets the schedule: ``trials.evaluate_trials``)."""
    from gaitbot.twin.trials import Randomize, evaluate_trials, trial_conditions

    k = len(models)
    cond = trial_conditions(morph, k, np.random.default_rng(0), Randomize())
    cond["latency_s"] = np.asarray(latencies, dtype=float)
    res = evaluate_trials(morph, [gait], duration_s=duration_s, fitness="distance", trials=k,
                          conditions=cond, models=list(models), nthread=nthread,
                          servo_params=servo_params)
    return res.per_trial[0], res.per_trial_terms["upright"][0] >= 0.5


def transfer(model: Any, gait: Gait, *, servo_params: Mapping[str, Mapping[str, Any]] | None = None,
             samples: int = 64, seed: int = 0, suite: str = SUITE_VERSION, duration_s: float = 20.0,
             nthread: int | None = None) -> TransferResult:
    """Replay ``gait`` on ``model`` (a ``Morphology``, name or .toml; with ``servo_params`` as
    ``twin.evaluate.evaluate``) under ``suite``: every factor alone at both ends, then
    ``samples`` joint draws (from ``seed``). Distance fitness over ``duration_s`` seconds.

    ``gaitbot.evolve.transfer_record.measure_transfer`` finds a gait file's body and servos.
    """
    from gaitbot.twin.build import build_spec
    from gaitbot.twin.evaluate import compiled_model
    from gaitbot.twin.morphology import as_morphology

    if suite not in SUITES:
        raise TransferError(f"suite: {suite!r}; known suites: {', '.join(SUITES)}")
    if isinstance(samples, bool) or not isinstance(samples, int) or not 1 <= samples <= 10_000:
        raise TransferError(f"--samples: {samples!r}; expected a whole number from 1 to 10000")
    morph = as_morphology(model)
    base = compiled_model(morph, servo_params)
    factors = SUITES[suite]
    continuous = [f for f in factors if f.kind != "integrator"]

    # one call: the nominal world, each continuous factor at both ends, then the joint samples
    rng = np.random.default_rng([int(seed), 0x7EA5])
    conditions: list[dict[str, float]] = [{}]
    for f in continuous:
        conditions += [{f.name: f.low}, {f.name: f.high}]
    drawn = [{f.name: float(rng.uniform(f.low, f.high)) for f in continuous} for _ in range(samples)]
    conditions += drawn
    models = [perturbed_model(base, c) for c in conditions]
    lat = [c.get("latency_s", 0.0) for c in conditions]
    dist, upright = _distances(morph, gait, models, lat, duration_s=duration_s, nthread=nthread,
                               servo_params=servo_params)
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
    for f in factors:
        if f.kind != "integrator":
            continue
        if f.name == "timestep":
            spec = build_spec(morph, servo_params=servo_params)
            spec.option.timestep = spec.option.timestep * f.low
            other = spec.compile()
        else:  # "rounded": the model as MuJoCo's own XML writer (6 significant digits) prints it
            other = mujoco.MjModel.from_xml_string(build_spec(morph, servo_params=servo_params).to_xml())
        d, _ = _distances(morph, gait, [other], [0.0], duration_s=duration_s, nthread=1,
                          servo_params=servo_params)
        rows.append({"name": f.name, "unit": f.unit, "low": f.low, "high": None,
                     "kept_low": kept(d[0]), "kept_high": None})
    first = 1 + 2 * len(continuous)
    sample_rows = [{**c, "distance_m": float(dist[first + j]), "kept": kept(dist[first + j]),
                    "upright": bool(upright[first + j])} for j, c in enumerate(drawn)]
    return TransferResult(suite=suite, nominal_m=nominal, nominal_upright=bool(upright[0]), factors=rows,
                          samples=sample_rows, seed=int(seed), duration_s=float(duration_s))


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
    if factor == "damping":
        m = base.__copy__()
        dofs = base.jnt_dofadr[base.actuator_trnid[:, 0]]
        m.dof_damping[dofs] = base.dof_damping[dofs] * value
        return m
    return perturbed_model(base, {} if factor == "latency_s" else {factor: value})


def probe(model: Any, gaits: list[Gait], *, servo_params: Mapping[str, Mapping[str, Any]] | None = None,
          duration_s: float = 20.0, nthread: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Replay ``gaits`` in the nominal twin and under each of ``PROBE``'s perturbations.

    Returns ``(nominal_m, kept)``: (n,) nominal distances and (n, 7) distance kept (÷ nominal,
    ``nan`` for a gait that does not move), columns in ``PROBE``'s order.
    """
    from gaitbot.twin.build import build_spec
    from gaitbot.twin.evaluate import compiled_model
    from gaitbot.twin.morphology import as_morphology

    morph = as_morphology(model)
    base = compiled_model(morph, servo_params)
    same_step = [(f, v) for _, f, v in PROBE if f != "timestep"]
    models = [base] + [probe_model(base, f, v) for f, v in same_step]
    lat = [0.0] + [v if f == "latency_s" else 0.0 for f, v in same_step]
    dist = np.stack([_distances(morph, g, models, lat, duration_s=duration_s, nthread=nthread,
                                servo_params=servo_params)[0] for g in gaits])
    by_factor = dict(zip([f"{f}={v}" for f, v in same_step], dist[:, 1:].T))
    for _, f, v in PROBE:
        if f == "timestep":
            spec = build_spec(morph, servo_params=servo_params)
            spec.option.timestep = spec.option.timestep * v
            other = spec.compile()
            by_factor[f"{f}={v}"] = np.array([_distances(morph, g, [other], [0.0], duration_s=duration_s,
                                                         nthread=nthread, servo_params=servo_params)[0][0]
                                              for g in gaits])
    nominal = dist[:, 0]
    per = np.stack([by_factor[f"{f}={v}"] for _, f, v in PROBE], axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        kept = np.where(nominal[:, None] > 0, per / nominal[:, None], np.nan)
    return nominal, kept
