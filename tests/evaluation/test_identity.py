"""Cross-view identity metrics on tables with known answers: split pair frames, confusions, frames to recover."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from hands3d.evaluation.identity import (
    confusions,
    identity_pairing_metrics,
    pair_frames,
    view_assignments,
)

FRAMES = 30
HANDS = {(0, "Left"): 0, (0, "Right"): 1}  # true hand -> its hand_id when the association is right


def oracle_table(frames: int = FRAMES, cameras=("FC1", "FC2")) -> pd.DataFrame:
    """Both hands detected in both cameras on every frame: detection 0 is (0, Left), 1 is (0, Right)."""
    rows = [(f, c, d, person, side) for f in range(frames) for c in cameras
            for d, (person, side) in enumerate(HANDS)]
    return pd.DataFrame(rows, columns=["frame", "camera", "detection", "person", "side"])


def correct_tracks(oracle: pd.DataFrame) -> pd.DataFrame:
    hand_id = [HANDS[(p, s)] for p, s in zip(oracle["person"], oracle["side"])]
    return oracle.assign(hand_id=np.array(hand_id, dtype=np.int32))[["frame", "camera", "detection", "hand_id"]]


def reassign(tracks: pd.DataFrame, frames, camera: str, detection: int, hand_id: int | None) -> pd.DataFrame:
    """The detection's hand_id on `frames` of `camera` changed (None: removed from the tracks table)."""
    sel = tracks["frame"].isin(list(frames)) & (tracks["camera"] == camera) & (tracks["detection"] == detection)
    if hand_id is None:
        return tracks[~sel].reset_index(drop=True)
    out = tracks.copy()
    out.loc[sel, "hand_id"] = hand_id
    return out


def test_perfect_association_has_no_split_and_no_confusion():
    oracle = oracle_table()
    metrics = identity_pairing_metrics(oracle, correct_tracks(oracle))
    assert metrics["pair_frames"] == 2 * FRAMES
    assert metrics["split_pair_fraction"] == 0.0
    assert metrics["confusions"] == 0
    assert metrics["frames_to_recover_max"] == 0 and metrics["pair_frames_to_recover_max"] == 0
    assert np.isnan(metrics["frames_to_recover_median"])


def test_a_view_on_another_track_for_seven_frames_then_back():
    oracle = oracle_table()
    tracks = reassign(correct_tracks(oracle), range(10, 17), "FC2", 0, 5)  # FC2 sees (0, Left) as track 5
    metrics = identity_pairing_metrics(oracle, tracks)
    assert metrics["split_pair_fraction"] == pytest.approx(7 / (2 * FRAMES))
    assert metrics["confusions"] == 1
    assert metrics["unrecovered_confusions"] == 0
    assert metrics["frames_to_recover_max"] == 7
    assert metrics["frames_to_recover_median"] == 7.0
    episodes = confusions(pair_frames(view_assignments(oracle, tracks)), view_assignments(oracle, tracks))
    assert episodes.to_dict("records") == [
        {"person": 0, "side": "Left", "start": 10, "recovered": 17, "frames_to_recover": 7,
         "pair_frames_to_recover": 7}]


def test_a_view_without_hand_id_is_a_split_and_both_without_is_none():
    oracle = oracle_table()
    tracks = reassign(correct_tracks(oracle), range(3, 5), "FC1", 1, None)  # (0, Right) untracked in FC1
    tracks = reassign(tracks, range(20, 22), "FC1", 0, None)  # (0, Left) untracked in both views: a miss
    tracks = reassign(tracks, range(20, 22), "FC2", 0, None)
    pairs = pair_frames(view_assignments(oracle, tracks))
    assert pairs.loc[pairs["split"], ["frame", "side"]].to_dict("records") == [
        {"frame": 3, "side": "Right"}, {"frame": 4, "side": "Right"}]
    missed = pairs[(pairs["side"] == "Left") & pairs["frame"].isin([20, 21])]
    assert not (missed["split"] | missed["wrong"] | missed["correct"]).any()
    metrics = identity_pairing_metrics(oracle, tracks)
    assert metrics["split_pair_fraction"] == pytest.approx(2 / (2 * FRAMES))
    assert metrics["confusions"] == 1 and metrics["frames_to_recover_max"] == 2


def test_both_views_on_the_other_hand_is_wrong_not_split_and_misses_inside_do_not_end_it():
    oracle = oracle_table()
    tracks = correct_tracks(oracle)
    for camera in ("FC1", "FC2"):  # both views of (0, Left) on track 1, owned by (0, Right): a swap
        tracks = reassign(tracks, range(10, 13), camera, 0, 1)
        tracks = reassign(tracks, range(13, 15), camera, 0, None)  # then missed by the association
    pairs = pair_frames(view_assignments(oracle, tracks))
    left = pairs[pairs["side"] == "Left"].set_index("frame")
    assert left.loc[10:12, "wrong"].all() and not left.loc[10:12, "split"].any()
    metrics = identity_pairing_metrics(oracle, tracks)
    assert metrics["split_pair_fraction"] == 0.0
    assert metrics["confused_pair_fraction"] == pytest.approx(3 / (2 * FRAMES))
    assert metrics["confusions"] == 1  # frames 10-14: one confusion, recovered at 15
    assert metrics["frames_to_recover_max"] == 5
    assert metrics["pair_frames_to_recover_max"] == 5  # the missed frames 13-14 are pair frames: they count


def test_a_confusion_that_never_recovers_counts_to_the_end_of_the_hands_visibility():
    oracle = oracle_table()
    oracle = oracle[~((oracle["frame"] >= 27) & (oracle["camera"] == "FC2") & (oracle["detection"] == 0))]
    tracks = reassign(correct_tracks(oracle), range(25, 27), "FC2", 0, 7)
    metrics = identity_pairing_metrics(oracle, tracks)
    # split at 25 and 26; 27-29 seen by FC1 only (no pair frame), last seen at 29
    assert metrics["confusions"] == 1 and metrics["unrecovered_confusions"] == 1
    assert metrics["frames_to_recover_max"] == 29 + 1 - 25
    assert metrics["pair_frames_to_recover_max"] == 2  # frames 27-29 had one view: nothing to pair
    assert metrics["pair_frames"] == 2 * FRAMES - 3


def test_a_detection_assigned_twice_is_an_error():
    oracle = oracle_table(frames=2)
    tracks = correct_tracks(oracle)
    with pytest.raises(ValueError, match="appears twice"):
        identity_pairing_metrics(oracle, pd.concat([tracks, tracks.iloc[:1]]))


def test_a_session_without_detections_has_no_pair_frames():
    from hands3d.association.views import empty_tracks

    metrics = identity_pairing_metrics(empty_tracks(), empty_tracks())
    assert metrics["pair_frames"] == 0 and metrics["confusions"] == 0
    assert np.isnan(metrics["split_pair_fraction"])


def _with_identity(tracks: pd.DataFrame, person: dict[int, int], side: dict[int, str]) -> pd.DataFrame:
    return tracks.assign(person=tracks["hand_id"].map(person), side=tracks["hand_id"].map(side))


def test_track_identity_counts_one_view_tracks_and_allows_swapped_person_numbers():
    from hands3d.evaluation.identity import track_identity_metrics

    oracle = oracle_table()
    tracks = correct_tracks(oracle)
    # (0, Right) in FC2 is a track of its own (hand_id 7, seen by FC2 only) with the wrong side, which leaves its
    # FC1 track (hand_id 1) seen by FC1 only: two one-view tracks
    tracks = reassign(tracks, range(FRAMES), "FC2", 1, 7)
    labelled = _with_identity(tracks, {0: 1, 1: 1, 7: 1}, {0: "Left", 1: "Right", 7: "Left"})  # persons swapped
    metrics = track_identity_metrics(oracle, labelled)
    assert metrics["track_person_accuracy"] == 1.0  # numbering 1 for the true person 0 throughout
    assert metrics["track_side_accuracy"] == pytest.approx(3 / 4)
    assert metrics["one_view_detections"] == 2 * FRAMES
    assert metrics["one_view_person_accuracy"] == 1.0 and metrics["one_view_side_accuracy"] == 0.5
    # one-view track of the other person: wrong under the session's numbering
    labelled = _with_identity(tracks, {0: 1, 1: 1, 7: 0}, {0: "Left", 1: "Right", 7: "Right"})
    metrics = track_identity_metrics(oracle, labelled)
    assert metrics["one_view_person_accuracy"] == 0.5 and metrics["one_view_side_accuracy"] == 1.0
    assert metrics["track_person_accuracy"] == pytest.approx(3 / 4)
    # without one-view tracks
    metrics = track_identity_metrics(oracle, _with_identity(correct_tracks(oracle), {0: 0, 1: 0},
                                                            {0: "Left", 1: "Right"}))
    assert metrics["one_view_detections"] == 0 and np.isnan(metrics["one_view_person_accuracy"])
    assert metrics["track_person_accuracy"] == metrics["track_side_accuracy"] == 1.0
