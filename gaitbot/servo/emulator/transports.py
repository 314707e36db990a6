"""Two ways to reach an ``Emulator``: an in-memory SDK port and a pseudo-terminal.

* ``memory_port(emu)``: a subclass of the protocol family's own SDK ``PortHandler``
  (``dynamixel_sdk`` or ``scservo_sdk``), so the SDK's quirks, such as ``scservo_sdk``'s
  ``clearPort`` flushing output instead of discarding input, stay as they are; only
  ``setupPort`` is replaced, to give it an in-memory ``ser``. Each write is one packet after
  an idle line (the SDKs write whole packets); replies are ready at once. A late reply is
  held back and lands in the input buffer when the host next touches the port (write, flush,
  discard): after the host gave up, before its next request. Deterministic.
* ``PtyServer``: a thread serving the emulator on ``/dev/pts/N`` (raw mode), so any client
  (the SDKs, a terminal, another process) can connect. It reads the baud rate the client set
  on the pty and answers only at the emulator's rate; a partial packet is dropped after
  ``IDLE_RESET_S`` of silence; late replies are sent ``delay_s`` later.
"""

from __future__ import annotations

import array
import fcntl
import heapq
import os
import select
import sys
import termios
import threading
import time
import tty

import dynamixel_sdk
import scservo_sdk

from gaitbot.servo.catalog import Protocol

IDLE_RESET_S = 0.02
# An SDK client in the same process (a test, a script) polls the port in a busy loop that holds
# the GIL between reads; this thread's reply then waits up to the interpreter's switch interval
# (5 ms by default) at every hand-off, several per packet, and under load can miss the SDK's
# ~34 ms packet timeout (COMM_RX_TIMEOUT). Serving a pty lowers the interval to this.
SWITCH_INTERVAL_S = 0.0005
# Replies due sooner than this go out at once: a Return Delay Time (at most 254 × 2 µs) is finer
# than a loaded machine can schedule a thread, and waiting for it only made the SDK's 34 ms reply
# timeout miss under load. Late-reply faults (tens of ms) are still sent late.
SCHEDULE_MIN_S = 0.002


class MemorySerial:
    """The part of ``serial.Serial`` the SDK ports use, over an ``Emulator`` in memory."""

    def __init__(self, emulator, baudrate: int) -> None:
        self.emulator = emulator
        self.baudrate = baudrate
        self.is_open = True
        self._rx = bytearray()
        self._late: list[bytes] = []

    def _land_late(self) -> None:
        for chunk in self._late:
            self._rx += chunk
            self.emulator.late_sent.set()
        self._late.clear()

    def write(self, data) -> int:
        self._land_late()
        data = bytes(data)
        self.emulator.reset_partial()
        for delay_s, chunk in self.emulator.receive(data, host_baud=self.baudrate):
            if delay_s > 0:
                self._late.append(chunk)
            else:
                self._rx += chunk
        return len(data)

    def read(self, size: int = 1) -> bytes:
        out = bytes(self._rx[:size])
        del self._rx[:size]
        return out

    @property
    def in_waiting(self) -> int:
        return len(self._rx)

    def reset_input_buffer(self) -> None:
        self._land_late()
        self._rx.clear()

    def flush(self) -> None:  # drains output: nothing is buffered on the way out
        self._land_late()

    def close(self) -> None:
        self.is_open = False


class _MemoryPortMixin:
    """Replaces ``setupPort`` of an SDK ``PortHandler`` with an in-memory serial."""

    def setupPort(self, cflag_baud):
        if self.is_open:
            self.closePort()
        self.ser = MemorySerial(self.emulator, self.baudrate)
        self.is_open = True
        self.tx_time_per_byte = (1000.0 / self.baudrate) * 10.0
        return True


class DynamixelMemoryPort(_MemoryPortMixin, dynamixel_sdk.PortHandler):
    def __init__(self, emulator) -> None:
        super().__init__("emulator:memory")
        self.emulator = emulator


class FeetechMemoryPort(_MemoryPortMixin, scservo_sdk.PortHandler):
    def __init__(self, emulator) -> None:
        super().__init__("emulator:memory")
        self.emulator = emulator


def memory_port(emulator):
    """An opened in-memory SDK port on ``emulator`` at its baud rate."""
    cls = FeetechMemoryPort if emulator.protocol is Protocol.FEETECH else DynamixelMemoryPort
    port = cls(emulator)
    port.setBaudRate(emulator.baud)
    return port


# termios speed constants -> bit/s
_SPEEDS = {getattr(termios, f"B{n}"): n for n in (
    9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, 576000, 921600, 1000000,
    1152000, 1500000, 2000000, 2500000, 3000000, 3500000, 4000000) if hasattr(termios, f"B{n}")}
_BOTHER = 0o010000
_TCGETS2 = 0x802C542A  # Linux: struct termios2 (custom rates, as pyserial sets them)


def pty_baud(fd: int) -> int | None:
    """The baud rate a client set on the pty ``fd`` (None if it cannot be told)."""
    try:
        speed = termios.tcgetattr(fd)[5]
    except termios.error:
        return None
    if speed in _SPEEDS:
        return _SPEEDS[speed]
    if speed == _BOTHER:
        buf = array.array("I", [0] * 11)
        try:
            fcntl.ioctl(fd, _TCGETS2, buf)
        except OSError:
            return None
        return int(buf[10])  # c_ospeed
    return None


class PtyServer:
    """Serves an ``Emulator`` on a new pseudo-terminal from a daemon thread."""

    def __init__(self, emulator) -> None:
        self.emulator = emulator
        emulator.timed = True  # a real-time wire: replies wait the servos' return delay
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)  # no echo, no line discipline, before any client opens it
        self.path = os.ttyname(self._slave)
        self._wake_r, self._wake_w = os.pipe()
        self._stop = False
        self._thread = threading.Thread(target=self._serve, name=f"emulator {self.path}",
                                        daemon=True)

    def start(self) -> None:
        if sys.getswitchinterval() > SWITCH_INTERVAL_S:
            sys.setswitchinterval(SWITCH_INTERVAL_S)
        self._thread.start()

    def stop(self) -> None:
        self._stop = True
        os.write(self._wake_w, b"x")
        self._thread.join(timeout=2.0)
        for fd in (self._master, self._slave, self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass

    def _serve(self) -> None:
        late: list[tuple[float, int, bytes]] = []
        seq = 0
        last_rx = 0.0
        while not self._stop:
            now = time.monotonic()
            timeout = IDLE_RESET_S
            if late:
                timeout = max(0.0, min(timeout, late[0][0] - now))
            ready, _, _ = select.select([self._master, self._wake_r], [], [], timeout)
            now = time.monotonic()
            while late and late[0][0] <= now:
                _, _, chunk = heapq.heappop(late)
                self._write(chunk)
                self.emulator.late_sent.set()
            if self._wake_r in ready:
                break
            if self._master not in ready:
                if last_rx and now - last_rx > IDLE_RESET_S:
                    self.emulator.reset_partial()
                    last_rx = 0.0
                continue
            try:
                data = os.read(self._master, 4096)
            except OSError:  # no client has the pty open right now
                time.sleep(IDLE_RESET_S)
                continue
            if last_rx and now - last_rx > IDLE_RESET_S:
                self.emulator.reset_partial()
            last_rx = now
            try:
                replies = self.emulator.receive(data, host_baud=pty_baud(self._slave))
            except Exception:  # nothing a client sends may stop the server (the emulator counts it)
                self.emulator.stats["internal_errors"] = self.emulator.stats.get("internal_errors", 0) + 1
                self.emulator.reset_partial()
                continue
            for delay_s, chunk in replies:
                if delay_s > SCHEDULE_MIN_S:
                    seq += 1
                    heapq.heappush(late, (now + delay_s, seq, chunk))
                else:
                    self._write(chunk)

    def _write(self, chunk: bytes) -> None:
        view = memoryview(chunk)
        while view:
            try:
                n = os.write(self._master, view)
            except BlockingIOError:
                select.select([], [self._master], [], 0.01)
                continue
            except OSError:
                return
            view = view[n:]
