"""Write a simulated delivery, or many, to a folder: JSON, markdown and PNG figures.

A run folder (:func:`write_run`)::

    summary.json          MissionRecord.to_json(): outcome, every transition, readings, track,
                          and the key frames' file names
    trajectory.png        the corridor from above, with the true, odometry and estimated tracks
    timeline.png          the mission state over time, the events labelled
    keyframes/NN_kind.png each key frame with what perception found drawn on it

The report of many trials: :mod:`navigation.report.trials`.

Figures are drawn with matplotlib's Agg backend (no window); text on key frames with PIL in
DejaVu Sans, so names with accents (Ñ, Á) show as they are.
"""

import functools
import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import cv2
import matplotlib.pyplot as plt
import numpy as np
from matplotlib import font_manager
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle
from PIL import Image, ImageDraw, ImageFont

from navigation.io import NewRunFolder
from navigation.mission.fsm import State
from navigation.sim.records import KeyFrame, MissionRecord
from navigation.world import Door, World

__all__ = ["COMMAND", "annotate_keyframe", "write_run"]

COMMAND = "simulate"
"""The command whose run folders :func:`write_run` and ``write_trials`` write: one replaces
the other's."""

_TRACKS = (  # attribute, label, colour, line style
    ("true", "true", "black", "-"),
    ("odom", "odometry", "tab:orange", "--"),
    ("est", "estimate", "tab:blue", "-"),
)
_END_COLOURS = {State.DONE: "tab:green", State.FAILED: "tab:red", State.CANCELLED: "tab:gray"}
_MIN_KEYFRAME_WIDTH_PX = 320


# --- states ---------------------------------------------------------------------------------


def _state_rows(states: Sequence[State]) -> dict[State, int]:
    """Row of each state, in the order of :class:`State`."""
    order = list(State)
    return {s: i for i, s in enumerate(sorted(set(states), key=order.index))}


def _state_colour(state: State) -> str:
    if state in _END_COLOURS:
        return _END_COLOURS[state]
    return matplotlib.colormaps["tab20"](list(State).index(state) % 20)


def _segments(record: MissionRecord) -> list[tuple[State, float, float]]:
    """(state, start_s, end_s) in time order, from the transitions, else from the track."""
    out: list[tuple[State, float, float]] = []
    if record.transitions:
        state, start = record.transitions[0].source, 0.0
        for t in record.transitions:
            out.append((state, start, max(start, t.t_s)))
            state, start = t.target, max(start, t.t_s)
        out.append((state, start, max(start, record.time_s)))
    elif record.track:
        state, start = record.track[0].state, record.track[0].t_s
        for p in record.track[1:]:
            if p.state != state:
                out.append((state, start, p.t_s))
                state, start = p.state, p.t_s
        out.append((state, start, max(record.track[-1].t_s, record.time_s)))
    return out


def _events(record: MissionRecord) -> list[tuple[float, State, str]]:
    """(time, state entered, event name) of every state change: the transitions, else the
    changes of state along the track (event "")."""
    if record.transitions:
        return [(t.t_s, t.target, t.event.name) for t in record.transitions]
    pairs = zip(record.track, record.track[1:], strict=False)
    return [(b.t_s, b.state, "") for a, b in pairs if a.state != b.state]


def _changes(record: MissionRecord) -> list[tuple[float, State]]:
    """(time, state entered) of every state change."""
    return [(when, state) for when, state, _ in _events(record)]


# --- trajectory -----------------------------------------------------------------------------


def _door_segment(world: World, door: Door) -> tuple[tuple[float, float], tuple[float, float]]:
    a, b = door.center_m - door.width_m / 2, door.center_m + door.width_m / 2
    if door.wall == "end":
        return (world.length_m, a), (world.length_m, b)
    y = world.wall_y(door.wall)
    return (a, y), (b, y)


def _door_label(world: World, door: Door, ax: plt.Axes, bold: bool) -> None:
    name = door.plate.text if door.plate else (door.room or "no plate")
    text = f"{door.id}\n{name}"
    weight = "bold" if bold else "normal"
    if door.wall == "end":
        ax.text(
            world.length_m + 0.12,
            door.center_m,
            text,
            ha="left",
            va="center",
            fontsize=7,
            weight=weight,
        )
    elif door.wall == "left":
        ax.text(
            door.center_m,
            world.width_m / 2 + 0.1,
            text,
            ha="center",
            va="bottom",
            fontsize=7,
            weight=weight,
        )
    else:
        ax.text(
            door.center_m,
            -world.width_m / 2 - 0.1,
            text,
            ha="center",
            va="top",
            fontsize=7,
            weight=weight,
        )


def _arrow(ax: plt.Axes, pose: Sequence[float], colour: str, length: float = 0.3) -> None:
    x, y, yaw = pose
    ax.annotate(
        "",
        xy=(x + length * math.cos(yaw), y + length * math.sin(yaw)),
        xytext=(x, y),
        arrowprops={"arrowstyle": "->", "color": colour, "lw": 1.5},
    )


def _plot_trajectory(record: MissionRecord, world: World) -> plt.Figure:
    """The corridor from above: walls, doors, home and start, the three tracks and the state
    changes along the true one, the outcome in the title."""
    fig, ax = plt.subplots(figsize=(10, 5.6))
    handles = _draw_corridor(ax, record, world)
    xs, ys = [0.0, world.length_m], [-world.width_m / 2, world.width_m / 2]
    if record.track:
        more, track_xs, track_ys = _draw_tracks(ax, record)
        handles, xs, ys = handles + more, xs + track_xs, ys + track_ys
    ax.set_xlim(min(xs) - 0.3, max(xs) + 1.2)
    ax.set_ylim(min(ys) - 0.6, max(ys) + 0.6)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m), along the corridor")
    ax.set_ylabel("y (m), left")
    ax.grid(alpha=0.3)
    ax.legend(
        handles=handles,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.14),
        ncol=5,
        fontsize=7,
        frameon=False,
    )
    ax.set_title(_trajectory_title(record), fontsize=9)
    return fig


def _draw_corridor(ax: plt.Axes, record: MissionRecord, world: World) -> list:
    """Walls, doors (the one stopped at green or red, the expected one boxed), home and start;
    the legend's handles for them."""
    L, W = world.length_m, world.width_m
    wall = {"color": "dimgray", "lw": 2.5, "solid_capstyle": "butt"}
    ax.plot([0, L], [W / 2, W / 2], **wall)
    ax.plot([0, L], [-W / 2, -W / 2], **wall)
    ax.plot([0, 0], [-W / 2, W / 2], **wall)
    ax.plot([L, L], [-W / 2, W / 2], **wall)
    handles: list = []
    for door in world.doors:
        (x0, y0), (x1, y1) = _door_segment(world, door)
        stop = door.id == record.door_id or door.id in {h.door_id for h in record.handovers}
        if stop:
            colour = "tab:green" if record.right_door else "tab:red"
            ax.plot([x0, x1], [y0, y1], color=colour, lw=9, solid_capstyle="butt", zorder=3)
            handles.append(Line2D([], [], color=colour, lw=6, label=f"stopped at {door.id}"))
        else:
            ax.plot([x0, x1], [y0, y1], color="tab:brown", lw=6, solid_capstyle="butt", zorder=3)
        if door.id == record.expected_door and not stop:
            pad = 0.08
            ax.add_patch(
                Rectangle(
                    (min(x0, x1) - pad, min(y0, y1) - pad),
                    abs(x1 - x0) + 2 * pad,
                    abs(y1 - y0) + 2 * pad,
                    fill=False,
                    ec="tab:green",
                    ls="--",
                    lw=1.5,
                    zorder=4,
                )
            )
            handles.append(Line2D([], [], color="tab:green", ls="--", label=f"expected {door.id}"))
        _door_label(world, door, ax, bold=stop)
    ax.plot(*world.home[:2], "s", color="tab:purple", ms=8, zorder=5)
    _arrow(ax, world.home, "tab:purple")
    handles.append(Line2D([], [], color="tab:purple", marker="s", ls="", label="home"))
    if record.start_pose is not None and not np.allclose(record.start_pose, world.home):
        ax.plot(*record.start_pose[:2], "^", color="tab:cyan", ms=8, zorder=5)
        _arrow(ax, record.start_pose, "tab:cyan")
        handles.append(Line2D([], [], color="tab:cyan", marker="^", ls="", label="start"))
    return handles


def _draw_tracks(ax: plt.Axes, record: MissionRecord) -> tuple[list, list, list]:
    """The true, odometry and estimated tracks and the numbered state changes; the legend's
    handles for them and the tracks' extremes in x and in y."""
    handles: list = []
    xs: list = []
    ys: list = []
    t = np.array([p.t_s for p in record.track])
    for attr, label, colour, style in _TRACKS:
        if getattr(record.track[0], attr) is None:  # no truth on a real robot
            continue
        poses = np.array([getattr(p, attr) for p in record.track])
        ax.plot(poses[:, 0], poses[:, 1], color=colour, ls=style, lw=1.3, zorder=6)
        ax.plot(poses[-1, 0], poses[-1, 1], "o", color=colour, ms=4, zorder=6)
        handles.append(Line2D([], [], color=colour, ls=style, label=label))
        xs += [poses[:, 0].min(), poses[:, 0].max()]
        ys += [poses[:, 1].min(), poses[:, 1].max()]
    # the state changes along the true track, or the estimate's without one
    along = "est" if record.track[0].true is None else "true"
    true = np.array([getattr(p, along) for p in record.track])
    _arrow(ax, true[-1], "black", 0.2)
    changes = _changes(record)
    for number, (when, state) in enumerate(changes, 1):
        x, y = np.interp(when, t, true[:, 0]), np.interp(when, t, true[:, 1])
        ax.plot(x, y, "o", mfc=_state_colour(state), mec="black", ms=6, zorder=7)
        # alternate above and below: changes often come at one place (turning in place)
        ax.annotate(
            str(number),
            (x, y),
            xytext=(0, 6 if number % 2 else -6),
            textcoords="offset points",
            ha="center",
            va="bottom" if number % 2 else "top",
            fontsize=6,
            zorder=8,
        )
    if changes:
        handles.append(
            Line2D(
                [],
                [],
                marker="o",
                mfc="white",
                mec="black",
                ls="",
                label="state change (numbered as in timeline.png)",
            )
        )
    return handles, xs, ys


def _trajectory_title(record: MissionRecord) -> str:
    outcome = "delivered" if record.success else f"failed: {record.reason}"
    lines = [
        f"Mail for {record.recipient}: {outcome} "
        f"(door {record.door_id or '-'}, expected {record.expected_door or '-'})",
        f"{record.time_s:.1f} s simulated, {record.distance_m:.2f} m driven",
    ]
    if record.centring_error is not None:
        h, o = record.centring_error
        lines.append(
            f"after centring |heading| {math.degrees(h):.2f} deg, |offset| {100 * o:.1f} cm"
        )
    if record.final_pose_error is not None:
        dx, dy, dyaw = record.final_pose_error
        lines[-1] += (
            f"; final estimate error {math.hypot(dx, dy) * 100:.1f} cm, "
            f"{math.degrees(dyaw):.1f} deg"
        )
    return "\n".join(lines)


# --- timeline -------------------------------------------------------------------------------


def _plot_timeline(record: MissionRecord) -> plt.Figure:
    segments = _segments(record)
    rows = _state_rows([s for s, _, _ in segments])
    fig, ax = plt.subplots(figsize=(10, max(3.2, 0.42 * len(rows) + 2.4)))
    if not segments:
        ax.text(
            0.5,
            0.5,
            "no transitions or track recorded",
            ha="center",
            va="center",
            transform=ax.transAxes,
        )
        ax.set_yticks([])
    else:
        span = max(segments[-1][2], 1e-6)
        for state, start, end in segments:
            width = max(end - start, 0.004 * span)  # a state left at once still shows
            ax.broken_barh(
                [(start, width)],
                (rows[state] - 0.35, 0.7),
                color=_state_colour(state),
                ec="black",
                lw=0.4,
            )
        steps_t = [s for _, s, _ in segments] + [segments[-1][2]]
        steps_y = [rows[s] for s, _, _ in segments] + [rows[segments[-1][0]]]
        ax.plot(steps_t, steps_y, drawstyle="steps-post", color="gray", lw=0.8)
        # each event is written in the gap above the bar of the state it led to, numbered as
        # the state changes on trajectory.png
        for number, (when, state, event) in enumerate(_events(record), 1):
            ax.axvline(when, color="gray", ls=":", lw=0.6, zorder=0)
            ax.text(
                when,
                rows[state] + 0.36,
                f"{number} {event}",
                fontsize=6,
                ha="left",
                va="bottom",
                zorder=5,
                bbox={"fc": "white", "ec": "none", "alpha": 0.7, "pad": 0.5},
            )
        reading = rows.get(State.READING)
        for r in record.readings:
            y = (reading if reading is not None else 0) - 0.36
            ax.plot(r.t_s, y, "^", color="black", ms=4, zorder=5)
            ax.annotate(
                f"{r.door_id}: {r.status}",
                (r.t_s, y),
                xytext=(3, -1),
                textcoords="offset points",
                fontsize=6,
                va="top",
                zorder=5,
            )
        ax.set_yticks(list(rows.values()), [s.name for s in rows])
        ax.set_ylim(-0.6, len(rows) - 0.4)
        ax.set_xlim(0, span * 1.02)
    ax.set_xlabel("simulated time (s)")
    ax.grid(axis="x", alpha=0.3)
    outcome = "delivered" if record.success else f"failed: {record.reason}"
    ax.set_title(f"Mission states for {record.recipient} ({outcome})", fontsize=9)
    return fig


# --- key frames -----------------------------------------------------------------------------


@functools.cache
def _font(size: int) -> ImageFont.FreeTypeFont:
    path = font_manager.findfont(font_manager.FontProperties(family="DejaVu Sans"))
    return ImageFont.truetype(path, size)


def annotate_keyframe(frame: KeyFrame) -> np.ndarray:
    """A key frame's image (BGR uint8, (H, W, 3)) with the segments drawn in green, the plate
    corners as a red polygon, and the caption and text written top-left in DejaVu Sans.

    A grey image becomes BGR. An image narrower than 320 px is first enlarged by a whole
    factor (nearest neighbour), the segments and corners with it, so the text fits.
    """
    image = frame.image
    if image.ndim == 2:
        image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    scale = max(1, math.ceil(_MIN_KEYFRAME_WIDTH_PX / image.shape[1]))
    if scale > 1:
        image = cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
    image = np.ascontiguousarray(image).copy()
    thick = max(1, round(image.shape[1] / 320))
    for x1, y1, x2, y2 in frame.segments:
        p1 = (round(x1 * scale), round(y1 * scale))
        p2 = (round(x2 * scale), round(y2 * scale))
        cv2.line(image, p1, p2, (0, 200, 0), thick, cv2.LINE_AA)
    if frame.plate_corners is not None:
        pts = np.round(np.array(frame.plate_corners) * scale).astype(np.int32)
        cv2.polylines(image, [pts.reshape(-1, 1, 2)], True, (0, 0, 255), thick + 1, cv2.LINE_AA)
    lines = [line for line in (frame.caption, frame.text) if line]
    if not lines:
        return image
    size = max(11, image.shape[1] // 40)
    font = _font(size)
    pil = Image.fromarray(image[:, :, ::-1])
    draw = ImageDraw.Draw(pil)
    x, y = size // 2, size // 2
    for line in lines:
        left, top, right, bottom = draw.textbbox((x, y), line, font=font)
        draw.rectangle([left - 3, top - 3, right + 3, bottom + 3], fill=(0, 0, 0))
        draw.text((x, y), line, fill=(255, 255, 255), font=font)
        y = bottom + size // 2
    return np.ascontiguousarray(np.array(pil)[:, :, ::-1])


# --- public ---------------------------------------------------------------------------------


def write_run(
    record: MissionRecord,
    world: World,
    out: Path,
    *,
    command: str = COMMAND,
    extra: dict | None = None,
    files: dict[str, bytes | Path] | None = None,
) -> dict[str, Path]:
    """Write one delivery (or trip) to the folder ``out``, whole or not at all
    (:class:`~navigation.io.NewRunFolder`: an earlier run of ``command`` there is replaced).

    Args:
        record: the delivery.
        world: the map it ran in (walls, doors, plates, home).
        out: the run folder.
        command: the command writing it (a folder of another command's is refused).
        extra: more keys for summary.json (the daemon's trip: its jobs, its timing).
        files: more files, by relative name: bytes written as they are (an announcement's
            WAV), or a finished file moved in (the run's recording, ``run.mcap``).

    Returns:
        The paths written, where they are once the folder is in place: "summary",
        "trajectory", "timeline", one per key frame under its relative file name
        ("keyframes/00_centring.png"), and one per extra file under its name.

    Raises:
        DatasetWriteError: ``out`` cannot take the run (a file, a folder mailbot did not write,
            a run of another command), or a folder or file cannot be written.
    """
    new = NewRunFolder(out, command)
    with new as folder:
        summary = {**record.to_json(), **(extra or {})}
        paths = {"summary": folder.json("summary.json", summary)}
        paths["trajectory"] = folder.figure(
            "trajectory.png", _plot_trajectory(record, world), bbox_inches="tight"
        )
        paths["timeline"] = folder.figure(
            "timeline.png", _plot_timeline(record), bbox_inches="tight"
        )
        for i, frame in enumerate(record.keyframes):
            name = frame.file_name(i)
            paths[name] = folder.image(name, annotate_keyframe(frame))
        for name, data in (files or {}).items():
            paths[name] = (
                folder.move(name, data) if isinstance(data, Path) else folder.data(name, data)
            )
    return {key: new.final(path) for key, path in paths.items()}
