"""The catalog is consistent data: what the bus, the emulator and the twin rely on."""

import pytest

from gaitbot.servo.catalog import DEFAULT_SERVO, SERVOS, CatalogError, Protocol, Reg
from gaitbot.servo.servo_file import get_servo

REQUIRED = {Reg.ID, Reg.BAUD_RATE, Reg.RETURN_DELAY, Reg.TORQUE_ENABLE, Reg.GOAL_POSITION,
            Reg.PRESENT_POSITION, Reg.PRESENT_VELOCITY, Reg.PRESENT_LOAD, Reg.PRESENT_VOLTAGE,
            Reg.PRESENT_TEMPERATURE, Reg.MOVING, Reg.MIN_POSITION_LIMIT, Reg.MAX_POSITION_LIMIT,
            Reg.MODEL_NUMBER}


@pytest.mark.parametrize("name", list(SERVOS))
def test_every_model_has_the_required_registers_without_overlap(name):
    m = SERVOS[name]
    assert REQUIRED <= set(m.registers), REQUIRED - set(m.registers)
    spans = sorted((r.address, r.address + r.size, reg) for reg, r in m.registers.items())
    for (_a0, a1, r0), (b0, _b1, r1) in zip(spans, spans[1:]):
        assert a1 <= b0, f"{name}: {r0} overlaps {r1}"
    assert m.register(Reg.PRESENT_POSITION).writable is False
    assert m.register(Reg.GOAL_POSITION).writable is True


def test_issue_model_numbers_protocols_and_byte_orders():
    want = {"xl430-w250": (Protocol.DXL2, 1060, "little"), "xm430-w350": (Protocol.DXL2, 1020, "little"),
            "ax-12a": (Protocol.DXL1, 12, "little"), "xl-320": (Protocol.DXL2, 350, "little"),
            "sts3215": (Protocol.FEETECH, 777, "little"), "scs0009": (Protocol.FEETECH, 1284, "big"),
            "sts3215-12v": (Protocol.FEETECH, 777, "little"), "xl330-m288": (Protocol.DXL2, 1200, "little")}
    got = {n: (m.protocol, m.model_number, m.byte_order) for n, m in SERVOS.items()}
    assert got == want
    assert DEFAULT_SERVO in SERVOS


def test_resolution_and_derived_figures():
    assert get_servo("xl430-w250").ticks_per_rev == 4096
    assert get_servo("sts3215").ticks_per_rev == 4096
    assert get_servo("ax-12a").ticks_per_rev == pytest.approx(1228.8)
    assert get_servo("scs0009").span_deg == 300.0
    for m in SERVOS.values():
        assert m.stall_torque_nm > 0 and m.no_load_speed_rpm > 0
        assert m.voltage_range_v[0] < m.nominal_voltage_v <= m.voltage_range_v[1]


def test_unknown_names_list_the_valid_ones():
    with pytest.raises(CatalogError, match="known models: xl430-w250"):
        get_servo("xl430")
    with pytest.raises(ValueError, match="valid registers: model_number"):
        Reg("goal_positon")
    with pytest.raises(CatalogError):  # a GaitbotError too: one line on the command line
        Reg("goal_positon")
    with pytest.raises(CatalogError, match="ax-12a has no register 'hardware_error'; it has"):
        get_servo("ax-12a").register("hardware_error")
    assert get_servo("XL430-W250").name == "xl430-w250"


def test_error_bits_decode_into_words():
    assert get_servo("xl430-w250").decode_errors(0b100100) == ["overheating", "overload"]
    assert get_servo("ax-12a").decode_errors(0x21) == ["input voltage", "overload"]
    assert get_servo("sts3215").decode_errors(0x80) == ["bit 7"]


def test_physics_as_measured_or_from_the_datasheet():
    # BAM identified these (github.com/Rhoban/bam params/*); the others fall back to the datasheet
    measured = {n for n, m in SERVOS.items() if m.measured is not None}
    assert measured == {"sts3215", "sts3215-12v", "xl330-m288", "xl-320"}
    for name, m in SERVOS.items():
        p = m.physics
        assert p.source == ("bam-m1" if name in measured else "datasheet")
        assert p.kt_nm_per_a > 0 and p.resistance_ohm > 0 and p.armature_kg_m2 > 0 and p.cite
        assert p.friction_coulomb_nm >= 0 and p.friction_viscous_nm_s_per_rad >= 0 and 0 < p.max_duty <= 1
        if name not in measured:  # the fallback keeps the datasheet's torque-speed line
            assert p.stall_torque_nm == pytest.approx(m.stall_torque_nm)
            assert p.no_load_speed_rad_s == pytest.approx(m.no_load_speed_rad_s)
    sts = get_servo("sts3215").physics
    assert sts.friction_coulomb_nm == pytest.approx(0.0679, abs=1e-4)  # params/feetech_sts3215_7_4V/m1.json
    assert sts.armature_kg_m2 > 3 * (1.91 / get_servo("sts3215").no_load_speed_rad_s * 0.02)


@pytest.mark.parametrize("name", list(SERVOS))
def test_the_makers_table_holds_every_catalog_register_where_the_catalog_says(name):
    """servo/tables.py (the whole control table) and the catalog's registers name one layout."""
    m = SERVOS[name]
    assert m.control_table, f"{name}: no control table"
    at = {f.address: f for f in m.control_table}
    for reg, r in m.registers.items():
        f = at.get(r.address)
        assert f is not None and (f.size, f.writable) == (r.size, r.writable), (name, reg)
        assert (f.signed, f.sign_bit) == (r.signed, r.sign_bit) or not f.writable, (name, reg)
    ends = sorted((f.address, f.address + f.size) for f in m.control_table)
    assert all(a_end <= b for (_, a_end), (b, _) in zip(ends, ends[1:])), f"{name}: fields overlap"
    for f in m.control_table:
        if f.factory is not None and f.lo is not None:
            assert f.lo <= f.factory <= f.hi, (name, f.name)
