"""Register values <-> bytes: byte order, two's complement, sign-magnitude."""

import pytest
from hypothesis import given
from hypothesis import strategies as st

from gaitbot.servo import codec
from gaitbot.servo.catalog import SERVOS, Register

REGS = [(m.byte_order, r) for m in SERVOS.values() for r in m.registers.values()]


@given(st.sampled_from(REGS), st.data())
def test_every_catalog_register_round_trips(order_reg, data):
    order, reg = order_reg
    lo, hi = codec.value_range(reg)
    v = data.draw(st.integers(lo, hi))
    raw = codec.encode(reg, v, order)
    assert len(raw) == reg.size
    assert codec.decode(reg, raw, order) == v


def test_known_encodings():
    signed = Register(116, 4, signed=True)
    assert codec.encode(signed, -1, "little") == b"\xff\xff\xff\xff"
    assert codec.decode(signed, b"\x00\x08\x00\x00", "little") == 2048
    sm = Register(42, 2, sign_bit=15)  # Feetech sign-magnitude
    assert codec.encode(sm, -5, "little") == b"\x05\x80"
    assert codec.decode(sm, b"\x05\x80", "little") == -5
    assert codec.encode(Register(42, 2), 0x0102, "big") == b"\x01\x02"
    import numpy as np
    assert codec.encode(Register(116, 4, signed=True), np.int64(-2), "little") == b"\xfe\xff\xff\xff"


def test_out_of_range_names_the_range():
    with pytest.raises(ValueError, match=r"expected an int in 0\.\.255"):
        codec.encode(Register(64, 1), 256, "little")
    with pytest.raises(ValueError, match=r"-32767\.\.32767"):
        codec.encode(Register(42, 2, sign_bit=15), -40000, "little")
    with pytest.raises(ValueError):
        codec.encode(Register(64, 1), 1.5, "little")
