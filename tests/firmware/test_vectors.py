"""The shared test vectors: the committed file is what the real SDKs produce today."""

from __future__ import annotations

import json

from gaitbot.board import FrameReader, GaitTable, encode_frame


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
        if t["error"]:
            continue
        raw = bytes.fromhex(t["table"])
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
