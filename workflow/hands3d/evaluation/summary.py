"""Per-session summaries and the all-sessions table results/summary.tsv."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import pandas as pd

from hands3d.evaluation.metrics import track_metrics
from hands3d.io.atomic import atomic_output

#: column order of summary.tsv (ground-truth columns are empty where a session has none)
SUMMARY_COLUMNS = [
    "session", "frames", "cameras", "detections", "hand_tracks", "hands_reconstructed",
    "hands_stereo", "hands_mono", "hands_interpolated",
    "reprojection_error_median_px", "reprojection_error_p95_px",
    "mpjpe_mm", "median_hand_error_mm", "recall", "ghost_rate",
    "id_switches", "ids_per_gt_hand", "person_accuracy", "side_accuracy",
    "recall_any_view", "recall_detected", "mpjpe_stereo_mm", "mpjpe_mono_mm", "median_hand_error_mono_mm",
    "mpjpe_interpolated_mm", "jitter_mm_per_frame2", "bone_length_cv_max",
    "mpjpe_stereo_unsmoothed_mm", "jitter_unsmoothed_mm_per_frame2",
    "split_pair_fraction", "confusions", "frames_to_recover_max", "pair_frames_to_recover_max",
]


def session_summary(session: str, landmarks: Mapping[str, pd.DataFrame], frames: Mapping[str, int],
                    tracks: pd.DataFrame, hands3d: pd.DataFrame,
                    ground_truth_metrics: Mapping[str, Any] | None,
                    unsmoothed: pd.DataFrame | None = None,
                    unsmoothed_ground_truth_metrics: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Counts, reprojection-error figures, track metrics (jitter, bone-length variation) and, where ground
    truth exists, its metrics, for one session; with the unsmoothed table (hands3d_raw), its track metrics
    and ground-truth metrics too, under "unsmoothed" and "ground_truth_unsmoothed"."""
    errors = hands3d.drop_duplicates(["frame", "hand_id", "landmark"])["reprojection_error_px"].to_numpy()
    errors = errors[np.isfinite(errors)]  # interpolated rows have none
    methods = hands3d.drop_duplicates(["frame", "hand_id"])["method"].value_counts()
    summary: dict[str, Any] = {
        "session": session,
        "frames": int(min(frames.values())) if frames else 0,
        "frames_per_camera": {c: int(n) for c, n in frames.items()},
        "cameras": ",".join(landmarks),
        "detections_per_camera": {c: int(t[["frame", "detection"]].drop_duplicates().shape[0])
                                  for c, t in landmarks.items()},
        "hand_tracks": int(tracks["hand_id"].nunique()),
        "hands_reconstructed": int(hands3d[["frame", "hand_id"]].drop_duplicates().shape[0]),
        "reprojection_error_median_px": float(np.median(errors)) if errors.size else float("nan"),
        "reprojection_error_p95_px": float(np.percentile(errors, 95)) if errors.size else float("nan"),
        "hands_stereo": int(methods.get("stereo", 0)),
        "hands_mono": int(methods.get("mono", 0)),
        "hands_interpolated": int(methods.get("interpolated", 0)),
        "ground_truth": dict(ground_truth_metrics) if ground_truth_metrics is not None else None,
    }
    summary.update(track_metrics(hands3d))
    if unsmoothed is not None:
        summary["unsmoothed"] = track_metrics(unsmoothed)
        summary["jitter_unsmoothed_mm_per_frame2"] = summary["unsmoothed"]["jitter_mm_per_frame2"]
    if unsmoothed_ground_truth_metrics is not None:
        summary["ground_truth_unsmoothed"] = dict(unsmoothed_ground_truth_metrics)
        summary["mpjpe_stereo_unsmoothed_mm"] = unsmoothed_ground_truth_metrics.get("mpjpe_stereo_mm")
    summary["detections"] = " ".join(f"{c}:{n}" for c, n in summary["detections_per_camera"].items())
    return summary


def summary_table(paths: Sequence[str | Path]) -> pd.DataFrame:
    """One row per session from the per-session evaluation JSON files, in the given order."""
    rows = []
    for path in paths:
        data = json.loads(Path(path).read_text())
        row = {k: data.get(k) for k in SUMMARY_COLUMNS}
        for key, value in (data.get("ground_truth") or {}).items():
            if key in SUMMARY_COLUMNS:
                row[key] = value
        rows.append(row)
    return pd.DataFrame(rows, columns=SUMMARY_COLUMNS)


def write_summary_table(table: pd.DataFrame, path: str | Path) -> None:
    with atomic_output(path) as tmp:
        table.to_csv(tmp, sep="\t", index=False, float_format="%.4g", na_rep="")
