"""From 2D landmarks and hand tracks to filtered 3D hand landmarks with their reprojection errors.

Stage order: gather every (frame, hand_id) seen by the tracks, stack its 21 landmarks from every
view into one (N, V, 2) array, triangulate all points at once (undistortion, confidence-weighted
DLT, refinement through the full lens model), then filter by confidence, reprojection error,
completeness and plausibility.
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass, fields
from typing import Any, Mapping, Sequence

import numpy as np
import pandas as pd

from hands3d.camera import Camera
from hands3d.tables import conform, empty_table
from hands3d.triangulation import triangulate

log = logging.getLogger(__name__)

N_LANDMARKS = 21
#: (parent, child) landmark pairs of the MediaPipe hand skeleton.
BONES = np.array([(0, 1), (1, 2), (2, 3), (3, 4), (0, 5), (5, 6), (6, 7), (7, 8), (0, 9), (9, 10), (10, 11),
                  (11, 12), (0, 13), (13, 14), (14, 15), (15, 16), (0, 17), (17, 18), (18, 19), (19, 20)])


def _from_dict(cls: type, section: str, values: Mapping[str, Any]) -> Any:
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ValueError(f"{section}: unknown setting(s) {unknown}; known: {sorted(known)}")
    return cls(**values)


@dataclass(frozen=True)
class TriangulationParams:
    """Config section `triangulation`."""

    refine: bool = True
    loss: str = "soft_l1"
    loss_scale_px: float = 4.0
    max_iterations: int = 15
    exclude_worst_view_px: float | None = None

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> "TriangulationParams":
        return _from_dict(cls, "triangulation", values)


@dataclass(frozen=True)
class FilterParams:
    """Config section `filtering`. Lengths are in the calibration's world units (mm)."""

    min_confidence: float = 0.5  # a view whose detection score is lower is not used
    max_reprojection_error_px: float | None = 30.0  # a point with a larger error is dropped
    require_complete: bool = True  # keep a hand-frame only if all 21 landmarks survive
    max_bone_length: float | None = 120.0  # a hand-frame with a longer bone is implausible
    max_hand_span: float | None = 280.0  # ... or wider than this between any two landmarks

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> "FilterParams":
        return _from_dict(cls, "filtering", values)


@dataclass(frozen=True)
class HandObservations:
    """Every (frame, hand_id) with its landmarks stacked over views.

    keys: DataFrame with columns frame, hand_id, person, side, one row per hand-frame (H rows).
    pixels: (H, 21, V, 2) raw pixels, NaN where the view did not see the hand.
    scores: (H, V) detection confidence, NaN where the view did not see the hand.
    """

    keys: pd.DataFrame
    pixels: np.ndarray
    scores: np.ndarray


def gather_observations(landmarks: Mapping[str, pd.DataFrame], tracks: pd.DataFrame,
                        cameras: Sequence[Camera]) -> HandObservations:
    """Stack each track's detections per frame over the cameras (in `cameras` order)."""
    names = [c.name for c in cameras]
    keys = (tracks.groupby(["frame", "hand_id"], sort=True)
            .agg(person=("person", "first"), side=("side", "first")).reset_index())
    n_hands, n_views = len(keys), len(names)
    pixels = np.full((n_hands, N_LANDMARKS, n_views, 2), np.nan)
    scores = np.full((n_hands, n_views), np.nan)
    if n_hands == 0:
        return HandObservations(keys, pixels, scores)
    row_of = pd.Series(np.arange(n_hands), index=pd.MultiIndex.from_frame(keys[["frame", "hand_id"]]))
    for v, name in enumerate(names):
        table = landmarks.get(name)
        assigned = tracks[tracks["camera"] == name].drop_duplicates(["frame", "hand_id"])
        if table is None or table.empty or assigned.empty:
            continue
        joined = table.merge(assigned[["frame", "detection", "hand_id"]], on=["frame", "detection"], how="inner")
        if joined.empty:
            continue
        rows = row_of.loc[pd.MultiIndex.from_frame(joined[["frame", "hand_id"]])].to_numpy()
        lm = joined["landmark"].to_numpy().astype(int)
        pixels[rows, lm, v, 0] = joined["x"].to_numpy()
        pixels[rows, lm, v, 1] = joined["y"].to_numpy()
        scores[rows, v] = joined["handedness_score"].to_numpy()
    return HandObservations(keys, pixels, scores)


def reconstruct(landmarks: Mapping[str, pd.DataFrame], tracks: pd.DataFrame, cameras: Sequence[Camera],
                triangulation: TriangulationParams, filtering: FilterParams) -> tuple[pd.DataFrame, pd.DataFrame]:
    """3D hand landmarks and per-view reprojection errors.

    Returns (hands3d table, reprojection_errors table). The errors table holds, per landmark and
    camera, the reprojection error before filtering (`stage` = "unfiltered": every view, every
    point seen by two or more views) and after it (`stage` = "filtered": exactly the points of
    hands3d, triangulated from the views that passed the confidence filter).
    """
    obs = gather_observations(landmarks, tracks, cameras)
    n_hands = len(obs.keys)
    if n_hands == 0:
        return empty_table("hands3d"), empty_table("reprojection_errors")
    names = [c.name for c in cameras]
    present = np.isfinite(obs.scores)
    weights_all = np.where(present, 1.0, 0.0)
    kept_view = present & (obs.scores >= filtering.min_confidence)
    weights = np.where(kept_view, np.clip(obs.scores, 1e-3, 1.0), 0.0)

    # one batch: every landmark of every hand-frame, unfiltered and filtered
    pixels = obs.pixels.reshape(n_hands * N_LANDMARKS, len(names), 2)
    tri_kwargs = asdict(triangulation)
    unfiltered = triangulate(pixels, np.repeat(weights_all, N_LANDMARKS, axis=0), cameras, **tri_kwargs)
    filtered = triangulate(pixels, np.repeat(weights, N_LANDMARKS, axis=0), cameras, **tri_kwargs)

    points = filtered.points.reshape(n_hands, N_LANDMARKS, 3)
    error = filtered.reprojection_error_px.reshape(n_hands, N_LANDMARKS)
    n_views = filtered.n_views.reshape(n_hands, N_LANDMARKS)
    keep = np.isfinite(points).all(axis=-1) & (n_views >= 2)
    if filtering.max_reprojection_error_px is not None:
        keep &= error <= filtering.max_reprojection_error_px
    keep &= plausible_hands(np.where(keep[..., None], points, np.nan), filtering)[:, None]
    if filtering.require_complete:
        keep &= keep.all(axis=1, keepdims=True)

    hand_rows, lm = np.nonzero(keep)
    keys = obs.keys.iloc[hand_rows].reset_index(drop=True)
    hands3d = pd.DataFrame({
        "frame": keys["frame"].to_numpy(),
        "hand_id": keys["hand_id"].to_numpy(),
        "person": keys["person"].to_numpy(),
        "side": keys["side"].to_numpy(),
        "landmark": lm,
        "X": points[hand_rows, lm, 0],
        "Y": points[hand_rows, lm, 1],
        "Z": points[hand_rows, lm, 2],
        "n_views": n_views[hand_rows, lm],
        "reprojection_error_px": error[hand_rows, lm],
        "method": "stereo",
    })
    errors = pd.concat([
        _view_errors(obs.keys, unfiltered.view_errors_px, unfiltered.n_views >= 2, names, "unfiltered"),
        _view_errors(obs.keys, filtered.view_errors_px, keep.ravel(), names, "filtered"),
    ], ignore_index=True)
    log.info("%d hand-frames, %d triangulated points before filtering, %d after (%d complete hands)",
             n_hands, int((unfiltered.n_views >= 2).sum()), int(keep.sum()), int(keep.all(axis=1).sum()))
    hands3d = hands3d.sort_values(["frame", "hand_id", "landmark"], kind="stable")
    errors = errors.sort_values(["stage", "frame", "hand_id", "landmark", "camera"], kind="stable")
    return conform(hands3d, "hands3d"), conform(errors, "reprojection_errors")


def plausible_hands(points: np.ndarray, filtering: FilterParams) -> np.ndarray:
    """(H, 21, 3) points, NaN where missing -> (H,) bool: no bone and no landmark pair too long.

    A triangulation of two different hands (a "ghost") stretches bones far beyond a real hand's.
    """
    ok = np.ones(points.shape[0], dtype=bool)
    if filtering.max_bone_length is not None:
        bones = np.linalg.norm(points[:, BONES[:, 0]] - points[:, BONES[:, 1]], axis=-1)
        ok &= ~(np.nan_to_num(bones, nan=0.0) > filtering.max_bone_length).any(axis=1)
    if filtering.max_hand_span is not None:
        span = np.linalg.norm(points[:, :, None, :] - points[:, None, :, :], axis=-1)  # (H, 21, 21)
        ok &= ~(np.nan_to_num(span, nan=0.0) > filtering.max_hand_span).any(axis=(1, 2))
    return ok


def _view_errors(keys: pd.DataFrame, view_errors: np.ndarray, selected: np.ndarray, names: Sequence[str],
                 stage: str) -> pd.DataFrame:
    n_hands = len(keys)
    errors = view_errors.reshape(n_hands * N_LANDMARKS, len(names))
    point, view = np.nonzero(selected[:, None] & np.isfinite(errors))
    hand = point // N_LANDMARKS
    return pd.DataFrame({
        "frame": keys["frame"].to_numpy()[hand],
        "hand_id": keys["hand_id"].to_numpy()[hand],
        "landmark": point % N_LANDMARKS,
        "camera": np.asarray(names, dtype=object)[view],
        "reprojection_error_px": errors[point, view],
        "stage": stage,
    })
