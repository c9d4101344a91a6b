"""The thesis's explicit calibration: the projection matrix by DLT and its RQ decomposition.

:func:`dlt` finds the 3 x 4 matrix A of eq. 2.7-2.12 from N >= 6 correspondences not on one
plane, with the scale fixed by a31^2 + a32^2 + a33^2 = 1 (Faugeras and Toscani) after Hartley's
normalisation; :func:`decompose_projection` splits A = lambda K [R | t] (eq. 2.13) by an RQ
decomposition. The method is described in ``docs/vision.md``.

Arrays: world points (N, 3) in any unit (t comes out in the same unit), pixels (N, 2) (x, y).
"""

from dataclasses import dataclass

import numpy as np

from vision.errors import CalibrationError

__all__ = [
    "MIN_POINTS",
    "CameraDecomposition",
    "DLTResult",
    "compose_projection",
    "decompose_projection",
    "dlt",
    "project",
    "rq",
]

MIN_POINTS = 6  # 11 unknowns up to scale, two equations a point
_PLANAR = 1e-6  # a point cloud thinner than this (relative) is a plane
_AMBIGUOUS = 1e-9  # a second null vector this small: more than one camera fits


@dataclass(frozen=True, eq=False)
class DLTResult:
    """A projection matrix from correspondences.

    Attributes:
        P: (3, 4), scaled so that |P[2, :3]| = 1 with the points at positive depth.
        rms_px: RMS reprojection error of the correspondences through P.
        n_points: how many correspondences were used.
    """

    P: np.ndarray
    rms_px: float
    n_points: int


def _check_points(points_3d, points_2d) -> tuple[np.ndarray, np.ndarray]:
    """The correspondences as float64 arrays (N, 3) and (N, 2).

    Raises:
        CalibrationError: wrong shapes, different counts, fewer than MIN_POINTS, or NaN or
            infinity.
    """
    X = np.asarray(points_3d, dtype=np.float64)
    x = np.asarray(points_2d, dtype=np.float64)
    if X.ndim != 2 or X.shape[1] != 3 or x.ndim != 2 or x.shape[1] != 2:
        raise CalibrationError(
            f"points have shapes {X.shape} and {x.shape}; give world points (N, 3) and "
            "pixels (N, 2)"
        )
    if len(X) != len(x):
        raise CalibrationError(
            f"{len(X)} world points but {len(x)} pixels; give one pixel per world point"
        )
    if len(X) < MIN_POINTS:
        raise CalibrationError(
            f"{len(X)} correspondences; the DLT needs at least {MIN_POINTS} (11 unknowns)"
        )
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(x))):
        raise CalibrationError("points contain NaN or infinity; drop those correspondences")
    return X, x


def _similarity(points: np.ndarray) -> np.ndarray:
    """Hartley's normalisation: centroid to the origin, mean distance sqrt(dim)."""
    dim = points.shape[1]
    centre = points.mean(axis=0)
    spread = np.linalg.norm(points - centre, axis=1).mean()
    scale = np.sqrt(dim) / spread if spread > 0 else 1.0
    T = np.eye(dim + 1)
    T[:dim, :dim] *= scale
    T[:dim, dim] = -scale * centre
    return T


def _design_matrix(X: np.ndarray, x: np.ndarray) -> np.ndarray:
    """W of eq. 2.11: two rows per correspondence, columns a11 .. a14, a21 .. a24, a31 .. a34."""
    n = len(X)
    Xh = np.column_stack([X, np.ones(n)])
    W = np.zeros((2 * n, 12))
    W[0::2, 0:4] = Xh
    W[0::2, 8:12] = -x[:, :1] * Xh
    W[1::2, 4:8] = Xh
    W[1::2, 8:12] = -x[:, 1:2] * Xh
    return W


def project(P: np.ndarray, points_3d: np.ndarray) -> np.ndarray:
    """Pixels of world points through a 3 x 4 projection matrix (eq. 2.9).

    Args:
        P: (3, 4) projection matrix.
        points_3d: (N, 3) world points (or anything that reshapes to it).

    Returns:
        (N, 2) float64 pixels (x, y).
    """
    X = np.asarray(points_3d, dtype=np.float64).reshape(-1, 3)
    h = np.column_stack([X, np.ones(len(X))]) @ np.asarray(P, dtype=np.float64).T
    return h[:, :2] / h[:, 2:3]


def dlt(points_3d: np.ndarray, points_2d: np.ndarray) -> DLTResult:
    """The projection matrix from N >= 6 correspondences, with a31^2 + a32^2 + a33^2 = 1.

    Args:
        points_3d: (N, 3) world points, not all on one plane.
        points_2d: (N, 2) their pixels (x, y).

    Returns:
        P (3, 4) with |P[2, :3]| = 1 and positive depths, and its reprojection error.

    Raises:
        CalibrationError: for fewer than 6 points, mismatched or non-finite arrays, points on
            one plane or line, or a configuration that more than one camera fits.
    """
    X, x = _check_points(points_3d, points_2d)
    spread = np.linalg.svd(X - X.mean(axis=0), compute_uv=False)
    if spread[2] <= _PLANAR * spread[0]:
        raise CalibrationError(
            f"the {len(X)} world points lie on one plane (or line), where the DLT has no unique "
            "solution; use points spread in depth (e.g. two boards at an angle), or calibrate "
            "a planar board with vision.calibration.calibrate (Zhang)"
        )
    T3, T2 = _similarity(X), _similarity(x)
    Xn = (np.column_stack([X, np.ones(len(X))]) @ T3.T)[:, :3]
    xn = (np.column_stack([x, np.ones(len(x))]) @ T2.T)[:, :2]
    W = _design_matrix(Xn, xn)
    # min |W1 a1 + W2 a2| subject to |a2| = 1, a2 = (a31, a32, a33): the best a1 for a given a2
    # is -W1^+ W2 a2, which leaves |(I - W1 W1^+) W2 a2|, minimised by a right singular vector.
    free = [0, 1, 2, 3, 4, 5, 6, 7, 11]
    W1, W2 = W[:, free], W[:, 8:11]
    Q1, _ = np.linalg.qr(W1)
    residual = W2 - Q1 @ (Q1.T @ W2)
    _, sv, Vt = np.linalg.svd(residual)
    a2 = Vt[-1]
    a1 = -np.linalg.lstsq(W1, W2 @ a2, rcond=None)[0]
    a = np.empty(12)
    a[free], a[8:11] = a1, a2
    full_sv = np.linalg.svd(W, compute_uv=False)
    if full_sv[-2] <= _AMBIGUOUS * full_sv[0] or sv[-2] <= _AMBIGUOUS * sv[0]:
        raise CalibrationError(
            f"the {len(X)} correspondences fit more than one camera (a degenerate configuration); "
            "add points off the curve or plane they lie on"
        )
    Pn = a.reshape(3, 4)
    P = np.linalg.inv(T2) @ Pn @ T3
    P /= np.linalg.norm(P[2, :3])
    depth = np.column_stack([X, np.ones(len(X))]) @ P[2]
    if np.count_nonzero(depth > 0) < len(X) / 2:
        P = -P
    rms = float(np.sqrt(np.mean(np.sum((project(P, X) - x) ** 2, axis=1))))
    return DLTResult(P, rms, len(X))


def rq(M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """RQ decomposition M = U Q of a 3 x 3 matrix: U upper triangular, diag(U) >= 0, Q orthogonal.

    Args:
        M: (3, 3) finite matrix.

    Returns:
        (U, Q), (3, 3) float64 each.

    Raises:
        CalibrationError: for an array that is not 3 x 3 and finite.
    """
    M = np.asarray(M, dtype=np.float64)
    if M.shape != (3, 3) or not np.all(np.isfinite(M)):
        raise CalibrationError(f"rq needs a finite 3 x 3 matrix, got shape {M.shape}")
    flip = np.flipud(np.eye(3))
    q, r = np.linalg.qr((flip @ M).T)
    U = flip @ r.T @ flip
    Q = flip @ q.T
    signs = np.where(np.diag(U) < 0, -1.0, 1.0)
    return U * signs, signs[:, None] * Q


@dataclass(frozen=True, eq=False)
class CameraDecomposition:
    """P = scale * K [R | t] (eq. 2.13).

    Attributes:
        K: (3, 3) upper triangular, positive diagonal, K[2, 2] = 1.
        R: (3, 3) rotation world -> camera, det +1.
        t: (3,) translation world -> camera (world units); the camera centre is -R^T t.
        scale: the overall factor lambda (positive for points in front of the camera).
    """

    K: np.ndarray
    R: np.ndarray
    t: np.ndarray
    scale: float

    @property
    def fx(self) -> float:
        """The focal length along x, px: K[0, 0]."""
        return float(self.K[0, 0])

    @property
    def fy(self) -> float:
        """The focal length along y, px: K[1, 1]."""
        return float(self.K[1, 1])

    @property
    def cx(self) -> float:
        """The principal point's x, px: K[0, 2]."""
        return float(self.K[0, 2])

    @property
    def cy(self) -> float:
        """The principal point's y, px: K[1, 2]."""
        return float(self.K[1, 2])

    @property
    def skew(self) -> float:
        """Bouguet's skew coefficient alpha_c = K[0, 1] / fx (CameraModel.skew)."""
        return float(self.K[0, 1] / self.K[0, 0])

    @property
    def centre(self) -> np.ndarray:
        """The camera's centre in world coordinates, (3,)."""
        return -self.R.T @ self.t


def compose_projection(K: np.ndarray, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The projection matrix P = K [R | t].

    Args:
        K: (3, 3) intrinsics.
        R: (3, 3) rotation world -> camera.
        t: (3,) translation world -> camera.

    Returns:
        (3, 4) float64.
    """
    return np.asarray(K, float) @ np.column_stack([np.asarray(R, float), np.ravel(t)])


def decompose_projection(P: np.ndarray) -> CameraDecomposition:
    """Split a projection matrix into intrinsics, rotation and translation (eq. 2.13-2.16).

    Args:
        P: (3, 4) projection matrix, any scale and sign.

    Returns:
        K (positive diagonal, K[2, 2] = 1), R (det +1), t and the scale.

    Raises:
        CalibrationError: when P is not a finite 3 x 4 matrix or its left 3 x 3 is singular
            (not a finite camera).
    """
    P = np.asarray(P, dtype=np.float64)
    if P.shape != (3, 4) or not np.all(np.isfinite(P)):
        raise CalibrationError(f"a projection matrix is a finite 3 x 4 array, got shape {P.shape}")
    M = P[:, :3]
    det = np.linalg.det(M)
    if abs(det) <= 1e-12 * np.linalg.norm(M) ** 3:
        raise CalibrationError(
            "the left 3 x 3 of P is singular: not a finite camera (a camera at infinity or "
            "a degenerate fit)"
        )
    sign = 1.0 if det > 0 else -1.0  # K [R] has a positive determinant, so lambda has det's sign
    U, R = rq(sign * M)
    scale = sign * U[2, 2]
    K = U / U[2, 2]
    t = np.linalg.solve(scale * K, P[:, 3])
    return CameraDecomposition(K, R, t, float(scale))
