"""Servo-side framing: instruction packets in (a byte stream parser), status packets out.

Written from the protocols' documentation, independently of the SDKs (which the tests use
as the other side, so a mistake on either side shows):

* Dynamixel Protocol 2.0: ``FF FF FD 00 | id | len_lo len_hi | inst | params | crc_lo crc_hi``;
  ``len`` counts inst + params + CRC, after stuffing. CRC-16 (polynomial 0x8005, initial 0,
  not reflected) over everything before the CRC. Stuffing: inside inst..params each
  ``FF FF FD`` gets an extra ``FD``.
  https://emanual.robotis.com/docs/en/dxl/protocol2/
* Dynamixel Protocol 1.0 and Feetech SCS/STS: ``FF FF | id | len | inst | params | chk``;
  ``len`` = params + 2, ``chk = ~(id + len + inst + Σparams) & 0xFF``.
  https://emanual.robotis.com/docs/en/dxl/protocol1/

A parser never raises and never yields a packet whose CRC/checksum fails: it drops one byte
and looks for the next header. A packet cut short stays buffered until ``reset()`` (the
transport calls it after an idle gap, as a servo's inter-byte timeout would).
"""

from __future__ import annotations

from dataclasses import dataclass

BROADCAST_ID = 0xFE
P2_MAX_LENGTH = 1024  # longest len field accepted (the SDK's largest packet is 1 kB)


@dataclass(frozen=True)
class Instruction:
    """One instruction packet as a servo sees it: ``params`` are un-stuffed."""

    servo_id: int
    instruction: int
    params: bytes


def _crc_table() -> list[int]:
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return table


_CRC_TABLE = _crc_table()


def crc16(data: bytes | bytearray) -> int:
    """Protocol 2.0 CRC-16 of ``data`` (check value of ``b"123456789"``: 0xFEE8)."""
    crc = 0
    for b in data:
        crc = ((crc << 8) & 0xFFFF) ^ _CRC_TABLE[((crc >> 8) ^ b) & 0xFF]
    return crc


def stuff(payload: bytes) -> bytes:
    """Protocol 2.0 byte stuffing of inst..params: ``FF FF FD`` -> ``FF FF FD FD``."""
    if b"\xff\xff\xfd" not in payload:
        return bytes(payload)
    out = bytearray()
    for b in payload:
        out.append(b)
        if b == 0xFD and out[-3:-1] == b"\xff\xff" and len(out) >= 3:
            out.append(0xFD)
    return bytes(out)


def unstuff(payload: bytes) -> bytes:
    """Undo ``stuff``: ``FF FF FD FD`` -> ``FF FF FD``."""
    if b"\xff\xff\xfd" not in payload:
        return bytes(payload)
    out = bytearray()
    i = 0
    while i < len(payload):
        b = payload[i]
        out.append(b)
        if b == 0xFD and out[-3:-1] == b"\xff\xff" and len(out) >= 3 and \
                i + 1 < len(payload) and payload[i + 1] == 0xFD:
            i += 1  # skip the stuffed FD
        i += 1
    return bytes(out)


def p2_packet(servo_id: int, instruction: int, params: bytes = b"") -> bytes:
    """A whole Protocol 2.0 packet (stuffed, with CRC)."""
    body = stuff(bytes([instruction]) + bytes(params))
    length = len(body) + 2
    head = bytes([0xFF, 0xFF, 0xFD, 0x00, servo_id, length & 0xFF, length >> 8]) + body
    crc = crc16(head)
    return head + bytes([crc & 0xFF, crc >> 8])


def p2_status(servo_id: int, error: int, data: bytes = b"") -> bytes:
    """A Protocol 2.0 status packet: instruction 0x55, then the error byte, then ``data``."""
    return p2_packet(servo_id, 0x55, bytes([error]) + bytes(data))


def p1_packet(servo_id: int, instruction: int, params: bytes = b"") -> bytes:
    """A whole Protocol 1.0 / Feetech packet with checksum (a status packet carries the error
    byte where an instruction packet carries the instruction)."""
    params = bytes(params)
    body = bytes([servo_id, len(params) + 2, instruction]) + params
    return b"\xff\xff" + body + bytes([~sum(body) & 0xFF])


class _Parser:
    """The buffer both parsers share. ``dropped``: bytes thrown away."""

    def __init__(self) -> None:
        self._buf = bytearray()
        self.dropped = 0

    def reset(self) -> None:
        """Forget a packet cut short (after an idle gap on the wire)."""
        self.dropped += len(self._buf)
        self._buf.clear()

    def _drop_one(self) -> None:
        """Skip one byte: a false start, or a packet whose checksum failed."""
        self.dropped += 1
        del self._buf[:1]


class P2Parser(_Parser):
    """Byte stream -> Protocol 2.0 ``Instruction``s. ``dropped``: bytes thrown away."""

    def feed(self, data: bytes) -> list[Instruction]:
        self._buf += data
        out: list[Instruction] = []
        buf = self._buf
        while True:
            start = buf.find(b"\xff\xff\xfd\x00")
            if start < 0:
                keep = 3 if buf.endswith(b"\xff\xff\xfd") else 2 if buf.endswith(b"\xff\xff") \
                    else 1 if buf.endswith(b"\xff") else 0
                self.dropped += len(buf) - keep
                del buf[:len(buf) - keep]
                return out
            if start:
                self.dropped += start
                del buf[:start]
            if len(buf) < 7:
                return out
            length = buf[5] | (buf[6] << 8)
            if length < 3 or length > P2_MAX_LENGTH or buf[4] == 0xFF:
                self._drop_one()
                continue
            total = 7 + length
            if len(buf) < total:
                return out
            crc = buf[total - 2] | (buf[total - 1] << 8)
            if crc16(buf[:total - 2]) != crc:
                self._drop_one()
                continue
            payload = unstuff(bytes(buf[7:total - 2]))
            out.append(Instruction(buf[4], payload[0], payload[1:]))
            del buf[:total]


class P1Parser(_Parser):
    """Byte stream -> Protocol 1.0 / Feetech ``Instruction``s. ``dropped``: bytes thrown away."""

    def feed(self, data: bytes) -> list[Instruction]:
        self._buf += data
        out: list[Instruction] = []
        buf = self._buf
        while True:
            start = buf.find(b"\xff\xff")
            if start < 0:
                keep = 1 if buf.endswith(b"\xff") else 0
                self.dropped += len(buf) - keep
                del buf[:len(buf) - keep]
                return out
            if start:
                self.dropped += start
                del buf[:start]
            if len(buf) < 4:
                return out
            servo_id, length = buf[2], buf[3]
            if servo_id == 0xFF or length < 2:
                self._drop_one()
                continue
            total = 4 + length
            if len(buf) < total:
                return out
            if (~sum(buf[2:total - 1]) & 0xFF) != buf[total - 1]:
                self._drop_one()
                continue
            out.append(Instruction(servo_id, buf[4], bytes(buf[5:total - 1])))
            del buf[:total]
