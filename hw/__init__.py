"""The Koch v1.1 hardware: Dynamixel servos behind the same ``Arm`` interface as the simulator.

``bus`` speaks registers and ticks over the real dynamixel-sdk; ``arm`` (the follower) and
``leader`` speak radians through ``calibration``; ``safety`` holds the tick clock and the
watchdog; ``emulator`` is a byte-level Protocol 2.0 bus on a pseudo-terminal for working
without hardware; ``teleop``, ``calibration``, ``scan`` and ``emulator`` are commands.
"""
