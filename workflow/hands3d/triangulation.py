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
    """(3, 3) similarity taking the pixels of projection P to O(1) coordinates centred on its principal point."""
    from scipy.linalg import rq

    k, _ = rq(P[:, :3])
    k = k / k[2, 2]
    f = 0.5 * (abs(k[0, 0]) + abs(k[1, 1]))
    if not np.isfinite(f) or f <= 0.0:
        return np.eye(3)
    return np.array([[1.0 / f, 0.0, -k[0, 2] / f], [0.0, 1.0 / f, -k[1, 2] / f], [0.0, 0.0, 1.0]])


def triangulate_dlt(points: np.ndarray, weights: np.ndarray | None, projections: np.ndarray) -> np.ndarray:
    """Confidence-weighted linear triangulation (DLT, Hartley & Zisserman 2nd ed. §12.2).

    points: (N, V, 2) undistorted (pinhole) pixels, NaN where view v did not see point n.
    weights: (N, V) in [0, 1] (0 or NaN = unused), or None for equal weights.
    projections: (V, 3, 4) pinhole projection matrices K [R | T].
    Returns (N, 3) world points; NaN where fewer than two views saw the point.

    Conditioning (H&Z §4.4.4): per view, pixels are centred on the principal point and divided by the focal
    length (both read from P by RQ decomposition), and the world is centred and scaled on the camera centres.
    Each view's two rows are normalised to unit norm before weighting, so a view's influence is set
    by its weight alone. Solved for all N at once with a batched eigen-decomposition of A^T A (N, 4, 4).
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
        ata += np.einsum("mri,mrj->mij", rows, rows)
    _, vecs = np.linalg.eigh(ata)
    h = vecs[:, :, 0]  # eigenvector of the smallest eigenvalue
    h = h @ world.T
    with np.errstate(divide="ignore", invalid="ignore"):
        xyz = h[:, :3] / h[:, 3:4]
    result[ok] = xyz
    return result


# ---------------------------------------------------------------------------------------------- robust loss
def _loss_rho_and_weight(z: np.ndarray, loss: str) -> tuple[np.ndarray, np.ndarray]:
    """rho(z) and rho'(z) for z = squared scaled residual (scipy.optimize.least_squares conventions)."""
    if loss == "linear":
        return z, np.ones_like(z)
    if loss == "soft_l1":
        t = np.sqrt(1.0 + z)
        return 2.0 * (t - 1.0), 1.0 / t
    if loss == "huber":
        small = z <= 1.0
        sq = np.sqrt(np.where(small, 1.0, z))
        return np.where(small, z, 2.0 * sq - 1.0), np.where(small, 1.0, 1.0 / sq)
    if loss == "cauchy":
        return np.log1p(z), 1.0 / (1.0 + z)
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
    Solved by batched Levenberg-Marquardt (Marquardt diagonal scaling) with IRLS weights rho'(z); the 3x3 normal
    equations are solved in closed form for all points at once. A point is frozen once its step moves every
    reprojection by less than ``tolerance_px`` (or after ``max_iterations``). Points with fewer than two usable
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

    def evaluate(points: np.ndarray, idx: np.ndarray, jacobian: bool):
        proj, jac = _project_all(points, cameras, jacobian)
        w = weights[idx]
        res = proj - obs[idx]
        sq = (res * res).sum(axis=2)
        # A used view that projects to NaN (behind the camera) makes the candidate invalid.
        bad = ~np.isfinite(sq) & (w > 0.0)
        sq = np.where(w > 0.0, sq, 0.0)
        rho, drho = _loss_rho_and_weight(sq / scale2, loss)
        cost = (w * rho).sum(axis=1) * scale2
        cost[bad.any(axis=1)] = np.inf
        return res, cost, w * drho, jac

    x = out[active]
    res, cost, irls, jac = evaluate(x, active, True)
    lam = np.full(active.size, 1e-3)
    for _iteration in range(max_iterations):
        if active.size == 0:
            break
        # Gauss-Newton normal equations with IRLS weights (first-order IRLS model of the robust loss).
        jw = jac * irls[:, :, None, None]
        jw = np.where(np.isfinite(jw), jw, 0.0)
        jac0 = np.where(np.isfinite(jac), jac, 0.0)
        res0 = np.where(np.isfinite(res), res, 0.0)
        hess = np.einsum("mvki,mvkj->mij", jw, jac0)
        grad = np.einsum("mvki,mvk->mi", jw, res0)
        diag = hess[:, [0, 1, 2], [0, 1, 2]]
        damped = hess.copy()
        damped[:, [0, 1, 2], [0, 1, 2]] += lam[:, None] * np.maximum(diag, 1e-12)
        step = -_solve_sym3(damped, grad)
        candidate = x + step
        c_res, c_cost, c_irls, c_jac = evaluate(candidate, active, True)
        accept = c_cost <= cost
        accept &= np.isfinite(step).all(axis=1)
        # Predicted pixel motion of the step in every used view.
        motion = np.einsum("mvki,mi->mvk", jac0, np.where(np.isfinite(step), step, 0.0))
        motion = np.sqrt((motion * motion).sum(axis=2)).max(axis=1)
        x = np.where(accept[:, None], candidate, x)
        res = np.where(accept[:, None, None], c_res, res)
        cost = np.where(accept, c_cost, cost)
        irls = np.where(accept[:, None], c_irls, irls)
        jac = np.where(accept[:, None, None, None], c_jac, jac)
        lam = np.where(accept, np.maximum(lam * 0.1, 1e-9), lam * 10.0)
        # Converged when the step moves no reprojection by more than tolerance_px (accepted or not: the
        # step is then negligible either way); frozen when damping explodes (no descent possible).
        done = (motion < tolerance_px) | (lam > 1e8)
        if done.any():
            out[active[done]] = x[done]
            keep = ~done
            active, x, res, cost, irls, jac, lam = (
                active[keep], x[keep], res[keep], cost[keep], irls[keep], jac[keep], lam[keep]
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
