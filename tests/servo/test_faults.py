"""Every injected fault is reported by the bus API as a clear ServoError, and the next
transaction after it succeeds, over both transports."""

import pytest
from servo_helpers import IDS

from gaitbot.servo.bus import ServoError, open_bus
from gaitbot.servo.catalog import SERVOS, Reg
from gaitbot.servo.emulator import EmulatedServo, Emulator

MODELS = ["xl430-w250", "ax-12a", "sts3215", "scs0009"]
NO_REPLY = ("There is no status packet", "powered and cabled")
GARBLED = ("Incorrect status packet", "garbled")
FAULTS = {
    "absent": (lambda emu: emu.servos[3].set_absent(), lambda emu: emu.servos[3].set_absent(False),
               NO_REPLY),
    "silent": (lambda emu: emu.servos[3].silence(1), None, NO_REPLY),
    "corrupt": (lambda emu: emu.servos[3].corrupt(1), None, GARBLED),
    "late": (lambda emu: emu.servos[3].delay(1, 0.1), None, NO_REPLY),
    "echo": (lambda emu: setattr(emu, "echo", True), lambda emu: setattr(emu, "echo", False),
             ("our own request", "echoes")),
}


@pytest.fixture(params=["memory", "pty"])
def rig(request):
    def build(model):
        m = SERVOS[model]
        emu = Emulator(m.protocol, [EmulatedServo(i, model, position_tick=100 + i) for i in IDS])
        if request.param == "memory":
            bus = open_bus(protocol=m.protocol, port_handler=emu.memory_port(), latency_ms=1,
                           servos={i: model for i in IDS})
        else:
            bus = open_bus(emu.start_pty(), protocol=m.protocol, servos={i: model for i in IDS})
        request.addfinalizer(emu.stop)
        request.addfinalizer(bus.close)
        return emu, bus, request.param
    return build


def _wait_late_reply(emu, transport):
    if transport == "pty":  # let the late reply reach the wire before the next request
        assert emu.late_sent.wait(2.0)


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("fault", list(FAULTS))
def test_single_read_fault_is_reported_then_the_next_read_succeeds(rig, model, fault):
    emu, bus, transport = rig(model)
    inject, undo, (said, fix) = FAULTS[fault]
    inject(emu)
    with pytest.raises(ServoError) as info:
        bus.read(3, Reg.PRESENT_POSITION)
    e = info.value
    assert e.servo_id == 3 and e.operation == "read present_position"
    assert said in str(e) and fix in str(e) and "\n" not in str(e)
    if undo:
        undo(emu)
    if fault == "late":
        _wait_late_reply(emu, transport)
    assert bus.read(3, Reg.PRESENT_POSITION) == 103
    assert bus.read(4, Reg.PRESENT_POSITION) == 104


@pytest.mark.parametrize("model", ["xl430-w250", "sts3215"])
@pytest.mark.parametrize("fault", ["absent", "corrupt", "late"])
def test_sync_read_fault_names_the_servo_then_recovers(rig, model, fault):
    emu, bus, transport = rig(model)
    inject, undo, (said, _) = FAULTS[fault]
    inject(emu)
    with pytest.raises(ServoError) as info:
        bus.sync_read(Reg.PRESENT_POSITION, IDS)
    assert info.value.servo_id == 3 and said in str(info.value)
    if undo:
        undo(emu)
    if fault == "late":
        _wait_late_reply(emu, transport)
    assert bus.sync_read(Reg.PRESENT_POSITION, IDS) == {i: 100 + i for i in IDS}


@pytest.mark.parametrize("model", MODELS)
def test_hardware_errors_are_reported_in_words(rig, model):
    emu, bus, _ = rig(model)
    names = list(SERVOS[model].error_bits.values())
    for name in ("overload", "overheating", "input voltage"):
        assert name in names
        emu.servos[5].inject_error(name)
        assert name in bus.read_health(5).errors
        with pytest.raises(ServoError, match=f"servo 5: enable torque failed.*{name}"):
            bus.set_torque([5], True)
        emu.servos[5].clear_errors()
        assert bus.read_health(5).ok
    with pytest.raises(Exception, match="has no hardware error 'melted'; it has"):
        emu.servos[5].inject_error("melted")
