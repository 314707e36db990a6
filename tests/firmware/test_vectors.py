"""The shared test vectors: the committed file is what the real SDKs produce today."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from gaitbot.board import FrameReader, GaitTable, Status, TableError, encode_frame

C_VECTORS = Path(__file__).resolve().parents[2] / "firmware" / "vectors" / "c_vectors.json"


def test_committed_vectors_match_a_fresh_generation(vectors_module):
    fresh = vectors_module.render(vectors_module.generate())
    committed = vectors_module.OUT.read_text(encoding="utf-8")
    assert committed == fresh, "firmware/vectors/vectors.json is stale: run firmware/vectors/gen_vectors.py"


def test_vectors_cover_every_protocol_and_byte_order(vectors_module):
    data = json.loads(vectors_module.OUT.read_text(encoding="utf-8"))
    kinds = {(v["protocol"], v["big_endian"]) for v in data["sync_write"]}
    assert kinds == {(1, 0), (2, 0), (3, 0), (3, 1)}
    assert any(len(v["ids"]) == 12 for v in data["sync_write"])
    assert {t["error"] for t in data["tables"]} >= set(range(1, 10)) - {10}


def test_sdk_wire_differs_from_the_packet_only_by_stuffing(vectors_module):
    """dynamixel-sdk 4.1.0 drops addStuffing's result; elsewhere the packet is the SDK's wire bytes."""
    import dynamixel_sdk as dxl

    data = json.loads(vectors_module.OUT.read_text(encoding="utf-8"))
    stuffed = 0
    for v in data["sync_write"]:
        packet, wire = bytes.fromhex(v["packet"]), bytes.fromhex(v["sdk_wire"])
        if packet == wire:
            continue
        stuffed += 1
        assert v["protocol"] == 2
        # un-stuffing the firmware's packet with the SDK's own routine gives the SDK's bytes back
        plain = dxl.Protocol2PacketHandler().removeStuffing(list(packet))
        n = int.from_bytes(bytes(plain[5:7]), "little") + 7
        assert bytes(plain[:n - 2]) == wire[:-2]
    assert stuffed == 1  # the one vector built to need stuffing


def test_tables_and_frames_round_trip(vectors_module):
    data = json.loads(vectors_module.OUT.read_text(encoding="utf-8"))
    for t in data["tables"]:
        raw = bytes.fromhex(t["table"])
        if t["error"]:
            with pytest.raises(TableError) as e:
                GaitTable.from_bytes(raw)
            assert e.value.code == t["error"], f"{t['name']}: {e.value}"
            continue
        table = GaitTable.from_bytes(raw)
        assert table.to_bytes() == raw
        assert (table.n_joints, table.n_poses, table.pose_ms) == (t["n_joints"], t["n_poses"], t["pose_ms"])
    reader = FrameReader()
    stream = b"\x00\xa5garbage" + b"".join(bytes.fromhex(f["frame"]) for f in data["frames"])
    frames = reader.feed(stream)
    assert [(f.seq, f.cmd, f.payload.hex()) for f in frames] == [(f["seq"], f["cmd"], f["payload"])
                                                               for f in data["frames"]]
    for f in data["frames"]:
        assert encode_frame(f["seq"], f["cmd"], bytes.fromhex(f["payload"])).hex() == f["frame"]


# --- vectors made by the C side (firmware/test/make_vectors.c; ctest c_vectors keeps the file fresh)
def _c_vectors() -> dict:
    return json.loads(C_VECTORS.read_text(encoding="utf-8"))


def test_frames_the_firmware_encodes_decode_here():
    data = _c_vectors()
    frames = FrameReader().feed(b"\x13" + b"".join(bytes.fromhex(f["frame"]) for f in data["frames"]))
    assert [(f.seq, f.cmd, f.payload.hex()) for f in frames] == [(f["seq"], f["cmd"], f["payload"])
                                                               for f in data["frames"]]
    for f in data["frames"]:
        assert encode_frame(f["seq"], f["cmd"], bytes.fromhex(f["payload"])).hex() == f["frame"]


@pytest.mark.parametrize("vector", _c_vectors()["tables"], ids=lambda v: v["name"])
def test_tables_the_firmware_serialises_or_refuses_get_the_same_verdict_here(vector):
    raw = bytes.fromhex(vector["table"])
    if vector["error"]:
        with pytest.raises(TableError) as e:
            GaitTable.from_bytes(raw)
        assert e.value.code == vector["error"], str(e.value)
        return
    t = GaitTable.from_bytes(raw)
    assert t.to_bytes() == raw
    got = dict(protocol=int(t.protocol), big_endian=int(t.big_endian), n_joints=t.n_joints, n_poses=t.n_poses,
               goal_address=t.goal_address, goal_size=t.goal_size, pose_ms=t.pose_ms, ramp_ms=t.ramp_ms,
               baud=t.baud, first_id=t.servo_ids[0], last_tick=t.ticks[-1][-1], watch=int(t.watch is not None))
    if t.watch:
        got.update(watch_address=t.watch.address, watch_len=t.watch.length, load_limit=t.watch.load_limit,
                   hw_mask=t.watch.hw_mask, last_stand=t.watch.stand[-1])
    assert got == {k: vector[k] for k in got}


def test_the_firmwares_status_reply_reads_field_by_field():
    (v,) = _c_vectors()["status"]
    (frame,) = FrameReader().feed(bytes.fromhex(v["frame"]))
    assert frame.payload[0] == 0  # reason OK
    status = Status.parse(frame.payload[1:])
    assert {k: getattr(status, k) for k in v if k != "frame"} == {k: v[k] for k in v if k != "frame"}
    assert status.fault == "hw_error" and "servo 5 reported a hardware error" in status.describe()
