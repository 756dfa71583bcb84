"""Bundle adjustment: the cameras refined from the points they see, with a guard against unconstrained changes.

The unknowns are the 3D points and, per camera, an increment of its pose (rotation vector w, centre C) and,
optionally, of its focal length (fx, skew and fy scaled by 1 + phi, the aspect ratio kept). The gauge is fixed
as a calibrated rig states it: camera 1 does not move, and camera 2's centre moves on the sphere around
camera 1's, so the baseline |C2 - C1| -- the rig's scale -- is kept. Each camera's increment is applied as

    R <- exp([w]x) R,   C <- C + dC,   K[0, 0], K[0, 1], K[1, 1] <- (1 + phi) K[...],   T = -R C.

The cost is the robust, confidence-weighted reprojection error through the full lens model, per view as in
:func:`hands3d.geometry.triangulation.refine_points`: sum w s^2 rho(|e|^2 / s^2). It is minimised by
Levenberg-Marquardt with IRLS weights; the normal equations are reduced to the camera parameters by the Schur
complement of the (N, 3, 3) point blocks, solved for all points at once, so a step costs O(N) however many
points there are. Every derivative is analytic: the point Jacobian of
:func:`hands3d.geometry.projection.project_columns`, turned into the pose's by the chain rule.

The guard keeps the cameras as given, with the reason, when the data do not constrain the change: too few
points, a reduced camera Hessian whose (diagonally scaled) condition number exceeds a bound (e.g. every point
on a line), or no decrease of the robust cost.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from hands3d.geometry.camera import Camera
from hands3d.geometry.projection import LensModel, project_columns
from hands3d.geometry.triangulation import MIN_CURVATURE_RATIO, robust_loss

log = logging.getLogger(__name__)

MODES = ("extrinsics", "extrinsics+focal")
#: per camera, the full increment: rotation vector (3, rad), centre (3, mm), relative focal change (1)
FULL = 7

__all__ = ["MODES", "BundleResult", "bundle_adjust", "camera_basis", "apply_increment", "residual_jacobians",
           "cross_rows", "inverse_3x3", "rotation_exp", "rotation_angle_deg"]


@dataclass(frozen=True)
class BundleResult:
    """The outcome of :func:`bundle_adjust`.

    cameras: the refined cameras, or the given ones when the guard refused.
    points: (N, 3) the points at the optimum (with the given cameras when refused: as given).
    accepted: whether the cameras were moved; reason: why not ("" when accepted).
    cost_before, cost_after: the robust cost at the start and at the optimum.
    condition: condition number of the diagonally scaled reduced camera Hessian at the optimum (inf when
        singular, NaN when not computed).
    iterations: Levenberg-Marquardt iterations run.
    """

    cameras: list[Camera]
    points: np.ndarray
    accepted: bool
    reason: str
    cost_before: float
    cost_after: float
    condition: float
    iterations: int


# ---------------------------------------------------------------------------------------------- rotations
def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def rotation_exp(omega: np.ndarray) -> np.ndarray:
    """(3, 3) rotation of the rotation vector `omega` (3,) (Rodrigues' formula)."""
    omega = np.asarray(omega, dtype=np.float64)
    theta = float(np.linalg.norm(omega))
    w = _skew(omega)
    if theta < 1e-8:
        return np.eye(3) + w + 0.5 * w @ w
    return np.eye(3) + np.sin(theta) / theta * w + (1.0 - np.cos(theta)) / theta**2 * w @ w


def rotation_angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """The angle (degrees) of the rotation taking (3, 3) rotation `a` to `b` (from its sine and cosine: exact
    for small angles too, where the arccos of the trace loses half the digits)."""
    m = b @ a.T
    sin = 0.5 * np.linalg.norm([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]])
    cos = 0.5 * (np.trace(m) - 1.0)
    return float(np.degrees(np.arctan2(sin, cos)))


# ---------------------------------------------------------------------------------------------- parameters
def camera_basis(cameras: Sequence[Camera], mode: str) -> list[np.ndarray]:
    """Per camera, the (7, P_v) map from its free parameters to its full increment (w, dC, phi).

    Camera 1: the focal only (with "extrinsics+focal"), or nothing. Camera 2: w, and dC in the plane
    tangent to the sphere of radius |C2 - C1| around C1 (2 parameters, mm). Every other camera: w and dC.
    """
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    focal = mode == "extrinsics+focal"
    out = []
    for v, camera in enumerate(cameras):
        columns = []
        if v > 0:
            columns += [np.eye(FULL)[:, i] for i in range(3)]
            if v == 1:
                direction = camera.center - cameras[0].center
                direction /= np.linalg.norm(direction)
                tangent = np.linalg.svd(direction[None, :])[2][1:]  # (2, 3) orthonormal, perpendicular
                for t in tangent:
                    columns.append(np.concatenate([np.zeros(3), t, [0.0]]))
            else:
                columns += [np.eye(FULL)[:, i] for i in range(3, 6)]
        if focal:
            columns.append(np.eye(FULL)[:, 6])
        out.append(np.stack(columns, axis=1) if columns else np.zeros((FULL, 0)))
    return out


def apply_increment(camera: Camera, increment: np.ndarray, anchor: np.ndarray | None = None,
                    radius: float | None = None) -> Camera:
    """`camera` moved by the full increment (7,) (w, dC, phi; module docstring). With `anchor` (3,) and
    `radius`, the new centre is put back on the sphere of that radius around `anchor` (the baseline kept)."""
    R = rotation_exp(increment[:3]) @ camera.R
    centre = camera.center + increment[3:6]
    if anchor is not None and radius is not None:
        offset = centre - anchor
        centre = anchor + radius * offset / np.linalg.norm(offset)
    K = camera.K.copy()
    K[0, 0] *= 1.0 + increment[6]
    K[0, 1] *= 1.0 + increment[6]
    K[1, 1] *= 1.0 + increment[6]
    return replace(camera, K=K, R=R, T=-R @ centre)


def _moved(cameras: Sequence[Camera], bases: Sequence[np.ndarray], step: np.ndarray) -> list[Camera]:
    """The cameras moved by the stacked free parameters `step` (P,)."""
    out, start = [], 0
    radius = float(np.linalg.norm(cameras[1].center - cameras[0].center))
    for v, (camera, basis) in enumerate(zip(cameras, bases)):
        part = step[start:start + basis.shape[1]]
        start += basis.shape[1]
        if not part.size:
            out.append(camera)
            continue
        anchor = cameras[0].center if v == 1 else None
        out.append(apply_increment(camera, basis @ part, anchor, radius if v == 1 else None))
    return out


# ---------------------------------------------------------------------------------------------- derivatives
def residual_jacobians(points: np.ndarray, pixels: np.ndarray, cameras: Sequence[Camera],
                       lenses: Sequence[LensModel] | None = None
                       ) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """Reprojection residuals and their analytic Jacobians at zero increment.

    points: (N, 3) world; pixels: (N, V, 2) observed raw pixels (NaN: unseen). Returns residuals (N, V, 2)
    (projection - observation), d residual / d point (N, V, 2, 3), and per camera v d residual_v / d full
    increment (N, 2, 7) (w, dC, phi). NaN where a view is unseen or the point is behind the camera.
    """
    lenses = lenses or [LensModel.from_dist(c.dist, c.name) for c in cameras]
    n, n_views = points.shape[0], len(cameras)
    residuals = np.empty((n, n_views, 2))
    d_point = np.empty((n, n_views, 2, 3))
    d_camera = []
    for v, (camera, lens) in enumerate(zip(cameras, lenses)):
        u, w, du, dw = project_columns(points.T, camera, lens)
        residuals[:, v, 0], residuals[:, v, 1] = u - pixels[:, v, 0], w - pixels[:, v, 1]
        grad_world = np.stack([du.T, dw.T], axis=1)  # (N, 2, 3)
        d_point[:, v] = grad_world
        grad_camera = grad_world @ camera.R.T  # d pixel / d camera-frame point, (N, 2, 3)
        x_cam = camera.to_camera(points)  # (N, 3)
        full = np.empty((n, 2, FULL))
        # x_c = exp([w]x) R (X - C): d x_c / d w = -[x_c]x, so d pixel / d w = x_c x (d pixel / d x_c)
        full[:, :, 0] = x_cam[:, 1, None] * grad_camera[:, :, 2] - x_cam[:, 2, None] * grad_camera[:, :, 1]
        full[:, :, 1] = x_cam[:, 2, None] * grad_camera[:, :, 0] - x_cam[:, 0, None] * grad_camera[:, :, 2]
        full[:, :, 2] = x_cam[:, 0, None] * grad_camera[:, :, 1] - x_cam[:, 1, None] * grad_camera[:, :, 0]
        full[:, :, 3:6] = -grad_world  # d x_c / dC = -R
        full[:, 0, 6] = u - camera.K[0, 2]
        full[:, 1, 6] = w - camera.K[1, 2]
        d_camera.append(full)
    return residuals, d_point, d_camera


# ---------------------------------------------------------------------------------------------- cost
def _cost(residuals: np.ndarray, weights: np.ndarray, loss: str, scale: float
          ) -> tuple[float, np.ndarray, np.ndarray]:
    """Robust cost, IRLS weights (N, V) and the loss's second-order correction (N, V) of residuals (N, V, 2);
    inf when a used view is NaN.

    Per view the Gauss-Newton Hessian is w J^T (rho' I + 2 rho'' e e^T / s^2) J (Triggs et al. 2000), its
    curvature along e clamped at MIN_CURVATURE_RATIO rho' as in the triangulation: the correction is the
    coefficient of J^T e e^T J.
    """
    sq = (residuals**2).sum(axis=-1)
    used = weights > 0.0
    if (used & ~np.isfinite(sq)).any():
        return float("inf"), np.zeros_like(weights), np.zeros_like(weights)
    sq = np.where(used, sq, 0.0)
    z = sq / scale**2
    rho, drho, d2rho = robust_loss(z, loss)
    along = np.maximum(drho + 2.0 * d2rho * z, MIN_CURVATURE_RATIO * drho)
    with np.errstate(divide="ignore", invalid="ignore"):
        correction = np.where(sq > 0.0, weights * (along - drho) / sq, 0.0)
    return float((weights * rho).sum() * scale**2), weights * drho, correction


def _normal_equations(d_point: np.ndarray, d_camera: list[np.ndarray], bases: Sequence[np.ndarray],
                      residuals: np.ndarray, omega: np.ndarray, correction: np.ndarray):
    """Gauss-Newton blocks with IRLS weights `omega` (N, V) and the loss's `correction` (N, V) (:func:`_cost`):
    Hpp (N, 3, 3), Hpc (N, 3, P), Hcc (P, P), gp (N, 3), gc (P,). (Batched matrix products, not einsum: the
    same sums, several times faster.)"""
    sizes = [b.shape[1] for b in bases]
    n, n_views = d_point.shape[:2]
    n_params = sum(sizes)
    e = np.nan_to_num(residuals)
    jpe = (e[:, :, None, :] @ d_point)[:, :, 0]  # J_p^T e per view, (N, V, 3)
    stacked = d_point.reshape(n, 2 * n_views, 3)
    weighted = stacked * np.repeat(omega, 2, axis=1)[:, :, None]
    hpp = weighted.transpose(0, 2, 1) @ stacked + (jpe * correction[:, :, None]).transpose(0, 2, 1) @ jpe
    gp = (omega[:, :, None] * jpe).sum(axis=1)
    hpc = np.zeros((n, 3, n_params))
    hcc = np.zeros((n_params, n_params))
    gc = np.zeros(n_params)
    start = 0
    for v, (basis, size) in enumerate(zip(bases, sizes)):
        if size:
            jc = d_camera[v] @ basis  # (N, 2, P_v)
            jce = (e[:, v, None, :] @ jc)[:, 0]  # (N, P_v)
            block = slice(start, start + size)
            wjp = d_point[:, v] * omega[:, v, None, None]  # (N, 2, 3)
            cjpe = jpe[:, v] * correction[:, v, None]  # (N, 3)
            hpc[:, :, block] = wjp.transpose(0, 2, 1) @ jc + cjpe[:, :, None] * jce[:, None, :]
            wjc = (jc * omega[:, v, None, None]).reshape(-1, size)
            hcc[block, block] = wjc.T @ jc.reshape(-1, size) + (jce * correction[:, v, None]).T @ jce
            gc[block] = omega[:, v] @ jce
        start += size
    return hpp, hpc, hcc, gp, gc


def inverse_3x3(m: np.ndarray) -> np.ndarray:
    """Inverses (N, 3, 3) of the matrices `m` (N, 3, 3) by their adjugates (cofactors from cross products of
    the rows): one vectorised pass, where np.linalg.inv runs LAPACK once per matrix. Raises LinAlgError when
    one is singular."""
    a, b, c = m[:, 0], m[:, 1], m[:, 2]
    cofactors = np.stack([cross_rows(b, c), cross_rows(c, a), cross_rows(a, b)], axis=2)  # columns of the adjugate
    det = np.einsum("ni,ni->n", a, cofactors[:, :, 0])
    if not (np.isfinite(det).all() and (det != 0.0).all()):
        raise np.linalg.LinAlgError("singular 3x3 point block")
    return cofactors / det[:, None, None]


def cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross products of (N, 3) arrays (np.cross without its axis shuffling)."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def _reduced(hpp: np.ndarray, hpc: np.ndarray, hcc: np.ndarray, gp: np.ndarray, gc: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Schur complement of the point blocks: (S (P, P), its right-hand side (P,), Hpp^-1 (N, 3, 3))."""
    inv = inverse_3x3(hpp)
    ihpc = inv @ hpc  # (N, 3, P)
    n_params = hpc.shape[2]
    schur = hcc - hpc.reshape(-1, n_params).T @ ihpc.reshape(-1, n_params)
    rhs = -gc + (ihpc * gp[:, :, None]).sum(axis=(0, 1))
    return schur, rhs, inv


def scaled_condition(schur: np.ndarray) -> float:
    """Condition number of the reduced camera Hessian (P, P) scaled to unit diagonal; inf when singular."""
    d = np.sqrt(np.abs(np.diag(schur)))
    if not (d > 0.0).all():
        return float("inf")
    eig = np.linalg.eigvalsh(schur / d[:, None] / d[None, :])
    return float(eig[-1] / eig[0]) if eig[0] > 0.0 else float("inf")


# ---------------------------------------------------------------------------------------------- the solver
def bundle_adjust(points: np.ndarray, pixels: np.ndarray, weights: np.ndarray, cameras: Sequence[Camera], *,
                  mode: str = "extrinsics", loss: str = "soft_l1", loss_scale_px: float = 2.0,
                  max_iterations: int = 50, min_points: int = 50, max_condition: float = 1e10,
                  min_improvement: float = 0.0, tolerance: float = 1e-12) -> BundleResult:
    """Refine `cameras` and `points` together (module docstring).

    points: (N, 3) world starting points (e.g. triangulated with `cameras`), every row finite.
    pixels: (N, V, 2) raw pixels, NaN where unseen; weights: (N, V) confidences, 0 where unused; every point
    seen by at least two views. mode: "extrinsics" or "extrinsics+focal". The guard refuses with fewer than
    `min_points` points, a scaled condition number above `max_condition`, or a robust cost that did not fall
    by at least the fraction `min_improvement`. Iterations stop when a step changes the cost by less than
    the relative `tolerance`.
    """
    cameras = list(cameras)
    points = np.asarray(points, dtype=np.float64)
    weights = np.where(np.isfinite(pixels).all(axis=-1), np.nan_to_num(np.asarray(weights, float)), 0.0)
    if len(cameras) < 2:
        raise ValueError(f"bundle adjustment needs at least 2 cameras, got {len(cameras)}")
    bases = camera_basis(cameras, mode)
    lenses = [LensModel.from_dist(c.dist, c.name) for c in cameras]

    def refused(reason: str, cost: float, condition: float = float("nan"), iterations: int = 0) -> BundleResult:
        log.info("calibration kept: %s", reason)
        return BundleResult(cameras, points, False, reason, cost, cost, condition, iterations)

    usable = np.isfinite(points).all(axis=1) & ((weights > 0.0).sum(axis=1) >= 2)
    if int(usable.sum()) < min_points:
        return refused(f"too few points: {int(usable.sum())} seen by two or more views, {min_points} needed",
                       float("nan"))
    if usable.size != int(usable.sum()):
        raise ValueError("every point must be finite and seen by at least two views")
    res, d_point, d_camera = residual_jacobians(points, pixels, cameras, lenses)
    cost, omega, correction = _cost(res, weights, loss, loss_scale_px)
    start_cost = cost
    current, x = cameras, points
    lam, iterations = 1e-4, 0
    blocks = None  # the normal equations at the current estimate: kept over a rejected step, only lam changes
    for iterations in range(1, max_iterations + 1):
        if blocks is None:
            blocks = _normal_equations(d_point, d_camera, bases, res, omega, correction)
        hpp, hpc, hcc, gp, gc = blocks
        damp_p = lam * np.einsum("nii->ni", hpp)
        hpp_d = hpp + damp_p[:, :, None] * np.eye(3)
        schur, rhs, inv = _reduced(hpp_d, hpc, hcc + lam * np.diag(np.diag(hcc)), gp, gc)
        step_c = np.linalg.solve(schur, rhs)
        step_p = -np.einsum("nij,nj->ni", inv, gp + hpc @ step_c)
        candidate, x_new = _moved(current, bases, step_c), x + step_p
        c_res, c_dp, c_dc = residual_jacobians(x_new, pixels, candidate, lenses)
        c_cost, c_omega, c_correction = _cost(c_res, weights, loss, loss_scale_px)
        if c_cost <= cost:
            converged = cost - c_cost <= tolerance * max(cost, 1e-300)
            current, x, res, d_point, d_camera = candidate, x_new, c_res, c_dp, c_dc
            omega, correction = c_omega, c_correction
            cost, lam = c_cost, max(lam * 0.1, 1e-12)
            blocks = None
            if converged:
                break
        else:
            lam *= 10.0
            if lam > 1e10:
                break
    hpp, hpc, hcc, gp, gc = blocks or _normal_equations(d_point, d_camera, bases, res, omega, correction)
    try:
        condition = scaled_condition(_reduced(hpp, hpc, hcc, gp, gc)[0])
    except np.linalg.LinAlgError:
        condition = float("inf")
    log.info("bundle adjustment: %d points, cost %.6g -> %.6g in %d iterations, condition %.3g", len(x),
             start_cost, cost, iterations, condition)
    if not condition <= max_condition:
        return refused(f"poorly constrained: condition number {condition:.3g} of the camera parameters exceeds "
                       f"{max_condition:.3g}", start_cost, condition, iterations)
    if not cost < start_cost * (1.0 - min_improvement):
        return refused(f"no improvement: robust cost {start_cost:.6g} -> {cost:.6g}", start_cost, condition,
                       iterations)
    return BundleResult(current, x, True, "", start_cost, cost, condition, iterations)
