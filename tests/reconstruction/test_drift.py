"""Drift detection: a camera turned mid-session found and placed at its frame, nothing found without a turn,
a slow drift told from a bump, the stated uncertainty against the scatter over noise seeds."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from hands3d.geometry.projection import project
from hands3d.geometry.refinement import apply_increment, rotation_exp
from hands3d.io.tables import conform
from hands3d.reconstruction.calibration_refinement import Candidates, RefinementParams, refine_cameras
from hands3d.reconstruction.drift import detect_drift, refine_and_detect
from hands3d.viz.plots import plot_calibration_refinement

from fixtures import landmarks_from_hands, ring_rig, scene, udiva_like_rig

N_FRAMES, BUMP_FRAME, PER_FRAME = 300, 100, 30
#: camera 2 turns by 1 deg about this axis (its own frame)
AXIS = np.array([0.3, -0.8, 0.5]) / np.linalg.norm([0.3, -0.8, 0.5])


def rigs():
    return {"two cameras": (udiva_like_rig(), np.array([0.0, 0.0, 1500.0])),
            "three cameras": (ring_rig(3), np.array([0.0, 0.0, 900.0]))}


def session(cameras, target, turn_deg, noise_px=0.0, seed=0, slow=False, bump_frame=BUMP_FRAME):
    """Candidates of N_FRAMES frames of PER_FRAME points in a 600 mm cube around `target`: camera 2 turned by
    `turn_deg` about AXIS from `bump_frame` on (or, `slow`, linearly from 0 to `turn_deg` over the session)."""
    rng = np.random.default_rng(seed)
    frames = np.repeat(np.arange(N_FRAMES), PER_FRAME)
    points = target + rng.uniform(-300.0, 300.0, (frames.size, 3))
    pixels = np.stack([project(points, c) for c in cameras], axis=1)
    if slow:
        angles = turn_deg * frames / (N_FRAMES - 1)
    else:
        angles = np.where(frames >= bump_frame, turn_deg, 0.0)
    for angle in np.unique(angles):
        if angle == 0.0:
            continue
        rows = angles == angle
        turned = apply_increment(cameras[1], np.r_[np.radians(angle) * AXIS, np.zeros(4)])
        pixels[rows, 1] = project(points[rows], turned)
    pixels = pixels + rng.normal(0.0, noise_px, pixels.shape) if noise_px else pixels
    weights = np.ones(pixels.shape[:2])
    return Candidates(points, pixels, weights, np.zeros(pixels.shape[:2]), frames)


@pytest.mark.parametrize("name", ["two cameras", "three cameras"])
@pytest.mark.parametrize("bump_frame", [BUMP_FRAME, 137])
def test_a_bump_of_one_degree_is_found_at_its_frame(name, bump_frame):
    cameras, target = rigs()[name]
    drift = detect_drift(session(cameras, target, 1.0, bump_frame=bump_frame), cameras, RefinementParams())
    assert drift["detected"] == "bump" and drift["camera"] == cameras[1].name
    assert abs(drift["change_frame"] - bump_frame) <= 2
    report = drift["cameras"][cameras[1].name]
    assert report["step_deg"] == pytest.approx(1.0, abs=1e-6)
    for window in report["windows"]:
        if window["stop"] <= bump_frame:
            assert window["rotation_deg"] < 1e-6
        elif window["start"] >= bump_frame:
            assert window["rotation_deg"] == pytest.approx(1.0, abs=1e-6)
            assert np.allclose(window["rotation_vector_deg"], AXIS, atol=1e-6)
    for other in cameras[2:]:  # a camera that stayed
        assert drift["cameras"][other.name]["detected"] == "none"
        assert max(w["rotation_deg"] for w in drift["cameras"][other.name]["windows"]) < 1e-6


@pytest.mark.parametrize("name", ["two cameras", "three cameras"])
def test_no_bump_nothing_detected(name):
    cameras, target = rigs()[name]
    drift = detect_drift(session(cameras, target, 0.0), cameras, RefinementParams())
    assert drift["detected"] == "none" and drift["change_frame"] is None
    assert max(w["rotation_deg"] for w in drift["cameras"][cameras[1].name]["windows"]) < 1e-6


@pytest.mark.parametrize("seed", [11, 12, 13, 14, 15])
def test_noise_alone_gives_no_false_alarm_and_a_bump_is_still_found(seed):
    cameras, target = rigs()["two cameras"]
    quiet = detect_drift(session(cameras, target, 0.0, noise_px=2.0, seed=seed), cameras, RefinementParams())
    assert quiet["detected"] == "none"
    bumped = detect_drift(session(cameras, target, 1.0, noise_px=2.0, seed=seed), cameras, RefinementParams())
    assert bumped["detected"] == "bump" and abs(bumped["change_frame"] - BUMP_FRAME) <= 2


@pytest.mark.parametrize("name", ["two cameras", "three cameras"])
def test_a_slow_drift_is_reported_as_drift(name):
    cameras, target = rigs()[name]
    drift = detect_drift(session(cameras, target, 1.0, slow=True), cameras, RefinementParams())
    assert drift["detected"] == "drift" and drift["camera"] == cameras[1].name
    assert drift["cameras"][cameras[1].name]["trend_deg"] == pytest.approx(1.0, abs=0.05)


def test_the_stated_sigma_matches_the_scatter_over_noise_seeds():
    cameras, target = rigs()["two cameras"]
    estimates, sigmas = [], []
    for seed in range(40):
        windows = detect_drift(session(cameras, target, 0.0, noise_px=2.0, seed=100 + seed), cameras,
                               RefinementParams())["cameras"]["FC2"]["windows"]
        estimates.append([w["rotation_vector_deg"] for w in windows])
        sigmas.append([w["rotation_vector_sigma_deg"] for w in windows])
    ratio = np.mean(sigmas, axis=0) / np.std(estimates, axis=0)  # (windows, 3)
    assert 0.7 < ratio.min() and ratio.max() < 1.4, ratio


def test_the_turned_camera_is_recovered_as_its_rotation():
    # the estimator's convention: the window's rotation turns the given camera into the true one
    cameras, target = rigs()["two cameras"]
    drift = detect_drift(session(cameras, target, 1.0), cameras, RefinementParams())
    last = drift["cameras"]["FC2"]["windows"][-1]
    turned = rotation_exp(np.radians(last["rotation_vector_deg"])) @ cameras[1].R
    truth = apply_increment(cameras[1], np.r_[np.radians(1.0) * AXIS, np.zeros(4)]).R
    assert np.abs(turned - truth).max() < 1e-8


def test_the_report_figure_is_written_with_and_without_windows(tmp_path):
    cameras, target = rigs()["three cameras"]
    report = {"decision": "kept", "reprojection_error_px": {"before": {"median": 1.0}, "after": {"median": 1.0}},
              "drift": detect_drift(session(cameras, target, 1.0), cameras, RefinementParams())}
    plot_calibration_refinement(report, tmp_path / "drift.png", "session s")
    few = {"drift": detect_drift(session(cameras, target, 1.0), cameras, RefinementParams(drift_min_points=10**6))}
    plot_calibration_refinement(few, tmp_path / "none.png")
    for name in ("drift.png", "none.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(tmp_path.glob(".*"))


def test_segments_refine_each_side_of_the_bump_alone():
    cameras, target = rigs()["two cameras"]
    candidates = session(cameras, target, 1.0)
    assert detect_drift(candidates, cameras, RefinementParams())["segments"] == []
    drift = detect_drift(candidates, cameras, RefinementParams(segments=True))
    before, after = drift["segments"]
    assert (before["start"], before["stop"], after["start"], after["stop"]) == (0, drift["change_frame"],
                                                                               drift["change_frame"], N_FRAMES)
    assert before["decision"] == "kept" and before["cameras"]["FC2"]["rotation_change_deg"] == 0.0
    assert after["decision"] == "refined", after["reason"]
    assert after["cameras"]["FC2"]["rotation_change_deg"] == pytest.approx(1.0, abs=1e-6)
    assert after["cameras"]["FC2"]["centre_change_mm"] < 1e-6


def test_the_refinement_stage_reports_drift_from_the_tracked_hands(rig):
    # the workflow's path: landmarks tables and tracks of the fixtures' four hands, camera 2 turned at frame 30
    n_frames, turn = 60, 30
    hands = scene(n_frames, seed=3)
    by_frame = {f: [hands[key][f] for key in sorted(hands)] for f in range(n_frames)}
    turned = apply_increment(rig[1], np.r_[np.radians(1.0) * AXIS, np.zeros(4)])
    early = landmarks_from_hands({f: h for f, h in by_frame.items() if f < turn}, rig[1])
    late = landmarks_from_hands({f: h for f, h in by_frame.items() if f >= turn}, turned)
    landmarks = {"FC1": landmarks_from_hands(by_frame, rig[0]), "FC2": pd.concat([early, late], ignore_index=True)}
    rows = [dict(frame=f, camera=c.name, detection=d, hand_id=d, person=d // 2, side="Right")
            for f, hs in by_frame.items() for c in rig for d in range(len(hs))]
    tracks = conform(pd.DataFrame(rows), "tracks")
    params = RefinementParams(drift_window_frames=10, drift_min_points=50)
    refined = refine_and_detect(landmarks, tracks, rig, "extrinsics", params)
    drift = refined.report.pop("drift")
    assert drift["detected"] == "bump" and abs(drift["change_frame"] - turn) <= 2
    assert drift["cameras"]["FC2"]["step_deg"] == pytest.approx(1.0, abs=1e-6)
    plain = refine_cameras(landmarks, tracks, rig, "extrinsics", params)
    assert refined.report == plain.report and refined.cameras == plain.cameras
    quiet = refine_and_detect({"FC1": landmarks["FC1"], "FC2": landmarks_from_hands(by_frame, rig[1])}, tracks, rig,
                              "extrinsics", params)
    assert quiet.report["drift"]["detected"] == "none"
