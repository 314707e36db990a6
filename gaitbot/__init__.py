"""gaitbot: evolve gaits in a MuJoCo twin, play them on serial-bus servos.

Layers (imports point down only):
  cli                     argument parsing, progress, exit codes
  evolve, deploy, hil     the GA run; the player on real servos; the twin on the bus
  twin, robot             MuJoCo model and evaluation; robot file + calibration
  gait, servo             the gait value and genome codec; servo catalog, bus, emulator
"""

__version__ = "0.1.0"
