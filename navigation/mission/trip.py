"""A trip: mail for several recipients on the tray, handed over door by door, then home.

:class:`Trip` is the :class:`~navigation.mission.runner.Mission` with a list of recipients: it
reads the doors in corridor order as a delivery does, and at a plate that names someone whose
mail it carries it offers it (DELIVERING: the announcement, then the recipient's button). Taken
or not (no press within ``confirm_timeout_s``: the mail stays on the tray), it hands over
(HANDED_OVER) and goes on to the next door; once every recipient is served (ALL_SERVED), or no
door is left, it drives home (BACK_HOME: DONE when anything was taken, AT_HOME: FAILED when
nothing was). What the trip adds over a delivery is only what differs; the states, the legs,
the vision and the reading are the mission's.

Each handover is given to the observer (:meth:`TripObserver.on_handover`), which may return an
event that it sets once the handover is on record (the daemon commits it to its database): the
robot stays at the door, stopped, until then (at most ``commit_wait_s``), so that what the
robot does next never runs ahead of what is recorded.

::

    trip = Trip(world, ["María Núñez", "Ana Pérez"], base, camera, reader, clock,
                mail_taken=ConfirmButton(base, 0), confirm_timeout_s=60.0)
    outcome = trip.run()            # the mission's outcome: DONE when back home
    trip.handovers                  # (Handover(person, door_id, taken, ...), ...)
"""

import logging
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from mbase_driver import MBase
from mbase_driver.clock import Clock
from navigation.errors import UsageError
from navigation.geometry import Pose
from navigation.mission.control import STOP, VelocityCommand
from navigation.mission.fsm import Event, State
from navigation.mission.params import MissionParams
from navigation.mission.runner import Mission, MissionObserver
from navigation.perception.plates import PlateReader
from navigation.world import World
from vision.camera import THESIS_CAMERA, CameraModel

__all__ = ["ConfirmButton", "Handover", "Trip", "TripObserver"]

log = logging.getLogger(__name__)

# the state's own timeout lies beyond the confirmation's and the record's waits, so that the
# trip's handler, not the table's TIMEOUT row of a single delivery, ends the offer
_DELIVERING_SLACK_S = 5.0


@dataclass(frozen=True)
class Handover:
    """The mail offered to one recipient at their door.

    Attributes:
        person: the recipient, as the map's directory writes the name.
        door_id: the door it was offered at.
        taken: the recipient confirmed (pressed the button); else it stays on the tray.
        t_s: mission time of the handover, s.
        waited_s: how long the robot waited at the door for the confirmation, s.
    """

    person: str
    door_id: str
    taken: bool
    t_s: float
    waited_s: float

    def to_json(self) -> dict:
        return {
            "person": self.person,
            "door": self.door_id,
            "taken": self.taken,
            "t_s": round(self.t_s, 3),
            "waited_s": round(self.waited_s, 3),
        }


class TripObserver(MissionObserver):
    """A mission observer that also hears of each handover."""

    def on_handover(self, handover: Handover) -> threading.Event | None:
        """``handover`` happened; return an event to set once it is on record (the robot
        waits for it at the door), or None not to be waited for."""
        return None


class ConfirmButton:
    """The recipient's confirmation button, on one of the base's digital inputs.

    A press counts when the input is seen going from released to pressed after the button was
    armed (:meth:`arm`, on arriving at the door): a press held since before the robot came,
    or a button stuck down, confirms nothing.

    Args:
        base: the driver (its analog/digital report).
        input_index: the digital input, 0 or 1.
    """

    def __init__(self, base: MBase, input_index: int) -> None:
        if input_index not in (0, 1):
            raise UsageError(f"confirmation input {input_index!r}: the base has inputs 0 and 1")
        self.base = base
        self.input_index = input_index
        self._released = False

    def _pressed(self) -> bool:
        ir = self.base.ir()
        return ir is not None and ir.digital_obstacle[self.input_index]

    def arm(self) -> None:
        """From now on a press counts (once the button has been seen released)."""
        self._released = not self._pressed()

    def __call__(self) -> bool:
        """Whether the button was pressed since :meth:`arm` (after being released)."""
        pressed = self._pressed()
        if not pressed:
            self._released = True
            return False
        return self._released


class Trip(Mission):
    """Mail for ``recipients`` (people of the world's directory), handed over in the order
    their doors come, each with its own confirmation, then home.

    Args:
        world, base, camera, reader, clock, observer, start_pose, camera_model, button_input:
            as :class:`~navigation.mission.runner.Mission`'s.
        recipients: the people whose mail is on the tray (a name given twice is one handover).
        params: the mission's parameters (DELIVERING's timeout is set from the confirmation's).
        mail_taken: whether the recipient at the door has confirmed; if it has an ``arm()``
            method (:class:`ConfirmButton`), that is called on arriving at each door.
        confirm_timeout_s: no confirmation within this long: the mail stays on the tray.
        commit_wait_s: longest wait at the door for the observer's record of a handover.

    Raises:
        UsageError: no recipients, or a confirmation timeout that is not positive.
    """

    def __init__(
        self,
        world: World,
        recipients: Sequence[str],
        base: MBase,
        camera: Callable[[], np.ndarray],
        reader: PlateReader,
        clock: Clock,
        params: MissionParams = MissionParams(),
        mail_taken: Callable[[], bool] = lambda: False,
        observer: TripObserver | None = None,
        start_pose: Pose | None = None,
        camera_model: CameraModel = THESIS_CAMERA,
        button_input: int | None = None,
        *,
        confirm_timeout_s: float = 60.0,
        commit_wait_s: float = 5.0,
    ) -> None:
        people = tuple(dict.fromkeys(recipients))
        if not people:
            raise UsageError("a trip without recipients: queue a delivery first")
        if not confirm_timeout_s > 0:
            raise UsageError(f"confirm_timeout_s = {confirm_timeout_s}: give a positive time")
        slack = confirm_timeout_s + commit_wait_s + _DELIVERING_SLACK_S
        params = replace(params, timeouts_s=(*params.timeouts_s, (State.DELIVERING, slack)))
        super().__init__(
            world,
            people[0],
            base,
            camera,
            reader,
            clock,
            params,
            mail_taken,
            observer or TripObserver(),
            start_pose,
            camera_model,
            button_input,
        )
        self.recipients = people
        self.confirm_timeout_s = confirm_timeout_s
        self.commit_wait_s = commit_wait_s
        self._left = list(people)  # whose mail is still on the tray, not yet offered
        self._handovers: list[Handover] = []
        # the handover made at this door, the observer's event and how long to wait for it
        self._handed: tuple[Handover, threading.Event | None, float] | None = None

    @property
    def handovers(self) -> tuple[Handover, ...]:
        """Every handover so far, in order."""
        return tuple(self._handovers)

    # --- what differs from a single delivery ---------------------------------------------------

    def _for_whom(self) -> str:
        return "recipients " + ", ".join(self.recipients)

    def _wanted(self, person: str) -> bool:
        return person in self._left

    def _nothing_left(self) -> tuple[Event, str] | None:
        if not self._left:
            served = ", ".join(
                f"{h.person} ({'taken' if h.taken else 'not taken'})" for h in self._handovers
            )
            return Event.ALL_SERVED, served
        return super()._nothing_left()

    def _home_event(self) -> tuple[Event, str]:
        taken = [h.person for h in self._handovers if h.taken]
        if taken:
            return Event.BACK_HOME, "taken by " + ", ".join(taken)
        return Event.AT_HOME, f"{self._for_whom()}: nothing taken"

    def _enter_delivering(self) -> None:
        self._handed = None
        arm = getattr(self.mail_taken, "arm", None)
        if arm is not None:
            arm()
        super()._enter_delivering()

    def _do_delivering(self, pose, odom, obstacle) -> VelocityCommand | None:
        now = self.clock.now()
        if self._handed is None:
            waited = now - self._entered
            taken = self.mail_taken()
            if not taken and waited < self.confirm_timeout_s:
                return STOP
            handover = Handover(self._serving, self._door.id, taken, self._now(), waited)
            self._handovers.append(handover)
            self._left.remove(handover.person)
            recorded = self.observer.on_handover(handover)
            self._handed = (handover, recorded, now + self.commit_wait_s)
        handover, recorded, until = self._handed
        if recorded is not None and not recorded.is_set():
            if now < until:
                return STOP
            log.warning(
                "the handover to %s was not recorded within %g s; going on",
                handover.person,
                self.commit_wait_s,
            )
        if handover.taken:
            what = "taken"
        else:
            what = f"nobody confirmed in {self.confirm_timeout_s:g} s; the mail stays on the tray"
        self._go(Event.HANDED_OVER, f"{handover.person} at door {handover.door_id}: {what}")
        return None
