"""The board client: one board on a serial port, with retries, and what to do when its port is lost.

    with Board("/dev/ttyACM0") as board:
        board.upload(table)          # upload_begin, chunks, commit, then status to verify
        board.play()
"""

from __future__ import annotations

import contextlib
import time
from typing import Any, Callable, Mapping

import serial  # pyserial

from gaitbot.board.link import BoardError, Frame, FrameReader, Hello, Status, encode_frame, reason_text
from gaitbot.board.table import GaitTable
from gaitbot.board_protocol import (
    GT_MAX_JOINTS,
    HOST_BAUD,
    LINK_CHUNK_MAX,
    LINK_NAK,
    LINK_PROTOCOL_VERSION,
    LINK_REPLY_BIT,
    REASON_TEXT,
    TABLE_ERRORS,
    Cmd,
    Reason,
)
from gaitbot.errors import PORT_FAILURES, TORQUE_UNKNOWN, GaitbotError, HardwareFault, describe_port_failure
from gaitbot.servo.emulator.packets import crc16


class BoardPortLost(BoardError, HardwareFault):
    """The board's port failed mid-run (unplugged, the board reset or gone): exit 1.
    ``what``: the port failure in a few words."""

    def __init__(self, port_name: str, doing: str, exc: BaseException) -> None:
        self.what = f"{describe_port_failure(exc)} during {doing}"
        super().__init__(f"{port_name}: lost the board's port ({self.what}); is the board unplugged?")


def stop_after_port_loss(exc: BoardPortLost, reopen: Callable[[], "Board"]) -> HardwareFault:
    """After the board's port failed: one attempt to reopen it and stop the board's play (its
    servos then hold the last pose); one ``HardwareFault`` line saying what happened and what
    the servos do (``TORQUE_UNKNOWN`` when the board could not be reached)."""
    head = f"lost the board's port ({exc.what})"
    try:
        with reopen() as board:
            board.stop()
            status = board.status()
    except (GaitbotError, *PORT_FAILURES) as again:
        return HardwareFault(f"{head}; reaching it again failed ({(str(again).splitlines() or [''])[0]}); "
                             f"{TORQUE_UNKNOWN}")
    return HardwareFault(f"{head}; reopened it and stopped the board ({status.describe()}): its servos hold "
                         "the last pose, torque on")


@contextlib.contextmanager
def board_loss_guard(reopen: Callable[[], "Board"]):
    """Around a command's use of a board: a lost port becomes ``stop_after_port_loss``'s line."""
    try:
        yield
    except BoardPortLost as exc:
        raise stop_after_port_loss(exc, reopen) from None


class Board:
    """One board on a serial port.

    ``port``: a device path (``/dev/ttyACM0``, a pty) or an open serial-like object with
    ``write``, ``read``, ``reset_input_buffer`` and ``close`` (tests). ``timeout_s``: wait for
    each reply; ``retries``: resends of a frame that got no reply or a NAK (same seq: the board
    answers a repeat without running it twice).
    """

    def __init__(self, port: Any, *, baud: int = HOST_BAUD, timeout_s: float = 1.0, retries: int = 3,
                 boot_wait_s: float = 0.0) -> None:
        if isinstance(port, str):
            try:
                self._ser = serial.Serial(port, baudrate=baud, timeout=0.02, write_timeout=1.0)
            except (ValueError, *PORT_FAILURES) as exc:
                raise BoardError(f"{port}: cannot open the board's port ({exc}); check the cable and --port") from None
            self.port_name = port
        else:
            self._ser = port
            self.port_name = getattr(port, "name", "board")
        self.timeout_s = timeout_s
        self.retries = retries
        self._reader = FrameReader()
        self._seq = 0
        self._hello: Hello | None = None
        if boot_wait_s:
            time.sleep(boot_wait_s)  # an Arduino resets when the port opens; its bootloader waits

    # context manager
    def __enter__(self) -> "Board":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the port (the board keeps playing or not, as it was)."""
        try:
            self._ser.close()
        except Exception:  # noqa: BLE001 - closing a gone port is not an error worth raising
            pass

    # transactions
    def _send(self, frame: bytes) -> None:
        try:
            self._ser.write(frame)
            if hasattr(self._ser, "flush"):
                self._ser.flush()
        except PORT_FAILURES as exc:  # termios.error (tcdrain on a vanished device) included
            raise BoardPortLost(self.port_name, "a write", exc) from None

    def _wait_reply(self, seq: int, cmd: int, timeout_s: float) -> Frame | None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                data = self._ser.read(256)
            except PORT_FAILURES as exc:
                raise BoardPortLost(self.port_name, "a read", exc) from None
            for f in self._reader.feed(data or b""):
                if f.cmd == LINK_NAK:
                    return f
                if f.seq == seq and f.cmd == (cmd | LINK_REPLY_BIT):
                    return f
                # a stale reply to an earlier frame: ignore
        return None

    def transact(self, cmd: int, payload: bytes = b"", *, timeout_s: float | None = None) -> bytes:
        """Send one command, wait for its reply, retry on silence or NAK; return the reply data.

        Raises ``BoardError`` when the board refuses (naming the reason and the fix) or never answers.
        """
        if cmd != Cmd.HELLO and self._hello is None:
            self.hello()
        self._seq = (self._seq + 1) & 0xFF
        seq = self._seq
        frame = encode_frame(seq, cmd, payload)
        timeout = self.timeout_s if timeout_s is None else timeout_s
        last_nak = None
        for _ in range(self.retries + 1):
            self._send(frame)
            reply = self._wait_reply(seq, cmd, timeout)
            if reply is None:
                continue
            if reply.cmd == LINK_NAK:
                last_nak = reply.payload[0] if reply.payload else None
                time.sleep(0.06)  # let the board's frame timeout clear its parser
                continue
            return self._check(cmd, reply.payload)
        name = Cmd(cmd).name.lower() if cmd in Cmd._value2member_map_ else f"command {cmd}"
        if last_nak is not None:
            raise BoardError(f"{self.port_name}: {name} refused {self.retries + 1} times: "
                             f"{reason_text(last_nak)}")
        raise BoardError(f"{self.port_name}: no answer to {name} in {timeout:g} s × {self.retries + 1}; "
                         "is the gaitbot firmware flashed and the port right?")

    def _check(self, cmd: int, payload: bytes) -> bytes:
        if not payload:
            raise BoardError(f"{self.port_name}: empty reply to {Cmd(cmd).name.lower()}")
        reason, data = payload[0], payload[1:]
        if reason == Reason.OK:
            return data
        try:
            r = Reason(reason)
        except ValueError:
            raise BoardError(f"{self.port_name}: {Cmd(cmd).name.lower()} refused with unknown code {reason}") from None
        text = REASON_TEXT.get(r, r.name)
        if r == Reason.BAD_TABLE and data:
            text += f": {TABLE_ERRORS.get(data[0], f'code {data[0]}')}"
        raise BoardError(f"{self.port_name}: {Cmd(cmd).name.lower()} refused ({r.name.lower()}): {text}")

    # commands
    def hello(self) -> Hello:
        """Greet the board (resets the sequence numbers); returns its version and capacity."""
        self._hello = None
        data = self.transact(Cmd.HELLO)
        hello = Hello.parse(data)
        if hello.link_version != LINK_PROTOCOL_VERSION:
            raise BoardError(f"{self.port_name}: the board speaks link version {hello.link_version}, gaitbot "
                             f"{LINK_PROTOCOL_VERSION}; flash the firmware from this gaitbot version")
        self._hello = hello
        return hello

    def upload(self, table: GaitTable, *, progress: Callable[[int, int], None] | None = None) -> Status:
        """Upload, commit and verify a gait table; returns the status after the commit.

        The board keeps its previous gait until the commit succeeds. ``progress(sent, total)`` is
        called after each chunk.
        """
        data = table.to_bytes()
        hello = self._hello or self.hello()
        if len(data) > hello.max_table_bytes:
            raise BoardError(f"gait table: {len(data)} bytes, the board holds {hello.max_table_bytes}")
        self.transact(Cmd.UPLOAD_BEGIN, len(data).to_bytes(2, "little"))
        step = min(hello.chunk_max, LINK_CHUNK_MAX)
        for off in range(0, len(data), step):
            self.transact(Cmd.UPLOAD_CHUNK, off.to_bytes(2, "little") + data[off:off + step])
            if progress:
                progress(min(off + step, len(data)), len(data))
        crc = crc16(data)
        # EEPROM writes take ~3.4 ms a byte on the chip: wait long enough for the whole slot.
        self.transact(Cmd.COMMIT, crc.to_bytes(2, "little"), timeout_s=self.timeout_s + 0.006 * (len(data) + 32))
        status = self.status()
        if status.stored != "ok" or status.gait_crc != crc:
            raise BoardError(f"{self.port_name}: after the commit the board reports {status.describe()}; "
                             "upload again")
        return status

    def play(self) -> None:
        """Start the stored gait from pose 0 (already playing: keeps playing)."""
        self.transact(Cmd.PLAY)

    def stop(self) -> None:
        """Stop sending goals (the servos hold the last pose)."""
        self.transact(Cmd.STOP)

    def servo_write(self, address: int, size: int, values: Mapping[int, int]) -> None:
        """One sync write of ``values`` (servo id → value) to register ``address`` (``size`` bytes)
        on the stored gait's bus, sent by the board (idle only; no reply from the servos)."""
        if not values or len(values) > GT_MAX_JOINTS or size not in (1, 2, 4):
            raise BoardError(f"servo_write: {len(values)} servos of {size} bytes; expected 1..{GT_MAX_JOINTS} "
                             "servos of 1, 2 or 4 bytes")
        payload = address.to_bytes(2, "little") + bytes((size, len(values)))
        for sid, v in values.items():
            payload += bytes((int(sid),)) + int(v).to_bytes(4, "little", signed=True)
        self.transact(Cmd.SERVO_WRITE, payload)

    def status(self) -> Status:
        """What the board is doing and what it has stored."""
        return Status.parse(self.transact(Cmd.STATUS))

