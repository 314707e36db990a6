"""The servo layer: catalog (data), bus over the official SDKs, emulator.

Knows no gait, no robot, no twin: anyone could use it for an arm.
"""
