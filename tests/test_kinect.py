"""The Kinect noise model: its statistics on synthetic walls match its stated parameters.

References are closed forms independent of the implementation: a Gaussian rounded to the
inverse-depth grid (exact level probabilities from the normal CDF), the grazing ramp at the
analytic incidence angle of a tilted plane, and the rounded-Gaussian pixel offsets at a step.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import norm

from skillprior.data.frames import Frame, KinectSpec
from skillprior.perception.kinect import (
    KinectNoise,
    apply_noise,
    depth_edges,
    incidence_angles,
    noisy_depth,
    pixel_rays,
)

SPEC = KinectSpec()
K = SPEC.intrinsics
H, W = SPEC.height, SPEC.width
CENTRE = (slice(H // 2 - 60, H // 2 + 60), slice(W // 2 - 60, W // 2 + 60))


def plane_depth(normal, point) -> tuple[np.ndarray, np.ndarray]:
    """(H, W) optical-axis depth of the plane through ``point`` with ``normal`` (camera axes),
    and the true incidence angle per pixel."""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    rays = pixel_rays(K, H, W)
    t = (n @ np.asarray(point, float)) / (rays @ n)
    cos = np.abs(rays @ n) / np.linalg.norm(rays, axis=-1)
    return t, np.arccos(np.clip(cos, 0, 1))


def quantised_gaussian(z0: float, sigma: float, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Levels (m) and their probabilities for N(z0, σ²) rounded to the 1/z grid of ``step``."""
    lo, hi = z0 - 10 * sigma, z0 + 10 * sigma
    k = np.arange(math.floor(1 / hi / step) - 1, math.ceil(1 / lo / step) + 2)
    upper = 1 / ((k - 0.5) * step)  # 1/z in [(k - ½) c, (k + ½) c)  <=>  z in (lower, upper]
    lower = 1 / ((k + 0.5) * step)
    p = norm.cdf((upper - z0) / sigma) - norm.cdf((lower - z0) / sigma)
    return 1 / (k * step), p


def wall_stats(noise: KinectNoise, z0: float, seed: int = 0):
    depth = np.full((H, W), z0)
    out = noisy_depth(depth, np.ones((H, W), bool), K, noise, np.random.default_rng(seed))
    return out, out.depth[CENTRE][out.valid[CENTRE]]


@pytest.mark.parametrize("z0", [0.8, 1.5])
def test_wall_depth_std_and_quantisation_match_the_parameters(z0):
    noise = KinectNoise()
    out, z = wall_stats(noise, z0)
    assert out.valid[CENTRE].all()  # no edge, no grazing angle: nothing drops
    # every value lies on the inverse-depth grid
    k = 1 / z / noise.inverse_depth_step
    assert np.abs(k - np.rint(k)).max() < 1e-6
    # adjacent levels near z0 are inverse_depth_step · z0² apart (Khoshelham & Elberink)
    levels = np.unique(z)
    gap = np.diff(levels)[np.argmin(np.abs(levels[:-1] - z0))]
    assert gap == pytest.approx(noise.inverse_depth_step * z0**2, rel=0.02)
    # mean and std match the exactly quantised Gaussian of σ_z(z0, θ ≈ 0) (Nguyen et al.)
    sigma = float(noise.axial_sigma(z0, 0.0))
    assert sigma == pytest.approx(0.0012 + 0.0019 * (z0 - 0.4) ** 2)
    vals, p = quantised_gaussian(z0, sigma, noise.inverse_depth_step)
    mean = float(p @ vals)
    std = math.sqrt(float(p @ (vals - mean) ** 2))
    assert z.std() == pytest.approx(std, rel=0.03)
    assert z.mean() == pytest.approx(mean, abs=0.2e-3)
    # the level frequencies match too (total variation distance)
    counts = {v: c for v, c in zip(*np.unique(z, return_counts=True), strict=True)}
    tv = 0.5 * sum(abs(counts.get(v, 0) / len(z) - q) for v, q in zip(vals, p, strict=True))
    assert tv < 0.02


def test_a_wrong_sigma_is_caught():
    """Control: the std check above fails for a model whose σ_z is 50 % larger."""
    z0 = 1.5
    bigger = KinectNoise(axial_c0=1.5 * 0.0012, axial_c1=1.5 * 0.0019)
    _, z = wall_stats(bigger, z0)
    sigma = float(KinectNoise().axial_sigma(z0, 0.0))
    vals, p = quantised_gaussian(z0, sigma, KinectNoise().inverse_depth_step)
    std = math.sqrt(float(p @ (vals - p @ vals) ** 2))
    assert abs(z.std() / std - 1) > 0.2


def test_dropout_fraction_at_a_grazing_angle_follows_the_ramp():
    noise = KinectNoise()
    alpha = math.radians(77.5)  # the ramp's middle: 70° → 0, 85° → 1
    depth, theta = plane_depth([math.sin(alpha), 0.0, -math.cos(alpha)], [0, 0, 1.2])
    # the incidence angle estimated from the image is the plane's
    est = incidence_angles(pixel_rays(K, H, W) * depth[..., None], np.ones((H, W), bool))
    assert np.abs(est - theta)[CENTRE].max() < math.radians(0.1)
    fractions = []
    for seed in range(3):
        out = noisy_depth(depth, np.ones((H, W), bool), K, noise, np.random.default_rng(seed))
        fractions.append(1 - out.valid[CENTRE].mean())
    expected = noise.grazing_dropout(theta[CENTRE]).mean()
    assert 0.3 < expected < 0.7
    assert np.mean(fractions) == pytest.approx(expected, abs=0.01)
    # a wall seen head-on loses nothing; one beyond the ramp's end loses everything
    flat, _ = plane_depth([0, 0, -1], [0, 0, 1.2])
    assert noisy_depth(flat, np.ones((H, W), bool), K, noise,
                       np.random.default_rng(0)).valid[CENTRE].all()
    steep = math.radians(87)
    depth, theta = plane_depth([math.sin(steep), 0.0, -math.cos(steep)], [0, 0, 1.2])
    seen = (depth > SPEC.min_range) & (depth < SPEC.max_range)
    out = noisy_depth(depth, seen, K, noise, np.random.default_rng(0))
    beyond = seen & (theta > math.radians(85.5))
    assert beyond.sum() > 10_000
    assert not out.valid[beyond].any()


def test_lateral_offsets_and_edge_dropout_at_a_step():
    """Left of column c the wall is at 1.0 m, from c on at 1.5 m: a pixel at distance j left
    of the step senses the far wall when its rounded N(0, σ_L²) column offset is >= j.
    (A 64-column strip about the optical axis, to keep the test quick.)"""
    w, c = 64, 32
    k = K.copy()
    k[0, 2] = w / 2
    depth = np.where(np.arange(w)[None, :] < c, 1.0, 1.5) * np.ones((H, 1))
    valid = np.ones((H, w), bool)
    rows = slice(H // 2 - 150, H // 2 + 150)
    theta = incidence_angles(pixel_rays(k, H, w) * depth[..., None], valid)
    sigma = KinectNoise().lateral_sigma_px(theta[rows, c - 3])
    assert np.allclose(sigma, 0.8, atol=0.01)  # nearly head-on
    s = float(sigma.mean())

    keep = KinectNoise(edge_dropout=0.0)
    far = {1: [], 2: []}
    for seed in range(20):
        out = noisy_depth(depth, valid, k, keep, np.random.default_rng(seed))
        for j in far:
            far[j].append(np.mean(out.depth[rows, c - j] > 1.25))
    for j, got in far.items():
        assert np.mean(got) == pytest.approx(1 - norm.cdf((j - 0.5) / s), abs=0.015)

    # with edge dropout, the two columns at the step are edges: column c - 1 loses the pixels
    # whose offset lands on them (offset 0 or +1)
    edges = depth_edges(depth, valid, KinectNoise().edge_jump, 1)
    assert set(np.flatnonzero(edges.any(axis=0))) == {c - 1, c}
    lost = []
    for seed in range(20):
        out = noisy_depth(depth, valid, k, KinectNoise(), np.random.default_rng(seed))
        lost.append(1 - out.valid[rows, c - 1].mean())
    expected = norm.cdf(1.5 / s) - norm.cdf(-0.5 / s)
    assert np.mean(lost) == pytest.approx(expected, abs=0.015)


def test_off_is_the_identity_and_seeds_reproduce():
    depth, _ = plane_depth([0.3, -0.2, -1.0], [0, 0, 1.1])
    valid = np.ones((H, W), bool)
    valid[:10] = False
    out = noisy_depth(depth, valid, K, KinectNoise.off(), np.random.default_rng(0))
    assert np.array_equal(out.valid, valid)
    assert np.allclose(out.depth[valid], depth[valid], rtol=0, atol=1e-12)
    a = noisy_depth(depth, valid, K, KinectNoise(), np.random.default_rng(5))
    b = noisy_depth(depth, valid, K, KinectNoise(), np.random.default_rng(5))
    assert np.array_equal(a.depth, b.depth)
    assert not np.array_equal(a.depth, out.depth)


def test_apply_noise_remakes_the_points_along_each_ray():
    depth, _ = plane_depth([0, 0, -1], [0, 0, 1.0])
    T = np.eye(4)
    T[:3, 3] = [0.1, 0.0, 1.3]
    cam = pixel_rays(K, H, W) * depth[..., None]
    frame = Frame(color=np.zeros((H, W, 3), np.uint8), points=cam + T[:3, 3],
                  depth=depth, valid=np.ones((H, W), bool),
                  segmentation=np.full((H, W), 7, np.int64), T_base_camera=T, intrinsics=K)
    same = apply_noise(frame, KinectNoise.off(), np.random.default_rng(0))
    assert np.allclose(same.points, frame.points, atol=1e-12)
    noisy = apply_noise(frame, KinectNoise(), np.random.default_rng(0))
    err = (noisy.points - frame.points)[noisy.valid]
    # on a head-on wall the error lies along the ray, of the size of σ_z and the grid step
    assert np.abs(err[:, 2]).max() < 6 * (float(KinectNoise().axial_sigma(1.0, 0.3)) + 3e-3)
    assert (noisy.segmentation == 7).all()


@pytest.mark.parametrize("kwargs, word", [({"axial_c0": -1.0}, "axial_c0"),
                                          ({"grazing_start_deg": 80, "grazing_stop_deg": 70},
                                           "grazing"),
                                          ({"edge_dropout": 2.0}, "edge_dropout"),
                                          ({"edge_width_px": 1.5}, "edge_width_px")])
def test_bad_parameters_are_named(kwargs, word):
    with pytest.raises(ValueError, match=word):
        KinectNoise(**kwargs)


def test_bad_inputs_are_named():
    with pytest.raises(TypeError, match="rng"):
        noisy_depth(np.ones((4, 4)), np.ones((4, 4), bool), K, KinectNoise(), 0)
    with pytest.raises(ValueError, match="depth must be"):
        noisy_depth(np.ones(4), np.ones(4, bool), K, KinectNoise(), np.random.default_rng(0))
