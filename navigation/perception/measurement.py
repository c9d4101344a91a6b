"""What perception hands the mission: a measured value with its standard deviation.

Light on purpose (no vision, no OpenCV): the pose fusion and the configuration import it.
"""

from typing import NamedTuple

__all__ = ["Measurement"]


class Measurement(NamedTuple):
    """A measurement in SI units in the map frame: its value and standard deviation (> 0).

    A tuple, so ``value, sd = m`` works; e.g. ``Measurement(0.05, 0.01)`` for a lateral
    offset of 5 cm known to 1 cm, ``Measurement(math.radians(2.0), math.radians(0.5))`` for
    a heading.
    """

    value: float
    sd: float
