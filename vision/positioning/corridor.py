"""Where the camera stands in the corridor: door edges, the thesis's verdict, metric estimates.

:func:`corridor_view` is the pipeline of the thesis's geometric positioning (section 3.5,
Table 5.3) on one frame: Canny and Hough, the lines as planes through the camera, the
corridor's Manhattan frame (roll, pitch, heading with standard deviations), the lateral offset
from the floor-wall corners, and the door edges and doors. It works on points only; the frame
is never undistorted. The method, its frames and signs and the verdict's rules are described in
``docs/positioning.md``.
"""

import math
from dataclasses import dataclass, field

import numpy as np

from vision.camera import THESIS_CAMERA, CameraModel
from vision.errors import ImageError
from vision.mount import CameraMount
from vision.positioning.doors import door_candidates, door_edges, edge_places
from vision.positioning.lines import Segment, canny, hough_segments_array, to_grey
from vision.positioning.offset import estimate_offset
from vision.positioning.params import CorridorGeometry, PositioningParams, Tolerances
from vision.positioning.planes import PlaneLines, grow, near_edges, plane_lines
from vision.positioning.vanishing import (
    ACROSS,
    ALONG,
    VERTICAL,
    FrameFit,
    corridor_direction,
    euler,
    euler_cov,
    fit_frame,
    frame_of,
    residual,
    vanishing_point,
    vertical_direction,
)
from vision.positioning.view import CorridorView, Estimate, Verdict, verdict_for

# The parameter and result types are defined in params and view; the names that navigation
# imports from this module stay importable here.
__all__ = [
    "CorridorGeometry",
    "CorridorView",
    "Estimate",
    "PositioningParams",
    "Tolerances",
    "Verdict",
    "corridor_view",
    "verdict_for",
]

_FOOT_SD_PX = 2.5  # how far the traced lower end of a door edge may be off its foot, px


@dataclass
class _View:
    """A CorridorView being put together."""

    high: float
    low: float
    segments: int
    edges: list = field(default_factory=list)
    doors: list = field(default_factory=list)
    roll: Estimate | None = None
    pitch: Estimate | None = None
    heading: Estimate | None = None
    offset: Estimate | None = None
    walls: tuple[float, float] | None = None
    vp: tuple[float, float] | None = None
    vp_image: tuple[float, float] | None = None
    corridor_lines: list = field(default_factory=list)
    corners: list = field(default_factory=list)
    found: list = field(default_factory=list)
    problems: list = field(default_factory=list)

    def result(self, tolerances: Tolerances) -> CorridorView:
        """The view put together.

        Args:
            tolerances: the verdict's.

        Returns:
            The :class:`CorridorView`; its verdict is unknown without a heading.
        """
        verdict = Verdict.UNKNOWN
        if self.heading is not None:
            verdict = verdict_for(self.heading.value, self.roll.value, self.pitch.value, tolerances)
        return CorridorView(
            edges=tuple(self.edges),
            doors=tuple(self.doors),
            verdict=verdict,
            edge_angles_deg=tuple(round(e.angle_deg, 2) for e in self.edges),
            roll_deg=self.roll,
            pitch_deg=self.pitch,
            heading_deg=self.heading,
            offset_m=self.offset,
            wall_distance_m=self.walls,
            vanishing_point_px=self.vp,
            vanishing_point_image_px=self.vp_image,
            corridor_lines=tuple(self.corridor_lines),
            corners=tuple(self.corners),
            found=tuple(self.found),
            problems=tuple(self.problems),
            canny_high=self.high,
            canny_low=self.low,
            segments=self.segments,
        )


def corridor_view(
    image: np.ndarray,
    camera: CameraModel = THESIS_CAMERA,
    mount: CameraMount = CameraMount(),
    corridor: CorridorGeometry = CorridorGeometry(),
    params: PositioningParams = PositioningParams(),
) -> CorridorView:
    """Door edges, the thesis's verdict, and roll, pitch, heading and offset with uncertainty.

    Args:
        image: uint8 grey (H, W) or BGR (H, W, 3), as the camera took it (distorted), of the
            camera model's size.
        camera: the camera's intrinsics and distortion.
        mount: the camera's mount; its height z_m is the camera height h.
        corridor: the corridor's width and height (from the map).
        params: the method's parameters.

    Returns:
        A :class:`CorridorView`; what could not be measured is None, with the reason in
        ``problems``.

    Raises:
        ImageError: an image that is not uint8 grey or BGR, or not the camera model's size.
        ParameterError: Canny or Hough parameters out of range.
    """
    grey = _grey_frame(image, camera)
    edges = canny(grey, params.sigma, params.canny_high, params.canny_low)
    segs = hough_segments_array(
        edges,
        params.hough_threshold,
        params.min_length_px,
        params.max_gap_px,
        theta_deg=params.theta_deg,
    )
    view = _View(edges.high, edges.low, len(segs))
    if len(segs) < 2:
        view.problems.append("fewer than two straight lines in the image")
        return view.result(params.tolerances)
    near = near_edges(edges.edges)
    lines = plane_lines(
        segs,
        edges.edges,
        camera,
        params.merge_px,
        params.merge_gap_px,
        params.vertical_deg,
        near=near,
    )
    fit = _orientation(view, lines, mount, params)
    if fit is not None:
        _offset_and_doors(view, lines, fit, edges.edges, near, camera, mount, corridor, params)
    return view.result(params.tolerances)


def _grey_frame(image: np.ndarray, camera: CameraModel) -> np.ndarray:
    """The frame as uint8 grey (H, W), checked against the camera model's size."""
    grey = to_grey(image)
    if grey.shape != (camera.height_px, camera.width_px):
        raise ImageError(
            f"image is {grey.shape[1]} x {grey.shape[0]} px, the camera model "
            f"{camera.width_px} x {camera.height_px}; use the camera model of this camera and "
            "resolution"
        )
    return grey


def _orientation(
    view: _View, lines: PlaneLines, mount: CameraMount, params: PositioningParams
) -> FrameFit | None:
    """Steps 3 and 4: the corridor's Manhattan frame and the camera's roll, pitch and heading.

    Records in ``view`` the families of lines found, the Euler angles with their standard
    deviations (when the fit has a covariance and lines along the corridor) and the problems.
    Without lines along or across the corridor there is no frame: the door edges are then the
    lines upright in the image, recorded in ``view``, and the result is None.

    Args:
        view: the view being put together.
        lines: the frame's lines.
        mount: the camera's mount, for the nominal vertical when too few lines are vertical.
        params: vertical_deg, inlier_deg and min_edge_px.

    Returns:
        The fitted frame, or None.
    """
    near_vertical = np.abs(lines.angle_deg - 90.0) < params.vertical_deg
    inlier = math.radians(params.inlier_deg)
    up = vertical_direction(lines, near_vertical, inlier)
    if up is None:
        view.problems.append("fewer than two vertical lines: roll and pitch from the others")
        up = mount.T_base_cam()[:3, :3].T @ np.array([0.0, 0.0, 1.0])  # nominal, camera frame
    forward = corridor_direction(lines, ~near_vertical, up)
    if forward is None:
        view.problems.append("no lines along or across the corridor")
        vertical = near_vertical & (np.abs(residual(lines, up)) < inlier)
        view.edges = door_edges(lines, vertical, None, params.min_edge_px)
        if vertical.sum() >= 2:
            view.found.append("vertical edges")
        return None
    first_guess = frame_of(forward, up)
    # which directions each line may take: a near-vertical one the vertical, others the rest
    allow = near_vertical[:, None] == np.array([False, False, True])
    fit = fit_frame(lines, first_guess, inlier, allow)
    count = np.bincount(fit.family + 1, minlength=4)[1:]  # along, across, vertical (-1: none)
    for name, k, least in (
        ("vertical edges", VERTICAL, 2),
        ("corridor lines", ALONG, 1),
        ("cross lines", ACROSS, 1),
    ):
        if count[k] >= least:
            view.found.append(name)
    if fit.cov is not None and count[ALONG]:
        value = np.degrees(euler(fit.M))
        sd = np.degrees(np.sqrt(np.maximum(np.diag(euler_cov(fit.M, fit.cov)), 0.0)))
        view.roll, view.pitch, view.heading = (
            Estimate(float(v), float(s)) for v, s in zip(value, sd, strict=True)
        )
    else:
        view.problems.append("too few lines for the corridor's orientation")
    return fit


def _offset_and_doors(
    view: _View,
    lines: PlaneLines,
    fit: FrameFit,
    edges: np.ndarray,
    near: np.ndarray,
    camera: CameraModel,
    mount: CameraMount,
    corridor: CorridorGeometry,
    params: PositioningParams,
) -> None:
    """Steps 5 and 6: the door edges, the lateral offset, the door candidates, the vanishing
    point and the lines along the corridor, recorded in ``view``.

    Args:
        view: the view being put together.
        lines: the frame's lines.
        fit: their Manhattan frame.
        edges: uint8 (H, W) Canny map; ``near``: the same dilated (:func:`near_edges`).
        camera, mount, corridor: the camera model, its mount (the camera height) and the
            corridor's width and height.
        params: min_edge_px.
    """
    vertical = fit.family == VERTICAL
    # growing the vertical lines changes nothing of the others, which the offset takes
    lines = grow(lines, np.nonzero(vertical)[0], edges, camera, near=near)
    view.edges = door_edges(lines, vertical, fit.M, params.min_edge_px)
    places, feet = edge_places(view.edges, fit.M, camera, near) if view.edges else ([], None)
    offset = estimate_offset(
        lines,
        fit,
        corridor.width_m,
        corridor.height_m,
        mount.z_m,
        feet,
        _FOOT_SD_PX / camera.fx,
    )
    walls = (corridor.width_m / 2, corridor.width_m / 2)
    if offset.offset_m is not None:
        view.offset = Estimate(offset.offset_m, offset.sd_m)
        walls = (corridor.width_m / 2 - offset.offset_m, corridor.width_m / 2 + offset.offset_m)
        view.walls = walls
    view.corners = list(offset.corners)
    view.found.extend(c.name for c in offset.corners)
    if offset.problem:
        view.problems.append(offset.problem)
    view.doors = door_candidates(view.edges, places, walls, corridor, mount.z_m)
    view.vp, view.vp_image = vanishing_point(fit.M[:, ALONG], camera)
    along = np.nonzero(fit.family == ALONG)[0]
    view.corridor_lines = [Segment(*map(float, lines.image[i])) for i in along]
