"""The servo catalog: every servo model gaitbot knows, as data.

One ``ServoModel`` per model: its protocol, the model number a ping returns, byte order,
position resolution, the physical figures the twin uses (stall torque, no-load speed), the
safe operating range the player checks (voltage, temperature), and its control table, a
plain map from register name to (address, size). No code path branches on a model's
name; everything model-specific is read from here.

Register names are the ``Reg`` enum, so a typo fails loudly (``Reg("goal_positon")``
raises and lists the valid names). Figures come from the makers' datasheets / e-manuals
cited beside each model; a figure marked in ``unconfirmed`` was taken from secondary
sources (other projects' tables, memory) and not checked against hardware here.

Physics as measured (``ServoPhysics``, issue 15): the DC motor behind the gearbox (motor
constant kt, winding resistance R), the gear-side rotor inertia, Coulomb and viscous
friction, and the firmware's position law (duty per radian of error per unit of the P-gain
register, duty limit), as identified by Rhoban's BAM (Duclusaud & Passault, "Extended
Friction Models for the Physics Simulation of Servo Actuators", 2024; github.com/Rhoban/bam,
model "m1": friction = Kc + Kv·|ω|). Each figure cites its file there. A servo BAM has not
identified gets ``datasheet_physics``: the same law with figures derived from its stall
torque and no-load speed, marked ``source = "datasheet"``. The law itself lives in
``gaitbot.servo.law``.

The servo layer is a library of its own: it imports nothing of gaitbot but the error base
class, so its errors print as one line in the command-line tool.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

from gaitbot.errors import GaitbotError
from gaitbot.protections import StallLimits  # noqa: F401  (the rule lives in protections; re-exported)
from gaitbot.servo import tables as _tables
from gaitbot.servo.id_ranges import MAX_SERVO_ID as _MAX_ID_BY_FAMILY


class CatalogError(GaitbotError, KeyError, ValueError):
    """An unknown servo model, register or protocol; the message lists the valid names.
    (A ``KeyError`` for lookups, a ``ValueError`` for ``Reg("...")``, and a ``GaitbotError``
    so the command line prints it as one line.)"""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


class Protocol(str, enum.Enum):
    """Wire protocol family: which SDK speaks to the servo."""

    DXL1 = "dynamixel1"  # Dynamixel Protocol 1.0 (dynamixel_sdk, protocol_version=1.0)
    DXL2 = "dynamixel2"  # Dynamixel Protocol 2.0 (dynamixel_sdk, protocol_version=2.0)
    FEETECH = "feetech"  # Feetech SCS/STS (scservo_sdk); Protocol-1.0 framing plus sync read


#: Highest servo id of each protocol family; ids run 0..max (254 is broadcast everywhere,
#: Dynamixel 2.0 also reserves 253, its header byte). The one source is firmware/protocol.toml
#: (``[[protocols]] max_id``), generated into ``gaitbot/servo/id_ranges.py``: robot files, the
#: servo bus and the firmware board check the same ranges.
SERVO_ID_MAX: Mapping[Protocol, int] = MappingProxyType({p: _MAX_ID_BY_FAMILY[p.value] for p in Protocol})
#: The highest id of any protocol (a scan's or an id flag's bound before the protocol is known;
#: each bus checks its own).
ANY_SERVO_ID_MAX = max(SERVO_ID_MAX.values())


def max_servo_id(protocol: Protocol | str) -> int:
    """Highest servo id ``protocol`` allows (``Protocol`` or its string)."""
    try:
        return SERVO_ID_MAX[Protocol(protocol)]
    except ValueError:
        names = ", ".join(p.value for p in Protocol)
        raise CatalogError(f"unknown protocol {protocol!r}; valid protocols: {names}") from None


class Reg(str, enum.Enum):
    """Register names common to the catalog. Values are the lower-case names users type."""

    MODEL_NUMBER = "model_number"
    FIRMWARE_VERSION = "firmware_version"
    ID = "id"
    BAUD_RATE = "baud_rate"
    RETURN_DELAY = "return_delay"
    MIN_POSITION_LIMIT = "min_position_limit"
    MAX_POSITION_LIMIT = "max_position_limit"
    TEMPERATURE_LIMIT = "temperature_limit"
    MAX_VOLTAGE_LIMIT = "max_voltage_limit"
    MIN_VOLTAGE_LIMIT = "min_voltage_limit"
    TORQUE_ENABLE = "torque_enable"
    LED = "led"
    GOAL_POSITION = "goal_position"
    GOAL_SPEED = "goal_speed"  # X series: profile velocity; AX/XL-320: moving speed; Feetech: goal speed
    PRESENT_POSITION = "present_position"
    PRESENT_VELOCITY = "present_velocity"
    PRESENT_LOAD = "present_load"
    PRESENT_VOLTAGE = "present_voltage"
    PRESENT_TEMPERATURE = "present_temperature"
    MOVING = "moving"
    HARDWARE_ERROR = "hardware_error"
    EEPROM_LOCK = "eeprom_lock"  # Feetech "Lock": 1 = EEPROM writes not saved; write 0 first
    HOMING_OFFSET = "homing_offset"  # X series: present = actual + offset; Feetech "Ofs": actual − offset
    DRIVE_MODE = "drive_mode"  # X series: bit 0 = reverse (CW positive)
    STATUS_RETURN_LEVEL = "status_return_level"  # which instructions get a status packet
    POSITION_P_GAIN = "position_p_gain"  # the firmware's position P gain (the twin's kp; robot file ``kp``)

    @classmethod
    def _missing_(cls, value: object) -> "Reg":
        names = ", ".join(r.value for r in cls)
        raise CatalogError(f"unknown register {value!r}; valid registers: {names}")


@dataclass(frozen=True)
class Register:
    """One control-table entry.

    ``address`` and ``size`` (bytes) as in the datasheet. ``unit`` names what one count is
    worth (``scale`` of that unit, e.g. 0.1 V). ``signed``: two's complement of ``size``
    bytes; ``sign_bit``: Feetech sign-magnitude, the bit that holds the sign.
    ``writable``: False for read-only registers.
    """

    address: int
    size: int
    writable: bool = True
    unit: str = ""
    scale: float = 1.0
    signed: bool = False
    sign_bit: int | None = None

    def __post_init__(self) -> None:
        if self.size not in (1, 2, 4):
            raise ValueError(f"register at {self.address}: size {self.size} is not 1, 2 or 4 bytes")


def _ro(address: int, size: int, **kw) -> Register:
    return Register(address, size, writable=False, **kw)


#: Where a ``ServoPhysics`` came from.
BAM_M1 = "bam-m1"            # identified by BAM, model m1 (or derived from a richer BAM fit, see ``cite``)
DATASHEET = "datasheet"      # derived from the datasheet's stall torque and no-load speed
#: The versions of the twin's servo model (``gaitbot.servo.law``): ``datasheet-v1`` the thesis
#: twin's (stall torque, no-load speed and the readings below), ``bam-m1`` the servo as measured.
DATASHEET_V1 = "datasheet-v1"
SERVO_MODELS = (DATASHEET_V1, BAM_M1)
#: The datasheet fallback's readings (the datasheet-v1 twin's): full duty 10° from the goal at the
#: factory P gain; rotor inertia as a 20 ms time constant over the back-EMF damping.
FALLBACK_SATURATION_DEG = 10.0
FALLBACK_TIME_CONSTANT_S = 0.02


@dataclass(frozen=True)
class ServoPhysics:
    """A servo as measured: DC motor, gearbox, firmware P law (BAM's "m1" model).

    Gear side, SI units. ``kt_nm_per_a`` motor constant (N·m/A = V·s/rad), ``resistance_ohm``
    winding resistance, ``supply_v`` the supply the figures were identified at (the twin's
    default), ``armature_kg_m2`` the reflected rotor inertia, ``friction_coulomb_nm`` Kc and
    ``friction_viscous_nm_s_per_rad`` Kv (friction torque budget Kc + Kv·|ω|). Firmware:
    duty = clip(kp × ``duty_per_kp_rad`` × (goal − q), ±``max_duty``), kp the P-gain register
    (default ``ServoModel.default_kp``). ``source``: ``BAM_M1`` or ``DATASHEET``; ``cite``: where
    each figure comes from.
    """

    kt_nm_per_a: float
    resistance_ohm: float
    supply_v: float
    armature_kg_m2: float
    friction_coulomb_nm: float
    friction_viscous_nm_s_per_rad: float
    duty_per_kp_rad: float
    max_duty: float
    source: str
    cite: str
    #: The duty → torque knee measured on the XL330 (issue 32; ``gaitbot.servo.law``): above
    #: ``duty_knee`` of duty a further unit of duty gives only ``knee_slope`` of its torque.
    #: None: linear to ``max_duty`` (every catalog servo, BAM's law).
    duty_knee: float | None = None
    knee_slope: float = 1.0
    #: Load-dependent friction (BAM's m3, "load_friction_base"): the friction budget grows by
    #: this fraction of the motor's drive torque |τ_drive| (a loaded gearbox rubs harder; a limp
    #: one is left with ``friction_coulomb_nm``, unless ``friction_external_weight`` loads it).
    #: 0: constant (every catalog servo).
    friction_load_ratio: float = 0.0
    #: Load-dependent stiction (issue 32, the XL330's plateaus; BAM's m4–m6 Stribeck term made
    #: load-dependent): near standstill the friction budget grows by a further
    #: ``stiction_load_ratio`` × |τ_drive| × exp(−(ω/``stiction_speed_rad_s``)²): a loaded gearbox
    #: at rest holds more than it rubs once moving. 0: none (every catalog servo).
    stiction_load_ratio: float = 0.0
    stiction_speed_rad_s: float = 0.25
    #: What those two load terms multiply (issue 32): |w·τ_ext − τ_drive|, τ_ext the load's
    #: torque on the joint (gravity on the bench). 0: the drive alone (every catalog servo);
    #: 1: BAM's gearbox torque |τ_external − τ_motor| (bam/model.py ``compute_frictions``, m3/m4),
    #: which still loads a limp gearbox and holds a backdriven one harder.
    friction_external_weight: float = 0.0

    @property
    def stall_torque_nm(self) -> float:
        """Torque at full duty and standstill at ``supply_v``: kt·V·max_duty / R."""
        return self.kt_nm_per_a * self.supply_v * self.max_duty / self.resistance_ohm

    @property
    def no_load_speed_rad_s(self) -> float:
        """Speed at full duty with no load or friction at ``supply_v``: V·max_duty / kt."""
        return self.supply_v * self.max_duty / self.kt_nm_per_a


@dataclass(frozen=True)
class ServoModel:
    """Everything gaitbot knows about one servo model.

    Positions: ``resolution`` ticks cover ``span_deg`` degrees (0 .. resolution-1).
    Physics at ``nominal_voltage_v``: ``stall_torque_nm`` (N·m) and ``no_load_speed_rpm``.
    Safety: the player refuses to move outside ``voltage_range_v`` or above ``max_temperature_c``.
    ``error_bits``: bit → meaning, for the hardware-error register (or the status packet's
    error byte where the model has no such register: ``error_register`` is None).
    ``baud_codes``: baud rate (bit/s) → value of the baud-rate register.
    """

    name: str
    maker: str
    protocol: Protocol
    model_number: int
    byte_order: str  # "little" or "big", of multi-byte registers
    resolution: int  # ticks over span_deg
    span_deg: float
    stall_torque_nm: float
    no_load_speed_rpm: float
    nominal_voltage_v: float
    voltage_range_v: tuple[float, float]
    max_temperature_c: float
    mass_kg: float
    registers: Mapping[Reg, Register]
    error_bits: Mapping[int, str]
    error_register: Reg | None
    baud_codes: Mapping[int, int]
    datasheet: str
    unconfirmed: tuple[str, ...] = field(default=())
    stall_current_a: float | None = None  # where present_load is a current (XM430), its 100 %
    #: Factory value of the firmware's position P gain (Dynamixel Position P Gain / P gain,
    #: Feetech P coefficient; AX-12A: its compliance slope, our reading), register units.
    default_kp: float = 32.0
    #: Identified physics (BAM), or None: ``physics`` derives them from the datasheet.
    measured: ServoPhysics | None = None
    #: Every register as the maker's table lists it, with factory values and accepted ranges
    #: (``gaitbot.servo.tables``); empty: only ``registers`` are known (the emulator then
    #: answers those alone).
    #: Torque Enable's factory value there is the torque at power-up (Dynamixel off, Feetech on).
    control_table: tuple[_tables.Field, ...] = ()
    #: A servo file's absolute path (``gaitbot.servo.servo_file``), or None for a catalog model.
    file: str | None = None

    @property
    def ref(self) -> str:
        """The string that names this servo again wherever a servo is named: its catalog name,
        or its servo file's absolute path (``servo_file.get_servo(model.ref)`` is ``model``)."""
        return self.file if self.file is not None else self.name

    @property
    def homing_sign(self) -> int:
        """How the homing-offset register shifts present position: +1 on Dynamixel X
        (present = actual + offset), −1 on Feetech STS (present = actual − offset), 0 without one."""
        if Reg.HOMING_OFFSET not in self.registers:
            return 0
        return -1 if self.maker == "Feetech" else 1

    @property
    def status_levels(self) -> tuple[int, int]:
        """(lowest status-return level at which reads are answered, lowest at which every
        instruction is); pings are always answered. Dynamixel: 0 ping only, 1 + reads, 2 all;
        Feetech: 0 reads and pings, 1 all."""
        return (0, 1) if self.maker == "Feetech" else (1, 2)

    @property
    def eeprom_end(self) -> int:
        """Addresses below this are EEPROM (saved at power-off): below torque enable."""
        return self.registers[Reg.TORQUE_ENABLE].address

    # --- derived figures -------------------------------------------------------------
    @property
    def ticks_per_rev(self) -> float:
        """Ticks in a full turn (4096 for X series/STS, 1228.8 for 1024 ticks over 300°)."""
        return self.resolution * 360.0 / self.span_deg

    @property
    def max_tick(self) -> int:
        return self.resolution - 1

    @property
    def no_load_speed_rad_s(self) -> float:
        return self.no_load_speed_rpm * 2.0 * math.pi / 60.0

    @property
    def physics(self) -> ServoPhysics:
        """The servo as measured (``measured``), else derived from the datasheet (``datasheet_physics``)."""
        return self.measured if self.measured is not None else datasheet_physics(self)

    def register(self, name: Reg | str) -> Register:
        """The control-table entry for ``name``; raises listing the registers this model has."""
        reg = Reg(name)
        try:
            return self.registers[reg]
        except KeyError:
            have = ", ".join(r.value for r in self.registers)
            raise CatalogError(f"{self.name} has no register {reg.value!r}; it has: {have}") from None

    def baud_problem(self, baud: object) -> str | None:
        """Why ``baud`` (bit/s) is not a rate this model can be set to, or None: the one check
        that robot files, ``gaitbot emulate --baud`` and the bus share."""
        if isinstance(baud, bool) or not isinstance(baud, int) or baud <= 0:
            return f"{baud!r} is not a baud rate in bit/s (e.g. 1000000)"
        if baud not in self.baud_codes:
            return (f"{baud} bit/s is not a rate {self.name} supports; it supports "
                    f"{', '.join(str(b) for b in sorted(self.baud_codes))}")
        return None

    def decode_errors(self, bits: int) -> list[str]:
        """Names of the error bits set in ``bits`` (unknown bits as ``bit N``)."""
        out = []
        for b in range(8):
            if bits & (1 << b):
                out.append(self.error_bits.get(b, f"bit {b}"))
        return out


# --- control tables ------------------------------------------------------------------
# Dynamixel X series, Protocol 2.0 (XL430-W250, XM430-W350). e-Manual control tables:
# https://emanual.robotis.com/docs/en/dxl/x/xl430-w250/#control-table
_X_SERIES = MappingProxyType({
    Reg.MODEL_NUMBER: _ro(0, 2),
    Reg.FIRMWARE_VERSION: _ro(6, 1),
    Reg.ID: Register(7, 1),
    Reg.BAUD_RATE: Register(8, 1),
    Reg.RETURN_DELAY: Register(9, 1, unit="us", scale=2.0),
    Reg.DRIVE_MODE: Register(10, 1),
    Reg.HOMING_OFFSET: Register(20, 4, unit="tick", signed=True),
    Reg.TEMPERATURE_LIMIT: Register(31, 1, unit="degC"),
    Reg.MAX_VOLTAGE_LIMIT: Register(32, 2, unit="V", scale=0.1),
    Reg.MIN_VOLTAGE_LIMIT: Register(34, 2, unit="V", scale=0.1),
    Reg.MAX_POSITION_LIMIT: Register(48, 4, unit="tick"),
    Reg.MIN_POSITION_LIMIT: Register(52, 4, unit="tick"),
    Reg.TORQUE_ENABLE: Register(64, 1),
    Reg.POSITION_P_GAIN: Register(84, 2),  # Position P Gain (RAM)
    Reg.LED: Register(65, 1),
    Reg.STATUS_RETURN_LEVEL: Register(68, 1),
    Reg.HARDWARE_ERROR: _ro(70, 1),
    Reg.GOAL_SPEED: Register(112, 4, unit="rpm", scale=0.229),  # Profile Velocity
    Reg.GOAL_POSITION: Register(116, 4, unit="tick", signed=True),
    Reg.MOVING: _ro(122, 1),
    Reg.PRESENT_LOAD: _ro(126, 2, unit="%", scale=0.1, signed=True),  # XM: see _XM_SERIES
    Reg.PRESENT_VELOCITY: _ro(128, 4, unit="rpm", scale=0.229, signed=True),
    Reg.PRESENT_POSITION: _ro(132, 4, unit="tick", signed=True),
    Reg.PRESENT_VOLTAGE: _ro(144, 2, unit="V", scale=0.1),
    Reg.PRESENT_TEMPERATURE: _ro(146, 1, unit="degC"),
})
# XM430-W350: address 126 is Present Current (2.69 mA a count), not Present Load.
# https://emanual.robotis.com/docs/en/dxl/x/xm430-w350/#present-current
_XM_SERIES = MappingProxyType({
    **_X_SERIES,
    Reg.PRESENT_LOAD: _ro(126, 2, unit="mA", scale=2.69, signed=True),
})
# XL330-M288: address 126 is Present Current, 1 mA a count.
# https://emanual.robotis.com/docs/en/dxl/x/xl330-m288/#present-current
_XL330_SERIES = MappingProxyType({
    **_X_SERIES,
    Reg.PRESENT_LOAD: _ro(126, 2, unit="mA", scale=1.0, signed=True),
})
_X_ERRORS = MappingProxyType({0: "input voltage", 2: "overheating", 3: "motor encoder",
                              4: "electrical shock", 5: "overload"})
_X_BAUDS = MappingProxyType({9600: 0, 57600: 1, 115200: 2, 1_000_000: 3, 2_000_000: 4,
                             3_000_000: 5, 4_000_000: 6, 4_500_000: 7})

# Dynamixel AX-12A, Protocol 1.0. https://emanual.robotis.com/docs/en/dxl/ax/ax-12a/#control-table
_AX_SERIES = MappingProxyType({
    Reg.MODEL_NUMBER: _ro(0, 2),
    Reg.FIRMWARE_VERSION: _ro(2, 1),
    Reg.ID: Register(3, 1),
    Reg.BAUD_RATE: Register(4, 1),
    Reg.RETURN_DELAY: Register(5, 1, unit="us", scale=2.0),
    Reg.MIN_POSITION_LIMIT: Register(6, 2, unit="tick"),  # CW angle limit
    Reg.MAX_POSITION_LIMIT: Register(8, 2, unit="tick"),  # CCW angle limit
    Reg.TEMPERATURE_LIMIT: Register(11, 1, unit="degC"),
    Reg.MIN_VOLTAGE_LIMIT: Register(12, 1, unit="V", scale=0.1),
    Reg.MAX_VOLTAGE_LIMIT: Register(13, 1, unit="V", scale=0.1),
    Reg.STATUS_RETURN_LEVEL: Register(16, 1),
    Reg.TORQUE_ENABLE: Register(24, 1),
    Reg.LED: Register(25, 1),
    Reg.GOAL_POSITION: Register(30, 2, unit="tick"),
    Reg.GOAL_SPEED: Register(32, 2, unit="rpm", scale=0.111),  # Moving Speed
    Reg.PRESENT_POSITION: _ro(36, 2, unit="tick"),
    Reg.PRESENT_VELOCITY: _ro(38, 2, unit="rpm", scale=0.111, sign_bit=10),
    Reg.PRESENT_LOAD: _ro(40, 2, unit="%", scale=0.1, sign_bit=10),
    Reg.PRESENT_VOLTAGE: _ro(42, 1, unit="V", scale=0.1),
    Reg.PRESENT_TEMPERATURE: _ro(43, 1, unit="degC"),
    Reg.MOVING: _ro(46, 1),
})
# Protocol 1.0 status packet error byte (AX-12A has no hardware-error register).
_P1_ERRORS = MappingProxyType({0: "input voltage", 1: "angle limit", 2: "overheating",
                               3: "range", 4: "checksum", 5: "overload", 6: "instruction"})
# AX-12A: baud = 2 000 000 / (value + 1).
_AX_BAUDS = MappingProxyType({1_000_000: 1, 500_000: 3, 400_000: 4, 250_000: 7, 200_000: 9,
                              115200: 16, 57600: 34, 19200: 103, 9600: 207})

# Dynamixel XL-320, Protocol 2.0. https://emanual.robotis.com/docs/en/dxl/x/xl320/#control-table
_XL320 = MappingProxyType({
    Reg.MODEL_NUMBER: _ro(0, 2),
    Reg.FIRMWARE_VERSION: _ro(2, 1),
    Reg.ID: Register(3, 1),
    Reg.BAUD_RATE: Register(4, 1),
    Reg.RETURN_DELAY: Register(5, 1, unit="us", scale=2.0),
    Reg.MIN_POSITION_LIMIT: Register(6, 2, unit="tick"),
    Reg.MAX_POSITION_LIMIT: Register(8, 2, unit="tick"),
    Reg.TEMPERATURE_LIMIT: Register(12, 1, unit="degC"),
    Reg.MIN_VOLTAGE_LIMIT: Register(13, 1, unit="V", scale=0.1),
    Reg.MAX_VOLTAGE_LIMIT: Register(14, 1, unit="V", scale=0.1),
    Reg.STATUS_RETURN_LEVEL: Register(17, 1),
    Reg.TORQUE_ENABLE: Register(24, 1),
    Reg.LED: Register(25, 1),
    Reg.POSITION_P_GAIN: Register(29, 1),  # P Gain (RAM)
    Reg.GOAL_POSITION: Register(30, 2, unit="tick"),
    Reg.GOAL_SPEED: Register(32, 2, unit="rpm", scale=0.111),
    Reg.PRESENT_POSITION: _ro(37, 2, unit="tick"),
    Reg.PRESENT_VELOCITY: _ro(39, 2, unit="rpm", scale=0.111, sign_bit=10),
    Reg.PRESENT_LOAD: _ro(41, 2, unit="%", scale=0.1, sign_bit=10),
    Reg.PRESENT_VOLTAGE: _ro(45, 1, unit="V", scale=0.1),
    Reg.PRESENT_TEMPERATURE: _ro(46, 1, unit="degC"),
    Reg.MOVING: _ro(49, 1),
    Reg.HARDWARE_ERROR: _ro(50, 1),
})
_XL320_ERRORS = MappingProxyType({0: "overload", 1: "overheating", 2: "input voltage"})
_XL320_BAUDS = MappingProxyType({9600: 0, 57600: 1, 115200: 2, 1_000_000: 3})

# Feetech STS / SCS. Memory tables from Feetech's STS and SCSCL e-manuals (via LeRobot's
# motors/feetech/tables.py, which cites them). Model number at 3 (2 bytes).
_STS_SERIES = MappingProxyType({
    Reg.FIRMWARE_VERSION: _ro(0, 1),
    Reg.MODEL_NUMBER: _ro(3, 2),
    Reg.ID: Register(5, 1),
    Reg.BAUD_RATE: Register(6, 1),
    Reg.RETURN_DELAY: Register(7, 1, unit="us", scale=2.0),
    Reg.STATUS_RETURN_LEVEL: Register(8, 1),  # "Response status level" (LeRobot's STS table)
    Reg.MIN_POSITION_LIMIT: Register(9, 2, unit="tick"),
    Reg.MAX_POSITION_LIMIT: Register(11, 2, unit="tick"),
    Reg.POSITION_P_GAIN: Register(21, 1),  # "P coefficient" (EEPROM)
    Reg.HOMING_OFFSET: Register(31, 2, unit="tick", sign_bit=11),  # "Ofs"
    Reg.TEMPERATURE_LIMIT: Register(13, 1, unit="degC"),
    Reg.MAX_VOLTAGE_LIMIT: Register(14, 1, unit="V", scale=0.1),
    Reg.MIN_VOLTAGE_LIMIT: Register(15, 1, unit="V", scale=0.1),
    Reg.TORQUE_ENABLE: Register(40, 1),
    Reg.EEPROM_LOCK: Register(55, 1),  # STS "Lock" (LeRobot's STS table)
    Reg.GOAL_POSITION: Register(42, 2, unit="tick", sign_bit=15),
    Reg.GOAL_SPEED: Register(46, 2, unit="tick/s", sign_bit=15),
    Reg.PRESENT_POSITION: _ro(56, 2, unit="tick", sign_bit=15),
    Reg.PRESENT_VELOCITY: _ro(58, 2, unit="tick/s", sign_bit=15),
    Reg.PRESENT_LOAD: _ro(60, 2, unit="%", scale=0.1, sign_bit=10),
    Reg.PRESENT_VOLTAGE: _ro(62, 1, unit="V", scale=0.1),
    Reg.PRESENT_TEMPERATURE: _ro(63, 1, unit="degC"),
    Reg.HARDWARE_ERROR: _ro(65, 1),  # "Status"
    Reg.MOVING: _ro(66, 1),
})
_SCS_SERIES = MappingProxyType({
    **{k: v for k, v in _STS_SERIES.items()
       if k not in (Reg.GOAL_POSITION, Reg.PRESENT_POSITION, Reg.GOAL_SPEED, Reg.PRESENT_VELOCITY,
                    Reg.EEPROM_LOCK, Reg.HOMING_OFFSET)},  # not confirmed for SCS here
    Reg.GOAL_POSITION: Register(42, 2, unit="tick"),
    Reg.GOAL_SPEED: Register(46, 2, unit="tick/s"),
    Reg.PRESENT_POSITION: _ro(56, 2, unit="tick"),
    Reg.PRESENT_VELOCITY: _ro(58, 2, unit="tick/s", sign_bit=15),
})
_FEETECH_ERRORS = MappingProxyType({0: "input voltage", 1: "angle sensor", 2: "overheating",
                                    3: "over-current", 5: "overload"})
_FEETECH_BAUDS = MappingProxyType({1_000_000: 0, 500_000: 1, 250_000: 2, 128_000: 3, 115200: 4,
                                   76800: 5, 57600: 6, 38400: 7})


SERVOS: Mapping[str, ServoModel] = MappingProxyType({m.name: m for m in (
    ServoModel(
        name="xl430-w250", maker="ROBOTIS", protocol=Protocol.DXL2, model_number=1060,
        byte_order="little", resolution=4096, span_deg=360.0,
        # e-Manual: 1.4 N·m stall and 57 rpm no-load at 11.1 V; 6.5–12 V; 57.2 g.
        stall_torque_nm=1.4, no_load_speed_rpm=57.0, nominal_voltage_v=11.1,
        voltage_range_v=(6.5, 12.0), max_temperature_c=72.0, mass_kg=0.0572,
        registers=_X_SERIES, error_bits=_X_ERRORS, error_register=Reg.HARDWARE_ERROR,
        baud_codes=_X_BAUDS, datasheet="https://emanual.robotis.com/docs/en/dxl/x/xl430-w250/",
        control_table=_tables.XL430_W250,
        # The e-Manual's XL430-W250 table gives Position P Gain (84) an initial value of 640 (the
        # control table above, which the emulator ships); 800 is the XM430's. Kept at 800 here: the
        # twin's datasheet law divides by it, and 640 moves the committed XL430 results (thesis-2-xl430
        # plain-gen0172 replays 2.410 m instead of its recorded 2.484 m; issue 25): changing it needs
        # a re-record. deploy's preflight writes this gain, so a bench XL430 runs the twin's 800.
        default_kp=800.0),
    ServoModel(
        name="xm430-w350", maker="ROBOTIS", protocol=Protocol.DXL2, model_number=1020,
        byte_order="little", resolution=4096, span_deg=360.0,
        # e-Manual: 4.1 N·m stall and 46 rpm no-load at 12 V; 10–14.8 V; 82 g.
        stall_torque_nm=4.1, no_load_speed_rpm=46.0, nominal_voltage_v=12.0,
        voltage_range_v=(10.0, 14.8), max_temperature_c=80.0, mass_kg=0.082,
        registers=_XM_SERIES, error_bits=_X_ERRORS, error_register=Reg.HARDWARE_ERROR,
        baud_codes=_X_BAUDS, datasheet="https://emanual.robotis.com/docs/en/dxl/x/xm430-w350/",
        stall_current_a=2.3,  # e-Manual: stall current 2.3 A at 12 V
        control_table=_tables.XM430_W350,
        default_kp=800.0),  # e-Manual: Position P Gain (84), initial value 800
    ServoModel(
        name="ax-12a", maker="ROBOTIS", protocol=Protocol.DXL1, model_number=12,
        byte_order="little", resolution=1024, span_deg=300.0,
        # e-Manual: 1.5 N·m stall and 59 rpm no-load at 12 V; 9–12 V; 54.6 g.
        stall_torque_nm=1.5, no_load_speed_rpm=59.0, nominal_voltage_v=12.0,
        voltage_range_v=(9.0, 12.0), max_temperature_c=70.0, mass_kg=0.0546,
        registers=_AX_SERIES, error_bits=_P1_ERRORS, error_register=None,
        baud_codes=_AX_BAUDS, datasheet="https://emanual.robotis.com/docs/en/dxl/ax/ax-12a/",
        control_table=_tables.AX_12A,
        default_kp=32.0),  # e-Manual: CW/CCW compliance slope, initial value 32 (its "gain", our reading)
        # Model number 12 and the control table cross-checked (not on hardware) against two
        # independent transcriptions: a Dynamixel model-number header (AX_12A 12) and
        # PyPose's / Poppy's AX-12 tables (torque 24, goal 30, present 36, load 40, V 42, °C 43).
    ServoModel(
        name="xl-320", maker="ROBOTIS", protocol=Protocol.DXL2, model_number=350,
        byte_order="little", resolution=1024, span_deg=300.0,
        # e-Manual: 0.39 N·m stall and 114 rpm no-load at 7.4 V; 6–8.4 V; 16.7 g.
        stall_torque_nm=0.39, no_load_speed_rpm=114.0, nominal_voltage_v=7.4,
        voltage_range_v=(6.0, 8.4), max_temperature_c=65.0, mass_kg=0.0167,
        registers=_XL320, error_bits=_XL320_ERRORS, error_register=Reg.HARDWARE_ERROR,
        baud_codes=_XL320_BAUDS, datasheet="https://emanual.robotis.com/docs/en/dxl/x/xl320/",
        control_table=_tables.XL_320,
        default_kp=32.0,  # e-Manual: P Gain (29), initial value 32; BAM's XL320Actuator kp = 32
        measured=ServoPhysics(
            # github.com/Rhoban/bam params/xl320/m2.json: kt 0.9413, R 34.18 Ω. BAM published no
            # m1 for the XL-320 (its m2 adds a Stribeck term, friction_stribeck 0.02989 N·m fading
            # over 2.33 rad/s): armature, Coulomb and viscous friction here are m2's m1 equivalent,
            # fitted by `gaitbot identify --bench xl-320 --fit friction_coulomb_nm,
            # friction_viscous_nm_s_per_rad,armature_kg_m2` to BAM's m2 model playing BAM's four
            # trajectories on a 0.05 kg + 0.01 kg, 0.1 m bench (docs/twin.md; m2: armature 1.108e-3,
            # viscous 0.009149). bam/dynamixel/actuator.py XL320Actuator: vin 7.5 V, error_gain
            # 0.05048199 duty per rad per P-gain unit, max_pwm 1.0 (oscilloscope).
            kt_nm_per_a=0.9412943898835693, resistance_ohm=34.1760764247053, supply_v=7.5,
            armature_kg_m2=0.00108877, friction_coulomb_nm=0.0289598,
            friction_viscous_nm_s_per_rad=0.00173792, duty_per_kp_rad=0.05048199,
            max_duty=1.0, source=BAM_M1,
            cite="Rhoban/bam params/xl320/m2.json (kt, R; friction and armature: m1 fit to m2, docs/twin.md), "
                 "bam/dynamixel/actuator.py XL320Actuator")),
        # Specification figures from the e-Manual page; model number 350 and the control table
        # (present position 37, voltage 45, temperature 46, moving 49, hardware error 50)
        # cross-checked against DynamixelWorkbench's XL-320 model file and a table transcription.
    ServoModel(
        name="sts3215", maker="Feetech", protocol=Protocol.FEETECH, model_number=777,
        byte_order="little", resolution=4096, span_deg=360.0,
        # Feetech STS3215 (7.4 V, C001): 19.5 kg·cm = 1.91 N·m stall, 0.222 s/60° = 45 rpm.
        # 70 °C is the overheat protection threshold users measured (robonine.com's STS3215
        # tests); the 12 V variant (C018, 30 kg·cm, 4–14 V) is a different servo to the twin.
        stall_torque_nm=1.91, no_load_speed_rpm=45.0, nominal_voltage_v=7.4,
        voltage_range_v=(4.0, 8.4), max_temperature_c=70.0, mass_kg=0.055,
        registers=_STS_SERIES, error_bits=_FEETECH_ERRORS, error_register=Reg.HARDWARE_ERROR,
        baud_codes=_FEETECH_BAUDS, datasheet="https://www.feetechrc.com/ (STS3215 product page)",
        unconfirmed=("voltage_range_v", "max_temperature_c", "baud_codes"),
        control_table=_tables.STS_SERIES,
        default_kp=32.0,  # Feetech memory table: P coefficient (21), 32; BAM's STS3215Actuator kp = 32
        measured=ServoPhysics(
            # github.com/Rhoban/bam params/feetech_sts3215_7_4V/m1.json: kt 1.1826, R 2.7156 Ω,
            # armature 0.02738 kg·m², friction_base 0.06787 N·m, friction_viscous 0.04463
            # N·m·s/rad, error_gain_ratio 1.0287 (folded into the duty gain below).
            # bam/feetech/actuator.py STS3215Actuator: vin 7.4 V, error_gain 0.166 (oscilloscope),
            # max_pwm 0.97. Its firmware speed limit (max_velocity 5.24 rad/s) is not modelled.
            kt_nm_per_a=1.1825652989380575, resistance_ohm=2.7155614266127666, supply_v=7.4,
            armature_kg_m2=0.027379432207727913, friction_coulomb_nm=0.06787034393446413,
            friction_viscous_nm_s_per_rad=0.04463218954431852,
            duty_per_kp_rad=0.166 * 1.028665200974065, max_duty=0.97, source=BAM_M1,
            cite="Rhoban/bam params/feetech_sts3215_7_4V/m1.json, bam/feetech/actuator.py STS3215Actuator")),
    ServoModel(
        name="sts3215-12v", maker="Feetech", protocol=Protocol.FEETECH, model_number=777,
        byte_order="little", resolution=4096, span_deg=360.0,
        # Feetech STS3215 12 V (C018): 30 kg·cm = 2.94 N·m stall at 12 V, 4–14 V; speed taken as
        # the 7.4 V servo's 45 rpm (unconfirmed). Same firmware and model number as sts3215: a
        # ping cannot tell them apart, the robot file must say which.
        stall_torque_nm=2.94, no_load_speed_rpm=45.0, nominal_voltage_v=12.0,
        voltage_range_v=(4.0, 14.0), max_temperature_c=70.0, mass_kg=0.055,
        registers=_STS_SERIES, error_bits=_FEETECH_ERRORS, error_register=Reg.HARDWARE_ERROR,
        baud_codes=_FEETECH_BAUDS, datasheet="https://www.feetechrc.com/ (STS3215 C018 product page)",
        unconfirmed=("no_load_speed_rpm", "voltage_range_v", "max_temperature_c", "mass_kg", "baud_codes"),
        control_table=_tables.STS_SERIES,
        default_kp=32.0,
        measured=ServoPhysics(
            # github.com/Rhoban/bam params/feetech_sts3215_12V/m1.json (actuator "sts321512v"):
            # kt 1.4440, R 2.0296 Ω, armature 0.03246 kg·m², friction_base 0.1959 N·m,
            # friction_viscous 0.03047 N·m·s/rad, error_gain_ratio 0.9755; the STS3215 firmware
            # law of bam/feetech/actuator.py (error_gain 0.166, max_pwm 0.97) at 12 V (our reading).
            kt_nm_per_a=1.443985897804671, resistance_ohm=2.0295624974250366, supply_v=12.0,
            armature_kg_m2=0.03245999409626578, friction_coulomb_nm=0.1958711784097532,
            friction_viscous_nm_s_per_rad=0.03047350651248057,
            duty_per_kp_rad=0.166 * 0.9754522802666795, max_duty=0.97, source=BAM_M1,
            cite="Rhoban/bam params/feetech_sts3215_12V/m1.json, bam/feetech/actuator.py STS3215Actuator")),
    ServoModel(
        name="xl330-m288", maker="ROBOTIS", protocol=Protocol.DXL2, model_number=1200,
        byte_order="little", resolution=4096, span_deg=360.0,
        # e-Manual: 0.52 N·m stall (1.47 A) and 103 rpm no-load at 5.0 V; 3.7–6 V; 18 g.
        stall_torque_nm=0.52, no_load_speed_rpm=103.0, nominal_voltage_v=5.0,
        voltage_range_v=(3.7, 6.0), max_temperature_c=70.0, mass_kg=0.018,
        registers=_XL330_SERIES, error_bits=_X_ERRORS, error_register=Reg.HARDWARE_ERROR,
        baud_codes=_X_BAUDS, datasheet="https://emanual.robotis.com/docs/en/dxl/x/xl330-m288/",
        stall_current_a=1.47, control_table=_tables.XL330_M288,
        default_kp=400.0,  # e-Manual: Position P Gain (84), initial value 400
        measured=ServoPhysics(
            # github.com/Rhoban/bam params/xl330/m1.json: kt 0.3029, R 3.368 Ω, armature
            # 1.725e-3 kg·m², friction_base 0.02056 N·m, friction_viscous 0.007825 N·m·s/rad.
            # bam/dynamixel/actuator.py XL330Actuator: vin 7.5 V (BAM ran it on 2S, above the
            # datasheet's 6 V), error_gain (4096/2π)/(256·885) duty per rad per P-gain unit
            # (KP divisor 256 "empirically observed", PWM limit 885), max_pwm 1.0.
            kt_nm_per_a=0.30289755582162975, resistance_ohm=3.3684302037392664, supply_v=7.5,
            armature_kg_m2=0.0017252511613451657, friction_coulomb_nm=0.02056180265843287,
            friction_viscous_nm_s_per_rad=0.007824871088049171,
            duty_per_kp_rad=(4096 / (2 * math.pi)) / (256 * 885), max_duty=1.0, source=BAM_M1,
            cite="Rhoban/bam params/xl330/m1.json, bam/dynamixel/actuator.py XL330Actuator")),
    ServoModel(
        name="scs0009", maker="Feetech", protocol=Protocol.FEETECH, model_number=1284,
        byte_order="big", resolution=1024, span_deg=300.0,
        # Feetech SCS0009: 2.3 kg·cm = 0.23 N·m stall at 6 V, 0.1 s/60° = 100 rpm.
        stall_torque_nm=0.23, no_load_speed_rpm=100.0, nominal_voltage_v=6.0,
        voltage_range_v=(4.8, 6.6), max_temperature_c=70.0, mass_kg=0.0135,
        registers=_SCS_SERIES, error_bits=_FEETECH_ERRORS, error_register=Reg.HARDWARE_ERROR,
        baud_codes=_FEETECH_BAUDS, datasheet="https://www.feetechrc.com/ (SCS0009 product page)",
        unconfirmed=("voltage_range_v", "max_temperature_c", "mass_kg", "baud_codes", "default_kp"),
        control_table=_tables.SCS_SERIES,
        default_kp=32.0),
)})

DEFAULT_SERVO = "xl430-w250"

def _factory_baud(servo: ServoModel) -> int:
    """The baud rate (bit/s) a new ``servo`` ships at: its control table's factory Baud Rate
    value (``gaitbot.servo.tables``, cited there: ROBOTIS e-Manuals, e.g. XL430-W250 "Baud Rate
    (8)" initial value 1 = 57 600 bps; Feetech's table, value 0 = 1 Mbps, unconfirmed like their
    baud codes) read through the model's baud codes. ``gaitbot set-id`` looks for a new servo there."""
    code = next(f.factory for f in servo.control_table if f.name == "Baud Rate")
    return next(baud for baud, c in servo.baud_codes.items() if c == code)


#: Each catalog model's factory baud rate, bit/s (``_factory_baud``: one source, the tables).
FACTORY_BAUD: Mapping[str, int] = MappingProxyType({name: _factory_baud(m) for name, m in SERVOS.items()})


def factory_bauds(protocol: Protocol | str) -> tuple[int, ...]:
    """The factory baud rates of the catalog's models of ``protocol``, the most common first."""
    rates = [FACTORY_BAUD[m.name] for m in SERVOS.values() if m.protocol is Protocol(protocol)]
    return tuple(sorted(set(rates), key=lambda b: (-rates.count(b), b)))
#: The USB adapter latency timer a reply timeout allows for by default (FTDI's default, and the
#: SDKs' LATENCY_TIMER): every command that opens a bus uses this one default.
DEFAULT_LATENCY_MS = 16.0
#: The largest latency timer an adapter can be set to (FTDI: 1..255 ms), with room.
MAX_LATENCY_MS = 1000.0


#: Stall-protection defaults per protocol family (a robot file's ``[stall]`` table overrides
#: them). *(our reading)*: a servo pushing against a block reads its load at the limit
#: (X series and AX: ~100 % when the output is saturated; Feetech STS reads lower under the same
#: strain, so 80 %). A walking robot saturates too: in the twin (thesis-1 gait, 20 s) a knee
#: pushing the ground stays > 10° off at full load for up to 0.59 s at tempo 1 (0.36 s at 0.5),
#: so 1 s; detection 1 s + the 1 s fault stand still turns torque off within 3 s.
STALL_DEFAULTS: Mapping[Protocol, StallLimits] = MappingProxyType({
    Protocol.DXL2: StallLimits(error_deg=10.0, load_pct=90.0, timeout_s=1.0),
    Protocol.DXL1: StallLimits(error_deg=10.0, load_pct=90.0, timeout_s=1.0),
    Protocol.FEETECH: StallLimits(error_deg=10.0, load_pct=80.0, timeout_s=1.0),
})


def is_servo_file(name: str) -> bool:
    """Whether ``name`` names a servo file (``NAME.servo.toml``) rather than a catalog model."""
    return name.lower().endswith(".toml")


def catalog_servo(name: str | ServoModel) -> ServoModel:
    """The catalog entry for ``name`` (case-insensitive); raises listing the known models. A
    ``ServoModel`` is returned as it is. Servo files (``NAME.servo.toml``) are read by
    ``gaitbot.servo.servo_file.get_servo``, which builds on this table (the catalog knows no
    file format, so the two modules import one way)."""
    if isinstance(name, ServoModel):
        return name
    if not isinstance(name, str):
        raise CatalogError(f"servo {name!r}: expected a catalog model name or a NAME.servo.toml file")
    try:
        return SERVOS[name.lower()]
    except KeyError:
        raise CatalogError(f"unknown servo model {name!r}; known models: {', '.join(SERVOS)} "
                           "(or a NAME.servo.toml file, `gaitbot identify --bench`)") from None


def datasheet_physics(servo: ServoModel) -> ServoPhysics:
    """``ServoPhysics`` derived from the datasheet, for a servo BAM has not identified.

    At full duty and ``nominal_voltage_v`` V the motor gives the stall torque τs at standstill
    and runs at the no-load speed ω0: kt = V / ω0, R = kt·V / τs (so the back-EMF damping
    kt²/R = τs/ω0, the datasheet-v1 twin's damping). No friction (none is published); rotor
    inertia a 20 ms time constant over that damping; the firmware reaches full duty 10° from
    the goal at the factory P gain (the datasheet-v1 readings, see docs/twin.md).
    """
    v, w0, ts = servo.nominal_voltage_v, servo.no_load_speed_rad_s, servo.stall_torque_nm
    kt = v / w0
    return ServoPhysics(
        kt_nm_per_a=kt, resistance_ohm=kt * v / ts, supply_v=v,
        armature_kg_m2=ts / w0 * FALLBACK_TIME_CONSTANT_S, friction_coulomb_nm=0.0,
        friction_viscous_nm_s_per_rad=0.0,
        duty_per_kp_rad=1.0 / (servo.default_kp * math.radians(FALLBACK_SATURATION_DEG)), max_duty=1.0,
        source=DATASHEET, cite=f"derived from {servo.name}'s stall torque and no-load speed ({servo.datasheet})")
