"""Did a camera move during the session? Per-window pose changes, a change-point test, the frame of a bump.

The candidate landmarks of the calibration refinement (confident, seen by two or more views, reprojecting
within ``max_reprojection_error_px`` with the given cameras) are cut into windows of ``drift_window_frames``
frames every ``drift_stride_frames``. In each window, every non-reference camera's change relative to the
given calibration is estimated from the epipolar geometry with camera 1
(:func:`hands3d.geometry.drift.fit_pose_change`): its rotation alone, which the test uses, and its rotation
with the centre moving on the sphere around camera 1 (the baseline kept), reported only (on a two-camera rig
that direction trades against the depth relief and is weakly determined). Each with its robust,
frame-clustered covariance.

The per-window rotations of each camera go into :func:`hands3d.geometry.drift.change_point` (a step against
a trend against nothing, with ``drift_threshold`` and ``drift_min_deg``). A bump is then placed at a frame:
the split, among the frames within a window of the step, that minimises the landmarks' robust epipolar cost
under the rotation before the step for the frames before it and the rotation after for the rest.

With ``segments`` the cameras are also bundle-adjusted on each side of a detected bump alone, and reported:
triangulation still reads the one calibration (README, "Calibration refinement").
"""

from __future__ import annotations

import logging
from typing import Any, Mapping, Sequence

import numpy as np
import pandas as pd

from hands3d.geometry.camera import Camera
from hands3d.geometry.drift import change_point, fit_pose_change, frame_costs, localise
from hands3d.geometry.projection import undistort_normalized
from hands3d.reconstruction.calibration_refinement import (
    MODES,
    Candidates,
    Refinement,
    RefinementParams,
    refine_candidates,
    stereo_candidates,
)

log = logging.getLogger(__name__)


def world_rays(pixels: np.ndarray, cameras: Sequence[Camera]) -> np.ndarray:
    """(N, V, 3) unit world rays of raw pixels (N, V, 2) through each camera's lens model, NaN where unseen."""
    rays = np.full(pixels.shape[:2] + (3,), np.nan)
    for v, camera in enumerate(cameras):
        xy = undistort_normalized(pixels[:, v], camera)
        d = np.concatenate([xy, np.ones(xy.shape[:-1] + (1,))], axis=-1) @ camera.R
        rays[:, v] = d / np.linalg.norm(d, axis=-1, keepdims=True)
    return rays


def windows(first: int, last: int, length: int, stride: int) -> tuple[np.ndarray, np.ndarray]:
    """Starts and stops (K,) of windows [start, stop) of `length` frames every `stride` over frames
    first..last; the last window ends at last + 1 (one window when the session is shorter)."""
    if last - first + 1 <= length:
        return np.array([first]), np.array([last + 1])
    starts = np.arange(first, last - length + 2, stride)
    if starts[-1] + length < last + 1:
        starts = np.append(starts, last + 1 - length)
    return starts, starts + length


def _directional_sigma(vector: np.ndarray, cov: np.ndarray) -> float:
    """Standard deviation of |vector| (3,) from its covariance (3, 3): along the vector, or the RMS axis
    standard deviation when it is zero."""
    norm = float(np.linalg.norm(vector))
    if norm > 0.0:
        unit = vector / norm
        return float(np.sqrt(max(unit @ cov @ unit, 0.0)))
    return float(np.sqrt(max(np.trace(cov) / 3.0, 0.0)))


def _segment_cameras(candidates: Candidates, cameras: Sequence[Camera], bounds: list[tuple[int, int]],
                     mode: str, params: RefinementParams) -> list[dict[str, Any]]:
    """Each segment's cameras refined on its candidates alone, as the whole session's are (draw, adjustment,
    guard): per segment its frames, points, decision and reason, and per camera its rotation (deg) and centre
    (mm) change from the given one."""
    out = []
    for start, stop in bounds:
        part = candidates.take((candidates.frames >= start) & (candidates.frames < stop))
        report = refine_candidates(part, cameras, mode, params).report
        out.append({"start": start, "stop": stop, "points": report["points"], "decision": report["decision"],
                    "reason": report["reason"],
                    "cameras": {name: {k: change[k] for k in ("rotation_change_deg", "centre_change_mm")}
                                for name, change in report["cameras"].items()}})
    return out


def detect_drift(candidates: Candidates, cameras: Sequence[Camera], params: RefinementParams,
                 mode: str = "extrinsics") -> dict[str, Any]:
    """The `drift` section of the refinement report (module docstring; README, "Calibration refinement")."""
    cameras = list(cameras)
    frames = np.asarray(candidates.frames)
    order = np.argsort(frames, kind="stable")
    frames = frames[order]
    weights = candidates.weights[order]
    window = params.drift_window_frames
    stride = params.drift_stride_frames or max(window // 2, 1)
    settings = {"window_frames": window, "stride_frames": stride, "min_points": params.drift_min_points,
                "min_deg": params.drift_min_deg, "threshold": params.drift_threshold,
                "floor_deg": params.drift_floor_deg}
    empty = {"detected": "none", "camera": None, "change_frame": None, "statistic": None,
             "threshold": params.drift_threshold, "cameras": {}, "segments": [], "settings": settings}
    if not len(frames):
        return empty
    rays = world_rays(candidates.pixels[order], cameras)
    starts, stops = windows(int(frames[0]), int(frames[-1]), window, stride)
    lo, hi = np.searchsorted(frames, starts), np.searchsorted(frames, stops)
    scale = 180.0 / np.pi
    per_camera, tests = {}, {}
    for v in range(1, len(cameras)):
        camera = cameras[v]
        baseline = camera.center - cameras[0].center
        focal = 0.5 * float(camera.K[0, 0] + camera.K[1, 1])
        seen = (weights[:, 0] > 0.0) & (weights[:, v] > 0.0) & np.isfinite(rays[:, [0, v]]).all(axis=(1, 2))
        w = np.where(seen, np.sqrt(weights[:, 0] * weights[:, v]), 0.0)
        rows, values, covs = [], np.full((len(starts), 3), np.nan), np.full((len(starts), 3, 3), np.nan)
        for k, (a, b) in enumerate(zip(lo, hi)):
            use = a + np.flatnonzero(seen[a:b])
            row = {"start": int(starts[k]), "stop": int(stops[k]), "points": int(use.size)}
            if use.size >= params.drift_min_points:
                args = (rays[use, 0], rays[use, v], w[use], frames[use], baseline, focal)
                kw = dict(loss=params.loss, loss_scale_px=params.loss_scale_px, R_v=camera.R)
                turn = fit_pose_change(*args, **kw)
                pose = fit_pose_change(*args, translation=True, **kw)
                values[k], covs[k] = turn.rotation * scale, turn.rotation_cov * scale**2
                given = frame_costs(rays[use, 0], rays[use, v], np.ones(use.size), baseline, focal, np.zeros(3),
                                    "linear", 1.0)
                row.update({
                    "rotation_deg": float(np.linalg.norm(values[k])),
                    "rotation_sigma_deg": _directional_sigma(values[k], covs[k]),
                    "rotation_vector_deg": values[k].tolist(),
                    "rotation_vector_sigma_deg": np.sqrt(np.diag(covs[k])).tolist(),
                    "pose_rotation_deg": float(np.linalg.norm(pose.rotation) * scale),
                    "pose_rotation_sigma_deg": _directional_sigma(pose.rotation, pose.rotation_cov) * scale,
                    "centre_change_mm": float(np.linalg.norm(pose.centre)),
                    "centre_sigma_mm": _directional_sigma(pose.centre, pose.centre_cov),
                    "residual_px": {"given": float(np.median(np.sqrt(given))), "fitted": turn.residual_px},
                })
            rows.append(row)
        test = change_point(starts, stops, values, covs, floor=params.drift_floor_deg,
                            threshold=params.drift_threshold, min_change=params.drift_min_deg)
        change = None
        if test.detected == "bump":
            near = np.flatnonzero(seen & (frames >= test.split - window) & (frames < test.split + window))
            args = (rays[near, 0], rays[near, v], w[near], baseline, focal)
            before = frame_costs(*args, camera.R.T @ (test.before / scale), params.loss, params.loss_scale_px)
            after = frame_costs(*args, camera.R.T @ (test.after / scale), params.loss, params.loss_scale_px)
            change = localise(frames[near], before, after)
        tests[camera.name] = (test, change)
        per_camera[camera.name] = {
            "detected": test.detected, "change_frame": change, "window_split": test.split,
            "step_deg": test.step, "step_statistic": test.step_statistic,
            "trend_deg": test.trend, "trend_statistic": test.trend_statistic,
            "dispersion": test.dispersion, "threshold": test.threshold,
            "before_deg": test.before.tolist(), "after_deg": test.after.tolist(), "windows": rows,
        }
    out = {**empty, "cameras": per_camera}
    bumps = {n: t for n, t in tests.items() if t[0].detected == "bump"}
    drifts = {n: t for n, t in tests.items() if t[0].detected == "drift"}
    if bumps:
        name = max(bumps, key=lambda n: bumps[n][0].step_statistic)
        out.update(detected="bump", camera=name, change_frame=bumps[name][1],
                   statistic=bumps[name][0].step_statistic)
    elif drifts:
        name = max(drifts, key=lambda n: drifts[n][0].trend_statistic)
        out.update(detected="drift", camera=name, statistic=drifts[name][0].trend_statistic)
    log.info("drift: %s%s", out["detected"], f" of {out['camera']} at frame {out['change_frame']}"
             if out["detected"] == "bump" else "")
    if params.segments and out["detected"] == "bump":
        change = int(out["change_frame"])
        bounds = [(int(frames[0]), change), (change, int(frames[-1]) + 1)]
        out["segments"] = _segment_cameras(candidates, cameras, bounds, mode, params)
    return out


def refine_and_detect(landmarks: Mapping[str, pd.DataFrame], tracks: pd.DataFrame, cameras: Sequence[Camera],
                      mode: str, params: RefinementParams = RefinementParams()) -> Refinement:
    """The refinement stage: the cameras refined from the session's tracked hands
    (:func:`hands3d.reconstruction.calibration_refinement.refine_cameras`) and, with ``refinement.drift``,
    the report's `drift` section (:func:`detect_drift`), both from the same candidate landmarks."""
    if mode not in MODES:
        raise ValueError(f"calibration.refine must be one of {MODES} to refine, got {mode!r}")
    cameras = list(cameras)
    candidates = stereo_candidates(landmarks, tracks, cameras, params)
    refined = refine_candidates(candidates, cameras, mode, params)
    if params.drift:
        refined.report["drift"] = detect_drift(candidates, cameras, params, mode)
    return refined
