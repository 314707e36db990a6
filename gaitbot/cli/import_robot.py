"""``gaitbot import-robot BODY --servo SERVO --out DIR``: a user's MJCF/URDF as a gaitbot robot."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "import-robot", help="import an MJCF or URDF body: a robot file, a calibration and a cleaned body",
        description="Read a robot described as MJCF (.xml) or URDF (.urdf), clean it for the twin "
                    "(meshes resolved and copied, the body's floor, lights and actuators replaced, "
                    "impossible inertias recomputed, self-collision on) and write into DIR: "
                    "NAME.body.xml (+ NAME.meshes/), NAME.body.toml (the gait joints and their grid), "
                    "NAME.robot.toml (servo ids 1..n, SERVO for every joint) and NAME.calibration.toml "
                    "(neutral mid-range, direction +1, soft limits the joint's range ∩ the servo's). "
                    "Prints what it found and what it changed, one line each.")
    p.add_argument("body", metavar="BODY", help="the robot's .xml (MJCF) or .urdf file")
    p.add_argument("--servo", required=True, metavar="SERVO",
                   help="catalog servo of every joint (edit the robot file per joint afterwards)")
    p.add_argument("--out", required=True, metavar="DIR", help="folder to write the robot's files into")
    p.add_argument("--name", metavar="NAME", help="the robot's name (default: the body file's stem)")
    p.add_argument("--stand", action="append", default=[], metavar="JOINT=DEG",
                   help="the stand pose, where the file's reference pose (qpos 0) does not stand: JOINT at DEG "
                        "degrees from it (repeatable; joint names as printed). The body is re-posed so the "
                        "stand is 180° of every gait grid and the calibration's neutral")
    p.add_argument("--collision", choices=("mesh", "primitives"), default="mesh",
                   help="how collision meshes collide: mesh (MuJoCo's convex hull of each, the default) or "
                        "primitives (a box or capsule fitted to each mesh collides instead, the mesh kept for mass "
                        "and pictures: cheaper contacts; docs/import.md says what it changes)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import math
    import re
    from pathlib import Path

    from gaitbot.errors import GaitbotError
    from gaitbot.files import check_writable
    from gaitbot.robot import starter_robot, write_robot_file
    from gaitbot.servo.servo_file import get_servo
    from gaitbot.twin.importer import plan_import, write_body

    out = check_writable(args.out, "--out", folder=True)
    src = Path(args.body)
    name = args.name or src.name.split(".")[0]
    if not re.match(r"^[A-Za-z][A-Za-z0-9_.-]*$", name):
        raise GaitbotError(f"--name {name!r}: start with a letter and use letters, digits, _ . -")
    servo = get_servo(args.servo)
    stand = {}
    for item in args.stand:
        joint, _, deg = item.partition("=")
        try:
            stand[joint.strip()] = float(deg)
        except ValueError:
            raise GaitbotError(f"--stand {item}: expected JOINT=DEG, e.g. fl_knee=-60") from None
    plan = plan_import(src, name=name, servo=servo, stand_deg=stand, collision=args.collision)  # every problem with the body is found here
    limits = {j: tuple(round(math.degrees(x), 6) for x in plan.limits_rad[j]) for j in plan.joints}
    robot_path = out / f"{name}.robot.toml"
    robot, cal, notes = starter_robot(name, f"{name}.body.toml", plan.joints, servo.ref, limits_deg=limits,
                                      path=robot_path)
    body = write_body(plan, out, name=name, servo=servo, source=src)
    write_robot_file(robot_path, robot)
    cal_path = cal.save(out / f"{name}.calibration.toml")
    for line in plan.found + plan.notes + notes:
        print(line)
    grids = ", ".join(f"{j.name} {j.grid_deg[0]:g}..{j.grid_deg[1]:g}" for j in body.joints)
    print(f"gait grid (degrees, 180 = reference pose): {grids}")
    meshes = out / f"{name}.meshes"
    wrote = [Path(body.mjcf_path).relative_to(out.resolve()), f"{name}.body.toml", robot_path.name, cal_path.name]
    wrote += [f"{meshes.name}/"] if meshes.is_dir() else []
    print(f"wrote in {out}: {', '.join(map(str, wrote))}")
    print(f"next: gaitbot check-model {robot_path}")
    return 0
