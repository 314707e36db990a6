"""The emulator's framing, checked against the SDKs' own packets and the protocol's numbers."""

import dynamixel_sdk as dxl
import scservo_sdk as scs

from gaitbot.servo.emulator import packets
from gaitbot.servo.emulator.packets import Instruction, P1Parser, P2Parser


class Capture:
    """Just enough of a port for an SDK packet handler to build and 'send' a packet."""

    def __init__(self):
        self.is_using = False
        self.sent = b""

    def clearPort(self):
        pass

    def writePort(self, packet):
        self.sent = bytes(packet)
        return len(packet)

    def setPacketTimeout(self, n):
        pass

    def getBaudRate(self):
        return 1_000_000


def test_crc_check_value_and_a_packet_from_the_manual():
    assert packets.crc16(b"123456789") == 0xFEE8
    # e-Manual Protocol 2.0 ping example: FF FF FD 00 01 03 00 01 19 4E
    assert packets.p2_packet(1, 0x01) == bytes.fromhex("FFFFFD0001030001194E")


def test_stuffing_round_trips_and_matches_the_rule():
    assert packets.stuff(b"\x03\xff\xff\xfd\x01") == b"\x03\xff\xff\xfd\xfd\x01"
    for raw in (b"", b"\xff\xff\xfd", b"\xff\xff\xfd\xfd", b"\xff\xff\xff\xfd\xff\xff\xfd"):
        assert packets.unstuff(packets.stuff(raw)) == raw


def test_p2_parser_reads_the_sdks_packets():
    ph, port = dxl.PacketHandler(2.0), Capture()
    ph.readTx(port, 7, 132, 4)
    port.is_using = False
    read = port.sent
    ph.write4ByteTxOnly(port, 3, 116, 0x12345678)
    write = port.sent
    group = dxl.GroupSyncWrite(port, ph, 116, 4)
    for i in (1, 2):
        group.addParam(i, [i, 0, 0, 0])
    group.txPacket()
    sync = port.sent
    got = P2Parser().feed(b"\x00garbage" + read + write[:5])
    assert got == [Instruction(7, 0x02, bytes([132, 0, 4, 0]))]
    parser = P2Parser()
    assert parser.feed(write) == [Instruction(3, 0x03, bytes([116, 0, 0x78, 0x56, 0x34, 0x12]))]
    assert parser.feed(sync) == [Instruction(0xFE, 0x83, bytes([116, 0, 4, 0, 1, 1, 0, 0, 0,
                                                                 2, 2, 0, 0, 0]))]
    # Our status packets are what the SDK's parser accepts.
    assert packets.p2_status(1, 0, b"\x01\x02")[:9] == bytes.fromhex("FFFFFD000106005500")


def test_p1_parser_reads_the_sdks_packets():
    for ph in (dxl.PacketHandler(1.0), scs.PacketHandler(0)):
        port = Capture()
        ph.write2ByteTxOnly(port, 5, 30, 0x0201)
        assert P1Parser().feed(port.sent) == [Instruction(5, 0x03, bytes([30, 1, 2]))]
        assert packets.p1_packet(5, 0x03, bytes([30, 1, 2])) == port.sent


def test_parsers_resync_after_a_corrupt_packet():
    good = packets.p2_packet(1, 0x01)
    bad = bytearray(good)
    bad[-1] ^= 0x01
    p = P2Parser()
    assert p.feed(bytes(bad) + good) == [Instruction(1, 0x01, b"")]
    assert p.dropped >= len(bad)
    good1 = packets.p1_packet(2, 0x01)
    bad1 = bytearray(good1)
    bad1[4] ^= 0x10
    assert P1Parser().feed(bytes(bad1) + good1) == [Instruction(2, 0x01, b"")]


def test_a_cut_packet_waits_then_reset_forgets_it():
    good = packets.p2_packet(1, 0x01)
    p = P2Parser()
    assert p.feed(good[:6]) == []
    assert p.feed(good[6:]) == [Instruction(1, 0x01, b"")]
    assert p.feed(good[:6]) == []
    p.reset()
    assert p.feed(good[6:]) == []
