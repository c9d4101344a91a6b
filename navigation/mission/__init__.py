"""The delivery mission, as it runs on the robot: a state machine over a camera, the base and a
plate reader.

* :mod:`.fsm`: the states, events and the transition table (and its mermaid picture);
* :mod:`.runner`: :class:`Mission`, which ticks the machine, ten times a second, with a
  table of each state's handlers;
* :mod:`.params`: :class:`MissionParams`, how it behaves (light: the config imports it);
* :mod:`.centring`, :mod:`.reading`: what the CENTRING and READING states know and decide;
* :mod:`.legs`: the legs of a move (turn, drive, follow the centre line, spin);
* :mod:`.looking`: what a camera frame measures of the pose;
* :mod:`.control`: the control laws (velocity commands from the pose);
* :mod:`.fusion`: the pose, fused from odometry and vision (and vision's outlier gate);
* :mod:`.plan`: which doors lie ahead and where to stand to read one;
* :mod:`.records`: what the mission records (transitions, reads).

How it runs: ``docs/mission-design.md``.

::

    mission = Mission(world, "María Núñez", base, camera, reader, clock)
    outcome = mission.run()      # MissionOutcome: success, reason, door
"""

from navigation._lazy import attach

_NAMES = {
    **dict.fromkeys(["Mission", "MissionOutcome", "MissionObserver"], "navigation.mission.runner"),
    "MissionParams": "navigation.mission.params",
    **dict.fromkeys(
        ["State", "Event", "Transition", "InvalidTransition"], "navigation.mission.fsm"
    ),
    **dict.fromkeys(["ControlParams"], "navigation.mission.control"),
    **dict.fromkeys(["Correction", "PoseFuser"], "navigation.mission.fusion"),
    **dict.fromkeys(["FusionParams"], "navigation.mission.params"),
    **dict.fromkeys(["ReadRecord", "TransitionRecord"], "navigation.mission.records"),
}
__all__ = sorted(_NAMES)
__getattr__, __dir__ = attach(__name__, _NAMES)
