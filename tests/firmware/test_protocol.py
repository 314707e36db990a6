"""One source for the firmware protocol (firmware/protocol.toml) and one servo-id range per protocol."""

from __future__ import annotations

from pathlib import Path

import pytest

from gaitbot import board_protocol
from gaitbot.board import GaitTable, TableError
from gaitbot.robot import RobotError, load_robot
from gaitbot.servo.bus import open_bus
from gaitbot.servo.catalog import Protocol, max_servo_id
from gaitbot.servo.emulator import EmulatedServo, Emulator

ROOT = Path(__file__).resolve().parents[2]
ROBOTS = ["thesis-1-xl430", "thesis-1-ax12a", "thesis-1-sts3215"]


@pytest.fixture
def gen(protocol_module):
    return protocol_module


def test_generated_files_equal_a_fresh_generation(gen):
    for path, text in gen.outputs().items():
        assert path.read_text(encoding="utf-8") == text, f"{path} is stale: run python3 firmware/gen_protocol.py"
        assert "do not edit" in text.splitlines()[0]


def test_the_c_header_and_the_python_names_agree(gen):
    """Read the C header as the compiler would see its defines; each one the host uses has the same value."""
    defines = {}
    for line in (ROOT / "firmware" / "core" / "protocol_gen.h").read_text().splitlines():
        parts = line.split()
        if len(parts) >= 3 and parts[0] == "#define" and parts[2][0].isdigit():
            defines[parts[1]] = int(parts[2].rstrip("ul"), 0)
    for name in ("LINK_START", "LINK_MAX_PAYLOAD", "LINK_CHUNK_MAX", "LINK_NAK", "GT_MAX_BYTES", "GT_FORMAT",
                 "GT_NO_REGISTER", "GT_FEETECH_GOAL_MAX", "APP_STATUS_BYTES"):
        py = getattr(board_protocol, name if name != "APP_STATUS_BYTES" else "STATUS_BYTES")
        assert defines[name] == py, name
    assert [defines[f"ST_{n.upper()}"] for n, _, _ in board_protocol.STATUS_FIELDS] == \
        [at for _, at, _ in board_protocol.STATUS_FIELDS]


def test_every_code_has_words_for_the_host():
    assert set(board_protocol.REASON_TEXT) == set(board_protocol.Reason) - {board_protocol.Reason.OK}
    assert set(board_protocol.TABLE_ERRORS) == {int(e) for e in board_protocol.TableErr}
    assert "torque" in board_protocol.TABLE_ERRORS[board_protocol.TableErr.GOAL]  # what GT_ERR_GOAL means


def test_a_changed_source_changes_every_output(gen, tmp_path):
    src = (ROOT / "firmware" / "protocol.toml").read_text(encoding="utf-8")
    path = tmp_path / "protocol.toml"
    path.write_text(src.replace("chunk_max = 48", "chunk_max = 40"), encoding="utf-8")
    out = gen.outputs(gen.load(path))
    assert "#define LINK_CHUNK_MAX 40" in out[gen.C_OUT] and "LINK_CHUNK_MAX = 40" in out[gen.PY_OUT]


def _robot_with_top_id(tmp_path, name: str, bump: int = 0):
    """The example robot file with its last servo's id moved to the protocol's highest id (+ bump)."""
    src = (ROOT / "calibration" / f"{name}.robot.toml").read_text(encoding="utf-8")
    family = next(p for p in Protocol if f'protocol = "{p.value}"' in src)
    top = max_servo_id(family) + bump
    path = tmp_path / f"{name}.robot.toml"
    path.write_text(src.replace("id = 8,", f"id = {top},"), encoding="utf-8")
    return path, family, top


@pytest.mark.parametrize("name", ROBOTS)
def test_a_valid_robot_file_opens_its_bus_and_its_board_table(tmp_path, name):
    path, family, top = _robot_with_top_id(tmp_path, name)
    robot = load_robot(path)
    assert top in robot.servo_ids
    emu = Emulator(family, [EmulatedServo(sid, model) for sid, model in robot.servos.items()])
    with open_bus(protocol=robot.protocol, baud=robot.baud, servos=robot.servos,
                  port_handler=emu.memory_port(), latency_ms=1.0) as bus:
        assert bus.ping(top) > 0
    proto = next(p for p, f in board_protocol.PROTOCOL_FAMILY.items() if f == family.value)
    GaitTable(protocol=proto, goal_address=30 if proto != 2 else 116, goal_size=2 if proto != 2 else 4,
              baud=1_000_000, pose_ms=333, servo_ids=robot.servo_ids, ticks=((0,) * len(robot.servo_ids),))


@pytest.mark.parametrize("name", ROBOTS)
def test_an_id_past_the_protocol_range_is_refused_by_the_robot_file(tmp_path, name):
    path, _, top = _robot_with_top_id(tmp_path, name, bump=1)
    with pytest.raises(RobotError, match=f"{top} is off the bus's id range 0..{top - 1}"):
        load_robot(path)


def test_the_ranges_are_the_protocol_files():
    assert {p.value: max_servo_id(p) for p in Protocol} == {"dynamixel1": 253, "dynamixel2": 252, "feetech": 253}
    with pytest.raises(TableError) as e:
        GaitTable(protocol=2, goal_address=116, goal_size=4, baud=1_000_000, pose_ms=333, servo_ids=(253,),
                  ticks=((0,),))
    assert e.value.code == board_protocol.TableErr.ID
