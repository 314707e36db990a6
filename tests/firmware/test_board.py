"""Host side of the link, without a board: table checks, frame reading, error messages."""

from __future__ import annotations

import pytest

from gaitbot.board import Board, BoardError, FaultWatch, FrameReader, GaitTable, Status, encode_frame
from gaitbot.board_protocol import GT_MAX_BYTES, LINK_NAK, Cmd, Reason
from gaitbot.servo.emulator.packets import crc16


def _table(**kw):
    base = dict(protocol=2, goal_address=116, goal_size=4, baud=1_000_000, pose_ms=333,
                servo_ids=(1, 2, 3), ticks=((2048, 2048, 2048), (2100, 2000, 1900)))
    base.update(kw)
    return GaitTable(**base)


def test_crc16_check_value():
    assert crc16(b"123456789") == 0xFEE8


def test_largest_table_fits_the_board():
    t = _table(servo_ids=tuple(range(1, 13)), ticks=tuple(tuple(range(12)) for _ in range(8)))
    assert len(t.to_bytes()) == 416
    watched = _table(servo_ids=tuple(range(1, 13)), ticks=tuple(tuple(range(12)) for _ in range(8)),
                     watch=FaultWatch(address=126, length=10, position_offset=6, stand=(2048,) * 12))
    assert len(watched.to_bytes()) == GT_MAX_BYTES == 479
    assert GaitTable.from_bytes(watched.to_bytes()) == watched


@pytest.mark.parametrize("kw, words", [
    (dict(protocol=9), "protocol"),
    (dict(servo_ids=tuple(range(13)), ticks=((0,) * 13,)), "1..12"),
    (dict(ticks=((1, 2, 3),) * 9), "1..8"),
    (dict(ticks=((1, 2),)), r"ticks\[0\]: 2 goals"),
    (dict(baud=123456), "baud"),
    (dict(pose_ms=5), "pose_ms"),
    (dict(servo_ids=(1, 1, 2)), "twice"),
    (dict(servo_ids=(1, 2, 253)), r"servo_ids\[2\]"),
    (dict(protocol=3, goal_address=42, goal_size=2, ticks=((0, 0, 40000),)), r"ticks\[0\]\[2\]"),
    (dict(protocol=1, goal_address=30, goal_size=4), "goal register"),
    (dict(big_endian=True), "big_endian"),
    (dict(protocol=1, goal_address=30, goal_size=2, torque_address=300), "torque_address"),
    (dict(baud=9600, servo_ids=tuple(range(1, 13)), ticks=((0,) * 12,), pose_ms=60), "too short"),
])
def test_bad_tables_name_the_field(kw, words):
    with pytest.raises(BoardError, match=words):
        _table(**kw)


def test_frame_reader_resyncs_after_damage():
    good = encode_frame(5, Cmd.STATUS | 0x80, b"\x00abc")
    damaged = bytearray(encode_frame(4, Cmd.PLAY | 0x80, b"\x00"))
    damaged[-1] ^= 1
    reader = FrameReader()
    frames = reader.feed(bytes(damaged) + b"\xa5\xff" + good[:5])
    assert frames == []
    frames = reader.feed(good[5:])
    assert [(f.seq, f.payload) for f in frames] == [(5, b"\x00abc")]
    assert reader.dropped == 2


class _SilentPort:
    """A serial port with nothing on the other end (an unflashed board)."""

    name = "silent"

    def write(self, data):
        return len(data)

    def read(self, n):
        return b""

    def close(self):
        pass


class _NakPort(_SilentPort):
    """A port on which every frame is answered with a NAK for a bad CRC (a noisy cable)."""

    name = "noisy"

    def __init__(self):
        self.out = b""

    def write(self, data):
        self.out += encode_frame(0, LINK_NAK, bytes([Reason.BAD_CRC]))
        return len(data)

    def read(self, n):
        out, self.out = self.out, b""
        return out


def test_no_answer_is_a_one_line_error():
    with pytest.raises(BoardError, match="no answer to hello") as e:
        Board(_SilentPort(), timeout_s=0.05, retries=1).hello()
    assert "\n" not in str(e.value)


def test_repeated_nak_is_reported_with_the_reason():
    with pytest.raises(BoardError, match="refused 2 times: a frame arrived damaged"):
        Board(_NakPort(), timeout_s=0.05, retries=1).hello()


@pytest.mark.parametrize("kw, words", [
    (dict(length=17), "length 17"),
    (dict(position_offset=8), "past the 10-byte read"),
    (dict(load_offset=9), "load at 9"),
    (dict(silent_max=0), "at least 1"),
    (dict(stand=(2048, 2048)), r"watch.stand: 2 ticks"),
])
def test_bad_watch_blocks_name_the_field(kw, words):
    base = dict(address=126, length=10, position_offset=6, load_offset=0, stand=(2048, 2048, 2048))
    base.update(kw)
    with pytest.raises(BoardError, match=words):
        _table(watch=FaultWatch(**base))


def test_status_names_the_fault_and_the_servo():
    raw = bytearray(31)
    raw[0], raw[1], raw[29], raw[30] = 0, 1, 2, 7
    s = Status.parse(bytes(raw))
    assert (s.fault, s.fault_id) == ("stall", 7)
    assert "stopped by the fault watch: servo 7 stalled" in s.describe()
    assert Status.parse(bytes(raw[:29])).fault == "none"  # an older firmware: no fault fields


def test_status_describes_an_empty_board():
    raw = bytes([0, 0]) + bytes(27)
    s = Status.parse(raw)
    assert s.stored == "none" and s.state == "idle"
    assert "no gait stored" in s.describe()
    with pytest.raises(BoardError, match="too short"):
        Status.parse(raw[:10])


def test_upload_dry_run_needs_no_port(tmp_path, capsys):
    import numpy as np

    from gaitbot.cli import main
    from gaitbot.gait import Gait

    joints = ("fl_hip", "fl_knee", "fr_hip", "fr_knee", "rl_hip", "rl_knee", "rr_hip", "rr_knee")
    gait = Gait(model="thesis-1", joints=joints, angles_deg=np.full((8, 8), 170.0)).save(tmp_path / "g.json")
    robot = "calibration/thesis-1-xl430.robot.toml"
    assert main(["upload", str(gait), "--robot", robot, "--dry-run"]) == 0
    assert "pose 0:" in capsys.readouterr().out
    assert main(["upload", str(gait), "--robot", robot]) == 2
    err = capsys.readouterr().err
    assert "--port: missing" in err and err.count("\n") == 1
