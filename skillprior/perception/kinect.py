"""A Kinect-like depth noise model, applied to a rendered (noise-free) head-camera picture.

The simulator renders exact depth; the PR2's Kinect (first generation, structured light) does
not. :func:`apply_noise` turns a :class:`~skillprior.data.frames.Frame` into what such a sensor
would have returned, pixel by pixel, in this order:

1. **Incidence angle** θ of every pixel: the angle between the viewing ray and the surface
   normal, the normal from one-sided image differences of the rendered depth (on each image
   axis the side with the smaller depth change, so that a pixel next to a depth edge takes its
   normal from its own surface).
2. **Lateral noise** (Nguyen, Izadi & Lovell 2012, "Modeling Kinect sensor noise for improved
   3D reconstruction and tracking", 3DIMPVT, eq. for σ_L): each pixel senses the surface seen
   by a pixel displaced by a rounded Gaussian offset per image axis of standard deviation
   ``σ_L(θ) = lateral_px + lateral_angle · θ / (π/2 − θ)`` pixels (0.8 px + 0.035 θ/(π/2 − θ),
   θ in radians, in the paper). The measured point lies on the pixel's own ray, so the offset
   moves points sideways by about σ_L · z / f and makes object outlines ragged.
3. **Dropout** (no return; the pixel becomes invalid):
   - at *grazing angles*: with probability rising linearly from 0 at ``grazing_start_deg`` to 1
     at ``grazing_stop_deg`` (70° and 85° by default; Nguyen et al. measured the noise growing
     without bound towards 90° and the depth going missing there — the ramp's ends are our
     choice, not a fit);
   - at *depth edges*: with probability ``edge_dropout`` within ``edge_width_px`` pixels of a
     jump between 4-neighbours of more than ``edge_jump`` × depth (both sides of the jump:
     the projector's shadow and the mixed pixels at an outline; our choice: 2 % of the depth,
     1 px, always);
   - where the sensed pixel had no return, or the noisy depth leaves the sensor's range
     (:class:`~skillprior.data.frames.KinectSpec`'s ``min_range`` .. ``max_range``).
4. **Axial noise** (Nguyen et al. 2012, eq. for σ_z): Gaussian along the optical axis with
   ``σ_z(z, θ) = axial_c0 + axial_c1 (z − axial_z0)² + axial_angle / √z · θ² / (π/2 − θ)²``
   metres (0.0012 + 0.0019 (z − 0.4)², plus 0.0001/√z · θ²/(π/2 − θ)²: the paper fits the
   angle term beyond 60°; it is applied at every angle here, so that σ_z is continuous — below
   60° it adds less than 0.4 mm).
5. **Disparity quantisation** (Khoshelham & Elberink 2012, "Accuracy and resolution of Kinect
   depth data for indoor mapping applications", Sensors 12(2): inverse depth is linear in the
   integer disparity, 1/z = c1 · d + c0 with c1 = 2.85e-3 m⁻¹ from their calibration): the
   noisy depth is rounded to the nearest level of a grid uniform in 1/z with step
   ``inverse_depth_step``, so the depth resolution is ``inverse_depth_step · z²`` (2.9 mm at
   1 m, 7 cm at 5 m, their figures; the grid's phase c0 is immaterial and taken as 0).

All parameters are in :class:`KinectNoise` (frozen; ``KinectNoise()`` is the model above,
``KinectNoise.off()`` the identity). Randomness comes only from the ``numpy.random.Generator``
passed in, so a seed reproduces a picture.

API
---
* ``apply_noise(frame, noise, rng, spec=None) -> Frame``: the noisy picture. ``depth``,
  ``points`` (base frame) and ``valid`` are the sensor's; ``segmentation`` (kept for scoring
  only) is the id of the surface each pixel sensed (moved with the lateral offset); ``color``,
  ``T_base_camera`` and ``intrinsics`` are unchanged.
* ``noisy_depth(depth, valid, intrinsics, noise, rng, spec=None) -> NoisyDepth``: the same on
  a bare (H, W) depth image (optical-axis metres, 0 where not valid).
* ``incidence_angles(points_cam, valid, intrinsics=None) -> (H, W)`` and
  ``depth_edges(depth, valid, jump, width) -> (H, W) bool``: the two per-pixel inputs of the
  model.
* ``pixel_rays(intrinsics, height, width) -> (H, W, 3)``: each pixel centre's ray with z = 1
  (camera axes: x right, y down, z forward; pixel centres at integer + 0.5).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace

import numpy as np

from skillprior.data.frames import Frame, KinectSpec
from skillprior.geometry import transform_points

__all__ = [
    "KinectNoise",
    "NoisyDepth",
    "apply_noise",
    "depth_edges",
    "incidence_angles",
    "noisy_depth",
    "pixel_rays",
]


@dataclass(frozen=True)
class KinectNoise:
    """Parameters of the noise model (metres, pixels, degrees); see the module docstring."""

    axial_c0: float = 0.0012
    axial_c1: float = 0.0019
    axial_z0: float = 0.4
    axial_angle: float = 0.0001
    lateral_px: float = 0.8
    lateral_angle: float = 0.035
    inverse_depth_step: float = 2.85e-3
    grazing_start_deg: float = 70.0
    grazing_stop_deg: float = 85.0
    edge_jump: float = 0.02
    edge_width_px: int = 1
    edge_dropout: float = 1.0

    def __post_init__(self) -> None:
        for name in ("axial_c0", "axial_c1", "axial_z0", "axial_angle", "lateral_px",
                     "lateral_angle", "inverse_depth_step", "edge_jump"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) \
                    or v < 0:
                raise ValueError(f"KinectNoise.{name} must be a finite number >= 0, got {v!r}")
        if not 0.0 <= self.grazing_start_deg <= self.grazing_stop_deg <= 90.0:
            raise ValueError("KinectNoise: need 0 <= grazing_start_deg <= grazing_stop_deg <= 90,"
                             f" got {self.grazing_start_deg!r}, {self.grazing_stop_deg!r}")
        if isinstance(self.edge_width_px, bool) or not isinstance(self.edge_width_px, int) \
                or self.edge_width_px < 0:
            raise ValueError(f"KinectNoise.edge_width_px must be an integer >= 0, got "
                             f"{self.edge_width_px!r}")
        if not 0.0 <= self.edge_dropout <= 1.0:
            raise ValueError(f"KinectNoise.edge_dropout must lie in [0, 1], got "
                             f"{self.edge_dropout!r}")

    @classmethod
    def off(cls) -> KinectNoise:
        """No noise, no quantisation, no dropout: ``apply_noise`` then returns the rendering."""
        return cls(axial_c0=0.0, axial_c1=0.0, axial_angle=0.0, lateral_px=0.0,
                   lateral_angle=0.0, inverse_depth_step=0.0, grazing_start_deg=90.0,
                   grazing_stop_deg=90.0, edge_dropout=0.0)

    def axial_sigma(self, z: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """σ_z (metres) at depth ``z`` (m) and incidence angle ``theta`` (rad), broadcast."""
        z = np.asarray(z, dtype=np.float64)
        theta = np.minimum(np.asarray(theta, dtype=np.float64), math.pi / 2 - 1e-3)
        ratio = theta / (math.pi / 2 - theta)
        root = np.sqrt(np.maximum(z, 1e-6))
        return self.axial_c0 + self.axial_c1 * (z - self.axial_z0) ** 2 \
            + self.axial_angle / root * ratio**2

    def lateral_sigma_px(self, theta: np.ndarray) -> np.ndarray:
        """σ_L (pixels) at incidence angle ``theta`` (rad)."""
        theta = np.minimum(np.asarray(theta, dtype=np.float64), math.pi / 2 - 1e-3)
        return self.lateral_px + self.lateral_angle * theta / (math.pi / 2 - theta)

    def grazing_dropout(self, theta: np.ndarray) -> np.ndarray:
        """Probability (0..1) that a pixel seeing a surface at ``theta`` (rad) has no return."""
        deg = np.degrees(np.asarray(theta, dtype=np.float64))
        a, b = self.grazing_start_deg, self.grazing_stop_deg
        if b <= a:
            return (deg > a).astype(np.float64) if a < 90.0 else np.zeros_like(deg)
        return np.clip((deg - a) / (b - a), 0.0, 1.0)

    def quantise(self, z: np.ndarray) -> np.ndarray:
        """Depth rounded to the nearest level of the inverse-depth grid (metres)."""
        z = np.asarray(z, dtype=np.float64)
        if self.inverse_depth_step == 0.0:
            return z.copy()
        c = self.inverse_depth_step
        with np.errstate(divide="ignore"):
            level = np.rint(1.0 / z / c)
            return np.where((z > 0) & (level > 0), 1.0 / (np.maximum(level, 1.0) * c), 0.0)

    def depth_resolution(self, z: np.ndarray) -> np.ndarray:
        """The quantisation step (metres) at depth ``z``: ``inverse_depth_step · z²``."""
        return self.inverse_depth_step * np.asarray(z, dtype=np.float64) ** 2


@dataclass(frozen=True)
class NoisyDepth:
    """What :func:`noisy_depth` returns (H, W arrays).

    ``depth``: noisy optical-axis depth (0 where no return); ``valid``: bool; ``source``:
    (H, W, 2) int64 row and column of the pixel whose surface each pixel sensed (lateral noise);
    ``theta``: incidence angle (rad) of the sensed surface; ``dropped``: bool, pixels that had a
    surface within range but lost it to dropout or range.
    """

    depth: np.ndarray
    valid: np.ndarray
    source: np.ndarray
    theta: np.ndarray
    dropped: np.ndarray


def pixel_rays(intrinsics: np.ndarray, height: int, width: int) -> np.ndarray:
    """(H, W, 3) the ray of each pixel centre (u + 0.5, v + 0.5) in camera axes, with z = 1."""
    K = np.asarray(intrinsics, dtype=np.float64)
    if K.shape != (3, 3):
        raise ValueError(f"intrinsics must be a (3, 3) matrix, got shape {K.shape}")
    return _rays(tuple(K.ravel().tolist()), int(height), int(width)).copy()


@functools.lru_cache(maxsize=8)
def _rays(k: tuple[float, ...], height: int, width: int) -> np.ndarray:
    v, u = np.mgrid[0:height, 0:width].astype(np.float64)
    x = (u + 0.5 - k[2]) / k[0]
    y = (v + 0.5 - k[5]) / k[4]
    return np.stack([x, y, np.ones_like(x)], axis=-1)


def _one_sided(z: np.ndarray, axis: int) -> np.ndarray:
    """Per pixel, the forward or backward difference of ``z`` (H, W; NaN where invalid) along
    ``axis``, whichever is smaller in magnitude (the one that is not NaN if only one is)."""
    d = np.diff(z, axis=axis)
    pad = np.full((1, z.shape[1]) if axis == 0 else (z.shape[0], 1), np.nan)
    fwd = np.concatenate([d, pad], axis=axis)
    bwd = np.concatenate([pad, d], axis=axis)
    use_fwd = (np.abs(fwd) <= np.abs(bwd)) | np.isnan(bwd)
    return np.where(use_fwd, fwd, bwd)


def incidence_angles(points_cam: np.ndarray, valid: np.ndarray,
                     intrinsics: np.ndarray | None = None) -> np.ndarray:
    """(H, W) angle (rad, 0..π/2) between each pixel's ray and the surface normal there.

    ``points_cam``: (H, W, 3) points in camera axes (a pinhole picture: x/z and y/z are each
    pixel's ray); ``valid``: (H, W) bool. With z_u, z_v the one-sided depth differences to the
    next pixel (see the module docstring) and r = (x/z, y/z, 1) the ray, the surface tangents
    are z_u r + z ∂r/∂u and z_v r + z ∂r/∂v, whose cross product gives
    cos θ = z / (|(−z_u f_x, −z_v f_y, z_u f_x r_x + z_v f_y r_y + z)| · |r|) with
    f_x = 1 / ∂r_x/∂u, f_y = 1 / ∂r_y/∂v (from ``intrinsics`` (3, 3), or else from the rays of
    neighbouring pixels). Pixels without a valid neighbour on an axis, and invalid pixels, get 0.
    """
    p = np.asarray(points_cam, dtype=np.float64)
    z = np.where(valid, p[..., 2], np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        rx = p[..., 0] / p[..., 2]
        ry = p[..., 1] / p[..., 2]
        if intrinsics is not None:
            fx, fy = float(intrinsics[0][0]), float(intrinsics[1][1])
        else:  # the focal lengths in pixels, from the rays of neighbouring pixels
            fx = 1.0 / np.nanmedian(np.diff(np.where(valid, rx, np.nan)[::8], axis=1))
            fy = 1.0 / np.nanmedian(np.diff(np.where(valid, ry, np.nan)[:, ::8], axis=0))
        a = _one_sided(z, 1) * fx
        b = _one_sided(z, 0) * fy
        nz = a * rx + b * ry + z
        cos = z / (np.sqrt(a * a + b * b + nz * nz) * np.sqrt(rx * rx + ry * ry + 1.0))
    theta = np.arccos(np.clip(cos, 0.0, 1.0))
    return np.where(np.isfinite(theta) & valid, theta, 0.0)


def depth_edges(depth: np.ndarray, valid: np.ndarray, jump: float, width: int = 1
                ) -> np.ndarray:
    """(H, W) bool: valid pixels within ``width`` px (Chebyshev, ``width`` >= 1) of a jump.

    A jump lies between two valid 4-neighbours whose depths differ by more than ``jump`` times
    the nearer one; both pixels of the pair are edge pixels, and the mask is then dilated by
    ``width - 1``. ``width`` 0 gives no edges.
    """
    edge = np.zeros(depth.shape, dtype=bool)
    if width <= 0:
        return edge
    for axis in (0, 1):
        a = [slice(None)] * 2
        b = [slice(None)] * 2
        a[axis], b[axis] = slice(1, None), slice(None, -1)
        za, zb = depth[tuple(a)], depth[tuple(b)]
        both = valid[tuple(a)] & valid[tuple(b)]
        hit = both & (np.abs(za - zb) > jump * np.minimum(za, zb))
        edge[tuple(a)] |= hit
        edge[tuple(b)] |= hit
    if width > 1:
        from scipy.ndimage import binary_dilation

        edge = binary_dilation(edge, structure=np.ones((3, 3), bool), iterations=width - 1)
    return edge & valid


def noisy_depth(depth: np.ndarray, valid: np.ndarray, intrinsics: np.ndarray,
                noise: KinectNoise, rng: np.random.Generator, spec: KinectSpec | None = None
                ) -> NoisyDepth:
    """Apply the noise model to an (H, W) optical-axis depth image (see the module docstring).

    ``valid``: (H, W) bool, pixels with a return; ``intrinsics``: (3, 3) K; ``spec``: the
    sensor's range (``KinectSpec()`` if None).
    """
    depth = np.asarray(depth, dtype=np.float64)
    valid = np.asarray(valid, dtype=bool)
    if depth.ndim != 2 or valid.shape != depth.shape:
        raise ValueError(f"depth must be (H, W) and valid the same shape, got {depth.shape} "
                         f"and {valid.shape}")
    if not isinstance(noise, KinectNoise):
        raise TypeError(f"noise must be a KinectNoise, got {type(noise).__name__}")
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    valid = valid & np.isfinite(depth) & (depth > 0)
    spec = spec or KinectSpec()
    H, W = depth.shape
    cam = pixel_rays(intrinsics, H, W) * np.where(valid, depth, 0.0)[..., None]
    theta = incidence_angles(cam, valid, intrinsics)
    edges = depth_edges(depth, valid, noise.edge_jump, noise.edge_width_px)

    # lateral: every pixel senses the surface of a nearby pixel
    sigma_l = noise.lateral_sigma_px(theta)
    off = np.rint(rng.standard_normal((2, H, W)) * sigma_l).astype(np.int64)
    rows = np.clip(np.arange(H)[:, None] + off[0], 0, H - 1)
    cols = np.clip(np.arange(W)[None, :] + off[1], 0, W - 1)
    sensed = rows * W + cols  # flat index of the pixel each pixel senses (one gather each)
    z = depth.ravel().take(sensed)
    th = theta.ravel().take(sensed)
    ok = valid.ravel().take(sensed)
    seen = ok.copy()

    # dropout
    u = rng.random((2, H, W))
    ok &= ~(edges.ravel().take(sensed) & (u[0] < noise.edge_dropout))
    ok &= ~(u[1] < noise.grazing_dropout(th))

    # axial noise, then the inverse-depth grid, then the range
    zn = z + rng.standard_normal((H, W)) * noise.axial_sigma(z, th)
    zn = np.where(ok & (zn > 0), zn, 0.0)
    zq = noise.quantise(zn)
    ok &= (zq >= spec.min_range) & (zq <= spec.max_range)
    zq = np.where(ok, zq, 0.0)
    return NoisyDepth(depth=zq, valid=ok, source=np.stack([rows, cols], axis=-1),
                      theta=np.where(ok, th, 0.0), dropped=seen & ~ok)


def apply_noise(frame: Frame, noise: KinectNoise, rng: np.random.Generator,
                spec: KinectSpec | None = None) -> Frame:
    """The picture ``frame`` as the noisy Kinect would have taken it (see the module docstring).

    Points are re-made from the noisy depth along each pixel's ray and mapped to ``base`` with
    ``frame.T_base_camera``; ``segmentation`` follows the lateral offsets (the id of the surface
    each pixel sensed), for scoring.
    """
    if not isinstance(frame, Frame):
        raise TypeError("frame must be a skillprior.data.frames.Frame, got "
                        f"{type(frame).__name__}")
    out = noisy_depth(frame.depth, frame.valid, frame.intrinsics, noise, rng, spec)
    H, W = out.depth.shape
    cam = pixel_rays(frame.intrinsics, H, W) * out.depth[..., None]
    points = transform_points(frame.T_base_camera, cam)
    points[~out.valid] = 0.0
    sensed = out.source[..., 0] * W + out.source[..., 1]
    return replace(frame, points=points, depth=out.depth, valid=out.valid,
                   segmentation=np.asarray(frame.segmentation).ravel().take(sensed))
