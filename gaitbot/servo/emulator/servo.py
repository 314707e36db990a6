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

from gaitbot.servo import codec, tables
from gaitbot.servo.catalog import CatalogError, Protocol, Reg, Register, ServoModel, max_servo_id
from gaitbot.servo.servo_file import get_servo

# Hardware errors after which a servo drops torque and refuses to enable it until rebooted
# (the X series' default Shutdown register, and what an AX-12A / Feetech does on overload).
SHUTDOWN_ERRORS = frozenset({"overload", "overheating", "electrical shock", "motor encoder"})

ROOM_TEMPERATURE_C = 25.0

# The error a refused host request gets, by kind; each protocol layer maps the kind to its
# own error code. ACCESS: read-only, EEPROM locked by torque, or an address the table does not
# define; RANGE: a value outside what the register accepts; LIMIT: a goal outside the position
# limits; LENGTH: part of a multi-byte register (Protocol 2.0); FAIL: the servo cannot do it now.
ACCESS, RANGE, LIMIT, LENGTH, FAIL = "access", "range", "limit", "length", "fail"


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
        m = self.model
        size = max([r.address + r.size for r in m.registers.values()]
                   + [f.address + f.size for f in m.control_table])
        self.memory = bytearray(size)
        self._regs = dict(m.registers)  # Reg (or its string) -> Register
        self._order = m.byte_order
        self._at: list[list] = [[] for _ in range(size)]  # address -> registers covering it
        for reg, r in self._regs.items():
            for a in range(r.address, r.address + r.size):
                self._at[a].append((reg, r))
        # The maker's whole table (where the catalog has it): address -> field covering it.
        self._field_at: list[tuple[tables.Field, Register] | None] = [None] * size
        for f in m.control_table:
            r = Register(f.address, f.size, writable=f.writable, signed=f.signed, sign_bit=f.sign_bit)
            for a in range(f.address, f.address + f.size):
                self._field_at[a] = (f, r)
        self._defined = bool(m.control_table)  # writes outside the table's fields are refused
        self._p2 = m.protocol is Protocol.DXL2
        # Indirect Data n -> the Indirect Address n register that names its target (X series).
        self._indirect: dict[int, int] = {}
        if any(f.name == "Indirect Address 1" for f in m.control_table):
            for first_address, first_data, count in tables.X_INDIRECT_BANKS:
                for k in range(count):
                    self._indirect[first_data + k] = first_address + 2 * k
        self._by_name = {f.name: f for f in m.control_table}
        self._rates = {code: rate for rate, code in m.baud_codes.items()}  # Baud Rate register -> bit/s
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
        self.baud_override: int | None = None  # a rate the catalog has no code for (until written)
        self._frac = 0.0
        self._init_table(servo_id, position_tick)

    def _init_table(self, servo_id: int, position_tick: int | None) -> None:
        m = self.model
        for f, r in {id(e[0]): e for e in self._field_at if e is not None}.values():
            if f.factory is not None:  # every register at its factory value first
                self.memory[f.address:f.address + f.size] = codec.encode(r, f.factory, self._order)
        mid = m.resolution // 2 if position_tick is None else position_tick
        fw = 45 if m.protocol is Protocol.DXL2 else 3 if m.protocol is Protocol.FEETECH else 24
        tabled = {self._field_at[r.address][0].address for r in m.registers.values()
                  if self._field_at[r.address] is not None and self._field_at[r.address][0].factory is not None}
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
        own = (Reg.ID, Reg.BAUD_RATE, Reg.GOAL_POSITION, Reg.PRESENT_POSITION, Reg.EEPROM_LOCK)
        for reg, value in defaults.items():
            # the table's factory value wins, but for what this emulated servo is given
            if reg in m.registers and (reg in own or m.registers[reg].address not in tabled):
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
    def _targets(self, address: int, length: int) -> list[int]:
        """The address each of ``length`` bytes from ``address`` stands for: itself, or for an
        Indirect Data byte, the address its Indirect Address register names."""
        if not self._indirect:
            return list(range(address, address + length))
        out = []
        for a in range(address, address + length):
            pointer = self._indirect.get(a)
            if pointer is None:
                out.append(a)
            else:
                t = int.from_bytes(self.memory[pointer:pointer + 2], "little")
                out.append(t if t < len(self.memory) else a)
        return out

    def host_read(self, address: int, length: int) -> bytes | str:
        """The bytes at ``address`` (Indirect Data read through), or the error kind
        (``ACCESS``: past the end of the table, as the e-Manuals answer an undefined address)."""
        if length < 1 or address < 0 or address + length > len(self.memory):
            return ACCESS
        if self._indirect and any(a in self._indirect for a in range(address, address + length)):
            return bytes(self.memory[t] for t in self._targets(address, length))
        return bytes(self.memory[address:address + length])

    def host_write(self, address: int, data: bytes) -> str | None:
        """Apply a host write; returns None, or the error kind that refused it (nothing changed).

        Refused: past the table or (where the catalog has the maker's whole table) onto an
        address it does not define, a read-only register, or (Protocol 2.0) the EEPROM area while
        torque is on (``ACCESS``); on Protocol 2.0 part of a multi-byte register (``LENGTH``); a
        value the register does not accept, such as an id above 252 or a baud code the model
        lacks (``RANGE``); a goal outside the position limits, or in extended position mode
        outside ±1 048 575 (``LIMIT``). Indirect Data bytes write where their Indirect Address
        registers point. Torque enable = 1 is ignored while a shutdown error is latched.
        """
        end = address + len(data)
        if not data or address < 0 or end > len(self.memory):
            return ACCESS
        if self._indirect and any(a in self._indirect for a in range(address, end)):
            runs: list[tuple[int, bytearray]] = []
            for t, byte in zip(self._targets(address, len(data)), data):
                if runs and runs[-1][0] + len(runs[-1][1]) == t:
                    runs[-1][1].append(byte)
                else:
                    runs.append((t, bytearray([byte])))
            for t, chunk in runs:  # every piece checked before any is written
                refusal = self._check_write(t, bytes(chunk))
                if refusal is not None:
                    return refusal
            for t, chunk in runs:
                self._apply_write(t, bytes(chunk))
            return None
        refusal = self._check_write(address, data)
        if refusal is None:
            self._apply_write(address, data)
        return refusal

    def _check_write(self, address: int, data: bytes) -> str | None:
        end = address + len(data)
        plan = self._write_plan.get((address, end))
        if plan is None:
            plan = self._write_plan[(address, end)] = self._plan(address, end)
        touched, read_only, eeprom, goal, refer, fields, undefined, partial = plan
        if undefined or read_only or (eeprom and self.torque_enabled):
            return ACCESS
        if partial:
            return LENGTH
        for f, r in fields:  # each field the write touches, with its new bytes
            new = bytearray(self.memory[f.address:f.address + f.size])
            lo, hi = max(address, f.address), min(end, f.address + f.size)
            new[lo - f.address:hi - f.address] = data[lo - address:hi - address]
            value = codec.decode(r, new, self._order)
            if f.allowed and value not in f.allowed:
                return RANGE
            if (f.lo is not None and value < f.lo) or (f.hi is not None and value > f.hi):
                return RANGE
            if f.name == "Baud Rate" and value not in self.model.baud_codes.values():
                return RANGE
        if goal is not None:
            new = bytearray(self.memory[goal.address:goal.address + goal.size])
            lo = max(address, goal.address)
            hi = min(end, goal.address + goal.size)
            new[lo - goal.address:hi - goal.address] = data[lo - address:hi - address]
            g = codec.decode(goal, new, self._order)
            if self.extended_position:
                low, high = tables.EXTENDED_GOAL_RANGE
            else:
                low, high = self.get(Reg.MIN_POSITION_LIMIT), self.get(Reg.MAX_POSITION_LIMIT)
            if not low <= g <= high:
                return LIMIT
        if refer:  # a new homing offset / drive mode must leave present position representable
            saved = bytes(self.memory[address:end])
            actual = self.actual_tick
            self.memory[address:end] = data
            try:
                present = self.host_tick(actual)
                lo_p, hi_p = codec.value_range(self._regs[Reg.PRESENT_POSITION])
                bad = not lo_p <= present <= hi_p
            finally:
                self.memory[address:end] = saved
            if bad:
                return RANGE
        return None

    def _apply_write(self, address: int, data: bytes) -> None:
        end = address + len(data)
        touched, refer = self._write_plan[(address, end)][0], self._write_plan[(address, end)][4]
        torque = self._regs.get(Reg.TORQUE_ENABLE)
        actual = self.actual_tick if refer else None
        self.memory[address:end] = data
        self.settled = False
        if actual is not None:  # homing offset or drive mode changed: present moves, the shaft does not
            self.set(Reg.PRESENT_POSITION, self.host_tick(actual))
        baud = self._regs.get(Reg.BAUD_RATE)
        if baud is not None and address <= baud.address < end:
            self.baud_override = None  # the rate the register now holds
        if address < len(self._saved) and self._saves():
            self._saved = bytes(self.memory[:len(self._saved)])
        if torque is not None and self.error_bits and self.error_bits & self._shutdown_mask():
            self.memory[torque.address] = 0  # latched shutdown: torque stays off
        if self.listeners:
            for reg, _ in touched:
                value = self.get(reg)
                for fn in list(self.listeners):
                    fn(self, reg, value)

    def _plan(self, address: int, end: int) -> tuple:
        """What a write to [address, end) touches: (catalog registers, any read-only, in the P2
        EEPROM area (locked while torque is on), the goal register if touched, whether the frame
        of present position changes, the table's fields touched, any byte no field defines,
        whether it covers part of a multi-byte field on Protocol 2.0). Of the fields, only those
        with a range to check are kept."""
        touched = list(dict.fromkeys(t for a in range(address, end) for t in self._at[a]))
        torque = self._regs.get(Reg.TORQUE_ENABLE)
        eeprom = self.model.protocol is Protocol.DXL2 and torque is not None and \
            address < torque.address
        goal = self._regs.get(Reg.GOAL_POSITION)
        hits_goal = goal is not None and goal.address < end and address < goal.address + goal.size
        refer = any(reg in (Reg.HOMING_OFFSET, Reg.DRIVE_MODE) for reg, _ in touched)
        fields = list({id(e[0]): e for e in (self._field_at[a] for a in range(address, end))
                       if e is not None}.values())
        checked = [(f, r) for f, r in fields  # the fields whose value a write must keep in range
                   if f.allowed or f.lo is not None or f.hi is not None or f.name == "Baud Rate"]
        undefined = self._defined and any(self._field_at[a] is None for a in range(address, end))
        partial = self._p2 and any(f.address < address or f.address + f.size > end for f, _ in fields)
        read_only = any(not r.writable for _, r in touched) or any(not f.writable for f, _ in fields)
        return (touched, read_only, eeprom, goal if hits_goal else None, refer, checked, undefined, partial)

    @property
    def extended_position(self) -> bool:
        """Operating Mode is extended position (multi-turn) control (X series: mode 4)."""
        f = self._by_name.get("Operating Mode")
        return f is not None and self._p2 and self.memory[f.address] == tables.EXTENDED_POSITION_MODE

    @property
    def supports_clear(self) -> bool:
        """Whether the Clear instruction's multi-turn reset exists (models with extended position mode)."""
        f = self._by_name.get("Operating Mode")
        return f is not None and self._p2 and tables.EXTENDED_POSITION_MODE in f.allowed

    def clear_multi_turn(self) -> str | None:
        """The Clear instruction (0x10, 0x01 ...): present position brought within one turn
        (0..resolution-1), the goal with it; refused (``FAIL``) while the servo moves."""
        if self.moving or (self.torque_enabled and self.goal_tick != self.present_tick):
            return FAIL
        turns = self.present_tick // self.model.resolution
        if turns:
            step = turns * self.model.resolution
            self.set(Reg.PRESENT_POSITION, self.present_tick - step)
            self.set(Reg.GOAL_POSITION, self.goal_tick - step)
        return None

    @property
    def baud(self) -> int | None:
        """The rate (bit/s) this servo listens at, from its Baud Rate register (None: no
        register, or a code the catalog does not know)."""
        if self.baud_override is not None or Reg.BAUD_RATE not in self._regs:
            return self.baud_override
        return self._rates.get(self.memory[self._regs[Reg.BAUD_RATE].address])

    def _saves(self) -> bool:
        """Whether an EEPROM write now is kept over a power cycle (Feetech: lock open)."""
        return Reg.EEPROM_LOCK not in self._regs or self.get(Reg.EEPROM_LOCK) == 0

    def reboot(self) -> None:
        """What a reboot does: errors cleared, torque at its power-up value (Dynamixel off),
        goal = present."""
        self.error_bits = 0
        self._sync_error_register()
        self.set(Reg.TORQUE_ENABLE, self.power_up_torque)
        self.set(Reg.GOAL_POSITION, self.present_tick)

    @property
    def power_up_torque(self) -> int:
        """Torque Enable at power-up: the table's factory value (Feetech 1, Dynamixel 0)."""
        reg = self._regs.get(Reg.TORQUE_ENABLE)
        e = self._field_at[reg.address] if reg is not None else None
        return e[0].factory if e is not None and e[0].factory is not None else 0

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
