"""Evaluation past the thesis: the ``walk`` fitness, randomized trials, noise, a damaged body.

    from gaitbot.twin.trials import Randomize, Damage, evaluate_trials
    res = evaluate_trials("thesis-1", angles_deg, fitness="walk", trials=8,
                          randomize=Randomize.parse("friction=0.5:1.0,latency=0:0.04"),
                          damage=Damage.parse(disable=["fl_knee"]), seed=7)
    res.fitness          # (n,) ranked score: mean (or lower quantile) over the trials
    res.per_trial        # (n, trials) each trial's score
    res.terms            # term name → (n,) mean over trials (walk terms, distance, …)

Nothing here changes ``gaitbot.twin.evaluate``: with one trial, no randomization and no
damage the model, schedule and steps are the twin's own, so ``distance``/``forward`` here
equal ``evaluate``'s bit for bit (tests/beyond/test_beyond_trials.py).

**walk** (``walk-v1``, our reading of the thesis's closing remark that posture and other
factors should be scored, not distance alone). Score, metres:

    forward_m − low_w·low_s − tilt_w·tilt_s − flip_w·flipped − air_w·airborne_s
              − lateral_w·|lateral_m| − turn_w·|turn_rad| − energy_w·energy_j

| term | unit | measured |
|---|---|---|
| ``forward_m`` | m | torso displacement along the start heading (the ``forward`` fitness) |
| ``low_s`` | s | time the torso centre is below ``low_frac`` (0.6) × its standing height |
| ``tilt_s`` | s | time the torso's up axis is more than ``tilt_deg`` (35°) from vertical |
| ``flipped`` | 0/1 | the torso ends upside down (up axis below the horizon) |
| ``airborne_s`` | s | time spent in stretches longer than ``airborne_max_s`` (0.1 s) with no part of the body on the floor (a jump; a torso lying on the floor is scored by the three terms above) |
| ``lateral_m`` | m | displacement across the start heading (drift) |
| ``turn_rad`` | rad | change of heading, start to end, wrapped to ±π |
| ``energy_j`` | J | mechanical work of the servos, Σ |τ·ω| dt over joints and time |

Everything is sampled every ``SAMPLE_STEPS`` steps (3 steps = 1/150 s; a rectangle rule for
the energy). A leg is "on the floor" when its lowest box corner is within ``FOOT_CONTACT_M``
(3 mm) of the floor, from the box's pose: kinematic, so it holds for every body. Energy
uses each servo's torque of the step before a sample (MuJoCo's derived fields lag a step).

**Randomized trials** (``Randomize``), drawn per simulation from one ``numpy`` generator:
floor friction (a factor on μ = 0.8, every contact pair), masses (a factor per body, inertia
scaled alike), servo torque (a factor per servo on stall torque and gain, so the saturation
angle is kept), servo speed (a factor per servo on no-load speed: damping τs/ω0 and armature
scale by 1/speed), control latency (seconds, per simulation: every pose command arrives that
much later; before the first one the servos hold straight), initial pose jitter (degrees,
uniform ± per joint at the start). Seeds (our reading): trial conditions are a function of
the run seed and of the genomes being scored, so they are the same for every agent of a call
("common random numbers": agents are ranked under the same conditions) and new each
generation, as the thesis re-evaluated everyone every generation; a resumed run draws them
again identically. ``common=False`` draws each agent its own conditions: the thesis's own
noise, under which an elite's score changes from one generation to the next (``--noise``).

**Damage** (``Damage``): a disabled joint's servo is limp (no torque: its force range is
zero, the joint keeps only the gearbox's damping); a locked joint is stuck at an angle (its
limits are narrowed to ±0.25° around the angle and it starts there; its servo cannot move it).
"""

from __future__ import annotations

import math
import os
import zlib
from dataclasses import asdict, dataclass, field
from typing import Any, Mapping, Sequence

import mujoco
import numpy as np

from gaitbot.errors import GaitbotError
from gaitbot.gait import ANGLE_MAX_DEG, ANGLE_MIN_DEG
from gaitbot.protections import UPRIGHT_MIN_COS, StallLimits, upright
from gaitbot.servo.catalog import STALL_DEFAULTS, Protocol
from gaitbot.twin.build import angle_to_qpos_rad
from gaitbot.twin.evaluate import compiled_model, default_nthread, gait_controls
from gaitbot.twin.fitness import FITNESS_VERSIONS, forward_m, heading_xy, planar_distance_m, up_z
from gaitbot.twin.importer import collision_geoms
from gaitbot.twin.morphology import Morphology, as_morphology, is_imported
from gaitbot.twin.perturb import model_part, perturbed_model
from gaitbot.twin.rollout import ProtectionMeasure, Sims, Torso, rollout

RANKS = ("mean", "q25", "min")
#: The protections the ``robot`` fitness applies when no robot file gives its own ``[stall]``.
DEFAULT_PROTECT = STALL_DEFAULTS[Protocol.DXL2]
SAMPLE_STEPS = 3
FOOT_CONTACT_M = 0.003
LOCK_HALF_WIDTH_DEG = 0.25


class TrialError(GaitbotError):
    """A bad trial, randomization or damage setting; the message names it and what was expected."""


# --- settings --------------------------------------------------------------------------

@dataclass(frozen=True)
class WalkWeights:
    """Weights and thresholds of the ``walk`` fitness (see the module docstring)."""

    low_frac: float = 0.6
    tilt_deg: float = 35.0
    airborne_max_s: float = 0.1
    low_w: float = 0.1        # m per second low
    tilt_w: float = 0.1       # m per second tilted
    flip_w: float = 2.0       # m for ending upside down
    air_w: float = 0.5        # m per second airborne beyond airborne_max_s
    lateral_w: float = 0.5    # m per m of drift
    turn_w: float = 0.3       # m per radian of turning
    energy_w: float = 0.001   # m per joule

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


#: The randomized conditions, one row each (the one list): its field of ``Randomize`` and key of
#: the drawn conditions, its ``--randomize`` spelling, what it is, its value in the nominal twin,
#: and whether it changes the compiled model (the others change commands or the start state).
_CONDITIONS = (
    ("friction", "friction", "floor friction factor", 1.0, True),
    ("mass", "mass", "mass factor per body", 1.0, True),
    ("torque", "torque", "stall torque factor per servo", 1.0, True),
    ("speed", "speed", "no-load speed factor per servo", 1.0, True),
    ("latency_s", "latency", "control latency, seconds", 0.0, False),
    ("jitter_deg", "jitter", "initial joint jitter, ± degrees", 0.0, False),
    ("tilt_deg", "tilt", "floor pitch about y, degrees", 0.0, True),
    ("contact_damping", "contact_damping", "floor contact damping factor", 1.0, True),
)
_CONDITION_NAMES = tuple(row[0] for row in _CONDITIONS)
_RANGES = {row[1]: row[2] for row in _CONDITIONS}
_FIELD_OF = {row[1]: row[0] for row in _CONDITIONS}
_NOMINAL_CONDITION = {row[0]: row[3] for row in _CONDITIONS}
_FACTOR_RANGES = tuple(row[0] for row in _CONDITIONS if row[3] == 1.0)  # factors: 0 < LOW ≤ HIGH
_PHYSICAL = tuple(row[0] for row in _CONDITIONS if row[4])
#: How torque and speed factors are drawn (``Randomize.servos``).
SERVO_DRAWS = ("each", "all")


@dataclass(frozen=True)
class Randomize:
    """Ranges drawn uniformly per simulation; ``None`` leaves a quantity as the twin has it.

    Factors multiply the twin's value. ``latency_s``: (low, high) seconds. ``jitter_deg``:
    each joint starts up to ± this many degrees off straight. ``tilt_deg``: (low, high) degrees
    the floor is pitched about y (as ``transfer``'s ``tilt_deg``), drawn last, so a run without
    it draws every other condition exactly as before the option existed. ``contact_damping``:
    a factor on the floor contacts' damping (as ``transfer``'s), drawn after the tilt, likewise.
    ``servos``: ``"each"`` draws the torque and speed factors per servo (one servo weaker than
    its neighbour); ``"all"`` draws one of each per world for every servo (what a supply voltage
    or the temperature does to all of them at once, and how ``transfer`` perturbs them).
    """

    friction: tuple[float, float] | None = None
    mass: tuple[float, float] | None = None
    torque: tuple[float, float] | None = None
    speed: tuple[float, float] | None = None
    latency_s: tuple[float, float] | None = None
    jitter_deg: float = 0.0
    tilt_deg: tuple[float, float] | None = None
    contact_damping: tuple[float, float] | None = None
    servos: str = "each"  # "each": a torque and speed factor per servo; "all": one per world for all servos
    nominal_trial: bool = False  # trial 1 of every K is the twin itself (factors 1, no latency, jitter or tilt)

    @classmethod
    def parse(cls, text: str | None) -> "Randomize":
        """``"friction=0.5:1.0,mass=0.9:1.1,torque=0.8:1,speed=0.8:1,latency=0:0.04,jitter=5,tilt=-3:3,contact_damping=0.5:1.5"``.

        ``"default"`` gives ``Randomize.default()``, ``"transfer"`` ``Randomize.transfer()``;
        either may come first and be followed by ranges that replace or add to its own
        (``"transfer,tilt=-3:3"``); "" or None nothing.
        """
        if text is None or not text.strip():
            return cls()
        items = [i.strip() for i in text.split(",")]
        base = {"default": cls.default, "transfer": cls.transfer}.get(items[0])
        out: dict[str, Any] = {}
        if base is not None:
            out = asdict(base())
            items = items[1:]
        for item in items:
            key, sep, value = item.strip().partition("=")
            if key == "servos" and sep:
                out["servos"] = value  # checked below
                continue
            if key not in _RANGES or not sep:
                raise TrialError(f"--randomize: {item.strip()!r}; expected NAME=LOW:HIGH with NAME one of "
                                 f"{', '.join(_RANGES)} (jitter=DEG), e.g. friction=0.5:1.0")
            try:
                if key == "jitter":
                    out["jitter_deg"] = float(value)
                    continue
                lo, _, hi = value.partition(":")
                rng = (float(lo), float(hi if hi else lo))
            except ValueError:
                raise TrialError(f"--randomize: {item.strip()!r}; {key} needs numbers LOW:HIGH") from None
            out[_FIELD_OF[key]] = rng
        r = cls(**out)
        r.check()
        return r

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Randomize":
        """The ranges ``to_dict`` wrote (JSON lists back to tuples)."""
        return cls(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items()})

    @classmethod
    def default(cls) -> "Randomize":
        """The ranges the README's robust runs use (our reading of a hobby robot's spread)."""
        return cls(friction=(0.5, 1.1), mass=(0.85, 1.15), torque=(0.75, 1.0), speed=(0.75, 1.0),
                   latency_s=(0.0, 0.04), jitter_deg=5.0)

    @classmethod
    def transfer(cls) -> "Randomize":
        """The worlds a robot is evolved in (``--robot``'s default): the ranges of the transfer
        suite ``TRAINING_SUITE`` (transfer-v2, the one the report uses) of every factor trials can
        vary (friction, mass, torque, speed, latency, floor tilt, contact damping; centred on the
        twin, see docs/transfer.md), torque and speed one factor per world for all servos
        (``servos="all"``), with the nominal twin as the first of every K trials.

        Decision (issue 31; thesis-2 XL430, 40 generations, seed 9, transfer-v2 median / p10
        kept, nominal distance; docs/transfer.md): the ``robot`` fitness trained on
        transfer-v1's five factors, torque and speed drawn per servo, found a gait that loses
        most of its distance on a soft floor (0.96 / 0.39, 1.44 m); with the tilt and the contact
        damping 0.98 / 0.66 (2.80 m), failing where every servo is 15 % faster; with torque and
        speed common to all servos as well 0.99 / 0.75 (1.93 m). Eight servos drawn
        independently average out, so the GA almost never met a robot whose servos are all
        slow or all fast (a sagging supply, a warm afternoon), which is what moves a gait's
        timing. None of the three costs anything per simulation (numbers of the compiled model)."""
        from gaitbot.twin.transfer import SUITES, TRAINING_SUITE

        ranges = {f.name: (f.low, f.high) for f in SUITES[TRAINING_SUITE]}
        return cls(friction=ranges["friction"], mass=ranges["mass"], torque=ranges["torque"],
                   speed=ranges["speed"], latency_s=ranges["latency_s"], tilt_deg=ranges["tilt_deg"],
                   contact_damping=ranges["contact_damping"], servos="all", nominal_trial=True)

    def check(self) -> None:
        for name in _FACTOR_RANGES:
            r = getattr(self, name)
            if r is not None and not (0 < r[0] <= r[1] and math.isfinite(r[1])):
                raise TrialError(f"--randomize: {name}={r[0]:g}:{r[1]:g}; expected factors 0 < LOW ≤ HIGH")
        if self.latency_s is not None and not (0 <= self.latency_s[0] <= self.latency_s[1] <= 1.0):
            raise TrialError(f"--randomize: latency={self.latency_s[0]:g}:{self.latency_s[1]:g}; expected "
                             "seconds 0 ≤ LOW ≤ HIGH ≤ 1 (e.g. 0:0.04)")
        if self.tilt_deg is not None and not (-15 <= self.tilt_deg[0] <= self.tilt_deg[1] <= 15):
            raise TrialError(f"--randomize: tilt={self.tilt_deg[0]:g}:{self.tilt_deg[1]:g}; expected degrees "
                             "−15 ≤ LOW ≤ HIGH ≤ 15 (e.g. -3:3)")
        if self.servos not in SERVO_DRAWS:
            raise TrialError(f"--randomize: servos={self.servos}; expected servos=each or servos=all")
        if not (0 <= self.jitter_deg <= 45):
            raise TrialError(f"--randomize: jitter={self.jitter_deg:g}; expected 0 to 45 degrees")

    @property
    def active(self) -> bool:
        return any(getattr(self, k) is not None for k in (*_PHYSICAL, "latency_s")) or self.jitter_deg > 0

    def to_dict(self) -> dict[str, Any]:
        d = {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}
        if not self.nominal_trial:
            del d["nominal_trial"]  # as runs recorded it before the option existed
        if self.tilt_deg is None:
            del d["tilt_deg"]  # likewise
        if self.contact_damping is None:
            del d["contact_damping"]  # likewise
        if self.servos == "each":
            del d["servos"]  # likewise
        return d


@dataclass(frozen=True)
class Damage:
    """A damaged body: ``disabled`` joints go limp, ``locked`` joints are stuck at an angle (degrees)."""

    disabled: tuple[str, ...] = ()
    locked: Mapping[str, float] = field(default_factory=dict)

    @classmethod
    def parse(cls, *, disable: Sequence[str] = (), lock: Sequence[str] = ()) -> "Damage":
        """From ``--disable JOINT`` and ``--lock JOINT=ANGLE`` strings."""
        locked: dict[str, float] = {}
        for item in lock:
            joint, sep, angle = item.partition("=")
            try:
                locked[joint.strip()] = float(angle)
            except ValueError:
                raise TrialError(f"--lock: {item!r}; expected JOINT=ANGLE in degrees, e.g. fl_knee=200") from None
            if not sep:
                raise TrialError(f"--lock: {item!r}; expected JOINT=ANGLE in degrees, e.g. fl_knee=200")
        return cls(disabled=tuple(d.strip() for d in disable), locked=locked)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Damage":
        """The damage ``to_dict`` wrote."""
        return cls(disabled=tuple(d.get("disabled", ())), locked=dict(d.get("locked", {})))

    def check(self, morph: Morphology) -> None:
        names = morph.joint_names
        for j in (*self.disabled, *self.locked):
            if j not in names:
                raise TrialError(f"joint {j!r} is not in model {morph.name!r}; joints: {', '.join(names)}")
        both = set(self.disabled) & set(self.locked)
        if both:
            raise TrialError(f"joint {sorted(both)[0]!r} is both disabled and locked; choose one")
        for j, a in self.locked.items():
            if not ANGLE_MIN_DEG <= a <= ANGLE_MAX_DEG:
                raise TrialError(f"--lock {j}={a:g}: angle outside the servo range "
                                 f"{ANGLE_MIN_DEG:g}°–{ANGLE_MAX_DEG:g}°")

    @property
    def active(self) -> bool:
        return bool(self.disabled or self.locked)

    def to_dict(self) -> dict[str, Any]:
        return {"disabled": list(self.disabled), "locked": dict(self.locked)}


# --- models per simulation -------------------------------------------------------------

def _uniform(rng: np.random.Generator, r: tuple[float, float] | None, size) -> np.ndarray:
    if r is None:
        return np.ones(size)
    return rng.uniform(r[0], r[1], size)


def _servo_factors(rng: np.random.Generator, r: tuple[float, float] | None, n: int, nj: int,
                   servos: str) -> np.ndarray:
    """(n, nj) factors: one per servo (``"each"``) or one per simulation for all (``"all"``)."""
    if servos == "all":
        return np.repeat(_uniform(rng, r, (n, 1)), nj, axis=1)
    return _uniform(rng, r, (n, nj))


def trial_conditions(morph: Morphology, n: int, rng: np.random.Generator,
                     randomize: Randomize, *, trials: int | None = None) -> dict[str, np.ndarray]:
    """Draw ``n`` simulations' conditions: factors, latency (s), jitter and floor tilt (deg), arrays of (n, …).

    With ``randomize.nominal_trial``, rows 0, K, 2K, … (``trials`` = K) are the nominal twin
    (drawn all the same, then overwritten, so the other rows do not depend on the option).
    """
    nb = morph.n_bodies
    nj = morph.n_joints
    lat = np.zeros(n) if randomize.latency_s is None else rng.uniform(*randomize.latency_s, n)
    draws = {
        "friction": _uniform(rng, randomize.friction, n),
        "mass": _uniform(rng, randomize.mass, (n, nb)),
        "torque": _servo_factors(rng, randomize.torque, n, nj, randomize.servos),
        "speed": _servo_factors(rng, randomize.speed, n, nj, randomize.servos),
        "latency_s": lat,
        "jitter_deg": rng.uniform(-randomize.jitter_deg, randomize.jitter_deg, (n, nj))
        if randomize.jitter_deg > 0 else np.zeros((n, nj)),
    }
    draws["tilt_deg"] = np.zeros(n) if randomize.tilt_deg is None else rng.uniform(*randomize.tilt_deg, n)
    draws["contact_damping"] = _uniform(rng, randomize.contact_damping, n)  # after the tilt: older runs draw as before
    if randomize.nominal_trial:
        rows = slice(0, n, trials or n)
        for name, v in draws.items():
            v[rows] = _NOMINAL_CONDITION[name]
    return draws


def damaged_model(mj_model, damage: Damage):
    """A copy of the compiled twin model with ``damage`` applied (see the module docstring)."""
    m = mj_model.__copy__()
    for j in damage.disabled:
        a = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, j)
        m.actuator_forcerange[a] = 0.0
        m.actuator_gainprm[a, 0] = 0.0
        m.actuator_biasprm[a, 1] = 0.0
    for j, angle in damage.locked.items():
        jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)
        q = float(angle_to_qpos_rad(angle))
        half = math.radians(LOCK_HALF_WIDTH_DEG)
        m.jnt_range[jid] = [q - half, q + half]
        m.key_qpos[0, m.jnt_qposadr[jid]] = q
        a = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, j)
        m.actuator_forcerange[a] = 0.0
        m.actuator_gainprm[a, 0] = 0.0
        m.actuator_biasprm[a, 1] = 0.0
    return m


def condition_model(base, cond: Mapping[str, np.ndarray], i: int):
    """A copy of ``base`` under simulation ``i``'s randomized factors (``perturbed_model``: a mass
    factor per body, torque and speed per servo)."""
    return perturbed_model(base, {name: cond[name][i] for name in _PHYSICAL})


# --- the run ---------------------------------------------------------------------------

@dataclass(frozen=True)
class TrialResult:
    """What ``evaluate_trials`` measured for n gaits × K trials.

    ``fitness``: (n,) the ranked score (``rank`` over the trials). ``per_trial``: (n, K).
    ``terms``: name → (n,) mean over the trials (walk terms, ``distance_m``, ``forward_m``,
    ``upright``, ``min_height_m``). ``per_trial_terms``: name → (n, K). ``conditions``: the
    drawn conditions, name → (n·K, …) in simulation order (gait-major).
    """

    fitness: np.ndarray
    per_trial: np.ndarray
    terms: Mapping[str, np.ndarray]
    per_trial_terms: Mapping[str, np.ndarray]
    conditions: Mapping[str, np.ndarray]
    fitness_kind: str
    fitness_version: str
    rank: str
    ok: np.ndarray


def conditions_key(genomes_or_angles: np.ndarray) -> int:
    """CRC-32 of what a call scores (its control table): with the run seed, it seeds the call's conditions."""
    return zlib.crc32(np.ascontiguousarray(genomes_or_angles).tobytes())


def conditions_seed(seed: int, genomes_or_angles: np.ndarray | int) -> np.random.Generator:
    """The generator of a call's conditions: a function of the run seed and what is scored.

    ``genomes_or_angles``: the call's control table, or its ``conditions_key`` (an int, as a
    run records it per agent so ``gaitbot simulate`` can redraw the same conditions).
    """
    key = genomes_or_angles if isinstance(genomes_or_angles, (int, np.integer)) else conditions_key(genomes_or_angles)
    return np.random.default_rng([int(seed), int(key)])



def draw_conditions(model: Morphology | str | os.PathLike, gaits, *, trials: int, randomize: Randomize,
                    seed: int, common: bool = True, pose_s: float | None = None) -> dict[str, Any]:
    """The conditions ``evaluate_trials`` would draw for a whole call, to ship with its chunks.

    Returns ``{"key": int, "common": bool, "trials": K, "draws": {name: (K or n·K, …)}}``:
    ``key`` is the call's ``conditions_key``; ``draws`` what ``trial_conditions`` drew from
    ``conditions_seed(seed, key)``. ``chunk_conditions`` cuts it for gaits ``a:b``.
    """
    morph = as_morphology(model)
    ctrl_table, _ = gait_controls(morph, gaits, pose_s=pose_s)
    key = conditions_key(ctrl_table)
    n = ctrl_table.shape[0]
    draws = trial_conditions(morph, trials if common else n * trials, conditions_seed(seed, key), randomize,
                             trials=trials)
    return {"key": key, "common": bool(common), "trials": int(trials), "draws": draws}


def chunk_conditions(shipment: Mapping[str, Any], a: int, b: int) -> dict[str, Any]:
    """Keyword arguments of ``evaluate_trials`` that score gaits ``a:b`` of a ``draw_conditions`` call
    exactly as the whole call does: ``conditions`` (their rows) and ``sample_latency_s`` (all the call's)."""
    draws, k = shipment["draws"], int(shipment["trials"])
    rows = draws if shipment["common"] else {name: v[a * k:b * k] for name, v in draws.items()}
    return {"conditions": rows, "sample_latency_s": np.asarray(draws["latency_s"])}


def _rank(per_trial: np.ndarray, rank: str) -> np.ndarray:
    if rank == "mean":
        return per_trial.mean(axis=1)
    if rank == "q25":
        return np.quantile(per_trial, 0.25, axis=1, method="linear")
    return per_trial.min(axis=1)


def evaluate_trials(model: Morphology | str | os.PathLike, gaits, *, duration_s: float = 20.0,
                    pose_s: float | None = None, fitness: str = "distance", trials: int = 1,
                    randomize: Randomize | None = None, damage: Damage | None = None, seed: int = 0,
                    common: bool = True, rank: str = "mean", weights: WalkWeights = WalkWeights(),
                    nthread: int | None = None, rng: np.random.Generator | None = None,
                    start_qpos: np.ndarray | None = None, start_qvel: np.ndarray | None = None,
                    conditions: Mapping[str, np.ndarray] | None = None,
                    sample_latency_s: np.ndarray | None = None,
                    servo_params: Mapping[str, Mapping[str, Any]] | None = None,
                    models: Sequence[Any] | None = None, protect: StallLimits | None = None,
                    world: Mapping[str, float] | None = None) -> TrialResult:
    """Play every gait ``trials`` times under drawn conditions; score and rank each.

    Args:
      model, gaits, duration_s, pose_s: as ``gaitbot.twin.evaluate.evaluate``.
      fitness: "distance", "forward" or "walk".
      trials: simulations per gait (K ≥ 1).
      randomize: ranges to draw per simulation (None: none).
      damage: limp / stuck joints, for every simulation.
      seed: the run seed; with ``rng`` None the conditions come from ``conditions_seed``.
      common: one set of K conditions shared by every gait (True) or drawn per gait.
      rank: "mean", "q25" (lower quartile) or "min" over the trials.
      nthread: threads (None: one per core).
      servo_params: measured servos by joint, as ``gaitbot.twin.evaluate.evaluate``.
      start_qpos, start_qvel: (nq,) / (nv,) a start state for every simulation instead of
        standing still at ``home`` (a creature dropped, thrown or upside down).
      conditions: the drawn conditions to use instead of drawing them (``trial_conditions``'s
        output: rows (K, …) when ``common``, (n·K, …) otherwise); ``rng`` and ``seed`` are then
        unused. With ``draw_conditions`` of a whole population, a chunk of it is scored under
        the conditions the whole call would have drawn (the Ray backend).
      sample_latency_s: latencies (s) whose delayed pose switches are also sampling instants
        of the walk terms (default: this call's own). A chunk passes the whole call's
        (``draw_conditions(...)["latency_s"]``) so its terms equal the whole call's bit for bit.
      models: K compiled models, one per trial and shared by every gait, instead of the twin
        under ``randomize``'s physical factors (``gaitbot.twin.transfer`` perturbs the world
        in ways ``Randomize`` does not). Same structure and timestep as the twin of
        ``model``; ``damage`` is not applied to them. Latency and jitter still come from
        ``conditions`` / ``randomize``.
      protect: the robot's protections (its ``[stall]``) the ``robot`` fitness applies, with
        the twin's margin (``protections.TWIN_MARGIN``: timeouts × 0.75; default
        ``DEFAULT_PROTECT``); other kinds ignore it.
      world: the world every trial is centred on (``gaitbot.world``'s factors, a fitted robot
        file's ``[world]``): its model factors perturb the twin (``perturbed_model``, before
        damage and before the drawn factors, which so multiply / add onto it; not applied to
        given ``models``), its latency adds to each trial's, its backlash offsets every
        target (``transfer.backlash_offsets``). Sensor noise is not played (``noise_deg``
        must be 0: a replay could not redraw it). None or {}: the twin's own, as before.
    """
    world = _played_world(world)
    morph = as_morphology(model)
    _check_settings(fitness, rank, trials)
    randomize = randomize or Randomize()
    randomize.check()
    damage = damage or Damage()
    damage.check(morph)
    ctrl_table, pose_s = gait_controls(morph, gaits, pose_s=pose_s)
    n, k = ctrl_table.shape[0], trials
    base = _world_base(morph, servo_params, world, damage)
    nsim = n * k
    if rng is None:
        rng = conditions_seed(seed, ctrl_table)
    cond = _call_conditions(morph, n, k, common, rng, randomize, conditions)
    base, models = _trial_models(base, cond, models, nsim, k, common, randomize)

    timestep = float(base.opt.timestep)
    nthread = default_nthread() if nthread is None else nthread
    offset = None
    if randomize.jitter_deg > 0 and start_qpos is None:  # a given start state replaces the jitter
        offset = _jitter_offsets(base, cond, damage)
    delay, edge_delays = _delay_steps(cond, world, sample_latency_s, timestep)
    backlash = _backlash_targets_rad(world, ctrl_table, k)
    measures = _trial_measures(base, morph, nsim, weights, fitness, protect)
    run = rollout(base, ctrl_table, duration_s=duration_s, pose_s=pose_s, sample_steps=SAMPLE_STEPS,
                  measures=measures, nthread=min(nthread, nsim),
                  gait_of=np.repeat(np.arange(n), k), models=models, delay_steps=delay,
                  edge_delays=edge_delays, offset_rad=backlash, start_qpos=start_qpos, start_qvel=start_qvel, qpos_offset=offset,
                  forward=randomize.jitter_deg > 0 or start_qpos is not None or start_qvel is not None)
    return _trial_result(run.ok, run.measured, n, k, cond, fitness, rank, duration_s)


def _played_world(world: Mapping[str, float] | None) -> dict[str, float]:
    """The trials' world as a dict ({} for None), refusing sensor noise (a replay cannot redraw it)."""
    world = dict(world or {})
    if world.get("noise_deg", 0.0):
        raise TrialError("world: noise_deg is not played in trials (a replay cannot redraw sensor noise); "
                         "leave it out of the world")
    return world


def _world_base(morph: Morphology, servo_params, world: Mapping[str, float], damage: Damage):
    """The twin compiled, perturbed by ``world``'s model factors, then damaged."""
    base = compiled_model(morph, servo_params)
    if world:
        base = perturbed_model(base, model_part(world))
    if damage.active:
        base = damaged_model(base, damage)
    return base


def _trial_models(base, cond: Mapping[str, np.ndarray], models: Sequence[Any] | None, nsim: int, k: int,
                  common: bool, randomize: Randomize) -> tuple[Any, list[Any]]:
    """(base, one model per simulation): the given K models cycled, else the drawn conditions' twins."""
    if models is not None:
        if len(models) != k:
            raise TrialError(f"models: {len(models)} given, expected one per trial ({k})")
        return models[0], [models[i % k] for i in range(nsim)]
    return base, _condition_models(base, cond, nsim, k, common, randomize)


def _delay_steps(cond: Mapping[str, np.ndarray], world: Mapping[str, float],
                 sample_latency_s: np.ndarray | None, timestep_s: float) -> tuple[np.ndarray, np.ndarray | None]:
    """(per-simulation delay steps, sampling-edge delay steps or None) from latencies plus the world's."""
    world_latency_s = world.get("latency_s", 0.0)  # 0.0 adds nothing: the twin's own run bit for bit
    delay = np.round((cond["latency_s"] + world_latency_s) / timestep_s).astype(int)  # (nsim,)
    edge_delays = None if sample_latency_s is None else np.round(
        (np.asarray(sample_latency_s, dtype=float).ravel() + world_latency_s) / timestep_s).astype(int)
    return delay, edge_delays


def _backlash_targets_rad(world: Mapping[str, float], ctrl_table: np.ndarray, k: int) -> np.ndarray | None:
    """(nsim, …) target offsets, radians, of the world's backlash per simulation (None: no backlash)."""
    if not world.get("backlash_deg", 0.0):
        return None
    from gaitbot.twin.transfer import backlash_offsets

    n = ctrl_table.shape[0]
    per_gait = [backlash_offsets(c, world["backlash_deg"]) for c in ctrl_table]
    return np.stack([per_gait[g] for g in np.repeat(np.arange(n), k)])


def _trial_measures(base, morph: Morphology, nsim: int, weights: WalkWeights, fitness: str,
                    protect: StallLimits | None) -> list[Any]:
    """The rollout's measures: the walk terms, plus the protections (with the twin's margin) for "robot"."""
    measures: list[Any] = [WalkMeasure(base, morph, nsim, weights)]
    if fitness == "robot":
        measures.append(ProtectionMeasure((protect or DEFAULT_PROTECT).with_margin()))  # trips before the robot would
    return measures


def _jitter_offsets(base, cond: Mapping[str, np.ndarray], damage: Damage) -> np.ndarray:
    """(nsim, nq) start offsets of the joints, radians, from the drawn jitter (locked joints none)."""
    locked = [base.jnt_qposadr[mujoco.mj_name2id(base, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in damage.locked]
    jit = np.deg2rad(cond["jitter_deg"])
    jit[:, [a - 7 for a in locked]] = 0.0
    offset = np.zeros((jit.shape[0], base.nq))
    offset[:, 7:] = jit
    return offset


def _trial_result(ok: np.ndarray, measured: Mapping[str, np.ndarray], n: int, k: int,
                  cond: Mapping[str, np.ndarray], fitness: str, rank: str, duration_s: float) -> TrialResult:
    """The ``TrialResult`` of a rollout's measures (a failed simulation scores 0 in every term)."""
    per = {name: np.where(ok, v, 0.0) for name, v in measured.items()}
    if fitness == "robot":  # robot-v1: the distance up to the first trip; a flip fails (twin.fitness)
        failed = per["end_up_z"] - UPRIGHT_MIN_COS - per["tilt_s"] / duration_s  # < 0: more the longer it lay tilted
        per["robot"] = np.where(per["upright"] > 0, per["reach_m"], failed)
    score = per[{"distance": "distance_m", "forward": "forward_m"}.get(fitness, fitness)]
    per_trial = np.where(ok, score, 0.0).reshape(n, k)
    per_terms = {name: v.reshape(n, k) for name, v in per.items() if name not in ("walk", "robot")}
    return TrialResult(
        fitness=_rank(per_trial, rank), per_trial=per_trial,
        terms={name: v.mean(axis=1) for name, v in per_terms.items()}, per_trial_terms=per_terms,
        conditions=cond, fitness_kind=fitness, fitness_version=FITNESS_VERSIONS[fitness], rank=rank,
        ok=ok.reshape(n, k).all(axis=1))


def _check_settings(fitness: str, rank: str, trials: Any) -> None:
    """Refuse a fitness kind, rank or trial count ``evaluate_trials`` does not know, in one line."""
    if fitness not in FITNESS_VERSIONS:
        raise TrialError(f"fitness: unknown kind {fitness!r}; known kinds: {', '.join(FITNESS_VERSIONS)}")
    if rank not in RANKS:
        raise TrialError(f"rank: {rank!r}; expected one of {', '.join(RANKS)}")
    if isinstance(trials, bool) or not isinstance(trials, int) or not 1 <= trials <= 1000:
        raise TrialError(f"trials: {trials!r}; expected a whole number from 1 to 1000")


def _call_conditions(morph: Morphology, n: int, k: int, common: bool, rng: np.random.Generator,
                     randomize: Randomize, conditions: Mapping[str, np.ndarray] | None) -> dict[str, np.ndarray]:
    """Every simulation's conditions, name → (n·k, …), gait-major: the given ``conditions``
    (``evaluate_trials``'s argument) or drawn from ``rng``; common ones repeated for every gait."""
    nsim = n * k
    if conditions is not None:
        draws = {name: np.asarray(v) for name, v in conditions.items()}
        rows = k if common else nsim
        if set(draws) != set(_CONDITION_NAMES) or any(v.shape[:1] != (rows,) for v in draws.values()):
            raise TrialError(f"conditions: expected {', '.join(_CONDITION_NAMES)} with {rows} rows each "
                             f"({'trials' if common else 'gaits × trials'}), as trial_conditions draws them")
    elif randomize.active:
        draws = trial_conditions(morph, k if common else nsim, rng, randomize, trials=k)
    else:
        return trial_conditions(morph, nsim, rng, Randomize())
    return {name: (np.tile(v, (n,) + (1,) * (v.ndim - 1)) if common else v) for name, v in draws.items()}


def _condition_models(base, cond: Mapping[str, np.ndarray], nsim: int, k: int, common: bool,
                      randomize: Randomize) -> list[Any] | None:
    """One compiled model per simulation under ``randomize``'s physical factors (shared by the
    simulations of one trial when ``common``); None when none is physical (all play ``base``)."""
    if not any(getattr(randomize, a) is not None for a in _PHYSICAL):
        return None
    cache: dict[int, Any] = {}
    models = []
    for i in range(nsim):
        key = i % k if common else i
        if key not in cache:
            cache[key] = condition_model(base, cond, i)
        models.append(cache[key])
    return models


class WalkMeasure(Torso):
    """The walk terms of every simulation, accumulated between a rollout's blocks (``rollout.Measure``);
    the torso's start, start heading and lowest height are ``Torso``'s."""

    def __init__(self, m, morph: Morphology, nsim: int, w: WalkWeights) -> None:
        self.w = w
        self.morph = morph
        self.nsim = nsim
        self.dof = m.jnt_dofadr[m.actuator_trnid[:, 0]]
        self.half = m.geom_size.copy()
        # every box of the body: airborne means nothing touches (a torso lying on the floor is
        # scored by low_s / tilt_s / flipped, not as a jump)
        if is_imported(morph):  # any collision geom, by its bounding box (half sizes in its frame)
            self.half = m.geom_aabb[:, 3:].copy()
            self.feet = np.array(collision_geoms(m))
        else:
            self.feet = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "torso")] +
                                 [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{leg.name}_{s.name}")
                                  for leg in morph.legs for s in leg.segments])
        self.low_z = w.low_frac * morph.stand_height_m
        self.cos_tilt = math.cos(math.radians(w.tilt_deg))
        z = np.zeros(nsim)
        self.low_s, self.tilt_s, self.air_s, self.energy = z.copy(), z.copy(), z.copy(), z.copy()
        self.air_run = z.copy()

    def start(self, sims: Sims) -> None:
        super().start(sims)
        self.force = sims.bind("actuator_force")
        self.gxpos = sims.bind("geom_xpos")
        self.gxmat = sims.bind("geom_xmat")

    def sample(self, sims: Sims, dt: float) -> None:
        super().sample(sims, dt)
        qpos, qvel = sims.qpos, sims.qvel
        z = qpos[:, 2]
        self.low_s += dt * (z < self.low_z)
        self.tilt_s += dt * (up_z(qpos[:, 3:7]) < self.cos_tilt)
        self.energy += dt * np.abs(self.force * qvel[:, self.dof]).sum(axis=1)
        # lowest corner of each leg box: centre z − Σ |R[2, k]| · half size k
        rz = np.abs(self.gxmat[:, self.feet, 6:9])
        low = self.gxpos[:, self.feet, 2] - (rz * self.half[self.feet][None]).sum(axis=2)
        down = (low < FOOT_CONTACT_M).any(axis=1)
        self.air_run = np.where(down, 0.0, self.air_run + dt)
        # count the whole stretch once it passes the limit
        crossed = (~down) & (self.air_run > self.w.airborne_max_s)
        first = crossed & (self.air_run - dt <= self.w.airborne_max_s)
        self.air_s += np.where(first, self.air_run, np.where(crossed, dt, 0.0))

    def finish(self, sims: Sims) -> dict[str, np.ndarray]:
        qpos = sims.qpos
        d = qpos[:, 0:2] - self.p0[:, :2]
        fwd = forward_m(self.p0, qpos[:, 0:3], self.h0)
        lat = self.h0[:, 0] * d[:, 1] - self.h0[:, 1] * d[:, 0]
        h1 = heading_xy(qpos[:, 3:7])
        turn = np.arctan2(self.h0[:, 0] * h1[:, 1] - self.h0[:, 1] * h1[:, 0], np.einsum("ij,ij->i", self.h0, h1))
        up = up_z(qpos[:, 3:7])
        flipped = (up < 0.0).astype(float)
        w = self.w
        walk = (fwd - w.low_w * self.low_s - w.tilt_w * self.tilt_s - w.flip_w * flipped - w.air_w * self.air_s
                - w.lateral_w * np.abs(lat) - w.turn_w * np.abs(turn) - w.energy_w * self.energy)
        return {"walk": walk, "forward_m": fwd, "distance_m": planar_distance_m(self.p0, qpos[:, 0:3]),
                "low_s": self.low_s.copy(), "tilt_s": self.tilt_s.copy(), "flipped": flipped,
                "airborne_s": self.air_s.copy(), "lateral_m": lat, "turn_rad": turn,
                "energy_j": self.energy.copy(), "min_height_m": self.min_z.copy(),
                "upright": upright(up).astype(float)}
