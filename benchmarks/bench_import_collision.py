"""Collision meshes against fitted primitives (issue 31): what ``import-robot --collision
primitives`` saves and what it changes in the twin.

    .venv/bin/python benchmarks/bench_import_collision.py [--gaits 24] [--repeats 3] [--triangles 2000]

The worked example's pupper (``calibration/pupper12/pupper12.xml``) is made of primitives, so
this builds the body a user with a 3D-printed robot would bring: the same pupper with each
upper and lower leg an STL mesh (a closed tube of about ``--triangles`` triangles along the
capsule it replaces, as a CAD export of the printed part would be) and the torso an STL box.
It imports that body twice, ``--collision mesh`` (MuJoCo collides each mesh's convex hull) and
``--collision primitives`` (a fitted capsule or box collides instead; mass and inertia from
the meshes, unchanged), and plays the same ``--gaits`` random gaits (seed 0) for 20 s on each,
one thread, each body at the step its import found stable. It prints, medians over repeats,
CPU seconds per simulation and the ratio, then the change in behaviour: the median absolute
change of a gait's distance (m and % of the mesh body's), the rank correlation of the two
bodies' distances (Spearman), and how many gaits end upright on one and not the other.
"""

from __future__ import annotations

import argparse
import re
import statistics
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

PUPPER = ROOT / "calibration" / "pupper12" / "pupper12.xml"


def stl_bytes(triangles: np.ndarray) -> bytes:
    """A binary STL of (n, 3, 3) triangle vertices, metres."""
    out = [b"gaitbot benchmark mesh".ljust(80, b" "), struct.pack("<I", len(triangles))]
    for tri in triangles:
        n = np.cross(tri[1] - tri[0], tri[2] - tri[0])
        n = n / (np.linalg.norm(n) or 1.0)
        out.append(struct.pack("<12fH", *n, *tri.ravel(), 0))
    return b"".join(out)


def tube(length_m: float, radius_m: float, triangles: int) -> np.ndarray:
    """A closed capsule-like tube from z = 0 down to z = −length (hemispherical ends), about
    ``triangles`` triangles: what a printed leg link's CAD export looks like to the twin."""
    seg = max(8, int(np.sqrt(triangles / 4)))
    rings = max(2, triangles // (2 * seg) - 2)
    # a profile (r, z) from the top pole round to the bottom pole
    top = [(radius_m * np.sin(a), radius_m * np.cos(a)) for a in np.linspace(0, np.pi / 2, rings // 3 + 2)]
    side = [(radius_m, -length_m * f) for f in np.linspace(0, 1, rings // 3 + 2)[1:-1]]
    bottom = [(radius_m * np.cos(a), -length_m - radius_m * np.sin(a)) for a in np.linspace(0, np.pi / 2, rings // 3 + 2)]
    prof = np.array(top + side + bottom)
    ang = np.linspace(0, 2 * np.pi, seg, endpoint=False)
    pts = np.array([[[r * np.cos(a), r * np.sin(a), z] for a in ang] for r, z in prof])
    tris = []
    for i in range(len(prof) - 1):
        for j in range(seg):
            a, b = pts[i, j], pts[i, (j + 1) % seg]
            c, d = pts[i + 1, j], pts[i + 1, (j + 1) % seg]
            tris += [[a, c, b], [b, c, d]]
    return np.array(tris)


def box(half: tuple[float, float, float]) -> np.ndarray:
    hx, hy, hz = half
    v = np.array([[x, y, z] for x in (-hx, hx) for y in (-hy, hy) for z in (-hz, hz)])
    faces = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1),
             (2, 3, 7), (2, 7, 6), (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3)]
    return np.array([[v[a], v[b], v[c]] for a, b, c in faces])


def meshed_pupper(folder: Path, triangles: int) -> Path:
    """The pupper with STL legs and torso, written into ``folder``; its MJCF path."""
    xml = PUPPER.read_text()
    (folder / "upper.stl").write_bytes(stl_bytes(tube(0.055, 0.008, triangles)))
    (folder / "lower.stl").write_bytes(stl_bytes(tube(0.06, 0.006, triangles)))
    (folder / "torso.stl").write_bytes(stl_bytes(box((0.10, 0.055, 0.025))))
    xml = xml.replace('<compiler angle="degree"/>', '<compiler angle="degree"/>\n  <asset>\n'
                      '    <mesh name="upper" file="upper.stl"/>\n    <mesh name="lower" file="lower.stl"/>\n'
                      '    <mesh name="torso" file="torso.stl"/>\n  </asset>')
    xml = xml.replace('<geom name="body" type="box" size="0.10 0.055 0.025" mass="0.35"/>',
                      '<geom name="body" type="mesh" mesh="torso" mass="0.35"/>')
    xml = re.sub(r'<geom type="capsule" fromto="0 0 0 0 0 -0.055" size="0.008" mass="0.025"/>',
                 '<geom type="mesh" mesh="upper" mass="0.025"/>', xml)
    xml = re.sub(r'<geom type="capsule" fromto="0 0 0 0 0 -0.06" size="0.006" mass="0.015"/>',
                 '<geom type="mesh" mesh="lower" mass="0.015"/>', xml)
    path = folder / "pupper12m.xml"
    path.write_text(xml)
    return path


def import_body(src: Path, out: Path, collision: str) -> tuple[Path, list[str]]:
    cmd = [sys.executable, "-m", "gaitbot", "import-robot", str(src), "--servo", "sts3215", "--out", str(out),
           "--collision", collision]
    done = subprocess.run(cmd, check=True, capture_output=True, text=True, cwd=ROOT)
    return out / "pupper12m.body.toml", done.stdout.splitlines()


def play(body: Path, gaits: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """CPU seconds per simulation, distances (m) and upright flags of ``gaits`` on ``body``."""
    from gaitbot.twin.evaluate import evaluate
    from gaitbot.twin.morphology import load_model

    morph = load_model(body)
    evaluate(morph, gaits[:1], nthread=1)  # compile outside the timing
    t = time.process_time()
    res = evaluate(morph, gaits, nthread=1)
    return (time.process_time() - t) / len(gaits), np.asarray(res.fitness), np.asarray(res.upright)


def spearman(a: np.ndarray, b: np.ndarray) -> float:
    ra, rb = np.argsort(np.argsort(a)), np.argsort(np.argsort(b))
    return float(np.corrcoef(ra, rb)[0, 1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gaits", type=int, default=24)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--triangles", type=int, default=2000)
    args = ap.parse_args()
    from gaitbot.twin.morphology import load_model
    from gaitbot.twin.stability import random_gait_angles

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        src = meshed_pupper(tmp, args.triangles)
        bodies = {}
        for mode in ("mesh", "primitives"):
            bodies[mode], lines = import_body(src, tmp / mode, mode)
            print(f"--collision {mode}: " + "; ".join(x for x in lines if "collision" in x or "step" in x), flush=True)
        morph = load_model(bodies["mesh"])
        gaits = random_gait_angles(morph.levels_deg(8), args.gaits, seed=0)
        cost = {m: [] for m in bodies}
        for _ in range(args.repeats):
            for mode, body in bodies.items():
                c, dist, up = play(body, gaits)
                cost[mode].append(c)
                if mode == "mesh":
                    d_mesh, up_mesh = dist, up
                else:
                    d_prim, up_prim = dist, up
        med = {m: statistics.median(v) for m, v in cost.items()}
        print(f"CPU per 20 s simulation, one thread: mesh {med['mesh'] * 1000:.0f} ms, primitives "
              f"{med['primitives'] * 1000:.0f} ms, ratio {med['primitives'] / med['mesh']:.2f}× "
              f"(median of {args.repeats}; runs {[round(x * 1000) for x in cost['mesh']]} / "
              f"{[round(x * 1000) for x in cost['primitives']]} ms)")
        diff = np.abs(d_prim - d_mesh)
        rel = diff / np.maximum(np.abs(d_mesh), 1e-9)
        print(f"behaviour over {args.gaits} random gaits: distance moved by a median {np.median(diff):.3f} m "
              f"({np.median(rel):.0%} of the mesh body's), rank correlation {spearman(d_mesh, d_prim):.2f}, "
              f"upright differs on {int(np.sum(up_mesh != up_prim))} of {args.gaits}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
