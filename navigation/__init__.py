"""The robot: the delivery mission, the simulated world, offline evaluation, the ``mailbot``
command.

Where things are, by who uses them:

* :mod:`navigation.mission`: runs on the robot: the state machine (``fsm``), control laws
  (``control``), pose fusion (``fusion``), door planning (``plan``), records (``records``).
* :mod:`navigation.perception`: glue between :mod:`vision` and the mission: plate reading,
  door sightings.
* :mod:`navigation.sim`: the simulated world: renderer, surfaces, scenarios, whole simulated
  deliveries; :mod:`navigation.sim.datasets` writes labelled image sets.
* :mod:`navigation.eval`: offline evaluation of labelled image folders.
* :mod:`navigation.report`: run folders, reports and figures.
* :mod:`navigation.cli`: the ``mailbot`` command (thin: parses, calls, prints).
* Shared leaves: :mod:`~navigation.world` (the map), :mod:`~navigation.geometry` (poses),
  :mod:`~navigation.config` (``mailbot.toml``), :mod:`~navigation.io` (reading images,
  writing folders), :mod:`~navigation.errors`.

A simulated delivery::

    from navigation import default_world
    from navigation.sim import make_scenario, run_delivery

    record = run_delivery(make_scenario(default_world(), seed=3))
    print(record.success, record.door_id, record.time_s)

Names are imported on first use, so ``import navigation`` is cheap. Errors derive from
:class:`navigation.NavigationError` (see :mod:`navigation.errors`).
"""

from navigation._lazy import attach

_NAMES = {
    **dict.fromkeys(["Config", "TextureConfig", "load_config"], "navigation.config"),
    **dict.fromkeys(
        ["ConfigError", "DatasetWriteError", "NavigationError", "UsageError"], "navigation.errors"
    ),
    **dict.fromkeys(["World", "Door", "Person", "default_world", "load_world"], "navigation.world"),
    **dict.fromkeys(["Pose", "wrap_angle"], "navigation.geometry"),
    **dict.fromkeys(["Mission", "MissionOutcome", "MissionObserver"], "navigation.mission.runner"),
    "MissionParams": "navigation.mission.params",
}
__all__ = sorted(_NAMES)
__getattr__, __dir__ = attach(__name__, _NAMES)
