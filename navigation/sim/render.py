"""The simulated corridor camera: what the robot's camera sees from any pose, with ground truth.

Every pixel of the (distorted) image casts its own ray, unprojected through the camera model, so
the lens distortion is exact and straight edges curve as they do in a real photograph. The ray
leaves the corridor (a box: floor, ceiling, two side walls, the end wall and the home wall)
through one face; the face's texture (carpet, ceiling tiles, painted walls with doors and their
frames painted in, doorplates with their names in a real font) is sampled from one texture atlas
(:mod:`navigation.sim.atlas`) by a single ``cv2.remap``. Then the light of the ceiling fixtures,
the lens's vignetting, an exposure gain, optional glare on plates and motion blur, and sensor
noise.

Ground truth comes with each frame: the pose, the image segments of every door edge (leaf and
frame, where they are in view), the pixel corners of every plate, its text, and what is visible
or cut off.
"""

import math
from dataclasses import dataclass
from functools import cached_property

import cv2
import numpy as np

from navigation.geometry import Pose
from navigation.sim.atlas import PAD, PLATE_PPM, build_atlas
from navigation.world import Door, World
from vision.camera import THESIS_CAMERA, CameraModel
from vision.mount import CameraMount

__all__ = [
    "DoorEdgeTruth",
    "Frame",
    "FrameTruth",
    "PlateTruth",
    "RenderOptions",
    "Renderer",
    "pose_facing",
]


@dataclass(frozen=True)
class RenderOptions:
    """How the photograph is taken.

    Attributes:
        noise_sigma: sensor noise, grey levels.
        gain: exposure gain (1: nominal); random frames draw it from ``gain_range``.
        ambient: light that reaches everything, 0..1.
        lamp: strength of each ceiling fixture.
        glare: plates (door ids) with a specular highlight; "all" for every plate.
        glare_strength: peak brightness added by glare, grey levels (>= 255 saturates).
        motion_blur_px: length of a linear motion blur, px (0: none).
        motion_blur_deg: direction of the blur in the image.
    """

    noise_sigma: float = 2.5
    gain: float = 1.0
    ambient: float = 0.55
    lamp: float = 0.55
    glare: tuple[str, ...] | str = ()
    glare_strength: float = 320.0
    motion_blur_px: float = 0.0
    motion_blur_deg: float = 0.0


@dataclass(frozen=True)
class DoorEdgeTruth:
    """A vertical door edge as the camera sees it.

    Attributes:
        door_id: the door.
        side: "left" or "right" edge, as seen in the image.
        kind: "leaf" (where the leaf meets the frame) or "frame" (the frame's outside).
        p0_px, p1_px: end points in the image (distorted pixels), bottom then top, of the part
            in view; None when not in view.
        visible: some of the edge is in view.
        cut_off: only part of it is in view.
    """

    door_id: str
    side: str
    kind: str
    p0_px: tuple[float, float] | None
    p1_px: tuple[float, float] | None
    visible: bool
    cut_off: bool


@dataclass(frozen=True)
class PlateTruth:
    """A doorplate as the camera sees it: corners TL, TR, BR, BL in distorted pixels."""

    door_id: str
    text: str
    corners_px: tuple[tuple[float, float], ...]
    visible: bool
    cut_off: bool
    width_px: float
    distance_m: float
    glare: bool


@dataclass(frozen=True)
class FrameTruth:
    pose: Pose  # the robot's, in the map
    mount: CameraMount
    door_edges: tuple[DoorEdgeTruth, ...]
    plates: tuple[PlateTruth, ...]


@dataclass(frozen=True)
class Frame:
    """A rendered image (uint8 BGR, H x W x 3) and its ground truth."""

    image: np.ndarray
    truth: FrameTruth


class Renderer:
    """Renders the world through a camera on a mount. Build once; render many frames.

    Args:
        world: the corridor.
        camera: the camera model (size, intrinsics, distortion).
        mount: the default camera mount (a frame may override it).
        seed: seed of the textures (walls, carpet, tiles); frames take their own generator.
    """

    def __init__(
        self,
        world: World,
        camera: CameraModel = THESIS_CAMERA,
        mount: CameraMount = CameraMount(),
        seed: int = 0,
    ) -> None:
        self.world = world
        self.camera = camera
        self.mount = mount
        self._atlas = build_atlas(world, np.random.default_rng(seed))
        n = camera.width_px * camera.height_px
        self._noise = (
            np.random.default_rng(seed + 7).standard_normal(int(n * 3 * 1.5)).astype(np.float32)
        )

    # --- set-up ----------------------------------------------------------------------------

    @cached_property
    def _rays(self) -> np.ndarray:
        cam = self.camera
        v, u = np.mgrid[0 : cam.height_px, 0 : cam.width_px]
        uv = np.stack([u.ravel(), v.ravel()], axis=1).astype(np.float64)
        return cam.unproject(uv).astype(np.float32)  # (N, 3), z = 1

    @cached_property
    def _vignette(self) -> np.ndarray:
        r = self._rays
        cos = 1.0 / np.sqrt((r * r).sum(axis=1))
        return (cos**3).astype(np.float32)  # natural vignetting ~ cos^3..cos^4

    # --- a frame ---------------------------------------------------------------------------

    @cached_property
    def _rays_3n(self) -> np.ndarray:
        return np.ascontiguousarray(self._rays.T)  # (3, N): each component contiguous

    @cached_property
    def _face_lut(self) -> dict[str, np.ndarray]:
        """Per face (0 home, 1 end, 2 right, 3 left, 4 floor, 5 ceiling): atlas region."""
        names = ("home", "end", "right", "left", "floor", "ceiling")
        regs = [self._atlas.regions[n] for n in names]
        big = np.float32(1e9)
        return {
            "ppm": np.array([r.ppm for r in regs], np.float32),
            "x0": np.array([r.x0 + PAD for r in regs], np.float32),
            "y0": np.array([r.y0 + PAD for r in regs], np.float32),
            "wu": np.array([r.w if r.wrap else big for r in regs], np.float32),
            "wv": np.array([r.h if r.wrap else big for r in regs], np.float32),
        }

    def render(
        self,
        pose: Pose,
        rng: np.random.Generator | None = None,
        options: RenderOptions = RenderOptions(),
        mount: CameraMount | None = None,
    ) -> Frame:
        """The image the camera takes with the robot at ``pose`` = (x_m, y_m, yaw_rad).

        Args:
            pose: robot pose in the map, metres and radians.
            rng: noise, glare position; the same generator state gives the same image.
            options: exposure, noise, glare, blur.
            mount: the camera mount for this frame (default: the renderer's).
        """
        rng = rng or np.random.default_rng(0)
        mount = mount or self.mount
        cam = self.camera
        h, w = cam.height_px, cam.width_px
        T = mount.T_map_cam(*pose)
        o = T[:3, 3].astype(np.float32)
        d = T[:3, :3].astype(np.float32) @ self._rays_3n  # (3, N) ray directions in the map
        face, t, mx, my = self._cast(o, d)

        plates = self._plate_truth(pose, mount, options)
        glare = np.zeros((h, w), np.float32) if any(t_.glare for _, t_ in plates) else None
        for door, truth in plates:
            self._paint_plate(door, truth, o, d, face, mx, my, glare, rng)

        img = cv2.remap(
            self._atlas.image, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        ).astype(np.float32)
        light = self._light(o, d, t, options)
        img *= light[..., None]
        if glare is not None:
            img += (options.glare_strength * glare)[..., None]
        if options.motion_blur_px >= 1:
            img = _motion_blur(img, options.motion_blur_px, options.motion_blur_deg)
        if options.noise_sigma > 0:
            n = h * w * 3
            start = int(rng.integers(0, len(self._noise) - n))
            img += options.noise_sigma * self._noise[start : start + n].reshape(h, w, 3)
        image = np.clip(img, 0, 255).astype(np.uint8)
        truth = FrameTruth(
            Pose(*pose), mount, self._edge_truth(pose, mount), tuple(t_ for _, t_ in plates)
        )
        return Frame(image, truth)

    def _cast(self, o: np.ndarray, d: np.ndarray):
        """Where every ray leaves the corridor (a box): the face it crosses (0 home, 1 end,
        2 right, 3 left, 4 floor, 5 ceiling; uint8, N), its distance along the ray (N), and the
        atlas texel it samples there (float32, (H, W) each)."""
        world, cam = self.world, self.camera
        h, w = cam.height_px, cam.width_px
        W2, H = world.width_m / 2, world.height_m
        lo = (0.0, -W2, 0.0)
        hi = (world.length_m, W2, H)
        ts, pos = [], []
        with np.errstate(divide="ignore", invalid="ignore"):
            for k in range(3):
                up = d[k] > 0
                bound = np.where(up, np.float32(hi[k] - o[k]), np.float32(lo[k] - o[k]))
                ts.append(np.abs(bound / d[k]))  # bound and d share their sign; |.| mends +-0
                pos.append(up)
        tx, ty, tz = ts
        x_first = (tx <= ty) & (tx <= tz)
        y_first = ~x_first & (ty <= tz)
        t = np.minimum(np.minimum(tx, ty), tz)
        face = np.where(x_first, pos[0], np.where(y_first, 2 + pos[1], 4 + pos[2]))
        face = face.astype(np.uint8)
        px = o[0] + t * d[0]
        py = o[1] + t * d[1]
        pz = o[2] + t * d[2]
        wall = face < 4
        s_m = np.where(face < 2, py + np.float32(W2), px)
        t_m = np.where(wall, np.float32(H) - pz, py + np.float32(W2))
        lut = self._face_lut
        ppm = lut["ppm"][face]
        mx = np.mod(s_m * ppm, lut["wu"][face]) - np.float32(0.5) + lut["x0"][face]
        my = np.mod(t_m * ppm, lut["wv"][face]) - np.float32(0.5) + lut["y0"][face]
        return face, t, mx.reshape(h, w), my.reshape(h, w)

    def _light(self, o: np.ndarray, d: np.ndarray, t: np.ndarray, options: RenderOptions):
        """Light on every pixel's surface point: ambient plus the ceiling fixtures, computed on
        a grid of every 8th pixel and interpolated (light varies smoothly over the corridor,
        across its corners too), times the lens's vignetting and the exposure gain."""
        cam, world = self.camera, self.world
        h, w = cam.height_px, cam.width_px
        step = 8
        t2 = t.reshape(h, w)[step // 2 :: step, step // 2 :: step]
        d2 = d.reshape(3, h, w)[:, step // 2 :: step, step // 2 :: step]
        p = o[:, None, None] + t2[None] * d2
        light = np.full(t2.shape, options.ambient, np.float32)
        for lx in world.lights_x_m:
            r2 = (p[0] - lx) ** 2 + p[1] ** 2 + (p[2] - world.height_m) ** 2
            light += options.lamp / (1.0 + r2 / 1.5)
        full = cv2.resize(light, (w, h), interpolation=cv2.INTER_LINEAR)
        return full * (self._vignette.reshape(h, w) * np.float32(options.gain))

    def _paint_plate(self, door, truth, o, d, face, mx, my, glare, rng) -> None:
        """Point the pixels that see a plate at its high-resolution texture."""
        uv = np.array(truth.corners_px)
        finite = np.isfinite(uv).all(axis=1)
        if not finite.any():
            return
        cam = self.camera
        h, w = cam.height_px, cam.width_px
        c0 = max(0, int(np.floor(uv[finite, 0].min())) - 2)
        c1 = min(w, int(np.ceil(uv[finite, 0].max())) + 3)
        r0 = max(0, int(np.floor(uv[finite, 1].min())) - 2)
        r1 = min(h, int(np.ceil(uv[finite, 1].max())) + 3)
        if c0 >= c1 or r0 >= r1:
            return
        world = self.world
        plate = door.plate
        wall_face = {"home": 0, "end": 1, "right": 2, "left": 3}[door.wall]
        tl = world.plate_corners(door)[0]
        dd = d.reshape(3, h, w)[:, r0:r1, c0:c1]
        k, plane = (0, world.length_m) if door.wall == "end" else (1, world.wall_y(door.wall))
        with np.errstate(divide="ignore", invalid="ignore"):
            tt = (plane - o[k]) / dd[k]
        hit = o[:, None, None] + tt[None] * dd
        along = hit[1] if door.wall == "end" else hit[0]
        tl_along = tl[1] if door.wall == "end" else tl[0]
        sp = (along - tl_along) * {"left": 1.0, "right": -1.0, "end": -1.0}[door.wall]
        tp = tl[2] - hit[2]
        inside = (face.reshape(h, w)[r0:r1, c0:c1] == wall_face) & (tt > 0)
        inside &= (sp >= 0) & (sp < plate.width_m) & (tp >= 0) & (tp < plate.height_m)
        if not inside.any():
            return
        level = 0 if truth.width_px > 0.35 * plate.width_m * PLATE_PPM[1] else 1
        r = self._atlas.regions[f"plate:{door.id}:{level}"]
        sub_x, sub_y = mx[r0:r1, c0:c1], my[r0:r1, c0:c1]
        sub_x[inside] = r.x0 + PAD + sp[inside] * r.ppm - 0.5
        sub_y[inside] = r.y0 + PAD + tp[inside] * r.ppm - 0.5
        if glare is not None and truth.glare:
            gx = rng.uniform(0.3, 0.7) * plate.width_m
            gy = rng.uniform(0.3, 0.7) * plate.height_m
            rad2 = (0.35 * plate.width_m) ** 2
            blob = np.exp(-((sp - gx) ** 2 + (tp - gy) ** 2) / rad2).astype(np.float32)
            glare[r0:r1, c0:c1] += np.where(inside, blob, 0.0)

    # --- ground truth ----------------------------------------------------------------------

    def _in_image(self, uv: np.ndarray) -> np.ndarray:
        cam = self.camera
        return (
            np.isfinite(uv).all(axis=1)
            & (uv[:, 0] >= 0)
            & (uv[:, 0] <= cam.width_px - 1)
            & (uv[:, 1] >= 0)
            & (uv[:, 1] <= cam.height_px - 1)
        )

    def _project(self, points_map: np.ndarray, pose, mount) -> tuple[np.ndarray, np.ndarray]:
        pc = mount.map_to_camera(points_map, *pose)
        uv = self.camera.project(pc)
        front = pc[:, 2] > 0.05
        uv[~front] = np.nan
        # far outside the image the distortion polynomial folds back: keep only rays whose
        # ideal projection is near the image
        ideal = self.camera.without_distortion().project(pc)
        cam = self.camera
        near = (
            (ideal[:, 0] > -0.5 * cam.width_px)
            & (ideal[:, 0] < 1.5 * cam.width_px)
            & (ideal[:, 1] > -0.5 * cam.height_px)
            & (ideal[:, 1] < 1.5 * cam.height_px)
        )
        uv[~near] = np.nan
        return uv, pc

    def _edge_truth(self, pose, mount) -> tuple[DoorEdgeTruth, ...]:
        samples = np.linspace(0.0, 1.0, 41)
        edges = []  # (door, kind, bottom, top, the other edge's bottom)
        for door in self.world.doors:
            for kind, outer in (("leaf", False), ("frame", True)):
                c = self.world.door_corners(door, outer)
                edges.append((door, kind, c[0], c[3], c[1]))
                edges.append((door, kind, c[1], c[2], c[0]))
        bottoms = np.array([e[2] for e in edges])
        tops = np.array([e[3] for e in edges])
        others = np.array([e[4] for e in edges])
        pts = bottoms[:, None, :] + samples[None, :, None] * (tops - bottoms)[:, None, :]
        # the side is decided at mid-height, where both edges of a door are most often in view
        mid_self = (bottoms + tops) / 2
        mid_other = others + (tops - bottoms) / 2
        every = np.concatenate([pts.reshape(-1, 3), mid_self, mid_other])
        uv_all, _ = self._project(every, pose, mount)
        n = len(edges) * len(samples)
        uv = uv_all[:n].reshape(len(edges), len(samples), 2)
        ms, mo = uv_all[n : n + len(edges)], uv_all[n + len(edges) :]
        ok = self._in_image(uv.reshape(-1, 2)).reshape(len(edges), len(samples))
        out = []
        for i, (door, kind, *_) in enumerate(edges):
            side = (
                "left"
                if not (np.isfinite(ms[i]).all() and np.isfinite(mo[i]).all())
                else ("left" if ms[i, 0] < mo[i, 0] else "right")
            )
            idx = np.flatnonzero(ok[i])
            if len(idx) >= 2:
                p0, p1 = uv[i, idx[0]], uv[i, idx[-1]]
                out.append(
                    DoorEdgeTruth(
                        door.id,
                        side,
                        kind,
                        (float(p0[0]), float(p0[1])),
                        (float(p1[0]), float(p1[1])),
                        True,
                        bool(len(idx) < len(samples)),
                    )
                )
            else:
                out.append(DoorEdgeTruth(door.id, side, kind, None, None, False, False))
        return tuple(out)

    def _plate_truth(self, pose, mount, options: RenderOptions) -> list[tuple[Door, PlateTruth]]:
        out = []
        glare = options.glare
        for door in self.world.doors:
            if door.plate is None:
                continue
            corners = self.world.plate_corners(door)
            uv, pc = self._project(corners, pose, mount)
            ok = self._in_image(uv)
            centre_dist = float(np.linalg.norm(pc.mean(axis=0)))
            width_px = float(np.linalg.norm(uv[1] - uv[0])) if ok[:2].all() else 0.0
            has_glare = glare == "all" or door.id in glare
            corners_px = tuple((float(a), float(b)) for a, b in uv)
            out.append(
                (
                    door,
                    PlateTruth(
                        door.id,
                        door.plate.text,
                        corners_px,
                        bool(ok.all()),
                        bool(ok.any() and not ok.all()),
                        width_px,
                        centre_dist,
                        bool(has_glare and ok.any()),
                    ),
                )
            )
        return out


def _motion_blur(img: np.ndarray, length_px: float, angle_deg: float) -> np.ndarray:
    n = max(3, round(length_px) | 1)
    k = np.zeros((n, n), np.float32)
    k[n // 2, :] = 1.0
    rot = cv2.getRotationMatrix2D((n / 2 - 0.5, n / 2 - 0.5), angle_deg, 1.0)
    k = cv2.warpAffine(k, rot, (n, n))
    k /= k.sum()
    return cv2.filter2D(img, -1, k, borderType=cv2.BORDER_REPLICATE)


def pose_facing(world: World, door: Door, distance_m: float) -> Pose:
    """A robot pose ``distance_m`` in front of a door, facing it."""
    if door.wall == "end":
        return Pose(world.length_m - distance_m, door.center_m, 0.0)
    y = world.wall_y(door.wall)
    yaw = math.pi / 2 if door.wall == "left" else -math.pi / 2
    return Pose(door.center_m, y - math.copysign(distance_m, y), yaw)
