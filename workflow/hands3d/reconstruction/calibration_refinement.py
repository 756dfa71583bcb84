"""The cameras of a session refined from its hands: confident stereo landmarks, bundle adjustment, a report.

The landmarks of every tracked hand-frame (:func:`hands3d.reconstruction.state.gather_observations`) are
triangulated with the given cameras; those seen by two or more confident views and reprojecting within
``max_reprojection_error_px`` are candidates, of which ``max_points`` (drawn with ``seed``) go into the bundle
adjustment (:func:`hands3d.geometry.refinement.bundle_adjust`): camera 1 fixed, the baseline to camera 2 kept.
The report says how far each camera moved, the reprojection errors of those points before and after, and
whether the guard kept the cameras as given, and why.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from typing import Any, Mapping, Sequence

import numpy as np
import pandas as pd

from hands3d.geometry.camera import Camera
from hands3d.geometry.refinement import MODES, BundleResult, bundle_adjust, rotation_angle_deg
from hands3d.geometry.triangulation import LOSSES, reprojection_errors, triangulate
from hands3d.reconstruction.state import gather_observations
from hands3d.settings import Settings
from hands3d.skeleton import N_LANDMARKS

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RefinementParams(Settings, section="refinement"):
    """Config section `refinement`: how the cameras are refined when `calibration.refine` is not none."""

    max_points: int = 3000  # landmarks drawn from the candidates into the bundle adjustment
    min_points: int = 200  # fewer candidates: the cameras are kept
    min_confidence: float = 0.5  # a view whose detection score is lower is not used
    max_reprojection_error_px: float = 30.0  # a landmark reprojecting worse with the given cameras is not used
    loss: str = "soft_l1"
    loss_scale_px: float = 2.0
    max_iterations: int = 50
    max_condition: float = 1.0e10  # the camera parameters' scaled Hessian less well conditioned: kept
    min_improvement: float = 0.0  # the robust cost must fall by more than this fraction, or the cameras are kept
    max_disagreement_deg: float = 0.1  # the first and second half of the points refined alone must agree on
    max_disagreement_mm: float = 2.0  # every camera's rotation and centre within these, or the cameras are kept
    seed: int = 0
    drift: bool = True  # per-window pose changes and a change-point test (hands3d.reconstruction.drift)
    drift_window_frames: int = 25
    drift_stride_frames: int | None = None  # None: half a window
    drift_min_points: int = 100  # a window with fewer landmarks seen by camera 1 and the camera: no estimate
    drift_min_deg: float = 0.3  # a smaller step or trend of a camera's rotation is not reported
    drift_threshold: float = 30.0  # of the step's and the trend's likelihood-ratio statistics
    drift_floor_deg: float = 0.01  # added to every window's rotation sigma (exact data)
    segments: bool = False  # a detected bump: the cameras also adjusted on each side alone (reported)

    def __post_init__(self) -> None:
        if self.loss not in LOSSES:
            raise ValueError(f"refinement.loss must be one of {LOSSES}, not {self.loss!r}")
        if self.max_points < 1 or self.min_points < 1:
            raise ValueError("refinement.max_points and refinement.min_points must be >= 1")
        if not self.loss_scale_px > 0.0:
            raise ValueError(f"refinement.loss_scale_px must be > 0, got {self.loss_scale_px}")
        self._check("drift_window_frames", lambda x: x >= 2, ">= 2")
        self._check("drift_stride_frames", lambda x: x >= 1, ">= 1", optional=True)
        self._check("drift_min_points", lambda x: x >= 3, ">= 3")
        self._check("drift_min_deg", lambda x: x >= 0.0, ">= 0")
        self._check("drift_threshold", lambda x: x > 0.0, "> 0")
        self._check("drift_floor_deg", lambda x: x > 0.0, "> 0")


@dataclass(frozen=True)
class Refinement:
    """The outcome of :func:`refine_cameras`: the cameras to use (refined, or as given when the guard
    refused) and the report (:func:`report`)."""

    cameras: list[Camera]
    report: dict[str, Any]


@dataclass(frozen=True)
class Candidates:
    """The candidate landmarks: points (N, 3) triangulated with the given cameras, pixels (N, V, 2), weights
    (N, V), 0 for a view not used, view errors (N, V) px, NaN where not used, frames (N,), in frame order."""

    points: np.ndarray
    pixels: np.ndarray
    weights: np.ndarray
    errors: np.ndarray
    frames: np.ndarray

    def take(self, rows: np.ndarray) -> "Candidates":
        """The candidates of `rows` (indices or a boolean mask)."""
        return Candidates(self.points[rows], self.pixels[rows], self.weights[rows], self.errors[rows],
                          self.frames[rows])


def stereo_candidates(landmarks: Mapping[str, pd.DataFrame], tracks: pd.DataFrame, cameras: Sequence[Camera],
                      params: RefinementParams) -> Candidates:
    """The confident stereo landmarks of every tracked hand-frame (module docstring), with their frames."""
    obs = gather_observations(landmarks, tracks, cameras)
    n_views = len(cameras)
    _, weights = obs.view_weights(params.min_confidence)
    pixels = obs.pixels.reshape(-1, n_views, 2)
    weights = np.repeat(weights, N_LANDMARKS, axis=0)
    frames = np.repeat(obs.keys["frame"].to_numpy(dtype=np.int64), N_LANDMARKS)
    if not len(pixels):
        return Candidates(np.zeros((0, 3)), pixels, weights, np.zeros((0, n_views)), frames)
    result = triangulate(pixels, weights, cameras)
    keep = (result.n_views >= 2) & np.isfinite(result.points).all(axis=1)
    keep &= result.reprojection_error_px <= params.max_reprojection_error_px
    weights = np.where(result.views_used, weights, 0.0)
    return Candidates(result.points[keep], pixels[keep], weights[keep], result.view_errors_px[keep], frames[keep])


def stereo_landmarks(landmarks: Mapping[str, pd.DataFrame], tracks: pd.DataFrame, cameras: Sequence[Camera],
                     params: RefinementParams) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The candidate points: (points (N, 3) triangulated with `cameras`, pixels (N, V, 2), weights (N, V),
    0 for a view not used, view errors (N, V) px, NaN where not used)."""
    c = stereo_candidates(landmarks, tracks, cameras, params)
    return c.points, c.pixels, c.weights, c.errors


def sample(n: int, max_points: int, seed: int) -> np.ndarray:
    """Sorted indices of at most `max_points` of `n` items, drawn without replacement."""
    if n <= max_points:
        return np.arange(n)
    return np.sort(np.random.default_rng(seed).choice(n, max_points, replace=False))


def refine_cameras(landmarks: Mapping[str, pd.DataFrame], tracks: pd.DataFrame, cameras: Sequence[Camera],
                   mode: str, params: RefinementParams = RefinementParams()) -> Refinement:
    """The session's cameras refined from its tracked hands (module docstring); mode "extrinsics" or
    "extrinsics+focal". (With drift detection: :func:`hands3d.reconstruction.drift.refine_and_detect`.)"""
    if mode not in MODES:
        raise ValueError(f"calibration.refine must be one of {MODES} to refine, got {mode!r}")
    cameras = list(cameras)
    return refine_candidates(stereo_candidates(landmarks, tracks, cameras, params), cameras, mode, params)


def refine_candidates(candidates: Candidates, cameras: Sequence[Camera], mode: str,
                      params: RefinementParams) -> Refinement:
    """The cameras refined from `candidates` (:func:`stereo_candidates`): the draw, the bundle adjustment, the
    guard and the report (module docstring), without drift detection."""
    cameras = list(cameras)
    points, pixels, weights, errors = candidates.points, candidates.pixels, candidates.weights, candidates.errors
    chosen = sample(len(points), params.max_points, params.seed)
    result = bundle_adjust(points[chosen], pixels[chosen], weights[chosen], cameras, mode=mode, loss=params.loss,
                           loss_scale_px=params.loss_scale_px, max_iterations=params.max_iterations,
                           min_points=params.min_points, max_condition=params.max_condition,
                           min_improvement=params.min_improvement)
    disagreement = {}
    if result.accepted:
        disagreement = halves_disagreement(result.points, pixels[chosen], weights[chosen], result.cameras, mode,
                                           params)
        worst_deg = max(d["rotation_deg"] for d in disagreement.values())
        worst_mm = max(d["centre_mm"] for d in disagreement.values())
        if worst_deg > params.max_disagreement_deg or worst_mm > params.max_disagreement_mm:
            reason = (f"inconsistent: the two halves of the points give cameras {worst_deg:.3g} deg and "
                      f"{worst_mm:.3g} mm apart (at most {params.max_disagreement_deg:g} deg and "
                      f"{params.max_disagreement_mm:g} mm)")
            log.info("calibration kept: %s", reason)
            result = replace(result, cameras=cameras, points=points[chosen], accepted=False, reason=reason)
    after = reprojection_errors(result.points, pixels[chosen], weights[chosen] > 0.0, result.cameras)
    out = report(cameras, result, mode, errors[chosen], after, len(points), params)
    out["halves_disagreement"] = disagreement
    return Refinement(result.cameras, out)


def halves_disagreement(points: np.ndarray, pixels: np.ndarray, weights: np.ndarray, cameras: Sequence[Camera],
                        mode: str, params: RefinementParams) -> dict[str, dict[str, float]]:
    """Per camera, how far apart the cameras refined from the first and from the second half of the points
    (in their order: the session's frames) are: {"rotation_deg", "centre_mm"}, each half starting from
    `cameras` and `points` (N, 3), the optimum of all of them. Systematic landmark errors that the cameras'
    poses can absorb pull the halves to different places; a real calibration error moves both alike."""
    half = len(points) // 2
    fits = [bundle_adjust(points[part], pixels[part], weights[part], cameras, mode=mode, loss=params.loss,
                          loss_scale_px=params.loss_scale_px, max_iterations=params.max_iterations,
                          min_points=1, max_condition=np.inf, min_improvement=0.0).cameras
            for part in (slice(0, half), slice(half, None))]
    return {a.name: {"rotation_deg": rotation_angle_deg(a.R, b.R),
                     "centre_mm": float(np.linalg.norm(a.center - b.center))} for a, b in zip(*fits)}


def _spread(errors: np.ndarray) -> dict[str, float | None]:
    """Median and 95th percentile of the finite values of `errors` (any shape), None when there are none."""
    values = errors[np.isfinite(errors)]
    if not values.size:
        return {"median": None, "p95": None}
    return {"median": float(np.median(values)), "p95": float(np.percentile(values, 95))}


def report(cameras: Sequence[Camera], result: BundleResult, mode: str, before: np.ndarray, after: np.ndarray,
           candidates: int, params: RefinementParams) -> dict[str, Any]:
    """The refinement report: per camera the rotation (deg), translation and centre (mm) and relative focal
    changes and its reprojection errors; over every view the reprojection error before and after (median, p95,
    px, over the points used: before/after (N, V), NaN where a view is not used); the guard's decision."""
    per_camera = {}
    for v, (old, new) in enumerate(zip(cameras, result.cameras)):
        per_camera[old.name] = {
            "rotation_change_deg": rotation_angle_deg(old.R, new.R),
            "translation_change_mm": float(np.linalg.norm(new.T - old.T)),
            "centre_change_mm": float(np.linalg.norm(new.center - old.center)),
            "focal_change": float(new.K[0, 0] / old.K[0, 0] - 1.0),
            "reprojection_error_px": {"before": _spread(before[:, v]), "after": _spread(after[:, v])},
        }
    return {
        "mode": mode,
        "decision": "refined" if result.accepted else "kept",
        "reason": result.reason,
        "points": int(before.shape[0]),
        "candidate_points": int(candidates),
        "iterations": result.iterations,
        "condition": result.condition,
        "robust_cost": {"before": result.cost_before, "after": result.cost_after},
        "reprojection_error_px": {"before": _spread(before), "after": _spread(after)},
        "baseline_mm": float(np.linalg.norm(cameras[1].center - cameras[0].center)),
        "cameras": per_camera,
        "params": params.to_dict(),
    }
