"""The twin's bodies in Rerun: every geom logged once as a shape on its body (boxes of the thesis
creatures, meshes of imported robots, spheres, capsules, cylinders), then each body's pose per
frame (``Frames``), sent as columns in one call per body.

Bodies are logged flat, each under ``twin/bodies/<body>`` with its world pose (MuJoCo's
``xpos``/``xquat``), so a frame is one transform per body and nothing is nested.

Reading the model (``shape_list``, ``Frames.add``) needs MuJoCo; logging (``send_shapes``,
``Frames.send``) needs only Rerun and what was read, so ``simulate --record``'s logging process
never imports MuJoCo (``gaitbot.view.wire`` carries the two across a pipe).
"""

from __future__ import annotations

import numpy as np

from gaitbot.view import paths


def _name(model, kind, i: int, prefix: str) -> str:
    import mujoco

    return mujoco.mj_id2name(model, kind, i) or f"{prefix}{i}"


def body_names(model) -> list[str]:
    """The entity names of the model's bodies (unnamed ones ``body<i>``), world first."""
    import mujoco

    return [paths.clean(_name(model, mujoco.mjtObj.mjOBJ_BODY, b, "body")) for b in range(model.nbody)]


def _rgba(model, g: int) -> np.ndarray:
    mat = model.geom_matid[g]
    rgba = model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[g]
    return (np.clip(rgba, 0, 1) * 255).astype(np.uint8)


def _xyzw(wxyz) -> list[float]:
    w, x, y, z = (float(v) for v in wxyz)
    return [x, y, z, w]


def shape_list(model, *, root: str = paths.TWIN) -> list[dict]:
    """Every visible geom of ``model`` as plain data: ``path`` (its entity, under its body),
    ``kind`` (box, sphere, ellipsoid, capsule, cylinder or mesh), ``translation`` and ``quaternion`` (xyzw) in its body's frame,
    ``size`` (MuJoCo's geom_size, m), ``rgba`` (0–255) and, for a mesh, ``vertices`` (n, 3) m and
    ``faces`` (m, 3). Groups 3+ (MuJoCo's collision-only convention), transparent geoms, the
    floor plane (the 3D view's own grid at z = 0 shows it), height fields and SDFs are left out."""
    import mujoco

    G = mujoco.mjtGeom
    kinds = {G.mjGEOM_BOX: "box", G.mjGEOM_SPHERE: "sphere", G.mjGEOM_ELLIPSOID: "ellipsoid",
             G.mjGEOM_CAPSULE: "capsule", G.mjGEOM_CYLINDER: "cylinder", G.mjGEOM_MESH: "mesh"}
    names = body_names(model)
    out = []
    for g in range(model.ngeom):
        kind = kinds.get(int(model.geom_type[g]))
        if kind is None or model.geom_group[g] > 2 or model.geom_rgba[g][3] == 0:
            continue
        shape = {"path": f"{root}/bodies/{names[model.geom_bodyid[g]]}/"
                         f"{paths.clean(_name(model, mujoco.mjtObj.mjOBJ_GEOM, g, 'geom'))}",
                 "kind": kind, "translation": [float(v) for v in model.geom_pos[g]],
                 "quaternion": _xyzw(model.geom_quat[g]), "size": [float(v) for v in model.geom_size[g]],
                 "rgba": [int(v) for v in _rgba(model, g)]}
        if kind == "mesh":
            m = model.geom_dataid[g]
            v0, nv = model.mesh_vertadr[m], model.mesh_vertnum[m]
            f0, nf = model.mesh_faceadr[m], model.mesh_facenum[m]
            shape["vertices"] = np.array(model.mesh_vert[v0:v0 + nv])
            shape["faces"] = np.array(model.mesh_face[f0:f0 + nf])
        out.append(shape)
    return out


def send_shapes(rec, shapes: list[dict], *, alpha: int | None = None) -> None:
    """Log ``shape_list``'s shapes as static entities. ``alpha``: override their opacity (0–255), e.g. for a ghost."""
    import rerun as rr

    for sh in shapes:
        rgba = np.array(sh["rgba"], dtype=np.uint8)
        if alpha is not None:
            rgba[3] = alpha
        size, kind = sh["size"], sh["kind"]
        rec.log(sh["path"], rr.Transform3D(translation=sh["translation"], quaternion=sh["quaternion"]), static=True)
        if kind == "box":
            shape = rr.Boxes3D(half_sizes=[size], colors=[rgba], fill_mode="solid")
        elif kind == "sphere":
            shape = rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], colors=[rgba], fill_mode="solid")
        elif kind == "ellipsoid":
            shape = rr.Ellipsoids3D(half_sizes=[size], colors=[rgba], fill_mode="solid")
        elif kind == "capsule":
            shape = rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]], translations=[[0, 0, -size[1]]],
                                  colors=[rgba])
        elif kind == "cylinder":
            shape = rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], colors=[rgba])
        else:
            shape = rr.Mesh3D(vertex_positions=sh["vertices"], triangle_indices=sh["faces"], albedo_factor=rgba)
        rec.log(sh["path"], shape, static=True)


def log_shapes(rec, model, *, root: str = paths.TWIN, alpha: int | None = None) -> None:
    """Log every visible geom of ``model`` as a static shape under its body's entity (``shape_list``, ``send_shapes``)."""
    send_shapes(rec, shape_list(model, root=root), alpha=alpha)


class Frames:
    """Body poses, joint angles and the torso, collected frame by frame, sent as columns.

    ``add(t_s, data)`` copies what it needs from a live ``MjData``; ``send`` logs it all.
    ``joints``: the joint names to plot, ``qadr`` their qpos addresses, ``act`` their
    actuators (commanded = the actuator's control, the servo target), both angles in the
    gait's degrees (``twin.build.qpos_to_angle_deg``). ``series``: the present angle's name
    (``present``, or ``twin`` for the deploy ghost).
    """

    #: What ``meta()`` holds besides the arrays: enough to ``send`` without the model.
    META = ("joints", "bodies", "torso", "root", "series", "commanded", "t_offset_s")

    def __init__(self, model, joints, *, root: str = paths.TWIN, series: str = paths.PRESENT,
                 commanded: bool = True, t_offset_s: float = 0.0):
        import mujoco

        self.model, self.joints, self.root, self.series = model, list(joints), root, series
        self.commanded, self.t_offset_s = commanded, t_offset_s
        jid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in self.joints]
        self.qadr = np.array([model.jnt_qposadr[j] for j in jid], dtype=int)
        self.act = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, j) for j in self.joints])
        self.bodies = body_names(model)
        self.torso = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "torso")
        if self.torso < 0:
            self.torso = 1
        self.t, self.pos, self.quat, self.angle, self.cmd = [], [], [], [], []
        self._trace: list[np.ndarray] = []  # the torso's (x, y) over every frame sent
        self._next_trace_t = -np.inf

    def add(self, t_s: float, data) -> None:
        from gaitbot.twin.build import qpos_to_angle_deg

        self.t.append(t_s + self.t_offset_s)
        self.pos.append(data.xpos.copy())
        self.quat.append(data.xquat.copy())
        self.angle.append(qpos_to_angle_deg(data.qpos[self.qadr]))
        if self.commanded:
            self.cmd.append(qpos_to_angle_deg(data.ctrl[self.act]))

    def __len__(self) -> int:
        return len(self.t)

    def send(self, rec, *, trace_every_s: float = 0.5) -> None:
        """Log the frames collected since the last send (body transforms, joint angles and
        commands, the torso's trace so far) and forget them (the trace is kept)."""
        import rerun as rr

        if not self.t:
            return
        times = [rr.TimeColumn(paths.TIMELINE, duration=np.asarray(self.t))]
        pos, quat = np.asarray(self.pos), np.asarray(self.quat)
        for b, name in enumerate(self.bodies):
            if b == 0:
                continue  # the world body does not move
            rec.send_columns(f"{self.root}/bodies/{name}", indexes=times,
                             columns=rr.Transform3D.columns(translation=pos[:, b],
                                                            quaternion=quat[:, b][:, [1, 2, 3, 0]]))
        angle = np.asarray(self.angle)
        cmd = np.asarray(self.cmd) if self.commanded else None
        for k, j in enumerate(self.joints):
            rec.send_columns(paths.joint_path(j, self.series), indexes=times,
                             columns=rr.Scalars.columns(scalars=angle[:, k]))
            if cmd is not None:
                rec.send_columns(paths.joint_path(j, paths.COMMANDED), indexes=times,
                                 columns=rr.Scalars.columns(scalars=cmd[:, k]))
        start = len(self._trace)
        self._trace.extend(pos[:, self.torso, :2])
        for i, t in enumerate(self.t):
            if t >= self._next_trace_t or i == len(self.t) - 1:
                self._next_trace_t = t + trace_every_s
                rec.set_time(paths.TIMELINE, duration=t)
                xy = np.asarray(self._trace[: start + i + 1])
                strip = np.column_stack([xy, np.full(len(xy), 0.002)])
                rec.log(self.root + "/trace", rr.LineStrips3D([strip], colors=[[230, 120, 30]], radii=[0.004]))
        self.t, self.pos, self.quat, self.angle, self.cmd = [], [], [], [], []

    def meta(self) -> dict:
        """The frames' settings as JSON-able values (``Frames.META``)."""
        return {k: getattr(self, k) for k in self.META}

    def arrays(self) -> dict[str, np.ndarray]:
        """The frames collected so far: ``t`` (n,) s, ``pos`` (n, bodies, 3) m, ``quat`` (n, bodies, 4)
        wxyz, ``angle`` and ``cmd`` (n, joints) degrees (``cmd`` (0, joints) when not commanded)."""
        n, j, b = len(self.t), len(self.joints), len(self.bodies)
        return {"t": np.asarray(self.t, dtype=float).reshape(n),
                "pos": np.asarray(self.pos, dtype=float).reshape(n, b, 3),
                "quat": np.asarray(self.quat, dtype=float).reshape(n, b, 4),
                "angle": np.asarray(self.angle, dtype=float).reshape(n, j),
                "cmd": np.asarray(self.cmd, dtype=float).reshape(-1, j)}

    @classmethod
    def received(cls, meta: dict, arrays: dict[str, np.ndarray]) -> "Frames":
        """Frames rebuilt from ``meta()`` and ``arrays()`` (another process's), ready to ``send``; no model."""
        self = cls.__new__(cls)
        for k in cls.META:
            setattr(self, k, meta[k])
        self.model = None
        self.t = list(arrays["t"])
        self.pos, self.quat, self.angle = list(arrays["pos"]), list(arrays["quat"]), list(arrays["angle"])
        self.cmd = list(arrays["cmd"])
        self._trace, self._next_trace_t = [], -np.inf
        return self
