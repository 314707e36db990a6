"""``gaitbot models``: list the built-in bodies (or describe one / a .toml file)."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("models", help="list the built-in models (bodies) and their joints",
                       description="List the built-in models, or describe one model or .toml body file.")
    p.add_argument("model", nargs="?", help="a built-in name, a .toml body file or a robot file (its body) to describe")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from gaitbot.robot import model_given
    from gaitbot.twin.morphology import is_imported, list_models, load_model

    if args.model is None:
        for name in list_models():
            m = load_model(name)
            print(f"{name:10s} {len(m.legs)} legs, {m.n_joints} joints, {m.mass_kg:.3f} kg, "
                  f"servo {m.servo}: {m.description}")
        return 0
    m = load_model(model_given(args.model))
    print(f"{m.name}: {m.description}")
    print(f"  servo {m.servo}, total mass {m.mass_kg:.3f} kg, standing torso height {m.stand_height_m:.3f} m")
    if is_imported(m):  # gaitbot import-robot's body: links, not box legs
        print(f"  imported body {m.mjcf_path}, torso {m.torso!r}, {m.n_bodies} links")
        for j in m.joints:
            print(f"  joint {j.name}: range {j.limit_deg[0]:g}°..{j.limit_deg[1]:g}° about the reference pose, "
                  f"gait grid {j.grid_deg[0]:g}°..{j.grid_deg[1]:g}°")
        return 0
    t = m.torso.size_m
    print(f"  torso {t[0]:.3f} x {t[1]:.3f} x {t[2]:.3f} m, {m.torso.mass_kg:.3f} kg")
    for leg in m.legs:
        a = leg.attach_m
        segs = ", ".join(f"{s.name} {s.size_m[2]:.3f} m {s.mass_kg:.3f} kg" for s in leg.segments)
        print(f"  leg {leg.name} at ({a[0]:+.3f}, {a[1]:+.3f}, {a[2]:+.3f}) m: {segs}")
    print(f"  joints (gait column order): {', '.join(m.joint_names)}")
    return 0
