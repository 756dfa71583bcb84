"""Projection through OpenCV's full lens model, its analytic Jacobian, and undistortion.

The model is the one of ``cv2.projectPoints`` (OpenCV "calib3d" documentation, "Detailed description"):

    x' = X_c / Z_c,  y' = Y_c / Z_c,  r^2 = x'^2 + y'^2
    radial = (1 + k1 r^2 + k2 r^4 + k3 r^6) / (1 + k4 r^2 + k5 r^4 + k6 r^6)
    x'' = x' radial + 2 p1 x'y' + p2 (r^2 + 2 x'^2) + s1 r^2 + s2 r^4
    y'' = y' radial + p1 (r^2 + 2 y'^2) + 2 p2 x'y' + s3 r^2 + s4 r^4
    [x''', y''', 1] ~ M_tilt(tau_x, tau_y) [x'', y'', 1]
    pixel = K [x''', y''', 1]

Distortion vectors of length 0, 4, 5, 8, 12 or 14 are accepted (missing trailing coefficients are 0).
The full K is applied, so a non-zero skew K[0, 1] is honoured (``cv2.projectPoints`` ignores skew; with
zero skew, as every real calibration has, the two agree to ~1e-9 px).

NaN propagates: a NaN input gives a NaN output. Points on or behind the camera plane (Z_c <= 0) project to NaN.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from hands3d.camera import Camera

log = logging.getLogger(__name__)

DIST_LENGTHS = (0, 4, 5, 8, 12, 14)

__all__ = [
    "DIST_LENGTHS",
    "LensModel",
    "project",
    "project_with_jacobian",
    "undistort_pixels",
    "undistort_normalized",
    "normalized_rays",
    "tilt_matrix",
]


def tilt_matrix(tau_x: float, tau_y: float) -> np.ndarray:
    """(3, 3) OpenCV tilted-sensor matrix (``computeTiltProjectionMatrix``), angles in radians."""
    cx, sx, cy, sy = np.cos(tau_x), np.sin(tau_x), np.cos(tau_y), np.sin(tau_y)
    rot_x = np.array([[1.0, 0.0, 0.0], [0.0, cx, sx], [0.0, -sx, cx]])
    rot_y = np.array([[cy, 0.0, -sy], [0.0, 1.0, 0.0], [sy, 0.0, cy]])
    rot_xy = rot_y @ rot_x
    proj_z = np.array(
        [
            [rot_xy[2, 2], 0.0, -rot_xy[0, 2]],
            [0.0, rot_xy[2, 2], -rot_xy[1, 2]],
            [0.0, 0.0, 1.0],
        ]
    )
    return proj_z @ rot_xy


@dataclass(frozen=True)
class LensModel:
    """The distortion coefficients of one camera, padded to 14 and with flags for the terms in use."""

    k: np.ndarray  # (6,) k1..k6
    p: np.ndarray  # (2,) p1 p2
    s: np.ndarray  # (4,) s1..s4
    tilt: np.ndarray | None  # (3, 3) tilt matrix or None when tau_x = tau_y = 0
    rational: bool  # k4..k6 not all zero
    prism: bool  # s1..s4 not all zero

    @classmethod
    def from_dist(cls, dist: np.ndarray, camera_name: str = "") -> LensModel:
        dist = np.asarray(dist, dtype=np.float64).ravel()
        if dist.size not in DIST_LENGTHS:
            raise ValueError(
                f"camera {camera_name!r}: distortion must have one of {DIST_LENGTHS} coefficients, "
                f"got {dist.size}"
            )
        d = np.zeros(14)
        d[: dist.size] = dist
        k = np.array([d[0], d[1], d[4], d[5], d[6], d[7]])
        tilt = tilt_matrix(d[12], d[13]) if (d[12] != 0.0 or d[13] != 0.0) else None
        return cls(
            k=k,
            p=d[2:4].copy(),
            s=d[8:12].copy(),
            tilt=tilt,
            rational=bool(np.any(k[3:] != 0.0)),
            prism=bool(np.any(d[8:12] != 0.0)),
        )

    # ------------------------------------------------------------------ distortion of normalised coordinates
    def distort(
        self, x: np.ndarray, y: np.ndarray, jacobian: bool = False
    ) -> tuple[np.ndarray, np.ndarray] | tuple[np.ndarray, np.ndarray, tuple[np.ndarray, ...]]:
        """Normalised ideal (x', y') -> normalised distorted (x''', y''') of the same shape.

        With ``jacobian=True`` also returns (dxd/dx, dxd/dy, dyd/dx, dyd/dy).
        """
        k1, k2, k3, k4, k5, k6 = self.k
        p1, p2 = self.p
        r2 = x * x + y * y
        num = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        if self.rational:
            den = 1.0 + r2 * (k4 + r2 * (k5 + r2 * k6))
            inv_den = 1.0 / den
            radial = num * inv_den
        else:
            radial = num
        xy = x * y
        xd = x * radial + 2.0 * p1 * xy + p2 * (r2 + 2.0 * x * x)
        yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * xy
        if self.prism:
            s1, s2, s3, s4 = self.s
            xd = xd + r2 * (s1 + s2 * r2)
            yd = yd + r2 * (s3 + s4 * r2)
        if jacobian:
            dnum = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2)
            if self.rational:
                dden = k4 + r2 * (2.0 * k5 + 3.0 * k6 * r2)
                dradial = (dnum - radial * dden) * inv_den  # d radial / d r2
            else:
                dradial = dnum
            two_x_dr = 2.0 * x * dradial
            two_y_dr = 2.0 * y * dradial
            a = radial + x * two_x_dr + 2.0 * p1 * y + 6.0 * p2 * x  # dxd/dx
            b = x * two_y_dr + 2.0 * p1 * x + 2.0 * p2 * y  # dxd/dy
            c = y * two_x_dr + 2.0 * p1 * x + 2.0 * p2 * y  # dyd/dx
            e = radial + y * two_y_dr + 6.0 * p1 * y + 2.0 * p2 * x  # dyd/dy
            if self.prism:
                dsx = 2.0 * (s1 + 2.0 * s2 * r2)
                dsy = 2.0 * (s3 + 2.0 * s4 * r2)
                a = a + dsx * x
                b = b + dsx * y
                c = c + dsy * x
                e = e + dsy * y
        if self.tilt is not None:
            m = self.tilt
            v0 = m[0, 0] * xd + m[0, 1] * yd + m[0, 2]
            v1 = m[1, 0] * xd + m[1, 1] * yd + m[1, 2]
            v2 = m[2, 0] * xd + m[2, 1] * yd + m[2, 2]
            inv_v2 = 1.0 / v2
            xt, yt = v0 * inv_v2, v1 * inv_v2
            if jacobian:
                # d(xt, yt)/d(xd, yd), then chain with the 2x2 above.
                t00 = (m[0, 0] - xt * m[2, 0]) * inv_v2
                t01 = (m[0, 1] - xt * m[2, 1]) * inv_v2
                t10 = (m[1, 0] - yt * m[2, 0]) * inv_v2
                t11 = (m[1, 1] - yt * m[2, 1]) * inv_v2
                a, b, c, e = (
                    t00 * a + t01 * c,
                    t00 * b + t01 * e,
                    t10 * a + t11 * c,
                    t10 * b + t11 * e,
                )
            xd, yd = xt, yt
        if jacobian:
            return xd, yd, (a, b, c, e)
        return xd, yd

    def undistort(
        self,
        xd: np.ndarray,
        yd: np.ndarray,
        max_iterations: int = 50,
        tolerance: float = 1e-14,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Invert :meth:`distort` by vectorised damped Newton iterations.

        xd, yd: normalised distorted coordinates (any equal shapes). Returns normalised ideal (x', y');
        NaN where the inverse did not converge (outside the region where the lens model is invertible).
        """
        xd = np.asarray(xd, dtype=np.float64)
        yd = np.asarray(yd, dtype=np.float64)
        if self.is_identity:
            return xd.copy(), yd.copy()
        if self.tilt is not None:
            # Undo the tilt exactly, then start Newton from the untilted point.
            inv = np.linalg.inv(self.tilt)
            w0 = inv[0, 0] * xd + inv[0, 1] * yd + inv[0, 2]
            w1 = inv[1, 0] * xd + inv[1, 1] * yd + inv[1, 2]
            w2 = inv[2, 0] * xd + inv[2, 1] * yd + inv[2, 2]
            x0, y0 = w0 / w2, w1 / w2
        else:
            x0, y0 = xd, yd
        shape = xd.shape
        target_x = xd.ravel()
        target_y = yd.ravel()
        x = x0.ravel().copy()
        y = y0.ravel().copy()
        fx, fy = self.distort(x, y)
        res_x, res_y = fx - target_x, fy - target_y
        err = res_x * res_x + res_y * res_y
        active = np.flatnonzero(np.isfinite(err))
        converged = np.zeros(x.size, dtype=bool)
        tol2 = tolerance * tolerance
        for _ in range(max_iterations):
            if active.size == 0:
                break
            done = err[active] <= tol2
            converged[active[done]] = True
            active = active[~done]
            if active.size == 0:
                break
            xa, ya = x[active], y[active]
            _, _, (a, b, c, e) = self.distort(xa, ya, jacobian=True)
            rx, ry = res_x[active], res_y[active]
            det = a * e - b * c
            with np.errstate(divide="ignore", invalid="ignore"):
                dx = (e * rx - b * ry) / det
                dy = (a * ry - c * rx) / det
            # Damped step: halve it (up to 7 times) where the residual would not decrease.
            step = np.ones(active.size)
            ea = err[active]
            tx, ty = target_x[active], target_y[active]
            for halving in range(8):
                new_x, new_y = xa - step * dx, ya - step * dy
                nfx, nfy = self.distort(new_x, new_y)
                nrx, nry = nfx - tx, nfy - ty
                nerr = nrx * nrx + nry * nry
                better = nerr < ea  # False for NaN
                if halving == 7 or better.all():
                    break
                step = np.where(better, step, 0.5 * step)
            idx = active[better]
            x[idx], y[idx] = new_x[better], new_y[better]
            res_x[idx], res_y[idx], err[idx] = nrx[better], nry[better], nerr[better]
            stalled = active[~better]
            # A point that cannot improve any more is converged if it is close enough, else failed.
            converged[stalled[err[stalled] <= 1e-20 + 1e4 * tol2]] = True
            active = active[better]
        converged[active[err[active] <= 1e4 * tol2]] = True
        failed = ~converged & np.isfinite(target_x) & np.isfinite(target_y)
        if failed.any():
            log.debug("undistortion did not converge for %d of %d points", failed.sum(), x.size)
        x[~converged] = np.nan
        y[~converged] = np.nan
        return x.reshape(shape), y.reshape(shape)

    @property
    def is_identity(self) -> bool:
        return (
            self.tilt is None
            and not self.rational
            and not self.prism
            and not np.any(self.k[:3] != 0.0)
            and not np.any(self.p != 0.0)
        )


def _lens(camera: Camera) -> LensModel:
    return LensModel.from_dist(camera.dist, camera.name)


def _check_points(points: np.ndarray, last: int, what: str) -> np.ndarray:
    points = np.asarray(points, dtype=np.float64)
    if points.ndim < 1 or points.shape[-1] != last:
        raise ValueError(f"{what} must have shape (..., {last}), got {points.shape}")
    return points


def _apply_K(K: np.ndarray, xd: np.ndarray, yd: np.ndarray) -> np.ndarray:
    u = K[0, 0] * xd + K[0, 1] * yd + K[0, 2]
    v = K[1, 1] * yd + K[1, 2]
    return np.stack([u, v], axis=-1)


def project(points: np.ndarray, camera: Camera) -> np.ndarray:
    """Project world points to raw (distorted) pixels.

    points: (..., 3) world (mm). Returns (..., 2) pixels; NaN for NaN input or points with Z_c <= 0.
    """
    points = _check_points(points, 3, "points")
    pc = camera.to_camera(points)
    z = pc[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_z = np.where(z > 0.0, 1.0 / z, np.nan)
    x = pc[..., 0] * inv_z
    y = pc[..., 1] * inv_z
    xd, yd = _lens(camera).distort(x, y)
    return _apply_K(camera.K, xd, yd)


def project_with_jacobian(points: np.ndarray, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """Project world points and return the analytic Jacobian through the full lens model.

    points: (N, 3) world (any leading shape is accepted). Returns pixels (N, 2) and
    d pixel / d world point (N, 2, 3). NaN for NaN input or points with Z_c <= 0.
    """
    points = _check_points(points, 3, "points")
    K, R = camera.K, camera.R
    pc = camera.to_camera(points)
    z = pc[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_z = np.where(z > 0.0, 1.0 / z, np.nan)
    x = pc[..., 0] * inv_z
    y = pc[..., 1] * inv_z
    xd, yd, (a, b, c, e) = _lens(camera).distort(x, y, jacobian=True)
    pixels = _apply_K(K, xd, yd)
    # d pixel / d (x', y'): K[:2, :2] @ [[a, b], [c, e]]
    fx, s, fy = K[0, 0], K[0, 1], K[1, 1]
    du_dx = fx * a + s * c
    du_dy = fx * b + s * e
    dv_dx = fy * c
    dv_dy = fy * e
    # d (x', y') / d X_c = inv_z * [[1, 0, -x], [0, 1, -y]];  d X_c / d X_world = R
    # d pixel / d X_c (2 x 3):
    j_c = np.empty(points.shape[:-1] + (2, 3))
    j_c[..., 0, 0] = du_dx * inv_z
    j_c[..., 0, 1] = du_dy * inv_z
    j_c[..., 0, 2] = -(du_dx * x + du_dy * y) * inv_z
    j_c[..., 1, 0] = dv_dx * inv_z
    j_c[..., 1, 1] = dv_dy * inv_z
    j_c[..., 1, 2] = -(dv_dx * x + dv_dy * y) * inv_z
    jacobian = j_c @ R
    return pixels, jacobian


def undistort_normalized(pixels: np.ndarray, camera: Camera) -> np.ndarray:
    """Raw pixels (..., 2) -> ideal normalised image coordinates (..., 2) (x', y' = X_c/Z_c, Y_c/Z_c).

    NaN for NaN input or where the lens model cannot be inverted (far outside the calibrated field).
    """
    pixels = _check_points(pixels, 2, "pixels")
    K = camera.K
    fx, s, cx, fy, cy = K[0, 0], K[0, 1], K[0, 2], K[1, 1], K[1, 2]
    yd = (pixels[..., 1] - cy) / fy
    xd = (pixels[..., 0] - cx - s * yd) / fx
    x, y = _lens(camera).undistort(xd, yd)
    return np.stack([x, y], axis=-1)


def undistort_pixels(pixels: np.ndarray, camera: Camera) -> np.ndarray:
    """Raw (distorted) pixels (..., 2) -> ideal pinhole pixels (..., 2) with the same K.

    Equivalent to ``cv2.undistortPoints(pixels, K, dist, P=K)`` but solved to ~1e-14 in normalised units by
    damped Newton iterations, so it stays exact in strongly distorted image corners.
    """
    xy = undistort_normalized(pixels, camera)
    return _apply_K(camera.K, xy[..., 0], xy[..., 1])


def normalized_rays(pixels: np.ndarray, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """Viewing rays of raw pixels in the world frame.

    pixels: (..., 2). Returns (origin (3,), directions (..., 3) unit vectors in world coordinates).
    """
    xy = undistort_normalized(pixels, camera)
    d_cam = np.concatenate([xy, np.ones(xy.shape[:-1] + (1,))], axis=-1)
    d_world = d_cam @ camera.R  # R^T d for row vectors
    d_world /= np.linalg.norm(d_world, axis=-1, keepdims=True)
    return camera.center, d_world
