"""MJCF or URDF → a cleaned body for the twin (what ``gaitbot import-robot`` does first).

MuJoCo's compiler reads both formats (``mujoco.MjSpec.from_file`` on a ``.urdf`` works), so
the importer edits one ``MjSpec`` and writes it back as MJCF. What it does to a user's file,
each change reported as one line (``ImportPlan.notes``):

* URDF ``package://PKG/REL`` and relative mesh paths: resolved by looking for ``PKG/REL``
  (and ``REL``) in the URDF's folder and each folder above it. Visuals are dropped (MuJoCo
  discards URDF visuals; the twin simulates collisions). A collision mesh that cannot be
  found, or that MuJoCo cannot read (only STL, OBJ, MSH), is an error naming the file.
* Meshes (MJCF ``meshdir``, OBJ/STL): copied beside the output, ``NAME.meshes/``.
* The world: the body's own floor, other world geoms, lights and keyframes are removed
  (gaitbot's floor and thesis physics replace them); static extra bodies are removed.
* One robot: exactly one top-level body that moves, the torso. Its joints (a free joint, or
  none: a fixed-base URDF) are removed; the twin adds the free joint. Free joints deeper in
  the tree (URDF ``floating``) weld their link.
* Actuators are removed (the twin adds servo-matched ones); sensors on them go too, other
  sensors, tendons, equalities and excludes are kept. Explicit contact pairs are removed.
* Joints: every actuated hinge (MJCF with actuators: the hinges they drive; otherwise every
  hinge) becomes a gait joint, in the body's order. Names become ``[A-Za-z0-9_-]``.
* Masses and inertias: a moving body with no or zero mass gets its mass and inertia from
  its collision geometry (density 1000 kg/m³); an inertia no body of its mass and size can
  have (a principal moment above m·r², r the reach of its geoms from its centre of mass, with
  a factor ``INERTIA_SLACK`` of slack: URDF placeholders of 100 or 1000 kg·m² on 0.1 kg
  links) is recomputed from the collision geometry, keeping the mass.
* Collision meshes (``collision="primitives"``, ``import-robot --collision primitives``): each
  collision mesh gets a box or capsule fitted to its bounding box in its own frame (MuJoCo's
  own fitting, ``fitaabb``: a capsule where the mesh is a rod, at least ``ELONGATED`` times longer
  than wide, a box otherwise) that collides in its place; the mesh stays, colliding with nothing,
  for the body's mass and inertia (unchanged to the last digit) and for pictures. One line per
  mesh says what replaced it. Default ``"mesh"``: MuJoCo collides the meshes' convex hulls.
* Collisions: collision geoms (contype or conaffinity set) collide with the floor through
  gaitbot's pairs and with each other (self-collision on), except parent–child links
  (MuJoCo's parent filter) and links that already overlap in the reference pose (an
  ``exclude``, reported). Visual geoms never collide.
"""

from __future__ import annotations

import hashlib
import math
import re
import shutil
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Mapping

import mujoco
import numpy as np

from gaitbot.errors import GaitbotError
from gaitbot.gait import ANGLE_MAX_DEG, ANGLE_MIN_DEG, STRAIGHT_DOWN_DEG
from gaitbot.servo.catalog import ServoModel

#: A principal moment of inertia this many times m·r² counts as impossible (a placeholder).
INERTIA_SLACK = 2.0
#: Density given to geometry whose link has no mass (kg/m³): water, as MuJoCo's default.
FILL_DENSITY_KG_M3 = 1000.0
#: Mass and principal moments given to a massless link with a joint and no geometry (kg, kg·m²).
TOKEN_MASS_KG = 0.001
TOKEN_INERTIA_KG_M2 = 1e-8
#: Overlap in the reference pose that counts as links grown into each other (m).
OVERLAP_TOL_M = 0.001
#: Collision bits of an imported body's geoms: they collide with each other, never with the floor
#: plane by themselves (the floor's contacts are gaitbot's explicit pairs).
SELF_BITS = 2
MESH_FORMATS = (".stl", ".obj", ".msh")
#: How collision meshes reach the twin: as MuJoCo's convex hulls, or primitives fitted to them.
COLLISION_MODES = ("mesh", "primitives")
#: A mesh this many times longer (largest half extent) than its second extent, whose second extent
#: is at most ``ROUND`` times its third (a rod, not a plate), is fitted a capsule; others a box.
ELONGATED = 2.0
ROUND = 1.5
#: MuJoCo's geom group for collision-only geoms (hidden in pictures; ``view.scene`` skips 3+).
COLLISION_GROUP = 3
_NAME_BAD = re.compile(r"[^A-Za-z0-9_-]")


class BodyImportError(GaitbotError):
    """A body description that cannot be imported; the message names the problem and the fix."""


@dataclass
class ImportPlan:
    """A cleaned body ready to write: the spec, its meshes, its joints and what was changed."""

    spec: mujoco.MjSpec
    torso: str
    joints: list[str]
    limits_rad: dict[str, tuple[float, float]]
    mesh_sources: dict[str, bytes]         # name in NAME.meshes/ → the mesh file's bytes
    grids_deg: dict[str, tuple[float, float]] = field(default_factory=dict)  # gait angles the levels span
    mass_kg: float = 0.0
    stand_height_m: float = 0.0
    n_bodies: int = 1
    stand_deg: dict[str, float] = field(default_factory=dict)  # joint → stand angle from the file's qpos 0
    found: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


# --- reading -------------------------------------------------------------------------

def read_description(path: Path) -> tuple[mujoco.MjSpec, list[str]]:
    """The user's MJCF or URDF as an ``MjSpec`` (URDF mesh paths resolved first), and notes."""
    path = Path(path)
    if not path.is_file():
        raise BodyImportError(f"{path}: no such file; give the robot's .xml (MJCF) or .urdf")
    notes: list[str] = []
    suffix = path.suffix.lower()
    if suffix == ".urdf":
        text = _resolve_urdf(path, notes)
        with tempfile.TemporaryDirectory() as tmp:  # absolute mesh paths: the folder does not matter
            tmp_path = Path(tmp) / path.name
            tmp_path.write_text(text, encoding="utf-8")
            return _from_file(tmp_path, path), notes
    if suffix != ".xml":
        raise BodyImportError(f"{path}: not a .xml (MJCF) or .urdf file; give the robot's description")
    return _from_file(path, path), notes


def _from_file(path: Path, shown: Path) -> mujoco.MjSpec:
    try:
        return mujoco.MjSpec.from_file(str(path))
    except Exception as exc:  # noqa: BLE001 - MuJoCo's parser error (ValueError or its own): one line
        msg = " ".join(str(exc).split())
        raise BodyImportError(f"{shown}: MuJoCo cannot read it ({msg}); fix the file") from None


def _resolve_urdf(path: Path, notes: list[str]) -> str:
    """The URDF's text with visuals dropped and collision mesh paths made absolute."""
    try:
        tree = ET.parse(path)
    except ET.ParseError as exc:
        raise BodyImportError(f"{path}: not well-formed XML ({exc}); fix the file") from None
    root = tree.getroot()
    if root.tag != "robot":
        raise BodyImportError(f"{path}: the top element is <{root.tag}>, not <robot>; is this a URDF?")
    dropped = 0
    for link in root.iter("link"):
        for vis in list(link.findall("visual")):
            link.remove(vis)
            dropped += 1
    if dropped:
        notes.append(f"dropped {dropped} URDF visual(s): the twin simulates the collision geometry")
    for mesh in root.iter("mesh"):
        ref = mesh.get("filename", "")
        found = _find_mesh(ref, path.parent)
        if found is None:
            raise BodyImportError(f"{path}: collision mesh {ref!r} not found (looked for it in {path.parent} and the "
                               "folders above); put the package's folder beside the URDF or fix the path")
        if found.suffix.lower() not in MESH_FORMATS:
            raise BodyImportError(f"{path}: collision mesh {found.name}: MuJoCo reads STL, OBJ or MSH, not "
                               f"{found.suffix}; convert it (e.g. to STL)")
        mesh.set("filename", str(found))
    for tag in root.findall("mujoco"):  # the user's own MuJoCo compiler hints (meshdir…) no longer apply
        root.remove(tag)
    _drop_dummy_roots(root, notes)
    return ET.tostring(root, encoding="unicode")


def _drop_dummy_roots(root: ET.Element, notes: list[str]) -> None:
    """Remove root links with nothing in them (``world``, ``base_footprint``) fixed to one child:
    the twin's free joint goes on the first link that has a body."""
    while True:
        children = {j.find("child").get("link") for j in root.iter("joint") if j.find("child") is not None}
        links = {lk.get("name"): lk for lk in root.findall("link")}
        tops = [n for n in links if n not in children]
        if len(tops) != 1:
            return
        top = links[tops[0]]
        out = [j for j in root.findall("joint") if j.find("parent") is not None
               and j.find("parent").get("link") == tops[0]]
        if (top.find("inertial") is not None or top.find("collision") is not None or len(out) != 1
                or out[0].get("type") not in ("fixed", "floating")):
            return
        root.remove(top)
        root.remove(out[0])
        notes.append(f"removed empty root link {tops[0]!r} ({out[0].get('type')} joint to "
                     f"{out[0].find('child').get('link')!r})")


def _find_mesh(ref: str, base: Path) -> Path | None:
    """A URDF mesh reference (``package://PKG/REL``, ``file://``, relative or absolute) as a file."""
    candidates: list[Path] = []
    if ref.startswith("package://"):
        pkg, _, rel = ref[len("package://"):].partition("/")
        for folder in (base, *base.parents):
            candidates += [folder / pkg / rel, folder / rel]
            if folder.name == pkg:
                candidates.append(folder / rel)
    else:
        p = Path(ref.removeprefix("file://"))
        candidates.append(p if p.is_absolute() else base / p)
    return next((c.resolve() for c in candidates if c.is_file()), None)


# --- cleaning ------------------------------------------------------------------------

def plan_import(path: str | Path, *, name: str, servo: ServoModel,
                stand_deg: Mapping[str, float] | None = None, collision: str = "mesh") -> ImportPlan:
    """Read and clean a user's body; raises ``BodyImportError`` (one line) on what cannot be used.

    ``stand_deg``: gait joint → its angle in the stand pose, degrees from the file's qpos 0
    (None: the file's reference pose stands). The body is re-posed so that the stand pose is
    the new reference pose (qpos 0, gait angle 180°): each such joint's child link is turned
    about the joint's axis and its range shifted (``_repose``). ``collision``: one of
    ``COLLISION_MODES`` (the module docstring)."""
    if collision not in COLLISION_MODES:
        raise BodyImportError(f"collision: {collision!r}; expected one of {', '.join(COLLISION_MODES)}")
    path = Path(path)
    spec, notes = read_description(path)
    spec.modelname = name
    # The torso has no joint until the twin adds its free joint: with fusion on (URDF's default)
    # writing the MJCF would fuse it, as a static body, into the world.
    spec.compiler.fusestatic = False
    mesh_sources = _collect_meshes(spec, path)
    _clear_world(spec, notes)
    torso = _the_torso(spec, path, notes)
    actuated = _drop_actuators(spec, notes)
    joints = _gait_joints(spec, actuated, path, notes)
    for key in list(spec.keys):  # their qpos no longer fits: the twin adds its own
        spec.delete(key)
    _name_collision_geoms(spec)
    if collision == "primitives":
        _fit_primitives(spec, path, notes)
    plan = ImportPlan(spec=spec, torso=torso.name, joints=joints, limits_rad={}, mesh_sources=mesh_sources,
                      notes=notes)
    if stand_deg:
        _repose(plan, dict(stand_deg), path)
    _fix_inertias(plan, path)
    _measure(plan, servo)
    _exclude_overlaps(plan)
    plan.found.append(f"found {len(joints)} actuated hinge(s): {', '.join(joints)}")
    plan.found.append(f"torso {plan.torso!r}, total mass {plan.mass_kg:.3f} kg, "
                      f"reference pose stands the torso {plan.stand_height_m:.3f} m high")
    return plan


def _collect_meshes(spec: mujoco.MjSpec, path: Path) -> dict[str, bytes]:
    """Read every mesh into the spec's assets as ``<k>-<file>`` (its name in ``NAME.meshes/``,
    see ``write_meshes``); return those names → the bytes (ASCII STL made binary: MuJoCo
    reads binary STL only)."""
    out: dict[str, bytes] = {}
    meshdir = Path(spec.meshdir) if spec.meshdir else Path()
    if not meshdir.is_absolute():
        meshdir = path.parent / meshdir
    for k, mesh in enumerate(spec.meshes):
        if not mesh.file:
            continue  # vertices given inline
        src = Path(mesh.file)
        src = src if src.is_absolute() else meshdir / src
        if not src.is_file():
            raise BodyImportError(f"{path}: mesh {mesh.name or mesh.file!r}: {src} not found; check meshdir "
                               "and the mesh's file attribute")
        dest = f"{k:02d}-{src.name}"
        data = src.read_bytes()
        if src.suffix.lower() == ".stl" and data[:5].lower() == b"solid" and b"facet" in data[:1000]:
            data = _binary_stl(data, src, path)
        out[dest] = data
        mesh.file = dest
    spec.meshdir = ""
    spec.assets = dict(out)
    for tex in list(spec.textures):  # pictures do not change the physics
        spec.delete(tex)
    for mat in spec.materials:
        mat.textures = [""] * len(mat.textures)
    return out


def _binary_stl(text: bytes, src: Path, path: Path) -> bytes:
    """An ASCII STL's triangles as a binary STL."""
    import struct

    nums = re.findall(rb"vertex\s+(\S+)\s+(\S+)\s+(\S+)", text)
    if not nums or len(nums) % 3:
        raise BodyImportError(f"{path}: mesh {src}: an ASCII STL whose vertices do not make triangles; re-export it")
    try:
        v = [tuple(float(x) for x in row) for row in nums]
    except ValueError:
        raise BodyImportError(f"{path}: mesh {src}: a vertex is not three numbers; re-export it") from None
    out = [b"converted from ASCII STL by gaitbot".ljust(80, b" "), struct.pack("<I", len(v) // 3)]
    for i in range(0, len(v), 3):
        out.append(struct.pack("<12fH", 0.0, 0.0, 0.0, *v[i], *v[i + 1], *v[i + 2], 0))
    return b"".join(out)


def _clear_world(spec: mujoco.MjSpec, notes: list[str]) -> None:
    world = spec.worldbody
    geoms = list(world.geoms)
    for g in geoms:
        spec.delete(g)
    if geoms:
        notes.append(f"removed {len(geoms)} world geom(s) ({', '.join(g.name or 'unnamed' for g in geoms)}): "
                     "gaitbot's floor replaces the body's own")
    lights = [lt for b in spec.bodies for lt in b.lights]
    for lt in lights:
        spec.delete(lt)
    if lights:
        notes.append(f"removed {len(lights)} light(s): the twin's render lights its scene")
    pairs = list(spec.pairs)
    for p in pairs:
        spec.delete(p)
    if pairs:
        notes.append(f"removed {len(pairs)} explicit contact pair(s): gaitbot's floor pairs replace them")


def _moves(body: mujoco.MjsBody) -> bool:
    return bool(body.joints) or any(_moves(b) for b in body.bodies)


def _the_torso(spec: mujoco.MjSpec, path: Path, notes: list[str]) -> mujoco.MjsBody:
    tops = list(spec.worldbody.bodies)
    moving = [b for b in tops if _moves(b) or b.geoms]
    robots = [b for b in moving if b.bodies or b.joints]
    if len(robots) != 1:
        names = ", ".join(b.name for b in robots) or "none"
        raise BodyImportError(f"{path}: expected one robot (one top-level body with links), found {len(robots)} "
                           f"({names}); remove the others from the file")
    torso = robots[0]
    for b in tops:
        if b is not torso:
            spec.delete(b)
            notes.append(f"removed static world body {b.name!r}")
    if not torso.name:
        torso.name = "torso"
    for j in list(torso.joints):
        spec.delete(j)
        if j.type == mujoco.mjtJoint.mjJNT_FREE:
            notes.append(f"torso {torso.name!r}: its free joint is replaced by the twin's")
        else:
            notes.append(f"torso {torso.name!r}: joint {j.name!r} to the world removed (the twin adds a free joint)")
    torso.pos = [0.0, 0.0, 0.0]
    for j in list(spec.joints):
        if j.type == mujoco.mjtJoint.mjJNT_FREE:
            notes.append(f"free (floating) joint {j.name!r} deeper in the body: removed, its link welded")
            spec.delete(j)
    return torso


def _drop_actuators(spec: mujoco.MjSpec, notes: list[str]) -> list[str]:
    """Delete the body's actuators (and sensors on them); the joint names they drove."""
    acts = list(spec.actuators)
    driven = [a.target for a in acts if a.trntype == mujoco.mjtTrn.mjTRN_JOINT]
    names = {a.name for a in acts}
    for s in list(spec.sensors):
        if s.objtype == mujoco.mjtObj.mjOBJ_ACTUATOR or (s.objname and s.objname in names and names != {""}):
            spec.delete(s)
            notes.append(f"removed sensor {s.name or s.objname!r}: its actuator is replaced")
    for a in acts:
        spec.delete(a)
    if acts:
        notes.append(f"replaced {len(acts)} actuator(s) by servo-matched position servos")
    kept = len(spec.sensors)
    if kept:
        notes.append(f"kept {kept} sensor(s)")
    return driven


def _gait_joints(spec: mujoco.MjSpec, actuated: list[str], path: Path, notes: list[str]) -> list[str]:
    hinges = [j for j in spec.joints if j.type == mujoco.mjtJoint.mjJNT_HINGE]
    chosen = [j for j in hinges if j.name in set(actuated)] if actuated else hinges
    if not chosen:
        raise BodyImportError(f"{path}: no actuated hinge joint (revolute/continuous) found; a gait needs "
                           "at least one driven hinge")
    if actuated:
        passive = [j.name for j in hinges if j not in chosen]
        if passive:
            notes.append(f"left {len(passive)} unactuated hinge(s) passive: {', '.join(passive)}")
    seen: set[str] = set()
    out = []
    for k, j in enumerate(chosen):
        new = _NAME_BAD.sub("_", j.name or f"joint{k + 1}")
        if not new[0].isalpha():
            new = "j" + new
        while new in seen:
            new += "_"
        seen.add(new)
        if new != j.name:
            old = j.name
            for s in spec.sensors:
                if s.objname == old and old:
                    s.objname = new
            notes.append(f"joint {old!r} renamed {new!r} (robot files use plain names)")
            j.name = new
        out.append(new)
    return out


def _name_collision_geoms(spec: mujoco.MjSpec) -> None:
    """Every collision geom gets a name (the floor pairs name them) and self-collision bits;
    every other geom collides with nothing."""
    used = {g.name for g in spec.geoms if g.name}
    for body in spec.bodies:
        for k, g in enumerate(body.geoms):
            if g.contype or g.conaffinity:
                if not g.name:
                    n = f"{body.name}-geom{k}"
                    while n in used:
                        n += "_"
                    g.name = n
                    used.add(n)
                g.contype, g.conaffinity = SELF_BITS, SELF_BITS
            else:
                g.contype, g.conaffinity = 0, 0


def _fit_primitives(spec: mujoco.MjSpec, path: Path, notes: list[str]) -> None:
    """Each collision mesh: a fitted box or capsule collides in its place (module docstring)."""
    meshes = [g for g in spec.geoms if g.type == mujoco.mjtGeom.mjGEOM_MESH and g.contype & SELF_BITS]
    if not meshes:
        return
    spec.compiler.fitaabb = True
    compiled = _compile(spec, path)
    for g in meshes:
        half = np.sort(compiled.geom_aabb[compiled.geom(g.name).id][3:])[::-1]  # in the mesh's own frame
        rod = half[0] >= ELONGATED * half[1] and half[1] <= ROUND * half[2]  # long, and about as deep as wide
        kind = mujoco.mjtGeom.mjGEOM_CAPSULE if rod else mujoco.mjtGeom.mjGEOM_BOX
        prim = g.parent.add_geom(name=f"{g.name}-fit", type=kind, meshname=g.meshname, pos=g.pos, quat=g.quat,
                                 density=0.0, contype=SELF_BITS, conaffinity=SELF_BITS, group=COLLISION_GROUP)
        prim.friction = g.friction
        g.contype, g.conaffinity = 0, 0
    fitted = _compile(spec, path)
    for g in meshes:
        f = fitted.geom(f"{g.name}-fit")
        size = fitted.geom_size[f.id]
        m = fitted.mesh(g.meshname)
        shape = (f"capsule r {size[0] * 1000:.1f} mm, {2 * (size[0] + size[1]) * 1000:.1f} mm end to end"
                 if fitted.geom_type[f.id] == mujoco.mjtGeom.mjGEOM_CAPSULE
                 else "box " + " × ".join(f"{2 * v * 1000:.1f}" for v in size) + " mm")
        notes.append(f"collision mesh {g.name!r} ({int(fitted.mesh_facenum[m.id])} triangles) → a {shape} "
                     f"fitted to its bounding box collides instead; the mesh stays for mass and pictures")


def collision_geoms(mj_model: mujoco.MjModel) -> list[int]:
    """Ids of an imported body's collision geoms (those with the self-collision bits)."""
    return [g for g in range(mj_model.ngeom) if mj_model.geom_contype[g] & SELF_BITS]


def _compile(spec: mujoco.MjSpec, path: Path) -> mujoco.MjModel:
    probe = spec.copy()
    probe.body(spec.worldbody.bodies[0].name).add_freejoint()
    try:
        return probe.compile()
    except Exception as exc:  # noqa: BLE001 - MuJoCo's compiler error: one line, naming the file
        msg = " ".join(str(exc).split())
        raise BodyImportError(f"{path}: MuJoCo cannot compile the body ({msg}); fix the file") from None


def _fix_inertias(plan: ImportPlan, path: Path) -> None:
    """Fill missing masses and replace impossible inertias from the collision geometry."""
    spec = plan.spec
    probe = spec.copy()  # every body's mass and inertia from its geoms, for the bodies that need it
    probe.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_TRUE
    for b in probe.bodies[1:]:
        if b.joints and not b.geoms:  # a bead, so the probe compiles; never measured (no geometry of its own)
            b.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.001, 0, 0], contype=1, conaffinity=0)
    geo = _compile(probe, path)
    if path.suffix.lower() == ".urdf":  # an MJCF body without <inertial> is the norm (geom masses); a URDF link is not
        for b in spec.bodies[1:]:
            if not b.explicitinertial and b.geoms:
                plan.notes.append(f"link {b.name!r}: no <inertial>; mass and inertia from its collision geometry "
                                  f"({FILL_DENSITY_KG_M3:g} kg/m³)")
    empty = [b for b in spec.bodies[1:] if b.explicitinertial and b.mass <= 0.0]
    for b in empty:
        if b.geoms and _set_from_geometry(b, geo, None):
            plan.notes.append(f"link {b.name!r}: no mass given; mass and inertia from its collision geometry "
                              f"({FILL_DENSITY_KG_M3:g} kg/m³): {b.mass:.3g} kg")
        elif b.joints:  # a massless link between two joints (a URDF motor frame): MuJoCo needs some mass
            b.mass, b.ipos, b.iquat = TOKEN_MASS_KG, [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]
            b.fullinertia = [math.nan] + [0.0] * 5
            b.inertia = [TOKEN_INERTIA_KG_M2] * 3
            plan.notes.append(f"link {b.name!r}: no mass and no geometry, but a joint; given {TOKEN_MASS_KG * 1000:g} g "
                              "(add its real mass to the file)")
    m = _compile(spec, path)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    for bid in range(1, m.nbody):
        mass = float(m.body_mass[bid])
        geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == bid and m.geom_contype[g]]
        if not geoms or mass <= 0:
            continue
        com = d.xipos[bid]
        r = max(float(np.linalg.norm(d.geom_xpos[g] - com)) + float(m.geom_rbound[g]) for g in geoms)
        worst = float(m.body_inertia[bid].max())
        if worst > INERTIA_SLACK * mass * r * r:
            b = spec.body(m.body(bid).name)
            if b is not None and _set_from_geometry(b, geo, mass):
                plan.notes.append(f"link {b.name!r}: inertia {worst:g} kg·m² is impossible for {mass:g} kg within "
                                  f"{r * 100:.1f} cm (a placeholder?); recomputed from its collision geometry: "
                                  f"{max(b.inertia):.3g} kg·m²")


def _repose(plan: ImportPlan, stand_deg: dict[str, float], path: Path) -> None:
    """Make the stand pose the reference pose: turn each named joint's link by its stand angle
    about the joint's axis (through the joint's position) and shift the joint's range by it."""
    unknown = sorted(set(stand_deg) - set(plan.joints))
    if unknown:
        raise BodyImportError(f"--stand {unknown[0]}: no such gait joint; the joints: {', '.join(plan.joints)}")
    m = _compile(plan.spec, path)
    for name, deg in stand_deg.items():
        joint = plan.spec.joint(name)
        body = joint.parent
        if len(body.joints) != 1:
            raise BodyImportError(f"--stand {name}: its link {body.name!r} has {len(body.joints)} joints; "
                                  "re-posing needs one joint per link, pose it in the file instead")
        bid, jid = m.body(body.name).id, m.joint(name).id
        q_turn = np.zeros(4)
        mujoco.mju_axisAngle2Quat(q_turn, m.jnt_axis[jid], math.radians(deg))
        quat = np.zeros(4)
        mujoco.mju_mulQuat(quat, m.body_quat[bid], q_turn)
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, m.body_quat[bid])
        turn = np.zeros(9)
        mujoco.mju_quat2Mat(turn, q_turn)
        j_pos = m.jnt_pos[jid]
        body.pos = (m.body_pos[bid] + rot.reshape(3, 3) @ (j_pos - turn.reshape(3, 3) @ j_pos)).tolist()
        body.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT
        body.quat = quat.tolist()
        if m.jnt_limited[jid]:
            shift = deg if plan.spec.compiler.degree else math.radians(deg)
            joint.range = [joint.range[0] - shift, joint.range[1] - shift]
        plan.notes.append(f"joint {name!r}: the stand pose ({deg:g}° from the file's reference) is its new "
                          "reference pose, 180° of its gait grid")
    plan.stand_deg = stand_deg


def _set_from_geometry(b: mujoco.MjsBody, geo: mujoco.MjModel, mass: float | None) -> bool:
    """Give body ``b`` the inertia its geoms have in ``geo`` (scaled to ``mass``; None: their
    mass too). False when the body has no geometry to measure."""
    bid = mujoco.mj_name2id(geo, mujoco.mjtObj.mjOBJ_BODY, b.name)
    if bid < 0 or geo.body_mass[bid] <= 0:
        return False
    geo_mass = float(geo.body_mass[bid])
    mass = geo_mass if mass is None else mass
    b.explicitinertial = True
    b.mass = mass
    b.ipos = geo.body_ipos[bid].tolist()
    b.iquat = geo.body_iquat[bid].tolist()
    b.fullinertia = [math.nan] + [0.0] * 5  # unset: the principal moments below apply
    b.inertia = (geo.body_inertia[bid] * mass / geo_mass).tolist()
    return True


def _measure(plan: ImportPlan, servo: ServoModel) -> None:
    """Total mass, the reference pose's stand height and each gait joint's range."""
    m = _compile(plan.spec, Path(plan.spec.modelname))
    torso = plan.spec.body(plan.torso)  # its orientation as compiled (the file may give euler or axisangle)
    torso.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT
    torso.quat = m.body_quat[1].tolist()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    plan.mass_kg = float(m.body_mass.sum())
    plan.n_bodies = int(m.nbody - 1)
    low = min(_lowest_z(m, d, g) for g in collision_geoms(m)) if collision_geoms(m) else 0.0
    if not low < 0.0:
        raise BodyImportError(f"{plan.spec.modelname}: no collision geometry below the torso; mark the feet's geoms "
                           "as collision geoms (contype/conaffinity, or URDF <collision>)")
    plan.stand_height_m = -low
    for name in plan.joints:
        j = m.joint(name)
        limited = bool(m.jnt_limited[j.id])
        lo, hi = (float(m.jnt_range[j.id][0]), float(m.jnt_range[j.id][1])) if limited else (-math.pi, math.pi)
        plan.limits_rad[name] = (lo, hi)
        if not limited:
            plan.notes.append(f"joint {name!r}: no range in the body; ±180° assumed (the servo's range still applies)")
        grid = plan.grids_deg[name] = joint_grid_deg((lo, hi), servo)
        if grid[1] - grid[0] < 1.0:
            raise BodyImportError(f"joint {name!r}: its range {math.degrees(lo):.1f}°..{math.degrees(hi):.1f}° leaves "
                                  "no room for a gait about the reference pose; widen it in the body file")


def _lowest_z(m: mujoco.MjModel, d: mujoco.MjData, g: int) -> float:
    """Lowest world z of geom ``g``'s bounding box (metres)."""
    center, half = m.geom_aabb[g][:3], m.geom_aabb[g][3:]
    rot = d.geom_xmat[g].reshape(3, 3)
    cz = d.geom_xpos[g][2] + rot[2] @ center
    return float(cz - np.abs(rot[2]) @ half)


def _exclude_overlaps(plan: ImportPlan) -> None:
    """Links (not parent–child) that already overlap in the reference pose never collide."""
    m = _compile(plan.spec, Path(plan.spec.modelname))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    pairs: set[tuple[str, str]] = set()
    for c in d.contact[: d.ncon]:
        if c.dist < -OVERLAP_TOL_M:
            a, b = m.body(m.geom_bodyid[c.geom1]).name, m.body(m.geom_bodyid[c.geom2]).name
            pairs.add(tuple(sorted((a, b))))  # type: ignore[arg-type]
    for a, b in sorted(pairs):
        plan.spec.add_exclude(bodyname1=a, bodyname2=b)
        plan.notes.append(f"links {a!r} and {b!r} overlap in the reference pose: their collision is off")


def joint_grid_deg(limit_rad: tuple[float, float], servo: ServoModel) -> tuple[float, float]:
    """The default gait grid of a joint: 110°–250° ∩ its range ∩ the servo's, as gait angles.

    180° is the reference pose; the servo's range is taken centred on it (neutral mid-range).
    """
    lo = max(ANGLE_MIN_DEG, STRAIGHT_DOWN_DEG + math.degrees(limit_rad[0]), STRAIGHT_DOWN_DEG - servo.span_deg / 2)
    hi = min(ANGLE_MAX_DEG, STRAIGHT_DOWN_DEG + math.degrees(limit_rad[1]), STRAIGHT_DOWN_DEG + servo.span_deg / 2)
    return (round(lo, 6), round(hi, 6))


def write_meshes(plan: ImportPlan, folder: Path) -> None:
    """Write the body's meshes into ``folder`` (made fresh), each atomically."""
    from gaitbot.files import write_bytes_atomic

    if folder.exists():
        shutil.rmtree(folder)
    if plan.mesh_sources:
        folder.mkdir(parents=True)
    for dest, data in plan.mesh_sources.items():
        write_bytes_atomic(folder / dest, data)


def write_body(plan: ImportPlan, out_dir: Path, *, name: str, servo: ServoModel, source: Path):
    """Write ``NAME.meshes/``, ``NAME.body.xml`` and ``NAME.body.toml`` into ``out_dir``; the
    ``ImportedBody`` they describe. Each file is written atomically, the body file last."""
    from gaitbot.files import write_text_atomic
    from gaitbot.twin.body import BodyJoint, ImportedBody, body_toml
    from gaitbot.twin.stability import stable_timestep

    plan.spec.meshdir = f"{name}.meshes"  # relative to the MJCF; the meshes are still the spec's assets
    xml = plan.spec.to_xml()                # made before anything is written: a failure leaves nothing
    out_dir.mkdir(parents=True, exist_ok=True)
    write_meshes(plan, out_dir / f"{name}.meshes")
    xml_path = write_text_atomic(out_dir / f"{name}.body.xml", xml)
    joints = tuple(BodyJoint(j, tuple(round(math.degrees(x), 6) for x in plan.limits_rad[j]),  # type: ignore[arg-type]
                             plan.grids_deg[j], plan.stand_deg.get(j, 0.0)) for j in plan.joints)
    body = ImportedBody(name=name, mjcf_path=str(xml_path.resolve()), torso=plan.torso, joints=joints,
                        mass_kg=round(plan.mass_kg, 6), stand_height_m=round(plan.stand_height_m, 6),
                        servo=servo.ref, n_bodies=plan.n_bodies, description=f"imported from {source.name} by gaitbot import-robot",
                        mjcf_sha256=hashlib.sha256(xml_path.read_bytes()).hexdigest())
    step, notes = stable_timestep(body)  # the longest step it is stable at (twin.stability)
    plan.notes.extend(notes)
    body = replace(body, timestep_s=step)
    write_text_atomic(out_dir / f"{name}.body.toml", body_toml(body, xml_path.name))
    return body
