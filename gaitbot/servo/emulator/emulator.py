"""The emulated bus: servos of one protocol family behind one wire.

``Emulator.receive(data)`` takes the bytes the host sent and returns what goes back, as
``(delay_s, bytes)`` chunks (delay 0: at once; > 0: a late reply). The transports
(``transports``) carry those bytes over an in-memory SDK port or a pseudo-terminal.

Instructions answered:

* Protocol 2.0: ping (and broadcast ping), read, write, reg write, action, reboot, clear
  (multi-turn), factory reset (acknowledged only), sync read, sync write, bulk read, bulk
  write, fast sync read, fast bulk read.
* Protocol 1.0: ping, read, write, reg write, action, reset (acknowledged only), sync write.
  (No sync read, as on the real servos.)
* Feetech SCS/STS: ping (and broadcast ping, which LeRobot's bus uses), read, write, reg
  write, action, sync read, sync write, in the model's byte order.

Broadcast requests get no reply except a broadcast ping (P2, Feetech) and sync/bulk reads.
A servo hears only a host at the rate its Baud Rate register holds (a write to it takes effect
after the status packet, which still goes out at the old rate). Two servos given one id
answer together, as on a real bus: the host gets one garbled packet (``collide``).

Errors as the e-Manuals give them: Protocol 2.0 0x01 result fail (Clear while moving), 0x02
instruction (unknown, or ACTION with nothing registered), 0x04 data range (a value the
register does not accept), 0x05 data length (part of a multi-byte register), 0x06 data limit
(goal outside the position limits), 0x07 access (read-only, EEPROM while torque is on, an
undefined address); Protocol 1.0 bit 0x08 range, 0x02 angle limit, 0x40 instruction. Feetech
servos flag no such errors in the status byte: a refused write is answered without error bits
and not applied (our reading). No frame stops the emulator: an instruction that would raise
inside it is answered with result fail and counted in ``stats["internal_errors"]`` (the fuzz
test keeps that at 0).
"""

from __future__ import annotations

import threading
import time
from typing import Callable, Iterable

from gaitbot.servo import tables
from gaitbot.servo.catalog import CatalogError, Protocol, Reg
from gaitbot.servo.emulator import packets
from gaitbot.servo.emulator.packets import BROADCAST_ID, Instruction
from gaitbot.servo.emulator.servo import ACCESS, FAIL, LENGTH, LIMIT, RANGE, EmulatedServo

PING, READ, WRITE, REG_WRITE, ACTION, RESET, REBOOT, CLEAR = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x08, 0x10
SYNC_READ, SYNC_WRITE, BULK_READ, BULK_WRITE = 0x82, 0x83, 0x92, 0x93
FAST_SYNC_READ, FAST_BULK_READ = 0x8A, 0x9A
_GROUP = (SYNC_WRITE, SYNC_READ, BULK_READ, BULK_WRITE, FAST_SYNC_READ, FAST_BULK_READ)

# Which Status Return Level an instruction's reply needs ("ping": always; "read"; "other").
_KINDS = {PING: "ping", READ: "read", SYNC_READ: "read", BULK_READ: "read",
          FAST_SYNC_READ: "read", FAST_BULK_READ: "read"}

# Status error byte for each refusal kind, per protocol (hardware bits are added on top).
_P2_ERRORS = {"instruction": 0x02, LENGTH: 0x05, RANGE: 0x04, LIMIT: 0x06, ACCESS: 0x07, FAIL: 0x01}
_P1_ERRORS = {"instruction": 0x40, LENGTH: 0x40, RANGE: 0x08, LIMIT: 0x02, ACCESS: 0x08, FAIL: 0x40}
_FEETECH_ERRORS = {"instruction": 0, LENGTH: 0, RANGE: 0, LIMIT: 0, ACCESS: 0, FAIL: 0}


class Emulator:
    """Servos ``servos`` (``EmulatedServo``, all of ``protocol``'s family) on one wire.

    ``baud``: the rate the servos listen at (bit/s). ``clock``: seconds now, for the motion
    models (None: ``time.monotonic``; a test passes a virtual clock it advances itself).
    ``echo``: behave like a half-duplex adapter that echoes every request back.
    ``servos``: id -> ``EmulatedServo`` (re-keyed when the host changes an id; where the host
    gave two servos one id, the first of them); ``units``: every servo, in the order given.
    ``stats``: counts of bytes in, packets handled, replies sent, bytes at a wrong baud,
    collisions, internal errors.
    ``late_sent``: an event set whenever a late reply reached the host's side.
    ``lock``: held while the wire is being served; hold it to change several servos at once.
    """

    def __init__(self, protocol: Protocol | str, servos: Iterable[EmulatedServo], *,
                 baud: int = 1_000_000, clock: Callable[[], float] | None = None) -> None:
        try:
            self.protocol = Protocol(protocol)
        except ValueError:
            names = ", ".join(p.value for p in Protocol)
            raise CatalogError(f"unknown protocol {protocol!r}; valid protocols: {names}") from None
        self.servos: dict[int, EmulatedServo] = {}
        for s in servos:
            if s.model.protocol is not self.protocol:
                raise CatalogError(f"servo {s.servo_id} is a {s.model.name} "
                                   f"({s.model.protocol.value}); this emulator speaks "
                                   f"{self.protocol.value}: one protocol family per emulator")
            if s.servo_id in self.servos:
                raise CatalogError(f"servo id {s.servo_id} given twice; ids must be unique")
            self.servos[s.servo_id] = s
        self.units: list[EmulatedServo] = list(self.servos.values())
        self.baud = int(baud)
        for s in self.units:  # each servo listens at the emulator's rate to begin with
            code = s.model.baud_codes.get(self.baud)
            if code is not None and Reg.BAUD_RATE in s.model.registers:
                s.set(Reg.BAUD_RATE, code)
            else:
                s.baud_override = self.baud
        self.echo = False
        #: Replies wait each servo's Return Delay Time (the pty transport sets this; in memory,
        #: where any delay would make a reply late, it stays False).
        self.timed = False
        self.clock = clock or time.monotonic
        self.lock = threading.RLock()
        self.late_sent = threading.Event()
        self.stats = {"bytes_in": 0, "packets": 0, "replies": 0, "wrong_baud_bytes": 0,
                      "collisions": 0, "internal_errors": 0}
        self._last = self.clock()
        self._p2 = self.protocol is Protocol.DXL2
        self._parser = packets.P2Parser() if self._p2 else packets.P1Parser()
        self._errors = _P2_ERRORS if self._p2 else (
            _P1_ERRORS if self.protocol is Protocol.DXL1 else _FEETECH_ERRORS)
        self._pty = None
        self._hearing: list[EmulatedServo] | None = None

    # --- transports ----------------------------------------------------------------
    def memory_port(self):
        """An SDK ``PortHandler`` (of the protocol's SDK) that talks to this emulator in
        memory, opened at ``baud``. Deterministic: late replies arrive when the host next
        touches the port (write, flush or discard)."""
        from gaitbot.servo.emulator.transports import memory_port
        return memory_port(self)

    def start_pty(self) -> str:
        """Serve this emulator on a pseudo-terminal (a thread); returns its path, /dev/pts/N."""
        from gaitbot.servo.emulator.transports import PtyServer
        if self._pty is None:
            self._pty = PtyServer(self)
            self._pty.start()
        return self._pty.path

    def stop(self) -> None:
        """Stop serving the pty (if started) and close it."""
        if self._pty is not None:
            self._pty.stop()
            self._pty = None

    def __enter__(self) -> "Emulator":
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    # --- the wire ----------------------------------------------------------------------
    def reset_partial(self) -> None:
        """Drop a packet cut short (the line has been idle: a servo's inter-byte timeout)."""
        with self.lock:
            self._parser.reset()

    def receive(self, data: bytes, *, host_baud: int | None = None) -> list[tuple[float, bytes]]:
        """Handle bytes from the host; the reply bytes as ``(delay_s, bytes)`` chunks in order.

        ``host_baud``: the rate the host sends at (None: assume it matches). At another rate
        the servos hear noise: nothing is parsed and nothing answers.
        """
        with self.lock:
            self.stats["bytes_in"] += len(data)
            out: list[tuple[float, bytes]] = []
            if self.echo and data:
                out.append((0.0, bytes(data)))
            hearing = [s for s in self.units if host_baud is None or s.baud == host_baud]
            if not hearing:
                self.stats["wrong_baud_bytes"] += len(data)
                return out
            now = self.clock()
            dt, self._last = now - self._last, now
            for s in self.units:
                s.update(dt)
            for inst in self._parser.feed(bytes(data)):
                self.stats["packets"] += 1
                kind = _KINDS.get(inst.instruction, "other")
                self._hearing = hearing if len(hearing) != len(self.units) else None
                try:
                    replies = self._handle(inst)
                except Exception:  # a bug must not stop the bus: answer "result fail", count it
                    self.stats["internal_errors"] += 1
                    replies = [] if inst.servo_id == BROADCAST_ID else \
                        [(s, self._status(s, FAIL)) for s in self._present(inst.servo_id)]
                finally:
                    self._hearing = None
                answered = [(s, r) for s, r in replies if s.answers(kind)]  # Status Return Level
                for group in self._slots(answered):
                    out.extend(self._deliver(group))
            return out

    def _slots(self, replies: list[tuple[EmulatedServo, bytes]]) -> list[list[tuple[EmulatedServo, bytes]]]:
        """Replies grouped by the slot they go out in: servos sharing an id answer at once."""
        groups: dict[int, list] = {}
        order: list[list] = []
        for s, r in replies:
            key = r[4] if self._p2 else r[2]  # the id byte of the status packet
            if key in groups and key != BROADCAST_ID:
                groups[key].append((s, r))
            else:
                groups[key] = [(s, r)]
                order.append(groups[key])
        return order

    def advance(self) -> None:
        """Bring every servo's motion up to the clock's time without any traffic."""
        self.receive(b"")

    def _deliver(self, group: list[tuple[EmulatedServo, bytes]]) -> list[tuple[float, bytes]]:
        sent = []
        for servo, reply in group:
            fault = servo.take_reply_fault()
            if fault == "silent":
                continue
            if fault == "corrupt":
                reply = reply[:-1] + bytes([reply[-1] ^ 0xFF])
            self.stats["replies"] += 1
            delay = servo.return_delay_s if self.timed else 0.0  # Return Delay Time, on a timed wire
            sent.append((delay + (servo.late_s if fault == "late" else 0.0), reply))
        if len(sent) > 1:
            self.stats["collisions"] += 1
            return [(max(d for d, _ in sent), collide([r for _, r in sent]))]
        return sent

    # --- instructions --------------------------------------------------------------
    def _present(self, servo_id: int) -> list[EmulatedServo]:
        """The servos that hear a packet to ``servo_id`` (all of them for broadcast)."""
        pool = self._hearing if self._hearing is not None else self.units
        if servo_id == BROADCAST_ID:
            return [s for s in pool if not s.absent]
        if len(self.servos) == len(self.units):  # no two share an id: the map is exact (fast path)
            s = self.servos.get(servo_id)
            if s is None or s.absent or (self._hearing is not None and s not in self._hearing):
                return []
            return [s]
        return [s for s in pool if not s.absent and s.servo_id == servo_id]

    def _status(self, servo: EmulatedServo, refusal: str | None = None, data: bytes = b"", *,
                reply_id: int | None = None) -> bytes:
        error = self._errors[refusal] if refusal else 0
        sid = servo.servo_id if reply_id is None else reply_id
        if self._p2:
            error |= 0x80 if servo.error_bits else 0
            return packets.p2_status(sid, error, data)
        return packets.p1_packet(sid, error | (servo.error_bits & 0x7F), data)

    def _handle(self, inst: Instruction) -> list[tuple[EmulatedServo, bytes]]:
        """The replies to one instruction, as (servo, status packet) in wire order."""
        targets = self._present(inst.servo_id)
        if not targets and inst.instruction not in _GROUP:
            return []
        broadcast = inst.servo_id == BROADCAST_ID
        op, p = inst.instruction, inst.params
        replies: list[tuple[EmulatedServo, bytes]] = []
        if op == PING:
            if broadcast and self.protocol is Protocol.DXL1:
                return []  # Protocol 1.0: no broadcast ping
            for s in sorted(targets, key=lambda t: t.servo_id) if broadcast else targets:
                data = s.model.model_number.to_bytes(2, "little") + \
                    bytes([s.get(Reg.FIRMWARE_VERSION) & 0xFF]) if self._p2 else b""
                replies.append((s, self._status(s, data=data)))
            return replies
        if op in _GROUP:
            return self._group(inst) if broadcast else self._refuse(targets, "instruction")
        if op == ACTION:  # ACTION with nothing registered: instruction error
            for s in targets:
                refusal = "instruction" if s.pending_write is None else s.host_write(*s.pending_write)
                s.pending_write = None
                replies.append((s, self._status(s, refusal)))
            self._rekey()
            return [] if broadcast else replies
        if op == CLEAR and self._p2:
            for s in targets:
                if p != tables.CLEAR_MULTI_TURN or not s.supports_clear:
                    refusal = "instruction"
                else:
                    refusal = s.clear_multi_turn()
                replies.append((s, self._status(s, refusal)))
            return [] if broadcast else replies
        if op in (READ, WRITE, REG_WRITE):
            addr, rest = self._address(p)
            if addr is None:
                return [] if broadcast else self._refuse(targets, "length")
            if op == READ:
                if broadcast or len(rest) != (2 if self._p2 else 1):
                    return [] if broadcast else self._refuse(targets, "length")
                length = int.from_bytes(rest, "little")
                for s in targets:
                    got = s.host_read(addr, length)
                    replies.append((s, self._status(s, got) if isinstance(got, str)
                                    else self._status(s, data=got)))
                return replies
            for s in targets:
                asked = s.servo_id  # a write to the ID register is answered from the old id
                if op == WRITE:
                    refusal = s.host_write(addr, rest)
                    if refusal is None:
                        self._rekey()
                else:
                    refusal = None if rest else "length"
                    if refusal is None:
                        s.pending_write = (addr, rest)
                if not broadcast:
                    replies.append((s, self._status(s, refusal, reply_id=asked)))
            return replies
        if op == REBOOT and self._p2:  # the status goes out first, then the servo restarts
            replies = [] if broadcast else [(s, self._status(s)) for s in targets]
            for s in targets:
                s.reboot()
            return replies
        if op == RESET:  # factory reset: acknowledged, table kept (documented)
            return [] if broadcast else [(s, self._status(s)) for s in targets]
        return [] if broadcast else self._refuse(targets, "instruction")

    def _fast(self, op: int, p: bytes) -> list[tuple[EmulatedServo, bytes]]:
        """Fast Sync Read / Fast Bulk Read: the servos asked answer in turn inside *one* status
        packet from the broadcast id: for each, error, id, data, then a CRC of the packet so far;
        the last servo's CRC is the packet's (e-Manual, Protocol 2.0 "Fast Sync Read"; the SDK's
        ``fastSyncReadRx`` / ``fastBulkReadRx`` read it so). Not byte-stuffed: the SDK does not
        un-stuff it (our reading). Servos that do not answer leave the packet shorter."""
        asks: list[tuple[int, int, int]] = []  # (id, address, length)
        if op == FAST_SYNC_READ:
            if len(p) < 5:
                return []
            addr, length = p[0] | p[1] << 8, p[2] | p[3] << 8
            asks = [(sid, addr, length) for sid in p[4:]]
        else:
            if len(p) % 5 or not p:
                return []
            asks = [(p[k], p[k + 1] | p[k + 2] << 8, p[k + 3] | p[k + 4] << 8) for k in range(0, len(p), 5)]
        parts: list[tuple[EmulatedServo, int, bytes]] = []
        for sid, addr, length in asks:
            for s in self._present(sid) if sid != BROADCAST_ID else []:
                if not s.answers("read"):
                    continue
                got = s.host_read(addr, length)
                error = (self._errors[got] if isinstance(got, str) else 0) | (0x80 if s.error_bits else 0)
                parts.append((s, error, bytes(length) if isinstance(got, str) else got))
        if not parts:
            return []
        length = 1 + sum(len(d) + 4 for _, _, d in parts)
        buf = bytearray([0xFF, 0xFF, 0xFD, 0x00, BROADCAST_ID, length & 0xFF, length >> 8, 0x55])
        for s, error, data in parts:
            buf += bytes([error, s.servo_id]) + data
            buf += packets.crc16(buf).to_bytes(2, "little")  # the last one is the packet's CRC
        return [(parts[0][0], bytes(buf))]

    def _refuse(self, targets, kind: str) -> list[tuple[EmulatedServo, bytes]]:
        return [(s, self._status(s, kind)) for s in targets]

    def _address(self, p: bytes) -> tuple[int | None, bytes]:
        n = 2 if self._p2 else 1
        if len(p) < n:
            return None, b""
        return int.from_bytes(p[:n], "little"), p[n:]

    def _rekey(self) -> None:
        if len(self.servos) != len(self.units) or any(i != s.servo_id for i, s in self.servos.items()):
            servos: dict[int, EmulatedServo] = {}
            for s in self.units:
                servos.setdefault(s.servo_id, s)
            self.servos = servos

    def _group(self, inst: Instruction) -> list[tuple[EmulatedServo, bytes]]:
        """Sync write / sync read / bulk read / bulk write (broadcast, one packet)."""
        op, p = inst.instruction, inst.params
        n = 2 if self._p2 else 1
        replies: list[tuple[EmulatedServo, bytes]] = []
        if op in (FAST_SYNC_READ, FAST_BULK_READ):
            return self._fast(op, p) if self._p2 else []
        if op in (SYNC_READ, SYNC_WRITE):
            if op == SYNC_READ and self.protocol is Protocol.DXL1:
                return []
            if len(p) < 2 * n:
                return []
            addr = int.from_bytes(p[:n], "little")
            length = int.from_bytes(p[n:2 * n], "little")
            body = p[2 * n:]
            if op == SYNC_READ:
                for sid in body:
                    for s in self._present(sid) if sid != BROADCAST_ID else []:
                        got = s.host_read(addr, length)
                        replies.append((s, self._status(s, got) if isinstance(got, str)
                                        else self._status(s, data=got)))
                return replies
            if length < 1 or len(body) % (1 + length):
                return []  # malformed: a servo cannot tell where its slice is
            for k in range(0, len(body), 1 + length):
                for s in self._present(body[k]) if body[k] != BROADCAST_ID else []:
                    s.host_write(addr, body[k + 1:k + 1 + length])
            self._rekey()
            return []
        if not self._p2:
            return []  # bulk read/write: Protocol 2.0 only here
        if op == BULK_READ:
            if len(p) % 5:
                return []
            for k in range(0, len(p), 5):
                sid, addr, length = p[k], p[k + 1] | p[k + 2] << 8, p[k + 3] | p[k + 4] << 8
                for s in self._present(sid) if sid != BROADCAST_ID else []:
                    got = s.host_read(addr, length)
                    replies.append((s, self._status(s, got) if isinstance(got, str)
                                    else self._status(s, data=got)))
            return replies
        # BULK_WRITE: (id, addr_l, addr_h, len_l, len_h, data...)*
        k, writes = 0, []
        while k < len(p):
            if k + 5 > len(p):
                return []
            sid, addr, length = p[k], p[k + 1] | p[k + 2] << 8, p[k + 3] | p[k + 4] << 8
            if length < 1 or k + 5 + length > len(p):
                return []
            writes.append((sid, addr, p[k + 5:k + 5 + length]))
            k += 5 + length
        for sid, addr, data in writes:
            for s in self._present(sid) if sid != BROADCAST_ID else []:
                s.host_write(addr, data)
        self._rekey()
        return []


def collide(replies: list[bytes]) -> bytes:
    """What the host reads when servos answer at once: their bytes overlap on the one wire. An
    idle line is high and a 0 bit wins (open-drain TTL, and RS-485 receivers behave alike), so
    the bytes combine by AND; the last byte is inverted as well, so that two equal replies (two
    XL430s with one id answering a ping) do not pass as one (a real collision is skewed by a
    bit or more and never does)."""
    size = max(len(r) for r in replies)
    out = bytearray([0xFF] * size)
    for r in replies:
        for k, b in enumerate(r):
            out[k] &= b
    out[-1] ^= 0xFF
    return bytes(out)
