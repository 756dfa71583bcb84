# Sample sheet, validation, wildcard constraints and input functions shared by every stage.

import os
import re
from pathlib import Path

from snakemake.utils import min_version, validate

from hands3d.provenance import source_hash
from hands3d.sheet import load_sessions

min_version("9.0")


validate(config, schema="../workflow/schemas/config.schema.yaml")

SHEET = load_sessions(config["sessions"])
for _row in SHEET.to_dict("records"):
    validate(_row, schema="../workflow/schemas/sessions.schema.yaml")
SESSIONS = list(dict.fromkeys(SHEET["session"]))
CAMERAS = sorted(set(SHEET["camera"]))
DEMO_SESSIONS = list(config["demo"].get("sessions", {}))


wildcard_constraints:
    session="|".join(map(re.escape, SESSIONS)) if SESSIONS else "[A-Za-z0-9_-]+",
    camera="[A-Za-z0-9_-]+",


# Library code behind each stage; a change reruns that stage (see hands3d.provenance).
CODE = {
    "demo": source_hash(["hands3d.synthetic", "hands3d.camera", "hands3d.calibration", "hands3d.tables"]),
    "inputs": source_hash(["hands3d.inputs", "hands3d.video", "hands3d.calibration", "hands3d.camera"]),
    "landmarks": source_hash(["hands3d.landmarks", "hands3d.video", "hands3d.tables"]),
    "association": source_hash(["hands3d.association", "hands3d.calibration", "hands3d.camera",
                                "hands3d.projection", "hands3d.triangulation", "hands3d.tables"]),
    "triangulation": source_hash(["hands3d.reconstruction", "hands3d.triangulation", "hands3d.projection",
                                  "hands3d.bones", "hands3d.mono", "hands3d.smoothing",
                                  "hands3d.calibration", "hands3d.camera", "hands3d.tables"]),
    "plots": source_hash(["hands3d.plots", "hands3d.exports"]),
    "overlays": source_hash(["hands3d.overlay", "hands3d.faces", "hands3d.exports", "hands3d.projection",
                             "hands3d.video", "hands3d.calibration", "hands3d.camera", "hands3d.tables"]),
    "exports": source_hash(["hands3d.exports", "hands3d.tables"]),
    "evaluation": source_hash(["hands3d.evaluation", "hands3d.summary", "hands3d.bones", "hands3d.baselines",
                               "hands3d.association", "hands3d.projection", "hands3d.tables"]),
}


def session_rows(session):
    return SHEET[SHEET["session"] == session]


def cameras_of(session):
    """Camera names of a session, in sheet order."""
    return list(session_rows(session)["camera"])


def video_file(wildcards):
    rows = session_rows(wildcards.session)
    rows = rows[rows["camera"] == wildcards.camera]
    if rows.empty:
        raise ValueError(f"session {wildcards.session} has no camera {wildcards.camera} in {config['sessions']}")
    return rows["video"].iloc[0]


def calibration_files(wildcards):
    """Calibration file of each camera of the session, in sheet order (a file may repeat)."""
    return list(session_rows(wildcards.session)["calibration"])


def landmark_files(wildcards):
    return [f"results/{wildcards.session}/landmarks/{camera}.parquet" for camera in cameras_of(wildcards.session)]


def ground_truth_file(wildcards):
    """The session's ground_truth.parquet, or nothing."""
    path = session_rows(wildcards.session)["ground_truth"].iloc[0]
    return [path] if path else []


def all_outputs(wildcards):
    outputs = ["results/summary.tsv"]
    for session in SESSIONS:
        outputs += [
            f"results/{session}/tracks.parquet",
            f"results/{session}/hands3d.parquet",
            f"results/{session}/plots/reprojection_error.png",
            f"results/{session}/evaluation.json",
            f"results/{session}/plots/track_timeline.png",
            f"results/{session}/plots/wrist_trajectories.png",
            f"results/{session}/plots/bone_lengths.png",
        ]
        if config["overlays"]["enabled"]:
            outputs += [f"results/{session}/overlay/{camera}.mp4" for camera in cameras_of(session)]
        if config["exports"]["csv"]:
            outputs.append(f"results/{session}/exports/hands3d_wide.csv")
        if config["exports"]["trc"]:
            outputs.append(f"results/{session}/exports/trc")
    return outputs
