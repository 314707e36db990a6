"""One emulated servo: its control table (laid out per the catalog), its motion, its faults.

The control table is a ``bytearray`` at the catalog's addresses, so anything the host may
read or write (mapped by the catalog or not) is there. Present position, velocity, load,
temperature and voltage come from a *motion model*: by default ``SlewMotion`` (moves toward
the goal at the servo's speed while torque is on); a MuJoCo twin can replace it (set
``servo.motion = None`` and push state with ``set_present``) and watch the host's commands
through ``listeners`` (called after every accepted host write) or by reading ``goal_tick``
/ ``torque_enabled``.

Faults, per servo: ``set_absent``, ``silence(n)``, ``corrupt(n)``, ``delay(n, delay_s)``,
``inject_error(name)`` / ``clear_errors()``, ``block()`` (a blocked horn: position frozen,
load at 100 % toward the goal while torque is on, no error bit). (An echoing adapter is a bus-wide fault:
``Emulator.echo``.)
"""

from __future__ import annotations

from typing import Callable
from typing import Protocol as _TypingProtocol

from gaitbot.servo import codec
from gaitbot.servo.catalog import CatalogError, Protocol, Reg, ServoModel, get_servo, max_servo_id

# Hardware errors after which a servo drops torque and refuses to enable it until rebooted
# (the X series' default Shutdown register, and what an AX-12A / Feetech does on overload).
SHUTDOWN_ERRORS = frozenset({"overload", "overheating", "electrical shock", "motor encoder"})

ROOM_TEMPERATURE_C = 25.0

# The error a refused host request gets, by kind; each protocol layer maps the kind to its
# own error code.
ACCESS, RANGE, LIMIT = "access", "range", "limit"


class MotionModel(_TypingProtocol):
    """What moves a servo: called with the seconds since the last call before each packet."""

    def update(self, servo: "EmulatedServo", dt_s: float) -> None: ...


class SlewMotion:
    """Present position moves toward the goal at the goal speed (or no-load speed when the
    goal speed is 0) while torque is on; stays put with torque off. Load reads 0."""

    def update(self, servo: "EmulatedServo", dt_s: float) -> None:
        present, goal = servo.present_tick, servo.goal_tick
        if goal == present or not servo.torque_enabled:
            if servo.moving or servo.get(Reg.PRESENT_VELOCITY):
                servo.set_present(velocity=0, moving=False)
            servo.settled = True  # nothing to do until something is written
            return
        if dt_s <= 0.0:
            return
        speed = servo.speed_ticks_s()
        servo._frac += speed * dt_s
        whole = int(servo._frac)
        servo._frac -= whole
        if abs(goal - present) <= whole:
            new, moving = goal, False
        else:
            new, moving = present + (whole if goal > present else -whole), True
        direction = 1 if goal > present else -1
        servo.set(Reg.PRESENT_POSITION, new)  # goal and present are both in the host's frame
        servo.set_present(velocity=direction * servo.speed_raw(speed), moving=moving)


_SLEW = SlewMotion()  # stateless (its remainder lives on the servo): one serves all


class EmulatedServo:
    """A servo's state as the host sees it over the wire.

    ``servo_id``: its id (the ID register; a host write to it renames the servo).
    ``model``: catalog name. ``position_tick``: where it starts (default mid-range).
    ``motion``: a ``MotionModel`` (default ``SlewMotion``) or None (then only ``set_present``
    moves it).
    ``listeners``: callables ``(servo, reg, value)`` run after every host write that touched
    a catalog register (``reg`` a ``Reg``, ``value`` its new raw value).
    """

    def __init__(self, servo_id: int, model: str = "xl430-w250", *,
                 position_tick: int | None = None,
                 motion: MotionModel | None = _SLEW) -> None:
        self.model: ServoModel = get_servo(model)
        top = max_servo_id(self.model.protocol)
        if isinstance(servo_id, bool) or not isinstance(servo_id, int) or not 0 <= servo_id <= top:
            raise CatalogError(f"servo_id must be an int in 0..{top} ({self.model.protocol.value}), got {servo_id!r}")
        size = max(r.address + r.size for r in self.model.registers.values())
        self.memory = bytearray(size)
        self._regs = dict(self.model.registers)  # Reg (or its string) -> Register
        self._order = self.model.byte_order
        self._at: list[list] = [[] for _ in range(size)]  # address -> registers covering it
        for reg, r in self._regs.items():
            for a in range(r.address, r.address + r.size):
                self._at[a].append((reg, r))
        self.motion: MotionModel | None = motion
        self.listeners: list[Callable[["EmulatedServo", Reg, int], None]] = []
        self.pending_write: tuple[int, bytes] | None = None  # a reg write awaiting action
        self.settled = False  # set by a motion model at rest; any write clears it
        self._write_plan: dict[tuple[int, int], tuple] = {}
        self.error_bits = 0
        self.absent = False
        self.silent_replies = 0
        self.corrupt_replies = 0
        self.late_replies = 0
        self.late_s = 0.1
        self.blocked = False
        self._frac = 0.0
        self._init_table(servo_id, position_tick)

    def _init_table(self, servo_id: int, position_tick: int | None) -> None:
        m = self.model
        mid = m.resolution // 2 if position_tick is None else position_tick
        fw = 45 if m.protocol is Protocol.DXL2 else 3 if m.protocol is Protocol.FEETECH else 24
        defaults = {
            Reg.MODEL_NUMBER: m.model_number, Reg.FIRMWARE_VERSION: fw, Reg.ID: servo_id,
            Reg.BAUD_RATE: m.baud_codes.get(1_000_000, 0), Reg.RETURN_DELAY: 0,
            Reg.MIN_POSITION_LIMIT: 0, Reg.MAX_POSITION_LIMIT: m.max_tick,
            Reg.TEMPERATURE_LIMIT: int(m.max_temperature_c),
            Reg.MAX_VOLTAGE_LIMIT: round(m.voltage_range_v[1] / 0.1),
            Reg.MIN_VOLTAGE_LIMIT: round(m.voltage_range_v[0] / 0.1),
            Reg.GOAL_POSITION: mid, Reg.PRESENT_POSITION: mid,
            Reg.PRESENT_VOLTAGE: round(m.nominal_voltage_v / 0.1),
            Reg.PRESENT_TEMPERATURE: int(ROOM_TEMPERATURE_C),
            Reg.STATUS_RETURN_LEVEL: m.status_levels[1],  # answer everything (the factory value)
            Reg.EEPROM_LOCK: 1,  # Feetech ships locked: EEPROM writes not saved until unlocked
            Reg.POSITION_P_GAIN: int(round(m.default_kp)),  # the factory gain
        }
        for reg, value in defaults.items():
            if reg in m.registers:
                self.set(reg, value)
        self._saved = bytes(self.memory[:m.eeprom_end])  # the EEPROM as a power cycle restores it

    # --- registers -----------------------------------------------------------------
    def get(self, reg: Reg | str) -> int:
        """A register's value (raw units, sign decoded)."""
        r = self._regs.get(reg) or self.model.register(reg)  # the latter raises, listing names
        raw = int.from_bytes(self.memory[r.address:r.address + r.size], self._order)
        if r.signed and raw >= 1 << (8 * r.size - 1):
            return raw - (1 << (8 * r.size))
        if r.sign_bit is not None and raw & (1 << r.sign_bit):
            return -(raw & ((1 << r.sign_bit) - 1))
        return raw

    def set(self, reg: Reg | str, value: int) -> None:
        """Set a register directly (no checks, no listeners): the servo's own side."""
        r = self._regs.get(reg) or self.model.register(reg)
        self.memory[r.address:r.address + r.size] = codec.encode(r, int(value), self._order)
        self.settled = False

    @property
    def servo_id(self) -> int:
        return self.get(Reg.ID)

    @property
    def goal_tick(self) -> int:
        return self.get(Reg.GOAL_POSITION)

    @property
    def present_tick(self) -> int:
        return self.get(Reg.PRESENT_POSITION)

    @property
    def actual_tick(self) -> int:
        """Where the shaft really is: present position without homing offset and drive mode."""
        return self.actual_from_host(self.present_tick)

    def _frame(self) -> tuple[int, bool]:
        m = self.model
        offset = m.homing_sign * self.get(Reg.HOMING_OFFSET) if m.homing_sign else 0
        reverse = Reg.DRIVE_MODE in self._regs and bool(self.get(Reg.DRIVE_MODE) & 1)
        return offset, reverse

    def host_tick(self, actual: int) -> int:
        """The present position the host reads for shaft position ``actual``: X series
        ``actual + Homing_Offset`` (Drive Mode reverse: the shaft mirrored first,
        ``(resolution − actual) mod resolution``, our reading); Feetech STS ``actual − Ofs``."""
        offset, reverse = self._frame()
        if reverse:
            actual = (self.model.resolution - actual) % self.model.resolution
        return int(actual) + offset

    def actual_from_host(self, tick: int) -> int:
        offset, reverse = self._frame()
        actual = int(tick) - offset
        return (self.model.resolution - actual) % self.model.resolution if reverse else actual

    @property
    def return_delay_s(self) -> float:
        """How long the servo waits before a status packet (Return Delay Time)."""
        r = self._regs.get(Reg.RETURN_DELAY)
        return 0.0 if r is None else self.get(Reg.RETURN_DELAY) * r.scale * 1e-6

    def answers(self, instruction_kind: str) -> bool:
        """Whether a status packet goes back, by Status Return Level: ``"ping"`` always,
        ``"read"`` from the model's first level, ``"other"`` (writes, actions) from the second."""
        if instruction_kind == "ping" or Reg.STATUS_RETURN_LEVEL not in self._regs:
            return True
        level = self.get(Reg.STATUS_RETURN_LEVEL)
        reads, everything = self.model.status_levels
        return level >= (reads if instruction_kind == "read" else everything)

    def power_cycle(self) -> None:
        """Power off and on: RAM back to its defaults (torque off, goal = present, errors
        cleared), EEPROM as last saved — on Feetech only what was written while the EEPROM
        lock was 0."""
        actual = self.actual_tick
        self.memory[:len(self._saved)] = self._saved
        if Reg.EEPROM_LOCK in self._regs:
            self.set(Reg.EEPROM_LOCK, 1)
        self.set(Reg.PRESENT_POSITION, self.host_tick(actual))
        self.reboot()

    @property
    def torque_enabled(self) -> bool:
        return bool(self.get(Reg.TORQUE_ENABLE))

    @property
    def moving(self) -> bool:
        return Reg.MOVING in self._regs and bool(self.get(Reg.MOVING))

    def speed_ticks_s(self) -> float:
        """How fast the goal is approached: the goal speed register, or no-load speed if 0."""
        m = self.model
        top = m.no_load_speed_rpm / 60.0 * m.ticks_per_rev
        r = m.registers.get(Reg.GOAL_SPEED)
        raw = abs(self.get(Reg.GOAL_SPEED)) if r is not None else 0
        if raw == 0:
            return top
        if r.unit == "rpm":
            return min(top, raw * r.scale / 60.0 * m.ticks_per_rev)
        return min(top, float(raw))  # tick/s

    def speed_raw(self, ticks_s: float) -> int:
        """``ticks_s`` in the present-velocity register's units."""
        r = self.model.register(Reg.PRESENT_VELOCITY)
        if r.unit == "rpm":
            raw = ticks_s / self.model.ticks_per_rev * 60.0 / r.scale
        else:
            raw = ticks_s
        lo, hi = codec.value_range(r)
        return int(max(lo, min(hi, round(raw))))

    def set_present(self, *, position_tick: int | None = None, velocity: int | None = None,
                    load: int | None = None, temperature_c: float | None = None,
                    voltage_v: float | None = None, moving: bool | None = None) -> None:
        """Push the servo's sensed state (raw units except °C and V), e.g. from a twin."""
        if position_tick is not None:
            self.set(Reg.PRESENT_POSITION, self.host_tick(position_tick))
        if velocity is not None:
            self.set(Reg.PRESENT_VELOCITY, velocity)
        if load is not None:
            self.set(Reg.PRESENT_LOAD, load)
        if temperature_c is not None:
            self.set(Reg.PRESENT_TEMPERATURE, round(temperature_c))
        if voltage_v is not None:
            self.set(Reg.PRESENT_VOLTAGE, round(voltage_v / 0.1))
        if moving is not None and Reg.MOVING in self.model.registers:
            self.set(Reg.MOVING, int(moving))

    def update(self, dt_s: float) -> None:
        """Advance the motion model by ``dt_s`` seconds (skipped while it is settled)."""
        if self.blocked:
            self._strain()
        elif self.motion is not None and not self.settled:
            self.motion.update(self, dt_s)

    def _strain(self) -> None:
        """A blocked horn: position frozen; with torque on and the goal elsewhere the motor
        pushes at its limit (present load 100 % toward the goal), as a stalled servo reads."""
        gap = self.goal_tick - self.present_tick
        load = 0
        if self.torque_enabled and gap:
            r = self.model.register(Reg.PRESENT_LOAD)
            full = 100.0 / r.scale if r.unit == "%" else (self.model.stall_current_a or 0) * 1000 / r.scale
            load = round(full) if gap > 0 else -round(full)
        self.set_present(load=load, velocity=0, moving=False)

    # --- the host's requests -----------------------------------------------------------
    def host_read(self, address: int, length: int) -> bytes | str:
        """The bytes at ``address``, or the error kind (``RANGE``) if outside the table."""
        if length < 1 or address + length > len(self.memory):
            return RANGE
        return bytes(self.memory[address:address + length])

    def host_write(self, address: int, data: bytes) -> str | None:
        """Apply a host write; returns None, or the error kind that refused it.

        Refused: outside the table (``RANGE``); a read-only register or (Protocol 2.0) the
        EEPROM area while torque is on (``ACCESS``); a goal outside the position limits
        (``LIMIT``). Torque enable = 1 is ignored while a shutdown error is latched.
        """
        end = address + len(data)
        if not data or end > len(self.memory):
            return RANGE
        plan = self._write_plan.get((address, end))
        if plan is None:
            plan = self._write_plan[(address, end)] = self._plan(address, end)
        touched, read_only, eeprom, goal, refer = plan
        if read_only:
            return ACCESS
        if eeprom and self.torque_enabled:
            return ACCESS
        if goal is not None:
            new = bytearray(self.memory[goal.address:goal.address + goal.size])
            lo = max(address, goal.address)
            hi = min(end, goal.address + goal.size)
            new[lo - goal.address:hi - goal.address] = data[lo - address:hi - address]
            g = codec.decode(goal, new, self._order)
            if not self.get(Reg.MIN_POSITION_LIMIT) <= g <= self.get(Reg.MAX_POSITION_LIMIT):
                return LIMIT
        torque = self._regs.get(Reg.TORQUE_ENABLE)
        actual = self.actual_tick if refer else None
        self.memory[address:end] = data
        self.settled = False
        if actual is not None:  # homing offset or drive mode changed: present moves, the shaft does not
            self.set(Reg.PRESENT_POSITION, self.host_tick(actual))
        if address < len(self._saved) and self._saves():
            self._saved = bytes(self.memory[:len(self._saved)])
        if torque is not None and self.error_bits and self.error_bits & self._shutdown_mask():
            self.memory[torque.address] = 0  # latched shutdown: torque stays off
        if self.listeners:
            for reg, _ in touched:
                value = self.get(reg)
                for fn in list(self.listeners):
                    fn(self, reg, value)
        return None

    def _plan(self, address: int, end: int) -> tuple:
        """What a write to [address, end) touches: (registers, any read-only, in the P2
        EEPROM area (locked while torque is on), the goal register if touched)."""
        touched = list(dict.fromkeys(t for a in range(address, end) for t in self._at[a]))
        torque = self._regs.get(Reg.TORQUE_ENABLE)
        eeprom = self.model.protocol is Protocol.DXL2 and torque is not None and \
            address < torque.address
        goal = self._regs.get(Reg.GOAL_POSITION)
        hits_goal = goal is not None and goal.address < end and address < goal.address + goal.size
        refer = any(reg in (Reg.HOMING_OFFSET, Reg.DRIVE_MODE) for reg, _ in touched)
        return (touched, any(not r.writable for _, r in touched), eeprom,
                goal if hits_goal else None, refer)

    def _saves(self) -> bool:
        """Whether an EEPROM write now is kept over a power cycle (Feetech: lock open)."""
        return Reg.EEPROM_LOCK not in self._regs or self.get(Reg.EEPROM_LOCK) == 0

    def reboot(self) -> None:
        """What a reboot does: errors cleared, torque off, goal = present."""
        self.error_bits = 0
        self._sync_error_register()
        self.set(Reg.TORQUE_ENABLE, 0)
        self.set(Reg.GOAL_POSITION, self.present_tick)

    # --- faults ------------------------------------------------------------------------
    def set_absent(self, absent: bool = True) -> None:
        """An unplugged servo: it hears nothing and answers nothing."""
        self.absent = bool(absent)

    def silence(self, n: int = 1) -> None:
        """Carry out the next ``n`` requests but send no reply (a lost status packet)."""
        self.silent_replies = int(n)

    def corrupt(self, n: int = 1) -> None:
        """Send the next ``n`` replies with a wrong checksum / CRC."""
        self.corrupt_replies = int(n)

    def delay(self, n: int = 1, delay_s: float = 0.1) -> None:
        """Send the next ``n`` replies ``delay_s`` late (after the host stopped waiting)."""
        self.late_replies = int(n)
        self.late_s = float(delay_s)

    def block(self, blocked: bool = True) -> None:
        """A blocked horn (a leg caught, a hand on it): the position stays where it is and, while
        torque is on and the goal is elsewhere, present load reads 100 % toward the goal. No
        error bit is set (a real servo sets overload only after its own, longer, time)."""
        self.blocked = bool(blocked)
        if not self.blocked:
            self.set_present(load=0)
        self.settled = False

    def inject_error(self, name: str) -> None:
        """Latch a hardware error by the catalog's name for it (``overload``,
        ``overheating``, ``input voltage``, ...). A shutdown error drops torque."""
        bits = {v: b for b, v in self.model.error_bits.items()}
        if name not in bits:
            raise CatalogError(f"{self.model.name} has no hardware error {name!r}; "
                               f"it has: {', '.join(bits)}")
        self.error_bits |= 1 << bits[name]
        self._sync_error_register()
        if name in SHUTDOWN_ERRORS and Reg.TORQUE_ENABLE in self.model.registers:
            self.set(Reg.TORQUE_ENABLE, 0)

    def clear_errors(self) -> None:
        self.error_bits = 0
        self._sync_error_register()

    def _sync_error_register(self) -> None:
        if self.model.error_register is not None:
            self.set(self.model.error_register, self.error_bits)

    def _shutdown_mask(self) -> int:
        return sum(1 << b for b, v in self.model.error_bits.items() if v in SHUTDOWN_ERRORS)

    def take_reply_fault(self) -> str | None:
        """Which fault (if any) the next reply suffers: ``silent``, ``corrupt`` or ``late``;
        counts it off."""
        for name in ("silent", "corrupt", "late"):
            attr = f"{name}_replies"
            if getattr(self, attr) > 0:
                setattr(self, attr, getattr(self, attr) - 1)
                return name
        return None
