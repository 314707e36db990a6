"""Property tests of the host's reply parsers (issue 25): whatever bytes come back, the bus
raises gaitbot's own one-line ``ServoError`` or returns a value; never an exception from
inside the SDK (a checksum-valid status without data made ``bus.ping`` raise IndexError)."""

from __future__ import annotations

import threading

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gaitbot.servo.bus import ServoError, open_bus
from gaitbot.servo.catalog import Protocol, Reg
from gaitbot.servo.emulator import packets

FAST = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
MODELS = {Protocol.DXL2: "xl430-w250", Protocol.DXL1: "ax-12a", Protocol.FEETECH: "sts3215"}


class ScriptedLine:
    """The far end of an in-memory port that answers every request with the next scripted bytes
    (what a faulty servo, a foreign device or a noisy line might send)."""

    def __init__(self, protocol: Protocol, replies: list[bytes]) -> None:
        self.protocol, self.baud, self.replies = protocol, 1_000_000, list(replies)
        self.late_sent = threading.Event()

    def receive(self, data: bytes, *, host_baud=None):
        return [(0.0, self.replies.pop(0))] if self.replies else []

    def reset_partial(self) -> None:
        pass


def status(protocol: Protocol):
    """A checksum-valid status packet with any id, error byte and data (often none at all)."""
    ids = st.sampled_from([1, 2, 0xFE, 0])
    data = st.binary(max_size=6)
    err = st.integers(0, 255)
    if protocol is Protocol.DXL2:
        return st.tuples(ids, err, data).map(lambda t: packets.p2_status(*t))
    return st.tuples(ids, err.map(lambda e: e & 0x7F), data).map(lambda t: packets.p1_packet(*t))


def replies(protocol: Protocol):
    one = st.one_of(status(protocol), st.binary(max_size=20),
                    status(protocol).map(lambda b: b[:-1]))  # cut short
    return st.lists(st.lists(one, max_size=3).map(b"".join), min_size=1, max_size=6)


def _check(fn) -> None:
    try:
        fn()
    except ServoError as exc:
        assert "\n" not in str(exc)


@FAST
@given(st.data())
def test_every_reply_is_a_value_or_a_one_line_servo_error(data):
    protocol = data.draw(st.sampled_from(list(Protocol)))
    script = data.draw(replies(protocol))
    from gaitbot.servo.emulator.transports import memory_port

    line = ScriptedLine(protocol, script)
    bus = open_bus(protocol=protocol, baud=1_000_000, servos={1: MODELS[protocol], 2: MODELS[protocol]},
                   port_handler=memory_port(line), latency_ms=0.0)
    with bus:
        _check(lambda: bus.ping(1))
        _check(lambda: bus.read(1, Reg.PRESENT_POSITION))
        _check(lambda: bus.read_health(1))
        if protocol is not Protocol.DXL1:
            _check(lambda: bus.sync_read(Reg.PRESENT_POSITION, [1, 2]))
        _check(lambda: bus.scan(range(1, 3)))


def test_a_checksum_valid_status_without_data_is_a_servo_error_not_an_index_error():
    """The issue's case: P1 and Feetech ping answered by a bare status (no model number)."""
    from gaitbot.servo.emulator.transports import memory_port

    for protocol in (Protocol.DXL1, Protocol.FEETECH):
        bare = packets.p1_packet(1, 0)
        line = ScriptedLine(protocol, [bare, bare])
        bus = open_bus(protocol=protocol, baud=1_000_000, port_handler=memory_port(line), latency_ms=0.0)
        try:
            bus.ping(1)
        except ServoError as exc:
            assert "reply" in str(exc) and "\n" not in str(exc)
        else:
            raise AssertionError(f"{protocol.value}: a ping without a model number passed")
        line.replies = [bare] * 3
        assert bus.scan([1]) == {}
