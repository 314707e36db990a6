"""Control-table addresses pinned against the makers' manuals, independently of the catalog.

The emulator builds its control table from the catalog (gaitbot.servo.emulator), so a bus test
against it cannot catch a wrong address: bus and emulator would agree on the same mistake. Here
each address and size is typed in from the manual named above its table (register name in the
manual's words, then address, bytes), and the catalog must agree, register for register. A
register the catalog gains must be added here from its manual, or the test fails.
"""

from __future__ import annotations

import pytest

from gaitbot.servo.catalog import SERVOS, Reg

# Dynamixel AX-12A, Protocol 1.0 — ROBOTIS e-Manual, "AX-12/ AX-12A/ AX-12W", Control Table:
# https://emanual.robotis.com/docs/en/dxl/ax/ax-12a/#control-table
AX_12A = {
    Reg.MODEL_NUMBER: (0, 2),          # Model Number
    Reg.FIRMWARE_VERSION: (2, 1),      # Firmware Version
    Reg.ID: (3, 1),                    # ID
    Reg.BAUD_RATE: (4, 1),             # Baud Rate
    Reg.RETURN_DELAY: (5, 1),          # Return Delay Time
    Reg.MIN_POSITION_LIMIT: (6, 2),    # CW Angle Limit
    Reg.MAX_POSITION_LIMIT: (8, 2),    # CCW Angle Limit
    Reg.TEMPERATURE_LIMIT: (11, 1),    # Temperature Limit
    Reg.MIN_VOLTAGE_LIMIT: (12, 1),    # Min Voltage Limit
    Reg.MAX_VOLTAGE_LIMIT: (13, 1),    # Max Voltage Limit
    Reg.STATUS_RETURN_LEVEL: (16, 1),  # Status Return Level
    Reg.TORQUE_ENABLE: (24, 1),        # Torque Enable
    Reg.LED: (25, 1),                  # LED
    Reg.GOAL_POSITION: (30, 2),        # Goal Position
    Reg.GOAL_SPEED: (32, 2),           # Moving Speed
    Reg.PRESENT_POSITION: (36, 2),     # Present Position
    Reg.PRESENT_VELOCITY: (38, 2),     # Present Speed
    Reg.PRESENT_LOAD: (40, 2),         # Present Load
    Reg.PRESENT_VOLTAGE: (42, 1),      # Present Voltage
    Reg.PRESENT_TEMPERATURE: (43, 1),  # Present Temperature
    Reg.MOVING: (46, 1),               # Moving
}

# Dynamixel XL-320, Protocol 2.0 — ROBOTIS e-Manual, "XL-320", Control Table:
# https://emanual.robotis.com/docs/en/dxl/x/xl320/#control-table
XL_320 = {
    Reg.MODEL_NUMBER: (0, 2),          # Model Number
    Reg.FIRMWARE_VERSION: (2, 1),      # Firmware Version
    Reg.ID: (3, 1),                    # ID
    Reg.BAUD_RATE: (4, 1),             # Baud Rate
    Reg.RETURN_DELAY: (5, 1),          # Return Delay Time
    Reg.MIN_POSITION_LIMIT: (6, 2),    # CW Angle Limit
    Reg.MAX_POSITION_LIMIT: (8, 2),    # CCW Angle Limit
    Reg.TEMPERATURE_LIMIT: (12, 1),    # Temperature Limit (11 is Control Mode)
    Reg.MIN_VOLTAGE_LIMIT: (13, 1),    # Min Voltage Limit
    Reg.MAX_VOLTAGE_LIMIT: (14, 1),    # Max Voltage Limit
    Reg.STATUS_RETURN_LEVEL: (17, 1),  # Status Return Level
    Reg.TORQUE_ENABLE: (24, 1),        # Torque Enable
    Reg.LED: (25, 1),                  # LED
    Reg.POSITION_P_GAIN: (29, 1),      # P Gain (27 D Gain, 28 I Gain)
    Reg.GOAL_POSITION: (30, 2),        # Goal Position
    Reg.GOAL_SPEED: (32, 2),           # Moving Speed
    Reg.PRESENT_POSITION: (37, 2),     # Present Position (35 is Torque Limit, 2 bytes)
    Reg.PRESENT_VELOCITY: (39, 2),     # Present Speed
    Reg.PRESENT_LOAD: (41, 2),         # Present Load
    Reg.PRESENT_VOLTAGE: (45, 1),      # Present Voltage
    Reg.PRESENT_TEMPERATURE: (46, 1),  # Present Temperature
    Reg.MOVING: (49, 1),               # Moving
    Reg.HARDWARE_ERROR: (50, 1),       # Hardware Error Status
}

# Feetech STS (STS3215 and its 12 V variant) — Feetech, "Magnetic Encoder STS Servo – Memory
# Table" (version information, EPROM configuration, SRAM control and feedback), as published in
# https://wiki.juxitech.com/en/tutorials/accessories/feetech/Feetech-Magnetic_Encoder_STS_Servo-Memory_Table_Analysis.html
# Two-byte fields low byte first. Addresses 3–4 are "Servo Major / Minor Version", which Feetech's
# SDK reads as the model number (scservo_sdk ping: 2 bytes at address 3).
STS = {
    Reg.FIRMWARE_VERSION: (0, 1),      # Firmware Major Version Number
    Reg.MODEL_NUMBER: (3, 2),          # Servo Major / Minor Version Number
    Reg.ID: (5, 1),                    # Servo ID
    Reg.BAUD_RATE: (6, 1),             # Baud Rate
    Reg.STATUS_RETURN_LEVEL: (8, 1),   # Response Status Level
    Reg.MIN_POSITION_LIMIT: (9, 2),    # Minimum Angle Limit
    Reg.MAX_POSITION_LIMIT: (11, 2),   # Maximum Angle Limit
    Reg.TEMPERATURE_LIMIT: (13, 1),    # Maximum Temperature Limit
    Reg.MAX_VOLTAGE_LIMIT: (14, 1),    # Maximum Input Voltage
    Reg.MIN_VOLTAGE_LIMIT: (15, 1),    # Minimum Input Voltage
    Reg.POSITION_P_GAIN: (21, 1),      # Position loop P (proportional) coefficient
    Reg.HOMING_OFFSET: (31, 2),        # Position correction (offset)
    Reg.TORQUE_ENABLE: (40, 1),        # Torque switch
    Reg.GOAL_POSITION: (42, 2),        # Target position
    Reg.GOAL_SPEED: (46, 2),           # Operating speed
    Reg.EEPROM_LOCK: (55, 1),          # Lock flag
    Reg.PRESENT_POSITION: (56, 2),     # Current position
    Reg.PRESENT_VELOCITY: (58, 2),     # Current speed
    Reg.PRESENT_LOAD: (60, 2),         # Current load
    Reg.PRESENT_VOLTAGE: (62, 1),      # Current voltage
    Reg.PRESENT_TEMPERATURE: (63, 1),  # Current temperature
    Reg.HARDWARE_ERROR: (65, 1),       # Servo status
    Reg.MOVING: (66, 1),               # Moving flag
}
# Not pinned: the catalog's return delay at 7, which this STS table lists as "Reserved
# Address" (the SCS manual below has Return delay time there).

# Feetech SCS (SCS0009, the SCSCL family) — FeeTech, "Serial Bus Smart Control servo SCS15 Manual
# v1.02" (2016), memory control table: two-byte fields high byte first (big-endian).
# http://grobotronics.com/images/companies/1/datasheets/SCS15&SCS115%20Manual.pdf
SCS = {
    Reg.MODEL_NUMBER: (3, 2),          # software version (H, L); the SDK's ping reads it as the model
    Reg.ID: (5, 1),                    # ID
    Reg.BAUD_RATE: (6, 1),             # baud rate
    Reg.RETURN_DELAY: (7, 1),          # Return delay time
    Reg.STATUS_RETURN_LEVEL: (8, 1),   # Answer status level
    Reg.MIN_POSITION_LIMIT: (9, 2),    # Minimum angle limit
    Reg.MAX_POSITION_LIMIT: (11, 2),   # Maximum angle limit
    Reg.TEMPERATURE_LIMIT: (13, 1),    # Maximum temperature limit
    Reg.MAX_VOLTAGE_LIMIT: (14, 1),    # Highest input voltage
    Reg.MIN_VOLTAGE_LIMIT: (15, 1),    # Lowest input voltage
    Reg.POSITION_P_GAIN: (21, 1),      # P
    Reg.TORQUE_ENABLE: (40, 1),        # Torque switch
    Reg.GOAL_POSITION: (42, 2),        # Target position
    Reg.GOAL_SPEED: (46, 2),           # Running speed
    Reg.PRESENT_POSITION: (56, 2),     # Current position
    Reg.PRESENT_VELOCITY: (58, 2),     # Current speed
    Reg.PRESENT_LOAD: (60, 2),         # Current load
    Reg.PRESENT_VOLTAGE: (62, 1),      # Current voltage
    Reg.PRESENT_TEMPERATURE: (63, 1),  # Current temperature
    Reg.HARDWARE_ERROR: (65, 1),       # Servo status (error bits)
    Reg.MOVING: (66, 1),               # Moving flag
}

#: catalog servo → (its manual's table, the registers the table leaves unpinned, byte order)
PINNED = {
    "ax-12a": (AX_12A, set(), "little"),
    "xl-320": (XL_320, set(), "little"),
    "sts3215": (STS, {Reg.RETURN_DELAY}, "little"),
    "sts3215-12v": (STS, {Reg.RETURN_DELAY}, "little"),
    "scs0009": (SCS, {Reg.FIRMWARE_VERSION}, "big"),
}


@pytest.mark.parametrize("servo", sorted(PINNED))
def test_every_catalog_address_is_the_manuals(servo):
    table, unpinned, _ = PINNED[servo]
    catalog = {reg: (r.address, r.size) for reg, r in SERVOS[servo].registers.items()}
    wrong = {reg.value: (catalog[reg], want) for reg, want in table.items() if catalog.get(reg) != want}
    assert not wrong, f"{servo}: catalog (address, bytes) vs the manual's: {wrong}"
    unknown = set(catalog) - set(table) - unpinned
    assert not unknown, f"{servo}: pin {sorted(r.value for r in unknown)} from the manual here"


@pytest.mark.parametrize("servo", sorted(PINNED))
def test_the_byte_order_is_the_manuals(servo):
    assert SERVOS[servo].byte_order == PINNED[servo][2]
