"""The detections of each camera as arrays, and the empty tracks table."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
import pandas as pd

from hands3d.geometry.camera import Camera
from hands3d.geometry.projection import undistort_normalized
from hands3d.handframes import stack_detections
from hands3d.io.tables import empty_table
from hands3d.skeleton import N_LANDMARKS

REQUIRED_COLUMNS = ("frame", "detection", "landmark", "x", "y")


@dataclass(frozen=True)
class ViewDetections:
    """The detections of one camera, one row per (frame, detection), sorted by frame then detection.

    frame, detection: (N,) int; pixels: (N, 21, 2) raw pixels, NaN where a landmark is missing;
    normalized: (N, 21, 2) ideal normalised image coordinates; score: (N,) handedness_score;
    label: (N,) +1 MediaPipe "Right", -1 "Left", 0 unknown; world: (N, 21, 3) MediaPipe's world landmarks (m),
    NaN where the table has none.
    """

    camera: Camera
    frame: np.ndarray
    detection: np.ndarray
    pixels: np.ndarray
    normalized: np.ndarray
    score: np.ndarray
    label: np.ndarray
    world: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.frame.size)

    def rows_at(self, frame: int) -> np.ndarray:
        lo, hi = np.searchsorted(self.frame, [frame, frame + 1])
        return np.arange(lo, hi)


def detection_rows(view: ViewDetections, records: pd.DataFrame) -> np.ndarray:
    """(K,) the view's row of each detection of `records` (columns frame, detection; K rows); a ValueError naming the
    camera when one is not among the view's detections."""
    index = pd.Series(np.arange(len(view)), index=pd.MultiIndex.from_arrays([view.frame, view.detection]))
    at = index.reindex(pd.MultiIndex.from_frame(records[["frame", "detection"]])).to_numpy()
    if np.isnan(at).any():
        raise ValueError(f"camera {view.camera.name}: records name detections it does not have")
    return at.astype(np.int64)


def empty_tracks() -> pd.DataFrame:
    """An empty tracks table with the documented columns and dtypes."""
    return empty_table("tracks")


def load_views(landmarks: Mapping[str, pd.DataFrame], cameras: Sequence[Camera],
               min_detection_score: float = 0.0) -> list[ViewDetections]:
    """Turn each camera's landmarks table into arrays (see :class:`ViewDetections`)."""
    views = []
    for camera in cameras:
        if camera.name not in landmarks:
            raise ValueError(f"camera {camera.name}: no landmarks table given (have {sorted(landmarks)})")
        table = landmarks[camera.name]
        missing = [c for c in REQUIRED_COLUMNS if c not in table.columns]
        if missing:
            raise ValueError(f"camera {camera.name}: landmarks table lacks columns {missing}")
        lm = table["landmark"].to_numpy(dtype=np.int64)
        if lm.size and (lm.min() < 0 or lm.max() >= N_LANDMARKS):
            raise ValueError(f"camera {camera.name}: landmark index outside 0..20")
        detections = stack_detections(table)
        keys = detections.keys
        n = len(keys)
        score = keys["handedness_score"].to_numpy(dtype=np.float64) if "handedness_score" in keys else np.ones(n)
        score = np.nan_to_num(score, nan=0.0)
        if "handedness" in keys:
            text = keys["handedness"].astype(str).str.lower().to_numpy()
            label = np.where(text == "right", 1, np.where(text == "left", -1, 0)).astype(np.int8)
        else:
            label = np.zeros(n, dtype=np.int8)
        keep = score >= min_detection_score
        pixels = detections.pixels[keep]
        normalized = undistort_normalized(pixels, camera) if n else pixels.copy()
        world = detections.values["world"][keep] if "world" in detections.values else np.full(pixels.shape[:2] + (3,),
                                                                                               np.nan)
        views.append(ViewDetections(camera, keys["frame"].to_numpy(dtype=np.int64)[keep],
                                    keys["detection"].to_numpy(dtype=np.int64)[keep], pixels, normalized,
                                    score[keep], label[keep], world))
    return views
