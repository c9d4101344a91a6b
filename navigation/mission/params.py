"""How the mission behaves: :class:`MissionParams`, the ``[mission]`` section of mailbot.toml,
and :class:`FusionParams`, the ``[fusion]`` section (the pose fuser's noise model).

Apart from :mod:`.runner` so that the configuration can import it without the vision stack
(OpenCV, SciPy): ``mailbot config`` and the other commands that need no image start fast.
"""

import math
from dataclasses import dataclass, field

from navigation._validate import at_most, check_numbers, positive, whole
from navigation.errors import ConfigError
from navigation.mission.control import ControlParams
from navigation.mission.fsm import TIMEOUTS_S, State

__all__ = ["FusionParams", "MissionParams"]

# [mission]'s times, distances and rates, each with its largest sensible value
_POSITIVE = {
    "tick_s": 1.0,
    "centring_frame_s": 10.0,
    "cruising_frame_s": 10.0,
    "reading_distance_m": 10.0,
    "reading_frame_s": 10.0,
    "reapproach_step_m": 5.0,
    "obstacle_clear_s": 600.0,
    "centring_lead_m": 10.0,
    "centring_room_m": 10.0,
    "fine_turn_rad_s": 0.5,
}
# ... and its counts
_COUNTS = {"look_frames": (1, 100), "reading_frames": (1, 100), "max_reapproaches": (0, 100)}
# [fusion]'s standard deviations and gate, each with its largest sensible value
_FUSION_LIMITS = {
    "start_y_sd_m": 10.0,
    "start_yaw_sd_rad": math.pi,
    "yaw_drift_rad": 1.0,
    "yaw_drift_per_turn": 1.0,
    "lateral_drift_m": 1.0,
    "heading_step_rad": math.pi / 4,
    "gate_sigma": 1000.0,
}


@dataclass(frozen=True)
class FusionParams:
    """Noise model of :class:`PoseFuser` (SI units).

    Attributes:
        start_y_sd_m: prior sd of the start's lateral offset (unknown until vision sees).
        start_yaw_sd_rad: prior sd of the start's yaw (20 deg).
        yaw_drift_rad: sd of the yaw drift that 1 m of travel adds (variance grows in
            proportion to distance; ~1 % wheel scale error over a 0.41 m track).
        yaw_drift_per_turn: sd of the yaw error that turning 1 rad adds (rad; variance in
            proportion to the angle turned): 3 deg after a half turn, for the turn scale
            error of a few per cent that turns in place show.
        lateral_drift_m: sd of the sideways slip that 1 m of travel adds (variance in
            proportion to distance).
        heading_step_rad: the odometry's heading resolution (whole degrees): each report's
            heading carries a rounding error of variance step^2 / 12.
        gate_sigma: the one outlier gate of vision: a measurement further from the
            prediction than this many sd of its innovation, plus a floor (2 cm, 0.5 deg), is
            rejected (``math.inf``: never); after three frames in a row rejected, the next
            one is believed (with the estimate's variance raised to its innovation's
            square), so that a drifted estimate cannot lock vision out.
    """

    start_y_sd_m: float = 0.5
    start_yaw_sd_rad: float = math.radians(20.0)
    yaw_drift_rad: float = 0.03
    yaw_drift_per_turn: float = 0.03
    lateral_drift_m: float = 0.002
    heading_step_rad: float = math.radians(1.0)
    gate_sigma: float = 4.0

    def __post_init__(self) -> None:
        check_numbers(self, "fusion", _FUSION_LIMITS, infinite_ok=("gate_sigma",))


@dataclass(frozen=True)
class MissionParams:
    """How the mission behaves (SI units).

    Attributes:
        control: the control laws' limits, gains and tolerances.
        fusion: the pose fusion's noise model.
        tick_s: the control period.
        centring_frame_s: time between camera frames while centring.
        cruising_frame_s: time between camera frames while cruising.
        look_frames: frames taken standing still in each look while centring.
        centring_lead_m: how far ahead a centring move meets the centre line (at least).
        centring_room_m: how far from the start centring may go (then it backs up).
        fine_turn_rad_s: the open-loop turn rate for the last degrees of heading.
        reading_distance_m: horizontal distance from the plate to read it from.
        reading_frames: frames read and voted on at a door.
        reading_frame_s: time between them.
        max_reapproaches: re-approaches per door before it is given up.
        reapproach_step_m: how far along the wall each re-approach moves.
        obstacle_clear_s: how long the IR sensors must see nothing before going on.
        timeouts_s: (state, seconds) pairs that override mission.fsm.TIMEOUTS_S.

    Outliers among vision's measurements are the pose fusion's to reject, by its one gate
    (``[fusion] gate_sigma``).

    Raises:
        ConfigError: a time, distance or rate that is not a positive finite number, or
            a count of frames or re-approaches that is not a whole number (at least 1, at
            least 0 for re-approaches); the message names the key.
    """

    control: ControlParams = field(default_factory=ControlParams)
    fusion: FusionParams = field(default_factory=FusionParams)
    tick_s: float = 0.1
    centring_frame_s: float = 0.2
    cruising_frame_s: float = 0.6
    look_frames: int = 2
    centring_lead_m: float = 0.5
    centring_room_m: float = 1.0
    fine_turn_rad_s: float = math.radians(1.0)
    reading_distance_m: float = 1.5
    reading_frames: int = 3
    reading_frame_s: float = 0.3
    max_reapproaches: int = 2
    reapproach_step_m: float = 0.3
    obstacle_clear_s: float = 1.0
    timeouts_s: tuple[tuple[State, float], ...] = ()

    def __post_init__(self) -> None:
        for name, most in _POSITIVE.items():
            value = positive(getattr(self, name), f"[mission] {name}", error=ConfigError)
            at_most(value, f"[mission] {name}", most, error=ConfigError)
        for name, (least, most) in _COUNTS.items():
            count = whole(getattr(self, name), f"[mission] {name}", least=least, error=ConfigError)
            at_most(count, f"[mission] {name}", most, error=ConfigError)

    def timeout_s(self, state: State) -> float:
        """How long ``state`` may last before its TIMEOUT (infinity for the ends and idle)."""
        return {**TIMEOUTS_S, **dict(self.timeouts_s)}.get(state, math.inf)
