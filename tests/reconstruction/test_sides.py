"""Each track's side decided again from its final 3D hands."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from hands3d.evaluation.identity import track_identity_metrics
from hands3d.reconstruction.final_tracks import tracks_with_final_sides
from hands3d.reconstruction.params import ReconstructionParams, SideParams
from hands3d.reconstruction.pipeline import reconstruct_session
from hands3d.reconstruction.sides import decide_sides

from fixtures import hand_pose, landmarks_from_hands, udiva_like_rig

CAMERAS = udiva_like_rig()


def test_strong_3d_evidence_relabels_a_track_and_weak_evidence_does_not():
    frames = np.arange(50)
    sides = decide_sides([(0, 0, "Left", 12.0, frames), (1, 1, "Right", -2.0, frames)], 3.0, 0.1)
    assert sides == {0: "Right", 1: "Right"}


def test_one_person_keeps_one_left_and_one_right_hand():
    both = np.arange(50)
    # person 0: two tracks at the same time, both voting Right; the weaker one is the left hand
    sides = decide_sides([(0, 0, "Right", 20.0, both), (1, 0, "Right", 5.0, both)], 3.0, 0.1)
    assert sides == {0: "Right", 1: "Left"}
    # one after the other they may both be right hands (one hand, two tracks)
    sides = decide_sides([(0, 0, "Right", 20.0, both), (1, 0, "Right", 5.0, both + 50)], 3.0, 0.1)
    assert sides == {0: "Right", 1: "Right"}
    # no body (person -1): no such check
    sides = decide_sides([(0, -1, "Right", 20.0, both), (1, -1, "Left", 5.0, both)], 3.0, 0.1)
    assert sides == {0: "Right", 1: "Right"}


def _right_hand_seen_by_both(n: int = 40) -> tuple[dict[str, pd.DataFrame], pd.DataFrame]:
    s = np.linspace(0.0, 1.0, n)
    hands = [hand_pose("Right", np.array([-80.0 + 60 * t, 30.0, 1300.0]), np.array([1.0, 0.1, -0.5]),
                       curl=0.4 + 0.2 * np.sin(6 * t)) for t in s]
    landmarks = {c.name: landmarks_from_hands({f: [h] for f, h in enumerate(hands)}, c, noise_px=1.0, seed=k)
                 for k, c in enumerate(CAMERAS)}
    tracks = pd.DataFrame([(f, c.name, 0, 0, 0, "Left") for f in range(n) for c in CAMERAS],
                          columns=["frame", "camera", "detection", "hand_id", "person", "side"])
    return landmarks, tracks


def test_a_right_hand_tracked_as_left_comes_out_right_and_stays_left_with_the_step_off():
    landmarks, tracks = _right_hand_seen_by_both()
    on = reconstruct_session(landmarks, tracks, CAMERAS, ReconstructionParams()).hands3d
    assert set(on["side"]) == {"Right"}
    off = reconstruct_session(landmarks, tracks, CAMERAS, ReconstructionParams(sides=SideParams(enabled=False)))
    assert set(off.hands3d["side"]) == {"Left"}
    np.testing.assert_array_equal(on[["X", "Y", "Z"]].to_numpy(), off.hands3d[["X", "Y", "Z"]].to_numpy())


def _tracks(rows: list[tuple[int, str, int, int, int, str]]) -> pd.DataFrame:
    return pd.DataFrame(rows, columns=["frame", "camera", "detection", "hand_id", "person", "side"])


def _hands3d(rows: list[tuple[int, int, int, str]]) -> pd.DataFrame:
    return pd.DataFrame(rows, columns=["frame", "hand_id", "person", "side"]).assign(landmark=0, X=0.0, Y=0.0, Z=0.0)


def test_the_tracks_take_each_hands_final_side_and_a_hand_without_3d_keeps_its_own():
    tracks = _tracks([(0, "FC1", 0, 0, 0, "Left"), (0, "FC2", 1, 0, 0, "Left"), (0, "FC1", 1, 1, 1, "Right"),
                      (1, "FC1", 0, 0, 0, "Left"), (1, "FC1", 1, 1, 1, "Right"), (2, "FC2", 0, 2, 1, "Left")])
    # hand 0: 3D in frame 0 only, its frame-1 detection takes that side too; hand 2: no 3D at all
    hands3d = _hands3d([(0, 0, 0, "Right"), (0, 1, 1, "Right")])
    out = tracks_with_final_sides(tracks, hands3d, "h3")
    assert out["side"].tolist() == ["Right", "Right", "Right", "Right", "Right", "Left"]
    pd.testing.assert_frame_equal(out.drop(columns="side"), tracks.drop(columns="side"))
    assert tracks["side"].tolist()[0] == "Left"  # the input is not modified
    # nothing reconstructed: the association's sides throughout
    pd.testing.assert_frame_equal(tracks_with_final_sides(tracks, hands3d.iloc[:0], "h3"), tracks)
    # no tracks at all but 3D hands: not of one run
    with pytest.raises(ValueError, match=r"h3: hand_id\(s\) \[0, 1\] that the tracks table does not have"):
        tracks_with_final_sides(tracks.iloc[:0], hands3d, "h3")


def test_tables_not_of_one_run_are_refused_with_the_source_named():
    tracks = _tracks([(0, "FC1", 0, 0, 0, "Left"), (0, "FC1", 1, 1, 1, "Right")])
    with pytest.raises(ValueError, match=r"h3\.parquet: hand_id\(s\) \[0\] with more than one"):
        tracks_with_final_sides(tracks, _hands3d([(0, 0, 0, "Right"), (1, 0, 0, "Left")]), "h3.parquet")
    with pytest.raises(ValueError, match=r"hand_id\(s\) \[7\] that the tracks table does not have"):
        tracks_with_final_sides(tracks, _hands3d([(0, 7, 0, "Right")]), "h3")
    with pytest.raises(ValueError, match=r"hand_id\(s\) \[1\] of another person"):
        tracks_with_final_sides(tracks, _hands3d([(0, 1, 0, "Right")]), "h3")


def test_the_track_side_metric_scores_the_side_decided_from_the_3d_hands():
    """A right hand that the association tracked as Left: its detections' track side is wrong as the association
    gave it, and right once the 3D hands have decided it (what the evaluation scores)."""
    landmarks, tracks = _right_hand_seen_by_both()
    hands3d = reconstruct_session(landmarks, tracks, CAMERAS, ReconstructionParams()).hands3d
    oracle = tracks.assign(side="Right")  # the truth: every detection is person 0's right hand
    assert track_identity_metrics(oracle, tracks)["track_side_accuracy"] == 0.0
    final = tracks_with_final_sides(tracks, hands3d, "hands3d")
    assert track_identity_metrics(oracle, final)["track_side_accuracy"] == 1.0
    assert track_identity_metrics(oracle, final)["track_person_accuracy"] == 1.0
