"""Association methods side by side on the same MediaPipe detections, scored against ground truth.

Three ways to turn one session's detections into tracks: ours (`hands3d.association`), the
thesis' detection-order pairing, and perfect (ground-truth-assisted) association. Each goes through
the same triangulation and filters, then the same evaluation.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import pandas as pd

from hands3d.association import AssociationParams, associate
from hands3d.baselines import associate_detection_order, associate_oracle
from hands3d.camera import Camera
from hands3d.evaluation import evaluate
from hands3d.reconstruction import FilterParams, TriangulationParams, reconstruct

METHODS = ("detection_order", "hands3d", "perfect")
COLUMNS = ["recall", "ghost_rate", "mpjpe_mm", "id_switches", "ids_per_gt_hand", "person_accuracy",
           "side_accuracy", "reconstructed_hand_frames", "matched_hand_frames"]


def compare_associations(landmarks: Mapping[str, pd.DataFrame], cameras: Sequence[Camera],
                         ground_truth: pd.DataFrame, association: AssociationParams,
                         triangulation: TriangulationParams, filtering: FilterParams,
                         match_threshold: float = 100.0) -> pd.DataFrame:
    """One row per method (index), the ground-truth metrics of its reconstruction as columns."""
    tracks = {
        "detection_order": associate_detection_order(landmarks, cameras),
        "hands3d": associate(landmarks, cameras, association),
        "perfect": associate_oracle(landmarks, cameras, ground_truth),
    }
    rows = {}
    for method in METHODS:
        hands3d, _ = reconstruct(landmarks, tracks[method], cameras, triangulation, filtering)
        rows[method] = evaluate(hands3d, ground_truth, cameras, match_threshold)
    return pd.DataFrame.from_dict(rows, orient="index")[COLUMNS]
