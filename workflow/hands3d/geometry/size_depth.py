"""Depth of a hand seen by one camera, from its image size: a hand of known 3D shape placed on its rays.

A camera fixes the direction of each landmark but not its distance. A hand of known shape and size does:
its landmarks must lie on their rays with the shape's spacing, and a hand twice as far looks half as large.
Given the shape in the camera's axes (an offset per landmark, mm, relative to any origin), the unknown is the
translation t of that origin (camera frame, mm) that makes the shape's projections meet the observed
normalised image points:

    u_i = (S_ix + t_x) / (S_iz + t_z),   v_i = (S_iy + t_y) / (S_iz + t_z).

The algebraic form of these equations is linear in t, which gives the start; Gauss-Newton on the image
residuals then gives the least-squares t and its covariance per unit image noise, (J^T W J)^-1. With exact
projections and the true shape it returns the true t (to rounding); the covariance, scaled by the image
noise (normalised units: pixels over the focal length), is the spread of t under independent Gaussian
noise. What it does not contain: an error of the shape's size, which scales the depth in proportion
(:func:`depth_sigma` adds it), and an error of the shape itself.
"""

from __future__ import annotations

import numpy as np


def _normal_solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Batched (H, 3, 3) a, (H, 3) b -> (H, 3) a^-1 b; NaN where a is singular."""
    out = np.full(b.shape, np.nan)
    ok = np.isfinite(a).all(axis=(1, 2)) & np.isfinite(b).all(axis=1)
    ok[ok] = np.abs(np.linalg.det(a[ok])) > 1e-300
    if ok.any():
        out[ok] = np.linalg.solve(a[ok], b[ok][..., None])[..., 0]
    return out


def place_shape(normalized: np.ndarray, shape: np.ndarray, weights: np.ndarray | None = None,
                iterations: int = 5) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The translation placing each hand's shape on its rays, with its covariance per unit image noise.

    normalized: (H, L, 2) ideal normalised image points (undistorted), NaN where missing;
    shape: (H, L, 3) the hand's landmarks in the camera's axes, mm, relative to an arbitrary origin;
    weights: (H, L) per landmark (default 1), 0 for unused.
    Returns t (H, 3) mm (camera frame: the shape's landmarks are at shape + t), covariance (H, 3, 3) in
    mm^2 per unit variance of the normalised image points, and rms (H,) the weighted root mean square image
    residual (normalised units). NaN for a hand with fewer than 2 usable landmarks or a shape behind the camera.
    """
    normalized = np.asarray(normalized, dtype=np.float64)
    shape = np.asarray(shape, dtype=np.float64)
    n_hands, n_landmarks = normalized.shape[:2]
    w = np.ones((n_hands, n_landmarks)) if weights is None else np.asarray(weights, dtype=np.float64).copy()
    usable = np.isfinite(normalized).all(axis=-1) & np.isfinite(shape).all(axis=-1) & (w > 0)
    w = np.where(usable, w, 0.0)
    uv = np.where(usable[..., None], normalized, 0.0)
    s = np.where(usable[..., None], shape, 0.0)
    u, v = uv[..., 0], uv[..., 1]
    # linear start: t_x - u t_z = u S_z - S_x and t_y - v t_z = v S_z - S_y
    zeros, ones = np.zeros_like(u), np.ones_like(u)
    rows = np.stack([np.stack([ones, zeros, -u], axis=-1), np.stack([zeros, ones, -v], axis=-1)], axis=2)
    rhs = np.stack([u * s[..., 2] - s[..., 0], v * s[..., 2] - s[..., 1]], axis=2)  # (H, L, 2)
    ww = w[..., None]
    a = np.einsum("hlk,hlki,hlkj->hij", np.broadcast_to(ww, rhs.shape), rows, rows)
    b = np.einsum("hlk,hlki,hlk->hi", np.broadcast_to(ww, rhs.shape), rows, rhs)
    t = _normal_solve(a, b)
    cov = np.full((n_hands, 3, 3), np.nan)
    for _ in range(iterations + 1):
        p = s + t[:, None, :]  # (H, L, 3)
        z = np.where(usable & (p[..., 2] > 0), p[..., 2], np.nan)  # a landmark at or behind the camera: no term
        inv_z = 1.0 / z
        px, py = p[..., 0] * inv_z, p[..., 1] * inv_z
        residual = np.stack([u - px, v - py], axis=-1)  # (H, L, 2)
        jac = np.zeros((n_hands, n_landmarks, 2, 3))  # d(projection)/dt
        jac[..., 0, 0] = inv_z
        jac[..., 0, 2] = -px * inv_z
        jac[..., 1, 1] = inv_z
        jac[..., 1, 2] = -py * inv_z
        jac = np.nan_to_num(jac)
        residual = np.nan_to_num(residual)
        jtj = np.einsum("hl,hlki,hlkj->hij", w, jac, jac)
        jtr = np.einsum("hl,hlki,hlk->hi", w, jac, residual)
        step = _normal_solve(jtj, jtr)
        if _ == iterations:
            break
        t = t + np.nan_to_num(step, nan=0.0)
    in_front = ((s[..., 2] + t[:, None, 2] > 0) | ~usable).all(axis=1)
    ok = (usable.sum(axis=1) >= 2) & np.isfinite(t).all(axis=1) & in_front
    good = ok & np.isfinite(jtj).all(axis=(1, 2))
    good[good] = np.abs(np.linalg.det(jtj[good])) > 1e-300
    cov[good] = np.linalg.inv(jtj[good])
    with np.errstate(invalid="ignore", divide="ignore"):
        rms = np.sqrt((w[..., None] * residual ** 2).sum(axis=(1, 2)) / np.maximum(w.sum(axis=1), 1e-12))
    t[~good] = np.nan
    rms[~good] = np.nan
    return t, cov, rms


def depth_sigma(t: np.ndarray, covariance: np.ndarray, noise: float | np.ndarray,
                scale_sigma: float | np.ndarray) -> np.ndarray:
    """The standard deviation (mm) of the placed hand's depth along the ray through its origin.

    t: (H, 3) from :func:`place_shape`; covariance: (H, 3, 3) per unit image variance; noise: the image
    noise in normalised units (pixels / focal length), scalar or (H,); scale_sigma: the relative
    uncertainty of the shape's size, scalar or (H,) (a shape 5 % too large puts the hand 5 % too far).
    The two are independent: sqrt(noise^2 d^T C d + (scale_sigma |t|)^2), d the unit ray along t.
    """
    with np.errstate(invalid="ignore", divide="ignore"):
        distance = np.linalg.norm(t, axis=1)
        d = t / distance[:, None]
    along = np.einsum("hi,hij,hj->h", d, covariance, d)
    return np.sqrt(np.asarray(noise, dtype=np.float64) ** 2 * along + (np.asarray(scale_sigma) * distance) ** 2)
