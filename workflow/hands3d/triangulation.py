"""Multi-view triangulation: confidence-weighted DLT, then batched robust Levenberg-Marquardt refinement.

Every function works on all N points at once (N = landmarks x frames x hands); the only Python loops run over
cameras (V, a handful) and solver iterations (a dozen), never over points.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hands3d.camera import Camera
from hands3d.projection import project, project_with_jacobian, undistort_pixels

log = logging.getLogger(__name__)

LOSSES = ("linear", "soft_l1", "huber", "cauchy")
# Robust losses: the Newton curvature along a view's residual, rho' + 2 rho'' z, is not allowed below this
# fraction of rho'. Near the optimum (small z) the full second-order term gives quadratic convergence; far
# from it the loss is L1-like, the unclamped curvature ~0 would overshoot, and the IRLS curvature rho' is
# the better model (every view's error shrinks together).
MIN_CURVATURE_RATIO = 0.7

__all__ = [
    "LOSSES",
    "TriangulationResult",
    "triangulate",
    "triangulate_dlt",
    "refine_points",
    "reprojection_errors",
]


@dataclass(frozen=True)
class TriangulationResult:
    """Triangulated points and their quality.

    points: (N, 3) world (mm), NaN where fewer than two views were used.
    reprojection_error_px: (N,) weight-averaged Euclidean reprojection error over the views used, NaN if none.
    view_errors_px: (N, V) per-view Euclidean reprojection error, NaN where the view was not used.
    views_used: (N, V) bool.
    n_views: (N,) int, number of views used (0 or 1 when the point could not be triangulated: the number of
        views that saw it).
    """

    points: np.ndarray
    reprojection_error_px: np.ndarray
    view_errors_px: np.ndarray
    views_used: np.ndarray
    n_views: np.ndarray


# ---------------------------------------------------------------------------------------------- input checks
def _check_inputs(
    pixels: np.ndarray, weights: np.ndarray | None, n_cameras: int, what: str = "pixels"
) -> tuple[np.ndarray, np.ndarray]:
    """Validate shapes; return float64 pixels (N, V, 2) and weights (N, V) with 0 for every unused view."""
    pixels = np.asarray(pixels, dtype=np.float64)
    if pixels.ndim != 3 or pixels.shape[2] != 2:
        raise ValueError(f"{what} must have shape (N, V, 2), got {pixels.shape}")
    if pixels.shape[1] != n_cameras:
        raise ValueError(f"{what} has {pixels.shape[1]} views but {n_cameras} cameras/projections were given")
    if weights is None:
        weights = np.ones(pixels.shape[:2])
    weights = np.asarray(weights, dtype=np.float64)
    if weights.shape != pixels.shape[:2]:
        raise ValueError(f"weights must have shape {pixels.shape[:2]} (N, V), got {weights.shape}")
    finite = np.isfinite(weights)
    if np.any(weights[finite] < 0.0):
        raise ValueError("weights must be >= 0 (0 or NaN marks an unused view)")
    usable = finite & (weights > 0.0) & np.isfinite(pixels).all(axis=2)
    weights = np.where(usable, weights, 0.0)
    return pixels, weights


def _check_cameras(cameras: Sequence[Camera]) -> list[Camera]:
    cameras = list(cameras)
    if len(cameras) < 2:
        raise ValueError(f"triangulation needs at least 2 cameras, got {len(cameras)}")
    for camera in cameras:
        if not isinstance(camera, Camera):
            raise TypeError(f"cameras must be hands3d.camera.Camera instances, got {type(camera).__name__}")
    return cameras


# ---------------------------------------------------------------------------------------------- DLT
def _image_normalisation(P: np.ndarray) -> np.ndarray:
    """(3, 3) similarity taking the pixels of projection P to O(1) coordinates centred on its principal point.

    With P[:, :3] = lambda K R, the principal point is (m1 . m3, m2 . m3) / |m3|^2 and the focal lengths are
    |m_i - c_i m3| / |m3| (m_i the rows of P[:, :3]).
    """
    m = P[:, :3]
    n3 = float(m[2] @ m[2])
    if not np.isfinite(n3) or n3 <= 0.0:
        return np.eye(3)
    cx, cy = (m[0] @ m[2]) / n3, (m[1] @ m[2]) / n3
    fx = np.linalg.norm(m[0] - cx * m[2]) / np.sqrt(n3)
    fy = np.linalg.norm(m[1] - cy * m[2]) / np.sqrt(n3)
    f = 0.5 * (fx + fy)
    if not np.isfinite(f) or f <= 0.0:
        return np.eye(3)
    return np.array([[1.0 / f, 0.0, -cx / f], [0.0, 1.0 / f, -cy / f], [0.0, 0.0, 1.0]])


def triangulate_dlt(points: np.ndarray, weights: np.ndarray | None, projections: np.ndarray) -> np.ndarray:
    """Confidence-weighted linear triangulation (DLT, Hartley & Zisserman 2nd ed. §12.2).

    points: (N, V, 2) undistorted (pinhole) pixels, NaN where view v did not see point n.
    weights: (N, V) in [0, 1] (0 or NaN = unused), or None for equal weights.
    projections: (V, 3, 4) pinhole projection matrices K [R | T].
    Returns (N, 3) world points; NaN where fewer than two views saw the point.

    Conditioning (H&Z §4.4.4): per view, pixels are centred on the principal point and divided by the focal
    length (both read from P), and the world is centred and scaled on the camera centres.
    Each view's two rows are normalised to unit norm before weighting, so a view's influence is set
    by its weight alone. Solved for all N at once from the normal equations A^T A (N, 4, 4).
    """
    projections = np.asarray(projections, dtype=np.float64)
    if projections.ndim != 3 or projections.shape[1:] != (3, 4):
        raise ValueError(f"projections must have shape (V, 3, 4), got {projections.shape}")
    n_views_total = projections.shape[0]
    points, weights = _check_inputs(points, weights, n_views_total, what="points")
    n = points.shape[0]
    result = np.full((n, 3), np.nan)
    used = weights > 0.0
    count = used.sum(axis=1)
    ok = count >= 2
    if not ok.any():
        return result

    # World normalisation: centre and scale on the camera centres (scene-independent, well-conditioned).
    centers = []
    for P in projections:
        _, _, vt = np.linalg.svd(P)
        c = vt[-1]
        centers.append(c[:3] / c[3] if abs(c[3]) > 1e-12 else np.zeros(3))
    centers = np.asarray(centers)
    origin = centers.mean(axis=0)
    scale = max(float(np.sqrt(((centers - origin) ** 2).sum(axis=1).mean())), 1e-9)
    world = np.eye(4)
    world[:3, :3] *= scale
    world[:3, 3] = origin

    pts = points[ok]
    w = weights[ok]
    m = pts.shape[0]
    ata = np.zeros((m, 4, 4))
    for v in range(n_views_total):
        img = _image_normalisation(projections[v])
        Pn = img @ projections[v] @ world
        uv = np.where(used[ok, v, None], pts[:, v], 0.0) * img[0, 0] + img[:2, 2]
        # Rows: u P3 - P1 and v P3 - P2, shape (m, 2, 4).
        rows = uv[:, :, None] * Pn[2][None, None, :] - Pn[None, :2, :]
        norms = np.sqrt((rows * rows).sum(axis=2, keepdims=True))
        norms[norms == 0.0] = 1.0
        rows = rows * (w[:, v, None, None] / norms)
        ata += rows.transpose(0, 2, 1) @ rows
    # Minimise |A [X; 1]|^2 over the normalised X (the scene is never at infinity after world normalisation):
    # the 3x3 normal equations, solved in closed form for all points; the homogeneous eigen-solution is the
    # fallback for the rare ill-conditioned point.
    xyz_n = _solve_sym3(ata[:, :3, :3], -ata[:, :3, 3])
    bad = ~np.isfinite(xyz_n).all(axis=1) | (np.abs(xyz_n).max(axis=1) > 1e6)
    if bad.any():
        _, vecs = np.linalg.eigh(ata[bad])
        hb = vecs[:, :, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            xyz_n[bad] = hb[:, :3] / hb[:, 3:4]
    xyz = xyz_n * scale + origin
    result[ok] = xyz
    return result


# ---------------------------------------------------------------------------------------------- robust loss
def _loss(z: np.ndarray, loss: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """rho(z), rho'(z), rho''(z) for z = squared scaled residual (scipy.optimize.least_squares conventions)."""
    if loss == "linear":
        one = np.ones_like(z)
        return z, one, np.zeros_like(z)
    if loss == "soft_l1":
        t = 1.0 + z
        sq = np.sqrt(t)
        return 2.0 * (sq - 1.0), 1.0 / sq, -0.5 / (t * sq)
    if loss == "huber":
        small = z <= 1.0
        sq = np.sqrt(np.where(small, 1.0, z))
        return (
            np.where(small, z, 2.0 * sq - 1.0),
            np.where(small, 1.0, 1.0 / sq),
            np.where(small, 0.0, -0.5 / (sq * sq * sq)),
        )
    if loss == "cauchy":
        t = 1.0 + z
        return np.log1p(z), 1.0 / t, -1.0 / (t * t)
    raise ValueError(f"loss must be one of {LOSSES}, got {loss!r}")


def _project_all(
    points: np.ndarray, cameras: Sequence[Camera], jacobian: bool
) -> tuple[np.ndarray, np.ndarray | None]:
    """points (M, 3) -> pixels (M, V, 2) [and Jacobians (M, V, 2, 3)]."""
    m, v = points.shape[0], len(cameras)
    pixels = np.empty((m, v, 2))
    jac = np.empty((m, v, 2, 3)) if jacobian else None
    for i, camera in enumerate(cameras):
        if jacobian:
            pixels[:, i], jac[:, i] = project_with_jacobian(points, camera)
        else:
            pixels[:, i] = project(points, camera)
    return pixels, jac


def _solve_sym3(h: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Solve the batched symmetric 3x3 systems h x = g in closed form (adjugate). h: (M, 3, 3), g: (M, 3)."""
    a, b, c = h[:, 0, 0], h[:, 0, 1], h[:, 0, 2]
    d, e, f = h[:, 1, 1], h[:, 1, 2], h[:, 2, 2]
    c00 = d * f - e * e
    c01 = c * e - b * f
    c02 = b * e - c * d
    c11 = a * f - c * c
    c12 = b * c - a * e
    c22 = a * d - b * b
    det = a * c00 + b * c01 + c * c02
    g0, g1, g2 = g[:, 0], g[:, 1], g[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_det = 1.0 / det
        x = np.stack(
            [
                (c00 * g0 + c01 * g1 + c02 * g2) * inv_det,
                (c01 * g0 + c11 * g1 + c12 * g2) * inv_det,
                (c02 * g0 + c12 * g1 + c22 * g2) * inv_det,
            ],
            axis=1,
        )
    return x


def refine_points(
    initial: np.ndarray,
    pixels: np.ndarray,
    weights: np.ndarray | None,
    cameras: Sequence[Camera],
    *,
    loss: str = "soft_l1",
    loss_scale_px: float = 4.0,
    max_iterations: int = 15,
    tolerance_px: float = 1e-6,
) -> np.ndarray:
    """Refine 3D points by minimising the robust, confidence-weighted reprojection error through the lens model.

    initial: (N, 3) world starting points (e.g. from :func:`triangulate_dlt`); NaN rows stay NaN.
    pixels: (N, V, 2) raw distorted pixels, NaN where unseen. weights: (N, V) (0 or NaN = unused), None = equal.
    Each point is an independent 3-parameter problem minimising

        sum_v  w_v * s^2 * rho(|e_v|^2 / s^2),   e_v = project_v(X) - pixel_v,   s = loss_scale_px

    i.e. the robust loss acts on each view's Euclidean reprojection error. Loss "linear" is plain weighted least
    squares (identical to scipy.optimize.least_squares(method="lm") on residuals sqrt(w_v) e_v).
    Solved by batched Levenberg-Marquardt (Marquardt diagonal scaling) with IRLS weights rho'(z) plus the
    second-order loss term along each residual (so robust losses converge quadratically too); the 3x3 normal
    equations are solved in closed form for all points at once. A point is frozen once its step moves every
    reprojection by less than ``tolerance_px`` (or after ``max_iterations`` evaluations). Points with fewer than two usable
    views are returned unchanged. Returns (N, 3).
    """
    cameras = _check_cameras(cameras)
    initial = np.asarray(initial, dtype=np.float64)
    if initial.ndim != 2 or initial.shape[1] != 3:
        raise ValueError(f"initial must have shape (N, 3), got {initial.shape}")
    pixels, weights = _check_inputs(pixels, weights, len(cameras))
    if pixels.shape[0] != initial.shape[0]:
        raise ValueError(f"initial has {initial.shape[0]} points but pixels has {pixels.shape[0]}")
    if loss not in LOSSES:
        raise ValueError(f"loss must be one of {LOSSES}, got {loss!r}")
    if not loss_scale_px > 0.0:
        raise ValueError(f"loss_scale_px must be > 0, got {loss_scale_px}")
    out = initial.copy()
    active = np.flatnonzero(np.isfinite(initial).all(axis=1) & ((weights > 0.0).sum(axis=1) >= 2))
    if active.size == 0 or max_iterations <= 0:
        return out

    scale2 = float(loss_scale_px) ** 2
    obs = np.where(weights[..., None] > 0.0, pixels, 0.0)
    n_res = 2 * len(cameras)

    def evaluate(points: np.ndarray, idx: np.ndarray):
        """Residuals (M, 2V), Jacobians (M, 2V, 3), robust cost (M,) and IRLS weights (M, 2V) at points."""
        proj, jac = _project_all(points, cameras, True)
        w = weights[idx]
        used = w > 0.0
        res = proj - obs[idx]
        sq = (res * res).sum(axis=2)
        # A used view that projects to NaN (point behind that camera) makes the cost infinite.
        bad = (~np.isfinite(sq) & used).any(axis=1)
        sq = np.where(used, sq, 0.0)
        z = sq / scale2
        rho, drho, d2rho = _loss(z, loss)
        cost = (w * rho).sum(axis=1) * scale2
        cost[bad] = np.inf
        # Second-order term of the robust loss along each view's residual (Triggs et al. 2000, as scipy does):
        # per view the Gauss-Newton Hessian is w J^T (rho' I + 2 rho'' e e^T / s^2) J. The curvature along e,
        # rho' + 2 rho'' z, is clamped at MIN_CURVATURE_RATIO rho'.
        along = np.maximum(drho + 2.0 * d2rho * z, MIN_CURVATURE_RATIO * drho)
        with np.errstate(divide="ignore", invalid="ignore"):
            corr = np.where(sq > 0.0, w * (along - drho) / sq, 0.0)  # (M, V), <= 0
        omega = np.repeat(w * drho, 2, axis=1)
        corr = np.where(np.isfinite(corr), corr, 0.0)
        res = res.reshape(-1, n_res)
        jac = jac.reshape(-1, n_res, 3)
        if np.isnan(res.sum()) or np.isnan(jac.sum()):
            res = np.where(np.isfinite(res) & (omega > 0.0), res, 0.0)
            jac = np.where(np.isfinite(jac), jac, 0.0)
            omega = np.where(np.isfinite(omega), omega, 0.0)
        return res, jac, cost, omega, corr

    n_views = len(cameras)
    x = out[active]
    res, jac, cost, omega, corr = evaluate(x, active)
    lam = np.full(active.size, 1e-6)
    for _iteration in range(max_iterations):
        if active.size == 0:
            break
        # Gauss-Newton normal equations with IRLS weights rho' (plus the robust loss's second-order term),
        # Marquardt-damped with the diagonal of the IRLS part, which is positive whenever two views are used:
        # (J^T W J + C + lambda diag(J^T W J)) dx = -J^T W r.
        jw_t = (jac * omega[:, :, None]).transpose(0, 2, 1)  # (M, 3, 2V)
        hess = jw_t @ jac
        grad = (jw_t @ res[:, :, None])[:, :, 0]
        diag = hess[:, [0, 1, 2], [0, 1, 2]]
        if loss != "linear":
            jte = (jac * res[:, :, None]).reshape(-1, n_views, 2, 3).sum(axis=2)  # (M, V, 3) J_v^T e_v
            hess += (jte * corr[:, :, None]).transpose(0, 2, 1) @ jte
        damped = hess
        damped[:, [0, 1, 2], [0, 1, 2]] += lam[:, None] * np.maximum(diag, 1e-12)
        step = -_solve_sym3(damped, grad)
        step_ok = np.isfinite(step).all(axis=1)
        step[~step_ok] = 0.0
        # Largest predicted pixel motion (squared) of the step over the views used.
        motion = (jac @ step[:, :, None])[:, :, 0] * (omega > 0.0)
        motion = (motion * motion).reshape(-1, n_views, 2).sum(axis=2).max(axis=1)
        # Converged: a step that moves no reprojection by more than tolerance_px is taken without evaluating it.
        small = step_ok & (motion < tolerance_px * tolerance_px)
        if small.any():
            out[active[small]] = x[small] + step[small]
            keep = ~small
            active, x, res, jac, cost, omega, corr, lam, step, step_ok = (
                active[keep], x[keep], res[keep], jac[keep], cost[keep], omega[keep], corr[keep], lam[keep],
                step[keep], step_ok[keep],
            )
            if active.size == 0:
                break
        candidate = x + step
        c_res, c_jac, c_cost, c_omega, c_corr = evaluate(candidate, active)
        accept = (c_cost <= cost) & step_ok
        x[accept] = candidate[accept]
        res[accept] = c_res[accept]
        jac[accept] = c_jac[accept]
        cost[accept] = c_cost[accept]
        omega[accept] = c_omega[accept]
        corr[accept] = c_corr[accept]
        lam = np.where(accept, np.maximum(lam * 0.1, 1e-9), np.maximum(lam * 10.0, 1e-2))
        # Frozen when damping explodes (no descent direction left).
        stuck = lam > 1e8
        if stuck.any():
            out[active[stuck]] = x[stuck]
            keep = ~stuck
            active, x, res, jac, cost, omega, corr, lam = (
                active[keep], x[keep], res[keep], jac[keep], cost[keep], omega[keep], corr[keep], lam[keep]
            )
    if active.size:
        out[active] = x
        log.debug("refinement: %d points reached max_iterations=%d", active.size, max_iterations)
    return out


# ---------------------------------------------------------------------------------------------- errors
def reprojection_errors(
    points: np.ndarray, pixels: np.ndarray, used: np.ndarray, cameras: Sequence[Camera]
) -> np.ndarray:
    """Per-view Euclidean reprojection error (N, V) in pixels, NaN where not used or the point is NaN."""
    proj, _ = _project_all(np.asarray(points, dtype=np.float64), cameras, False)
    err = np.sqrt(((proj - pixels) ** 2).sum(axis=2))
    return np.where(used, err, np.nan)


def _summarise(points, pixels, weights, cameras) -> TriangulationResult:
    used_in = weights > 0.0
    valid = np.isfinite(points).all(axis=1)
    used = used_in & valid[:, None]
    errors = reprojection_errors(points, pixels, used, cameras)
    wsum = np.where(used, weights, 0.0).sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        mean = np.where(used, weights * np.nan_to_num(errors), 0.0).sum(axis=1) / wsum
    mean = np.where(valid, mean, np.nan)
    n_views = np.where(valid, used.sum(axis=1), used_in.sum(axis=1)).astype(np.int64)
    return TriangulationResult(
        points=points,
        reprojection_error_px=mean,
        view_errors_px=errors,
        views_used=used,
        n_views=n_views,
    )


def _solve(pixels, weights, cameras, projections, refine, loss, loss_scale_px, max_iterations):
    undistorted = np.empty_like(pixels)
    for v, camera in enumerate(cameras):
        undistorted[:, v] = undistort_pixels(pixels[:, v], camera)
    # Undistortion can fail (NaN) far outside the calibrated field: that view is then unused.
    weights = np.where(np.isfinite(undistorted).all(axis=2), weights, 0.0)
    points = triangulate_dlt(undistorted, weights, projections)
    if refine:
        points = refine_points(
            points, pixels, weights, cameras,
            loss=loss, loss_scale_px=loss_scale_px, max_iterations=max_iterations,
        )
    return points, weights


def triangulate(
    pixels: np.ndarray,
    weights: np.ndarray | None,
    cameras: Sequence[Camera],
    *,
    refine: bool = True,
    loss: str = "soft_l1",
    loss_scale_px: float = 4.0,
    max_iterations: int = 15,
    exclude_worst_view_px: float | None = None,
) -> TriangulationResult:
    """Triangulate N points seen by V calibrated cameras.

    pixels: (N, V, 2) raw distorted pixels, NaN where view v did not see point n.
    weights: (N, V) 2D confidences in [0, 1] (0 or NaN = unused), or None for equal weights.
    cameras: V cameras in the same order as the views.
    Undistorts every observation, runs the weighted DLT (:func:`triangulate_dlt`) and, when ``refine``,
    the robust Levenberg-Marquardt refinement through the full lens model (:func:`refine_points`).
    With ``exclude_worst_view_px``, points seen by >= 3 views whose weighted-mean reprojection error exceeds
    it lose their worst view and are triangulated again (once).
    """
    cameras = _check_cameras(cameras)
    pixels, weights = _check_inputs(pixels, weights, len(cameras))
    if loss not in LOSSES:
        raise ValueError(f"loss must be one of {LOSSES}, got {loss!r}")
    projections = np.stack([camera.projection for camera in cameras])
    points, weights = _solve(pixels, weights, cameras, projections, refine, loss, loss_scale_px, max_iterations)
    result = _summarise(points, pixels, weights, cameras)
    if exclude_worst_view_px is not None:
        redo = (result.n_views >= 3) & (result.reprojection_error_px > exclude_worst_view_px)
        if redo.any():
            idx = np.flatnonzero(redo)
            worst = np.nanargmax(result.view_errors_px[idx], axis=1)
            weights = weights.copy()
            weights[idx, worst] = 0.0
            new_points, _ = _solve(
                pixels[idx], weights[idx], cameras, projections, refine, loss, loss_scale_px, max_iterations
            )
            points = points.copy()
            points[idx] = new_points
            result = _summarise(points, pixels, weights, cameras)
            log.debug("excluded the worst view of %d points (> %.2f px)", idx.size, exclude_worst_view_px)
    return result
