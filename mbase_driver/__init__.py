"""Driver of the MoviRobotics mBase-MR5 base over RS232: wire codec, link, simulated board.

The codec, the driver and the simulated board are built in issue 3 of the tracker.
"""

__all__: list[str] = []
