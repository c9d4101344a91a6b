"""The Manhattan frame of a corridor from its lines' vanishing points, and the camera's attitude.

A corridor's lines run along three orthogonal directions, the columns of the rotation
M = R_cam_C from the corridor frame C (x along the corridor, y left, z up) to the camera frame.
:func:`vertical_direction` and :func:`corridor_direction` give first estimates, :func:`fit_frame`
refines M over all lines with its covariance, and :func:`euler` and :func:`euler_cov` turn it
into roll, pitch and heading. The method is described in ``docs/positioning.md``.
"""

import math
from dataclasses import dataclass

import numpy as np

from vision.camera import CameraModel
from vision.mount import OPTICAL_FROM_BODY
from vision.positioning.planes import PlaneLines, distort_xy
from vision.positioning.vectors import columns, cross, norm, pairs

__all__ = [
    "ACROSS",
    "ALONG",
    "NONE",
    "VERTICAL",
    "FrameFit",
    "corridor_direction",
    "euler",
    "euler_cov",
    "fit_frame",
    "frame_of",
    "inverse_normal",
    "level_basis",
    "residual",
    "rodrigues",
    "vanishing_point",
    "vertical_direction",
]

ALONG, ACROSS, VERTICAL, NONE = 0, 1, 2, -1  # a line's family: its direction in the corridor
_CAUCHY = 3.0  # residuals beyond 3 standard deviations are tapered
_MAX_COND = 1e12  # a normal matrix worse conditioned than this leaves a rotation unobserved
# e_k x v = v[_PERP[k]] * _SIGN[k]: the Jacobian of a line's residual for its direction k
_PERP = np.array([[0, 2, 1], [2, 0, 0], [1, 0, 0]])
_SIGN = np.array([[0.0, -1.0, 1.0], [1.0, 0.0, -1.0], [-1.0, 1.0, 0.0]])
_PEAK_KERNEL = np.exp(-0.5 * (np.arange(-8, 9) / 2.0) ** 2)  # sd 0.5 degrees in 0.25-degree bins


def rodrigues(w) -> np.ndarray:
    """Rotation matrix of a rotation vector (axis times angle, rad).

    R = I + sin(theta) K + (1 - cos(theta)) K^2, K the cross-product matrix of the unit axis;
    ``cv2.Rodrigues`` without its overhead.

    Args:
        w: three numbers, the axis times the angle, rad.

    Returns:
        (3, 3) float64; the identity for an angle under 1e-12 rad.
    """
    w0, w1, w2 = map(float, w)
    theta = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    if theta < 1e-12:
        return np.eye(3)
    x, y, z = w0 / theta, w1 / theta, w2 / theta
    s, c = math.sin(theta), 1.0 - math.cos(theta)
    # K^2 = k k^T - I
    return np.array(
        [
            [1.0 + c * (x * x - 1.0), c * x * y - s * z, c * x * z + s * y],
            [c * x * y + s * z, 1.0 + c * (y * y - 1.0), c * y * z - s * x],
            [c * x * z - s * y, c * y * z + s * x, 1.0 + c * (z * z - 1.0)],
        ]
    )


def frame_of(forward: np.ndarray, up: np.ndarray) -> np.ndarray:
    """The rotation M whose columns are forward, left (up x forward) and up.

    Args:
        forward, up: (3,) float64 orthogonal unit vectors, camera frame.

    Returns:
        (3, 3) float64 R_cam_C.
    """
    return columns(forward, cross(up, forward), up)


def vanishing_point(d: np.ndarray, camera: CameraModel):
    """Where the lines along a direction meet in the image.

    Args:
        d: (3,) the direction, camera frame.
        camera: the camera model.

    Returns:
        ((x, y) in the undistorted image, px; the same in the image as taken, or None when it
        lies more than half an image outside it, where the lens model no longer holds); (None,
        None) for a direction that does not point ahead of the camera.
    """
    dx, dy, dz = map(float, d)
    if dz <= 1e-6:
        return None, None
    x, y = dx / dz, dy / dz
    u, v = camera.fx * (x + camera.skew * y) + camera.cx, camera.fy * y + camera.cy
    w, h = camera.size
    if -0.5 * w < u < 1.5 * w and -0.5 * h < v < 1.5 * h:
        return (u, v), distort_xy(camera, u, v)
    return (u, v), None


def residual(lines: PlaneLines, d: np.ndarray) -> np.ndarray:
    """How far each line is from pointing at a direction's vanishing point.

    Args:
        lines: the image's lines.
        d: (3,) a unit direction, camera frame, or (3, k) for k directions.

    Returns:
        (M,) float64, or (M, k): the signed angle (rad) between each line and the great circle
        from its midpoint to the vanishing point.
    """
    cos = lines.mid @ d  # |mid x d| = sqrt(1 - (mid . d)^2) for unit vectors
    return (lines.normal @ d) / np.sqrt(np.maximum(1.0 - cos * cos, 1e-6))


def vertical_direction(lines: PlaneLines, candidates: np.ndarray, inlier_rad: float):
    """The vertical from near-vertical lines.

    The pair of lines (of the 16 longest) whose vanishing point the most line length points at,
    then least squares over the lines that point at it, weighted by their direction variances.

    Args:
        lines: the image's lines.
        candidates: (M,) bool, the near-vertical lines.
        inlier_rad: a line points at the vanishing point when its residual is below this, rad.

    Returns:
        (3,) float64 unit vector, camera frame, pointing up in the image; None with fewer than
        two candidates or none that meet.
    """
    idx = np.nonzero(candidates)[0]
    if len(idx) < 2:
        return None
    idx = idx[np.argsort(-lines.length[idx], kind="stable")][:16]
    normal, mid = lines.normal[idx], lines.mid[idx]
    i, j = pairs(len(idx))
    d = cross(normal[i], normal[j])
    size = norm(d)
    ok = size > 1e-9
    if not ok.any():
        return None
    d = d[ok] / size[ok, None]
    cos = d @ mid.T  # |mid x d| = sqrt(1 - cos^2)
    res = np.abs(d @ normal.T) / np.sqrt(np.maximum(1.0 - cos * cos, 1e-6))
    best = d[int(np.argmax(((res < inlier_rad) * lines.length[idx]).sum(axis=1)))]
    cos = mid @ best
    keep = np.abs(normal @ best) / np.sqrt(np.maximum(1.0 - cos * cos, 1e-6)) < inlier_rad
    if np.count_nonzero(keep) >= 2:
        w = 1.0 / np.sqrt(lines.var[idx[keep]])
        best = np.linalg.svd(normal[keep] * w[:, None], full_matrices=False)[2][-1]
    return best if best[1] < 0 else -best


def level_basis(up: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forward (the optical axis made horizontal) and left, for an up vector.

    Args:
        up: (3,) float64 unit vector, camera frame.

    Returns:
        (forward, left), (3,) float64 unit vectors, camera frame.
    """
    forward = np.array([0.0, 0.0, 1.0]) - up[2] * up
    forward /= norm(forward)
    return forward, cross(up, forward)


def corridor_direction(lines: PlaneLines, use: np.ndarray, up: np.ndarray):
    """The direction along the corridor from the lines' directions in the horizontal plane.

    The peak of their histogram (weighted by length, and less for lines near the horizon),
    folded modulo 90 degrees so that lines across the corridor vote too, taken within 45
    degrees of straight ahead.

    Args:
        lines: the image's lines.
        use: (M,) bool, the lines that may vote (not the near-vertical ones).
        up: (3,) float64 the vertical, camera frame.

    Returns:
        (3,) float64 unit vector, camera frame; None without usable lines.
    """
    idx = np.nonzero(use)[0]
    if len(idx) == 0:
        return None
    h = cross(lines.normal[idx], up)
    s = norm(h)
    ok = s > 0.15  # lines near the horizon say little about their direction
    if not ok.any():
        return None
    forward, left = level_basis(up)
    h, s, w = h[ok], s[ok], lines.length[idx][ok]
    phi = np.degrees(np.arctan2(h @ left, h @ forward))
    folded = np.mod(phi + 45.0, 90.0)  # [0, 90): 45 is straight ahead
    bins = 360  # 0.25-degree bins
    hist = np.bincount((folded * bins / 90.0).astype(int) % bins, w * s * s, bins)
    smooth = np.convolve(np.concatenate([hist[-8:], hist, hist[:8]]), _PEAK_KERNEL, "valid")
    peak = math.radians((int(np.argmax(smooth)) + 0.5) * 90.0 / bins - 45.0)
    return math.cos(peak) * forward + math.sin(peak) * left


@dataclass(frozen=True)
class FrameFit:
    """The corridor's Manhattan frame.

    Attributes:
        M: (3, 3) R_cam_C: the corridor's x (along), y (left), z (up) axes as columns in the
            camera frame.
        family: (M,) per line: 0 along the corridor, 1 across, 2 vertical, -1 none.
        cov: (3, 3) covariance of a small rotation about C's axes (rad^2), or None.
        scale: the weighted residual scale s (1: the lines' own scatter explains the fit).
    """

    M: np.ndarray
    family: np.ndarray
    cov: np.ndarray | None
    scale: float


def _residuals(lines: PlaneLines, M: np.ndarray):
    """:func:`residual` of every line for each of M's three directions (M, 3), and the parts
    the Jacobian reuses: n . M and the denominators sqrt(1 - (mid . M)^2)."""
    nC = lines.normal @ M
    cos = lines.mid @ M
    s = np.sqrt(np.maximum(1.0 - cos * cos, 1e-6))
    return nC / s, nC, s


def _assign(res: np.ndarray, inlier_rad: float, barred: np.ndarray):
    """Each line's direction: the one it points at within inlier_rad, among those not barred.

    None (NONE) for a line that points at two: it runs through both vanishing points and says
    nothing about either.

    Returns:
        (M,) int family per line.
    """
    res = np.abs(res)
    ambiguous = np.sort(res, axis=1)[:, 1] < inlier_rad
    res[barred] = np.inf
    family = res.argmin(axis=1)
    family[(res[np.arange(len(family)), family] > inlier_rad) | ambiguous] = NONE
    return family


def _system(res, nC, s, var: np.ndarray, family: np.ndarray, use: np.ndarray):
    """Residuals r, Jacobian J (rows (e_k x n.M) / s for a line of direction k) and weights of
    the lines ``use``, those assigned to a direction."""
    k = family[use]
    r = res[use, k]
    J = (nC[:, _PERP] * _SIGN)[use, k] / s[use, k][:, None]  # all three rows, then each line's
    var = var[use]
    w = 1.0 / (var * (1.0 + r * r / (var * _CAUCHY**2)))
    return r, J, w


def inverse_normal(A: np.ndarray) -> np.ndarray | None:
    """The inverse of a normal matrix A = J^T W J, or None for a rotation the lines do not observe.

    From A's Cholesky factor; None when A is singular or its condition number exceeds
    _MAX_COND. The condition number is the Frobenius one, |A| |A^-1|, within a factor 3 of
    ``np.linalg.cond``'s (the 2-norm) for 3 x 3.

    Args:
        A: (3, 3) float64, symmetric, positive semi-definite.

    Returns:
        (3, 3) float64, or None.
    """
    (a00, a01, a02), (_, a11, a12), (_, _, a22) = A.tolist()
    if not a00 > 0:
        return None
    l00 = math.sqrt(a00)
    l10, l20 = a01 / l00, a02 / l00
    d11 = a11 - l10 * l10
    if not d11 > 0:
        return None
    l11 = math.sqrt(d11)
    l21 = (a12 - l20 * l10) / l11
    d22 = a22 - l20 * l20 - l21 * l21
    if not d22 > 0:
        return None
    l22 = math.sqrt(d22)
    # L^-1, lower triangular, then A^-1 = L^-T L^-1
    m00, m11, m22 = 1.0 / l00, 1.0 / l11, 1.0 / l22
    m10, m21 = -l10 * m00 * m11, -l21 * m11 * m22
    m20 = (l10 * l21 - l20 * l11) * m00 * m11 * m22
    i00 = m00 * m00 + m10 * m10 + m20 * m20
    i01, i02 = m10 * m11 + m20 * m21, m20 * m22
    i11, i12, i22 = m11 * m11 + m21 * m21, m21 * m22, m22 * m22
    norm_a = a00 * a00 + a11 * a11 + a22 * a22 + 2.0 * (a01 * a01 + a02 * a02 + a12 * a12)
    norm_i = i00 * i00 + i11 * i11 + i22 * i22 + 2.0 * (i01 * i01 + i02 * i02 + i12 * i12)
    if not norm_a * norm_i < _MAX_COND**2:
        return None
    return np.array([[i00, i01, i02], [i01, i11, i12], [i02, i12, i22]])


def fit_frame(
    lines: PlaneLines,
    first_guess: np.ndarray,
    inlier_rad: float,
    allow: np.ndarray,
    iterations: int = 5,
) -> FrameFit:
    """Refine a Manhattan frame over all lines of its three directions (Gauss-Newton).

    Lines are reassigned to directions between iterations; the covariance is s^2 (J^T W J)^-1
    with s^2 the weighted residual variance, at least 1.

    Args:
        lines: the image's lines.
        first_guess: (3, 3) first estimate of R_cam_C.
        inlier_rad: a line belongs to a direction when its residual is below this, rad.
        allow: (M, 3) bool, which directions each line may belong to.
        iterations: the most Gauss-Newton steps.

    Returns:
        The :class:`FrameFit`; its covariance is None with 3 lines or fewer assigned, or when
        they leave a rotation unobserved.
    """
    M = first_guess
    barred = ~np.asarray(allow, dtype=bool)
    res, nC, s = _residuals(lines, M)
    family = _assign(res, inlier_rad, barred)
    for _ in range(iterations):
        use = np.nonzero(family >= 0)[0]
        if len(use) < 3:
            break
        r, J, w = _system(res, nC, s, lines.var, family, use)
        Jw = J * w[:, None]
        A_inv = inverse_normal(J.T @ Jw)
        if A_inv is None:
            break
        step = (-(A_inv @ (Jw.T @ r))).tolist()  # Gauss-Newton: -(J^T W J)^-1 J^T W r
        M = M @ rodrigues(step)
        res, nC, s = _residuals(lines, M)
        family = _assign(res, inlier_rad, barred)
        if math.hypot(*step) < 1e-6:
            break
    cov, scale = None, float("nan")
    use = np.nonzero(family >= 0)[0]
    if len(use) > 3:
        r, J, w = _system(res, nC, s, lines.var, family, use)
        m = len(r)
        scale = math.sqrt(float((w * r * r).sum()) / max(m - 3, 1))
        A_inv = inverse_normal(J.T @ (J * w[:, None]))
        if A_inv is not None:
            cov = max(scale, 1.0) ** 2 * A_inv
    return FrameFit(M, family, cov, scale)


def euler(M: np.ndarray) -> np.ndarray:
    """Roll, pitch and heading of the camera body in the corridor frame.

    R_C_body = R_z(heading) R_y(pitch) R_x(roll), as in :mod:`vision.mount`.

    Args:
        M: (3, 3) R_cam_C.

    Returns:
        (3,) float64 (roll, pitch, heading), rad.
    """
    R = M.T @ OPTICAL_FROM_BODY  # R_C_body
    pitch = math.atan2(-R[2, 0], math.hypot(R[2, 1], R[2, 2]))
    return np.array([math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])])


def euler_cov(M: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """Covariance of :func:`euler` for a covariance of small rotations about C's axes.

    M R(w) turns R_C_body into R(-w) R_C_body, a rotation -w about C's axes, which moves
    (roll, pitch, heading) of R_z(heading) R_y(pitch) R_x(roll) by J w with
    J = -[[c_h / c_p, s_h / c_p, 0], [-s_h, c_h, 0], [c_h t_p, s_h t_p, 1]].

    Args:
        M: (3, 3) R_cam_C.
        cov: (3, 3) covariance of the rotation, rad^2.

    Returns:
        (3, 3) float64 covariance of (roll, pitch, heading), rad^2.
    """
    _, pitch, heading = euler(M)
    cp, tp = math.cos(pitch), math.tan(pitch)
    ch, sh = math.cos(heading), math.sin(heading)
    J = np.array([[-ch / cp, -sh / cp, 0.0], [sh, -ch, 0.0], [-ch * tp, -sh * tp, -1.0]])
    return J @ cov @ J.T
