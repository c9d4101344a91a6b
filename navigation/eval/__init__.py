"""Offline evaluation of labelled image folders (``mailbot eval ...``): positioning and
doorplates against their labels, with reports.

::

    summary = evaluate_positioning(Path("data/positioning"), out=Path("out/eval"))
"""

from navigation._lazy import attach

_NAMES = {
    **dict.fromkeys(
        ["Field", "Labelled", "read_dataset", "error_stats"], "navigation.eval.dataset"
    ),
    **dict.fromkeys(["evaluate_positioning"], "navigation.eval.positioning"),
    **dict.fromkeys(["evaluate_doorplates"], "navigation.eval.doorplates"),
}
__all__ = sorted(_NAMES)
__getattr__, __dir__ = attach(__name__, _NAMES)
