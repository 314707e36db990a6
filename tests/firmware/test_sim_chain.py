"""The whole chain against the real firmware ELF in simavr:

`gaitbot upload` over gaitsim's pty -> EEPROM image -> a reboot (a new gaitsim process on the
same image) -> playback on the servo bus -> the bytes decoded by the Python servo emulator, and
compared with what the official SDK sends for the same sync writes.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from gaitbot.board import Board, BoardError, table_from_calibration
from gaitbot.cli import main as gaitbot_main
from gaitbot.gait import Gait
from gaitbot.robot import load_robot_and_calibration

ROOT = Path(__file__).resolve().parents[2]
ROBOT = ROOT / "calibration" / "thesis-1-xl430.robot.toml"
CHAINS = [  # robot file, servo model, protocol family, table protocol, torque register
    ("thesis-1-xl430", "xl430-w250", "dynamixel2", 2, 64),
    ("thesis-1-sts3215", "sts3215", "feetech", 3, 40),
]


def _gait(cal, seed: int) -> Gait:
    rng = np.random.default_rng(seed)
    r = cal.robot
    genome = "".join(rng.choice(["0", "1"], size=3 * 8 * len(r.joint_names)))
    return Gait.from_genome(genome, model=r.model, joints=r.joint_names)


def _bus_packets(log: Path, protocol: int) -> list[tuple[int, bytes]]:
    """gaitsim's --bus-log as (first-byte cycle, packet), split by the protocol's framing."""
    rows = [tuple(int(x) for x in line.split()) for line in log.read_text().splitlines() if line.strip()]
    assert all(d == 1 for _, _, d in rows), "a bus byte went out with the direction pin low"
    data = bytes(b for _, b, _ in rows)
    out, i = [], 0
    while i < len(data):
        if protocol == 2:
            assert data[i:i + 4] == b"\xff\xff\xfd\x00", f"byte {i} starts no Dynamixel 2.0 packet"
            n = 7 + int.from_bytes(data[i + 5:i + 7], "little")
        else:
            assert data[i:i + 2] == b"\xff\xff", f"byte {i} starts no Protocol 1.0 packet"
            n = 4 + data[i + 3]
        out.append((rows[i][0], data[i:i + n]))
        i += n
    return out


def _log_bytes(log: Path) -> bytes:
    """The bus bytes of gaitsim's --bus-log so far (whole lines only: it is still being written)."""
    lines = log.read_text().split("\n")[:-1] if log.exists() else []
    return bytes(int(line.split()[1]) for line in lines if line.strip())


def _instruction_at(protocol: int) -> int:
    """Index of the instruction byte in a packet of the protocol."""
    return 7 if protocol == 2 else 4


@pytest.mark.parametrize("robot_name, model, family, protocol, torque_reg", CHAINS, ids=[c[0] for c in CHAINS])
def test_upload_reboot_playback_through_the_emulator(tmp_path, sim_board, vectors_module, capsys, robot_name,
                                                     model, family, protocol, torque_reg):
    from gaitbot.servo.emulator import EmulatedServo, Emulator

    robot_path = ROOT / "calibration" / f"{robot_name}.robot.toml"
    cal = load_robot_and_calibration(robot_path)
    gait = _gait(cal, seed=7)
    gait_path = gait.save(tmp_path / "walk.json")
    table = table_from_calibration(gait, cal, ramp_ms=0)  # the pty emulator's reply time is wall-clock
    eeprom = tmp_path / "board.eeprom"

    # 1. a new board: nothing stored, says so
    board = sim_board(eeprom)
    assert gaitbot_main(["board", "--port", board.port, "status"]) == 1
    assert "no gait stored" in capsys.readouterr().out
    # 2. the real command uploads, commits and verifies
    assert gaitbot_main(["upload", str(gait_path), "--port", board.port, "--robot", str(robot_path), "--no-twin-check",
                         "--ramp-ms", "0"]) == 0
    out = capsys.readouterr().out
    assert "committed:" in out and "8 joints × 8 poses of 333 ms" in out
    assert board.stop() == 0
    assert eeprom.stat().st_size == 4096

    # 3. power on again, bus wired to the emulated servos
    got: dict[int, list[int]] = {sid: [] for sid in table.servo_ids}
    servos = [EmulatedServo(sid, model, motion=None) for sid in table.servo_ids]
    for s in servos:
        s.listeners.append(lambda servo, reg, value: got[servo.servo_id].append(value)
                           if reg.value == "goal_position" else None)
    emu = Emulator(family, servos, baud=table.baud)
    log = tmp_path / "bus.log"
    try:
        pty = emu.start_pty()
        board = sim_board(eeprom, "--bus-tty", pty, "--bus-log", str(log), "--ms", "2500")
        assert board.wait(timeout_s=30) == 0
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline and min(len(v) for v in got.values()) < 8:
            time.sleep(0.05)
    finally:
        emu.stop()

    # torque on first, then every pose byte-identical to the SDK's sync write, on schedule; between
    # them the fault watch's reads (instruction 02), one servo at a time
    packets = _bus_packets(log, protocol)
    reads = [pkt for _, pkt in packets if pkt[_instruction_at(protocol)] == 0x02]
    assert reads, "the fault watch read no servo"
    packets = [(c, pkt) for c, pkt in packets if pkt[_instruction_at(protocol)] != 0x02]
    torque, _ = vectors_module.expected_packet(protocol, torque_reg, 1, table.servo_ids, [1] * 8)
    assert packets[0][1] == torque
    packets = packets[1:]
    assert len(packets) == 8  # pose 0 a few ms after boot, then every 333 ms of a 2500 ms run
    for k, (cycle, pkt) in enumerate(packets):
        want, _ = vectors_module.expected_packet(protocol, table.goal_address, table.goal_size, table.servo_ids,
                                                 table.ticks[k % 8], big_endian=table.big_endian)
        assert pkt == want, f"packet {k}"
        err_us = (cycle - packets[0][0] - k * 333 * 16_000) / 16
        assert abs(err_us) <= 1000, f"pose switch {k} is {err_us:.0f} us off schedule"
    # and the emulated servos took every goal, pose after pose
    for j, (sid, servo) in enumerate(zip(table.servo_ids, servos)):
        assert got[sid] == [table.ticks[k % 8][j] for k in range(8)], f"servo {sid}"
        assert servo.torque_enabled


def test_board_commands_and_a_refused_table(tmp_path, sim_board):
    cal = load_robot_and_calibration(ROBOT)
    eeprom = tmp_path / "board.eeprom"
    board = sim_board(eeprom)
    # no servos on this board's bus: without watch=False the fault watch would stop it (silent servos)
    table = table_from_calibration(_gait(cal, seed=1), cal, watch=False)
    with Board(board.port, timeout_s=1.0) as b:
        hello = b.hello()
        assert (hello.board, hello.max_joints, hello.max_poses, hello.max_table_bytes) == ("mega2560", 12, 8, 479)
        with pytest.raises(BoardError, match="no valid gait stored"):
            b.play()
        status = b.upload(table)
        assert status.stored == "ok" and status.state == "idle"
        b.play()
        time.sleep(0.5)
        s = b.status()
        assert s.state == "playing" and s.packets_sent >= 1
        # a table the board refuses (the host checks are bypassed): the stored gait stays
        raw = bytearray(table.to_bytes())
        raw[12:16] = (1234).to_bytes(4, "little")  # a baud rate the board does not make
        b.transact(0x02, len(raw).to_bytes(2, "little"))
        for off in range(0, len(raw), 48):
            b.transact(0x03, off.to_bytes(2, "little") + bytes(raw[off:off + 48]))
        from gaitbot.servo.emulator.packets import crc16
        with pytest.raises(BoardError, match="baud rate not supported"):
            b.transact(0x04, crc16(bytes(raw)).to_bytes(2, "little"))
        s = b.status()
        assert s.stored == "ok" and s.gait_crc == crc16(table.to_bytes()) and s.state == "playing"
        b.stop()
        assert b.status().state == "idle"
    assert gaitbot_main(["board", "--port", board.port, "play"]) == 0


@pytest.mark.parametrize("fault, words", [("hw_error", "reported a hardware error"),
                                          ("silent", "stopped answering"), ("stall", "stalled")])
def test_a_servo_fault_stops_the_board_with_its_reason(tmp_path, sim_board, vectors_module, capsys, fault, words):
    """The emulated servos are told to fail; the board sends the stand pose, then torque off, and
    `gaitbot board status` says which servo and why."""
    from gaitbot.servo.emulator import EmulatedServo, Emulator

    cal = load_robot_and_calibration(ROBOT)
    gait_path = _gait(cal, seed=3).save(tmp_path / "walk.json")
    eeprom = tmp_path / "board.eeprom"
    board = sim_board(eeprom)
    assert gaitbot_main(["upload", str(gait_path), "--port", board.port, "--robot", str(ROBOT), "--no-twin-check", "--ramp-ms", "0"]) == 0
    assert board.stop() == 0
    ids = cal.robot.servo_ids
    servos = [EmulatedServo(sid, "xl430-w250", motion=None) for sid in ids]
    bad = servos[2]
    if fault == "hw_error":
        bad.inject_error("overload")
    elif fault == "silent":
        bad.set_absent()
    else:
        bad.set_present(position_tick=0, load=950)  # far from every goal, at 95 % load
    emu = Emulator("dynamixel2", servos, baud=1_000_000)
    log = tmp_path / "bus.log"
    neutral = cal.neutral_ticks()
    stand, _ = vectors_module.expected_packet(2, 116, 4, ids, [neutral[sid] for sid in ids])
    off, _ = vectors_module.expected_packet(2, 64, 1, ids, [0] * len(ids))
    try:
        board = sim_board(eeprom, "--bus-tty", emu.start_pty(), "--bus-log", str(log))
        deadline = time.monotonic() + 20
        with Board(board.port, timeout_s=1.0) as b:
            while time.monotonic() < deadline and b.status().fault == "none":
                time.sleep(0.2)
        while time.monotonic() < deadline and off not in _log_bytes(log):
            time.sleep(0.2)  # the torque off follows the stand pose a second later
        capsys.readouterr()
        assert gaitbot_main(["board", "--port", board.port, "status"]) == 0
        out = capsys.readouterr().out
    finally:
        board.stop()
        emu.stop()
    assert f"stopped by the fault watch: servo {bad.servo_id} {words}" in out, out
    assert out.split(": ", 1)[1].startswith("idle")
    writes = [pkt for _, pkt in _bus_packets(log, 2) if pkt[7] == 0x83]
    assert writes[-2:] == [stand, off]
    assert not any(s.torque_enabled for s in servos)


@pytest.mark.parametrize("robot_name, model, family, protocol, torque_reg", CHAINS, ids=[c[0] for c in CHAINS])
def test_upload_sets_the_servos_own_limits_and_gains_through_the_board(tmp_path, sim_board, capsys, robot_name,
                                                                        model, family, protocol, torque_reg):
    """As deploy's preflight does (issue 26): the servos' own position limits become the
    calibration's soft limits and their P gain the robot file's, sent by the board."""
    from gaitbot.servo.catalog import Reg
    from gaitbot.servo.emulator import EmulatedServo, Emulator

    robot_path = ROOT / "calibration" / f"{robot_name}.robot.toml"
    cal = load_robot_and_calibration(robot_path)
    gait_path = _gait(cal, seed=7).save(tmp_path / "walk.json")
    servos = [EmulatedServo(sid, model, motion=None) for sid in cal.robot.servo_ids]
    emu = Emulator(family, servos, baud=cal.robot.baud)
    try:
        board = sim_board(tmp_path / "board.eeprom", "--bus-tty", emu.start_pty())
        assert gaitbot_main(["upload", str(gait_path), "--port", board.port, "--robot", str(robot_path),
                             "--no-twin-check", "--ramp-ms", "0"]) == 0
        assert "written through the board" in capsys.readouterr().out
        time.sleep(0.5)
    finally:
        emu.stop()
    for jc, s, js in zip(cal.joints, servos, cal.robot.joints):
        assert (s.get(Reg.MIN_POSITION_LIMIT), s.get(Reg.MAX_POSITION_LIMIT)) == (jc.min_tick, jc.max_tick)
        assert s.get(Reg.POSITION_P_GAIN) == round(js.kp if js.kp is not None else js.servo_model.default_kp)
        assert s.get(Reg.TORQUE_ENABLE) == 0
