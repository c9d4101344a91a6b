"""Labelled image sets from the simulator, for offline evaluation and training: one folder of
images with ``labels.jsonl`` beside them (``mailbot sim dataset --kind KIND``).

::

    summary = write_render_dataset("doorplates", Path("out/plates"), frames=200, seed=7)
"""

from navigation._lazy import attach

_NAMES = {
    **dict.fromkeys(["RENDER_KINDS", "write_render_dataset"], "navigation.sim.datasets.corridor"),
    **dict.fromkeys(["write_photo_dataset"], "navigation.sim.datasets.photoplates"),
    **dict.fromkeys(["DatasetSummary", "write_texture_dataset"], "navigation.sim.datasets.texture"),
    **dict.fromkeys(["write_chessboard_dataset"], "navigation.sim.chessboard"),
}
__all__ = sorted(_NAMES)
__getattr__, __dir__ = attach(__name__, _NAMES)
