# Sample sheet, validation, wildcard constraints and input functions shared by every stage.

import os
import re
from pathlib import Path

from snakemake.utils import min_version, validate

from hands3d.provenance import code_fingerprint
from hands3d.io.sheet import load_sessions
from hands3d.memory import MemoryParams, max_hands, session_frames
from hands3d.io.rig import input_check_settings
from hands3d.synthetic.settings import DemoParams

min_version("9.0")


validate(config, schema="../workflow/schemas/config.schema.yaml")

SHEET = load_sessions(config["sessions"])  # validated here, once: a bad sheet stops the run before any job
SESSIONS = list(dict.fromkeys(SHEET["session"]))
CAMERAS = sorted(set(SHEET["camera"]))
DEMO = DemoParams.from_dict(config["demo"])
DEMO_SESSIONS = list(DEMO.sessions)
MEMORY = MemoryParams.from_dict(config["memory"])
HANDS = max_hands(config["landmarks"], config["bodies"])


wildcard_constraints:
    session="|".join(map(re.escape, SESSIONS)) if SESSIONS else "[A-Za-z0-9_-]+",
    camera="[A-Za-z0-9_-]+",


# Library code behind each stage: every hands3d module its scripts import, transitively; a change
# reruns that stage and what depends on it (see hands3d.provenance).
def _scripts(*names):
    return [Path(workflow.basedir) / "scripts" / f"{name}.py" for name in names]


CODE = {
    stage: code_fingerprint(*_scripts(*scripts))
    for stage, scripts in {
        "demo": ["synthesize_demo"],
        "inputs": ["check_inputs", "check_videos"],
        "bodies": ["extract_bodies"],
        "persons": ["identify_persons"],
        "landmarks": ["extract_landmarks"],
        "association": ["associate_hands"],
        "refinement": ["refine_calibration"],
        "triangulation": ["triangulate_hands"],
        "plots": ["plot_reprojection_error", "plot_hands", "plot_calibration_refinement"],
        "overlays": ["overlay_video"],
        "exports": ["export_wide_csv", "export_trc"],
        "evaluation": ["evaluate_session", "summary"],
    }.items()
}


def memory_mb(stage):
    """mem_mb of a session-wide `stage` job: the stage's measured line at the session's frames x cameras x
    hands (hands3d.memory), times the attempt. The frames come from the landmarks tables' footers, which
    are inputs of the job: before they exist Snakemake shows the value as <TBD> and computes it when the
    job is ready to run."""

    def mem_mb(wildcards, input, attempt):
        frames = session_frames(input.landmarks)
        return MEMORY.request_mb(stage, frames, len(input.landmarks), HANDS, attempt)

    return mem_mb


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


def input_check_calibration():
    """The settings of `calibration` the input check uses: the others (refine) never rerun it."""
    return input_check_settings(config["calibration"])


def refined_calibration_file(wildcards):
    """The session's refined cameras, or nothing with calibration.refine: none."""
    if config["calibration"]["refine"] == "none":
        return []
    return f"results/{wildcards.session}/calibration_refined.yaml"


def landmark_files(wildcards):
    return expand(
        "results/{session}/landmarks/{camera}.parquet", session=wildcards.session, camera=cameras_of(wildcards.session)
    )


def body_file(wildcards):
    """The camera's bodies table, or nothing with the body stage off."""
    if not config["bodies"]["enabled"]:
        return []
    return f"results/{wildcards.session}/bodies/{wildcards.camera}.parquet"


def body_hands_file(wildcards):
    if not config["bodies"]["enabled"]:
        return []
    return f"results/{wildcards.session}/body_hands/{wildcards.camera}.parquet"


def persons_file(wildcards):
    """The session's persons table (which body tracklets are persons), or nothing with the body stage off."""
    if not config["bodies"]["enabled"]:
        return []
    return f"results/{wildcards.session}/persons.parquet"


def body_wrists_file(wildcards):
    """The session's persons' wrists in every view (one-view hands' depth), or nothing with the body stage off."""
    if not config["bodies"]["enabled"]:
        return []
    return f"results/{wildcards.session}/body_wrists.parquet"


def body_files(wildcards):
    """The bodies table of each camera of the session, in sheet order, or nothing with the body stage off."""
    if not config["bodies"]["enabled"]:
        return []
    return expand(
        "results/{session}/bodies/{camera}.parquet", session=wildcards.session, camera=cameras_of(wildcards.session)
    )


def ground_truth_file(wildcards):
    """The session's ground_truth.parquet, or nothing."""
    path = session_rows(wildcards.session)["ground_truth"].iloc[0]
    return [path] if path else []


def overlay_files(sessions):
    """The overlay video of every camera of the sessions."""
    return [
        path
        for session in sessions
        for path in expand("results/{session}/overlay/{camera}.mp4", session=session, camera=cameras_of(session))
    ]


def all_outputs(wildcards):
    outputs = ["results/summary.tsv"]
    outputs += expand(
        [
            "results/{session}/tracks.parquet",
            "results/{session}/hands3d.parquet",
            "results/{session}/plots/reprojection_error.png",
            "results/{session}/evaluation.json",
            "results/{session}/plots/track_timeline.png",
            "results/{session}/plots/wrist_trajectories.png",
            "results/{session}/plots/bone_lengths.png",
        ],
        session=SESSIONS,
    )
    if config["calibration"]["refine"] != "none":
        outputs += expand("results/{session}/plots/calibration_refinement.png", session=SESSIONS)
    if config["overlays"]["enabled"]:
        outputs += overlay_files(SESSIONS)
    if config["exports"]["csv"]:
        outputs += expand("results/{session}/exports/hands3d_wide.csv", session=SESSIONS)
    if config["exports"]["trc"]:
        outputs += expand("results/{session}/exports/trc", session=SESSIONS)
    return outputs
