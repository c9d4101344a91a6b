"""Labelled corridor images from the simulated camera: corridor, doorplates and positioning.

Each data set is a folder of PNGs and ``labels.jsonl``, one JSON object per image, in the form
that offline evaluation reads (``mailbot eval ...``) and that a person can write for real photos:
``{"image": "f.png", "text": "...", "corners": [[x, y] x 4], "roll_deg": .., "heading_deg": ..,
"offset_m": ..}``, every field but ``image`` optional, plus the full ground truth under
``"truth"``. The same seed gives the same data, byte for byte.

* ``corridor``: poses anywhere along the corridor; every door edge and plate in the truth.
* ``doorplates``: the robot 0.8-2.0 m from an office door's plate, seeing it up to 30 degrees
  off its normal, looking at it, light varied; ``text`` and ``corners`` of that door's plate
  (corners only when the whole plate is in view: closer than about 1.2 m a level camera at
  1.2 m cuts its top off), and about one frame in five with glare on the plate
  (``"glare": true``); and one view in ten more without a plate (``doorplates_none_*``: the
  exit door, or a bare stretch of wall), labelled with neither text nor corners, so that
  whatever is found there is a false detection.
* ``positioning``: near the home pose, heading within +-15 degrees, lateral offset within
  +-0.4 m, the camera rolled and pitched by up to 4 degrees on its mount.

Headings and offsets are the camera's: heading = robot yaw + mount yaw (degrees, CCW
positive, 0 along the corridor), offset = the camera's y in the map (metres, left positive).
"""

import math
from collections.abc import Callable, Iterable
from dataclasses import asdict
from pathlib import Path

import numpy as np

from navigation.errors import UsageError
from navigation.sim.datasets.writer import DatasetSummary, DatasetWriter
from navigation.sim.render import Frame, Renderer, RenderOptions
from navigation.world import World, default_world
from vision.mount import CameraMount

__all__ = ["RENDER_KINDS", "write_render_dataset"]

RENDER_KINDS = ("corridor", "doorplates", "positioning")


def _options(
    rng: np.random.Generator, glare: tuple[str, ...] = (), moving: bool = True
) -> RenderOptions:
    """Varied exposure and noise; motion blur in one frame of four while moving (the robot
    stands still to read a plate)."""
    blur = float(rng.choice([0.0, 0.0, 0.0, rng.uniform(3, 9)]))
    return RenderOptions(
        noise_sigma=float(rng.uniform(1.5, 4.0)),
        gain=float(rng.uniform(0.6, 1.4)),
        glare=glare,
        motion_blur_px=blur if moving else 0.0,
        motion_blur_deg=float(rng.uniform(-10, 10)),
    )


def _view_of_plate(world: World, door, distance_m: float, angle_rad: float):
    """A robot pose ``distance_m`` (horizontally) from a plate, ``angle_rad`` off its normal,
    looking at it; kept 0.25 m inside the corridor."""
    c = world.plate_corners(door).mean(axis=0)
    normal = {"left": (0.0, -1.0), "right": (0.0, 1.0), "end": (-1.0, 0.0)}[door.wall]
    ca, sa = math.cos(angle_rad), math.sin(angle_rad)
    n = (normal[0] * ca - normal[1] * sa, normal[0] * sa + normal[1] * ca)
    x, y = c[0] + distance_m * n[0], c[1] + distance_m * n[1]
    margin = 0.25
    x = min(max(x, margin), world.length_m - margin)
    y = min(max(y, -world.width_m / 2 + margin), world.width_m / 2 - margin)
    return x, y, math.atan2(c[1] - y, c[0] - x)


def _sample(kind: str, world: World, rng: np.random.Generator):
    mount = CameraMount()
    extra: dict = {}
    if kind == "corridor":
        pose = (
            float(rng.uniform(0.4, world.length_m - 1.0)),
            float(rng.uniform(-0.5, 0.5) * world.width_m / 2.5),
            float(math.radians(rng.uniform(-25, 25))),
        )
        return pose, mount, _options(rng), extra
    if kind == "doorplates":
        doors = [d for d in world.doors if d.plate is not None]
        door = doors[int(rng.integers(len(doors)))]
        pose = _view_of_plate(
            world, door, float(rng.uniform(0.8, 2.0)), math.radians(rng.uniform(-30, 30))
        )
        x, y, yaw = pose
        yaw += math.radians(rng.uniform(-3, 3))
        glare = (door.id,) if rng.random() < 0.2 else ()
        extra["door"] = door.id
        return (x, y, yaw), mount, _options(rng, glare, moving=False), extra
    # positioning
    hx, _, hyaw = world.home
    pose = (
        hx + float(rng.uniform(-0.2, 0.4)),
        float(rng.uniform(-0.4, 0.4)),
        hyaw + math.radians(rng.uniform(-15, 15)),
    )
    mount = CameraMount(
        roll_rad=math.radians(rng.uniform(-4, 4)), pitch_rad=math.radians(rng.uniform(-4, 4))
    )
    return pose, mount, _options(rng), extra


_NEGATIVE_EVERY = 10  # doorplates sets: one view without a plate per ten with one


def _sample_negative(world: World, rng: np.random.Generator):
    """A view with no plate: facing the exit door (a door, a handle, no plate), or a bare
    stretch of side wall, 0.8-1.5 m away, light varied."""
    d = float(rng.uniform(0.8, 1.5))
    exits = [door for door in world.doors if door.plate is None and door.wall == "end"]
    if exits and rng.random() < 0.5:
        door = exits[int(rng.integers(len(exits)))]
        pose = (world.length_m - d, door.center_m + float(rng.uniform(-0.2, 0.2)), 0.0)
    else:
        wall = "left" if rng.random() < 0.5 else "right"
        # where the camera (+-25 deg, and a margin) sees no door of that wall
        reach = d * math.tan(math.radians(30)) + 0.1
        xs = [
            x
            for x in np.arange(0.5, world.length_m - 0.5, 0.05)
            if all(
                abs(x - door.center_m) > reach + door.width_m / 2 + door.frame_m
                for door in world.doors
                if door.wall == wall
            )
        ]
        x = float(rng.choice(xs)) if xs else world.length_m / 2
        y = world.wall_y(wall)
        pose = (x, y - math.copysign(d, y), math.copysign(math.pi / 2, y))
    x, y, yaw = pose
    return (x, y, yaw + math.radians(rng.uniform(-5, 5))), _options(rng, moving=False)


def _negative_label(name: str, frame: Frame) -> dict:
    """No plate in view: no text, no corners (a plate partly in view after all: visible
    false, so that it counts for neither)."""
    rec: dict = {"image": name, "door": None}
    if any(p.visible or p.cut_off for p in frame.truth.plates):
        rec["visible"] = False
    rec["truth"] = _truth_json(frame)
    return rec


def _truth_json(frame: Frame) -> dict:
    t = frame.truth
    return {
        "pose": {"x_m": t.pose[0], "y_m": t.pose[1], "yaw_deg": math.degrees(t.pose[2])},
        "mount": asdict(t.mount),
        "door_edges": [asdict(e) for e in t.door_edges],
        "plates": [asdict(p) for p in t.plates],
    }


def _label(kind: str, name: str, frame: Frame, extra: dict, options: RenderOptions) -> dict:
    t = frame.truth
    m = t.mount
    rec: dict = {"image": name}
    rec["heading_deg"] = math.degrees(t.pose[2] + m.yaw_rad)
    rec["offset_m"] = float(t.pose[1] + m.x_m * math.sin(t.pose[2]) + m.y_m * math.cos(t.pose[2]))
    rec["roll_deg"] = math.degrees(m.roll_rad)
    rec["pitch_deg"] = math.degrees(m.pitch_rad)
    if kind == "doorplates":
        plate = next(p for p in t.plates if p.door_id == extra["door"])
        rec["door"] = plate.door_id
        rec["text"] = plate.text
        rec["glare"] = plate.glare
        rec["visible"] = plate.visible
        if plate.visible:
            rec["corners"] = [list(c) for c in plate.corners_px]
    rec["motion_blur_px"] = options.motion_blur_px
    rec["truth"] = _truth_json(frame)
    return rec


def write_render_dataset(
    kind: str,
    out_dir: Path,
    frames: int,
    seed: int,
    *,
    world: World | None = None,
    progress: Callable[[Iterable, int], Iterable] | None = None,
) -> DatasetSummary:
    """Render ``frames`` labelled images of one kind into ``out_dir`` (and, for doorplates, one
    view without a plate per ten more).

    Args:
        kind: one of :data:`RENDER_KINDS`.
        out_dir: the folder; an earlier data set there is replaced once this one is complete.
        frames: images, >= 1.
        seed: >= 0; the same seed gives the same bytes.
        world: the corridor (default: the thesis corridor).
        progress: wraps the images' iterable, given their count (a progress bar).

    Returns:
        The folder, its labels and the number of images under the kind's name.

    Raises:
        UsageError: an unknown kind, frames < 1, a negative seed.
        DatasetWriteError: the folder or a file cannot be written.
    """
    if kind not in RENDER_KINDS:
        raise UsageError(f"kind {kind!r}: use one of {', '.join(RENDER_KINDS)}")
    writer = DatasetWriter(out_dir, kind, frames, seed, progress=progress)
    world = world or default_world()
    renderer = Renderer(world, seed=seed)
    streams = [np.random.default_rng(s) for s in writer.seeds()]
    with writer as w:
        for i in w.progress(range(frames)):
            rng = streams[i]
            pose, mount, options, extra = _sample(kind, world, rng)
            frame = renderer.render(pose, rng, options, mount)
            name = f"{kind}_{i:04d}.png"
            w.add(name, frame.image, _label(kind, name, frame, extra, options))
        if kind == "doorplates":  # views without a plate, from streams of their own
            for i, ss in enumerate(w.seeds(frames // _NEGATIVE_EVERY, 1)):
                rng = np.random.default_rng(ss)
                pose, options = _sample_negative(world, rng)
                frame = renderer.render(pose, rng, options)
                name = f"{kind}_none_{i:04d}.png"
                w.add(name, frame.image, _negative_label(name, frame))
    return w.summary
