"""The floor table of docs/DEVELOPING.md is true: no import runs up a floor (issue 18)."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TABLE_ROW = re.compile(r"^\|\s*(\d)\s*\|(.*?)\|")


def floors() -> dict[str, int]:
    """Module prefix (``gaitbot.twin``) → floor, from docs/DEVELOPING.md's table."""
    out = {}
    for line in (ROOT / "docs" / "DEVELOPING.md").read_text(encoding="utf-8").splitlines():
        m = TABLE_ROW.match(line)
        if not m:
            continue
        for place in re.findall(r"`(gaitbot/[^`]*)`", m.group(2)):
            out[place.rstrip("/").removesuffix(".py").replace("/", ".")] = int(m.group(1))
    return out


FLOORS = floors()


def floor_of(module: str) -> tuple[str, int] | None:
    hits = [(p, f) for p, f in FLOORS.items() if module == p or module.startswith(p + ".")]
    return max(hits, key=lambda h: len(h[0])) if hits else None


def modules() -> list[tuple[str, Path]]:
    out = []
    for path in sorted((ROOT / "gaitbot").rglob("*.py")):
        name = ".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
        if name in ("gaitbot", "gaitbot.__main__"):
            continue  # the package's front door and ``python -m gaitbot``: the top
        out.append((name, path))
    return out


def imports(path: Path) -> list[tuple[int, str]]:
    """(line, module) of every gaitbot import in the file, inside functions too."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.append((node.lineno, node.module))
        elif isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
    return [(n, m) for n, m in found if m == "gaitbot" or m.startswith("gaitbot.")]


def test_the_table_names_real_places():
    assert len(FLOORS) >= 10
    for place in FLOORS:
        p = ROOT / place.replace(".", "/")
        assert p.is_dir() or p.with_suffix(".py").is_file(), place


@pytest.mark.parametrize("name,path", modules(), ids=[m for m, _ in modules()])
def test_no_import_runs_up_the_floor_table(name, path):
    mine = floor_of(name)
    assert mine is not None, f"{name} is in no row of docs/DEVELOPING.md's floor table: add it"
    up = [f"{path.relative_to(ROOT)}:{line} imports {mod} (floor {floor_of(mod)[1]} > {mine[1]})"
          for line, mod in imports(path) if floor_of(mod) and floor_of(mod)[1] > mine[1]]
    assert not up, "; ".join(up)


def test_the_hardware_side_loads_without_mujoco_or_matplotlib():
    code = ("import sys; import gaitbot.robot, gaitbot.servo.bus, gaitbot.servo.emulator, gaitbot.deploy, "
            "gaitbot.deploy.player, gaitbot.deploy.stop, gaitbot.deploy.calibrate, gaitbot.board.client, "
            "gaitbot.board.table, gaitbot.deploy.session, gaitbot.deploy.telemetry, gaitbot.cli.deploy; "
            "bad = [m for m in ('mujoco', 'matplotlib', 'rerun') if m in sys.modules]; print(bad); "
            "sys.exit(bool(bad))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stdout + proc.stderr


@pytest.mark.parametrize("robot_file", ["calibration/thesis-1-ax12a.robot.toml",
                                        "calibration/pupper12/pupper12.robot.toml"])
def test_loading_a_robot_file_and_its_calibration_loads_no_mujoco(robot_file):
    # the real path, not the module list: a robot file names its body (a thesis model or an
    # imported body), so loading it reads gaitbot.twin.morphology, which must not pull in the twin
    code = ("import sys; from gaitbot.robot import load_robot_and_calibration; "
            f"cal = load_robot_and_calibration({robot_file!r}); "
            "assert cal.goal_ticks([180.0] * len(cal.robot.joint_names)); "
            "bad = [m for m in ('mujoco', 'matplotlib') if m in sys.modules]; print(bad); sys.exit(bool(bad))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stdout + proc.stderr


# Pairs of modules that still import each other, each another change's to untangle (issue 28 item 3):
# delete a pair when its change lands; a pair listed here that no longer imports both ways fails below.
STILL_CIRCULAR: set[tuple[str, str]] = set()  # empty since twin.parts (body_build ↔ build, the last)


def _import_graph() -> dict[str, set[str]]:
    """Module → the gaitbot modules it imports (``from a import b`` counts as ``a.b`` where b is a module)."""
    names = {name for name, _ in modules()}
    graph = {}
    for name, path in modules():
        targets = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                subs = {f"{node.module}.{a.name}" for a in node.names} & names
                targets |= subs or {node.module}
            elif isinstance(node, ast.Import):
                targets |= {a.name for a in node.names}
        graph[name] = {t for t in targets if t in names and t != name}
    return graph


def test_no_two_modules_import_each_other():
    graph = _import_graph()
    pairs = {tuple(sorted((a, b))) for a, out in graph.items() for b in out if a in graph.get(b, ())}
    assert pairs - STILL_CIRCULAR == set(), f"modules importing each other: {sorted(pairs - STILL_CIRCULAR)}"
    assert STILL_CIRCULAR - pairs == set(), f"no longer circular, delete from STILL_CIRCULAR: {STILL_CIRCULAR - pairs}"
