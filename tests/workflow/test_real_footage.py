"""Real footage end to end: 36 frames of Pose2Sim's Demo_SinglePerson (4 cameras, Qualisys calibration) through
the whole workflow with `snakemake`, persons first.

Asserted is what the design guarantees, not MediaPipe's exact output (it differs between CPUs): every 3D hand
belongs to a body, none lies on a leg or foot of the person (checked against MediaPipe Pose run on its own
per camera and triangulated, hands3d.evaluation.real_footage), and each hand's side is the side of the body's
wrist it is at. The same clip with the body stage off (the palm detector alone, the workflow before bodies) puts 3D
hands on his feet: the check can fail.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from hands3d.analysis.comparison import finished_run
from hands3d.analysis.one_view_bodies import VARIANTS, one_view_cases
from hands3d.evaluation.real_footage import RealMetricParams, pose_reference, score_hands
from hands3d.handframes import stack_points
from hands3d.io.calibration import write_opencv_yaml
from hands3d.io.qualisys import qualisys_cameras
from hands3d.io.tables import check_schema, read_metadata
from hands3d.reconstruction.params import SECTIONS, ReconstructionParams

from tinyrun import REPO, copy_run, planned_jobs, snakemake

pytestmark = pytest.mark.slow

DATA = Path(__file__).resolve().parents[1] / "data" / "pose2sim"
CAMERAS = ["cam01", "cam02", "cam03", "cam04"]
SESSION = "p2s"
N_FRAMES = 36


def _workdir(root: Path, **sections) -> Path:
    """A working directory: the clip, a sheet, the shipped config with `sections` replaced."""
    root.mkdir(parents=True, exist_ok=True)
    # The sheet names per-camera YAML converted from the Qualisys file without an image size (K, D, R, T only,
    # as UDIVA ships them): each camera takes its video's size from the input check (1080 or 1088 wide).
    for name, camera in qualisys_cameras(DATA / "Calib.qca.txt").items():
        write_opencv_yaml(root / f"{name}.yml", dataclasses.replace(camera, image_size=None))
        shutil.copy(DATA / f"{name}.mp4", root / f"{name}.mp4")
    rows = ["session\tcamera\tvideo\tcalibration"] + [f"{SESSION}\t{c}\t{c}.mp4\t{c}.yml" for c in CAMERAS]
    (root / "sessions.tsv").write_text("\n".join(rows) + "\n")
    config = yaml.safe_load((REPO / "config" / "config.yaml").read_text())
    config.update({"sessions": str(root / "sessions.tsv"), "overlays": {**config["overlays"], "enabled": False},
                   "exports": {**config["exports"], "csv": False, "trc": False}}, **sections)
    (root / "config.yaml").write_text(yaml.safe_dump(config))
    return root


@pytest.fixture(scope="module")
def reference():
    """MediaPipe Pose per camera, triangulated: the person's joints (1, F, 33, 3)."""
    cameras = list(qualisys_cameras(DATA / "Calib.qca.txt").values())
    return pose_reference({c: DATA / f"{c}.mp4" for c in CAMERAS}, cameras, RealMetricParams())


@pytest.fixture(scope="module")
def persons_first(tmp_path_factory) -> Path:
    workdir = _workdir(tmp_path_factory.mktemp("real"))
    snakemake(workdir)
    return workdir


def test_bodies_and_landmarks_tables(persons_first):
    results = persons_first / "results" / SESSION
    for camera in CAMERAS:
        bodies = pd.read_parquet(results / "bodies" / f"{camera}.parquet")
        check_schema(bodies, "bodies", camera)
        meta = read_metadata(results / "bodies" / f"{camera}.parquet")
        assert meta["camera"] == camera and meta["video_facts"]["frames"] == N_FRAMES
        assert bodies["landmark"].max() == 32 and (bodies.groupby(["frame", "body"]).size() == 33).all()
        landmarks = pd.read_parquet(results / "landmarks" / f"{camera}.parquet")
        check_schema(landmarks, "landmarks", camera)
        anchored = landmarks[landmarks["body"] >= 0]
        assert set(anchored["body_side"]) <= {"Left", "Right"} and set(anchored["body"]) <= set(bodies["body"])
    for rule in ("extract_bodies", "extract_landmarks", "associate_hands"):
        assert list((persons_first / "benchmarks" / rule).rglob("*.tsv")), f"no benchmark for {rule}"


def test_every_hand_belongs_to_a_body_and_none_is_on_a_leg(persons_first, reference):
    hands3d = pd.read_parquet(persons_first / "results" / SESSION / "hands3d.parquet")
    check_schema(hands3d, "hands3d")
    assert not hands3d.empty
    assert (hands3d["person"] >= 0).all()  # unanchored detections are dropped where bodies are found
    tracks = pd.read_parquet(persons_first / "results" / SESSION / "tracks.parquet")
    assert set(tracks["hand_id"]) <= {0, 1, 2, 3} and (tracks["hand_id"] == 2 * tracks["person"] + (
        tracks["side"] == "Right")).all()  # hand_id from the body: 2 * person + side
    score = score_hands(hands3d, reference, RealMetricParams())
    assert score["hand_frames_on_leg"] == 0
    # the person's hands, not the bystander's: every 3D hand of person 0 at one of his wrists
    person0 = hands3d[hands3d["person"] == 0]
    on_wrist = score_hands(person0, reference, RealMetricParams())
    assert on_wrist["hand_frames_on_wrist"] >= 0.9 * on_wrist["hand_frames"]  # 181 of 185 on all 100 frames
    # measured 0.9 on this clip (README, "Real footage"); far above the palm detector alone (0, below)
    assert score["coverage"] >= 0.5


def test_sides_are_the_bodies_sides(persons_first, reference):
    hands3d = pd.read_parquet(persons_first / "results" / SESSION / "hands3d.parquet")
    score = score_hands(hands3d[hands3d["person"] == 0], reference, RealMetricParams())
    assert score["hand_frames_on_wrist"] > 0 and score["side_agreement"] == 1.0


def test_without_bodies_the_palm_detector_puts_hands_on_his_feet(tmp_path, reference):
    config = yaml.safe_load((REPO / "config" / "config.yaml").read_text())
    workdir = _workdir(tmp_path, bodies={**config["bodies"], "enabled": False})
    snakemake(workdir, f"results/{SESSION}/hands3d.parquet")
    assert not (workdir / "results" / SESSION / "bodies").exists()
    hands3d = pd.read_parquet(workdir / "results" / SESSION / "hands3d.parquet")
    score = score_hands(hands3d, reference, RealMetricParams())
    assert score["hand_frames_on_leg"] > 0 and score["coverage"] < 0.2
    assert np.isfinite(score["coverage"])


def test_a_pose2sim_metre_toml_gives_the_same_hands_without_running_mediapipe_again(persons_first, tmp_path):
    """Calib.toml as Pose2Sim writes it (metres, sizes of 1088 where the videos are 1080 wide) in place of the
    per-camera mm YAML after a complete run: the unit is decided from the rig, cam01 and cam02 are padding, the
    hands are the same, and neither the body stage nor the palm detector runs again."""
    spec = importlib.util.spec_from_file_location("make_examples", DATA.parent / "calibration" / "make_examples.py")
    examples = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(examples)
    workdir = copy_run(persons_first, tmp_path / "metres", sheet=False)
    (workdir / "Calib.toml").write_text(examples.anipose_toml(tuple(qualisys_cameras(DATA / "Calib.qca.txt").values()),
                                                               1e-3))
    rows = ["session\tcamera\tvideo\tcalibration"] + [f"{SESSION}\t{c}\t{c}.mp4\tCalib.toml" for c in CAMERAS]
    (workdir / "sessions.tsv").write_text("\n".join(rows) + "\n")
    jobs = planned_jobs(snakemake(workdir, "-n"))
    assert "extract_bodies" not in jobs and jobs["check_inputs"] == 1
    snakemake(workdir)
    facts = json.loads((workdir / "results" / SESSION / "inputs.json").read_text())
    assert facts["units"]["unit"] == "m" and facts["units"]["how"].startswith("auto")
    assert [facts["cameras"][c]["intrinsics"] for c in CAMERAS] == ["padding", "padding", "as calibrated",
                                                                     "as calibrated"]
    for camera in CAMERAS:
        log = (workdir / "logs" / "extract_landmarks" / SESSION / f"{camera}.log").read_text()
        assert "palm detector on 0 of" in log or "is unchanged" in log  # MediaPipe did not run again
    before = pd.read_parquet(persons_first / "results" / SESSION / "hands3d.parquet")
    after = pd.read_parquet(workdir / "results" / SESSION / "hands3d.parquet")
    pd.testing.assert_frame_equal(before.drop(columns=["X", "Y", "Z"]), after.drop(columns=["X", "Y", "Z"]))
    np.testing.assert_allclose(after[["X", "Y", "Z"]].to_numpy(), before[["X", "Y", "Z"]].to_numpy(), atol=1e-3)


def test_a_hand_left_to_one_camera_is_placed_at_its_body_wrist(persons_first):
    """Each hand left to one camera for the whole clip (its other views' detections removed, and its body wrist
    in those views): never in stereo, so without bodies it gets no 3D; with them (mono.from_body, the default)
    its wrist is triangulated with the pose wrist of the views whose hand detector did not give it, and lands
    near the hand's own stereo reconstruction from every view (hands3d.analysis.one_view_bodies)."""
    run = finished_run(persons_first, "config.yaml", SESSION)
    results = persons_first / "results" / SESSION
    wrists = pd.read_parquet(results / "body_wrists.parquet")
    check_schema(wrists, "body_wrists")
    assert set(wrists["person"]) == {0} and set(wrists["camera"]) == set(CAMERAS)
    raw = pd.read_parquet(results / "hands3d_raw.parquet")
    reference = stack_points(raw[raw["method"] == "stereo"], ["frame", "hand_id"])
    params = ReconstructionParams.from_sections({s: run.config[s] for s in SECTIONS})
    cases, pooled = one_view_cases(run.landmarks, run.cameras, pd.read_parquet(results / "tracks.parquet"), wrists,
                                   reference, params, variants={k: VARIANTS[k] for k in ("neither", "body")},
                                   min_frames=5)
    neither, body = (cases[cases["variant"] == k] for k in ("neither", "body"))
    assert len(body) >= 4  # two hands, each seen by several cameras
    assert (neither["recall"] == 0).all()
    assert (body["recall"] > 0).sum() >= len(body) // 2
    along = pooled.loc[pooled["variant"] == "body", "along"].to_numpy()
    sigma = pooled.loc[pooled["variant"] == "body", "sigma"].to_numpy()
    # measured on all 100 frames: median 34 mm at 3.3 m (the hand's size alone: 376 mm), 77 % within one sigma;
    # on these 36 frames 31 hand-frames, median 28 mm, 61 % within one sigma (bounds loose: MediaPipe's output
    # differs between CPUs)
    assert along.size >= 10 and np.median(np.abs(along)) < 100.0
    assert 0.3 <= np.mean(np.abs(along) <= sigma) <= 0.98
