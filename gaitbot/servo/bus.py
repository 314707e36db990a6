"""One servo bus API over the official SDKs: Dynamixel Protocol 1.0 / 2.0 and Feetech.

Usage::

    from gaitbot.servo.bus import open_bus, ServoError

    with open_bus("/dev/ttyUSB0", protocol="dynamixel2", baud=1_000_000,
                  servos={1: "xl430-w250", 2: "xl430-w250"}) as bus:
        bus.ping(1)                                   # -> 1060 (model number)
        bus.set_torque([1, 2], True)
        bus.sync_write("goal_position", {1: 2048, 2: 1024})   # ticks; returns wire time (s)
        bus.sync_read("present_position", [1, 2])    # -> {1: 2047, 2: 1025}
        bus.read_health(1)                            # -> Health(voltage_v=11.1, ...)
        bus.set_torque([1, 2], False)

Every value is in the register's raw units (ticks, 0.1 V, ...), sign decoded per the catalog
(two's complement on Dynamixel X, sign-magnitude on Feetech). Registers are named by
``Reg`` (or its lower-case string) and looked up in the model of that servo id
(``servos``: id -> catalog name; with ``servos`` empty every id is taken to be the protocol's
default model: xl430-w250, ax-12a or sts3215).

All packets are built and parsed by ``dynamixel_sdk`` / ``scservo_sdk``; the bus adds a lock
(the SDKs hold none), the reply timeout, input discarding and echo detection
(``gaitbot.servo.wire``), byte order and sign (``gaitbot.servo.codec``), and turns every
failure into one ``ServoError`` naming the servo, what was asked, the SDK's own message and
the fix (``PortError``, an ``OSError``, when the port itself fails). Hardware alerts
(overload, overheating, voltage) do not fail a read or write, since
the servo did what was asked; they are kept in ``bus.alerts`` and reported by
``read_health``; ``set_torque(..., True)`` refuses a servo that reports one.

Sharp edges handled here and in ``wire`` (each has a test in tests/servo/test_sharp_edges.py):

* Protocol 1.0 has no sync read, and ``dynamixel_sdk`` 4.1.0's ``GroupBulkRead`` raises
  ``TypeError`` on Protocol 1.0 (it passes an extra argument): ``sync_read`` reads one servo
  at a time there.
* ``GroupSyncRead`` drops each servo's error byte: a sync read succeeds while a servo is in
  alarm. Check ``read_health`` (which reads the hardware-error register) in a loop.
* ``scservo_sdk`` keeps the byte order in one module global set by ``PacketHandler(end)``:
  the bus sends and receives raw byte lists and decodes them with the catalog's byte order,
  and holds the global at little-endian (under one process-wide lock) around every Feetech
  call, so STS (little-endian) and SCS (big-endian) buses coexist in one process.
* Neither SDK checks the reply length: every read checks it got ``size`` bytes.
* ``sync_write`` returns when the OS has the bytes; it returns the wire time (s) so the caller
  can pace its loop.
"""

from __future__ import annotations

import contextlib
import threading
import time
from dataclasses import dataclass, field
from types import ModuleType
from typing import Callable, Iterable, Mapping

import dynamixel_sdk
import scservo_sdk
import scservo_sdk.scservo_def

from gaitbot.errors import PORT_FAILURES, TORQUE_UNKNOWN, GaitbotError, HardwareFault, describe_port_failure
from gaitbot.servo import codec
from gaitbot.servo.catalog import (
    ANY_SERVO_ID_MAX,
    DEFAULT_LATENCY_MS,
    SERVOS,
    CatalogError,
    Protocol,
    Reg,
    Register,
    ServoModel,
    max_servo_id,
)
from gaitbot.servo.servo_file import get_servo
from gaitbot.servo.wire import GuardedPort

MAX_ID = ANY_SERVO_ID_MAX  # the highest id of any protocol; each bus checks its own


class _FailedTransaction:
    """What ``ServoError`` and ``PortError`` share: their attributes and one-line message."""

    def __init__(self, servo_id: int | None, operation: str, sdk_message: str, fix: str) -> None:
        self.servo_id = servo_id
        self.operation = operation
        self.sdk_message = sdk_message
        self.fix = fix
        who = "bus" if servo_id is None else f"servo {servo_id}"
        said = f": {sdk_message}" if sdk_message else ""
        super().__init__(f"{who}: {operation} failed{said}; fix: {fix}")


class ServoError(_FailedTransaction, GaitbotError):
    """A servo transaction failed. ``str()`` is one line: servo, what was asked, SDK message, fix.

    Attributes: ``servo_id`` (None for the bus as a whole: open, sync write), ``operation``
    (e.g. ``"read present_position"``), ``sdk_message`` (the SDK's own words; ``""`` when the
    SDK was not called), ``fix`` (what to do about it).
    """


class PortError(_FailedTransaction, HardwareFault, OSError):
    """The port itself failed mid-transaction (adapter unplugged, device gone). An
    ``OSError`` (not a ``ServoError``: no servo is to blame), so ``except OSError`` tells a
    lost port from a silent servo; a ``HardwareFault``, so the command line prints one line and
    exits 1. Raised for every way a port fails: ``OSError``, pyserial's ``SerialException``,
    ``termios.error`` (not an ``OSError``), a write that hangs (``WRITE_TIMEOUT_S``).
    Same attributes as ``ServoError``."""

    def __str__(self) -> str:  # OSError would format errno/strerror
        return str(self.args[0])


@dataclass(frozen=True)
class Health:
    """One servo's condition: ``voltage_v`` (V), ``temperature_c`` (°C), ``load_pct`` (% of
    maximum torque, signed: + counter-clockwise), ``error_bits`` (the hardware-error register,
    or the status error byte where the model has none), ``errors`` (those bits in words)."""

    voltage_v: float
    temperature_c: float
    load_pct: float
    error_bits: int
    errors: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.error_bits == 0


@dataclass(frozen=True)
class _Family:
    """What differs between protocol families, as data."""

    sdk: ModuleType
    version: float  # packet handler argument
    default_model: str
    model_address: int  # where a ping's follow-up read finds the model number (P1/Feetech)
    rejected_mask: int  # status error bits meaning "instruction refused"
    alert_mask: int  # status error bits meaning "hardware problem; instruction done"
    has_sync_read: bool
    has_broadcast_ping: bool
    feetech: bool = False


_FAMILIES = {
    Protocol.DXL2: _Family(dynamixel_sdk, 2.0, "xl430-w250", 0, 0x7F, 0x80, True, True),
    # P1 error byte: 1 voltage, 2 angle limit, 4 overheat, 8 range, 16 checksum, 32 overload,
    # 64 instruction. Angle limit, range, checksum and instruction mean the packet was refused.
    Protocol.DXL1: _Family(dynamixel_sdk, 1.0, "ax-12a", 0, 0x5A, 0x25, False, False),
    # Feetech: 1 voltage, 2 angle sensor, 4 overheat, 8 over-current, 32 overload: all hardware.
    Protocol.FEETECH: _Family(scservo_sdk, 0, "sts3215", 3, 0x00, 0x2F, True, False,
                              feetech=True),
}

# scservo_sdk's byte-order global is process-wide: every Feetech call holds this lock and
# sets the global first (see the module docstring).
_SCS_LOCK = threading.Lock()


def _protocol(protocol: Protocol | str) -> Protocol:
    try:
        return Protocol(protocol)
    except ValueError:
        names = ", ".join(p.value for p in Protocol)
        raise CatalogError(f"unknown protocol {protocol!r}; valid protocols: {names}") from None


def _check_id(servo_id: int, protocol: Protocol) -> int:
    """``servo_id`` if it is an id ``protocol`` can address (the catalog's range), else ``ServoError``."""
    top = max_servo_id(protocol)
    if isinstance(servo_id, bool) or not isinstance(servo_id, int) or not 0 <= servo_id <= top:
        raise ServoError(None, f"address servo {servo_id!r}", "",
                         f"give a servo id as an int in 0..{top} ({protocol.value})")
    return servo_id


class ServoBus:
    """One serial bus of servos of one protocol family. Make it with ``open_bus``.

    Thread-safe: one transaction at a time (an internal lock). ``alerts``: servo id -> the
    hardware-alert bits of its latest status packet, for servos that reported one.
    ``models``: servo id -> ``ServoModel`` (read it; change it with ``set_model``).
    """

    def __init__(self, port, *, protocol: Protocol, baud: int, models: Mapping[int, ServoModel],
                 latency_ms: float, owns_port: bool) -> None:
        self.protocol = protocol
        self.baud = baud
        self.models = dict(models)
        self.alerts: dict[int, int] = {}
        self.retries = 0  # reads sent again after a timeout (``num_retry``)
        self._family = _FAMILIES[protocol]
        self._default = get_servo(self._family.default_model)
        self._port = port
        self._wire = GuardedPort(port, latency_ms=latency_ms)
        self._ph = self._family.sdk.PacketHandler(self._family.version)
        self._owns_port = owns_port
        self._lock = threading.RLock()
        self._closed = False
        self._plans: dict[tuple, tuple] = {}  # (reg, ids) -> (register, id -> model)

    # --- context manager ---------------------------------------------------------------
    def __enter__(self) -> "ServoBus":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Close the port if this bus opened it (a ``port_handler`` passed in stays open)."""
        with self._lock:
            try:
                if not self._closed and self._owns_port:
                    self._port.closePort()
            except PORT_FAILURES:  # a vanished device fails even to close; it is closed anyway
                pass
            self._closed = True

    # --- lookups -------------------------------------------------------------------
    def model(self, servo_id: int) -> ServoModel:
        """The catalog model of ``servo_id``: from ``servos``, or the protocol's default model
        when the bus was opened with no ``servos``."""
        _check_id(servo_id, self.protocol)
        if not self.models:
            return self._default
        try:
            return self.models[servo_id]
        except KeyError:
            have = ", ".join(str(i) for i in sorted(self.models))
            raise ServoError(servo_id, "look up its model", "",
                             f"this bus knows servos {have}; add {servo_id} to servos=") from None

    def set_model(self, servo_id: int, name: str) -> None:
        """Say that ``servo_id`` is a ``name`` (catalog name) from now on."""
        m = get_servo(name)
        if m.protocol is not self.protocol:
            raise ServoError(servo_id, "set its model", "",
                             f"{m.name} speaks {m.protocol.value}, this bus {self.protocol.value}")
        self.models[_check_id(servo_id, self.protocol)] = m
        self._plans.clear()

    def _common_register(self, reg: Reg | str, ids: Iterable[int]) -> tuple[Register, dict]:
        """The register ``reg`` shared by every id (same address and size), and id -> model."""
        key = (reg, tuple(ids))
        plan = self._plans.get(key)
        if plan is None:
            plan = self._plans[key] = self._plan_register(reg, key[1])
        return plan

    def _plan_register(self, reg: Reg | str, ids: tuple[int, ...]) -> tuple[Register, dict]:
        models = {i: self.model(i) for i in ids}
        regs = {i: m.register(reg) for i, m in models.items()}
        places = {(r.address, r.size) for r in regs.values()}
        if len(places) > 1:
            detail = ", ".join(f"{i}: {models[i].name} @{r.address}/{r.size} B"
                               for i, r in regs.items())
            raise ServoError(None, f"sync {Reg(reg).value}", "",
                             f"the servos keep it at different addresses ({detail}); "
                             "use one sync per model")
        return next(iter(regs.values())), models

    # --- the transaction core ----------------------------------------------------------
    def _transact(self, servo_id: int | None, operation: str, fn: Callable[[], tuple]) -> tuple:
        """Run one SDK call ``fn`` (returning ``(value, result, error)``) as one transaction:
        lock held, nothing stale on the wire, Feetech byte order pinned, echo checked."""
        if self._closed:
            raise ServoError(servo_id, operation, "", "the bus is closed; open a new one")
        with self._lock:
            try:
                self._wire.begin()
                if self._family.feetech:
                    with _SCS_LOCK:
                        scservo_sdk.scservo_def.SCS_SETEND(0)
                        out = fn()
                else:
                    out = fn()
            except PORT_FAILURES as exc:  # OSError, SerialException, termios.error
                raise _port_error(servo_id, operation, exc) from exc
            except (IndexError, KeyError, TypeError, ValueError) as exc:
                # The SDKs index a reply's data without checking its length: a checksum-valid
                # status carrying less than asked (a ping answered with no model number, a
                # foreign packet) raises from inside them. It is a malformed reply, not a bug here.
                raise ServoError(servo_id, operation, f"malformed reply ({type(exc).__name__} in the SDK: {exc})",
                                 "the reply was short or foreign: check that only servos of this protocol "
                                 "share the bus and no two share an id, then retry") from None
            echoed = self._wire.echoed(status_can_match=self.protocol is not Protocol.DXL2)
        if echoed:
            raise ServoError(servo_id, operation, "the reply began with our own request",
                             "the USB adapter echoes what it sends: use an adapter with "
                             "automatic direction control (e.g. U2D2) or disable its echo")
        return out

    def _call(self, servo_id: int | None, operation: str, fn: Callable[[], tuple]):
        """``_transact``, raising ``ServoError`` unless it succeeded; returns the value."""
        value, result, error = self._transact(servo_id, operation, fn)
        self._check(servo_id, operation, result, error)
        return value

    def _check(self, servo_id, operation: str, result: int, error: int) -> None:
        sdk = self._family.sdk
        if result != sdk.COMM_SUCCESS:
            raise ServoError(servo_id, operation, self._ph.getTxRxResult(result),
                             self._fix(servo_id, result))
        if servo_id is None:
            return
        if error & self._family.rejected_mask:
            raise ServoError(servo_id, operation, self._ph.getRxPacketError(error),
                             "the servo refused the instruction: check the register is writable, "
                             "the value is within its limits, and EEPROM writes happen with "
                             "torque off")
        alert = error & self._family.alert_mask
        if alert:
            self.alerts[servo_id] = alert
        else:
            self.alerts.pop(servo_id, None)

    def _fix(self, servo_id, result: int) -> str:
        sdk = self._family.sdk
        if result == sdk.COMM_RX_TIMEOUT:
            who = "the servos are" if servo_id is None else f"servo {servo_id} is"
            return (f"check {who} powered and cabled and that id and baud rate ({self.baud}) "
                    f"and protocol ({self.protocol.value}) match; `gaitbot scan --port PORT` "
                    "finds them")
        if result == sdk.COMM_RX_CORRUPT:
            return ("the reply was garbled or cut short: check wiring and ground, try a lower "
                    "baud rate, and retry")
        if result == sdk.COMM_PORT_BUSY:
            return "another transaction was in flight on this port: use one ServoBus per port"
        if result in (sdk.COMM_TX_FAIL, sdk.COMM_TX_ERROR):
            return "the port did not take the packet: check the USB adapter is plugged in"
        if result == sdk.COMM_NOT_AVAILABLE:
            return f"{self.protocol.value} has no such instruction"
        return "retry; if it persists, power-cycle the servos"

    def read_bytes(self, servo_id: int, address: int, size: int) -> list[int]:
        """``size`` raw bytes at ``address`` of ``servo_id``'s control table (no catalog)."""
        _check_id(servo_id, self.protocol)
        return self._read_bytes(servo_id, f"read {size} bytes at {address}", address, size)

    def _read_bytes(self, servo_id: int, operation: str, address: int, size: int) -> list[int]:
        data = self._call(servo_id, operation,
                          lambda: self._ph.readTxRx(self._wire, servo_id, address, size))
        if len(data) != size:
            raise ServoError(servo_id, operation, f"reply held {len(data)} bytes, not {size}",
                             "a stale or foreign packet answered; retry")
        self._check_reply_sizes(operation, [servo_id], size)
        return data

    def _check_reply_sizes(self, operation: str, ids: Iterable[int], size: int) -> None:
        """Refuse a reply whose own length says it answered another read (a late reply to an
        earlier request, which the SDK's slicing would pass off as this one's data)."""
        p2 = self.protocol is Protocol.DXL2
        sizes = self._wire.reply_sizes(p2=p2)
        stuffed = p2 and b"\xff\xff\xfd\xfd" in self._wire.received
        for i in ids:
            got = sizes.get(i)
            if got is not None and (got < size or (got > size and not stuffed)):
                raise ServoError(i, operation, f"the reply held {got} data bytes, not {size}",
                                 "a late reply to an earlier request answered (a loaded machine or a slow "
                                 "adapter); retry")

    # --- the API -----------------------------------------------------------------------
    def ping(self, servo_id: int) -> int:
        """The model number ``servo_id`` answers with; ``ServoError`` if it does not answer."""
        _check_id(servo_id, self.protocol)
        number = self._call(servo_id, "ping", lambda: self._ph.ping(self._wire, servo_id))
        if not self._family.feetech:
            return number
        # The SDK combined the model number's two bytes little-endian (we set the global so):
        # decode them in the servo's own byte order, or find the Feetech model they match.
        raw = number.to_bytes(2, "little")
        if self.models.get(servo_id):
            return int.from_bytes(raw, self.models[servo_id].byte_order)
        for m in SERVOS.values():
            if m.protocol is Protocol.FEETECH and \
                    int.from_bytes(raw, m.byte_order) == m.model_number:
                return m.model_number
        return number

    def scan(self, ids: Iterable[int] | None = None) -> dict[int, int]:
        """Servo id -> model number for every id in ``ids`` that answers a ping.

        When more than 16 ids are asked for, Protocol 2.0 asks with one broadcast ping (the
        SDK's, which waits out its whole window, ~0.8 s) and Feetech with one too (then reads
        the model number of each that answered; if any reply came garbled, it pings id by id
        instead); Protocol 1.0 has none and pings id by id (each silent id costs one reply
        timeout). Ids that answer garbled are skipped. ``ids`` None: every id the
        protocol allows.
        """
        if ids is None:
            ids = range(max_servo_id(self.protocol) + 1)
        ids = [_check_id(i, self.protocol) for i in ids]
        found: dict[int, int] = {}
        if self._family.has_broadcast_ping and len(ids) > 16:
            # Whatever answered, even if the window ended garbled or empty.
            data, _, _ = self._transact(None, "broadcast ping",
                                        lambda: (*self._ph.broadcastPing(self._wire), 0))
            data = data or {}
            wanted = set(ids)
            return {i: v[0] for i, v in sorted(data.items()) if i in wanted}
        if self._family.feetech and len(ids) > 16:
            answered, garbled = self._transact(None, "broadcast ping", self._feetech_broadcast_ping)[:2]
            if not garbled:  # a clean window: ask those that answered for their model number
                for i in sorted(set(answered) & set(ids)):
                    try:
                        found[i] = self.ping(i)
                    except ServoError:
                        continue
                return found
            # replies overlapped (servos that answer a broadcast ping at once): id by id
        for i in ids:
            try:
                found[i] = self.ping(i)
            except ServoError:
                continue
        return found

    def _feetech_broadcast_ping(self) -> tuple[list[int], bool, int]:
        """One ping to the broadcast id, every status packet read until the window ends (as
        LeRobot's Feetech bus does; scservo_sdk has no broadcast ping): (ids that answered,
        whether any reply came garbled, 0). The window is LeRobot's (and the Dynamixel SDK's for
        Protocol 2.0): a 6-byte reply from every id on the wire plus 3 ms an id, room for servos
        that answer in turn."""
        sdk, wire = scservo_sdk, self._wire
        tx = [0] * 6
        tx[sdk.PKT_ID], tx[sdk.PKT_LENGTH], tx[sdk.PKT_INSTRUCTION] = sdk.BROADCAST_ID, 2, sdk.INST_PING
        if self._ph.txPacket(wire, tx) != sdk.COMM_SUCCESS:
            return [], False, 0
        top = max_servo_id(self.protocol)
        window_s = (wire.timeout_ms(6 * (top + 1)) + 3.0 * top) / 1000.0
        wire.setPacketTimeoutMillis(window_s * 1000.0)
        deadline = time.monotonic() + window_s
        ids: list[int] = []
        garbled = False
        while True:
            rx, result = self._ph.rxPacket(wire)
            if result == sdk.COMM_SUCCESS:
                ids.append(rx[sdk.PKT_ID])
            elif result == sdk.COMM_RX_TIMEOUT or time.monotonic() >= deadline:
                break
            else:
                garbled = True
        wire.is_using = False
        return ids, garbled, 0

    def read(self, servo_id: int, reg: Reg | str, *, num_retry: int = 0) -> int:
        """The value of register ``reg`` of ``servo_id`` (raw units, sign decoded).

        ``num_retry``: send the request again up to this many times when no (or a garbled)
        reply came within the reply timeout (LeRobot's keyword); ``retries`` counts them."""
        r = self.model(servo_id).register(reg)
        op = f"read {Reg(reg).value}"
        data = self._retrying(num_retry, lambda: self._read_bytes(servo_id, op, r.address, r.size))
        return codec.decode(r, data, self.model(servo_id).byte_order)

    def _retrying(self, num_retry: int, fn: Callable[[], object]):
        """``fn()``, tried again up to ``num_retry`` times after a failed transaction (one the
        SDK ran: a timeout, a garbled reply), never after a refusal of ours."""
        for attempt in range(num_retry + 1):
            try:
                return fn()
            except ServoError as exc:
                if attempt == num_retry or not exc.sdk_message:
                    raise
                self.retries += 1

    def write(self, servo_id: int, reg: Reg | str, value: int, *, num_retry: int = 0) -> None:
        """Write ``value`` (raw units; negative where the register is signed) to ``reg``.
        ``num_retry``: as in ``read`` (for writes that may safely be repeated)."""
        m = self.model(servo_id)
        r = m.register(reg)
        op = f"write {Reg(reg).value}={value!r}"
        if not r.writable:
            raise ServoError(servo_id, op, "", f"{Reg(reg).value} is read-only on {m.name}")
        try:
            data = list(codec.encode(r, value, m.byte_order))
        except ValueError as exc:
            raise ServoError(servo_id, op, "", str(exc)) from None
        self._retrying(num_retry, lambda: self._call(
            servo_id, op, lambda: (None, *self._ph.writeTxRx(self._wire, servo_id, r.address, r.size, data))))

    def set_torque(self, ids: int | Iterable[int], enabled: bool, *, num_retry: int = 0) -> None:
        """Enable or disable torque on each of ``ids``.

        Disabling goes on through every servo even if one fails (so none is left driving),
        then raises the first failure. Enabling reads torque enable back and raises if a servo
        did not engage or reports a hardware alert (it would not hold position); torque is
        then released again on the servos this call had enabled. ``num_retry``: each write and
        read-back is sent again up to this many times after a reply timeout.
        """
        ids = [ids] if isinstance(ids, int) else list(ids)
        first: ServoError | None = None
        for n, i in enumerate(ids):
            try:
                self.write(i, Reg.TORQUE_ENABLE, 1 if enabled else 0, num_retry=num_retry)
                if enabled:
                    self._confirm_torque(i, num_retry)
            except ServoError as exc:
                if enabled:  # leave none half-enabled: release those already driving
                    for j in ids[:n + 1]:
                        try:
                            self.write(j, Reg.TORQUE_ENABLE, 0)
                        except ServoError:
                            pass
                    raise
                first = first or exc
        if first is not None:
            raise first

    def _confirm_torque(self, servo_id: int, num_retry: int = 0) -> None:
        engaged = self.read(servo_id, Reg.TORQUE_ENABLE, num_retry=num_retry)
        if engaged and not self.alerts.get(servo_id):
            return
        health = self.read_health(servo_id)
        words = ", ".join(health.errors) or "no error bits"
        raise ServoError(servo_id, "enable torque", f"torque enable reads {engaged} ({words})",
                         "clear the cause (load, heat, supply voltage), then reboot or "
                         "power-cycle the servo")

    def sync_write(self, reg: Reg | str, values: Mapping[int, int]) -> float:
        """Write ``values`` (servo id -> raw value) to ``reg`` of every servo in one sync write.

        No servo replies. Returns the seconds the packet takes on the wire (bytes × 10 / baud):
        the call itself returns as soon as the OS has the bytes, so pace your loop by this.
        """
        if not values:
            return 0.0
        r, models = self._common_register(reg, values)
        name = Reg(reg).value
        if not r.writable:
            raise ServoError(None, f"sync write {name}", "", f"{name} is read-only")
        group = self._family.sdk.GroupSyncWrite(self._wire, self._ph, r.address, r.size)
        for i, v in values.items():
            try:
                group.addParam(i, list(codec.encode(r, v, models[i].byte_order)))
            except ValueError as exc:
                raise ServoError(i, f"sync write {name}={v!r}", "", str(exc)) from None
        self._call(None, f"sync write {name}", lambda: (None, group.txPacket(), 0))
        return self._wire.wire_s()

    def sync_write_wire_s(self, reg: Reg | str, ids: Iterable[int]) -> float:
        """Seconds a sync write of ``reg`` to ``ids`` takes on the wire (10 bits a byte), without
        sending it: Protocol 2.0 14 + n × (1 + size) bytes, Protocol-1.0 framing 8 + n × (1 + size)."""
        ids = list(ids)
        r, _ = self._common_register(reg, ids)
        head = 14 if self.protocol is Protocol.DXL2 else 8
        return (head + len(ids) * (1 + r.size)) * 10.0 / self.baud

    def drain(self) -> None:
        """Wait until every byte written so far has left the computer (``tcdrain``; on a pty,
        until the emulator has read them). Sync writes queue up in the OS otherwise."""
        with self._lock:
            ser = getattr(self._port, "ser", None)
            if ser is not None and hasattr(ser, "flush"):
                try:
                    ser.flush()
                except PORT_FAILURES as exc:
                    raise _port_error(None, "drain", exc) from exc

    def sync_read(self, reg: Reg | str, ids: Iterable[int], *, num_retry: int = 0) -> dict[int, int]:
        """Servo id -> value of ``reg`` for every one of ``ids``: one sync read where the
        protocol has it (Protocol 2.0, Feetech), one read per servo on Protocol 1.0.

        The SDK's sync read drops each servo's error byte: alerts are not seen here.
        ``num_retry``: as in ``read``.
        """
        ids = list(dict.fromkeys(ids))
        if not ids:
            return {}
        if not self._family.has_sync_read:
            return {i: self.read(i, reg, num_retry=num_retry) for i in ids}
        return self._retrying(num_retry, lambda: self._sync_read(reg, ids))

    def _sync_read(self, reg: Reg | str, ids: list[int]) -> dict[int, int]:
        r, models = self._common_register(reg, ids)
        name = Reg(reg).value
        group = self._family.sdk.GroupSyncRead(self._wire, self._ph, r.address, r.size)
        for i in ids:
            group.addParam(i)
        op = f"sync read {name}"
        _, result, _ = self._transact(None, op, lambda: (None, group.txRxPacket(), 0))
        out = {}
        for i in ids:  # the SDK stops at the first servo that fails; name that one
            data = group.data_dict.get(i) or []
            if result != self._family.sdk.COMM_SUCCESS and len(data) != r.size:
                raise ServoError(i, op, self._ph.getTxRxResult(result), self._fix(i, result))
            if len(data) != r.size:
                raise ServoError(i, op, f"reply held {len(data)} bytes, not {r.size}",
                                 "a stale or foreign packet answered; retry")
            out[i] = codec.decode(r, data, models[i].byte_order)
        self._check(None, op, result, 0)
        self._check_reply_sizes(op, ids, r.size)
        return out

    def read_health(self, servo_id: int, *, num_retry: int = 0) -> Health:
        """Voltage, temperature, load and hardware-error bits of ``servo_id``, decoded.
        ``num_retry``: for each read, as in ``read``."""
        m = self.model(servo_id)
        volt = m.register(Reg.PRESENT_VOLTAGE)
        temp = m.register(Reg.PRESENT_TEMPERATURE)
        load = m.register(Reg.PRESENT_LOAD)
        voltage_v = self.read(servo_id, Reg.PRESENT_VOLTAGE, num_retry=num_retry) * volt.scale
        temperature_c = self.read(servo_id, Reg.PRESENT_TEMPERATURE, num_retry=num_retry) * temp.scale
        load_pct = _load_pct(m, load, self.read(servo_id, Reg.PRESENT_LOAD, num_retry=num_retry))
        if m.error_register is not None:
            bits = self.read(servo_id, m.error_register, num_retry=num_retry)
        else:  # no register (AX-12A): the status packet's hardware bits
            bits = self.alerts.get(servo_id, 0)
        return Health(voltage_v=round(voltage_v, 3), temperature_c=round(temperature_c, 3),
                      load_pct=round(load_pct, 3), error_bits=bits, errors=m.decode_errors(bits))


def _port_error(servo_id: int | None, operation: str, exc: BaseException) -> "PortError":
    return PortError(servo_id, operation, describe_port_failure(exc),
                     "the port went away (adapter unplugged, cable or power lost): plug it back in "
                     "and open the bus again")


def relax_confirmed(bus: "ServoBus", ids: Iterable[int]) -> dict[int, str]:
    """Torque off on every one of ``ids``, one by one (a gone servo does not stop the others),
    each read back. Returns servo id -> why its torque off is not confirmed (empty: all off)."""
    ids = list(ids)
    failed: dict[int, str] = {}
    try:
        bus.set_torque(ids, False, num_retry=1)
    except (ServoError, *PORT_FAILURES):
        pass
    for sid in ids:
        try:
            if bus.read(sid, Reg.TORQUE_ENABLE, num_retry=1) != 0:
                bus.write(sid, Reg.TORQUE_ENABLE, 0, num_retry=1)
                if bus.read(sid, Reg.TORQUE_ENABLE, num_retry=1) != 0:
                    failed[sid] = "torque enable still reads 1"
        except (ServoError, *PORT_FAILURES) as exc:
            failed[sid] = str(exc)
    return failed


def relax_after_port_loss(exc: BaseException, reopen: Callable[[], "ServoBus"] | None,
                          ids: Iterable[int], *, stand: Callable[["ServoBus"], None] | None = None
                          ) -> HardwareFault:
    """After the port failed (``exc``): one attempt to reopen it (``reopen()``), stand
    (``stand(bus)``, if given) and turn torque off, confirmed. Returns one ``HardwareFault``
    whose one line says what happened and the torque state (``TORQUE_UNKNOWN`` when not every
    servo confirmed torque off)."""
    what = exc.sdk_message if isinstance(exc, PortError) else describe_port_failure(exc)
    head = f"lost the port ({what})"
    if reopen is None:
        return HardwareFault(f"{head}; {TORQUE_UNKNOWN}")
    try:
        bus = reopen()
    except (GaitbotError, *PORT_FAILURES) as again:
        return HardwareFault(f"{head}; reopening it failed ({_first_line(again)}); {TORQUE_UNKNOWN}")
    try:
        stood = ""
        if stand is not None:
            try:
                stand(bus)
                stood = "stood, "
            except (ServoError, *PORT_FAILURES):
                pass
        failed = relax_confirmed(bus, ids)
    finally:
        bus.close()
    if failed:
        who = ", ".join(str(i) for i in sorted(failed))
        return HardwareFault(f"{head}; reopened it, {stood}but servo(s) {who} did not confirm torque "
                             f"off; {TORQUE_UNKNOWN}")
    return HardwareFault(f"{head}; reopened it: {stood}torque off on every servo")


@contextlib.contextmanager
def port_loss_guard(reopen: Callable[[], "ServoBus"] | None, ids: Iterable[int], *,
                    stand: Callable[["ServoBus"], None] | None = None):
    """Around a command's use of a bus: a port failure inside (any of ``PORT_FAILURES``)
    becomes ``relax_after_port_loss``'s one-line ``HardwareFault`` (exit 1), after one reopen
    to stand and turn torque off."""
    try:
        yield
    except PORT_FAILURES as exc:
        raise relax_after_port_loss(exc, reopen, ids, stand=stand) from None


def _first_line(exc: BaseException) -> str:
    return (str(exc).splitlines() or [type(exc).__name__])[0]


def _load_pct(model: ServoModel, reg: Register, raw: int) -> float:
    """Percent of maximum torque from the present-load register (a current on XM430)."""
    if reg.unit == "%":
        return raw * reg.scale
    if reg.unit == "mA" and model.stall_current_a:
        return raw * reg.scale / (model.stall_current_a * 1000.0) * 100.0
    return float(raw)


def open_bus(port: str | None = None, *, protocol: Protocol | str, baud: int = 1_000_000,
             servos: Mapping[int, str] = {}, port_handler=None,
             latency_ms: float = DEFAULT_LATENCY_MS) -> ServoBus:
    """Open a servo bus on ``port`` (a device path: ``/dev/ttyUSB0``, ``/dev/pts/3``, ``COM3``)
    or on ``port_handler`` (an already-made SDK ``PortHandler``-compatible object, such as
    ``Emulator.memory_port()``), at ``baud`` bit/s.

    ``protocol``: ``Protocol`` or its string (``dynamixel1``, ``dynamixel2``, ``feetech``).
    ``servos``: servo id -> catalog name (e.g. ``{1: "xl430-w250"}``); registers are looked up
    in that id's model. ``latency_ms``: the USB adapter's latency timer; a reply is waited for
    ``bytes × 10 / baud + 2 × latency_ms + 2 ms`` (34 ms at the default 16 ms, as the SDKs do).
    With an FTDI adapter set to 1 ms (``/sys/bus/usb-serial/devices/ttyUSB0/latency_timer``),
    ``latency_ms=1`` makes a missing servo fail in ~4 ms.
    """
    proto = _protocol(protocol)
    family = _FAMILIES[proto]
    if (port is None) == (port_handler is None):
        raise ServoError(None, "open the bus", "",
                         "give either port= (a device path such as /dev/ttyUSB0) or "
                         "port_handler=, not both and not neither")
    if isinstance(baud, bool) or not isinstance(baud, int) or baud <= 0:
        raise ServoError(None, "open the bus", "", f"baud must be a positive int, got {baud!r}")
    if not latency_ms >= 0:
        raise ServoError(None, "open the bus", "", f"latency_ms must be >= 0, got {latency_ms!r}")
    models: dict[int, ServoModel] = {}
    for sid, name in servos.items():
        _check_id(sid, proto)
        m = get_servo(name)
        if m.protocol is not proto:
            raise ServoError(sid, "open the bus", "",
                             f"{m.name} speaks {m.protocol.value}, this bus {proto.value}: "
                             "one bus per protocol family")
        models[sid] = m
    owns = port_handler is None
    handler = family.sdk.PortHandler(port) if owns else port_handler
    try:
        opened = handler.setBaudRate(baud)
    except (ValueError, *PORT_FAILURES) as exc:  # SerialException is an OSError: no such port, access
        raise ServoError(None, f"open {port or 'the port'}", describe_port_failure(exc),
                         "check the adapter is plugged in and the path is right (`gaitbot ports` "
                         "lists serial ports); on Linux join the dialout group") from None
    if not opened:
        raise ServoError(None, f"set baud rate {baud}", f"{family.sdk.__name__} refused it",
                         "use a rate the servos support, e.g. 57600, 115200, 1000000")
    return ServoBus(handler, protocol=proto, baud=baud, models=models, latency_ms=latency_ms,
                    owns_port=owns)
