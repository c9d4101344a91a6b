"""The simulated world: a renderer of the corridor with exact ground truth, the surfaces it
paints, randomised scenarios and whole simulated deliveries (board on a pty, the production
driver, the rendered camera, the mission). Labelled image sets: :mod:`navigation.sim.datasets`.

::

    frame = Renderer(default_world()).render(Pose(0.6, 0.0, 0.0))   # image + truth
    record = run_delivery(make_scenario(default_world(), seed=3))    # a MissionRecord
"""

from navigation._lazy import attach

_NAMES = {
    **dict.fromkeys(["Obstacle", "Scenario", "make_scenario"], "navigation.sim.scenario"),
    **dict.fromkeys(["run_delivery"], "navigation.sim.delivery"),
    **dict.fromkeys(["Frame", "FrameTruth", "RenderOptions", "Renderer"], "navigation.sim.render"),
    **dict.fromkeys(
        ["KeyFrame", "MissionRecord", "TrackPoint", "TrialsSummary", "summarise"],
        "navigation.sim.records",
    ),
}
__all__ = sorted(_NAMES)
__getattr__, __dir__ = attach(__name__, _NAMES)
