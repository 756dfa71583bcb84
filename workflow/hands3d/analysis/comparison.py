"""Methods side by side on the same detections, scored against ground truth.

Association: hands3d's (`hands3d.association.associate`), naive detection-order pairing and perfect
(ground-truth-assisted) association, each through the same triangulation and filters.
Reconstruction: stereo only against bone lengths, one-view hands, gap filling and smoothing,
on the same tracks. Used by hands3d.analysis.compare_association and hands3d.analysis.compare_reconstruction.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import pandas as pd
import yaml

from hands3d.analysis.baselines import associate_detection_order
from hands3d.association.associate import AssociationParams, associate
from hands3d.evaluation.metrics import METHODS as RECONSTRUCTION_METHODS
from hands3d.evaluation.metrics import detected_hand_frames, evaluate, ideal_smoothing_error, track_metrics
from hands3d.evaluation.oracle import associate_oracle
from hands3d.geometry.camera import Camera
from hands3d.handframes import stack_points
from hands3d.io.rig import recorded_cameras
from hands3d.io.sheet import load_sessions
from hands3d.io.tables import empty_table, read_metadata, read_table
from hands3d.reconstruction.params import SECTIONS, ReconstructionParams
from hands3d.reconstruction.pipeline import reconstruct, reconstruct_session

SCHEMA = Path(__file__).resolve().parents[2] / "schemas" / "config.schema.yaml"


@dataclass(frozen=True)
class SessionResults:
    """A finished session's inputs and the workflow's per-camera landmarks, read from its working directory."""

    session: str
    cameras: list[Camera]
    landmarks: dict[str, pd.DataFrame]
    ground_truth: pd.DataFrame


@dataclass
class FinishedRun:
    """One session of a finished run, as its stages after extraction saw it (the cameras with inputs.json's
    decisions applied), with its ground truth (empty where the sheet names none: real footage); landmarks may come
    from another run of the session."""

    config: dict[str, Any]
    cameras: list[Camera]
    landmarks: dict[str, pd.DataFrame]
    frames: dict[str, int]
    bodies: dict[str, pd.DataFrame]
    ground_truth: pd.DataFrame


def finished_run(workdir: str | Path, configfile: str | Path, session: str,
                 landmarks_from: str | Path | None = None) -> FinishedRun:
    """A session of the run in `workdir` (config file relative to it); its landmarks tables from the run in
    `landmarks_from` if given (the same session, e.g. another machine's)."""
    workdir = Path(workdir)
    config = load_config(workdir / configfile)
    sheet = load_sessions(workdir / config["sessions"] if not Path(config["sessions"]).is_absolute()
                          else config["sessions"], workdir=workdir)
    rows = sheet[sheet["session"] == session]
    if rows.empty:
        raise ValueError(f"session {session}: not in {config['sessions']}")
    names = list(rows["camera"])
    results = workdir / "results" / session
    source = Path(landmarks_from) / "results" / session if landmarks_from else results
    landmark_paths = {n: source / "landmarks" / f"{n}.parquet" for n in names}
    return FinishedRun(
        config=config,
        cameras=recorded_cameras([(n, workdir / p) for n, p in zip(names, rows["calibration"])],
                                 results / "inputs.json"),
        landmarks={n: read_table(path, "landmarks") for n, path in landmark_paths.items()},
        frames={n: read_metadata(path)["video_facts"]["frames"] for n, path in landmark_paths.items()},
        bodies={n: (read_table(results / "bodies" / f"{n}.parquet", "bodies")
                    if (results / "bodies" / f"{n}.parquet").exists() else empty_table("bodies")) for n in names},
        ground_truth=(read_table(workdir / rows["ground_truth"].iloc[0], "ground_truth") if rows["ground_truth"].iloc[0]
                      else empty_table("ground_truth")),  # real footage: none
    )


def load_config(*paths: str | Path) -> dict[str, Any]:
    """Config files merged in order (a later file's keys override, nested sections key by key, as
    `snakemake --configfile a.yaml b.yaml` does), validated against the workflow's schema, with its
    defaults filled in."""
    from snakemake.utils import validate

    if not paths:
        raise ValueError("load_config needs at least one config file")
    config: dict[str, Any] = {}
    for path in paths:
        _merge(config, yaml.safe_load(Path(path).read_text()) or {})
    validate(config, str(SCHEMA))
    return config


def add_config_arguments(parser: argparse.ArgumentParser, default_config: str | Path) -> None:
    """The --configfile (one or more, merged by :func:`load_config`) and --sessions options of the analysis commands."""
    parser.add_argument("--configfile", nargs="+", default=[str(default_config)],
                        help="config file(s), merged in order as snakemake --configfile does")
    parser.add_argument("--sessions", nargs="*",
                        help="sessions (default: every session of the sheet with ground truth)")


def _merge(base: dict[str, Any], update: Mapping[str, Any]) -> None:
    """Update `base` in place with `update`, recursing into sections that both have as mappings."""
    for key, value in update.items():
        if isinstance(value, Mapping) and isinstance(base.get(key), dict):
            _merge(base[key], value)
        else:
            base[key] = value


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
            cameras=recorded_cameras([(n, Path(workdir) / p) for n, p in zip(names, rows["calibration"])],
                                     Path(workdir) / f"results/{session}/inputs.json"),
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
                         reconstruction: ReconstructionParams, match_threshold: float = 100.0) -> pd.DataFrame:
    """One row per method (index), the ground-truth metrics of its reconstruction (with `reconstruction`, e.g.
    :meth:`ReconstructionParams.stereo_only`) as columns."""
    tracks = {
        "detection_order": associate_detection_order(landmarks, cameras),
        "hands3d": associate(landmarks, cameras, association),
        "perfect": associate_oracle(landmarks, cameras, ground_truth),
    }
    rows = {}
    for method in METHODS:
        hands3d, _ = reconstruct(landmarks, tracks[method], cameras, reconstruction)
        rows[method] = evaluate(hands3d, ground_truth, cameras, match_threshold)
    return pd.DataFrame.from_dict(rows, orient="index")[COLUMNS]


#: steps of :func:`compare_reconstructions`: name -> the reconstruction steps switched on
COMPARISON_STEPS = {
    "stereo_only": (),
    "bones": ("bones",),
    "bones+mono": ("bones", "mono"),
    "bones+mono+interpolation": ("bones", "mono", "interpolation"),
    "full": ("bones", "mono", "interpolation", "smoothing"),
}
#: metrics of :func:`compare_reconstructions`, in column order
COMPARISON_COLUMNS = [
    "hands_stereo", "hands_mono", "hands_interpolated", "recall", "recall_any_view", "recall_detected",
    "ghost_rate", "mpjpe_mm", "mpjpe_stereo_mm", "mpjpe_stereo_ideal_smoothing_mm", "mpjpe_mono_mm",
    "median_hand_error_mono_mm", "mpjpe_interpolated_mm", "jitter_mm_per_frame2", "bone_length_cv_max",
]


def compare_reconstructions(landmarks: Mapping[str, pd.DataFrame], tracks: pd.DataFrame, cameras: Sequence[Camera],
                            ground_truth: pd.DataFrame, settings: Mapping[str, Any], match_threshold: float = 100.0,
                            steps: Sequence[str] = ("stereo_only", "full")) -> pd.DataFrame:
    """Ground-truth and track metrics of one session's reconstruction with the optional steps off and on.

    settings: the config sections triangulation, filtering, bones, mono, interpolation, smoothing.
    `steps` names rows of COMPARISON_STEPS; "full" also gives "full_unsmoothed" (its values before
    smoothing). All runs use the same tracks. Returns one row per run (index), COMPARISON_COLUMNS.
    """
    params = ReconstructionParams.from_sections({name: settings.get(name) for name in SECTIONS})
    detected = detected_hand_frames(landmarks, cameras, ground_truth,
                                    stack_points(ground_truth, ["frame", "person", "side"]).keys)
    rows: dict[str, dict[str, Any]] = {}
    for step in steps:
        on = COMPARISON_STEPS[step]
        result = reconstruct_session(landmarks, tracks, cameras, params.with_steps(*on))
        tables = {step: result.hands3d}
        if "smoothing" in on:
            tables[f"{step}_unsmoothed"] = result.raw
        for name, table in tables.items():
            row = evaluate(table, ground_truth, cameras, match_threshold, detected=detected)
            row["mpjpe_stereo_ideal_smoothing_mm"] = ideal_smoothing_error(table, ground_truth, match_threshold)
            row.update(track_metrics(table))
            counts = table.drop_duplicates(["frame", "hand_id"])["method"].value_counts()
            row.update({f"hands_{m}": int(counts.get(m, 0)) for m in RECONSTRUCTION_METHODS})
            rows[name] = row
    return pd.DataFrame.from_dict(rows, orient="index")[COMPARISON_COLUMNS]


#: the reconstruction's targets: (description, test on the comparison table of one session)
TARGETS = (
    ("recall over hand-frames visible in >= 1 view >= 0.80",
     lambda t: t.loc["full", "recall_any_view"] >= 0.80),
    ("median hand error of mono rows <= 30 mm",
     lambda t: t.loc["full", "median_hand_error_mono_mm"] <= 30.0),
    ("stereo MPJPE no worse than stereo-only",
     lambda t: t.loc["full", "mpjpe_stereo_mm"] <= t.loc["stereo_only", "mpjpe_mm"]),
    ("ghost rate <= 2 %", lambda t: t.loc["full", "ghost_rate"] <= 0.02),
    ("smoothing lowers stereo MPJPE by >= 10 %",
     lambda t: t.loc["full", "mpjpe_stereo_mm"] <= 0.9 * t.loc["full_unsmoothed", "mpjpe_stereo_mm"]),
    ("smoothing lowers jitter by >= 50 %",
     lambda t: t.loc["full", "jitter_mm_per_frame2"] <= 0.5 * t.loc["full_unsmoothed", "jitter_mm_per_frame2"]),
    ("bone-length CV per track <= 5 %", lambda t: t.loc["full", "bone_length_cv_max"] <= 0.05),
)
