"""The limits of depth from size: a person's other hand as the size, one-view placement against stereo."""

from __future__ import annotations

import numpy as np
import pandas as pd

from hands3d.analysis.size_limits import (
    one_view_errors,
    one_view_table,
    other_hand_errors,
    placement_errors,
    running_median,
    smoothed_errors,
)
from hands3d.io.tables import conform
from hands3d.reconstruction.bones import bones
from hands3d.reconstruction.params import ReconstructionParams
from hands3d.reconstruction.state import Hands, gather_observations
from hands3d.reconstruction.stereo import stereo
from reconstruction.test_mono_size import _table

from fixtures import hand_pose, udiva_like_rig

CAMERAS = udiva_like_rig()


def test_a_persons_other_hand_costs_the_log_ratio_of_their_sizes_and_the_true_ratio_is_taken_apart():
    lengths = pd.DataFrame({"session": ["s", "s", "s", "t"], "person": [0, 0, 1, 0],
                            "side": ["Left", "Right", "Left", "Left"], "bones": [500.0, 550.0, 600.0, 520.0],
                            "true_scale": [1.0, 1.02, 1.1, 1.0]})
    out = other_hand_errors(lengths)
    assert len(out) == 1  # only person 0 of session s has both hands
    row = out.iloc[0]
    assert np.isclose(row["log_ratio"], np.log(500 / 550))
    assert np.isclose(row["log_ratio_true"], np.log(1 / 1.02))
    assert np.isclose(row["residual"], np.log(500 / 550) - np.log(1 / 1.02))


def test_the_running_median_counts_frames_not_values():
    frames = np.array([0, 1, 2, 10, 11])
    values = pd.Series([1.0, 5.0, 2.0, 7.0, 9.0])
    np.testing.assert_allclose(running_median(values, frames, 3), [3.0, 2.0, 3.5, 8.0, 8.0])
    np.testing.assert_allclose(running_median(values, frames, 1), values)


def test_each_tracks_median_and_windows_are_per_track_and_view():
    table = pd.DataFrame({"session": "s", "hand_id": [0, 0, 0, 1, 1], "view": 0, "frame": [0, 1, 2, 0, 1],
                          "log_ratio": [0.1, 0.3, 0.2, -0.4, -0.2]})
    out = smoothed_errors(table, windows=(1, 3))
    np.testing.assert_allclose(out["w1"], table["log_ratio"])
    np.testing.assert_allclose(out["w3"], [0.2, 0.2, 0.25, -0.3, -0.3])
    np.testing.assert_allclose(out["track"], [0.2, 0.2, 0.2, -0.3, -0.3])


def _rigid_moving_hand(n: int) -> np.ndarray:
    """(n, 21, 3) a right hand of one pose (its thumb's base moves with the curl, so the curl stays) moving and
    turning in front of the rig."""
    t = np.linspace(0.0, 1.0, n)
    return np.stack([hand_pose("Right", np.array([-100.0 + 80.0 * s, 20.0 * np.sin(3 * s), 1250.0 + 60.0 * s]),
                               np.array([np.cos(s), 0.1, -0.6 + 0.3 * s]), curl=0.3, roll=0.2) for s in t])


def _observed(world_scale: float):
    n = 20
    hand = _rigid_moving_hand(n)
    landmarks = {c.name: _table(hand, c, range(n), world_scale) for c in CAMERAS}
    tracks = pd.DataFrame([(f, c.name, 0, 0, 0, "Right") for f in range(n) for c in CAMERAS],
                          columns=["frame", "camera", "detection", "hand_id", "person", "side"])
    params = ReconstructionParams()
    obs = gather_observations({k: conform(v, "landmarks") for k, v in landmarks.items()}, tracks, CAMERAS)
    hands = bones(stereo(Hands.empty(len(CAMERAS)), obs, CAMERAS, params), obs, CAMERAS, params)
    return n, placement_errors(obs, hands, CAMERAS, params)


def test_a_hand_placed_from_each_view_with_its_own_exact_size_meets_its_stereo_depth():
    n, placed = _observed(world_scale=1.0)
    assert len(placed) == 2 * n and set(placed["view"]) == {0, 1}  # every stereo hand-frame, from each view
    assert np.abs(placed["log_ratio"]).max() < 1e-3  # exact projections: the same depth within 0.1 %
    assert (placed["depth_sigma_mm"] > 0.05 * placed["depth_mm"]).all()  # the track's 7 % size uncertainty
    # MediaPipe's world landmarks 20 % too small only start the fit nearer; the lengths decide the depth
    _, placed = _observed(world_scale=0.8)
    assert np.abs(placed["log_ratio"]).max() < 1e-3


def test_a_hand_never_seen_in_stereo_is_scored_against_its_truth_with_its_size_source():
    n = 20
    stereo_hand = _rigid_moving_hand(n)  # person 0's left (hand_id 0): seen by both cameras
    hidden = stereo_hand + np.array([180.0, 0.0, 40.0])  # person 0's right (hand_id 1): camera 1 only, same size
    landmarks = {}
    for camera in CAMERAS:
        table = _table(stereo_hand, camera, range(n), 1.0)
        if camera is CAMERAS[0]:
            table = pd.concat([table, _table(hidden, camera, range(n), 0.9).assign(detection=1)], ignore_index=True)
        landmarks[camera.name] = conform(table, "landmarks")
    rows = [(f, c.name, 0, 0, 0, "Left") for f in range(n) for c in CAMERAS]
    rows += [(f, CAMERAS[0].name, 1, 1, 0, "Right") for f in range(n)]
    tracks = pd.DataFrame(rows, columns=["frame", "camera", "detection", "hand_id", "person", "side"])
    truth = pd.concat([pd.DataFrame({"frame": f, "person": 0, "side": side, "landmark": np.arange(21),
                                     "X": hand[f, :, 0], "Y": hand[f, :, 1], "Z": hand[f, :, 2]})
                       for f in range(n) for side, hand in (("Left", stereo_hand), ("Right", hidden))],
                      ignore_index=True)
    params = ReconstructionParams()  # from_size off: the study switches it on itself
    obs = gather_observations(landmarks, tracks, CAMERAS)
    hands = bones(stereo(Hands.empty(len(CAMERAS)), obs, CAMERAS, params), obs, CAMERAS, params)
    out = one_view_errors(obs, hands.lengths, truth, CAMERAS, params)
    assert len(out) == n and set(out["hand_id"]) == {1} and set(out["source"]) == {"person"}
    assert out["error_mm"].max() < 3.0  # exact projections and the person's other hand's exact size
    assert np.abs(out["along_mm"]).max() < 3.0
    np.testing.assert_allclose(out["depth_mm"], np.linalg.norm(hidden[:, 0] - CAMERAS[0].center, axis=1))
    stated = out["depth_sigma_mm"] / out["depth_mm"] / params.mono.size_sigma_person  # and a little image noise
    assert (stated > 0.99).all() and (stated < 1.1).all()
    off = 1.2 * params.mono.size_sigma_person  # every hand-frame this far off along its ray: outside its sigma
    table = one_view_table(out.assign(session="s", along_mm=off * out["depth_mm"]))
    pooled = table[table["session"] == "all"].iloc[0]
    assert pooled["hand_frames"] == n and np.isclose(pooled["depth_error"], off) and pooled["within_sigma"] == 0.0
    table = one_view_table(out.assign(session="s", along_mm=0.8 * out["depth_sigma_mm"]))
    assert table[table["session"] == "all"].iloc[0]["within_sigma"] == 1.0
