"""What the servo makers' own example programs do, done here through the same official SDKs
against the emulator (issue 25: ROBOTIS DynamixelSDK python/tests, Feetech's SDK examples;
docs/servo.md says how to run the programs themselves). In memory: deterministic."""

from __future__ import annotations

import dynamixel_sdk as dxl
import pytest
import scservo_sdk as scs
from servo_helpers import make

from gaitbot.servo.bus import ServoError, open_bus
from gaitbot.servo.catalog import Protocol, Reg
from gaitbot.servo.emulator import EmulatedServo, Emulator


def dxl2(ids=(1, 2), clock=None, baud=57_600):
    emu = Emulator("dynamixel2", [EmulatedServo(i, "xl430-w250") for i in ids], baud=baud, clock=clock)
    return emu, emu.memory_port(), dxl.PacketHandler(2.0)


def test_indirect_address_reads_and_writes_through(clock):
    """As indirect_address.py: Indirect Address 1..4 -> Goal Position, 5 -> Moving, 6..9 ->
    Present Position; then one write to Indirect Data 1 moves the goal."""
    emu, port, ph = dxl2(clock=clock)
    for k, target in enumerate([116, 117, 118, 119, 122, 132, 133, 134, 135]):
        assert ph.write2ByteTxRx(port, 1, 168 + 2 * k, target) == (dxl.COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 1, 64, 1) == (dxl.COMM_SUCCESS, 0)
    assert ph.write4ByteTxRx(port, 1, 224, 3000) == (dxl.COMM_SUCCESS, 0)
    assert emu.servos[1].goal_tick == 3000
    clock.advance(5.0)
    data, result, error = ph.readTxRx(port, 1, 228, 5)
    assert (result, error) == (dxl.COMM_SUCCESS, 0)
    assert data[0] == 0 and int.from_bytes(bytes(data[1:5]), "little") == 3000
    # the target's own checks hold: a goal beyond the position limit through indirect data
    assert ph.write4ByteTxRx(port, 1, 224, 5000)[1] == 6


def test_fast_sync_read_and_fast_bulk_read(clock):
    emu, port, ph = dxl2(ids=(1, 2, 3), clock=clock)
    for i, goal in ((1, 1000), (2, 2000), (3, 3000)):
        emu.servos[i].set_present(position_tick=goal)
    sync = dxl.GroupSyncRead(port, ph, 132, 4)
    for i in (1, 2, 3):
        assert sync.addParam(i)
    assert sync.fastSyncRead() == dxl.COMM_SUCCESS
    assert [sync.getData(i, 132, 4) for i in (1, 2, 3)] == [1000, 2000, 3000]
    bulk = dxl.GroupBulkRead(port, ph)
    assert bulk.addParam(1, 132, 4) and bulk.addParam(2, 0, 2) and bulk.addParam(3, 64, 1)
    assert bulk.fastBulkRead() == dxl.COMM_SUCCESS
    assert (bulk.getData(1, 132, 4), bulk.getData(2, 0, 2), bulk.getData(3, 64, 1)) == (1000, 1060, 0)


def test_extended_position_mode_and_clear_multi_turn(clock):
    """As clear_multi_turn.py: Operating Mode 4, a goal three turns away, then Clear."""
    emu, port, ph = dxl2(ids=(1,), clock=clock)
    assert ph.write4ByteTxRx(port, 1, 116, 3 * 4096 + 100)[1] == 6  # position mode: beyond the limit
    assert ph.write1ByteTxRx(port, 1, 11, 4) == (dxl.COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 1, 64, 1) == (dxl.COMM_SUCCESS, 0)
    assert ph.write4ByteTxRx(port, 1, 116, 3 * 4096 + 100) == (dxl.COMM_SUCCESS, 0)
    assert ph.write4ByteTxRx(port, 1, 116, 1_048_576)[1] == 6  # past ±1 048 575
    clock.advance(0.05)
    assert ph.clearMultiTurn(port, 1) == (dxl.COMM_SUCCESS, 1)  # moving: result fail
    clock.advance(60.0)
    assert ph.read4ByteTxRx(port, 1, 132)[0] == 3 * 4096 + 100
    assert ph.clearMultiTurn(port, 1) == (dxl.COMM_SUCCESS, 0)
    assert ph.read4ByteTxRx(port, 1, 132)[0] == 100
    assert emu.servos[1].goal_tick == 100  # it does not drive back three turns


@pytest.mark.parametrize(("model", "address", "size", "factory"), [
    ("xl430-w250", 11, 1, 3),       # Operating Mode: position (Easy SDK's setGoalPosition needs it)
    ("xl430-w250", 44, 4, 265),     # Velocity Limit
    ("xl430-w250", 36, 2, 885),     # PWM Limit
    ("xl430-w250", 84, 2, 640),     # Position P Gain (e-Manual XL430-W250)
    ("xl430-w250", 9, 1, 250),      # Return Delay Time
    ("xm430-w350", 38, 2, 1193),    # Current Limit
    ("ax-12a", 14, 2, 1023),        # Max Torque
    ("ax-12a", 34, 2, 1023),        # Torque Limit
    ("sts3215", 69, 2, 0),          # Present Current: answered with its two bytes
    ("sts3215", 40, 1, 1),          # Torque Enable: on at power-up
])
def test_factory_values_read_as_the_makers_tables_give_them(model, address, size, factory):
    emu, bus = make(model, (1,))
    assert int.from_bytes(bytes(bus.read_bytes(1, address, size)), "little") == factory


def test_feetech_servos_hold_their_position_at_power_up_and_after_a_power_cycle():
    emu, bus = make("sts3215", (1,))
    assert bus.read(1, Reg.TORQUE_ENABLE) == 1
    bus.write(1, Reg.TORQUE_ENABLE, 0)
    emu.servos[1].power_cycle()
    assert bus.read(1, Reg.TORQUE_ENABLE) == 1
    emu, bus = make("xl430-w250", (1,))
    assert bus.read(1, Reg.TORQUE_ENABLE) == 0  # Dynamixel: off (e-Manual: initial value 0)


def test_feetech_broadcast_ping_is_answered_in_id_order():
    emu = Emulator("feetech", [EmulatedServo(i, "sts3215") for i in (7, 3, 12)])
    port, ph = emu.memory_port(), scs.PacketHandler(0)
    tx = [0xFF, 0xFF, 0xFE, 0x02, 0x01, 0]
    tx[5] = ~sum(tx[2:5]) & 0xFF
    port.ser.write(bytes(tx))
    ids = []
    port.setPacketTimeoutMillis(50)
    while True:
        rx, result = ph.rxPacket(port)
        if result != scs.COMM_SUCCESS:
            break
        ids.append(rx[2])
    assert ids == [3, 7, 12]
    _, bus = make("sts3215", (3, 7, 12))
    assert bus.scan() == {3: 777, 7: 777, 12: 777}


def test_two_servos_given_one_id_collide_as_on_a_real_bus():
    emu, bus = make("xl430-w250", (1, 2))
    bus.write(2, Reg.ID, 1)  # answered from id 2, then both are 1
    assert [s.servo_id for s in emu.units] == [1, 1]
    with pytest.raises(ServoError, match="servo 1: ping"):
        bus.ping(1)
    assert emu.stats["collisions"] == 1
    assert bus.scan(range(0, 10)) == {}  # garbled: not listed as a servo


def test_ids_253_and_254_are_refused():
    emu, port, ph = dxl2(ids=(1,))
    assert ph.write1ByteTxRx(port, 1, 7, 254)[1] == 4
    assert ph.write1ByteTxRx(port, 1, 7, 253)[1] == 4
    assert ph.write1ByteTxRx(port, 1, 7, 252) == (dxl.COMM_SUCCESS, 0)
    assert ph.ping(port, 252)[1] == dxl.COMM_SUCCESS


def test_the_baud_register_takes_effect_after_its_status_packet():
    emu = Emulator("dynamixel2", [EmulatedServo(1, "xl430-w250")], baud=57_600)
    bus = open_bus(protocol="dynamixel2", baud=57_600, port_handler=emu.memory_port(), latency_ms=1.0)
    port, ph = bus._port, dxl.PacketHandler(2.0)
    assert ph.write1ByteTxRx(port, 1, 8, 3) == (dxl.COMM_SUCCESS, 0)  # answered at 57 600
    assert ph.ping(port, 1)[1] == dxl.COMM_RX_TIMEOUT                # it now listens at 1 Mbit/s
    port.setBaudRate(1_000_000)
    assert ph.ping(port, 1)[:2] == (1060, dxl.COMM_SUCCESS)


def test_scan_defaults_try_only_rates_a_catalog_servo_of_the_protocol_has():
    from gaitbot.servo.scan import default_bauds

    assert default_bauds(Protocol.DXL1) == [57_600, 1_000_000, 115_200]  # AX-12A: no 2 Mbit/s and up
    assert default_bauds(Protocol.DXL2)[:2] == [57_600, 1_000_000]     # the X series' factory rate first
    assert 1_000_000 in default_bauds(Protocol.FEETECH)


def test_scan_allows_for_the_adapters_own_latency():
    import os

    from gaitbot.servo.catalog import DEFAULT_LATENCY_MS
    from gaitbot.servo.scan import NO_ADAPTER_LATENCY_MS, scan_latency_ms

    master, slave = os.openpty()
    try:
        assert scan_latency_ms(os.ttyname(slave)) == NO_ADAPTER_LATENCY_MS  # a pty: no USB timer
    finally:
        os.close(master)
        os.close(slave)
    assert scan_latency_ms("/dev/ttyUSB97") == DEFAULT_LATENCY_MS  # a timer that cannot be read


def test_scan_with_its_defaults_finds_eight_xl430s_behind_gaitbot_emulate():
    """End to end over a pty, as a user runs it (the time is in benchmarks/bench_scan.py)."""
    from gaitbot.servo.scan import find_servos

    emu = Emulator("dynamixel2", [EmulatedServo(i, "xl430-w250") for i in range(1, 9)], baud=57_600)
    try:
        found = find_servos(emu.start_pty(), ids=None)
    finally:
        emu.stop()
    assert [(f.servo_id, f.model, f.baud) for f in found] == [(i, "xl430-w250", 57_600) for i in range(1, 9)]
