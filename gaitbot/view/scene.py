"""The twin's bodies in Rerun: every geom logged once as a shape on its body (boxes of the thesis
creatures, meshes of imported robots, spheres, capsules, cylinders), then each body's pose per
frame (``Frames``), sent as columns in one call per body.

Bodies are logged flat, each under ``twin/bodies/<body>`` with its world pose (MuJoCo's
``xpos``/``xquat``), so a frame is one transform per body and nothing is nested.
"""

from __future__ import annotations

import mujoco
import numpy as np

from gaitbot.view import paths


def _name(model, kind, i: int, prefix: str) -> str:
    return mujoco.mj_id2name(model, kind, i) or f"{prefix}{i}"


def body_names(model) -> list[str]:
    """The entity names of the model's bodies (unnamed ones ``body<i>``), world first."""
    return [paths.clean(_name(model, mujoco.mjtObj.mjOBJ_BODY, b, "body")) for b in range(model.nbody)]


def _rgba(model, g: int) -> np.ndarray:
    mat = model.geom_matid[g]
    rgba = model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[g]
    return (np.clip(rgba, 0, 1) * 255).astype(np.uint8)


def _xyzw(wxyz) -> list[float]:
    w, x, y, z = (float(v) for v in wxyz)
    return [x, y, z, w]


def log_shapes(rec, model, *, root: str = paths.TWIN, alpha: int | None = None) -> None:
    """Log every visible geom of ``model`` as a static shape under its body's entity.

    ``alpha``: override the shapes' opacity (0–255), e.g. for a ghost.
    """
    import rerun as rr

    names = body_names(model)
    for g in range(model.ngeom):
        if model.geom_group[g] > 2 or model.geom_rgba[g][3] == 0:
            continue  # MuJoCo's convention: groups 3+ are collision-only, hidden by default
        body = names[model.geom_bodyid[g]]
        path = f"{root}/bodies/{body}/{paths.clean(_name(model, mujoco.mjtObj.mjOBJ_GEOM, g, 'geom'))}"
        rgba = _rgba(model, g)
        if alpha is not None:
            rgba[3] = alpha
        kind, size = int(model.geom_type[g]), model.geom_size[g]
        rec.log(path, rr.Transform3D(translation=model.geom_pos[g], quaternion=_xyzw(model.geom_quat[g])),
                static=True)
        G = mujoco.mjtGeom
        if kind == G.mjGEOM_BOX:
            shape = rr.Boxes3D(half_sizes=[size], colors=[rgba], fill_mode="solid")
        elif kind == G.mjGEOM_PLANE:
            continue  # the floor: the 3D view's own grid at z = 0 shows it, and the camera fits the creature
        elif kind == G.mjGEOM_SPHERE:
            shape = rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], colors=[rgba], fill_mode="solid")
        elif kind == G.mjGEOM_ELLIPSOID:
            shape = rr.Ellipsoids3D(half_sizes=[size], colors=[rgba], fill_mode="solid")
        elif kind == G.mjGEOM_CAPSULE:
            shape = rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]], translations=[[0, 0, -size[1]]],
                                  colors=[rgba])
        elif kind == G.mjGEOM_CYLINDER:
            shape = rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], colors=[rgba])
        elif kind == G.mjGEOM_MESH:
            m = model.geom_dataid[g]
            v0, nv = model.mesh_vertadr[m], model.mesh_vertnum[m]
            f0, nf = model.mesh_faceadr[m], model.mesh_facenum[m]
            shape = rr.Mesh3D(vertex_positions=model.mesh_vert[v0:v0 + nv],
                              triangle_indices=model.mesh_face[f0:f0 + nf], albedo_factor=rgba)
        else:
            continue  # height fields and SDFs: not drawn
        rec.log(path, shape, static=True)


class Frames:
    """Body poses, joint angles and the torso, collected frame by frame, sent as columns.

    ``add(t_s, data)`` copies what it needs from a live ``MjData``; ``send`` logs it all.
    ``joints``: the joint names to plot, ``qadr`` their qpos addresses, ``act`` their
    actuators (commanded = the actuator's control, the servo target), both angles in the
    gait's degrees (``twin.build.qpos_to_angle_deg``). ``series``: the present angle's name
    (``present``, or ``twin`` for the deploy ghost).
    """

    def __init__(self, model, joints, *, root: str = paths.TWIN, series: str = paths.PRESENT,
                 commanded: bool = True, t_offset_s: float = 0.0):
        self.model, self.joints, self.root, self.series = model, list(joints), root, series
        self.commanded, self.t_offset_s = commanded, t_offset_s
        jid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in self.joints]
        self.qadr = np.array([model.jnt_qposadr[j] for j in jid], dtype=int)
        self.act = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, j) for j in self.joints])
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
        for b, name in enumerate(body_names(self.model)):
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
