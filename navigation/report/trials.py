"""Write the report of many simulated deliveries to a folder (:func:`write_trials`):
``trials.json`` (``{"summary": ..., "trials": [...]}``), ``trials.md`` (the summary, failures by
cause, one row per trial) and ``trials.png`` (time per delivery, centring errors, failures).
One delivery's run folder: :mod:`navigation.report.mission`.
"""

import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np

from navigation.errors import UsageError
from navigation.io import NewRunFolder
from navigation.report.markdown import num, table
from navigation.report.mission import COMMAND
from navigation.sim.records import MissionRecord, TrialsSummary, summarise

__all__ = ["write_trials"]


def write_trials(records: Sequence[MissionRecord], out: Path) -> dict[str, Path]:
    """Write the summary of many deliveries to the folder ``out``, whole or not at all
    (:class:`~navigation.io.NewRunFolder`: an earlier ``simulate`` run there is replaced).

    Returns:
        The paths written, where they are once the folder is in place: "json" (trials.json),
        "markdown" (trials.md), "figure" (trials.png).

    Raises:
        UsageError: no records.
        DatasetWriteError: ``out`` cannot take the run (a file, a folder mailbot did not write,
            a run of another command), or a folder or file cannot be written.
    """
    records = list(records)
    if not all(isinstance(r, MissionRecord) for r in records):
        raise UsageError("write_trials takes a list of MissionRecord")
    summary = summarise(records)
    new = NewRunFolder(out, COMMAND)
    data = {"summary": summary.to_json(), "trials": [r.to_json(compact=True) for r in records]}
    with new as folder:
        paths = {
            "json": folder.json("trials.json", data),
            "markdown": folder.text("trials.md", _markdown(summary, records)),
            "figure": folder.figure("trials.png", _plot(summary, records), bbox_inches="tight"),
        }
    return {key: new.final(path) for key, path in paths.items()}


def _rate(count: int, n: int, ci: tuple[float, float]) -> str:
    return f"{count} / {n} ({100 * count / n:.1f} %; 95 % CI {100 * ci[0]:.1f}-{100 * ci[1]:.1f} %)"


def _markdown(summary: TrialsSummary, records: Sequence[MissionRecord]) -> str:
    s, n = summary, summary.trials
    measures = [
        ("trials", str(n)),
        ("delivered", _rate(s.successes, n, s.success_ci)),
        ("right door", _rate(s.right_doors, n, s.right_door_ci)),
        ("time per delivery, median", num(s.time_median_s, ".1f", " s")),
        ("time per delivery, p90", num(s.time_p90_s, ".1f", " s")),
        ("speed-up over real time, median", num(s.speedup_median, ".1f", "x")),
        (
            "|heading| after centring, median / max",
            f"{num(s.heading_median_deg, '.2f')} / {num(s.heading_max_deg, '.2f')} deg",
        ),
        (
            "|offset| after centring, median / max",
            f"{num(s.offset_median_cm, '.1f')} / {num(s.offset_max_cm, '.1f')} cm",
        ),
    ]
    text = [f"# Simulated deliveries: {n} trials", "", table(("measure", "value"), measures)]
    text += ["", "## Failures by cause", ""]
    if s.failures_by_cause:
        text.append(table(("cause", "trials"), s.failures_by_cause, align="lr"))
    else:
        text.append("No failures.")
    head = ("#", "seed", "recipient", "expected door", "stopped at", "outcome", "time (s)")
    rows = []
    for i, r in enumerate(records):
        rows.append(
            (
                i,
                "-" if r.seed is None else r.seed,
                r.recipient,
                r.expected_door or "-",
                r.door_id or "-",
                "delivered" if r.success else f"failed: {r.reason}",
                f"{r.time_s:.1f}",
                f"{r.speedup:.1f}x" if math.isfinite(r.speedup) else "-",
            )
        )
    text += ["", "## Trials", "", table((*head, "speed-up"), rows, align="rrllllrr")]
    return "\n".join(text) + "\n"


def _plot(summary: TrialsSummary, records: Sequence[MissionRecord]) -> plt.Figure:
    fig, (a, b, c) = plt.subplots(1, 3, figsize=(13, 4))
    _plot_times(a, summary, records)
    _plot_centring(b, summary, records)
    _plot_failures(c, summary)
    return fig


def _plot_times(a: plt.Axes, summary: TrialsSummary, records: Sequence[MissionRecord]) -> None:
    times = [r.time_s for r in records if r.success]
    if times:
        a.hist(times, bins=min(20, max(5, len(times) // 2)), color="tab:blue", ec="white")
        for value, label, style in (
            (summary.time_median_s, "median", "-"),
            (summary.time_p90_s, "p90", "--"),
        ):
            a.axvline(value, color="black", ls=style, lw=1, label=f"{label} {value:.1f} s")
        a.legend(fontsize=7)
    else:
        a.text(0.5, 0.5, "no deliveries", ha="center", va="center", transform=a.transAxes)
    a.yaxis.get_major_locator().set_params(integer=True)
    a.set_xlabel("simulated time per delivery (s)")
    a.set_ylabel("deliveries")
    a.set_title(f"Time per delivery ({len(times)} of {summary.trials} delivered)", fontsize=9)


def _plot_centring(b: plt.Axes, summary: TrialsSummary, records: Sequence[MissionRecord]) -> None:
    for ok, colour, label in ((True, "tab:green", "delivered"), (False, "tab:red", "failed")):
        pts = [r.centring_error for r in records if r.centring_error and r.success == ok]
        if pts:
            h, o = np.degrees([p[0] for p in pts]), 100 * np.array([p[1] for p in pts])
            b.scatter(h, o, s=18, color=colour, alpha=0.8, label=label)
    if summary.centring_n:
        b.legend(fontsize=7)
    else:
        b.text(0.5, 0.5, "no centring errors", ha="center", va="center", transform=b.transAxes)
    b.set_xlabel("|heading| after centring (deg)")
    b.set_ylabel("|offset| after centring (cm)")
    b.set_title("Centring errors (true)", fontsize=9)
    b.grid(alpha=0.3)


def _plot_failures(c: plt.Axes, summary: TrialsSummary) -> None:
    if summary.failures_by_cause:
        causes = [cause for cause, _ in summary.failures_by_cause][::-1]
        counts = [count for _, count in summary.failures_by_cause][::-1]
        c.barh(range(len(causes)), counts, color="tab:red")
        c.set_yticks(range(len(causes)), causes, fontsize=7)
        c.xaxis.get_major_locator().set_params(integer=True)
    else:
        c.text(0.5, 0.5, "no failures", ha="center", va="center", transform=c.transAxes)
        c.set_yticks([])
    c.set_xlabel("trials")
    c.set_title("Failures by cause", fontsize=9)
