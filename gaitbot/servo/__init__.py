"""The servo layer: catalog (data), bus over the official SDKs, emulator.

Knows no gait, no robot, no twin: anyone could use it for an arm. Modules:

* ``catalog``: every servo model as data (protocol, model number, control table, physics).
* ``codec``: register values <-> bytes (byte order, two's complement, sign-magnitude).
* ``wire``: the SDKs' sharp edges, handled in one place (timeout, stale input, echo, ...).
* ``bus``: ``open_bus`` -> ``ServoBus`` (ping, scan, read/write, torque, sync, health).
* ``scan``: find servos over protocols and baud rates; list serial ports.
* ``emulator``: a byte-level servo emulator the unmodified SDKs talk to (memory or pty).
"""
