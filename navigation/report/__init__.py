"""Run folders and reports: a simulated delivery's folder (summary, figures, key frames), the
trials' report, the calibration report.

::

    paths = write_run(record, world, Path("out/simulate"))   # {"summary": ..., ...}
"""

from navigation._lazy import attach

_NAMES = {
    **dict.fromkeys(["write_run"], "navigation.report.mission"),
    **dict.fromkeys(["write_trials"], "navigation.report.trials"),
    **dict.fromkeys(["write_calibration_report"], "navigation.report.calibration"),
}
__all__ = sorted(_NAMES)
__getattr__, __dir__ = attach(__name__, _NAMES)
