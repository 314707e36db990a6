"""Property tests of the host's board-link parsers (issue 25): FrameReader, Hello, Status and
the NAK reason never raise anything but gaitbot's ``BoardError``; a frame cut short is dropped
after the firmware's 50 ms frame timeout, as the firmware drops it."""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gaitbot.board.link import BoardError, FrameReader, Hello, Status, encode_frame, reason_text
from gaitbot.board_protocol import LINK_TIMEOUT_MS, Reason

FAST = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])


class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


@FAST
@given(st.lists(st.binary(max_size=80), max_size=8), st.lists(st.floats(0, 0.2), max_size=8))
def test_any_stream_never_raises_and_yields_only_crc_valid_frames(chunks, gaps):
    clock = Clock()
    reader = FrameReader(clock)
    for k, chunk in enumerate(chunks):
        clock.now += gaps[k] if k < len(gaps) else 0.0
        for f in reader.feed(chunk):
            assert encode_frame(f.seq, f.cmd, f.payload) in b"".join(chunks)


@FAST
@given(st.binary(max_size=6).filter(lambda b: b.startswith(b"\xa5") or not b), st.integers(0, 255),
       st.binary(max_size=30))
def test_a_frame_cut_short_is_dropped_after_the_timeout(stray, seq, payload):
    clock = Clock()
    reader = FrameReader(clock)
    assert reader.feed(stray + b"\xa5\x40") == []  # the start of a 64-byte frame that never comes
    clock.now += (LINK_TIMEOUT_MS + 1) / 1000.0
    frame = encode_frame(seq, 0x81, payload)
    assert reader.feed(frame) == [(seq, 0x81, payload)]
    assert reader.feed(frame) == [(seq, 0x81, payload)]  # and every later one


def test_within_the_timeout_a_frame_may_come_in_pieces():
    clock = Clock()
    reader = FrameReader(clock)
    frame = encode_frame(3, 0x82, b"abc")
    assert reader.feed(frame[:4]) == []
    clock.now += (LINK_TIMEOUT_MS - 5) / 1000.0
    assert reader.feed(frame[4:]) == [(3, 0x82, b"abc")]


@FAST
@given(st.binary(max_size=80))
def test_hello_and_status_parse_or_raise_board_error(data):
    for parse in (Hello.parse, Status.parse):
        try:
            parse(data)
        except BoardError as exc:
            assert "\n" not in str(exc)


@given(st.one_of(st.none(), st.integers(-5, 300)))
def test_any_nak_reason_has_words(code):
    text = reason_text(code)
    assert text and "\n" not in text
    if code in {r.value for r in Reason}:
        assert "unknown" not in text
