"""The camera's lateral offset from the corridor's centre line, from its four long corners.

A line along the corridor at (y, z) in the corridor frame is seen at the angle atan2(z, y) about
the corridor axis, whatever its distance; the four corners where floor and ceiling meet the
walls give four such angles for each offset. :func:`estimate_offset` searches a grid of offsets
for the one the lines (and the door edges' feet) support, fits it by least squares with a
rotation about the axis, and says when rival offsets fit about as well. The method is described
in ``docs/positioning.md``.
"""

import math
from dataclasses import dataclass

import numpy as np

from vision.positioning.lines import Segment
from vision.positioning.planes import PlaneLines
from vision.positioning.vanishing import ALONG, FrameFit

__all__ = ["CORNERS", "Corner", "OffsetFit", "estimate_offset"]

CORNERS = ("floor-left", "floor-right", "ceiling-left", "ceiling-right")
_WEIGHT = np.array([1.0, 1.0, 0.5, 0.5])  # floor counts twice the ceiling
_GRID_M = 0.02
_SEARCH_RAD = math.radians(0.5)
_CORNER_RAD = math.radians(0.8)
_FULL_PX = 60.0
_FOOT_PX = 30.0  # a vertical edge's foot: half a corner line
_BESIDE_M = 0.15  # a line on the floor this close to a wall counts against its floor corner,
_BESIDE_SHARE = 1 / 3  # with this share of its evidence: a preference, not a proof
_RIVAL_M = 0.04  # offsets closer than this to the best are the same answer
_TIE = 0.8  # a separate peak scoring this share of the best: the lines cannot tell


@dataclass(frozen=True)
class Corner:
    """A long corner of the corridor that was found.

    Attributes:
        name: "floor-left", "floor-right", "ceiling-left" or "ceiling-right".
        y_m, z_m: where the fitted offset puts it in the corridor frame (relative to the
            camera, left and up positive).
        segment: the image line taken for it (distorted px).
    """

    name: str
    y_m: float
    z_m: float
    segment: Segment


@dataclass(frozen=True)
class OffsetFit:
    """The result of :func:`estimate_offset`.

    Attributes:
        offset_m: the camera's offset from the centre line, m, left positive; None when none.
        sd_m: its standard deviation, m; None with it.
        corners: the corners the fit rests on.
        problem: why there is no offset, in words; None with one.
    """

    offset_m: float | None
    sd_m: float | None
    corners: tuple[Corner, ...]
    problem: str | None


def _wrap(a):
    """Angles wrapped into [-pi, pi): ``(a + pi) % (2 pi) - pi``, so pi itself becomes -pi.

    ``navigation.geometry.wrap_angle`` wraps into (-pi, pi] instead; vision may not import
    navigation, so this one stays, with its own convention (the offset's results depend on it
    only for differences of exactly pi).

    Args:
        a: a float or a float64 array of angles, rad.

    Returns:
        The same shape, each angle in [-pi, pi).
    """
    return (a + math.pi) % (2 * math.pi) - math.pi


def _corner_angles(W: float, H: float, h: float, o) -> np.ndarray:
    """(len(o), 4) angles about the corridor axis of the four corners for offsets o."""
    o = np.atleast_1d(np.asarray(o, dtype=np.float64))[:, None]
    y = np.array([W / 2, -W / 2, W / 2, -W / 2]) - o
    z = np.array([-h, -h, H - h, H - h])
    return np.arctan2(z, y)


def along_angles(lines: PlaneLines, M: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """The angles about the corridor axis of lines along the corridor.

    A line along the corridor at (y, z) in the corridor frame C is seen at atan2(z, y), whatever
    its distance; the sign of its plane's normal is settled by the side its midpoint lies on.

    Args:
        lines: the image's lines.
        M: (3, 3) the corridor's frame R_cam_C.
        idx: (L,) indices of the lines along the corridor.

    Returns:
        (L,) float64 angles, rad, in (-pi, pi]; negative below the horizon.
    """
    nC = lines.normal[idx] @ M
    mC = lines.mid[idx] @ M
    yz = np.stack([nC[:, 2], -nC[:, 1]], axis=1)  # the line's (y, z) up to sign
    yz *= np.sign((yz * mC[:, 1:]).sum(axis=1))[:, None]  # the side its midpoint is on
    return np.arctan2(yz[:, 1], yz[:, 0])


def _ties(score: np.ndarray, best: int) -> np.ndarray:
    """Grid indices of the search's other peaks, more than 2 _RIVAL_M from the best, that score
    at least _TIE times as much."""
    high = np.nonzero(score >= _TIE * score[best])[0]
    high = high[np.abs(high - best) * _GRID_M > 2 * _RIVAL_M]
    if not len(high) or not score[best] > 0:
        return high[:0]
    padded = np.concatenate([[-np.inf], score, [-np.inf]])
    return high[(score[high] >= padded[high]) & (score[high] > padded[high + 2])]


def _fit(W, H, h, ks, a_meas, sg, o, sd_rot):
    """Step 3 for the corners ks: Gauss-Newton on (offset, rotation about the axis).

    Args:
        W, H, h: the corridor's width and height and the camera's height, m.
        ks: (K,) the corners (indices into CORNERS); a_meas, sg: (K,) their lines' angles and
            standard deviations, rad.
        o: the offset to start from, m.
        sd_rot: the prior standard deviation of the rotation about the axis, rad.

    Returns:
        (offset m, its standard deviation m, chi^2, (K,) residuals over their standard
        deviations).
    """
    z = np.array([-h, -h, H - h, H - h])[ks]
    side = np.array([W / 2, -W / 2, W / 2, -W / 2])[ks]
    wt = 1.0 / (sg * sg)
    prior = 1.0 / sd_rot**2
    delta, det, a22 = 0.0, 0.0, 0.0
    for _ in range(8):
        y = side - o
        res = _wrap(a_meas - np.arctan2(z, y) - delta)
        g = z / (y * y + z * z)  # d alpha / d o
        # the 2 x 2 normal equations in (o, delta), the prior on delta included
        a11, a12 = float((wt * g * g).sum()), float((wt * g).sum())
        a22 = float(wt.sum()) + prior
        b1, b2 = float((wt * g * res).sum()), float((wt * res).sum()) - delta * prior
        det = a11 * a22 - a12 * a12
        if det <= 0:
            break
        step = (a22 * b1 - a12 * b2) / det
        o, delta = o + step, delta + (a11 * b2 - a12 * b1) / det
        if abs(step) < 1e-7:
            break
    res = _wrap(a_meas - np.arctan2(z, side - o) - delta)
    chi2 = float((wt * res * res).sum()) + delta**2 * prior
    sd = math.sqrt(a22 / det) if det > 0 else math.inf
    dof = len(ks) - 1  # len(ks) + 1 residuals, 2 unknowns
    if dof > 0 and chi2 > dof:
        sd *= math.sqrt(chi2 / dof)
    return o, sd, chi2, res / sg


def _foot_evidence(feet, M: np.ndarray, floor: np.ndarray, sd_rad: float) -> np.ndarray:
    """(G, 2): for each offset, the kernel of the best foot for the left and the right floor
    corner, whose angles for the offsets are ``floor`` (G, 2). A foot below the horizon, its
    ray r in C, is seen at the angle atan2(r_z, r_y) about the corridor axis; the kernel is
    widened by how far that angle moves for a foot sd_rad off along its edge."""
    at, sd = [], []
    # a handful of feet: plain numbers beat array calls
    for rx, ry, rz in (np.asarray(feet, dtype=np.float64).reshape(-1, 3) @ M).tolist():
        if rz >= 0:
            continue  # above the horizon: not on the floor
        s2 = ry * ry + rz * rz
        # the ray turned sd_rad up its edge turns the angle by sd_rad |ry| (s2 + rx^2) / (rho s2)
        moved = sd_rad * abs(ry) * (s2 + rx * rx) / (math.hypot(rx, ry) * s2)
        at.append(math.atan2(rz, ry))
        sd.append(math.hypot(_SEARCH_RAD, moved))
    if not at:
        return np.zeros(floor.shape)
    d = (np.array(at) - floor[:, :, None]) / np.array(sd)  # (G, 2, K), all in (-pi, 0)
    return np.exp(-0.5 * d * d).max(axis=2)


def _beside(alpha: np.ndarray, w: np.ndarray, W: float, h: float, grid, kernel) -> np.ndarray:
    """(G, 2): for each offset, the longest line (up to 60 px) on the floor beside the left
    and the right wall, less than _BESIDE_M from it, that is not at the floor corner.

    alpha, w: the lines below the horizon; kernel: (G, 2, L) their kernel weights for the
    floor corners."""
    y = -h / np.tan(alpha)  # where each line lies, on the floor
    walls = np.array([W / 2, -W / 2]) - grid[:, None]  # (G, 2)
    gap = (walls[:, :, None] - y) * np.array([1.0, -1.0])[:, None]  # into the floor
    near = (gap > 0) & (gap < _BESIDE_M)
    return (near * (1.0 - kernel) * w).max(axis=2)


def estimate_offset(
    lines: PlaneLines,
    fit: FrameFit,
    width_m: float,
    height_m: float,
    camera_height_m: float,
    feet: np.ndarray | None = None,
    foot_sd_rad: float = 0.005,
) -> OffsetFit:
    """The camera's offset from the centre line (the method in ``docs/positioning.md``).

    Args:
        lines: the image's lines.
        fit: their Manhattan frame (lines along the corridor are family ALONG).
        width_m, height_m: the corridor's width W and height H.
        camera_height_m: the camera's height h above the floor.
        feet: (K, 3) rays (camera frame) through the lower ends of the vertical edges that end
            inside the image, or None.
        foot_sd_rad: how far a foot may be off along its edge, as an angle from the camera
            (rad): a few pixels over the focal length.

    Returns:
        The offset (m, left positive) and its standard deviation with the corners it rests on,
        or no offset and the problem in words (no lines along the corridor, rival offsets
        that fit about as well, no corner found, a fit outside the corridor).
    """
    W, H, h = width_m, height_m, camera_height_m
    idx = np.nonzero(fit.family == ALONG)[0]
    if len(idx) == 0:
        return OffsetFit(None, None, (), "no lines along the corridor: no offset")
    if not 0 < h < H:
        return OffsetFit(None, None, (), f"camera height {h} m is not inside the corridor")
    alpha = along_angles(lines, fit.M, idx)
    w = lines.length[idx]
    grid = np.arange(-W / 2 + 0.05, W / 2 - 0.05 + 1e-9, _GRID_M)
    score = _search(alpha, w, grid, (W, H, h), fit.M, feet, foot_sd_rad)
    best_g = int(np.argmax(score))
    o = float(grid[best_g])
    ties = _ties(score, best_g)
    if len(ties):
        others = ", ".join(f"{grid[t]:+.2f}" for t in ties)
        return OffsetFit(
            None,
            None,
            (),
            f"lines parallel to the corridor's corners fit offsets {o:+.2f} m and {others} m "
            "about as well: cannot tell which are its corners, no offset",
        )
    picked = _corner_lines(lines, fit, idx, alpha, _corner_angles(W, H, h, o)[0])
    if not picked:
        return OffsetFit(None, None, (), "no floor or ceiling corner of the corridor: no offset")
    which = np.array([p[0] for p in picked])
    measured = np.array([p[2] for p in picked])
    sd = np.array([p[3] for p in picked])
    sd_rot = max(math.sqrt(fit.cov[0, 0]) if fit.cov is not None else 0.01, 3e-4)
    o, sd_o, keep = _robust_fit((W, H, h), which, measured, sd, o, sd_rot)
    if not abs(o) < W / 2:
        return OffsetFit(None, None, (), f"the offset fit left the corridor ({o:.2f} m)")
    lead = 0.5 if _WEIGHT[which[keep]].sum() <= 1.0 else 0.8  # one floor corner's worth, or more
    rivals = (np.abs(grid - grid[best_g]) > _RIVAL_M) & (score > lead * score[best_g])
    if rivals.any():
        sd_o = max(sd_o, float(np.abs(grid[rivals] - o).max()) / 2)
    y = np.array([W / 2, -W / 2, W / 2, -W / 2]) - o
    z = np.array([-h, -h, H - h, H - h])
    corners = []
    for i in keep:
        k, line = picked[i][0], picked[i][1]
        segment = Segment(*map(float, lines.image[line]))
        corners.append(Corner(CORNERS[k], float(y[k]), float(z[k]), segment))
    return OffsetFit(float(o), float(sd_o), tuple(corners), None)


def _search(
    alpha: np.ndarray,
    w: np.ndarray,
    grid: np.ndarray,
    corridor: tuple[float, float, float],
    M: np.ndarray,
    feet: np.ndarray | None,
    foot_sd_rad: float,
) -> np.ndarray:
    """Step 1: the evidence for each offset of the grid.

    Args:
        alpha: (L,) the angles about the corridor axis of the lines along the corridor, rad.
        w: (L,) their lengths, px.
        grid: (G,) the offsets looked at, m.
        corridor: (W, H, h), the corridor's width and height and the camera's height, m.
        M: (3, 3) the corridor's frame R_cam_C.
        feet: (K, 3) rays through the door edges' feet (camera frame), or None.
        foot_sd_rad: how far a foot may be off along its edge, rad.

    Returns:
        (G,) float64 scores.
    """
    W, H, h = corridor
    predicted = _corner_angles(W, H, h, grid)  # (G, 4)
    score = np.zeros(len(grid))
    # a line below the horizon can only be a floor corner, one above it a ceiling corner
    for floor, ks in ((True, slice(0, 2)), (False, slice(2, 4))):
        on = (alpha < 0) == floor
        a, wk = alpha[on], np.minimum(w[on], _FULL_PX)
        if not len(a):
            continue
        # (G, 2, L); lines and corners on one side of the horizon: no wrapping
        d = (a - predicted[:, ks, None]) * (1.0 / _SEARCH_RAD)
        kernel = np.exp(-0.5 * d * d)
        score += (kernel * wk).max(axis=2) @ _WEIGHT[ks]
        if floor:
            score -= _BESIDE_SHARE * _beside(a, wk, W, h, grid, kernel) @ _WEIGHT[ks]
    if feet is not None and len(feet):
        foot = _foot_evidence(feet, M, predicted[:, :2], foot_sd_rad)
        score += _FOOT_PX * (foot @ _WEIGHT[:2])
    return score


def _corner_lines(
    lines: PlaneLines, fit: FrameFit, idx: np.ndarray, alpha: np.ndarray, corner_rad: np.ndarray
) -> list[tuple[int, int, float, float]]:
    """Step 2: each corner's line, the longest within _CORNER_RAD of where the corner should be.

    Args:
        lines: the image's lines.
        fit: their frame (its scale widens the lines' standard deviations).
        idx: (L,) indices of the lines along the corridor; alpha: (L,) their angles, rad.
        corner_rad: (4,) the corners' angles at the search's offset, rad.

    Returns:
        (corner, line index, its angle (rad), its standard deviation (rad)) per corner found.
    """
    w = lines.length[idx]
    near_corner = np.abs(_wrap(alpha[None, :] - corner_rad[:, None]))
    picked = []
    for k in range(len(CORNERS)):
        near = np.nonzero(near_corner[k] < _CORNER_RAD)[0]
        if len(near):
            best = near[np.argmax(w[near])]
            # a line's angle about the corridor axis is about as good as its direction
            sd = math.sqrt(float(lines.var[idx[best]])) * max(fit.scale, 1.0)
            picked.append((k, int(idx[best]), float(alpha[best]), sd))
    return picked


def _robust_fit(
    corridor: tuple[float, float, float],
    which: np.ndarray,
    measured: np.ndarray,
    sd: np.ndarray,
    o: float,
    sd_rot: float,
) -> tuple[float, float, np.ndarray]:
    """Step 3: the least-squares offset, dropping corners that disagree beyond 3 standard
    deviations, the least trusted first (ceiling before floor, then the furthest off).

    Args:
        corridor: (W, H, h), m.
        which: (K,) the corners found (indices into CORNERS); measured, sd: (K,) their lines'
            angles and standard deviations, rad.
        o: the search's offset, m, where the fit starts.
        sd_rot: the standard deviation of the frame's rotation about the corridor axis, rad.

    Returns:
        (offset m, its standard deviation m, the indices into ``which`` of the corners kept).
    """
    W, H, h = corridor
    keep = np.arange(len(which))
    while True:
        o, sd_o, chi2, res = _fit(W, H, h, which[keep], measured[keep], sd[keep], o, sd_rot)
        if len(keep) < 2 or chi2 <= 9.0 * (len(keep) - 1):
            break
        trust = _WEIGHT[which[keep]] - 1e-3 * np.abs(res)  # ceiling first, then the furthest off
        keep = np.delete(keep, int(np.argmin(trust)))
    return o, sd_o, keep
