"""A camera's pose change from the epipolar geometry of a window of frames, and a change-point test over windows.

**The pose change.** Camera v's viewing rays are compared with the reference camera 0's, which does not move.
A landmark seen by both lies on the epipolar plane through the baseline b (unit, camera 0 to camera v) and
camera 0's ray d0; its normal is n = b x d0 / |b x d0|. Camera v's world ray dv leaves that plane by the
angle asin(n . dv); times camera v's focal length that is a residual in pixels, r = f n . dv, with no 3D point
to solve for. Camera v turned by w (its world-to-camera rotation R <- exp([w]x) R, as
:func:`hands3d.geometry.refinement.apply_increment` applies it) sees its rays turned by -u in the world,
u = R^T w; with ``translation=True`` the baseline direction turns too (the centre moves on the sphere around
camera 0: the baseline length, the rig's scale, is kept). The increment is found by robust Gauss-Newton (IRLS,
step halving; Newton's steps with the loss's curvature, floored at STEP_CURVATURE) on
sum c s^2 rho(r^2 / s^2).

**Its uncertainty** is the robust sandwich (H^-1 M H^-1) of that M-estimator: H the Gauss-Newton Hessian with
the loss's curvature along the residual, M the outer products of the score summed per cluster (a frame: the
landmarks of one frame share its detection errors), times C / (C - 1) for C clusters. It scales with the
residuals themselves, so exact data give 0.

**The change-point test** (:func:`change_point`) compares, per camera, the windows' rotation estimates with one
constant rotation, a step (two constant segments, the windows that straddle the split left out) and a linear
trend, by chi-square with each window's covariance (plus a floor); the residual chi-square of the better
alternative, over its degrees of freedom, scales the statistics when the windows scatter more than their
covariances say (over-dispersion, e.g. landmark biases that change with the hand's pose).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hands3d.geometry.refinement import cross_rows, rotation_exp
from hands3d.geometry.triangulation import robust_loss

#: the Newton steps' curvature along a residual, at least this fraction of the IRLS weight (a loss whose
#: curvature vanishes or turns negative far out, huber or cauchy, still gives a positive definite step)
STEP_CURVATURE = 0.05

__all__ = ["PoseChange", "rotation_log", "epipolar_normals", "fit_pose_change", "frame_costs", "ChangePoint",
           "change_point", "localise"]


def rotation_log(R: np.ndarray) -> np.ndarray:
    """(3,) rotation vector of the (3, 3) rotation `R` (exact for small angles)."""
    v = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    sin = float(np.linalg.norm(v))
    angle = float(np.arctan2(sin, 0.5 * (np.trace(R) - 1.0)))
    return v * (angle / sin) if sin > 0.0 else v


def _tangent(b: np.ndarray) -> np.ndarray:
    """(3, 2) orthonormal basis of the plane perpendicular to the unit vector `b` (3,)."""
    return np.linalg.svd(b[None, :])[2][1:].T


def epipolar_normals(baseline: np.ndarray, d0: np.ndarray) -> np.ndarray:
    """(N, 3) unit normals of the epipolar planes through `baseline` (3,) and the rays `d0` (N, 3)."""
    m = cross_rows(np.broadcast_to(baseline, d0.shape), d0)
    return m / np.linalg.norm(m, axis=-1, keepdims=True)


@dataclass(frozen=True)
class PoseChange:
    """The outcome of :func:`fit_pose_change`.

    rotation: (3,) w, rad, in the moving camera's own frame (R <- exp([w]x) R).
    rotation_cov: (3, 3) its covariance, rad^2.
    centre: (3,) centre change, world units (zeros without translation); centre_cov: (3, 3) its covariance.
    points: landmarks used; residual_px: their median absolute residual at the optimum; iterations.
    """

    rotation: np.ndarray
    rotation_cov: np.ndarray
    centre: np.ndarray
    centre_cov: np.ndarray
    points: int
    residual_px: float
    iterations: int


def _residuals(d0: np.ndarray, dv: np.ndarray, baseline: np.ndarray, Q: np.ndarray, focal: float,
               translation: bool) -> tuple[np.ndarray, np.ndarray]:
    """Residuals (N,) px and their Jacobian (N, 3 or 5) with respect to a left increment of the world ray
    rotation Q (rays Q dv) and, with translation, of the baseline direction in its tangent plane (per radian)."""
    rays = dv @ Q.T
    m = cross_rows(np.broadcast_to(baseline, d0.shape), d0)
    norm = np.linalg.norm(m, axis=-1)
    n = m / norm[:, None]
    r = focal * np.einsum("ni,ni->n", n, rays)
    # Q <- exp(-[e]x) Q: d r / d e = f (n x ray)
    jac = [focal * cross_rows(n, rays)]
    if translation:
        d_b = focal * (cross_rows(d0, rays) / norm[:, None]
                       - (r / focal)[:, None] * cross_rows(d0, n) / norm[:, None])
        jac.append(d_b @ _tangent(baseline))
    return r, np.concatenate(jac, axis=1)


def _robust(r: np.ndarray, weights: np.ndarray, loss: str, scale: float, min_curvature: float = 1e-3
            ) -> tuple[float, np.ndarray, np.ndarray]:
    """Cost, IRLS weights (N,) and the weights of the Hessian with the loss's curvature along r (N,), at least
    `min_curvature` times the IRLS weight (the covariance's bread: the curvature itself, unlike the
    triangulation's clamp at MIN_CURVATURE_RATIO, which would state too small a variance)."""
    z = r**2 / scale**2
    rho, drho, d2rho = robust_loss(z, loss)
    along = np.maximum(drho + 2.0 * d2rho * z, min_curvature * drho)
    return float((weights * rho).sum() * scale**2), weights * drho, weights * along


def fit_pose_change(d0: np.ndarray, dv: np.ndarray, weights: np.ndarray, clusters: np.ndarray,
                    baseline: np.ndarray, focal: float, *, translation: bool = False, loss: str = "soft_l1",
                    loss_scale_px: float = 2.0, max_iterations: int = 20, R_v: np.ndarray | None = None,
                    tolerance: float = 1e-13, step_tolerance: float = 1e-10) -> PoseChange:
    """Camera v's pose change from the world rays of landmarks seen by it and by camera 0 (module docstring).

    d0, dv: (N, 3) unit world rays of camera 0 and camera v with the given calibration; weights: (N,) > 0;
    clusters: (N,) integer cluster of each landmark (its frame) for the covariance; baseline: (3,) camera v's
    centre minus camera 0's (world units); focal: camera v's focal length (px) turning angles into pixels;
    R_v: camera v's given world-to-camera rotation (3, 3), to express the rotation in its frame (identity:
    the world frame). Iterations stop when a step changes the cost by less than the relative `tolerance` or
    no parameter by more than `step_tolerance` (rad; 1e-10 rad: 6e-9 deg).
    """
    length = float(np.linalg.norm(baseline))
    b = baseline / length
    Q = np.eye(3)
    n_params = 5 if translation else 3
    r, jac = _residuals(d0, dv, b, Q, focal, translation)
    cost, omega, curvature = _robust(r, weights, loss, loss_scale_px, STEP_CURVATURE)
    iterations = 0
    for iterations in range(1, max_iterations + 1):
        # Newton's step with the loss's curvature along the residual: quadratic convergence where the IRLS
        # weights alone (or the triangulation's clamp of the curvature) converge linearly
        h = jac.T @ (curvature[:, None] * jac)
        step = -np.linalg.solve(h + 1e-12 * np.trace(h) * np.eye(n_params), jac.T @ (omega * r))
        for _ in range(30):
            Q_new = rotation_exp(-step[:3]) @ Q
            b_new = b
            if translation:
                b_new = b + _tangent(b) @ step[3:]
                b_new /= np.linalg.norm(b_new)
            r_new, jac_new = _residuals(d0, dv, b_new, Q_new, focal, translation)
            cost_new, omega_new, curvature_new = _robust(r_new, weights, loss, loss_scale_px, STEP_CURVATURE)
            if cost_new <= cost:
                break
            step = 0.5 * step
        else:
            break
        converged = cost - cost_new <= tolerance * max(cost, 1e-300) or np.abs(step).max() < step_tolerance
        Q, b, r, jac, cost, omega, curvature = Q_new, b_new, r_new, jac_new, cost_new, omega_new, curvature_new
        if converged:
            break
    _, omega, curvature = _robust(r, weights, loss, loss_scale_px)
    bread = np.linalg.pinv(jac.T @ (curvature[:, None] * jac))
    _, inverse = np.unique(clusters, return_inverse=True)
    n_clusters = int(inverse.max()) + 1 if inverse.size else 0
    scores = np.zeros((n_clusters, n_params))
    np.add.at(scores, inverse, (omega * r)[:, None] * jac)
    meat = scores.T @ scores * (n_clusters / max(n_clusters - 1, 1))
    cov = bread @ meat @ bread
    R_v = np.eye(3) if R_v is None else R_v
    u = -rotation_log(Q)  # rays turned by -u in the world: the camera by u (world frame)
    rotation, rotation_cov = R_v @ u, R_v @ cov[:3, :3] @ R_v.T
    centre, centre_cov = np.zeros(3), np.zeros((3, 3))
    if translation:
        centre = length * b - baseline
        tangent = _tangent(b) * length
        centre_cov = tangent @ cov[3:, 3:] @ tangent.T
    return PoseChange(rotation, rotation_cov, centre, centre_cov, int(len(r)),
                      float(np.median(np.abs(r))) if len(r) else float("nan"), iterations)


def frame_costs(d0: np.ndarray, dv: np.ndarray, weights: np.ndarray, baseline: np.ndarray, focal: float,
                rotation_world: np.ndarray, loss: str = "soft_l1", loss_scale_px: float = 2.0) -> np.ndarray:
    """Per landmark (N,) its robust cost w s^2 rho(r^2 / s^2) with camera v turned by the world-frame rotation
    vector `rotation_world` (3,) (u = R_v^T w; rays (N, 3) as :func:`fit_pose_change`)."""
    b = baseline / np.linalg.norm(baseline)
    r, _ = _residuals(d0, dv, b, rotation_exp(-rotation_world), focal, False)
    rho = robust_loss(r**2 / loss_scale_px**2, loss)[0]
    return weights * rho * loss_scale_px**2


def localise(frames: np.ndarray, before: np.ndarray, after: np.ndarray) -> int:
    """The first frame after the change: the split of `frames` (N,) minimising the costs `before` (N,) of the
    landmarks before it plus `after` (N,) of those from it on (candidates: the distinct frames but the first)."""
    order = np.unique(frames)
    if order.size < 2:
        return int(order[0]) if order.size else -1
    index = np.searchsorted(order, frames)
    per_before = np.bincount(index, before, minlength=order.size)
    per_after = np.bincount(index, after, minlength=order.size)
    # split at order[k]: frames order[:k] before, order[k:] after, k = 1 .. F-1
    total = np.cumsum(per_before)[:-1] + np.cumsum(per_after[::-1])[::-1][1:]
    return int(order[1 + int(np.argmin(total))])


@dataclass(frozen=True)
class ChangePoint:
    """The outcome of :func:`change_point` for one camera.

    detected: "bump", "drift" or "none". split: the first frame of the second segment (the candidate boundary
    of the best step; -1 when no step could be fitted); before, after: (3,) the segments' weighted mean
    rotations (the values' units); step: |after - before|; step_statistic: the step's likelihood ratio over
    the over-dispersion; trend: the linear trend's change from the first window's first frame to the last
    one's last; trend_statistic likewise; dispersion: the over-dispersion factor (>= 1); threshold.
    """

    detected: str
    split: int
    before: np.ndarray
    after: np.ndarray
    step: float
    step_statistic: float
    trend: float
    trend_statistic: float
    dispersion: float
    threshold: float


def _weighted_mean(values: np.ndarray, info: np.ndarray) -> tuple[np.ndarray, float]:
    """Weighted mean (D,) of `values` (K, D) with information matrices `info` (K, D, D), and its chi-square."""
    mean = np.linalg.solve(info.sum(axis=0), np.einsum("kij,kj->i", info, values))
    e = values - mean
    return mean, float(np.einsum("ki,kij,kj->", e, info, e))


def change_point(starts: np.ndarray, stops: np.ndarray, values: np.ndarray, covariances: np.ndarray, *,
                 floor: float, threshold: float, min_change: float, min_windows: int = 2) -> ChangePoint:
    """Step, trend or nothing in the per-window estimates (module docstring).

    starts, stops: (K,) each window's frames [start, stop); values: (K, D) its estimate (NaN: none);
    covariances: (K, D, D); floor: a standard deviation added to every window's (the values' units), so
    that exact data do not divide by zero; threshold: of the statistics (chi-square with D degrees of
    freedom under no change, before the scan over splits); min_change: the smallest step or trend reported;
    min_windows: windows wholly on each side of a split.
    """
    ok = np.isfinite(values).all(axis=1) & np.isfinite(covariances).all(axis=(1, 2))
    starts, stops, values, covariances = starts[ok], stops[ok], values[ok], covariances[ok]
    n, dim = values.shape if values.ndim == 2 else (0, 3)
    nan3 = np.full(dim, np.nan)
    if n < 2 * min_windows:
        return ChangePoint("none", -1, nan3, nan3, float("nan"), float("nan"), float("nan"), float("nan"),
                           float("nan"), threshold)
    info = np.linalg.inv(covariances + floor**2 * np.eye(dim))
    _, chi_none = _weighted_mean(values, info)
    # the linear trend: values = a + (t - t0) c, t the window's centre frame
    t = 0.5 * (starts + stops - 1)
    t = t - t.mean()
    design = np.concatenate([np.eye(dim)[None].repeat(n, 0), t[:, None, None] * np.eye(dim)[None]], axis=2)
    normal = np.einsum("kdi,kde,kej->ij", design, info, design)
    coef = np.linalg.solve(normal, np.einsum("kdi,kde,ke->i", design, info, values))
    e = values - np.einsum("kdi,i->kd", design, coef)
    chi_trend = float(np.einsum("ki,kij,kj->", e, info, e))
    trend = float(np.linalg.norm(coef[dim:]) * (stops.max() - 1 - starts.min()))
    # the best step: a split at a window's start or centre, the windows containing it (inside) left out
    best = (np.inf, -1, nan3, nan3, 0)
    for split in np.unique(np.concatenate([starts, (starts + stops) // 2])):
        left, right = stops <= split, starts >= split
        if left.sum() < min_windows or right.sum() < min_windows:
            continue
        m1, c1 = _weighted_mean(values[left], info[left])
        m2, c2 = _weighted_mean(values[right], info[right])
        if c1 + c2 < best[0]:
            best = (c1 + c2, int(split), m1, m2, int(left.sum() + right.sum()))
    chi_step, split, before, after, used = best
    if split < 0:
        dispersion = max(1.0, chi_trend / max(dim * n - 2 * dim, 1))
        trend_stat = (chi_none - chi_trend) / dispersion
        detected = "drift" if trend_stat > threshold and trend >= min_change else "none"
        return ChangePoint(detected, -1, nan3, nan3, float("nan"), float("nan"), trend, trend_stat, dispersion,
                           threshold)
    # chi_none over the windows the step used, so that both sides compare the same windows
    kept = (stops <= split) | (starts >= split)
    _, chi_none_kept = _weighted_mean(values[kept], info[kept])
    step_dof, trend_dof = max(dim * used - 2 * dim, 1), max(dim * n - 2 * dim, 1)
    dispersion = max(1.0, min(chi_step / step_dof, chi_trend / trend_dof))
    step_stat = (chi_none_kept - chi_step) / dispersion
    trend_stat = (chi_none - chi_trend) / dispersion
    step = float(np.linalg.norm(after - before))
    detected = "none"
    step_ok = step_stat > threshold and step >= min_change
    trend_ok = trend_stat > threshold and trend >= min_change
    if step_ok and (not trend_ok or chi_step / step_dof <= chi_trend / trend_dof):
        detected = "bump"
    elif trend_ok:
        detected = "drift"
    return ChangePoint(detected, split, before, after, step, float(step_stat), trend, float(trend_stat),
                       float(dispersion), threshold)
