"""Association methods side by side on the same MediaPipe detections, scored against ground truth.

Three ways to turn one session's detections into tracks: ours (`hands3d.association`), the
thesis' detection-order pairing, and perfect (ground-truth-assisted) association. Each goes through
the same triangulation and filters, then the same evaluation.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import pandas as pd
import yaml

from hands3d.association import AssociationParams, associate
from hands3d.baselines import associate_detection_order, associate_oracle
from hands3d.calibration import load_cameras
from hands3d.camera import Camera
from hands3d.evaluation import evaluate
from hands3d.reconstruction import FilterParams, TriangulationParams, reconstruct
from hands3d.sheet import load_sessions
from hands3d.tables import read_table

SCHEMA = Path(__file__).resolve().parents[1] / "schemas" / "config.schema.yaml"


@dataclass(frozen=True)
class SessionResults:
    """A finished session's inputs and the workflow's per-camera landmarks, read from its working directory."""

    session: str
    cameras: list[Camera]
    landmarks: dict[str, pd.DataFrame]
    ground_truth: pd.DataFrame


def load_config(path: str | Path) -> dict[str, Any]:
    """A config file, validated against the workflow's schema, with its defaults filled in."""
    from snakemake.utils import validate

    config = yaml.safe_load(Path(path).read_text())
    validate(config, str(SCHEMA))
    return config


def sessions_with_results(config: Mapping[str, Any], sessions: Sequence[str] | None = None,
                          workdir: str | Path = ".") -> list[SessionResults]:
    """The named sessions (default: every session of the sheet with ground truth), loaded from results/."""
    sheet = load_sessions(config["sessions"], workdir=workdir)
    if not sessions:
        sessions = [s for s in dict.fromkeys(sheet["session"])
                    if sheet.loc[sheet["session"] == s, "ground_truth"].iloc[0]]
    out = []
    for session in sessions:
        rows = sheet[sheet["session"] == session]
        if rows.empty or not rows["ground_truth"].iloc[0]:
            raise ValueError(f"session {session}: not in {config['sessions']} or without ground truth")
        names = list(rows["camera"])
        out.append(SessionResults(
            session=session,
            cameras=load_cameras([(n, Path(workdir) / p) for n, p in zip(names, rows["calibration"])]),
            landmarks={n: read_table(Path(workdir) / f"results/{session}/landmarks/{n}.parquet", "landmarks")
                       for n in names},
            ground_truth=read_table(Path(workdir) / rows["ground_truth"].iloc[0], "ground_truth"),
        ))
    return out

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
