"""The firmware link's frames and the board's replies (``firmware/PROTOCOL.md``).

A frame is ``A5 len seq cmd payload crc_lo crc_hi``, the CRC-16 over len..payload: the one
CRC-16 in gaitbot (Dynamixel Protocol 2.0's, ``gaitbot.servo.emulator.packets.crc16``).
``encode_frame`` makes one, ``FrameReader`` splits a byte stream into them, ``Hello`` and
``Status`` parse the answers to ``hello`` and ``status`` (layout from ``gaitbot.board_protocol``,
generated from ``firmware/protocol.toml``). ``BoardError`` is every board refusal.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable, NamedTuple

from gaitbot.board_protocol import (
    FAULT_TEXT,
    LINK_MAX_PAYLOAD,
    LINK_OVERHEAD,
    LINK_START,
    LINK_TIMEOUT_MS,
    PLAY_STATES,
    REASON_TEXT,
    STATUS_FIELDS,
    STORE_STATES,
    Fault,
    Reason,
)
from gaitbot.errors import GaitbotError
from gaitbot.servo.emulator.packets import crc16


class BoardError(GaitbotError):
    """The board refused a command, did not answer, or a gait table is invalid."""


def encode_frame(seq: int, cmd: int, payload: bytes = b"") -> bytes:
    """``A5 len seq cmd payload crc_lo crc_hi``, the CRC over len..payload."""
    if not 0 <= seq <= 255 or not 0 <= cmd <= 255:
        raise ValueError(f"seq {seq} / cmd {cmd}: expected bytes 0..255")
    if len(payload) > LINK_MAX_PAYLOAD:
        raise ValueError(f"payload: {len(payload)} bytes, at most {LINK_MAX_PAYLOAD}")
    body = bytes((len(payload), seq, cmd)) + bytes(payload)
    return bytes((LINK_START,)) + body + crc16(body).to_bytes(2, "little")


class Frame(NamedTuple):
    """One frame read from the link."""

    seq: int
    cmd: int
    payload: bytes


class FrameReader:
    """Splits a byte stream into frames; bytes outside frames and damaged frames are skipped.

    As the firmware does, a frame whose next byte comes more than ``LINK_TIMEOUT_MS`` (50 ms)
    after the one before is dropped: a stray ``A5 40`` (the start of a 64-byte frame that never
    comes) would otherwise swallow every later reply. ``clock``: seconds now (a test passes its own).
    """

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self._buf = bytearray()
        self.dropped = 0  # frames dropped for a bad CRC or length, or cut short
        self._clock = clock
        self._last_s = clock()

    def feed(self, data: bytes) -> list[Frame]:
        """Add received bytes (may be empty: the line was idle); return the whole frames now
        complete, in order."""
        now = self._clock()
        stale = len(self._buf) if self._buf and now - self._last_s > LINK_TIMEOUT_MS / 1000.0 else 0
        if data:
            self._last_s = now
        self._buf += data
        out: list[Frame] = []
        while True:
            start = self._buf.find(LINK_START)
            if start < 0:
                self._buf.clear()
                return out
            del self._buf[:start]
            stale = max(0, stale - start)
            if stale:  # a frame begun before a silence longer than the firmware's timeout
                self.dropped += 1
                del self._buf[:1]
                stale -= 1
                continue
            if len(self._buf) < 2:
                return out
            n = self._buf[1]
            if n > LINK_MAX_PAYLOAD:
                self.dropped += 1
                del self._buf[:1]
                continue
            if len(self._buf) < n + LINK_OVERHEAD:
                return out
            body = bytes(self._buf[1:4 + n])
            crc = int.from_bytes(self._buf[4 + n:6 + n], "little")
            if crc16(body) != crc:
                self.dropped += 1
                del self._buf[:1]
                continue
            out.append(Frame(seq=body[1], cmd=body[2], payload=body[3:]))
            del self._buf[:n + LINK_OVERHEAD]


def reason_text(code: int | None) -> str:
    """What the board's reason ``code`` means, in words; a code this gaitbot does not know
    (a newer firmware) is named as such instead of raising."""
    try:
        r = Reason(code)
    except ValueError:
        return f"reason code {code}, unknown to this gaitbot (update gaitbot or the firmware)"
    return REASON_TEXT.get(r, r.name.lower())


# --- replies ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class Hello:
    """The board's answer to ``hello``."""

    link_version: int
    firmware: str
    max_joints: int
    max_poses: int
    max_table_bytes: int
    chunk_max: int
    board: str

    @classmethod
    def parse(cls, d: bytes) -> "Hello":
        if len(d) < 10 or len(d) < 10 + d[9]:
            raise BoardError(f"hello: a {len(d)}-byte answer is too short; is this a gaitbot board?")
        return cls(link_version=d[0], firmware=f"{d[1]}.{d[2]}.{d[3]}", max_joints=d[4], max_poses=d[5],
                   max_table_bytes=int.from_bytes(d[6:8], "little"), chunk_max=d[8],
                   board=d[10:10 + d[9]].decode("ascii", "replace"))


# Fields after "ramped" came later: an older firmware's shorter reply reads them as 0.
_STATUS_MIN_BYTES = next(at for name, at, _ in STATUS_FIELDS if name == "ramped")


@dataclass(frozen=True)
class Status:
    """The board's answer to ``status`` (layout: firmware/protocol.toml ``[[status]]``)."""

    state: str            # "idle" or "playing"
    stored: str           # "none", "ok" or "corrupt"
    gait_crc: int
    n_joints: int
    n_poses: int
    pose_ms: int
    pose: int
    last_error: str
    uptime_ms: int
    switches: int
    staged: int
    stage_total: int
    generation: int
    packets_sent: int
    ramped: bool          # the last start read the present pose and ramped from it
    fault: str = "none"   # why the fault watch stopped the gait: "none", "hw_error", "stall", "silent"
    fault_id: int = 0     # the servo it is about

    @classmethod
    def parse(cls, d: bytes) -> "Status":
        if len(d) < _STATUS_MIN_BYTES:
            raise BoardError(f"status: a {len(d)}-byte answer is too short; update gaitbot or the firmware")
        raw = {name: int.from_bytes(d[at:at + size], "little") for name, at, size in STATUS_FIELDS}
        try:
            last = Reason(raw["last_error"]).name.lower()
        except ValueError:
            last = f"code {raw['last_error']}"
        try:
            fault = Fault(raw["fault"]).name.lower()
        except ValueError:
            fault = f"code {raw['fault']}"
        fields = dict(raw, fault=fault, state=PLAY_STATES.get(raw["state"], f"state {raw['state']}"),
                      stored=STORE_STATES.get(raw["stored"], f"state {raw['stored']}"), last_error=last,
                      ramped=bool(raw["ramped"]))
        return cls(**{k: fields[k] for k in cls.__dataclass_fields__})

    def fault_text(self) -> str:
        """Why the board stopped the gait by itself, in words ("" when it did not)."""
        if self.fault == "none":
            return ""
        try:
            words = FAULT_TEXT[Fault[self.fault.upper()]]
        except KeyError:
            words = f"fault {self.fault}"
        return f"servo {self.fault_id} {words}; the board sent the stand pose, then torque off"

    def describe(self) -> str:
        """One line for a person."""
        if self.stored == "ok":
            gait = (f"gait {self.n_joints} joints × {self.n_poses} poses of {self.pose_ms} ms "
                    f"(crc {self.gait_crc:04x}, generation {self.generation})")
        elif self.stored == "corrupt":
            gait = "stored gait corrupt: upload again"
        else:
            gait = "no gait stored: run `gaitbot upload`"
        play = f"playing pose {self.pose}" if self.state == "playing" else self.state
        if self.state == "playing" and self.ramped:
            play += " (ramped from the present pose)"
        if self.fault != "none":
            play += f"; stopped by the fault watch: {self.fault_text()}"
        return f"{play}; {gait}; up {self.uptime_ms / 1000:.1f} s, {self.packets_sent} packets sent"


