"""Find every servo on a port, over the protocols and common baud rates (like DYNAMIXEL
Wizard's scan), and list serial ports.

``find_servos(port)`` tries each (protocol, baud) pair: Protocol 2.0 and Feetech with one
broadcast ping each (the SDK's P2 window is ~0.8 s a rate; Feetech's a few ms), Protocol 1.0
id by id (it has no broadcast ping: ``len(ids)`` reply timeouts a rate, so only at the rates a
Protocol-1.0 catalog servo can be set to). Each reply timeout allows for the adapter's own
latency (``scan_latency_ms``): an FTDI adapter's latency timer as sysfs tells it, none on a
pseudo-terminal, 16 ms where it cannot be told. Protocol 1.0 and Feetech share their framing,
so a servo of one answers the other's ping: each hit is named by the catalog model whose number
it reports, read where that protocol keeps it (address 0 on Dynamixel, 3 on Feetech, in the
model's byte order), and a servo is listed once.

Measured (benchmarks/bench_scan.py, 8 XL430s at 57 600 bit/s behind ``gaitbot emulate``): see
docs/servo.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterable

from gaitbot.errors import HardwareFault
from gaitbot.servo.bus import ServoError, open_bus
from gaitbot.servo.catalog import DEFAULT_LATENCY_MS, SERVOS, Protocol, Reg, factory_bauds

#: The rates tried by default, factory rates first (X series 57 600, AX-12A / XL-320 / Feetech
#: 1 000 000). 9 600 is not among them: no servo ships at it, and it costs ~7 s (the SDK's Protocol
#: 2.0 broadcast window allows 14 bytes from each of 252 ids, 3.7 s at 9 600, and the Protocol 1.0
#: pass 3 s); ``--baud 9600`` asks for it.
DYNAMIXEL_BAUDS = (57_600, 1_000_000, 115_200, 2_000_000, 3_000_000, 4_000_000)
#: Feetech: STS/SCS ship at 1 000 000, SMS at 115 200; 250 000 and 38 400 only when asked
#: (``--baud``): each rate costs a ~0.8 s broadcast window.
FEETECH_BAUDS = (1_000_000, 500_000, 115_200, 57_600)
#: A pseudo-terminal (the emulator) or another port without a USB latency timer: the reply
#: timeout's latency allowance (ms). Not 0: the far end is a process that must be scheduled.
NO_ADAPTER_LATENCY_MS = 1.0


def default_bauds(protocol: Protocol) -> list[int]:
    """The rates ``find_servos`` tries for ``protocol`` by default: the common ones that some
    catalog servo of that protocol can be set to (AX-12A: 57 600, 1 000 000, 115 200, 9 600)."""
    common = FEETECH_BAUDS if protocol is Protocol.FEETECH else DYNAMIXEL_BAUDS
    rates = set().union(*(m.baud_codes for m in SERVOS.values() if m.protocol is protocol))
    return [b for b in common if b in rates]


def scan_latency_ms(port: str) -> float:
    """The latency a reply timeout on ``port`` allows for: an FTDI adapter's latency timer (sysfs),
    ``NO_ADAPTER_LATENCY_MS`` on a pseudo-terminal, else ``DEFAULT_LATENCY_MS`` (16: a USB
    adapter whose timer cannot be read is assumed at FTDI's default)."""
    import os

    timer = latency_timer_ms(port)
    if timer is not None:
        return float(timer)
    real = os.path.realpath(port)
    if real.startswith("/dev/pts/"):
        return NO_ADAPTER_LATENCY_MS
    return DEFAULT_LATENCY_MS


@dataclass(frozen=True)
class FoundServo:
    """One servo that answered: its protocol, baud (bit/s), id, model number, catalog name
    (None if the catalog does not know that number) and firmware version (None if unread)."""

    protocol: Protocol
    baud: int
    servo_id: int
    model_number: int
    model: str | None
    firmware: int | None


def model_name(protocol: Protocol, number: int) -> str | None:
    """The catalog name of ``protocol``'s model ``number``, or None."""
    for m in SERVOS.values():
        if m.protocol is protocol and m.model_number == number:
            return m.name
    return None


def find_servos(port: str, *, protocols: Iterable[Protocol | str] = tuple(Protocol),
                bauds: Iterable[int] | None = None, ids: Iterable[int] | None = None,
                latency_ms: float | None = None,
                progress: Callable[[str], None] | None = None) -> list[FoundServo]:
    """Every servo that answers on ``port``, in the order found.

    ``bauds``: rates to try (default per protocol: ``default_bauds``). ``latency_ms``: the
    adapter latency each reply timeout allows for (None: ``scan_latency_ms(port)``).
    ``progress``: called with a short line before each (protocol, baud) is tried.
    """
    ids = None if ids is None else list(ids)  # None: every id each protocol allows
    if latency_ms is None:
        latency_ms = scan_latency_ms(port)
    found: list[FoundServo] = []
    seen: set[tuple[int, int, bool]] = set()  # (baud, id, p1-framed) already named
    opened = False
    for proto in [Protocol(p) for p in protocols]:
        rates = list(bauds) if bauds is not None else default_bauds(proto)
        for baud in rates:
            if progress:
                progress(f"scanning {proto.value} at {baud} bit/s")
            try:
                bus = _open_at(port, proto, baud, latency_ms)
            except ServoError as exc:
                if opened:  # it opened before in this scan: the adapter went away mid-scan
                    raise HardwareFault(f"lost the port {port} mid-scan ({exc.sdk_message}); plug the "
                                        "adapter back in and scan again (a scan writes nothing to a servo)") from None
                raise
            if bus is None:
                continue
            opened = True
            with bus:
                for sid, number in bus.scan(ids).items():
                    key = (baud, sid, proto is not Protocol.DXL2)
                    hit = _identify(bus, proto, baud, sid, number)
                    if hit is None or key in seen:
                        continue
                    seen.add(key)
                    found.append(hit)
    return found


def _open_at(port: str, protocol: Protocol | str, baud: int, latency_ms: float):
    """The bus on ``port`` at ``baud``, or None where this SDK cannot set that rate on this port."""
    try:
        return open_bus(port, protocol=protocol, baud=baud, latency_ms=latency_ms)
    except ServoError as exc:
        if "baud" in exc.operation:
            return None
        raise


def factory_baud_of(port: str, protocol: Protocol | str, servo_id: int, *, latency_ms: float = DEFAULT_LATENCY_MS,
                    progress: Callable[[str], None] | None = None) -> int | None:
    """The factory baud rate (``catalog.factory_bauds``) at which ``servo_id`` answers a ping
    on ``port``, trying each in turn; None when it answers at none. Writes nothing."""
    for baud in factory_bauds(protocol):
        if progress:
            progress(f"looking for servo {servo_id} at {baud} bit/s (a factory rate of {Protocol(protocol).value})")
        bus = _open_at(port, protocol, baud, latency_ms)
        if bus is None:
            continue
        with bus:
            try:
                bus.ping(servo_id)
            except ServoError:
                continue
            return baud
    return None


def eeprom_unlocked(bus, servo_id: int):
    """Context manager: torque off on ``servo_id`` and, on Feetech models with an EEPROM lock,
    the lock opened for the writes inside and closed again after (else they are not saved)."""
    import contextlib

    @contextlib.contextmanager
    def unlocked():
        bus.set_torque([servo_id], False)
        m = bus.model(servo_id)
        lock = Reg.EEPROM_LOCK in m.registers
        if lock:
            bus.write(servo_id, Reg.EEPROM_LOCK, 0)
        state = {"id": servo_id}
        try:
            yield state
        finally:
            if lock:
                bus.write(state["id"], Reg.EEPROM_LOCK, 1)

    return unlocked()


def set_id(bus, old: int, new: int) -> str:
    """Give the servo at id ``old`` the id ``new`` (torque off, EEPROM unlocked where the model
    locks it), verified by pinging ``new``. Refuses when ``new`` already answers (two servos
    would share it). Returns the servo's catalog name."""
    from gaitbot.errors import GaitbotError

    if old == new:
        raise GaitbotError(f"--from {old} --to {new}: the same id; give the id the servo should get")
    try:
        number = bus.ping(old)
    except ServoError as exc:
        raise GaitbotError(f"--from: no servo answers at id {old} ({exc.sdk_message}); connect only that servo "
                           "and check power, baud rate and protocol (`gaitbot scan --port PORT`)") from None
    try:
        taken = bus.ping(new)
    except ServoError:
        taken = None
    if taken is not None:
        other = model_name(bus.protocol, taken) or f"model {taken}"
        raise GaitbotError(f"--to: id {new} is taken by a {other} on this bus; choose another id, or unplug "
                           "that servo first")
    name = model_name(bus.protocol, number)
    if name is None:
        raise GaitbotError(f"--from: servo {old} is model number {number}, not in the catalog; gaitbot cannot "
                           "tell where its ID register is")
    bus.set_model(old, name)
    bus.set_model(new, name)
    with eeprom_unlocked(bus, old) as state:
        bus.write(old, Reg.ID, new)  # answered from the old id
        state["id"] = new
    if bus.ping(new) != number:
        raise GaitbotError(f"servo {old} was given id {new} but id {new} answers as another model")
    return name


def _identify(bus, proto: Protocol, baud: int, sid: int, number: int) -> FoundServo | None:
    name = model_name(proto, number)
    if name is None and proto is not Protocol.DXL2:
        # A Dynamixel 1.0 servo answering a Feetech ping, or the other way round: leave it
        # to its own protocol's pass, unless neither knows it (then it is listed as is).
        other = Protocol.FEETECH if proto is Protocol.DXL1 else Protocol.DXL1
        if _answers_as(bus, other, sid):
            return None
    firmware = None
    if name is not None:
        bus.set_model(sid, name)
        try:
            firmware = bus.read(sid, Reg.FIRMWARE_VERSION)
        except ServoError:
            firmware = None
    return FoundServo(proto, baud, sid, number, name, firmware)


def _answers_as(bus, other: Protocol, sid: int) -> bool:
    """Whether ``sid`` reports a model number of ``other``'s catalog where ``other`` keeps it."""
    for m in SERVOS.values():
        if m.protocol is not other:
            continue
        r = m.register(Reg.MODEL_NUMBER)
        try:
            data = bus.read_bytes(sid, r.address, r.size)
        except ServoError:
            continue
        if int.from_bytes(bytes(data), m.byte_order) == m.model_number:
            return True
    return False


def list_ports() -> list[tuple[str, str, str]]:
    """Serial ports as (device, description, hardware id), from pyserial's ``list_ports``."""
    from serial.tools import list_ports as lp

    return [(p.device, p.description or "", p.hwid or "") for p in sorted(lp.comports())]


def latency_timer_ms(device: str) -> int | None:
    """An FTDI adapter's latency timer (ms) from sysfs, or None where there is none."""
    import os

    name = os.path.basename(device)
    try:
        with open(f"/sys/bus/usb-serial/devices/{name}/latency_timer") as f:
            return int(f.read().strip())
    except (OSError, ValueError):
        return None
