"""Triangulation stage on exact synthetic observations: geometry, filtering, schemas, ground-truth metrics."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from hands3d.evaluation.metrics import evaluate
from hands3d.io.tables import SCHEMAS, check_schema, conform, empty_table
from hands3d.reconstruction.params import (
    BoneParams,
    FilterParams,
    InterpolationParams,
    MonoParams,
    ReconstructionParams,
)
from hands3d.reconstruction.pipeline import reconstruct, reconstruct_session
from hands3d.reconstruction.stereo import plausible_hands

from fixtures import hand_points, landmarks_from_hands, steps

WRISTS = {0: np.array([-150.0, -200.0, 1300.0]), 1: np.array([120.0, 0.0, 1100.0])}


def scene(n_frames: int = 5) -> dict[int, list[np.ndarray]]:
    """Two hands moving slowly; hand 1 rotated."""
    return {f: [hand_points(WRISTS[0] + [3.0 * f, 0, 0]), hand_points(WRISTS[1] + [0, 2.0 * f, 0], 0.4)]
            for f in range(n_frames)}


def oracle_tracks(hands: dict[int, list], cameras: list[str]) -> pd.DataFrame:
    rows = [dict(frame=f, camera=c, detection=d, hand_id=d, person=d, side="Right")
            for f, hs in hands.items() for c in cameras for d in range(len(hs))]
    return conform(pd.DataFrame(rows), "tracks")


def ground_truth_table(hands: dict[int, list]) -> pd.DataFrame:
    rows = [pd.DataFrame({"frame": f, "person": h, "side": "Right", "landmark": np.arange(21),
                          "X": p[:, 0], "Y": p[:, 1], "Z": p[:, 2]})
            for f, hs in hands.items() for h, p in enumerate(hs)]
    return conform(pd.concat(rows), "ground_truth")


def test_exact_observations_reconstruct_to_ground_truth(rig):
    hands = scene()
    landmarks = {cam.name: landmarks_from_hands(hands, cam) for cam in rig}
    hands3d, errors = reconstruct(landmarks, oracle_tracks(hands, ["FC1", "FC2"]), rig, steps())
    check_schema(hands3d, "hands3d")
    check_schema(errors, "reprojection_errors")
    assert len(hands3d) == 5 * 2 * 21
    truth = np.concatenate([np.stack(hs) for hs in hands.values()]).reshape(-1, 3)
    assert np.abs(hands3d[["X", "Y", "Z"]].to_numpy() - truth).max() < 1e-3  # mm
    assert (hands3d["n_views"] == 2).all()
    assert hands3d["reprojection_error_px"].max() < 1e-4
    assert set(hands3d["method"]) == {"stereo"}
    assert set(errors["stage"]) == {"unfiltered", "filtered"}
    assert len(errors) == 2 * 2 * len(hands3d)  # every point, both views, both stages

    metrics = evaluate(hands3d, ground_truth_table(hands), rig)
    assert metrics["mpjpe_mm"] < 1e-3
    assert metrics["recall"] == 1.0 and metrics["ghost_rate"] == 0.0
    assert metrics["id_switches"] == 0 and metrics["ids_per_gt_hand"] == 1.0
    assert metrics["person_accuracy"] == 1.0 and metrics["side_accuracy"] == 1.0


def test_ghost_pairing_is_filtered_and_counted(rig):
    """Pairing hand 0 in FC1 with hand 1 in FC2 gives a ghost: high error, long bones, dropped by filters.

    The two hands are at different heights, so the ghost is far from the epipolar lines; two hands on
    the same epipolar line would make a geometrically consistent ghost that only tracking can reject.
    """
    hands = scene(3)
    landmarks = {cam.name: landmarks_from_hands(hands, cam) for cam in rig}
    tracks = oracle_tracks(hands, ["FC1", "FC2"])
    swapped = tracks["camera"] == "FC2"
    tracks.loc[swapped, "hand_id"] = 1 - tracks.loc[swapped, "hand_id"]
    no_filters = FilterParams(max_reprojection_error_px=None, max_bone_length=None, max_hand_span=None)
    unfiltered, _ = reconstruct(landmarks, tracks, rig, steps(filtering=no_filters))
    metrics = evaluate(unfiltered, ground_truth_table(hands), rig)
    assert metrics["ghost_rate"] == 1.0 and metrics["recall"] == 0.0
    filtered, errors = reconstruct(landmarks, tracks, rig, steps())
    assert filtered.empty
    assert (errors["stage"] == "unfiltered").sum() > 0 and (errors["stage"] == "filtered").sum() == 0


def test_low_confidence_view_and_one_view_hands_are_not_triangulated(rig):
    hands = scene(2)
    landmarks = {cam.name: landmarks_from_hands(hands, cam) for cam in rig}
    fc2 = landmarks["FC2"]
    fc2.loc[(fc2["frame"] == 0) & (fc2["detection"] == 1), "handedness_score"] = 0.3
    landmarks["FC2"] = fc2[~((fc2["frame"] == 1) & (fc2["detection"] == 0))]
    hands3d, _ = reconstruct(landmarks, oracle_tracks(hands, ["FC1", "FC2"]), rig,
                             steps(filtering=FilterParams(min_confidence=0.5)))
    kept = set(map(tuple, hands3d[["frame", "hand_id"]].drop_duplicates().to_numpy()))
    assert kept == {(0, 0), (1, 1)}


def test_completeness_filter_drops_partial_hands_only_when_asked(rig):
    hands = scene(1)
    landmarks = {cam.name: landmarks_from_hands(hands, cam) for cam in rig}
    fc1 = landmarks["FC1"]
    landmarks["FC1"] = fc1[~((fc1["detection"] == 0) & (fc1["landmark"] == 8))]
    tracks = oracle_tracks(hands, ["FC1", "FC2"])
    strict, _ = reconstruct(landmarks, tracks, rig, steps(filtering=FilterParams(require_complete=True)))
    assert set(strict["hand_id"]) == {1}
    lenient, _ = reconstruct(landmarks, tracks, rig, steps(filtering=FilterParams(require_complete=False)))
    assert (lenient["hand_id"] == 0).sum() == 20 and (lenient["hand_id"] == 1).sum() == 21


def test_plausibility_rejects_stretched_hands():
    good = hand_points(np.zeros(3))[None]
    stretched = good.copy()
    stretched[0, 8] += [0, 300, 0]
    filtering = FilterParams()
    assert plausible_hands(np.concatenate([good, stretched]), filtering).tolist() == [True, False]
    partial = good.copy()
    partial[0, 3:] = np.nan
    assert plausible_hands(partial, filtering).tolist() == [True]


def test_empty_tracks_give_empty_tables_with_schema(rig):
    hands3d, errors = reconstruct({"FC1": conform(pd.DataFrame(columns=SCHEMAS["landmarks"]), "landmarks")},
                                  conform(pd.DataFrame(columns=SCHEMAS["tracks"]), "tracks"), rig, steps())
    check_schema(hands3d, "hands3d")
    check_schema(errors, "reprojection_errors")
    assert hands3d.empty and errors.empty


def test_hands_of_one_camera_only_give_empty_tables_and_say_why(rig, caplog):
    # a session whose second camera detects nothing: every tracked hand-frame has one view, and every step
    # (gap filling, smoothing, sides) runs on no hand-frame without failing
    hands = scene(12)
    tracks = oracle_tracks(hands, ["FC1"])
    tracks = tracks[~tracks["frame"].isin([4, 5])]  # gaps too
    landmarks = {"FC1": landmarks_from_hands(hands, rig[0]), "FC2": empty_table("landmarks")}
    with caplog.at_level("WARNING", logger="hands3d.reconstruction.pipeline"):
        result = reconstruct_session(landmarks, tracks, rig, ReconstructionParams())
    check_schema(result.hands3d, "hands3d")
    assert result.hands3d.empty and result.raw.empty
    assert "20 tracked hand-frames, none reconstructed (seen by two or more views: 0)" in caplog.text


def test_identity_metrics_count_switches_and_permuted_persons(rig):
    hands = scene(6)
    truth = ground_truth_table(hands)
    rec = truth.rename(columns={"person": "hand_id"}).assign(n_views=2, reprojection_error_px=0.0,
                                                             method="stereo")
    rec["person"] = 1 - rec["hand_id"]  # labels permuted: still 100 % person accuracy
    # hand_id 0 follows GT hand 0 for frames 0-2 and GT hand 1 for frames 3-5 (and vice versa): 2 switches
    late = rec["frame"] >= 3
    rec.loc[late, "hand_id"] = 1 - rec.loc[late, "hand_id"]
    rec.loc[late & (rec["landmark"] >= 0), "side"] = "Left"  # wrong side on half the frames
    metrics = evaluate(conform(rec, "hands3d"), truth, rig)
    assert metrics["id_switches"] == 2
    assert metrics["ids_per_gt_hand"] == 2.0
    assert metrics["person_accuracy"] == 1.0  # person followed the true hand, under swapped labels
    assert metrics["side_accuracy"] == pytest.approx(0.5)
    assert metrics["mpjpe_mm"] < 1e-9 and metrics["ghost_rate"] == 0.0


def gappy_scene(rig, missing: set[int], n_frames: int = 30):
    """One hand moving steadily, seen by both cameras except in the `missing` frames (by none there)."""
    hands = {f: [hand_points(WRISTS[0] + [4.0 * f, 2.0 * f, 0.0], 0.01 * f)] for f in range(n_frames)}
    seen = {f: ([] if f in missing else hs) for f, hs in hands.items()}
    landmarks = {cam.name: landmarks_from_hands(seen, cam) for cam in rig}
    tracks = oracle_tracks({f: hs for f, hs in seen.items() if hs}, ["FC1", "FC2"])
    return hands, landmarks, tracks


def test_gap_filling_limits(rig):
    short, long_gap = {8, 9, 10}, set(range(16, 24))  # 3 and 8 frames that no camera saw
    hands, landmarks, tracks = gappy_scene(rig, short | long_gap)
    result = reconstruct_session(landmarks, tracks, rig, steps(interpolation=InterpolationParams(max_gap_frames=5)))
    per_frame = result.hands3d.drop_duplicates(["frame", "hand_id"]).set_index("frame")
    assert set(per_frame.index) == set(range(30)) - long_gap  # the long gap stays empty
    assert (per_frame.loc[sorted(short), "method"] == "interpolated").all()
    filled = result.hands3d[result.hands3d["method"] == "interpolated"]
    assert (filled["n_views"] == 0).all() and filled["reprojection_error_px"].isna().all()
    assert set(filled["hand_id"]) == {0} and set(filled["person"]) == {0}
    got = filled.sort_values(["frame", "landmark"])[["X", "Y", "Z"]].to_numpy().reshape(3, 21, 3)
    ends = [hands[7][0], hands[11][0]]
    expected = np.stack([ends[0] + (f - 7) / 4 * (ends[1] - ends[0]) for f in sorted(short)])
    np.testing.assert_allclose(got, expected, atol=1e-6)  # linear between the frames around the gap
    # never before the first or after the last reconstructed frame, and only up to max_gap_frames
    exact = reconstruct_session(landmarks, tracks, rig, steps(interpolation=InterpolationParams(max_gap_frames=2)))
    assert not (exact.hands3d["method"] == "interpolated").any()
    assert exact.hands3d["frame"].min() == 0 and exact.hands3d["frame"].max() == 29


def test_full_reconstruction_keeps_the_schemas_and_the_unsmoothed_values(rig):
    hands, landmarks, tracks = gappy_scene(rig, {12, 13})
    landmarks["FC2"] = landmarks["FC2"][~landmarks["FC2"]["frame"].between(20, 22)]  # one view only
    tracks = tracks[~((tracks["camera"] == "FC2") & tracks["frame"].between(20, 22))]
    result = reconstruct_session(landmarks, tracks, rig, ReconstructionParams())
    for table in (result.hands3d, result.raw):
        check_schema(table, "hands3d")
        assert (table.groupby(["frame", "hand_id"]).size() == 21).all()
    check_schema(result.errors, "reprojection_errors")
    methods = result.hands3d.drop_duplicates("frame").set_index("frame")["method"]
    assert methods.loc[[12, 13]].tolist() == ["interpolated"] * 2
    assert methods.loc[[20, 21, 22]].tolist() == ["mono"] * 3
    assert (result.hands3d.loc[result.hands3d["method"] == "mono", "n_views"] == 1).all()
    pd.testing.assert_frame_equal(result.hands3d[["frame", "hand_id", "landmark", "method", "n_views"]],
                                  result.raw[["frame", "hand_id", "landmark", "method", "n_views"]])
    assert not np.allclose(result.hands3d[["X", "Y", "Z"]], result.raw[["X", "Y", "Z"]])
    truth = np.stack([hands[f][0] for f in methods.index])
    for table in (result.hands3d, result.raw):
        xyz = table.sort_values(["frame", "landmark"])[["X", "Y", "Z"]].to_numpy().reshape(-1, 21, 3)
        assert np.linalg.norm(xyz - truth, axis=-1).mean() < 2.0
    filtered = result.errors[result.errors["stage"] == "filtered"]
    mono_errors = filtered[filtered["frame"].between(20, 22)]
    assert set(mono_errors["camera"]) == {"FC1"}  # a mono point's error is in the view it came from


def test_gaps_are_not_filled_against_the_motion_or_the_detections(rig):
    # the hand speeds away right before an unseen gap and is back right after it: no straight line
    hands, landmarks, tracks = gappy_scene(rig, {8, 9, 10})
    fast = {7: [hands[7][0] + [60.0, 0.0, 0.0]], 11: [hands[11][0] + [-60.0, 0.0, 0.0]]}
    for frame, hs in fast.items():
        for cam in rig:
            table = landmarks[cam.name]
            landmarks[cam.name] = pd.concat([table[table["frame"] != frame], landmarks_from_hands({frame: hs}, cam)],
                                            ignore_index=True)
    checked = reconstruct_session(landmarks, tracks, rig, steps(interpolation=InterpolationParams(max_gap_frames=5)))
    assert not (checked.hands3d["method"] == "interpolated").any()
    no_speed_check = InterpolationParams(max_gap_frames=5, max_speed_change_mm=None)
    unchecked = reconstruct_session(landmarks, tracks, rig, steps(interpolation=no_speed_check))
    assert (unchecked.hands3d["method"] == "interpolated").sum() == 3 * 21

    # the track's own detection in a gap frame (one view, not reconstructed) is far from the filled hand
    hands, landmarks, tracks = gappy_scene(rig, {8, 9, 10})
    away = {9: [hands[9][0] + [0.0, 150.0, 0.0]]}
    landmarks["FC1"] = pd.concat([landmarks["FC1"], landmarks_from_hands(away, rig[0])], ignore_index=True)
    tracks = conform(pd.concat([tracks, pd.DataFrame([dict(frame=9, camera="FC1", detection=0, hand_id=0,
                                                           person=0, side="Right")])]), "tracks")
    contradicted = reconstruct_session(landmarks, tracks, rig,
                                       steps(interpolation=InterpolationParams(max_gap_frames=5)))
    assert not (contradicted.hands3d["method"] == "interpolated").any()  # the whole gap, not just frame 9


def test_a_gap_next_to_a_one_view_hand_is_filled_only_when_mono_endpoints_is_on(rig):
    # frames 10-11 seen by no view, frames 12-13 by FC1 only (mono), stereo elsewhere
    hands, landmarks, tracks = gappy_scene(rig, {10, 11})
    landmarks["FC2"] = landmarks["FC2"][~landmarks["FC2"]["frame"].between(12, 13)]
    tracks = tracks[~((tracks["camera"] == "FC2") & tracks["frame"].between(12, 13))]

    def methods(interpolation):
        result = reconstruct_session(landmarks, tracks, rig,
                                     steps(bones=BoneParams(), mono=MonoParams(), interpolation=interpolation))
        return result.hands3d.drop_duplicates("frame").set_index("frame")["method"]

    assert not InterpolationParams().mono_endpoints  # the default: between two stereo hand-frames only
    strict = methods(InterpolationParams(max_gap_frames=5))
    assert strict.loc[[9, 12, 13, 14]].tolist() == ["stereo", "mono", "mono", "stereo"]
    assert not strict.index.isin([10, 11]).any()  # frame 9 is stereo but frame 12 is mono: no fill
    loose = methods(InterpolationParams(max_gap_frames=5, mono_endpoints=True))
    assert loose.loc[[10, 11]].tolist() == ["interpolated"] * 2
