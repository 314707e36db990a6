"""The unmodified SDKs (PortHandler, PacketHandler, GroupSyncWrite, GroupSyncRead, ...) talk
to the emulator over both transports: in memory and over a pseudo-terminal."""

import time

import dynamixel_sdk as dxl
import pytest
import scservo_sdk as scs
from servo_helpers import IDS, VirtualClock

from gaitbot.servo.catalog import SERVOS, Protocol, Reg
from gaitbot.servo.emulator import EmulatedServo, Emulator

MODELS = ["xl430-w250", "xm430-w350", "ax-12a", "xl-320", "sts3215", "scs0009", "xl330-m288"]


def sdk_for(model):
    m = SERVOS[model]
    if m.protocol is Protocol.FEETECH:
        return scs, scs.PacketHandler(0 if m.byte_order == "little" else 1)
    return dxl, dxl.PacketHandler(2.0 if m.protocol is Protocol.DXL2 else 1.0)


@pytest.fixture(params=["memory", "pty"])
def transport(request):
    return request.param


def connect(emu, model, transport):
    sdk, ph = sdk_for(model)
    if transport == "memory":
        return emu.memory_port(), ph, sdk
    port = sdk.PortHandler(emu.start_pty())
    assert port.openPort() and port.setBaudRate(emu.baud)
    return port, ph, sdk


def settle(emu, clock, transport, done):
    """Let the servos move: advance the virtual clock, or wait on real time for the pty."""
    if transport == "memory":
        clock.advance(5.0)
        return
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:
        emu.advance()  # motion is brought up to date by traffic; none is flowing here
        if done():
            return
        time.sleep(0.02)


@pytest.mark.parametrize("model", MODELS)
def test_ping_goal_and_sync_of_eight_servos(model, transport):
    m = SERVOS[model]
    clock = VirtualClock() if transport == "memory" else None
    emu = Emulator(m.protocol, [EmulatedServo(i, model) for i in IDS], clock=clock)
    port, ph, sdk = connect(emu, model, transport)
    try:
        number, result, error = ph.ping(port, 3)
        assert (result, error) == (sdk.COMM_SUCCESS, 0)
        assert number == m.model_number
        torque = m.register(Reg.TORQUE_ENABLE)
        goal = m.register(Reg.GOAL_POSITION)
        present = m.register(Reg.PRESENT_POSITION)
        for i in IDS:
            assert ph.write1ByteTxRx(port, i, torque.address, 1) == (sdk.COMM_SUCCESS, 0)
        targets = {i: 100 + 37 * i for i in IDS}
        group = sdk.GroupSyncWrite(port, ph, goal.address, goal.size)
        for i, t in targets.items():
            assert group.addParam(i, list(t.to_bytes(goal.size, m.byte_order)))
        assert group.txPacket() == sdk.COMM_SUCCESS
        settle(emu, clock, transport,
               lambda: all(emu.servos[i].present_tick == t for i, t in targets.items()))
        if m.protocol is Protocol.DXL1:  # no sync read: one read each
            got = {i: ph.read2ByteTxRx(port, i, present.address)[0] for i in IDS}
        else:
            reader = sdk.GroupSyncRead(port, ph, present.address, present.size)
            for i in IDS:
                reader.addParam(i)
            assert reader.txRxPacket() == sdk.COMM_SUCCESS
            got = {i: int.from_bytes(bytes(reader.data_dict[i]), m.byte_order) for i in IDS}
        assert got == targets
    finally:
        emu.stop()


def test_protocol2_instructions(clock):
    emu = Emulator("dynamixel2", [EmulatedServo(i, "xl430-w250") for i in (1, 2, 5)], clock=clock)
    port, ph = emu.memory_port(), dxl.PacketHandler(2.0)
    found, result = ph.broadcastPing(port)
    assert result == dxl.COMM_SUCCESS and found == {1: [1060, 45], 2: [1060, 45], 5: [1060, 45]}
    # reg write waits for action
    assert ph.regWriteTxRx(port, 2, 116, 4, [0, 4, 0, 0]) == (dxl.COMM_SUCCESS, 0)
    assert emu.servos[2].goal_tick == 2048
    ph.action(port, 0xFE)
    assert emu.servos[2].goal_tick == 1024
    # bulk write and bulk read
    bw = dxl.GroupBulkWrite(port, ph)
    bw.addParam(1, 116, 4, [0, 2, 0, 0])
    bw.addParam(5, 65, 1, [1])
    assert bw.txPacket() == dxl.COMM_SUCCESS
    assert emu.servos[1].goal_tick == 512 and emu.servos[5].get(Reg.LED) == 1
    br = dxl.GroupBulkRead(port, ph)
    br.addParam(1, 116, 4)
    br.addParam(5, 0, 2)
    assert br.txRxPacket() == dxl.COMM_SUCCESS
    assert br.getData(1, 116, 4) == 512 and br.getData(5, 0, 2) == 1060
    # reboot clears a latched error and torque
    emu.servos[5].inject_error("overload")
    assert ph.read1ByteTxRx(port, 5, 70) == (32, dxl.COMM_SUCCESS, 0x80)
    assert ph.reboot(port, 5) == (dxl.COMM_SUCCESS, 0x80)
    assert ph.read1ByteTxRx(port, 5, 70) == (0, dxl.COMM_SUCCESS, 0)
    assert ph.factoryReset(port, 5, 0xFF)[0] == dxl.COMM_SUCCESS


def test_protocol2_refusals_come_back_as_the_manuals_error_codes(clock):
    """e-Manual, Protocol 2.0 status error: 0x01 result fail .. 0x07 access (issue 25)."""
    emu = Emulator("dynamixel2", [EmulatedServo(1, "xl430-w250")], clock=clock)
    port, ph = emu.memory_port(), dxl.PacketHandler(2.0)
    assert ph.write4ByteTxRx(port, 1, 132, 5)[1] == 7            # read-only: access
    assert ph.write1ByteTxRx(port, 1, 14, 0)[1] == 7              # an undefined address: access
    assert ph.write2ByteTxRx(port, 1, 116, 5)[1] == 5             # half of the 4-byte goal: data length
    assert ph.write4ByteTxRx(port, 1, 20, 0x7FFFFFFF)[1] == 4     # homing offset beyond ±1 044 479: range
    assert ph.write1ByteTxRx(port, 1, 7, 253)[1] == 4             # id 253 (header byte): range
    assert ph.write1ByteTxRx(port, 1, 8, 9)[1] == 4               # no such baud code: range
    assert ph.write1ByteTxRx(port, 1, 11, 2)[1] == 4              # XL430 has no current mode: range
    assert ph.action(port, 1) == dxl.COMM_SUCCESS                  # the SDK reads no status for ACTION:
    status = port.ser.read(64)                                     # nothing registered: instruction
    assert status[7:9] == b"\x55\x02"
    assert ph.write1ByteTxRx(port, 1, 64, 1)[1] == 0
    assert ph.write1ByteTxRx(port, 1, 8, 1)[1] == 7               # EEPROM with torque on
    assert ph.write4ByteTxRx(port, 1, 116, 5000)[1] == 6          # beyond max position limit
    # outside the table: access error, no data; the SDK hands back the CRC as "data"
    # (and read4ByteTxRx would raise IndexError): the bus checks reply lengths
    data, result, error = ph.readTxRx(port, 1, 5000, 4)
    assert (result, error, len(data)) == (dxl.COMM_SUCCESS, 7, 2)
    assert emu.servos[1].goal_tick == 2048 and emu.servos[1].get(Reg.HOMING_OFFSET) == 0
    assert emu.servos[1].servo_id == 1
    port.is_using = False
    assert ph.clearMultiTurn(port, 1) == (dxl.COMM_SUCCESS, 0)    # at rest: cleared
    assert emu.stats["internal_errors"] == 0


def test_a_host_at_another_baud_rate_gets_no_answer():
    emu = Emulator("dynamixel2", [EmulatedServo(1, "xl430-w250")], baud=57_600)
    port, ph = emu.memory_port(), dxl.PacketHandler(2.0)
    assert ph.ping(port, 1)[1] == dxl.COMM_SUCCESS
    port.setBaudRate(1_000_000)
    assert ph.ping(port, 1)[1] == dxl.COMM_RX_TIMEOUT
    assert emu.stats["wrong_baud_bytes"] > 0


def test_pty_answers_only_at_its_baud_rate():
    emu = Emulator("dynamixel2", [EmulatedServo(1, "xl430-w250")], baud=57_600)
    try:
        port = dxl.PortHandler(emu.start_pty())
        ph = dxl.PacketHandler(2.0)
        assert port.setBaudRate(57_600) and ph.ping(port, 1)[1] == dxl.COMM_SUCCESS
        assert port.setBaudRate(115_200) and ph.ping(port, 1)[1] == dxl.COMM_RX_TIMEOUT
        port.closePort()
    finally:
        emu.stop()


def test_writing_the_id_renames_the_servo(clock):
    emu = Emulator("feetech", [EmulatedServo(1, "sts3215")], clock=clock)
    port, ph = emu.memory_port(), scs.PacketHandler(0)
    assert ph.write1ByteTxRx(port, 1, 5, 9) == (scs.COMM_SUCCESS, 0)
    assert list(emu.servos) == [9] and ph.ping(port, 9)[1] == scs.COMM_SUCCESS


def test_motion_follows_the_servo_speed_and_torque(clock):
    emu = Emulator("dynamixel2", [EmulatedServo(1, "xl430-w250", position_tick=0)], clock=clock)
    s = emu.servos[1]
    s.host_write(116, (4095).to_bytes(4, "little"))
    clock.advance(1.0)
    emu.advance()
    assert s.present_tick == 0  # torque off: it does not move
    s.host_write(64, b"\x01")
    clock.advance(0.5)
    emu.advance()
    # 57 rpm no-load = 3891 ticks/s: half a second goes ~1946 ticks
    assert s.present_tick == pytest.approx(0.5 * 57 / 60 * 4096, abs=2)
    assert s.get(Reg.MOVING) == 1 and s.get(Reg.PRESENT_VELOCITY) == round(57 / 0.229)
    clock.advance(1.0)
    emu.advance()
    assert s.present_tick == 4095 and s.get(Reg.MOVING) == 0


def test_a_twin_can_drive_a_servo_and_watch_its_commands(clock):
    seen = []
    s = EmulatedServo(4, "sts3215", motion=None)
    s.listeners.append(lambda servo, reg, value: seen.append((servo.servo_id, reg, value)))
    emu = Emulator("feetech", [s], clock=clock)
    port, ph = emu.memory_port(), scs.PacketHandler(0)
    ph.write2ByteTxRx(port, 4, 42, 1000)
    ph.write1ByteTxRx(port, 4, 40, 1)
    clock.advance(10.0)
    assert ph.read2ByteTxRx(port, 4, 56)[0] == 2048  # nothing moves it but the twin
    s.set_present(position_tick=1234, load=77, temperature_c=41.0)
    assert ph.read2ByteTxRx(port, 4, 56)[0] == 1234 and ph.read1ByteTxRx(port, 4, 63)[0] == 41
    assert seen == [(4, Reg.GOAL_POSITION, 1000), (4, Reg.TORQUE_ENABLE, 1)]


def test_pty_reads_a_custom_baud_rate_too():
    # 250 000 has no termios constant: pyserial sets it through termios2 (BOTHER)
    emu = Emulator("feetech", [EmulatedServo(1, "sts3215")], baud=250_000)
    try:
        port = scs.PortHandler(emu.start_pty())
        ph = scs.PacketHandler(0)
        assert port.setBaudRate(250_000) and ph.ping(port, 1)[1] == scs.COMM_SUCCESS
        assert port.setBaudRate(500_000) and ph.ping(port, 1)[1] == scs.COMM_RX_TIMEOUT
        port.closePort()
    finally:
        emu.stop()


@pytest.mark.parametrize("model", ["ax-12a", "sts3215"])
def test_reg_write_waits_for_action_on_protocol1_framing(model, clock):
    m = SERVOS[model]
    emu = Emulator(m.protocol, [EmulatedServo(i, model) for i in (1, 2)], clock=clock)
    sdk, ph = sdk_for(model)
    port = emu.memory_port()
    goal = m.register(Reg.GOAL_POSITION)
    data = list((300).to_bytes(2, m.byte_order))
    assert ph.regWriteTxRx(port, 1, goal.address, 2, data) == (sdk.COMM_SUCCESS, 0)
    assert ph.regWriteTxRx(port, 2, goal.address, 2, data) == (sdk.COMM_SUCCESS, 0)
    assert emu.servos[1].goal_tick != 300
    assert ph.action(port, 1) == sdk.COMM_SUCCESS
    assert (emu.servos[1].goal_tick, emu.servos[2].goal_tick) != (300, 300)
    assert emu.servos[1].goal_tick == 300
    ph.action(port, 0xFE)
    assert emu.servos[2].goal_tick == 300
