"""Poses in the plane of the map (REP-103: x along the corridor from the home end, y left, yaw
counter-clockwise positive; metres and radians): the one pose type of navigation, composition,
inversion, the one angle wrap, and :func:`as_pose`, which turns a pose from elsewhere (the
driver's ``Pose2D`` and ``Odometry``, a 3-sequence) into a :class:`Pose` at the boundary.
"""

import math
import numbers
from dataclasses import dataclass
from typing import Any, NamedTuple

from navigation.errors import UsageError

__all__ = ["Pose", "PoseSd", "as_pose", "compose", "invert", "wrap_angle"]


def wrap_angle(a: float) -> float:
    """The angle ``a`` (radians) wrapped into (-pi, pi]: ``a`` minus the nearest multiple of
    2 pi (IEEE remainder), with -pi mapped to +pi."""
    r = math.remainder(a, math.tau)
    return math.pi if r <= -math.pi else r


class Pose(NamedTuple):
    """A planar pose: x, y in metres, yaw in radians (counter-clockwise, REP-103).

    Immutable, with named fields, and a tuple too (``x, y, yaw = pose``): the records and their
    JSON keep poses as three numbers, and so does every pose that crosses into this package.
    """

    x_m: float
    y_m: float
    yaw_rad: float


@dataclass(frozen=True)
class PoseSd:
    """Standard deviations of a fused pose: lateral offset (m) and yaw (rad)."""

    y_m: float
    yaw_rad: float


def compose(a: Pose, b: Pose) -> Pose:
    """``a * b``: the pose b, given in the frame of a, in a's parent frame (yaw wrapped)."""
    c, s = math.cos(a.yaw_rad), math.sin(a.yaw_rad)
    return Pose(
        a.x_m + c * b.x_m - s * b.y_m,
        a.y_m + s * b.x_m + c * b.y_m,
        wrap_angle(a.yaw_rad + b.yaw_rad),
    )


def invert(a: Pose) -> Pose:
    """The inverse transform: ``compose(a, invert(a))`` is the identity."""
    c, s = math.cos(a.yaw_rad), math.sin(a.yaw_rad)
    return Pose(-c * a.x_m - s * a.y_m, s * a.x_m - c * a.y_m, wrap_angle(-a.yaw_rad))


def as_pose(value: Any, what: str) -> Pose:
    """A Pose from a Pose, anything with ``x_m``, ``y_m``, ``yaw_rad`` (the driver's ``Pose2D``
    and ``Odometry``) or ``(x, y, yaw)``; yaw wrapped into (-pi, pi].

    Raises:
        UsageError: not three finite numbers, naming ``what``.
    """
    if all(hasattr(value, n) for n in ("x_m", "y_m", "yaw_rad")):
        x, y, yaw = value.x_m, value.y_m, value.yaw_rad
    else:
        try:
            x, y, yaw = value
        except (TypeError, ValueError) as err:
            raise UsageError(f"{what} = {value!r}: give (x_m, y_m, yaw_rad) or a Pose") from err
    if not all(isinstance(v, numbers.Real) and math.isfinite(v) for v in (x, y, yaw)):
        raise UsageError(f"{what} = ({x!r}, {y!r}, {yaw!r}): use finite numbers (m, m, rad)")
    return Pose(float(x), float(y), wrap_angle(float(yaw)))
