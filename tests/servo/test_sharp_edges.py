"""The SDKs' sharp edges (docs/servo.md lists them): each shown on the unmodified SDK, then
shown handled by the bus. If an SDK update fixes one, its first half fails: then drop the
workaround."""

import time

import dynamixel_sdk as dxl
import dynamixel_sdk.port_handler
import pytest
import scservo_sdk as scs
import scservo_sdk.scservo_def
from servo_helpers import IDS, make

from gaitbot.servo.bus import ServoError, open_bus
from gaitbot.servo.catalog import Reg
from gaitbot.servo.emulator import EmulatedServo, Emulator
from gaitbot.servo.wire import GuardedPort


def test_reply_timeout_comes_from_port_handler_latency_timer_not_the_package_root(monkeypatch):
    port = dxl.PortHandler("unused")
    port.tx_time_per_byte = 0.01
    monkeypatch.setattr(dxl, "LATENCY_TIMER", 100)  # the copy in the package root
    port.setPacketTimeout(0)
    assert port.packet_timeout == 2 * 16 + 2
    monkeypatch.setattr(dynamixel_sdk.port_handler, "LATENCY_TIMER", 100)
    port.setPacketTimeout(0)
    assert port.packet_timeout == 2 * 100 + 2
    # The bus uses its own latency, whatever the globals say, and changes neither.
    emu, bus = make("xl430-w250", (1,), latency_ms=3)
    assert bus._wire.timeout_ms(10) == pytest.approx(10 * 10_000 / 1_000_000 + 2 * 3 + 2)
    bus.ping(1)
    assert dynamixel_sdk.port_handler.LATENCY_TIMER == 100 and dxl.LATENCY_TIMER == 100


def test_waiting_for_a_missing_servo_sleeps_instead_of_spinning():
    emu = Emulator("dynamixel2", [EmulatedServo(1, "xl430-w250")])
    path = emu.start_pty()
    try:
        bus = open_bus(path, protocol="dynamixel2", latency_ms=16)
        cpu0, wall0 = time.process_time(), time.monotonic()
        with pytest.raises(ServoError):
            bus.ping(2)
        cpu, wall = time.process_time() - cpu0, time.monotonic() - wall0
        # Not a speed test: it checks *how* the wait is spent (asleep in select, not on a core).
        assert wall >= 0.034 and cpu < 0.5 * wall
        bus.close()
    finally:
        emu.stop()


def test_readtx_without_readrx_leaves_the_port_busy_and_the_bus_recovers():
    emu = Emulator("dynamixel2", [EmulatedServo(1, "xl430-w250")])
    port, ph = emu.memory_port(), dxl.PacketHandler(2.0)
    assert ph.readTx(port, 1, 132, 4) == dxl.COMM_SUCCESS  # and no readRx
    assert ph.ping(port, 1)[1] == dxl.COMM_PORT_BUSY
    assert ph.ping(port, 1)[1] == dxl.COMM_PORT_BUSY  # for ever
    emu, bus = make("xl430-w250", (1,))
    assert bus._ph.readTx(bus._wire, 1, 132, 4) == dxl.COMM_SUCCESS  # someone left one behind
    assert bus.ping(1) == 1060 and bus.read(1, "present_position") == 2048


def test_feetech_clearport_drains_output_instead_of_discarding_input():
    emu = Emulator("feetech", [EmulatedServo(1, "sts3215")])
    emu.echo = True  # puts bytes into the host's input buffer
    path = emu.start_pty()
    try:
        for sdk, left in ((scs, 2), (dxl, 0)):
            port = sdk.PortHandler(path)
            port.setBaudRate(1_000_000)
            port.writePort(b"\x00\x01")
            deadline = time.monotonic() + 2.0
            while port.getBytesAvailable() < 2 and time.monotonic() < deadline:
                time.sleep(0.005)
            port.clearPort()
            assert port.getBytesAvailable() == left, sdk.__name__
            port.closePort()
    finally:
        emu.stop()


def test_one_late_reply_desynchronises_raw_feetech_reads_but_not_the_bus():
    emu = Emulator("feetech", [EmulatedServo(1, "sts3215", position_tick=1000)])
    port, ph = emu.memory_port(), scs.PacketHandler(0)
    emu.servos[1].delay(1)
    assert ph.read2ByteTxRx(port, 1, 56)[1] == scs.COMM_RX_TIMEOUT
    temp, result, _ = ph.read1ByteTxRx(port, 1, 63)  # present temperature: 25 °C
    assert result == scs.COMM_SUCCESS and temp != 25  # the late position reply, read as data
    emu, bus = make("sts3215", (1,))
    emu.servos[1].delay(1)
    with pytest.raises(ServoError, match="no status packet"):
        bus.read(1, "present_position")
    assert bus.read(1, "present_temperature") == 25
    assert bus.read(1, "present_position") == 2048


def test_feetech_byte_order_global_corrupts_a_second_family_but_not_the_bus():
    sts = Emulator("feetech", [EmulatedServo(1, "sts3215")])
    scs_emu = Emulator("feetech", [EmulatedServo(1, "scs0009")])
    scs_emu.servos[1].set(Reg.GOAL_POSITION, 0x0123)
    scs_port, scs_ph = scs_emu.memory_port(), scs.PacketHandler(1)  # big-endian
    assert scs_ph.read2ByteTxRx(scs_port, 1, 42)[0] == 0x0123
    scs.PacketHandler(0)  # someone opens an STS bus: the global flips to little-endian
    assert scs_ph.read2ByteTxRx(scs_port, 1, 42)[0] == 0x2301
    a = open_bus(protocol="feetech", port_handler=sts.memory_port(), servos={1: "sts3215"})
    b = open_bus(protocol="feetech", port_handler=scs_emu.memory_port(), servos={1: "scs0009"})
    sts.servos[1].set(Reg.GOAL_POSITION, 0x0123)
    for end in (0, 1, 0):
        scservo_sdk.scservo_def.SCS_SETEND(end)  # whatever another user left behind
        assert a.read(1, "goal_position") == 0x0123 and b.read(1, "goal_position") == 0x0123
        assert a.ping(1) == 777 and b.ping(1) == 1284
    b.write(1, "goal_position", 0x0345)
    assert scs_emu.servos[1].memory[42:44] == b"\x03\x45"


def test_protocol1_has_no_sync_read_and_its_bulk_read_raises():
    emu = Emulator("dynamixel1", [EmulatedServo(i, "ax-12a") for i in (1, 2)])
    port, ph = emu.memory_port(), dxl.PacketHandler(1.0)
    reader = dxl.GroupSyncRead(port, ph, 36, 2)
    assert reader.addParam(1) is False and reader.txRxPacket() == dxl.COMM_NOT_AVAILABLE
    bulk = dxl.GroupBulkRead(port, ph)
    bulk.addParam(1, 36, 2)
    with pytest.raises(TypeError):
        bulk.txRxPacket()
    bus = open_bus(protocol="dynamixel1", port_handler=emu.memory_port(), latency_ms=1)
    assert bus.sync_read("present_position", [1, 2]) == {1: 512, 2: 512}


def test_sync_write_returns_at_once_with_its_wire_time():
    emu, bus = make("xl430-w250")
    before = emu.stats["bytes_in"]
    wire_s = bus.sync_write("goal_position", {i: 2000 + i for i in IDS})
    sent = emu.stats["bytes_in"] - before
    assert sent == 14 + 8 * (1 + 4)  # header..CRC of a sync write of 8 × 4 bytes
    assert wire_s == pytest.approx(sent * 10 / 1_000_000)  # 540 µs on the wire at 1 Mbps
    emu, bus = make("sts3215")
    assert bus.sync_write("goal_position", {i: 10 for i in IDS}) == pytest.approx(32 * 10 / 1e6)


def test_sync_read_drops_error_bytes_so_health_is_read_separately():
    emu = Emulator("dynamixel2", [EmulatedServo(i, "xl430-w250") for i in (1, 2)])
    emu.servos[2].inject_error("overheating")
    port, ph = emu.memory_port(), dxl.PacketHandler(2.0)
    reader = dxl.GroupSyncRead(port, ph, 132, 4)
    reader.addParam(1)
    reader.addParam(2)
    assert reader.txRxPacket() == dxl.COMM_SUCCESS  # no word of the alert
    bus = open_bus(protocol="dynamixel2", port_handler=emu.memory_port(), latency_ms=1)
    assert bus.sync_read("present_position", [1, 2]) == {1: 2048, 2: 2048}
    assert bus.read_health(2).errors == ["overheating"]


def test_sdk_sends_unstuffed_packets_and_the_emulator_takes_them():
    emu, bus = make("xl430-w250", (1,))
    sent = []
    write = bus._port.ser.write
    bus._port.ser.write = lambda data: (sent.append(bytes(data)), write(data))[1]
    bus.write(1, "homing_offset", -131073)  # bytes FF FF FD FF: must be stuffed on the wire
    assert b"\xff\xff\xfd\xff" in sent[-1][7:]  # inside inst..params
    assert b"\xff\xff\xfd\xfd" not in sent[-1]  # dynamixel_sdk 4.1.0 drops addStuffing's result
    assert bus.read(1, "homing_offset") == -131073  # the reply is stuffed and un-stuffed


def test_a_reply_without_data_is_caught_by_the_length_check():
    emu, bus = make("sts3215", (1,))
    # Feetech servos refuse silently: a read past the table answers with no data, which
    # the SDK would return as [checksum] with a success code.
    with pytest.raises(ServoError, match="reply held 1 bytes, not 2"):
        bus.read_bytes(1, 200, 2)
    assert bus.read(1, "present_position") == 2048


def test_an_echo_is_caught_but_a_status_equal_to_the_request_is_not():
    # Protocol 1.0: a ping answered with error bit 1 (input voltage) is byte for byte the ping.
    emu, bus = make("ax-12a", (1,))
    emu.servos[1].inject_error("input voltage")
    assert bus.ping(1) == 12 and bus.read_health(1).errors == ["input voltage"]
    emu.echo = True
    with pytest.raises(ServoError, match="echoes what it sends"):
        bus.ping(1)
    emu.echo = False
    assert bus.ping(1) == 12


def test_guarded_port_matches_an_echo_only_at_the_start_of_what_follows_a_request():
    class Port:
        def getBaudRate(self):
            return 1_000_000

        def getBytesAvailable(self):
            return 0

        def clearPort(self):
            pass

        def writePort(self, p):
            return len(p)

        def readPort(self, n):
            return b""

    g = GuardedPort(Port(), latency_ms=0)
    g.begin()
    g.writePort(b"\xff\xff\x01\x02\x01\xfb")
    g.received += b"\xff\xff\x01\x02\x00\xfc"
    assert not g.echoed(status_can_match=False)
    g.begin()
    g.writePort(b"\xff\xff\x01\x02\x01\xfb")
    g.received += b"\xff\xff\x01\x02\x01\xfb"
    assert g.echoed(status_can_match=False)
    assert not g.echoed(status_can_match=True)  # nothing followed: a status, not an echo
