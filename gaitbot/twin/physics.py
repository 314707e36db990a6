"""The thesis's world (THESIS.md §1) in MuJoCo's terms: gravity, friction, restitution, timestep.

Restitution. MuJoCo has no coefficient of restitution; a contact is a spring-damper on the
penetration, set by ``solref``. With the negative form ``solref = (-k, -b)`` (stiffness k in
1/s², damping b in 1/s, both per unit mass) a contact rings as a damped oscillator, and a
bounce keeps the velocity ratio e = exp(-ζπ / √(1-ζ²)), ζ = b / (2√k). So for a wanted e we
set ζ = -ln e / √(π² + ln² e) and b = 2ζ√k. MuJoCo's own positive form (timeconst,
dampratio) instead scales stiffness with the damping ratio and gains energy at small ratios.

Combining two bodies' coefficients (our reading): the thesis gives one coefficient per body
(torso 0.6, leg segments 0.3, floor 0.9) as Havok did; Havok combines a contact's two
restitutions by multiplying them, so a torso–floor contact has e = 0.6 × 0.9 = 0.54 and a
leg–floor contact e = 0.3 × 0.9 = 0.27. Bodies touch only the floor (agents never meet, and
a creature's own parts pass through each other, our reading), so each body geom gets one
explicit MuJoCo contact pair with the floor whose solref carries the product. Nothing is left
to MuJoCo's solref mixing (element-wise minimum for negative solrefs).

The 5 cm detection tolerance. In MuJoCo 4.0 a contact is detected when the geoms are closer
than ``margin + gap`` and its force acts once they are closer than ``margin`` (checked here:
a pair with margin = gap = 0.05 pushes from 5 cm away, the body hovers). Each pair gets
``margin = 0, gap = 0.05``: contacts are found 5 cm early (``mjData.contact`` lists them,
excluded), but act only at penetration, so bodies rest at their true height.

Timestep 1/450 s: 150 steps per thesis pose of 1/3 s (135 for 0.3 s), so every pose switch
lands on a step; the implicit-in-velocity integrator ("implicitfast") treats the servos'
damping implicitly. Tested stable for every built-in model (tests/twin/test_stability.py).
"""

from __future__ import annotations

import math

import mujoco

GRAVITY_M_S2 = 9.81
FRICTION = 0.8  # static and dynamic alike: MuJoCo has one Coulomb coefficient
RESTITUTION_TORSO = 0.6
RESTITUTION_LEG = 0.3
RESTITUTION_FLOOR = 0.9
DETECTION_TOLERANCE_M = 0.05

TIMESTEP_S = 1.0 / 450.0
INTEGRATOR = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
CONE = mujoco.mjtCone.mjCONE_PYRAMIDAL

# Contact stiffness per unit mass, 1/s². √k ≈ 158 rad/s: a contact lasts ~20 ms ≈ 9 steps
# (resolved, no energy gain), and a body resting on the floor sinks g/k ≈ 0.4 mm.
CONTACT_STIFFNESS = 2.5e4

# Contact impedance (MuJoCo solimp): d rises from ~0 at first touch to 0.95 over 1 mm of
# penetration. MuJoCo's default starts at d = 0.9, so a contact pushes with ~0.9 × the body's
# weight the instant it forms and drops to nothing the step it breaks; with bouncy (lightly
# damped) contacts that jump pumps energy, and a box "at rest" hops 0.08 mm forever (measured:
# |vz| ≈ 0.015 m/s after 4 s). Starting from d ≈ 0 makes the force continuous at touch: a
# resting body comes to rest (|v| ~ 1e-15) sunk ~0.4 mm.
CONTACT_SOLIMP = (0.0001, 0.95, 0.001, 0.5, 2.0)


def combined_restitution(e_a: float, e_b: float) -> float:
    """Restitution of a contact between bodies of restitution ``e_a`` and ``e_b`` (Havok: product)."""
    return e_a * e_b


def damping_ratio(restitution: float) -> float:
    """Damping ratio ζ of a spring-damper contact whose bounce keeps velocity ratio ``restitution``."""
    if not 0.0 < restitution <= 1.0:
        raise ValueError(f"restitution: {restitution!r}, expected 0 < e ≤ 1")
    ln_e = math.log(restitution)
    return -ln_e / math.sqrt(math.pi ** 2 + ln_e ** 2)


def contact_solref(restitution: float, *, stiffness: float = CONTACT_STIFFNESS) -> tuple[float, float]:
    """MuJoCo ``solref`` in the negative (-stiffness, -damping) form for a wanted restitution."""
    zeta = damping_ratio(restitution)
    return (-stiffness, -2.0 * zeta * math.sqrt(stiffness))


def apply_options(spec: mujoco.MjSpec) -> None:
    """Set the world's options on a spec: gravity, timestep, integrator, cone."""
    spec.option.timestep = TIMESTEP_S
    spec.option.gravity = [0.0, 0.0, -GRAVITY_M_S2]
    spec.option.integrator = INTEGRATOR
    spec.option.cone = CONE
