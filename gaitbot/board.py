"""Host side of the firmware link: upload a gait table to the board, commit, play, stop, status.

The board (``firmware/``) stores a *gait table*, goal ticks already converted on the host, and
plays it on the servo bus by itself at power-on. This module builds the table, frames the
commands of ``firmware/PROTOCOL.md`` and talks to the board over a serial port (pyserial)::

    from gaitbot.board import PROTO_DXL2, Board, GaitTable
    table = GaitTable(protocol=PROTO_DXL2, goal_address=116, goal_size=4, baud=1_000_000,
                      pose_ms=333, servo_ids=(1, 2), ticks=((2048, 2048), (2200, 1900)))
    with Board("/dev/ttyACM0") as board:
        board.upload(table)          # upload_begin, chunks, commit, then status to verify
        board.play()

The constants here mirror ``firmware/core/link.h`` and ``firmware/core/gait_table.h``; the
shared test vectors (``firmware/vectors/vectors.json``) hold frames and tables from both sides.
"""

from __future__ import annotations

import contextlib
import enum
import time
from dataclasses import dataclass
from typing import Any, Callable, Iterable, NamedTuple

from gaitbot.errors import PORT_FAILURES, TORQUE_UNKNOWN, GaitbotError, HardwareFault, describe_port_failure

# --- gait table (firmware/core/gait_table.h) --------------------------------------------------
GT_FORMAT = 1
GT_MAX_JOINTS = 12
GT_MAX_POSES = 8
GT_HEADER_BYTES = 20
GT_NO_REGISTER = 0xFFFF
GT_MAX_BYTES = GT_HEADER_BYTES + GT_MAX_JOINTS + 4 * GT_MAX_JOINTS * GT_MAX_POSES
GT_MIN_POSE_MS = 20
GT_MAX_POSE_MS = 60000
GT_FLAG_BIG_ENDIAN = 0x01
DEFAULT_RAMP_MS = 1000  # ramp from the present pose to pose 0 on play (our reading: a gentle start)
SUPPORTED_BAUDS = (9600, 19200, 38400, 57600, 115200, 200000, 250000, 400000, 500000, 1000000)


class TableProtocol(enum.IntEnum):
    """Protocol family byte of the gait table."""

    DXL1 = 1
    DXL2 = 2
    FEETECH = 3


PROTO_DXL1, PROTO_DXL2, PROTO_FEETECH = TableProtocol.DXL1, TableProtocol.DXL2, TableProtocol.FEETECH

# Why the board refused a table (firmware enum gt_error), for BAD_TABLE's detail byte.
TABLE_ERRORS = {
    1: "byte count disagrees with joints × poses",
    2: "unknown table format",
    3: "unknown protocol family or flag",
    4: "joints not in 1..12",
    5: "poses not in 1..8",
    6: "goal register size/address impossible for the protocol",
    7: "pose period out of range or shorter than one packet on the wire",
    8: "baud rate not supported",
    9: "servo id out of range or repeated",
    10: "a goal does not fit the goal register",
}

# --- link (firmware/core/link.h) ---------------------------------------------------------------
LINK_START = 0xA5
LINK_MAX_PAYLOAD = 64
LINK_REPLY_BIT = 0x80
LINK_NAK = 0xFF
LINK_PROTOCOL_VERSION = 1
LINK_CHUNK_MAX = 48
HOST_BAUD = 115200


class Cmd(enum.IntEnum):
    """Host → board commands."""

    HELLO = 0x01
    UPLOAD_BEGIN = 0x02
    UPLOAD_CHUNK = 0x03
    COMMIT = 0x04
    PLAY = 0x05
    STOP = 0x06
    STATUS = 0x07


class Reason(enum.IntEnum):
    """First payload byte of every reply: OK or why the board refused."""

    OK = 0
    BAD_CRC = 1
    BAD_LENGTH = 2
    TIMEOUT = 3
    SEQ_GAP = 4
    NOT_SYNCED = 5
    UNKNOWN_CMD = 6
    TOO_BIG = 7
    OUT_OF_ORDER = 8
    NO_UPLOAD = 9
    INCOMPLETE = 10
    TABLE_CRC = 11
    BAD_TABLE = 12
    STORAGE = 13
    NO_GAIT = 14


REASON_TEXT = {
    Reason.BAD_CRC: "a frame arrived damaged (CRC); check the cable and the baud rate",
    Reason.BAD_LENGTH: "a frame had the wrong length for its command; update gaitbot or the firmware",
    Reason.TIMEOUT: "a frame was cut short; check the cable",
    Reason.SEQ_GAP: "a frame went missing (sequence gap); retry",
    Reason.NOT_SYNCED: "the board was not greeted first; retry",
    Reason.UNKNOWN_CMD: "the firmware does not know this command; flash a newer firmware",
    Reason.TOO_BIG: "the gait table is larger than the board holds (12 joints × 8 poses)",
    Reason.OUT_OF_ORDER: "upload chunks arrived out of order; retry the upload",
    Reason.NO_UPLOAD: "no upload in progress; upload again",
    Reason.INCOMPLETE: "the upload is incomplete; upload again",
    Reason.TABLE_CRC: "the uploaded table is damaged (CRC); upload again",
    Reason.BAD_TABLE: "the board rejected the gait table",
    Reason.STORAGE: "the board's EEPROM did not read back; the previous gait is kept — the board may be worn",
    Reason.NO_GAIT: "the board has no valid gait stored; run `gaitbot upload` first",
}

STORE_STATES = {0: "none", 1: "ok", 2: "corrupt"}
PLAY_STATES = {0: "idle", 1: "playing"}


class BoardError(GaitbotError):
    """The board refused a command, did not answer, or a gait table is invalid."""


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


# --- CRC and frames --------------------------------------------------------------------------
def crc16(data: bytes | bytearray | Iterable[int], crc: int = 0) -> int:
    """CRC-16 of Dynamixel Protocol 2.0 (poly 0x8005, init 0, MSB first): b"123456789" → 0xFEE8."""
    for byte in bytes(data):
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
    return crc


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
    """Splits a byte stream into frames; bytes outside frames and damaged frames are skipped."""

    def __init__(self) -> None:
        self._buf = bytearray()
        self.dropped = 0  # frames dropped for a bad CRC or length

    def feed(self, data: bytes) -> list[Frame]:
        """Add received bytes; return the whole frames now complete, in order."""
        self._buf += data
        out: list[Frame] = []
        while True:
            start = self._buf.find(LINK_START)
            if start < 0:
                self._buf.clear()
                return out
            del self._buf[:start]
            if len(self._buf) < 2:
                return out
            n = self._buf[1]
            if n > LINK_MAX_PAYLOAD:
                self.dropped += 1
                del self._buf[:1]
                continue
            if len(self._buf) < n + 6:
                return out
            body = bytes(self._buf[1:4 + n])
            crc = int.from_bytes(self._buf[4 + n:6 + n], "little")
            if crc16(body) != crc:
                self.dropped += 1
                del self._buf[:1]
                continue
            out.append(Frame(seq=body[1], cmd=body[2], payload=body[3:]))
            del self._buf[:n + 6]


# --- the gait table --------------------------------------------------------------------------
@dataclass(frozen=True)
class GaitTable:
    """What the board plays: goal ticks ``ticks[pose][joint]`` for servos ``servo_ids[joint]``.

    ``protocol``: ``TableProtocol``; ``goal_address`` / ``goal_size`` (bytes, 2 or 4): the
    goal-position register from the servo catalog; ``big_endian``: Feetech SCS goal byte order;
    ``baud``: servo bus bit/s; ``pose_ms``: how long each pose is held; ``ramp_ms``: ramp from
    the present pose on start (the firmware uses it only when it can read the bus).
    ``torque_address``: the 1-byte torque-enable register the board sets to 1 for every servo
    on play (None: the board sends no torque-enable); ``present_address``: the present-position
    register (``goal_size`` bytes), for the ramp (None: none).
    """

    protocol: int
    goal_address: int
    goal_size: int
    baud: int
    pose_ms: int
    servo_ids: tuple[int, ...]
    ticks: tuple[tuple[int, ...], ...]
    big_endian: bool = False
    ramp_ms: int = 0
    torque_address: int | None = None
    present_address: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "servo_ids", tuple(int(i) for i in self.servo_ids))
        object.__setattr__(self, "ticks", tuple(tuple(int(t) for t in row) for row in self.ticks))
        _validate_table(self)

    @property
    def n_joints(self) -> int:
        return len(self.servo_ids)

    @property
    def n_poses(self) -> int:
        return len(self.ticks)

    def to_bytes(self) -> bytes:
        """The serialised table, as uploaded and stored (layout in firmware/core/gait_table.h)."""
        head = bytes((GT_FORMAT, int(self.protocol), GT_FLAG_BIG_ENDIAN if self.big_endian else 0,
                      self.n_joints, self.n_poses, self.goal_size))
        head += self.goal_address.to_bytes(2, "little") + self.pose_ms.to_bytes(2, "little")
        head += self.ramp_ms.to_bytes(2, "little") + self.baud.to_bytes(4, "little")
        for reg in (self.torque_address, self.present_address):
            head += (GT_NO_REGISTER if reg is None else reg).to_bytes(2, "little")
        body = bytes(self.servo_ids)
        for row in self.ticks:
            for t in row:
                body += t.to_bytes(4, "little", signed=True)
        return head + body

    @classmethod
    def from_bytes(cls, data: bytes) -> "GaitTable":
        """Parse a serialised table; raises ``BoardError`` naming the bad field."""
        if len(data) < GT_HEADER_BYTES or data[0] != GT_FORMAT:
            raise BoardError(f"gait table: {len(data)} bytes without a format-{GT_FORMAT} header")
        n_j, n_p = data[3], data[4]
        want = GT_HEADER_BYTES + n_j + 4 * n_j * n_p
        if len(data) != want:
            raise BoardError(f"gait table: {len(data)} bytes, expected {want} for {n_j} joints × {n_p} poses")
        ids = tuple(data[GT_HEADER_BYTES:GT_HEADER_BYTES + n_j])
        q = GT_HEADER_BYTES + n_j
        ticks = tuple(tuple(int.from_bytes(data[q + 4 * (p * n_j + j):q + 4 * (p * n_j + j) + 4], "little",
                                           signed=True) for j in range(n_j)) for p in range(n_p))
        return cls(protocol=data[1], goal_address=int.from_bytes(data[6:8], "little"), goal_size=data[5],
                   baud=int.from_bytes(data[12:16], "little"), pose_ms=int.from_bytes(data[8:10], "little"),
                   servo_ids=ids, ticks=ticks, big_endian=bool(data[2] & GT_FLAG_BIG_ENDIAN),
                   ramp_ms=int.from_bytes(data[10:12], "little"),
                   torque_address=_reg_or_none(int.from_bytes(data[16:18], "little")),
                   present_address=_reg_or_none(int.from_bytes(data[18:20], "little")))


def _reg_or_none(address: int) -> int | None:
    return None if address == GT_NO_REGISTER else address


def _validate_table(t: GaitTable) -> None:
    """The firmware's checks (gt_validate), with messages naming the field and the fix."""
    try:
        proto = TableProtocol(t.protocol)
    except ValueError:
        raise BoardError(f"protocol: {t.protocol!r} is not one of {[int(p) for p in TableProtocol]} "
                         "(1 Dynamixel 1.0, 2 Dynamixel 2.0, 3 Feetech)") from None
    if t.big_endian and proto != TableProtocol.FEETECH:
        raise BoardError("big_endian: only Feetech SCS servos are big-endian")
    if not 1 <= t.n_joints <= GT_MAX_JOINTS:
        raise BoardError(f"servo_ids: {t.n_joints} joints; the board holds 1..{GT_MAX_JOINTS}")
    if not 1 <= t.n_poses <= GT_MAX_POSES:
        raise BoardError(f"ticks: {t.n_poses} poses; the board holds 1..{GT_MAX_POSES}")
    for p, row in enumerate(t.ticks):
        if len(row) != t.n_joints:
            raise BoardError(f"ticks[{p}]: {len(row)} goals, expected one per servo ({t.n_joints})")
    if t.goal_size not in (2, 4) or (proto != TableProtocol.DXL2 and (t.goal_size != 2 or t.goal_address > 255)):
        raise BoardError(f"goal register: {t.goal_size} bytes at {t.goal_address} is impossible for "
                         f"{proto.name} (Protocol 1.0 framing takes 2-byte goals at addresses ≤ 255)")
    if not 0 <= t.goal_address <= 0xFFFF:
        raise BoardError(f"goal_address: {t.goal_address} is not 0..65535")
    top_addr = 0xFFFE if proto == TableProtocol.DXL2 else 255
    for field in ("torque_address", "present_address"):
        a = getattr(t, field)
        if a is not None and not 0 <= a <= top_addr:
            raise BoardError(f"{field}: {a} is not a register address 0..{top_addr} for {proto.name}")
    if not GT_MIN_POSE_MS <= t.pose_ms <= GT_MAX_POSE_MS:
        raise BoardError(f"pose_ms: {t.pose_ms} ms; the board plays poses of {GT_MIN_POSE_MS}..{GT_MAX_POSE_MS} ms")
    if not 0 <= t.ramp_ms <= 0xFFFF:
        raise BoardError(f"ramp_ms: {t.ramp_ms} is not 0..65535 ms")
    if t.baud not in SUPPORTED_BAUDS:
        raise BoardError(f"baud: {t.baud} bit/s is not one the board makes; use one of {list(SUPPORTED_BAUDS)}")
    per = 1 + t.goal_size
    packet = (14 if proto == TableProtocol.DXL2 else 8) + per * t.n_joints
    packet_us = (packet + t.n_joints) * 10 * 1_000_000 // t.baud
    if 2 * packet_us > 1000 * t.pose_ms:
        raise BoardError(f"pose_ms: {t.pose_ms} ms is too short for one {packet}-byte packet at {t.baud} bit/s; "
                         "raise the baud rate or the pose period")
    top = 252 if proto == TableProtocol.DXL2 else 253
    for j, sid in enumerate(t.servo_ids):
        if not 0 <= sid <= top:
            raise BoardError(f"servo_ids[{j}]: {sid} is not a servo id 0..{top}")
    if len(set(t.servo_ids)) != t.n_joints:
        raise BoardError("servo_ids: an id appears twice")
    if t.goal_size == 2:
        hi = 0x7FFF if proto == TableProtocol.FEETECH else 0xFFFF
        lo_hi = (0, hi)
    else:
        lo_hi = (-(1 << 31), (1 << 31) - 1)
    for p, row in enumerate(t.ticks):
        for j, v in enumerate(row):
            if not lo_hi[0] <= v <= lo_hi[1]:
                raise BoardError(f"ticks[{p}][{j}]: {v} does not fit the {t.goal_size}-byte goal register "
                                 f"({lo_hi[0]}..{lo_hi[1]})")


def table_from_calibration(gait: Any, calibration: Any, *, baud: int | None = None,
                           ramp_ms: int = DEFAULT_RAMP_MS) -> GaitTable:
    """The gait table for ``gait`` on a calibrated robot: angles → ticks through the calibration.

    ``gait``: a ``gaitbot.gait.Gait``; ``calibration``: a ``gaitbot.robot.Calibration``
    (``load_robot_and_calibration``), the one angle ↔ tick map. Every tick is checked against
    the joint's soft limits there. The goal register (address, size, byte order) comes from the
    servo catalog and must be the same for every servo: the board sends one sync write.
    ``baud``: the bus rate, the robot file's if None. ``pose_s`` is rounded to whole ms.
    ``ramp_ms``: on play the board reads every servo's present position and moves from there to
    pose 0 over this long (0: no ramp; also none when a servo does not answer).
    """
    from gaitbot.servo.catalog import Protocol, Reg

    robot = calibration.robot
    robot.check_gait(gait)
    ticks = calibration.angles_to_ticks(gait.angles_deg)  # (n_poses, n_joints), soft limits checked
    regs = {}
    for js in robot.joints:
        model = js.servo_model
        goal = model.register(Reg.GOAL_POSITION)
        torque = model.register(Reg.TORQUE_ENABLE)
        present = model.register(Reg.PRESENT_POSITION)
        key = (model.protocol, goal.address, goal.size, model.byte_order, torque.address, present.address)
        regs[key] = js.servo
    if len(regs) != 1:
        raise BoardError(f"robot {robot.name!r}: servos {sorted(set(regs.values()))} have different control "
                         "tables; the board drives one kind of servo per bus")
    (protocol, address, size, order, torque_address, present_address), = regs
    proto = {Protocol.DXL1: PROTO_DXL1, Protocol.DXL2: PROTO_DXL2, Protocol.FEETECH: PROTO_FEETECH}[protocol]
    pose_ms = int(round(gait.pose_s * 1000))
    return GaitTable(protocol=proto, goal_address=address, goal_size=size, baud=int(baud or robot.baud),
                     pose_ms=pose_ms, servo_ids=robot.servo_ids,
                     ticks=tuple(tuple(int(t) for t in row) for row in ticks),
                     big_endian=(order == "big"), ramp_ms=ramp_ms, torque_address=torque_address,
                     present_address=present_address)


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


@dataclass(frozen=True)
class Status:
    """The board's answer to ``status`` (layout in firmware/core/app.h)."""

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

    @classmethod
    def parse(cls, d: bytes) -> "Status":
        if len(d) < 28:
            raise BoardError(f"status: a {len(d)}-byte answer is too short; update gaitbot or the firmware")
        u16 = lambda i: int.from_bytes(d[i:i + 2], "little")  # noqa: E731
        u32 = lambda i: int.from_bytes(d[i:i + 4], "little")  # noqa: E731
        try:
            last = Reason(d[9]).name.lower()
        except ValueError:
            last = f"code {d[9]}"
        return cls(state=PLAY_STATES.get(d[0], f"state {d[0]}"), stored=STORE_STATES.get(d[1], f"state {d[1]}"),
                   gait_crc=u16(2), n_joints=d[4], n_poses=d[5], pose_ms=u16(6), pose=d[8], last_error=last,
                   uptime_ms=u32(10), switches=u32(14), staged=u16(18), stage_total=u16(20),
                   generation=u16(22), packets_sent=u32(24), ramped=len(d) > 28 and bool(d[28]))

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
        return f"{play}; {gait}; up {self.uptime_ms / 1000:.1f} s, {self.packets_sent} packets sent"


# --- the link --------------------------------------------------------------------------------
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
            import serial  # pyserial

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
                             f"{REASON_TEXT.get(Reason(last_nak), last_nak)}")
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

    def status(self) -> Status:
        """What the board is doing and what it has stored."""
        return Status.parse(self.transact(Cmd.STATUS))

