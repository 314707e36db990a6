"""The SDKs' sharp edges, handled in one place: a guard between a packet handler and a port.

``dynamixel_sdk`` and ``scservo_sdk`` packet handlers talk to a port through eight names
(``is_using``, ``clearPort``, ``writePort``, ``readPort``, ``getBaudRate``,
``setPacketTimeout``, ``setPacketTimeoutMillis``, ``isPacketTimeout``). ``GuardedPort``
offers exactly those and forwards the bytes to a real SDK ``PortHandler`` (or anything
compatible: the emulator's in-memory port), fixing on the way what the SDKs get wrong:

* **Reply timeout.** The SDKs compute it from the module global ``LATENCY_TIMER`` in
  ``dynamixel_sdk.port_handler`` / ``scservo_sdk.port_handler`` (16 ms; the copy in the
  package root is never read) as ``tx_time × bytes + 2 × LATENCY_TIMER + 2`` ms, and spin a
  whole core until it expires. Here the same formula uses this bus's own ``latency_ms``
  (no global touched), on ``time.monotonic``, and waiting for bytes sleeps in ``select``
  (at most ``POLL_S``) instead of spinning, so a missing servo costs time, not a core.
* **Stale input.** ``scservo_sdk``'s ``clearPort()`` calls ``flush()`` (drains *output*) instead
  of discarding input, and neither SDK checks a reply's length: one late reply shifts every
  later Feetech read by a packet, silently. ``clearPort`` here discards input, and
  ``begin()`` (called by the bus before every transaction) does too.
* **"Port busy" forever.** ``readTx`` without ``readRx`` leaves ``is_using`` set. The flag
  lives here, not on the port, and ``begin()`` clears it; the bus holds its own lock so
  threads never interleave transactions (the SDKs hold none).
* **Echoing adapters.** A half-duplex adapter without direction control echoes every request
  back; the Protocol-1.0/Feetech parsers take the echo for the reply. ``echoed()`` tells the
  bus when the bytes read after a request began with that request.
* **Scheduling is not a timeout.** The SDK checks ``isPacketTimeout`` after a read came up
  short; if this process was descheduled past the deadline with the reply already waiting, the
  reply is read (once per transaction) instead of failing as "no status packet".
* **Sync write timing.** Sync write returns when the OS has the bytes; ``wire_s()`` says how
  long they take on the wire (10 bits a byte), so the caller can pace a loop.
"""

from __future__ import annotations

import select
import time

POLL_S = 0.001  # longest sleep while waiting for reply bytes
#: A write that cannot hand its bytes to the OS for this long fails (pyserial's write_timeout):
#: a port that hangs (device wedged, peer stopped reading) becomes an error, not a frozen loop.
WRITE_TIMEOUT_S = 1.0


class GuardedPort:
    """A packet handler's view of ``port`` (an SDK ``PortHandler`` or compatible).

    ``latency_ms``: the USB adapter's latency the reply timeout allows for, twice, as the SDKs
    do with ``LATENCY_TIMER`` (16 ms is FTDI's default latency timer).
    """

    def __init__(self, port, *, latency_ms: float) -> None:
        self.port = port
        self.latency_ms = float(latency_ms)
        self.is_using = False
        self.sent = bytearray()  # this transaction's bytes, as written
        self.received = bytearray()  # and as read
        self._writes: list[tuple[int, bytes]] = []  # (len(received) then, packet) per write
        self._deadline = 0.0
        self._grace = True
        self._fd = _fileno(port)

    # --- used by the bus -----------------------------------------------------------
    def begin(self) -> None:
        """Start a transaction: nothing in flight, nothing stale in the input buffer."""
        self.is_using = False
        self.sent.clear()
        self.received.clear()
        self._writes.clear()
        self._fd = _fileno(self.port)  # setBaudRate reopens the serial: look again
        ser = getattr(self.port, "ser", None)
        if self._fd is not None and getattr(ser, "write_timeout", 0) is None:
            ser.write_timeout = WRITE_TIMEOUT_S
        self.clearPort()

    def echoed(self, *, status_can_match: bool) -> bool:
        """True when the bytes read after a request began with that very request: an echo.

        ``status_can_match``: on Protocol-1.0 framing a genuine status can equal the request
        (a ping answered with error bit 1 is byte for byte the ping); then an echo is told by
        the servo's real reply arriving after it, waited for one reply timeout. (An echo with
        no servo answering at all cannot be told from such a status.) On Protocol 2.0 a status
        (instruction 0x55) never equals a request.
        """
        hit = any(self.received[pos:pos + len(p)] == p for pos, p in self._writes)
        if not hit or not status_can_match:
            return hit
        deadline = time.monotonic() + self.timeout_ms(6) / 1000.0
        while time.monotonic() < deadline:
            if self.port.getBytesAvailable():
                return True
            if self._fd is not None:
                select.select([self._fd], [], [], min(POLL_S, max(0.0, deadline - time.monotonic())))
            else:
                time.sleep(0)
        return False

    def reply_sizes(self, *, p2: bool) -> dict[int, int]:
        """Servo id -> data bytes of the first status packet from it read in this transaction,
        by the packet's own length field. The SDKs slice a reply's data by the size *asked*
        (a short reply lends its checksum bytes), so a late reply to an earlier, smaller read
        passes for this one's: the bus compares these sizes with what it asked for.
        Protocol 2.0: ``len`` − 4 (instruction, error, CRC; byte stuffing counted as sent);
        Protocol-1.0 framing: ``len`` − 2 (error, checksum)."""
        buf = bytes(self.received)
        head = b"\xff\xff\xfd\x00" if p2 else b"\xff\xff"
        out: dict[int, int] = {}
        i = buf.find(head)
        while 0 <= i:
            if p2:
                if i + 8 > len(buf):
                    break
                sid, length, inst = buf[i + 4], buf[i + 5] | buf[i + 6] << 8, buf[i + 7]
                if inst != 0x55:  # not a status packet
                    i = buf.find(head, i + 1)
                    continue
                out.setdefault(sid, length - 4)
                nxt = i + 7 + length
            else:
                if i + 4 > len(buf):
                    break
                if buf[i + 2] == 0xFF:  # a run of 0xFF before the header proper
                    i += 1
                    continue
                sid, length = buf[i + 2], buf[i + 3]
                out.setdefault(sid, length - 2)
                nxt = i + 4 + length
            i = buf.find(head, max(nxt, i + 1))
        return out

    def wire_s(self, nbytes: int | None = None) -> float:
        """Seconds ``nbytes`` (default: this transaction's bytes sent) take on the wire."""
        n = len(self.sent) if nbytes is None else nbytes
        return n * 10.0 / self.port.getBaudRate()

    # --- the packet handlers' interface --------------------------------------------
    def clearPort(self) -> None:
        ser = getattr(self.port, "ser", None)
        if ser is not None and hasattr(ser, "reset_input_buffer"):
            ser.reset_input_buffer()
        else:  # a compatible port without pyserial underneath
            self.port.clearPort()

    def writePort(self, packet) -> int:
        packet = bytes(packet)
        self.sent += packet
        self._writes.append((len(self.received), packet))
        return self.port.writePort(packet)

    def readPort(self, length: int):
        data = self.port.readPort(length)
        if not data:
            left = self._deadline - time.monotonic()
            if left > 0:
                if self._fd is not None:
                    select.select([self._fd], [], [], min(POLL_S, left))
                else:
                    time.sleep(0)
                data = self.port.readPort(length)
        if data:
            self.received += bytes(data)
        return data

    def getBaudRate(self) -> int:
        return self.port.getBaudRate()

    def timeout_ms(self, packet_length: int) -> float:
        """How long a reply of ``packet_length`` bytes is waited for: the SDKs' formula with
        this port's ``latency_ms`` in place of their global ``LATENCY_TIMER``."""
        tx_ms = 10_000.0 / self.port.getBaudRate() * packet_length
        return tx_ms + 2.0 * self.latency_ms + 2.0

    def setPacketTimeout(self, packet_length: int) -> None:
        self.setPacketTimeoutMillis(self.timeout_ms(packet_length))

    def setPacketTimeoutMillis(self, msec: float) -> None:
        self._deadline = time.monotonic() + msec / 1000.0
        self._grace = True

    def isPacketTimeout(self) -> bool:
        """Past the deadline, and (once per transaction) no reply bytes already waiting: a reply
        that arrived in time but was not read because this process was not running (a loaded
        machine) is read, not counted as a missing servo. The reply timeout is the bus's,
        not this process's scheduling luck."""
        now = time.monotonic()
        if now <= self._deadline:
            return False
        if self._grace and self.port.getBytesAvailable():
            self._grace = False
            self._deadline = now + self.timeout_ms(0) / 1000.0
            return False
        return True


def _fileno(port) -> int | None:
    ser = getattr(port, "ser", None)
    try:
        return ser.fileno() if ser is not None else None
    except (AttributeError, OSError, ValueError):  # in-memory serials have no descriptor
        return None
