"""Every register of each catalog servo as its maker's control table lists it: address, size,
access, factory value and the values a write may hold. Plain data.

The catalog's ``registers`` (``Reg`` -> ``Register``) name the registers gaitbot itself reads
and writes; these tables hold *all* of them, so the emulator can answer a program that reads
Velocity Limit or writes Indirect Address 1 as the servo would (issue 25). Each table cites
its page; a figure marked *(our reading)* was not on that page and was chosen here.

``Field.factory`` None: the servo fills it itself (present values, model number, firmware).
``lo``/``hi``: the inclusive range a host write must keep (None: any value the bytes hold);
``allowed``: the only values accepted (Operating Mode). A write outside them is refused with
the protocol's range error and changes nothing. Goal position's range depends on the operating
mode and the position limits: the emulator checks it (``EmulatedServo.host_write``).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Field:
    """One control-table entry: ``name`` as the maker writes it, ``address``, ``size`` (bytes),
    ``factory`` value (None: set by the servo), ``writable``, the accepted range ``lo``..``hi``
    (raw units, sign decoded), ``allowed`` values, ``signed`` (two's complement) or
    ``sign_bit`` (Feetech sign-magnitude)."""

    name: str
    address: int
    size: int
    factory: int | None = None
    writable: bool = True
    lo: int | None = None
    hi: int | None = None
    allowed: tuple[int, ...] = ()
    signed: bool = False
    sign_bit: int | None = None


def _r(name: str, address: int, size: int, factory: int | None = None, **kw) -> Field:
    return Field(name, address, size, factory, writable=False, **kw)


#: Operating Mode (X series, address 11) of extended position (multi-turn) control.
EXTENDED_POSITION_MODE = 4
#: Goal Position's range in extended position mode (X series e-Manual, Goal Position (116)).
EXTENDED_GOAL_RANGE = (-1_048_575, 1_048_575)
#: Clear instruction (Protocol 2.0, 0x10) parameters that reset the multi-turn count:
#: 0x01 then the fixed bytes 0x44 0x58 0x4C 0x22 (e-Manual, Protocol 2.0 "Clear").
CLEAR_MULTI_TURN = bytes((0x01, 0x44, 0x58, 0x4C, 0x22))

#: X series indirect addressing (e-Manual, "Indirect Address"): Indirect Address n (2 bytes)
#: names the address Indirect Data n stands for. Two banks: (first address, first data, count).
X_INDIRECT_BANKS = ((168, 224, 28), (578, 634, 28))


def _x_series(*, model_number: int, temperature: int, voltage: tuple[int, int, int, int],
              pwm: int, velocity: tuple[int, int], gains: tuple[int, int, int, int, int],
              modes: tuple[int, ...], bauds: int, current: int | None = None) -> tuple[Field, ...]:
    """An X-series control table (firmware 45 layout). ``voltage``: (max factory, min factory,
    lo, hi); ``velocity``: (limit factory, hi); ``gains``: velocity I, velocity P, position D,
    I, P; ``current``: Current Limit factory where the model has one (XM430, XL330)."""
    vmax, vmin, vlo, vhi = voltage
    vel, vel_hi = velocity
    vi, vp, pd, pi, pp = gains
    f = [
        _r("Model Number", 0, 2, model_number), _r("Model Information", 2, 4),
        _r("Firmware Version", 6, 1),
        Field("ID", 7, 1, 1, lo=0, hi=252), Field("Baud Rate", 8, 1, 1, lo=0, hi=bauds),
        Field("Return Delay Time", 9, 1, 250, lo=0, hi=254), Field("Drive Mode", 10, 1, 0),
        Field("Operating Mode", 11, 1, 3, allowed=modes), Field("Secondary(Shadow) ID", 12, 1, 255),
        Field("Protocol Type", 13, 1, 2, lo=1, hi=2),
        Field("Homing Offset", 20, 4, 0, lo=-1_044_479, hi=1_044_479, signed=True),
        Field("Moving Threshold", 24, 4, 10, lo=0, hi=1023),
        Field("Temperature Limit", 31, 1, temperature, lo=0, hi=100),
        Field("Max Voltage Limit", 32, 2, vmax, lo=vlo, hi=vhi),
        Field("Min Voltage Limit", 34, 2, vmin, lo=vlo, hi=vhi),
        Field("PWM Limit", 36, 2, pwm, lo=0, hi=885),
        Field("Velocity Limit", 44, 4, vel, lo=0, hi=vel_hi),
        Field("Max Position Limit", 48, 4, 4095, lo=0, hi=4095),
        Field("Min Position Limit", 52, 4, 0, lo=0, hi=4095),
        Field("Shutdown", 63, 1, 52),
        Field("Torque Enable", 64, 1, 0, lo=0, hi=1), Field("LED", 65, 1, 0, lo=0, hi=1),
        Field("Status Return Level", 68, 1, 2, lo=0, hi=2),
        _r("Registered Instruction", 69, 1, 0), _r("Hardware Error Status", 70, 1, 0),
        Field("Velocity I Gain", 76, 2, vi, lo=0, hi=16383),
        Field("Velocity P Gain", 78, 2, vp, lo=0, hi=16383),
        Field("Position D Gain", 80, 2, pd, lo=0, hi=16383),
        Field("Position I Gain", 82, 2, pi, lo=0, hi=16383),
        Field("Position P Gain", 84, 2, pp, lo=0, hi=16383),
        Field("Feedforward 2nd Gain", 88, 2, 0, lo=0, hi=16383),
        Field("Feedforward 1st Gain", 90, 2, 0, lo=0, hi=16383),
        Field("Bus Watchdog", 98, 1, 0, lo=0, hi=127),
        Field("Goal PWM", 100, 2, 0, lo=-pwm, hi=pwm, signed=True),
        Field("Goal Velocity", 104, 4, 0, lo=-vel_hi, hi=vel_hi, signed=True),
        Field("Profile Acceleration", 108, 4, 0, lo=0, hi=32767),
        Field("Profile Velocity", 112, 4, 0, lo=0, hi=32767),
        Field("Goal Position", 116, 4, None, signed=True),
        _r("Realtime Tick", 120, 2, 0), _r("Moving", 122, 1, 0), _r("Moving Status", 123, 1, 0),
        _r("Present PWM", 124, 2, 0, signed=True),
        _r("Present Current" if current is not None else "Present Load", 126, 2, 0, signed=True),
        _r("Present Velocity", 128, 4, 0, signed=True), _r("Present Position", 132, 4, signed=True),
        _r("Velocity Trajectory", 136, 4, 0, signed=True), _r("Position Trajectory", 140, 4, signed=True),
        _r("Present Input Voltage", 144, 2), _r("Present Temperature", 146, 1), _r("Backup Ready", 147, 1, 0),
    ]
    if current is not None:
        f += [Field("Current Limit", 38, 2, current, lo=0, hi=current),
              Field("Goal Current", 102, 2, 0, lo=-current, hi=current, signed=True)]
    for first_address, first_data, count in X_INDIRECT_BANKS:
        for k in range(count):
            n = k + 1 + (28 if first_address != 168 else 0)
            f.append(Field(f"Indirect Address {n}", first_address + 2 * k, 2, first_data + k, lo=64, hi=661))
            f.append(Field(f"Indirect Data {n}", first_data + k, 1, 0))
    return tuple(sorted(f, key=lambda x: x.address))


# https://emanual.robotis.com/docs/en/dxl/x/xl430-w250/#control-table (Velocity Limit 265, PWM Limit
# 885, Position P/I/D 640/0/4000, Velocity P/I 100/1000; voltage limits 60..140; modes 1, 3, 4, 16)
XL430_W250 = _x_series(model_number=1060, temperature=72, voltage=(140, 60, 60, 140), pwm=885,
                       velocity=(265, 1023), gains=(1000, 100, 4000, 0, 640), modes=(1, 3, 4, 16), bauds=7)
# https://emanual.robotis.com/docs/en/dxl/x/xm430-w350/#control-table (Current Limit 1193, Velocity
# Limit 200, Position P/I/D 800/0/0, Velocity P/I 100/1920; voltage limits 95..160; modes 0, 1, 3, 4, 5, 16)
XM430_W350 = _x_series(model_number=1020, temperature=80, voltage=(160, 95, 95, 160), pwm=885,
                       velocity=(200, 1023), gains=(1920, 100, 0, 0, 800), modes=(0, 1, 3, 4, 5, 16), bauds=7,
                       current=1193)
# https://emanual.robotis.com/docs/en/dxl/x/xl330-m288/#control-table (Current Limit 1750, Velocity
# Limit 445, Position P/I/D 400/0/0, Velocity P/I 100/1000; voltage limits 31..70)
XL330_M288 = _x_series(model_number=1200, temperature=70, voltage=(70, 35, 31, 70), pwm=885,
                       velocity=(445, 2047), gains=(1000, 100, 0, 0, 400), modes=(0, 1, 3, 4, 5, 16), bauds=6,
                       current=1750)

# https://emanual.robotis.com/docs/en/dxl/ax/ax-12a/#control-table
AX_12A = (
    _r("Model Number", 0, 2, 12), _r("Firmware Version", 2, 1),
    Field("ID", 3, 1, 1, lo=0, hi=253), Field("Baud Rate", 4, 1, 1, lo=0, hi=254),
    Field("Return Delay Time", 5, 1, 250, lo=0, hi=254),
    Field("CW Angle Limit", 6, 2, 0, lo=0, hi=1023), Field("CCW Angle Limit", 8, 2, 1023, lo=0, hi=1023),
    Field("Temperature Limit", 11, 1, 70, lo=0, hi=99),
    Field("Min Voltage Limit", 12, 1, 60, lo=50, hi=160), Field("Max Voltage Limit", 13, 1, 140, lo=50, hi=160),
    Field("Max Torque", 14, 2, 1023, lo=0, hi=1023), Field("Status Return Level", 16, 1, 2, lo=0, hi=2),
    Field("Alarm LED", 17, 1, 36, lo=0, hi=127), Field("Shutdown", 18, 1, 36, lo=0, hi=127),
    Field("Torque Enable", 24, 1, 0, lo=0, hi=1), Field("LED", 25, 1, 0, lo=0, hi=1),
    Field("CW Compliance Margin", 26, 1, 1), Field("CCW Compliance Margin", 27, 1, 1),
    Field("CW Compliance Slope", 28, 1, 32), Field("CCW Compliance Slope", 29, 1, 32),
    Field("Goal Position", 30, 2, None, lo=0, hi=1023), Field("Moving Speed", 32, 2, 0, lo=0, hi=2047),
    Field("Torque Limit", 34, 2, 1023, lo=0, hi=1023),
    _r("Present Position", 36, 2), _r("Present Speed", 38, 2, 0), _r("Present Load", 40, 2, 0),
    _r("Present Voltage", 42, 1), _r("Present Temperature", 43, 1), _r("Registered", 44, 1, 0),
    _r("Moving", 46, 1, 0), Field("Lock", 47, 1, 0, lo=0, hi=1), Field("Punch", 48, 2, 32, lo=0, hi=1023),
)

# https://emanual.robotis.com/docs/en/dxl/x/xl320/#control-table
XL_320 = (
    _r("Model Number", 0, 2, 350), _r("Firmware Version", 2, 1),
    Field("ID", 3, 1, 1, lo=0, hi=252), Field("Baud Rate", 4, 1, 3, lo=0, hi=3),
    Field("Return Delay Time", 5, 1, 250, lo=0, hi=254),
    Field("CW Angle Limit", 6, 2, 0, lo=0, hi=1023), Field("CCW Angle Limit", 8, 2, 1023, lo=0, hi=1023),
    Field("Control Mode", 11, 1, 2, lo=1, hi=2), Field("Temperature Limit", 12, 1, 65, lo=0, hi=150),
    Field("Min Voltage Limit", 13, 1, 60, lo=0, hi=250), Field("Max Voltage Limit", 14, 1, 90, lo=0, hi=250),
    Field("Max Torque", 15, 2, 1023, lo=0, hi=1023), Field("Status Return Level", 17, 1, 2, lo=0, hi=2),
    Field("Shutdown", 18, 1, 3, lo=0, hi=7),
    Field("Torque Enable", 24, 1, 0, lo=0, hi=1), Field("LED", 25, 1, 0, lo=0, hi=7),
    Field("D Gain", 27, 1, 0, lo=0, hi=254), Field("I Gain", 28, 1, 0, lo=0, hi=254),
    Field("P Gain", 29, 1, 32, lo=0, hi=254),
    Field("Goal Position", 30, 2, None, lo=0, hi=1023), Field("Moving Speed", 32, 2, 0, lo=0, hi=2047),
    Field("Torque Limit", 35, 2, 1023, lo=0, hi=1023),
    _r("Present Position", 37, 2), _r("Present Speed", 39, 2, 0), _r("Present Load", 41, 2, 0),
    _r("Present Voltage", 45, 1), _r("Present Temperature", 46, 1), _r("Registered Instruction", 47, 1, 0),
    _r("Moving", 49, 1, 0), _r("Hardware Error Status", 50, 1, 0), Field("Punch", 51, 2, 32, lo=0, hi=1023),
)


def _feetech(*, sts: bool) -> tuple[Field, ...]:
    """The Feetech STS (``sts``) or SCS memory table. Addresses, sizes and defaults: Feetech's STS
    memory table as transcribed in vassar-robotics/feetech-servo-sdk
    docs/reference/memory_tables/sts_memory_table.md and LeRobot's motors/feetech/tables.py (which
    cites Feetech's manuals). Phase, unload and LED-alarm conditions, D gain, startup force and the
    speed-loop gains are blank there: *(our reading)* the values FD software shows on an STS3215
    (12, 44, 47, 32, 16, 10, 200). SCS: the same layout without offset, mode and lock (our reading)."""
    top = 4095 if sts else 1023
    pos = dict(lo=-32767, hi=32767, sign_bit=15) if sts else dict(lo=0, hi=top)
    f = [
        _r("Firmware Major Version", 0, 1), _r("Firmware Minor Version", 1, 1), _r("Endianness", 2, 1, 0),
        _r("Model Number", 3, 2),
        Field("ID", 5, 1, 1, lo=0, hi=253), Field("Baud Rate", 6, 1, 0, lo=0, hi=7),
        Field("Return Delay Time", 7, 1, 0, lo=0, hi=254), Field("Response Status Level", 8, 1, 1, lo=0, hi=1),
        Field("Min Angle Limit", 9, 2, 0, lo=0, hi=top), Field("Max Angle Limit", 11, 2, top, lo=0, hi=top),
        Field("Max Temperature Limit", 13, 1, 70, lo=0, hi=100),
        Field("Max Voltage Limit", 14, 1, 80, lo=0, hi=254), Field("Min Voltage Limit", 15, 1, 40, lo=0, hi=254),
        Field("Max Torque Limit", 16, 2, 1000, lo=0, hi=1000),
        Field("Phase", 18, 1, 12), Field("Unloading Condition", 19, 1, 44), Field("LED Alarm Condition", 20, 1, 47),
        Field("P Coefficient", 21, 1, 32, lo=0, hi=254), Field("D Coefficient", 22, 1, 32, lo=0, hi=254),
        Field("I Coefficient", 23, 1, 0, lo=0, hi=254), Field("Minimum Startup Force", 24, 2, 16, lo=0, hi=1000),
        Field("CW Dead Zone", 26, 1, 1, lo=0, hi=16), Field("CCW Dead Zone", 27, 1, 1, lo=0, hi=16),
        Field("Protection Current", 28, 2, 511, lo=0, hi=2047),
        Field("Angular Resolution", 30, 1, 1, lo=1, hi=128),
        Field("Protective Torque", 34, 1, 20, lo=0, hi=254), Field("Protection Time", 35, 1, 200, lo=0, hi=254),
        Field("Overload Torque", 36, 1, 80, lo=0, hi=254),
        Field("Speed closed loop P", 37, 1, 10, lo=0, hi=254),
        Field("Over Current Protection Time", 38, 1, 200, lo=0, hi=254),
        Field("Speed closed loop I", 39, 1, 200, lo=0, hi=254),
        # On at power-up: a powered STS3215 holds its position (issue 25, citing
        # PickNikRobotics/moveit_pro_example_ws #930; Feetech's own example programs never enable
        # torque and wait for the servo to arrive). The vassar transcription lists 0: we follow
        # the servos' behaviour. SCS: the same (our reading). Dynamixel: 0 (each e-Manual).
        Field("Torque Enable", 40, 1, 1, allowed=(0, 1, 2)),
        Field("Acceleration", 41, 1, 0, lo=0, hi=254), Field("Goal Position", 42, 2, None, **pos),
        Field("Goal Time", 44, 2, 0, lo=0, hi=1000), Field("Goal Velocity", 46, 2, 0, **pos),
        Field("Torque Limit", 48, 2, 1000, lo=0, hi=1000),
        _r("Present Position", 56, 2, **({"sign_bit": 15} if sts else {})),
        _r("Present Velocity", 58, 2, 0, sign_bit=15), _r("Present Load", 60, 2, 0, sign_bit=10),
        _r("Present Voltage", 62, 1), _r("Present Temperature", 63, 1), _r("Async Write Flag", 64, 1, 0),
        _r("Status", 65, 1, 0), _r("Moving", 66, 1, 0), _r("Target Position", 67, 2, 0),
        _r("Present Current", 69, 2, 0),
        _r("Speed Threshold", 80, 1, 0), _r("DTs", 81, 1, 0), _r("Speed Unit Coefficient", 82, 1, 0),
        _r("Hts", 83, 1, 0), _r("Max Speed Limit", 84, 1, 0),
        # LeRobot's STS table: Maximum_Acceleration (85, 2), which its configure_motors writes (254)
        Field("Maximum Acceleration", 85, 2, 0, lo=0, hi=254),
    ]
    if sts:
        f += [Field("Homing Offset", 31, 2, 0, lo=-2047, hi=2047, sign_bit=11),
              Field("Operating Mode", 33, 1, 0, lo=0, hi=3), Field("Lock", 55, 1, 1, lo=0, hi=1)]
    return tuple(sorted(f, key=lambda x: x.address))


STS_SERIES = _feetech(sts=True)
SCS_SERIES = _feetech(sts=False)
