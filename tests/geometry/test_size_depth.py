"""The one-view placement of a hand of known shape: exact without noise, its covariance honest with noise."""

from __future__ import annotations

import numpy as np

from hands3d.geometry.size_depth import depth_sigma, place_shape


def _hands(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    shape = rng.normal(0.0, 40.0, (n, 21, 3))  # a hand-sized cloud, mm
    t = np.column_stack([rng.normal(0.0, 250.0, (n, 2)), rng.uniform(700.0, 2200.0, n)])
    return shape, t


def _project(points: np.ndarray) -> np.ndarray:
    return points[..., :2] / points[..., 2:]


def test_exact_projections_give_the_exact_translation():
    shape, t = _hands(500, 0)
    found, cov, rms = place_shape(_project(shape + t[:, None]), shape)
    np.testing.assert_allclose(found, t, atol=1e-8)
    assert np.nanmax(rms) < 1e-12
    assert np.isfinite(cov).all()


def test_missing_and_unweighted_landmarks_are_left_out():
    shape, t = _hands(50, 1)
    uv = _project(shape + t[:, None])
    uv[:, :5] = np.nan  # five landmarks not seen
    weights = np.ones((50, 21))
    weights[:, 5:8] = 0.0
    uv[:, 5:8] += 0.1  # wrong, but weighted 0
    found, _, _ = place_shape(uv, shape, weights)
    np.testing.assert_allclose(found, t, atol=1e-8)
    one = uv.copy()
    one[:, 8:] = np.nan  # no usable landmark left
    found, cov, _ = place_shape(one, shape, weights)
    assert np.isnan(found).all() and np.isnan(cov).all()


def test_stated_sigma_matches_the_spread_under_noise():
    shape, t = _hands(4000, 2)
    rng = np.random.default_rng(3)
    noise = 2.0 / 1700.0  # 2 px at a focal length of 1700 px
    uv = _project(shape + t[:, None]) + rng.normal(0.0, noise, (4000, 21, 2))
    found, cov, _ = place_shape(uv, shape)
    ray = t / np.linalg.norm(t, axis=1, keepdims=True)
    error = np.einsum("hi,hi->h", found - t, ray)
    sigma = depth_sigma(found, cov, noise, 0.0)
    assert 0.64 <= np.mean(np.abs(error) <= sigma) <= 0.72
    assert 0.9 <= np.sqrt(np.mean(error ** 2)) / np.sqrt(np.mean(sigma ** 2)) <= 1.1


def test_a_wrong_size_moves_the_hand_in_proportion_and_the_size_sigma_says_so():
    shape, t = _hands(100, 4)
    found, cov, _ = place_shape(_project(shape + t[:, None]), 1.1 * shape)
    np.testing.assert_allclose(found, 1.1 * t, rtol=1e-9)  # 10 % too large: 10 % too far, same direction
    sigma = depth_sigma(found, cov, 0.0, 0.05)
    np.testing.assert_allclose(sigma, 0.05 * np.linalg.norm(found, axis=1), rtol=1e-12)
