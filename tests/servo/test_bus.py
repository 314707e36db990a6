"""The bus API over the emulator's in-memory port, for every catalog model."""

import threading

import pytest
from servo_helpers import ALL_MODELS, IDS, VirtualClock, make

from gaitbot.errors import GaitbotError
from gaitbot.servo.bus import Health, ServoError, open_bus
from gaitbot.servo.catalog import SERVOS, CatalogError, Protocol, Reg
from gaitbot.servo.emulator import EmulatedServo, Emulator


@pytest.mark.parametrize("model", ALL_MODELS)
def test_ping_scan_torque_sync_and_health(model):
    clock = VirtualClock()
    emu, bus = make(model, clock=clock)
    m = SERVOS[model]
    assert bus.ping(5) == m.model_number
    assert bus.scan(range(0, 12)) == {i: m.model_number for i in IDS}
    bus.set_torque(IDS, True)
    assert all(s.torque_enabled for s in emu.servos.values())
    targets = {i: 50 * i + 7 for i in IDS}
    wire_s = bus.sync_write(Reg.GOAL_POSITION, targets)
    assert {i: s.goal_tick for i, s in emu.servos.items()} == targets
    assert wire_s > 0
    clock.advance(10.0)
    assert bus.sync_read("present_position", IDS) == targets
    assert bus.read(3, "goal_position") == targets[3]
    emu.servos[2].set_present(temperature_c=47, voltage_v=m.nominal_voltage_v - 0.5)
    h = bus.read_health(2)
    assert isinstance(h, Health) and h.ok
    assert (h.temperature_c, h.voltage_v, h.error_bits, h.errors) == \
        (47.0, round(m.nominal_voltage_v - 0.5, 3), 0, [])
    bus.set_torque(IDS, False)
    assert not any(s.torque_enabled for s in emu.servos.values())


def test_signed_values_are_decoded_per_model():
    emu, bus = make("xl430-w250", (1,))
    emu.servos[1].motion = None  # the default motion model keeps velocity 0 at rest
    emu.servos[1].set_present(velocity=-25, load=-300)
    assert bus.read(1, Reg.PRESENT_VELOCITY) == -25
    assert bus.read_health(1).load_pct == -30.0
    emu, bus = make("sts3215", (1,))
    bus.write(1, "goal_speed", -300)  # sign-magnitude, bit 15
    assert emu.servos[1].memory[46:48] == (300 | 0x8000).to_bytes(2, "little")
    assert bus.read(1, "goal_speed") == -300
    emu, bus = make("scs0009", (1,))
    bus.write(1, "goal_position", 0x0123)
    assert emu.servos[1].memory[42:44] == b"\x01\x23"  # big-endian


def test_xm430_load_is_its_current_as_percent_of_stall_current():
    emu, bus = make("xm430-w350", (1,))
    emu.servos[1].set_present(load=428)  # 428 × 2.69 mA = 1.151 A of 2.3 A stall
    assert bus.read_health(1).load_pct == pytest.approx(50.06, abs=0.01)


def test_sync_read_on_protocol1_is_one_read_per_servo():
    emu, bus = make("ax-12a")
    before = emu.stats["packets"]
    assert bus.sync_read("present_position", IDS) == {i: 512 for i in IDS}
    assert emu.stats["packets"] - before == len(IDS)


def test_hardware_alert_is_health_and_blocks_torque_but_not_reads():
    emu, bus = make("xl430-w250")
    emu.servos[4].inject_error("overload")
    assert bus.read(4, "present_position") == 2048  # the servo still answers
    h = bus.read_health(4)
    assert not h.ok and h.errors == ["overload"] and h.error_bits == 32
    with pytest.raises(ServoError, match="servo 4: enable torque failed.*overload.*reboot") as info:
        bus.set_torque(IDS, True)
    assert info.value.servo_id == 4
    assert not any(s.torque_enabled for s in emu.servos.values()), "none left driving"


def test_ax12_hardware_bits_come_from_the_status_byte():
    emu, bus = make("ax-12a", (1,))
    emu.servos[1].inject_error("overheating")
    assert bus.read_health(1).errors == ["overheating"]


def test_bad_requests_name_the_problem_and_the_fix():
    emu, bus = make("xl430-w250", (1, 2))
    with pytest.raises(ServoError, match="present_position is read-only on xl430-w250"):
        bus.write(1, "present_position", 3)
    with pytest.raises(ServoError, match=r"expected an int in 0\.\.255"):
        bus.write(1, "torque_enable", 300)
    with pytest.raises(ServoError, match="this bus knows servos 1, 2; add 9 to servos="):
        bus.read(9, "present_position")
    with pytest.raises(ValueError, match="valid registers"):
        bus.read(1, "present_positon")
    with pytest.raises(ServoError, match="give a servo id as an int in 0..252 \\(dynamixel2\\)"):
        bus.ping(300)
    with pytest.raises(ServoError, match="refused the instruction") as info:
        bus.write(1, "goal_position", 4096)  # beyond the max position limit
    assert "Data Limit" in info.value.sdk_message or "limit" in info.value.sdk_message.lower()
    with pytest.raises(CatalogError, match="valid protocols: dynamixel1, dynamixel2, feetech"):
        open_bus(protocol="dxl", port_handler=emu.memory_port())
    with pytest.raises(ServoError, match="sts3215 speaks feetech, this bus dynamixel2"):
        open_bus(protocol="dynamixel2", port_handler=emu.memory_port(), servos={1: "sts3215"})
    with pytest.raises(ServoError, match="not both"):
        open_bus("/dev/null", protocol="dynamixel2", port_handler=emu.memory_port())
    with pytest.raises(ServoError, match="refused it"):
        open_bus(protocol="dynamixel2", port_handler=emu.memory_port(), baud=12345)


def test_a_missing_port_is_one_line_with_the_fix():
    with pytest.raises(GaitbotError) as info:
        open_bus("/dev/ttyUSB_nothing_here", protocol="dynamixel2")
    msg = str(info.value)
    assert "\n" not in msg and "/dev/ttyUSB_nothing_here" in msg and "gaitbot ports" in msg


def test_servo_error_is_one_line_with_its_parts():
    emu, bus = make("xl430-w250", (1,))
    emu.servos[1].set_absent()
    with pytest.raises(ServoError) as info:
        bus.read(1, "present_temperature")
    e = info.value
    assert (e.servo_id, e.operation) == (1, "read present_temperature")
    assert e.sdk_message == "[TxRxResult] There is no status packet!"
    assert str(e).startswith("servo 1: read present_temperature failed: [TxRxResult] There is no")
    assert "baud rate (1000000)" in str(e) and "\n" not in str(e)


def test_mixed_models_sync_where_they_share_the_register():
    emu = Emulator("dynamixel2", [EmulatedServo(1, "xl430-w250"), EmulatedServo(2, "xm430-w350"),
                                  EmulatedServo(3, "xl-320")])
    bus = open_bus(protocol="dynamixel2", port_handler=emu.memory_port(), latency_ms=1,
                   servos={1: "xl430-w250", 2: "xm430-w350", 3: "xl-320"})
    assert bus.sync_read("present_position", [1, 2]) == {1: 2048, 2: 2048}
    with pytest.raises(ServoError, match="different addresses.*xl-320 @37"):
        bus.sync_read("present_position", [1, 3])


def test_empty_servos_means_the_protocols_default_model():
    emu, _ = make("sts3215", (1,))
    bus = open_bus(protocol=Protocol.FEETECH, port_handler=emu.memory_port(), latency_ms=1)
    assert bus.model(1).name == "sts3215" and bus.read(1, "present_position") == 2048


def test_context_manager_closes_the_port_it_opened_and_refuses_after():
    emu, _ = make("xl430-w250", (1,))
    path = emu.start_pty()
    try:
        with open_bus(path, protocol="dynamixel2") as bus:
            assert bus.ping(1) == 1060
            port = bus._port
        assert not port.is_open
        with pytest.raises(ServoError, match="the bus is closed"):
            bus.ping(1)
    finally:
        emu.stop()


def test_threads_share_one_bus_without_port_busy():
    emu, bus = make("xl430-w250")
    errors = []

    def worker(sid):
        try:
            for _ in range(60):
                assert bus.read(sid, "present_position") == 2048
                bus.write(sid, "led", 1)
        except Exception as exc:  # collected and asserted below
            errors.append(exc)

    threads = [threading.Thread(target=worker, args=(i,)) for i in (1, 2, 3, 4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []


def test_a_port_that_fails_is_a_port_error_and_an_oserror():
    from gaitbot.servo.bus import PortError

    emu, bus = make("xl430-w250", (1,))

    def unplugged(data):
        raise OSError(5, "Input/output error")

    bus._port.ser.write = unplugged
    with pytest.raises(OSError) as info:
        bus.read(1, "present_position")
    e = info.value
    assert isinstance(e, PortError) and isinstance(e, GaitbotError)
    assert not isinstance(e, ServoError)  # no servo is to blame: callers tell the two apart
    assert str(e).startswith("servo 1: read present_position failed: OSError: [Errno 5] Input/output error")
    assert "plug it back in" in str(e) and "\n" not in str(e)


def test_termios_error_is_a_port_error_too():
    """tcflush on a vanished pty raises termios.error, which is not an OSError."""
    import termios

    from gaitbot.servo.bus import PortError

    emu, bus = make("xl430-w250", (1,))

    def vanished():
        raise termios.error(5, "Input/output error")

    bus._port.ser.reset_input_buffer = vanished
    with pytest.raises(PortError) as info:
        bus.read(1, "present_position")
    assert "termios.error: [Errno 5] Input/output error" in str(info.value)
    assert info.value.exit_code == 1
    bus.close()  # closing a dead port does not raise either


def test_a_reply_already_waiting_past_the_deadline_is_not_a_timeout():
    """A process descheduled past the reply deadline finds the reply waiting: read it, once."""
    import time

    from gaitbot.servo.wire import GuardedPort

    class Port:  # a port with bytes waiting (the reply came while we were not running)
        waiting = 6

        def getBytesAvailable(self):
            return self.waiting

        def getBaudRate(self):
            return 1_000_000

    port = Port()
    g = GuardedPort(port, latency_ms=0.0)
    g.setPacketTimeoutMillis(0.0)
    time.sleep(0.002)
    assert not g.isPacketTimeout()  # past the deadline, but the reply is there
    port.waiting = 0
    deadline = time.monotonic() + 1.0
    while not g.isPacketTimeout():  # the grace is short and given once
        assert time.monotonic() < deadline
    port.waiting = 6
    assert g.isPacketTimeout()


@pytest.mark.parametrize("model", ["xl430-w250", "sts3215", "ax-12a"])
def test_a_late_reply_to_an_earlier_read_is_not_taken_for_this_one(model):
    """The SDKs slice a reply's data by the size asked for (a short reply lends its checksum):
    a late 1-byte temperature reply arriving after the input was discarded would pass for
    a 2- or 4-byte position. The bus checks each reply's own length; a retry gets the right value."""
    emu, bus = make(model, (1,))
    here = emu.servos[1].get("present_position")
    size = bus.model(1).register("present_position").size
    bus.read(1, "present_temperature")
    stale = bytes(bus._wire.received)  # a temperature status packet, as the servo sends it
    ser = bus._port.ser
    send = ser.write
    late = [stale]

    def send_and_the_late_reply_lands_first(data):
        n = send(data)
        if late:
            ser._rx[:0] = late.pop()
        return n

    ser.write = send_and_the_late_reply_lands_first
    with pytest.raises(ServoError, match=f"held (1 data bytes|3 bytes), not {size}"):  # 3: 1 + the CRC
        bus.read(1, "present_position")
    late.append(stale)
    assert bus.read(1, "present_position", num_retry=1) == here and bus.retries == 1
    if emu.protocol.value != "dynamixel1":  # a sync read checks every servo's reply too
        late.append(stale)
        with pytest.raises(ServoError, match="servo 1: sync read present_load.*held 1 data bytes, not 2"):
            bus.sync_read("present_load", [1])
