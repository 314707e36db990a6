"""The gait table the board stores and plays: codec, the firmware's checks, the fault watch,
and the table for a calibrated robot.

``GaitTable`` holds goal ticks already converted on the host; ``to_bytes`` / ``from_bytes`` are
the stored layout (``firmware/core/gait_table.h``), and every table is checked on creation
the way the firmware's ``gt_validate`` checks it, with its codes (``TableError.code``) and the
protocol file's limits. ``FaultWatch`` is the table's optional watch block, ``watch_for`` the
one for a catalog servo. ``table_from_calibration`` turns a gait into a table through a
robot's calibration (``gaitbot.robot``: the one angle → tick mapping, soft limits checked).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

from gaitbot.board.link import BoardError
from gaitbot.board_protocol import (
    GT_FEETECH_GOAL_MAX,
    GT_FLAG_BIG_ENDIAN,
    GT_FORMAT,
    GT_HEADER_BYTES,
    GT_MAX_JOINTS,
    GT_MAX_POSE_MS,
    GT_MAX_POSES,
    GT_MIN_POSE_MS,
    GT_NO_REGISTER,
    PROTOCOL_FAMILY,
    PROTOCOL_TEXT,
    SUPPORTED_BAUDS,
    TABLE_HEADER_FIELDS,
    WATCH_BLOCK_BYTES,
    WATCH_MAX_READ,
    WATCH_NO_LOAD,
    TableErr,
    TableProtocol,
)
from gaitbot.gait import Gait
from gaitbot.protections import StallLimits
from gaitbot.robot import Calibration, degrees_to_ticks
from gaitbot.servo.catalog import Protocol, Reg, ServoModel, max_servo_id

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


class TableError(BoardError):
    """A gait table the board would refuse; ``code``: the ``TableErr`` the board would send."""

    def __init__(self, code: TableErr, message: str) -> None:
        super().__init__(message)
        self.code = TableErr(code)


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
        fields = {"format": GT_FORMAT, "protocol": int(self.protocol),
                  "flags": GT_FLAG_BIG_ENDIAN if self.big_endian else 0, "n_joints": self.n_joints,
                  "n_poses": self.n_poses, "goal_size": self.goal_size, "goal_addr": self.goal_address,
                  "pose_ms": self.pose_ms, "ramp_ms": self.ramp_ms, "baud": self.baud,
                  "torque_addr": GT_NO_REGISTER if self.torque_address is None else self.torque_address,
                  "present_addr": GT_NO_REGISTER if self.present_address is None else self.present_address}
        head = bytearray(GT_HEADER_BYTES)
        for name, offset, size in TABLE_HEADER_FIELDS:  # the layout generated from firmware/protocol.toml
            head[offset:offset + size] = fields[name].to_bytes(size, "little")
        head = bytes(head)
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
        h = {name: int.from_bytes(data[offset:offset + size], "little") for name, offset, size in TABLE_HEADER_FIELDS}
        if h["format"] != GT_FORMAT:
            raise TableError(TableErr.FORMAT, f"gait table: format {h['format']}, this gaitbot writes {GT_FORMAT}")
        n_j, n_p = h["n_joints"], h["n_poses"]
        _check_shape(n_j, n_p)
        want = GT_HEADER_BYTES + n_j + 4 * n_j * n_p
        watched = want + WATCH_BLOCK_BYTES + 4 * n_j
        if len(data) not in (want, watched):
            raise TableError(TableErr.LENGTH, f"gait table: {len(data)} bytes, expected {want} for "
                             f"{n_j} joints × {n_p} poses ({watched} with the fault watch)")
        if h["flags"] & ~GT_FLAG_BIG_ENDIAN:
            raise TableError(TableErr.PROTOCOL, f"gait table: flags {h['flags']:#04x}; only bit 0 (big-endian) exists")
        ids = tuple(data[GT_HEADER_BYTES:GT_HEADER_BYTES + n_j])
        q = GT_HEADER_BYTES + n_j
        ticks = tuple(tuple(int.from_bytes(data[q + 4 * (p * n_j + j):q + 4 * (p * n_j + j) + 4], "little",
                                           signed=True) for j in range(n_j)) for p in range(n_p))
        return cls(protocol=h["protocol"], goal_address=h["goal_addr"], goal_size=h["goal_size"],
                   baud=h["baud"], pose_ms=h["pose_ms"], servo_ids=ids, ticks=ticks,
                   big_endian=bool(h["flags"] & GT_FLAG_BIG_ENDIAN), ramp_ms=h["ramp_ms"],
                   torque_address=_reg_or_none(h["torque_addr"]),
                   present_address=_reg_or_none(h["present_addr"]),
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


def watch_for(model: ServoModel, stand: Iterable[int], *, with_load: bool = True,
              limits: StallLimits | None = None) -> FaultWatch:
    """The fault watch for servos of catalog ``model`` (a ``ServoModel``): one read that holds the
    present position and, where it fits in one read, the present load; stop at ``stand`` (ticks).
    ``limits``: the robot's ``[stall]`` (``gaitbot.protections``: the board applies the same stall
    and overload rule as deploy and the twin); None: ``WATCH_LOAD_FRACTION``,
    ``WATCH_POSITION_ERROR_DEG`` and ``WATCH_STALL_MS``."""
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
    fraction, error_deg, stall_ms = WATCH_LOAD_FRACTION, WATCH_POSITION_ERROR_DEG, WATCH_STALL_MS
    if limits is not None:
        fraction, error_deg, stall_ms = limits.load_pct / 100.0, limits.error_deg, int(round(limits.timeout_s * 1000))
    return FaultWatch(address=start, length=end - start, position_offset=pos.address - start,
                      load_offset=load.address - start if full else None,
                      load_sign_bit=15 if not full or load.signed or load.sign_bit is None else load.sign_bit,
                      load_limit=int(round(fraction * full)) if full else 0xFFFF,
                      position_error=int(degrees_to_ticks(error_deg, model.ticks_per_rev)), stall_ms=stall_ms,
                      hw_mask=hw_mask, stand=tuple(stand))


def table_from_calibration(gait: Gait, calibration: Calibration, *, baud: int | None = None,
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
        limits = robot.stall_limits if robot.stall_limits.enabled else None
        blocks = {watch_for(js.servo_model, stand, limits=limits, with_load=limits is not None) for js in robot.joints}
        # servos whose load registers differ: watch position, errors and silence only
        fault_watch = blocks.pop() if len(blocks) == 1 else watch_for(robot.joints[0].servo_model, stand,
                                                                      with_load=False)
    return GaitTable(protocol=proto, goal_address=address, goal_size=size, baud=int(baud or robot.baud),
                     pose_ms=pose_ms, servo_ids=robot.servo_ids,
                     ticks=tuple(tuple(int(t) for t in row) for row in ticks),
                     big_endian=(order == "big"), ramp_ms=ramp_ms, torque_address=torque_address,
                     present_address=present_address, watch=fault_watch)




def servo_settings(calibration: Calibration) -> list[tuple[str, int, int, dict[int, int]]]:
    """The sync writes that set the servos as deploy's preflight does (``deploy.preflight``
    ``sync_position_limits`` and ``sync_position_gains``), for the board to send
    (``Board.servo_write``), in order: torque off, the EEPROM lock opened (Feetech), each
    servo's own position limits = the calibration's soft limits, its position P gain = the robot
    file's ``kp`` (else the factory gain), the lock closed. ``[(register name, address, size,
    {id: value})]``, one write per register and address (servos of one kind share one)."""
    limits = {jc.servo_id: jc for jc in calibration.joints}
    joints = calibration.robot.joints
    steps = [(Reg.TORQUE_ENABLE, lambda js, m: 0), (Reg.EEPROM_LOCK, lambda js, m: 0),
             (Reg.MIN_POSITION_LIMIT, lambda js, m: limits[js.servo_id].min_tick),
             (Reg.MAX_POSITION_LIMIT, lambda js, m: limits[js.servo_id].max_tick),
             (Reg.POSITION_P_GAIN, lambda js, m: round(js.kp if js.kp is not None else m.default_kp)),
             (Reg.EEPROM_LOCK, lambda js, m: 1)]
    out: list[tuple[str, int, int, dict[int, int]]] = []
    for reg, value in steps:
        step: dict[tuple[int, int], dict[int, int]] = {}
        for js in joints:
            r = js.servo_model.registers.get(reg)
            if r is not None:
                step.setdefault((r.address, r.size), {})[js.servo_id] = int(value(js, js.servo_model))
        out += [(reg.value, addr, size, vals) for (addr, size), vals in step.items()]
    return out
