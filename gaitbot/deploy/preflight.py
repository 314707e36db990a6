"""Preflight: everything checked and set on the servos before torque is enabled.

``check_servos`` pings every servo and checks its model number (every missing or wrong servo
named in one message); ``preflight`` also reads voltage, temperature and hardware-error bits
and refuses outside the catalog's safe range; ``sync_position_limits`` and
``sync_position_gains`` make the servos' own position limits the calibration's soft limits
and their firmware P gain the one the twin assumed. A refusal is a ``DeployError``: nothing
has moved.
"""

from __future__ import annotations

from gaitbot.errors import GaitbotError
from gaitbot.robot import Calibration, Robot
from gaitbot.servo.bus import ServoError
from gaitbot.servo.catalog import Reg
from gaitbot.servo.scan import eeprom_unlocked, model_name

#: Each telemetry / fault read is sent again this many times after a reply timeout before it
#: counts as one miss (LeRobot's ``num_retry``): a reply late because the machine is loaded is
#: not a fault; a servo that is really gone misses every try and is still named.
READ_RETRIES = 1


class DeployError(GaitbotError):
    """A refusal before anything moved: a servo missing or of the wrong model, unsafe voltage, ..."""


def _twice(call):
    """``call()``, tried a second time if the first gets no reply (one lost reply is noise)."""
    try:
        return call()
    except ServoError:
        return call()


def check_servos(bus, robot: Robot) -> None:
    """Ping every servo of ``robot`` and check its model; one ``DeployError`` naming every problem."""
    problems: list[str] = []
    silent: list[str] = []
    said = ""
    for j in robot.joints:
        want = j.servo_model
        try:
            got = _twice(lambda j=j: bus.ping(j.servo_id))
        except ServoError as exc:
            silent.append(f"{j.servo_id} ({j.joint})")
            said = said or exc.sdk_message
            continue
        if got != want.model_number:
            name = model_name(robot.protocol, got)
            problems.append(f"servo {j.servo_id} ({j.joint}) is {name or 'an unknown model'} ({got}), "
                            f"expected {want.name} ({want.model_number})")
    if silent:
        who = "servo " + silent[0] + " does" if len(silent) == 1 else "servos " + ", ".join(silent) + " do"
        problems.insert(0, f"{who} not answer ({said})")
    if problems:
        raise DeployError("; ".join(problems) + f" — check power, cabling, ids, baud rate ({robot.baud}) and "
                          f"protocol ({robot.protocol.value}); `gaitbot scan --port PORT` lists what answers")


def preflight(bus, robot: Robot) -> dict[int, object]:
    """Ping every servo, check models, voltage, temperature and error bits. Returns {id: Health}.

    Raises ``DeployError`` listing every problem at once, before any torque is enabled.
    """
    check_servos(bus, robot)
    problems: list[str] = []
    healths = {}
    for j in robot.joints:
        m = j.servo_model
        try:
            h = _twice(lambda j=j: bus.read_health(j.servo_id, num_retry=READ_RETRIES))
        except ServoError as exc:
            problems.append(f"servo {j.servo_id} ({j.joint}): cannot read health ({exc})")
            continue
        healths[j.servo_id] = h
        lo, hi = m.voltage_range_v
        if not lo <= h.voltage_v <= hi:
            problems.append(f"servo {j.servo_id} ({j.joint}) reads {h.voltage_v:.1f} V, outside {m.name}'s "
                            f"safe {lo:g}–{hi:g} V (check the power supply)")
        if h.temperature_c > m.max_temperature_c:
            problems.append(f"servo {j.servo_id} ({j.joint}) is at {h.temperature_c:.0f} °C, above {m.name}'s "
                            f"{m.max_temperature_c:g} °C (let it cool)")
        if h.error_bits:
            problems.append(f"servo {j.servo_id} ({j.joint}) reports {', '.join(h.errors)} "
                            "(power-cycle it or reboot it, and find the cause)")
    if problems:
        raise DeployError("; ".join(problems) + "; nothing was moved")
    return healths


def preflight_summary(healths: dict) -> str:
    """One line: how many servos, the supply voltage and temperature ranges read."""
    volts = [h.voltage_v for h in healths.values()]
    temps = [h.temperature_c for h in healths.values()]
    return (f"preflight: {len(healths)} servos answer with the right model, {min(volts):.1f}–{max(volts):.1f} V, "
            f"{min(temps):.0f}–{max(temps):.0f} °C, no error bits")


def sync_position_limits(bus, cal: Calibration, *, always: bool = False) -> list[str]:
    """Make every servo's own position limits (Dynamixel P2 Min/Max Position Limit, P1 CW/CCW
    angle limits, Feetech min/max angle) the calibration's soft limits, so the servo itself
    refuses a goal outside them whatever the host sends. Reads them first and writes only those
    that differ (``always``: every one), with torque off and, on Feetech, the EEPROM unlocked
    (EEPROM writes). Returns one line per servo written, saying what changed."""
    lines = []
    for jc in cal.joints:
        sid = jc.servo_id
        have = (bus.read(sid, Reg.MIN_POSITION_LIMIT, num_retry=READ_RETRIES),
                bus.read(sid, Reg.MAX_POSITION_LIMIT, num_retry=READ_RETRIES))
        if have == (jc.min_tick, jc.max_tick) and not always:
            continue
        with eeprom_unlocked(bus, sid):  # torque off: EEPROM is locked while torque is on
            bus.write(sid, Reg.MIN_POSITION_LIMIT, jc.min_tick)
            bus.write(sid, Reg.MAX_POSITION_LIMIT, jc.max_tick)
        lines.append(f"servo {sid} ({jc.joint}): position limits set to the soft limits "
                     f"{jc.min_tick}..{jc.max_tick} (were {have[0]}..{have[1]}; torque off)")
    return lines


def sync_position_gains(bus, robot) -> list[str]:
    """Make every servo's firmware position P gain the one the twin assumed: the robot file's
    ``kp`` for that joint, else the servo's factory gain (``ServoModel.default_kp``), so the twin
    and the bench run the same controller (docs/twin.md, "servos as measured"). Reads first,
    writes only those that differ (torque off; Feetech's EEPROM unlocked), reads back and
    refuses a servo that does not keep it. Servos without a P-gain register (AX-12A) are left
    as they are. Returns one line per servo written."""
    lines = []
    for js in robot.joints:
        model = js.servo_model
        if Reg.POSITION_P_GAIN not in model.registers:
            continue
        want = int(round(js.kp if js.kp is not None else model.default_kp))
        have = bus.read(js.servo_id, Reg.POSITION_P_GAIN, num_retry=READ_RETRIES)
        if have == want:
            continue
        with eeprom_unlocked(bus, js.servo_id):
            bus.write(js.servo_id, Reg.POSITION_P_GAIN, want)
        now = bus.read(js.servo_id, Reg.POSITION_P_GAIN, num_retry=READ_RETRIES)
        if now != want:
            raise GaitbotError(f"servo {js.servo_id} ({js.joint}): position P gain reads {now} after writing "
                               f"{want}; the twin assumes {want}: check the servo's firmware, or set kp = {now} "
                               "in the robot file and evolve again")
        lines.append(f"servo {js.servo_id} ({js.joint}): position P gain set to {want} (was {have}; torque off)")
    return lines


