#!/usr/bin/env python3
"""Generate firmware/vectors/vectors.json, the test vectors the C and Python suites share.

What the servo SDKs put on the wire is recorded, not re-derived: a ``PortHandler`` whose
``writePort`` keeps the bytes is handed to the real ``dynamixel_sdk`` / ``scservo_sdk``
``GroupSyncWrite``, and the captured packets go into the file. The C unit tests
(firmware/test/test_vectors.c) check the firmware's encoders against them byte for byte;
tests/firmware/test_vectors.py checks the committed file equals a fresh generation. Read
requests come from the SDKs' ``readTx``; the replies to them from gaitbot's servo emulator.

Usage:  .venv/bin/python firmware/vectors/gen_vectors.py [--check]
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any, Sequence

HERE = Path(__file__).resolve().parent
OUT = HERE / "vectors.json"
FORMAT = "gaitbot.firmware-vectors/1"


# --- capturing what the SDKs write ----------------------------------------------------------
def _capture_port(base: type) -> Any:
    """A PortHandler of the SDK's own class whose writes are kept instead of sent."""

    class CapturePort(base):  # type: ignore[misc, valid-type]
        def __init__(self) -> None:
            super().__init__("capture")
            self.written: list[bytes] = []
            self.is_open = True

        def clearPort(self) -> None:  # noqa: N802 - SDK name
            pass

        def writePort(self, packet: Sequence[int]) -> int:  # noqa: N802 - SDK name
            self.written.append(bytes(packet))
            return len(packet)

    return CapturePort()


def _value_bytes(value: int, size: int, *, big_endian: bool, feetech: bool) -> list[int]:
    """The parameter bytes a user hands the SDK's addParam, built with the SDK's own helpers."""
    if feetech:
        import scservo_sdk as scs

        scs.scservo_def.SCS_SETEND(1 if big_endian else 0)
        if size == 1:
            return [value & 0xFF]
        if size == 2:
            return [scs.SCS_LOBYTE(value), scs.SCS_HIBYTE(value)]
        return [scs.SCS_LOBYTE(scs.SCS_LOWORD(value)), scs.SCS_HIBYTE(scs.SCS_LOWORD(value)),
                scs.SCS_LOBYTE(scs.SCS_HIWORD(value)), scs.SCS_HIBYTE(scs.SCS_HIWORD(value))]
    import dynamixel_sdk as dxl

    u = value & 0xFFFFFFFF
    if size == 1:
        return [u & 0xFF]
    if size == 2:
        return [dxl.DXL_LOBYTE(u), dxl.DXL_HIBYTE(u)]
    return [dxl.DXL_LOBYTE(dxl.DXL_LOWORD(u)), dxl.DXL_HIBYTE(dxl.DXL_LOWORD(u)),
            dxl.DXL_LOBYTE(dxl.DXL_HIWORD(u)), dxl.DXL_HIBYTE(dxl.DXL_HIWORD(u))]


def sync_write_packet(protocol: int, address: int, size: int, ids: Sequence[int], values: Sequence[int], *,
                      big_endian: bool = False) -> bytes:
    """The bytes the official SDK writes for one GroupSyncWrite (protocol 1, 2: Dynamixel; 3: Feetech)."""
    feetech = protocol == 3
    if feetech:
        import scservo_sdk as scs

        port = _capture_port(scs.PortHandler)
        handler = scs.PacketHandler(1 if big_endian else 0)
        group = scs.GroupSyncWrite(port, handler, address, size)
    else:
        import dynamixel_sdk as dxl

        port = _capture_port(dxl.PortHandler)
        handler = dxl.PacketHandler(float(protocol))
        group = dxl.GroupSyncWrite(port, handler, address, size)
    for sid, v in zip(ids, values):
        if not group.addParam(int(sid), _value_bytes(int(v), size, big_endian=big_endian, feetech=feetech)):
            raise ValueError(f"SDK refused servo {sid} value {v}")
    result = group.txPacket()
    if result != 0 or len(port.written) != 1:
        raise RuntimeError(f"SDK sync write returned {result} after {len(port.written)} writes")
    if feetech:
        import scservo_sdk as scs

        scs.scservo_def.SCS_SETEND(0)  # the SDK keeps byte order in a module global: leave the default
    return port.written[0]


def stuffed_packet(wire: bytes) -> bytes:
    """A Dynamixel 2.0 packet as the protocol wants it, made with the SDK's own routines.

    dynamixel-sdk 4.1.0's ``txPacket`` calls ``addStuffing`` but drops its result, so a packet
    that needs stuffing (a goal whose bytes run FF FF FD) goes out unstuffed. Here the SDK's
    ``addStuffing`` and ``updateCRC`` are applied to the captured packet and their result kept.
    For a packet that needs no stuffing this returns ``wire`` unchanged.
    """
    import dynamixel_sdk as dxl

    handler = dxl.Protocol2PacketHandler()
    stuffed = handler.addStuffing(list(wire))
    n = len(stuffed)
    crc = handler.updateCRC(0, stuffed, n - 2)
    stuffed[n - 2], stuffed[n - 1] = dxl.DXL_LOBYTE(crc), dxl.DXL_HIBYTE(crc)
    return bytes(stuffed)


def expected_packet(protocol: int, address: int, size: int, ids: Sequence[int], values: Sequence[int], *,
                    big_endian: bool = False) -> tuple[bytes, bytes]:
    """(packet the firmware must send, bytes the SDK wrote); they differ only where stuffing is due."""
    wire = sync_write_packet(protocol, address, size, ids, values, big_endian=big_endian)
    return (stuffed_packet(wire) if protocol == 2 else wire), wire


def read_request(protocol: int, servo_id: int, address: int, size: int) -> bytes:
    """The bytes the official SDK writes for ``readTx`` (a read of one register of one servo)."""
    if protocol == 3:
        import scservo_sdk as scs

        port = _capture_port(scs.PortHandler)
        handler = scs.PacketHandler(0)
    else:
        import dynamixel_sdk as dxl

        port = _capture_port(dxl.PortHandler)
        handler = dxl.PacketHandler(float(protocol))
    result = handler.readTx(port, servo_id, address, size)
    if result != 0 or len(port.written) != 1:
        raise RuntimeError(f"SDK readTx returned {result} after {len(port.written)} writes")
    return port.written[0]


def emulator_reply(model: str, servo_id: int, position_tick: int, request: bytes) -> bytes:
    """What gaitbot's servo emulator (gaitbot.servo.emulator) answers to a read request."""
    sys.path.insert(0, str(HERE.parents[1]))
    from gaitbot.servo.emulator import EmulatedServo, Emulator
    from gaitbot.servo.servo_file import get_servo

    servo = EmulatedServo(servo_id, model, position_tick=position_tick, motion=None)
    emu = Emulator(get_servo(model).protocol, [servo], clock=lambda: 0.0)
    return b"".join(chunk for _, chunk in emu.receive(request))


# Reads of the present position: (name, model, protocol, big_endian, id, address, size, position).
READS = [
    ("xl430", "xl430-w250", 2, False, 3, 132, 4, 2500),
    ("ax12", "ax-12a", 1, False, 7, 36, 2, 700),
    ("sts3215", "sts3215", 3, False, 12, 56, 2, 3000),
    ("scs0009", "scs0009", 3, True, 5, 56, 2, 600),
]


def _read_vectors() -> list[dict[str, Any]]:
    out = []
    for name, model, proto, be, sid, addr, size, pos in READS:
        req = read_request(proto, sid, addr, size)
        out.append({"name": name, "protocol": proto, "big_endian": int(be), "id": sid, "address": addr,
                    "size": size, "request": req.hex(), "position": pos,
                    "reply": emulator_reply(model, sid, pos, req).hex()})
    return out


# --- the vectors ----------------------------------------------------------------------------
# Sync writes: (name, protocol, big_endian, address, size, ids, values). Values chosen to cover
# both byte orders, negative 32-bit goals, the most servos the board drives, and Dynamixel 2.0
# byte stuffing (a goal whose bytes are FF FF FD).
SYNC_WRITES = [
    ("dxl2_xl430_two", 2, False, 116, 4, [1, 2], [2048, 1500]),
    ("dxl2_twelve", 2, False, 116, 4, list(range(1, 13)), [1000 + 211 * k for k in range(12)]),
    ("dxl2_negative", 2, False, 116, 4, [3, 4, 5], [-1, -4096, 0]),
    ("dxl2_stuffing", 2, False, 116, 4, [1, 2], [0x00FDFFFF, 0xFDFFFF00 - (1 << 32)]),
    ("dxl2_extremes", 2, False, 116, 4, [7, 8], [0x7FFFFFFF, -3]),
    ("dxl2_xl320_2byte", 2, False, 30, 2, [1, 2, 3], [512, 0, 1023]),
    ("dxl1_ax12", 1, False, 30, 2, [1, 2, 3, 4], [512, 205, 818, 1023]),
    ("dxl1_twelve", 1, False, 30, 2, list(range(10, 22)), [100 * k for k in range(12)]),
    ("feetech_sts_little", 3, False, 42, 2, [1, 2, 3], [2048, 1024, 4095]),
    ("feetech_scs_big", 3, True, 42, 2, [1, 2], [512, 1000]),
    ("feetech_twelve", 3, False, 42, 2, list(range(1, 13)), [300 * k + 7 for k in range(12)]),
]

# Gait tables: (name, fields). Each table's pose packets come from the SDK above.
TABLES = [
    ("xl430_quadruped", dict(protocol=2, goal_address=116, goal_size=4, baud=1_000_000, pose_ms=333,
                             torque_address=64, present_address=132,
                             servo_ids=(1, 2, 3, 4, 5, 6, 7, 8),
                             ticks=tuple(tuple(2048 + 228 * ((p + j) % 8 - 3) for j in range(8)) for p in range(8)))),
    ("ax12_three_poses", dict(protocol=1, goal_address=30, goal_size=2, baud=1_000_000, pose_ms=250,
                              torque_address=24, present_address=36,
                              servo_ids=(11, 12), ticks=((512, 512), (400, 620), (620, 400)))),
    ("sts_full", dict(protocol=3, goal_address=42, goal_size=2, baud=1_000_000, pose_ms=100, ramp_ms=500,
                      torque_address=40, present_address=56,
                      servo_ids=tuple(range(1, 13)),
                      ticks=tuple(tuple(1500 + 37 * p + 61 * j for j in range(12)) for p in range(8)))),
    ("scs_big_endian", dict(protocol=3, goal_address=42, goal_size=2, baud=500_000, pose_ms=40, big_endian=True,
                            torque_address=40, present_address=56,
                            servo_ids=(1, 2, 3), ticks=((300, 500, 700), (700, 500, 300)))),
    ("sts_watched", dict(protocol=3, goal_address=42, goal_size=2, baud=1_000_000, pose_ms=200,
                         torque_address=40, present_address=56, servo_ids=(1, 2, 3, 4),
                         ticks=((1800, 2000, 2200, 2400), (2400, 2200, 2000, 1800)),
                         watch=dict(address=56, length=6, position_offset=0, load_offset=4, load_sign_bit=10,
                                    load_limit=900, position_error=228, hw_mask=0x2F,
                                    stand=(2048, 2049, 2050, 2051)))),
]

# Tables the firmware must refuse, as serialised bytes edited from a good table, with the
# gt_error code (firmware/core/gait_table.h) the refusal must carry.
def _bad_tables(good: bytes) -> list[tuple[str, bytes, int]]:
    def edit(at: int, *values: int) -> bytes:
        b = bytearray(good)
        b[at:at + len(values)] = bytes(values)
        return bytes(b)

    return [
        ("truncated", good[:-1], 1),
        ("format", edit(0, 9), 2),
        ("protocol", edit(1, 7), 3),
        ("big_endian_dxl2", edit(2, 1), 3),
        ("goal_size", edit(5, 3), 6),
        ("pose_ms_short", edit(8, 5, 0), 7),
        ("too_many_joints", edit(3, 13), 4),
        ("no_poses", edit(4, 0), 5),
        ("baud", edit(12, 0x41), 8),
        ("duplicate_id", edit(21, good[20]), 9),
        ("torque_register_p1", bytes(_p1_good()[:16]) + b"\x00\x01" + bytes(_p1_good()[18:]), 6),
    ]


def _p1_good() -> bytes:
    return _table(TABLES[1][1]).to_bytes()


def _table(fields: dict[str, Any]) -> Any:
    """The GaitTable of one TABLES entry (its watch, if any, a FaultWatch)."""
    sys.path.insert(0, str(HERE.parents[1]))
    from gaitbot.board import FaultWatch, GaitTable

    fields = dict(fields)
    if "watch" in fields:
        fields["watch"] = FaultWatch(**fields["watch"])
    return GaitTable(**fields)


def _bad_watched(good: bytes) -> list[tuple[str, bytes, int]]:
    """Tables with a fault-watch block the firmware must refuse, edited from a good one."""
    at = len(good) - 15 - 4 * 4  # the watch block of the 4-joint table

    def edit(off: int, value: int) -> bytes:
        b = bytearray(good)
        b[at + off] = value
        return bytes(b)

    return [("watch_length", edit(2, 0), 11), ("watch_load_past_read", edit(4, 5), 11),
            ("watch_sign_bit", edit(5, 16), 11), ("watch_period", edit(13, 0), 11),
            ("watch_stand_tick", edit(15 + 3, 0x80), 10), ("watch_cut_short", good[:-4], 1)]


def _table_vectors() -> list[dict[str, Any]]:
    sys.path.insert(0, str(HERE.parents[1]))
    from gaitbot.board import GaitTable
    from gaitbot.board_protocol import TableProtocol

    out = []
    for name, fields in TABLES:
        t = _table(fields)
        packets = [expected_packet(int(t.protocol), t.goal_address, t.goal_size, t.servo_ids, row,
                                   big_endian=t.big_endian)[0].hex() for row in t.ticks]
        torque = expected_packet(int(t.protocol), t.torque_address, 1, t.servo_ids, [1] * t.n_joints,
                                 big_endian=t.big_endian)[0].hex()
        out.append({"name": name, "table": t.to_bytes().hex(), "error": 0,
                    "protocol": int(TableProtocol(t.protocol)), "n_joints": t.n_joints, "n_poses": t.n_poses,
                    "pose_ms": t.pose_ms, "ramp_ms": t.ramp_ms, "baud": t.baud,
                    "torque_address": t.torque_address, "present_address": t.present_address,
                    "torque_packet": torque, "pose_packets": packets,
                    "watch": None if t.watch is None else {**asdict(t.watch), "stand": list(t.watch.stand)}})
    good = GaitTable(**TABLES[0][1]).to_bytes()
    watched = _table(dict(TABLES)["sts_watched"]).to_bytes()
    for name, data, err in _bad_tables(good) + _bad_watched(watched):
        out.append({"name": f"bad_{name}", "table": data.hex(), "error": err})
    return out


def _frame_vectors() -> list[dict[str, Any]]:
    from gaitbot.board import encode_frame
    from gaitbot.board_protocol import Cmd

    cases = [(0, Cmd.HELLO, b""), (1, Cmd.UPLOAD_BEGIN, (416).to_bytes(2, "little")),
             (2, Cmd.UPLOAD_CHUNK, b"\x00\x00" + bytes(range(48))), (3, Cmd.COMMIT, b"\x34\x12"),
             (255, Cmd.STATUS, b""), (7, Cmd.PLAY, b""), (8, Cmd.STOP, b""),
             (9, Cmd.UPLOAD_CHUNK, b"\x30\x00" + bytes([0xA5] * 20))]
    return [{"seq": s, "cmd": int(c), "payload": p.hex(), "frame": encode_frame(s, c, p).hex()} for s, c, p in cases]


def _sync_write_vector(name: str, protocol: int, big_endian: bool, address: int, size: int,
                       ids: list[int], values: list[int]) -> dict[str, Any]:
    packet, wire = expected_packet(protocol, address, size, ids, values, big_endian=big_endian)
    return {"name": name, "protocol": protocol, "big_endian": int(big_endian), "address": address, "size": size,
            "ids": ids, "values": values, "packet": packet.hex(), "sdk_wire": wire.hex()}


def generate() -> dict[str, Any]:
    """The whole vectors file as plain data."""
    from importlib.metadata import version

    import dynamixel_sdk
    import scservo_sdk  # noqa: F401 - imported for the version probe below

    sys.path.insert(0, str(HERE.parents[1]))
    from gaitbot.servo.emulator.packets import crc16

    crcs = [b"123456789", b"", bytes([0xFF, 0xFF, 0xFD, 0x00, 0xFE]), bytes(range(256))]
    return {
        "format": FORMAT,
        "generator": "firmware/vectors/gen_vectors.py",
        "sdk": {"dynamixel-sdk": version("dynamixel-sdk"), "feetech-servo-sdk": version("feetech-servo-sdk")},
        "note": f"packets recorded from {dynamixel_sdk.__name__}/scservo_sdk GroupSyncWrite.txPacket",
        "crc16": [{"data": d.hex(), "crc": crc16(d)} for d in crcs],
        "sync_write": [_sync_write_vector(*case) for case in SYNC_WRITES],
        "tables": _table_vectors(),
        "reads": _read_vectors(),
        "frames": _frame_vectors(),
    }


def render(data: dict[str, Any]) -> str:
    """The file's exact text: one vector per line so a diff shows which changed."""
    lines = ["{"]
    keys = list(data)
    for i, k in enumerate(keys):
        v = data[k]
        comma = "," if i < len(keys) - 1 else ""
        if isinstance(v, list):
            lines.append(f'  "{k}": [')
            for j, item in enumerate(v):
                lines.append("    " + json.dumps(item, separators=(", ", ": ")) + ("," if j < len(v) - 1 else ""))
            lines.append("  ]" + comma)
        else:
            lines.append(f'  "{k}": {json.dumps(v)}{comma}')
    lines.append("}")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if the committed file differs from a fresh one")
    args = ap.parse_args(argv)
    text = render(generate())
    if args.check:
        same = OUT.exists() and OUT.read_text(encoding="utf-8") == text
        print(f"{OUT}: {'up to date' if same else 'differs from a fresh generation: rerun without --check'}")
        return 0 if same else 1
    sys.path.insert(0, str(HERE.parents[1]))
    from gaitbot.files import write_text_atomic

    write_text_atomic(OUT, text)
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
