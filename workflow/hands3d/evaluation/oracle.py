"""Perfect association from ground truth: each detection belongs to the true hand whose projection it matches.

Used to score what the detections allow (recall over hand-frames MediaPipe detected; the association's recall
relative to perfect association on the same detections).
"""

from __future__ import annotations

import logging
from typing import Mapping, Sequence

import numpy as np
import pandas as pd

from hands3d.association.tracks import assign, nanmedian_last
from hands3d.association.views import empty_tracks, load_views
from hands3d.geometry.camera import Camera
from hands3d.geometry.projection import project
from hands3d.handframes import stack_points

log = logging.getLogger(__name__)

__all__ = ["associate_oracle", "tracks_table"]


def tracks_table(frame, view, detection, hand_id, person, side, cameras: Sequence[Camera]) -> pd.DataFrame:
    """The tracks table from per-detection arrays: frame, view (index into `cameras`), detection, hand_id, person,
    side (N,), sorted by frame, camera, detection."""
    if len(frame) == 0:
        return empty_tracks()
    out = pd.DataFrame({
        "frame": np.asarray(frame).astype(np.int32),
        "view": np.asarray(view),
        "detection": np.asarray(detection).astype(np.int8),
        "hand_id": np.asarray(hand_id).astype(np.int32),
        "person": np.asarray(person).astype(np.int8),
        "side": np.asarray(side, dtype=object),
    }).sort_values(["frame", "view", "detection"], kind="stable")
    out.insert(1, "camera", np.array([c.name for c in cameras], dtype=object)[out["view"].to_numpy()])
    return out.drop(columns="view").reset_index(drop=True)


def associate_oracle(landmarks: Mapping[str, pd.DataFrame], cameras: Sequence[Camera], ground_truth: pd.DataFrame,
                     match_px: float = 40.0) -> pd.DataFrame:
    """Perfect association: each detection belongs to the ground-truth hand whose projection it matches.

    Per frame and camera, detections and projected ground-truth hands are matched by the Hungarian method on
    the median landmark distance (px) among the pairs under `match_px`. hand_id = person * 2 + (side ==
    "Right"); person and side are the ground truth's.
    """
    cameras = list(cameras)
    views = load_views(landmarks, cameras)
    truth = stack_points(ground_truth, ["frame", "person", "side"])
    keys, joints = truth.keys, truth.points
    if keys.empty:
        return empty_tracks()
    gt_frame = keys["frame"].to_numpy()
    hand_id = keys["person"].to_numpy().astype(int) * 2 + (keys["side"].to_numpy() == "Right")
    out = {k: [] for k in ("frame", "view", "detection", "hand_id", "person", "side")}
    for v, view in enumerate(views):
        if len(view) == 0:
            continue
        projected = project(joints, view.camera)  # (H, 21, 2)
        for f in np.unique(view.frame):
            det_rows = view.rows_at(int(f))
            hands = np.flatnonzero(gt_frame == f)
            if hands.size == 0:
                continue
            d = np.linalg.norm(view.pixels[det_rows][:, None] - projected[hands][None], axis=-1)
            with np.errstate(invalid="ignore"):
                cost = nanmedian_last(np.where(np.isfinite(d), d, np.nan))
            # assign gates before its Hungarian: a pair beyond match_px is impossible, not merely expensive (with its
            # cost in the sum, a hand no detection matches could take a duplicate detection that matches another hand
            # better and leave it the worse one); the mask keeps the threshold strict (assign keeps cost <= gate)
            for i, j in assign(np.where(cost < match_px, cost, np.inf), match_px):
                h = hands[j]
                out["frame"].append(int(f))
                out["view"].append(v)
                out["detection"].append(int(view.detection[det_rows[i]]))
                out["hand_id"].append(int(hand_id[h]))
                out["person"].append(int(keys["person"].iat[h]))
                out["side"].append(str(keys["side"].iat[h]))
    return tracks_table(*(out[k] for k in ("frame", "view", "detection", "hand_id", "person", "side")), cameras)
