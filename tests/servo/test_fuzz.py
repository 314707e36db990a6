"""The emulator's parsers fuzzed: random and mutated packets never raise and a corrupt
packet never gets a reply."""

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gaitbot.servo.catalog import Protocol
from gaitbot.servo.emulator import EmulatedServo, Emulator, packets

FAST = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
MODELS = {Protocol.DXL2: "xl430-w250", Protocol.DXL1: "ax-12a", Protocol.FEETECH: "sts3215"}
PROTOCOLS = st.sampled_from(list(MODELS))


def emulator(protocol):
    return Emulator(protocol, [EmulatedServo(i, MODELS[protocol]) for i in (1, 2, 3)])


def instruction(protocol):
    """A valid instruction packet (bytes) for ``protocol`` that every servo answers."""
    p2 = protocol is Protocol.DXL2
    ids = st.sampled_from([1, 2, 3])
    addr = st.integers(0, 60)
    ping = ids.map(lambda i: (i, 0x01, b""))
    read = st.tuples(ids, addr, st.integers(1, 4)).map(
        lambda t: (t[0], 0x02, t[1].to_bytes(2 if p2 else 1, "little")
                   + t[2].to_bytes(2 if p2 else 1, "little")))
    # (at most 3 bytes: on the X series byte 68 is Status Return Level, and 0 there silences replies)
    write = st.tuples(ids, st.binary(min_size=1, max_size=3)).map(
        lambda t: (t[0], 0x03, (65 if p2 else 25).to_bytes(2 if p2 else 1, "little") + t[1]))
    build = packets.p2_packet if p2 else packets.p1_packet
    return st.one_of(ping, read, write).map(lambda t: build(*t))


@FAST
@given(PROTOCOLS, st.binary(max_size=300))
def test_random_bytes_never_raise(protocol, data):
    emu = emulator(protocol)
    emu.receive(data)
    emu.reset_partial()
    for chunk in (data[i:i + 7] for i in range(0, len(data), 7)):
        emu.receive(chunk)


@FAST
@given(st.data())
def test_any_single_byte_error_gets_no_reply(data):
    protocol = data.draw(PROTOCOLS)
    good = data.draw(instruction(protocol))
    length_at = (5, 6) if protocol is Protocol.DXL2 else (3,)
    # Every byte but the length field (whose change moves the checksum: see below).
    pos = data.draw(st.sampled_from([i for i in range(len(good)) if i not in length_at]))
    flip = data.draw(st.integers(1, 255))
    bad = bytearray(good)
    bad[pos] ^= flip
    emu = emulator(protocol)
    assert emu.receive(bytes(good)), "the good packet must be answered"
    emu = emulator(protocol)
    assert emu.receive(bytes(bad)) == []
    emu.reset_partial()
    assert emu.receive(bytes(good)), "the next good packet is answered again"


@FAST
@given(st.data())
def test_truncated_or_prefixed_packets(data):
    protocol = data.draw(PROTOCOLS)
    good = data.draw(instruction(protocol))
    cut = data.draw(st.integers(0, len(good) - 1))
    junk = data.draw(st.binary(max_size=40).filter(lambda b: b"\xff\xff" not in b))
    emu = emulator(protocol)
    assert emu.receive(good[:cut]) == []
    emu.reset_partial()
    # garbage on the line before a good packet: the parser finds the packet after it
    replies = emu.receive(junk + good)
    assert len(replies) == 1


@FAST
@given(st.data())
def test_a_changed_length_never_raises_and_only_answers_valid_frames(data):
    """A changed length moves where the checksum is read; P1's 8-bit sum can then match by
    chance (1 in 256), so the check here is: no exception, and every reply answers a frame
    that is itself valid by the protocol's rule."""
    protocol = data.draw(PROTOCOLS)
    good = data.draw(instruction(protocol))
    at = 5 if protocol is Protocol.DXL2 else 3
    bad = bytearray(good)
    bad[at] = data.draw(st.integers(0, 255))
    tail = data.draw(st.binary(max_size=20))
    parser = packets.P2Parser() if protocol is Protocol.DXL2 else packets.P1Parser()
    stream = bytes(bad) + tail
    for inst in parser.feed(stream):
        # a frame with a correct checksum, byte for byte as it was on the wire
        rebuilt = (packets.p2_packet if protocol is Protocol.DXL2 else packets.p1_packet)(
            inst.servo_id, inst.instruction, inst.params)
        assert rebuilt in stream
    emulator(protocol).receive(stream)
