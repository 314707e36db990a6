"""No single frame stops the emulator (issue 25): every write of every register of every catalog
servo with extreme values, and seeded random, truncated and corrupted frames (checksum-valid
ones with random instructions among them); after each, the next valid ping is answered and no
instruction raised inside the emulator (``stats["internal_errors"]`` stays 0)."""

from __future__ import annotations

import random

import pytest

from gaitbot.servo.catalog import SERVOS, Protocol
from gaitbot.servo.emulator import EmulatedServo, Emulator, packets

SEED = 25  # fixed: the same frames every run


def _build(protocol: Protocol):
    return packets.p2_packet if protocol is Protocol.DXL2 else packets.p1_packet


def _answers_ping(emu: Emulator, servo: EmulatedServo) -> bool:
    emu.reset_partial()  # the line was idle: a servo drops a frame cut short
    sid = servo.servo_id
    replies = emu.receive(_build(emu.protocol)(sid, 0x01))
    if not replies:
        return False
    reply = replies[0][1]
    return reply[4 if emu.protocol is Protocol.DXL2 else 2] == sid


def _extremes(size: int) -> list[bytes]:
    top = (1 << (8 * size)) - 1
    values = {0, 1, top, top >> 1, (top >> 1) + 1, top - 1, 0x7F, 0x80}
    return [(v & top).to_bytes(size, "little") for v in sorted(values)]


@pytest.mark.parametrize("model", list(SERVOS))
def test_every_write_of_every_register_with_extreme_values(model):
    m = SERVOS[model]
    p2 = m.protocol is Protocol.DXL2
    build = _build(m.protocol)
    fields = m.control_table or ()
    assert fields, f"{model} has no control table to fuzz"
    for torque_on in (False, True):
        for f in fields:
            emu = Emulator(m.protocol, [EmulatedServo(1, model)])
            servo = emu.servos[1]
            servo.set("torque_enable", int(torque_on))
            for data in _extremes(f.size) + [b"\xff" * (f.size + 3), b"\x00"]:
                addr = f.address.to_bytes(2 if p2 else 1, "little")
                emu.receive(build(servo.servo_id, 0x03, addr + data))
                emu.receive(build(servo.servo_id, 0x04, addr + data))  # reg write, then action
                emu.receive(build(servo.servo_id, 0x05))
                assert _answers_ping(emu, servo), f"{model} {f.name} <- {data.hex()}: no answer after"
            assert emu.stats["internal_errors"] == 0, f"{model} {f.name}"


@pytest.mark.parametrize("protocol", list(Protocol))
def test_random_truncated_and_corrupted_frames(protocol):
    rng = random.Random(SEED)
    model = {Protocol.DXL2: "xl430-w250", Protocol.DXL1: "ax-12a", Protocol.FEETECH: "sts3215"}[protocol]
    emu = Emulator(protocol, [EmulatedServo(i, model) for i in (1, 2)])
    build = _build(protocol)
    known = [0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x08, 0x10, 0x82, 0x83, 0x8A, 0x92, 0x93, 0x9A]
    for k in range(1500):
        sid = rng.choice([1, 2, 0xFE, rng.randrange(256)])
        inst = rng.choice(known + [rng.randrange(256)])
        params = bytes(rng.randrange(256) for _ in range(rng.choice([0, 1, 2, 3, 4, 5, 9, 17, 40])))
        frame = build(sid, inst, params) if (protocol is Protocol.DXL2 or len(params) < 250) else b""
        kind = k % 4
        if kind == 1:  # truncated
            frame = frame[:rng.randrange(len(frame))]
        elif kind == 2:  # corrupted
            frame = bytearray(frame)
            frame[rng.randrange(len(frame))] ^= rng.randrange(1, 256)
            frame = bytes(frame)
        elif kind == 3:  # random bytes
            frame = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 40)))
        emu.receive(frame)
        for s in list(emu.units):  # a frame may have renamed, silenced or reset a servo: reach it anyway
            if s.servo_id in (0xFD, 0xFE):
                pytest.fail(f"frame {frame.hex()} gave a servo the id {s.servo_id}")
        target = emu.units[0]
        target.set("status_return_level", target.model.status_levels[1])
        target.absent = False
        assert _answers_ping(emu, target), f"no answer to a ping after {frame.hex()}"
    assert emu.stats["internal_errors"] == 0


def test_the_issues_two_killing_writes_get_the_servos_own_error_reply():
    """Issue 25's frames, byte for byte: XL430 Homing Offset 0x7FFFFFFF; STS Ofs 0x9000."""
    emu = Emulator("dynamixel2", [EmulatedServo(1, "xl430-w250")])
    reply = emu.receive(bytes.fromhex("fffffd0001090003140 0ffffff7fad0a".replace(" ", "")))[0][1]
    assert reply[7:9] == b"\x55\x04"  # status, data range error
    assert emu.servos[1].get("homing_offset") == 0
    assert _answers_ping(emu, emu.servos[1])
    emu = Emulator("feetech", [EmulatedServo(1, "sts3215")])
    reply = emu.receive(bytes.fromhex("ffff0105031f009047"))[0][1]
    assert reply[:5] == b"\xff\xff\x01\x02\x00"  # answered (Feetech flags no range error)
    assert emu.servos[1].get("homing_offset") == 0  # and not applied
    assert _answers_ping(emu, emu.servos[1])
