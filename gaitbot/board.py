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

The protocol's constants, codes and messages come from ``gaitbot.board_protocol``, generated
from ``firmware/protocol.toml`` with the C header the firmware uses; the shared test vectors
(``firmware/vectors/``) hold frames, tables and status replies made by each side for the other.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass
from typing import Any, Callable, Iterable, NamedTuple

from gaitbot.board_protocol import (
    FAULT_TEXT,
    GT_FEETECH_GOAL_MAX,
    GT_FLAG_BIG_ENDIAN,
    GT_FORMAT,
    GT_HEADER_BYTES,
    GT_MAX_BYTES,
    GT_MAX_JOINTS,
    GT_MAX_POSE_MS,
    GT_MAX_POSES,
    GT_MIN_POSE_MS,
    GT_NO_REGISTER,
    HOST_BAUD,
    LINK_CHUNK_MAX,
    LINK_MAX_PAYLOAD,
    LINK_NAK,
    LINK_OVERHEAD,
    LINK_PROTOCOL_VERSION,
    LINK_REPLY_BIT,
    LINK_START,
    PLAY_STATES,
    PROTOCOL_FAMILY,
    PROTOCOL_TEXT,
    REASON_TEXT,
    STATUS_FIELDS,
    STORE_STATES,
    SUPPORTED_BAUDS,
    TABLE_ERRORS,
    WATCH_BLOCK_BYTES,
    WATCH_MAX_READ,
    WATCH_NO_LOAD,
    Cmd,
    Fault,
    Reason,
    TableErr,
    TableProtocol,
)
from gaitbot.errors import PORT_FAILURES, TORQUE_UNKNOWN, GaitbotError, HardwareFault, describe_port_failure
from gaitbot.servo.catalog import max_servo_id
from gaitbot.servo.emulator.packets import crc16

__all__ = ["GT_MAX_BYTES", "GT_MAX_JOINTS", "GT_MAX_POSES", "LINK_CHUNK_MAX", "LINK_NAK", "LINK_REPLY_BIT",
           "HOST_BAUD", "SUPPORTED_BAUDS", "TABLE_ERRORS", "REASON_TEXT", "Cmd", "Reason", "TableErr",
           "TableProtocol", "crc16", "BoardError", "TableError", "GaitTable", "Board", "Status", "Hello",
           "Frame", "FrameReader", "encode_frame", "table_from_calibration", "DEFAULT_RAMP_MS",
           "PROTO_DXL1", "PROTO_DXL2", "PROTO_FEETECH", "FaultWatch", "Fault", "FAULT_TEXT"]

DEFAULT_RAMP_MS = 1000  # ramp from the present pose to pose 0 on play (our reading: a gentle start)
# The fault watch the host asks for (firmware/PROTOCOL.md "Fault watch"); our reading of "near
# the limit", "far from the goal" and "several times": 90 % of full load, 20°, 3 reads.
WATCH_PERIOD_MS = 10          # one servo read at most every 10 ms (8 servos: each every 80 ms)
WATCH_LOAD_FRACTION = 0.9     # |load| at 90 % of the servo's full scale counts as near the limit
WATCH_POSITION_ERROR_DEG = 20.0
WATCH_STALL_MS = 1000         # far and loaded for longer than 1 s: a stall
WATCH_SILENT_MAX = 3          # three reads in a row without a good reply: a silent servo
# Status-packet error bits of Protocol 1.0 framing that report a bad command, not the servo.
_COMMAND_ERRORS = frozenset({"angle limit", "range", "checksum", "instruction"})
PROTO_DXL1, PROTO_DXL2, PROTO_FEETECH = TableProtocol.DXL1, TableProtocol.DXL2, TableProtocol.FEETECH


class BoardError(GaitbotError):
    """The board refused a command, did not answer, or a gait table is invalid."""


class TableError(BoardError):
    """A gait table the board would refuse; ``code``: the ``TableErr`` the board would send."""

    def __init__(self, code: TableErr, message: str) -> None:
        super().__init__(message)
        self.code = TableErr(code)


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


# --- frames (crc16: the one CRC-16 of Dynamixel 2.0, shared with the servo emulator) ------------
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


# --- the gait table --------------------------------------------------------------------------
@dataclass(frozen=True)
class FaultWatch:
    """The fault watch the board runs during playback (the table's optional watch block).

    Every ``period_ms`` the board reads ``length`` bytes from ``address`` of one servo, in turn:
    the present position sits at ``position_offset`` (goal-size bytes), the present load (2
    bytes) at ``load_offset`` (None: no load register, no stall check), two's complement when
    ``load_sign_bit`` is 15, else sign-magnitude with the sign in that bit. A status error bit of
    ``hw_mask`` is a hardware error; ``|goal - present| > position_error`` ticks while ``|load| >=
    load_limit`` for longer than ``stall_ms`` a stall; ``silent_max`` reads in a row without a good
    reply a silent servo. Then it sends ``stand`` (one tick per joint), and torque off a second later.
    """

    address: int
    length: int
    position_offset: int
    stand: tuple[int, ...]
    load_offset: int | None = None
    load_sign_bit: int = 15
    load_limit: int = 0xFFFF
    position_error: int = 0xFFFF
    stall_ms: int = WATCH_STALL_MS
    silent_max: int = WATCH_SILENT_MAX
    period_ms: int = WATCH_PERIOD_MS
    hw_mask: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "stand", tuple(int(t) for t in self.stand))

    def to_bytes(self) -> bytes:
        """The watch block and the stand pose, as they follow the ticks (firmware/core/gait_table.h)."""
        load = WATCH_NO_LOAD if self.load_offset is None else self.load_offset
        out = self.address.to_bytes(2, "little") + bytes((self.length, self.position_offset, load,
                                                          self.load_sign_bit))
        for v in (self.load_limit, self.position_error, self.stall_ms):
            out += v.to_bytes(2, "little")
        out += bytes((self.silent_max, self.period_ms, self.hw_mask))
        return out + b"".join(t.to_bytes(4, "little", signed=True) for t in self.stand)

    @classmethod
    def from_bytes(cls, q: bytes, n_joints: int) -> "FaultWatch":
        u16 = lambda i: int.from_bytes(q[i:i + 2], "little")  # noqa: E731
        b = WATCH_BLOCK_BYTES
        return cls(address=u16(0), length=q[2], position_offset=q[3],
                   load_offset=None if q[4] == WATCH_NO_LOAD else q[4], load_sign_bit=q[5], load_limit=u16(6),
                   position_error=u16(8), stall_ms=u16(10), silent_max=q[12], period_ms=q[13], hw_mask=q[14],
                   stand=tuple(int.from_bytes(q[b + 4 * j:b + 4 * j + 4], "little", signed=True)
                               for j in range(n_joints)))


@dataclass(frozen=True)
class GaitTable:
    """What the board plays: goal ticks ``ticks[pose][joint]`` for servos ``servo_ids[joint]``.

    ``protocol``: ``TableProtocol``; ``goal_address`` / ``goal_size`` (bytes, 2 or 4): the
    goal-position register from the servo catalog; ``big_endian``: Feetech SCS goal byte order;
    ``baud``: servo bus bit/s; ``pose_ms``: how long each pose is held; ``ramp_ms``: ramp from
    the present pose on start (the firmware uses it only when it can read the bus).
    ``torque_address``: the 1-byte torque-enable register the board sets to 1 for every servo
    on play (None: the board sends no torque-enable); ``present_address``: the present-position
    register (``goal_size`` bytes), for the ramp (None: none). ``watch``: the fault watch
    (``FaultWatch``; None: the board does not watch the servos).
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
    watch: FaultWatch | None = None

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
        return head + body + (self.watch.to_bytes() if self.watch else b"")

    @classmethod
    def from_bytes(cls, data: bytes) -> "GaitTable":
        """Parse a serialised table; raises ``TableError`` naming the bad field, with the board's code."""
        if len(data) < GT_HEADER_BYTES:
            raise TableError(TableErr.LENGTH, f"gait table: {len(data)} bytes, shorter than the "
                             f"{GT_HEADER_BYTES}-byte header")
        if data[0] != GT_FORMAT:
            raise TableError(TableErr.FORMAT, f"gait table: format {data[0]}, this gaitbot writes {GT_FORMAT}")
        n_j, n_p = data[3], data[4]
        _check_shape(n_j, n_p)
        want = GT_HEADER_BYTES + n_j + 4 * n_j * n_p
        watched = want + WATCH_BLOCK_BYTES + 4 * n_j
        if len(data) not in (want, watched):
            raise TableError(TableErr.LENGTH, f"gait table: {len(data)} bytes, expected {want} for "
                             f"{n_j} joints × {n_p} poses ({watched} with the fault watch)")
        if data[2] & ~GT_FLAG_BIG_ENDIAN:
            raise TableError(TableErr.PROTOCOL, f"gait table: flags {data[2]:#04x}; only bit 0 (big-endian) exists")
        ids = tuple(data[GT_HEADER_BYTES:GT_HEADER_BYTES + n_j])
        q = GT_HEADER_BYTES + n_j
        ticks = tuple(tuple(int.from_bytes(data[q + 4 * (p * n_j + j):q + 4 * (p * n_j + j) + 4], "little",
                                           signed=True) for j in range(n_j)) for p in range(n_p))
        return cls(protocol=data[1], goal_address=int.from_bytes(data[6:8], "little"), goal_size=data[5],
                   baud=int.from_bytes(data[12:16], "little"), pose_ms=int.from_bytes(data[8:10], "little"),
                   servo_ids=ids, ticks=ticks, big_endian=bool(data[2] & GT_FLAG_BIG_ENDIAN),
                   ramp_ms=int.from_bytes(data[10:12], "little"),
                   torque_address=_reg_or_none(int.from_bytes(data[16:18], "little")),
                   present_address=_reg_or_none(int.from_bytes(data[18:20], "little")),
                   watch=FaultWatch.from_bytes(data[want:], n_j) if len(data) == watched else None)


def _reg_or_none(address: int) -> int | None:
    return None if address == GT_NO_REGISTER else address


def _check_shape(n_joints: int, n_poses: int) -> None:
    """Joints and poses within what the board holds."""
    if not 1 <= n_joints <= GT_MAX_JOINTS:
        raise TableError(TableErr.JOINTS, f"servo_ids: {n_joints} joints; the board holds 1..{GT_MAX_JOINTS}")
    if not 1 <= n_poses <= GT_MAX_POSES:
        raise TableError(TableErr.POSES, f"ticks: {n_poses} poses; the board holds 1..{GT_MAX_POSES}")


def _validate_table(t: GaitTable) -> None:
    """The firmware's checks (gt_validate, in its order and with its codes: ``TableError.code``),
    with messages naming the field and the fix; limits from the protocol file."""
    try:
        proto = TableProtocol(t.protocol)
    except ValueError:
        known = ", ".join(f"{int(p)} {PROTOCOL_TEXT[p]}" for p in TableProtocol)
        raise TableError(TableErr.PROTOCOL, f"protocol: {t.protocol!r} is not one of {known}") from None
    if t.big_endian and proto != TableProtocol.FEETECH:
        raise TableError(TableErr.PROTOCOL, "big_endian: only Feetech SCS servos are big-endian")
    _check_shape(t.n_joints, t.n_poses)
    for p, row in enumerate(t.ticks):
        if len(row) != t.n_joints:
            raise TableError(TableErr.LENGTH, f"ticks[{p}]: {len(row)} goals, expected one per servo ({t.n_joints})")
    if t.goal_size not in (2, 4) or (proto != TableProtocol.DXL2 and (t.goal_size != 2 or t.goal_address > 255)):
        raise TableError(TableErr.GOAL, f"goal register: {t.goal_size} bytes at {t.goal_address} is impossible for "
                         f"{proto.name} (Protocol 1.0 framing takes 2-byte goals at addresses ≤ 255)")
    if not 0 <= t.goal_address <= 0xFFFF:
        raise TableError(TableErr.GOAL, f"goal_address: {t.goal_address} is not 0..65535")
    top_addr = GT_NO_REGISTER - 1 if proto == TableProtocol.DXL2 else 255
    for field in ("torque_address", "present_address"):
        a = getattr(t, field)
        if a is not None and not 0 <= a <= top_addr:
            raise TableError(TableErr.GOAL, f"{field}: {a} is not a register address 0..{top_addr} for {proto.name}")
    if not GT_MIN_POSE_MS <= t.pose_ms <= GT_MAX_POSE_MS:
        raise TableError(TableErr.PERIOD, f"pose_ms: {t.pose_ms} ms; the board plays poses of "
                         f"{GT_MIN_POSE_MS}..{GT_MAX_POSE_MS} ms")
    if not 0 <= t.ramp_ms <= 0xFFFF:
        raise TableError(TableErr.PERIOD, f"ramp_ms: {t.ramp_ms} is not 0..65535 ms")
    if t.baud not in SUPPORTED_BAUDS:
        raise TableError(TableErr.BAUD, f"baud: {t.baud} bit/s is not one the board makes; "
                         f"use one of {list(SUPPORTED_BAUDS)}")
    per = 1 + t.goal_size
    packet = (14 if proto == TableProtocol.DXL2 else 8) + per * t.n_joints
    packet_us = (packet + t.n_joints) * 10 * 1_000_000 // t.baud
    if 2 * packet_us > 1000 * t.pose_ms:
        raise TableError(TableErr.PERIOD, f"pose_ms: {t.pose_ms} ms is too short for one {packet}-byte packet "
                         f"at {t.baud} bit/s; raise the baud rate or the pose period")
    top = max_servo_id(PROTOCOL_FAMILY[proto])
    for j, sid in enumerate(t.servo_ids):
        if not 0 <= sid <= top:
            raise TableError(TableErr.ID, f"servo_ids[{j}]: {sid} is not a servo id 0..{top} ({PROTOCOL_TEXT[proto]})")
    if len(set(t.servo_ids)) != t.n_joints:
        raise TableError(TableErr.ID, "servo_ids: an id appears twice")
    if t.goal_size == 2:
        lo_hi = (0, GT_FEETECH_GOAL_MAX if proto == TableProtocol.FEETECH else 0xFFFF)
    else:
        lo_hi = (-(1 << 31), (1 << 31) - 1)
    for p, row in enumerate(t.ticks):
        for j, v in enumerate(row):
            if not lo_hi[0] <= v <= lo_hi[1]:
                raise TableError(TableErr.TICK, f"ticks[{p}][{j}]: {v} does not fit the {t.goal_size}-byte goal "
                                 f"register ({lo_hi[0]}..{lo_hi[1]})")
    if t.watch is not None:
        _validate_watch(t, t.watch, lo_hi)


def _validate_watch(t: GaitTable, w: FaultWatch, lo_hi: tuple[int, int]) -> None:
    """The firmware's checks of the watch block (validate_watch), then the stand pose's ticks."""
    bad = []
    if not 1 <= w.length <= WATCH_MAX_READ:
        bad.append(f"length {w.length} is not 1..{WATCH_MAX_READ} bytes")
    if w.position_offset + t.goal_size > w.length:
        bad.append(f"the {t.goal_size}-byte position at {w.position_offset} is past the {w.length}-byte read")
    if w.load_offset is not None and w.load_offset + 2 > w.length:
        bad.append(f"the 2-byte load at {w.load_offset} is past the {w.length}-byte read")
    if not 0 <= w.load_sign_bit <= 15:
        bad.append(f"load_sign_bit {w.load_sign_bit} is not 0..15")
    if w.silent_max < 1 or w.period_ms < 1:
        bad.append("silent_max and period_ms must be at least 1")
    if t.protocol != TableProtocol.DXL2 and w.address + w.length > 256:
        bad.append(f"registers {w.address}..{w.address + w.length - 1} are past 255 (Protocol 1.0 framing)")
    for name, v, top in (("address", w.address, 0xFFFF), ("load_limit", w.load_limit, 0xFFFF),
                         ("position_error", w.position_error, 0xFFFF), ("stall_ms", w.stall_ms, 0xFFFF),
                         ("silent_max", w.silent_max, 255), ("period_ms", w.period_ms, 255),
                         ("hw_mask", w.hw_mask, 255)):
        if not 0 <= v <= top:
            bad.append(f"{name} {v} is not 0..{top}")
    if bad:
        raise TableError(TableErr.WATCH, "watch: " + "; ".join(bad))
    if len(w.stand) != t.n_joints:
        raise TableError(TableErr.LENGTH, f"watch.stand: {len(w.stand)} ticks, expected one per servo ({t.n_joints})")
    for j, v in enumerate(w.stand):
        if not lo_hi[0] <= v <= lo_hi[1]:
            raise TableError(TableErr.TICK, f"watch.stand[{j}]: {v} does not fit the {t.goal_size}-byte goal "
                             f"register ({lo_hi[0]}..{lo_hi[1]})")


def watch_for(model: Any, stand: Iterable[int], *, with_load: bool = True) -> FaultWatch:
    """The fault watch for servos of catalog ``model`` (a ``ServoModel``): one read that holds the
    present position and, where it fits in one read, the present load; stop at ``stand`` (ticks)."""
    from gaitbot.servo.catalog import Protocol, Reg

    pos = model.register(Reg.PRESENT_POSITION)
    load = model.registers.get(Reg.PRESENT_LOAD) if with_load else None
    full = None
    if load is not None and load.size == 2:
        if load.unit == "%":
            full = 100.0 / load.scale
        elif load.unit == "mA" and model.stall_current_a:
            full = model.stall_current_a * 1000.0 / load.scale
    start = min(pos.address, load.address) if full else pos.address
    end = max(pos.address + pos.size, load.address + 2) if full else pos.address + pos.size
    if end - start > WATCH_MAX_READ:
        start, end, full = pos.address, pos.address + pos.size, None
    if model.protocol is Protocol.DXL2:
        hw_mask = 0x80  # the status packet's alert bit: the hardware error register says which
    else:
        hw_mask = sum(1 << b for b, name in model.error_bits.items() if name not in _COMMAND_ERRORS)
    return FaultWatch(address=start, length=end - start, position_offset=pos.address - start,
                      load_offset=load.address - start if full else None,
                      load_sign_bit=15 if not full or load.signed or load.sign_bit is None else load.sign_bit,
                      load_limit=int(round(WATCH_LOAD_FRACTION * full)) if full else 0xFFFF,
                      position_error=int(round(model.ticks_per_rev * WATCH_POSITION_ERROR_DEG / 360.0)),
                      hw_mask=hw_mask, stand=tuple(stand))


def table_from_calibration(gait: Any, calibration: Any, *, baud: int | None = None,
                           ramp_ms: int = DEFAULT_RAMP_MS, watch: bool = True) -> GaitTable:
    """The gait table for ``gait`` on a calibrated robot: angles → ticks through the calibration.

    ``gait``: a ``gaitbot.gait.Gait``; ``calibration``: a ``gaitbot.robot.Calibration``
    (``load_robot_and_calibration``), the one angle ↔ tick map. Every tick is checked against
    the joint's soft limits there. The goal register (address, size, byte order) comes from the
    servo catalog and must be the same for every servo: the board sends one sync write.
    ``baud``: the bus rate, the robot file's if None. ``pose_s`` is rounded to whole ms.
    ``ramp_ms``: on play the board reads every servo's present position and moves from there to
    pose 0 over this long (0: no ramp; also none when a servo does not answer).
    ``watch``: the board watches the servos while it plays (``watch_for``; the stand pose is
    every joint at 180°, the calibration's neutral ticks) and stops on a fault.
    """
    from gaitbot.servo.catalog import Reg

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
    proto = next(p for p, family in PROTOCOL_FAMILY.items() if family == protocol.value)
    pose_ms = int(round(gait.pose_s * 1000))
    fault_watch = None
    if watch:
        neutral = calibration.neutral_ticks()
        stand = [neutral[sid] for sid in robot.servo_ids]
        blocks = {watch_for(js.servo_model, stand) for js in robot.joints}
        # servos whose load registers differ: watch position, errors and silence only
        fault_watch = blocks.pop() if len(blocks) == 1 else watch_for(robot.joints[0].servo_model, stand,
                                                                      with_load=False)
    return GaitTable(protocol=proto, goal_address=address, goal_size=size, baud=int(baud or robot.baud),
                     pose_ms=pose_ms, servo_ids=robot.servo_ids,
                     ticks=tuple(tuple(int(t) for t in row) for row in ticks),
                     big_endian=(order == "big"), ramp_ms=ramp_ms, torque_address=torque_address,
                     present_address=present_address, watch=fault_watch)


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

