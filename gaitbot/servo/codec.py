"""Register values ↔ bytes, per the catalog: byte order, two's complement, sign-magnitude.

The bus and the emulator both use these, so a value written by one is read back the same by
the other. Plain ints in, plain ints / bytes out; no SDK involved (the bus passes the SDKs
raw byte lists, so the SDKs' own byte-order global never touches a value).
"""

from __future__ import annotations

import operator

from gaitbot.servo.catalog import Register


def value_range(reg: Register) -> tuple[int, int]:
    """The smallest and largest value (raw units, sign decoded) ``reg`` can hold."""
    bits = 8 * reg.size
    if reg.signed:
        return -(1 << (bits - 1)), (1 << (bits - 1)) - 1
    if reg.sign_bit is not None:
        mag = (1 << reg.sign_bit) - 1
        return -mag, mag
    return 0, (1 << bits) - 1


def encode(reg: Register, value: int, byte_order: str) -> bytes:
    """``value`` (raw units, may be negative where ``reg`` is signed) as ``reg.size`` bytes.

    Raises ``ValueError`` naming the allowed range when ``value`` does not fit.
    """
    if type(value) is int and reg.sign_bit is None:  # the common case, fast
        try:
            return value.to_bytes(reg.size, byte_order, signed=reg.signed)
        except OverflowError:
            pass  # out of range: the message below
    lo, hi = value_range(reg)
    if not isinstance(value, bool) and hasattr(value, "__index__"):  # numpy ints too
        value = operator.index(value)
    if not isinstance(value, int) or isinstance(value, bool) or not lo <= value <= hi:
        raise ValueError(f"value {value!r} does not fit a {reg.size}-byte register "
                         f"(expected an int in {lo}..{hi})")
    if reg.signed:
        raw = value & ((1 << (8 * reg.size)) - 1)
    elif reg.sign_bit is not None and value < 0:
        raw = (-value) | (1 << reg.sign_bit)
    else:
        raw = value
    return raw.to_bytes(reg.size, byte_order)


def decode(reg: Register, data: bytes | bytearray | list[int], byte_order: str) -> int:
    """The value (raw units, sign decoded) held in ``data`` (exactly ``reg.size`` bytes)."""
    if len(data) != reg.size:
        raise ValueError(f"expected {reg.size} bytes, got {len(data)}")
    raw = int.from_bytes(bytes(data), byte_order)
    if reg.signed and raw >= 1 << (8 * reg.size - 1):
        return raw - (1 << (8 * reg.size))
    if reg.sign_bit is not None and raw & (1 << reg.sign_bit):
        return -(raw & ((1 << reg.sign_bit) - 1))
    return raw
