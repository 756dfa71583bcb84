"""A track that passes from one hand to another of the opposite side is cut where its side changes
(hands3d.association.side_changes)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from hands3d.association.associate import AssociationParams, associate
from hands3d.association.pairing import stereo_candidates
from hands3d.association.side_changes import side_change_points, split_side_changes
from hands3d.association.tracks import Track
from hands3d.association.views import load_views
from hands3d.geometry.handedness import chirality

from fixtures import CAMERAS, associated, flat_stretch_scene, hand_pose, render_detections, scene, smooth


def test_change_point_is_where_the_side_changes():
    votes = np.r_[-np.ones(20), np.ones(15)]
    assert side_change_points(votes, 5.0) == [20]
    rng = np.random.default_rng(0)
    noisy = votes * rng.uniform(0.3, 1.0, votes.size)
    noisy[[3, 9, 27]] *= -1  # a few frames voting for the other side do not move the cut
    noisy[[5, 6, 30]] = 0.0  # frames without evidence (the two views' labels disagreed)
    assert side_change_points(noisy, 5.0) == [20]


def test_two_changes_and_no_change():
    votes = np.r_[np.ones(12), -np.ones(11), np.ones(8)]
    assert side_change_points(votes, 5.0) == [12, 23]
    # a part between two changes needs twice the evidence: the track left its hand and came back to it
    assert side_change_points(np.r_[np.ones(12), -np.ones(9), np.ones(8)], 5.0) == []
    assert side_change_points(np.r_[np.ones(30), -np.ones(4)], 5.0) == []  # a short run is not enough evidence
    assert side_change_points(np.r_[np.ones(30), np.zeros(10)], 5.0) == []  # no evidence is not a change
    assert side_change_points(votes, 0.0) == []  # off


def _track(index: int, frames: list[int], votes: list[float], mono: list[int]) -> Track:
    joints = [np.full((21, 3), float(f)) for f in frames]
    observations = [(f, c, 100 * c + f) for f in frames for c in (0, 1)] + [(f, 0, f) for f in mono]
    return Track(index=index, joints=joints[-1], velocity=np.zeros(3), first_frame=min(frames + mono),
                 last_frame=max(frames + mono), observations=observations, stereo_frames=list(frames),
                 stereo_joints=joints, side_votes=float(sum(votes)), stereo_votes=list(votes))


def test_split_partitions_the_track_at_the_first_frame_of_the_new_side():
    frames = list(range(0, 10)) + list(range(14, 24))
    votes = [-1.0] * 10 + [1.0] * 10
    track = _track(7, frames, votes, mono=[11, 12])  # one view only between the two hands' stereo frames
    other = _track(3, list(range(5)), [1.0] * 5, mono=[])
    out = split_side_changes([other, track], 5.0)
    assert out[0] is other  # a track without a change is kept as it is
    first, second = out[1:]
    assert (first.index, second.index) == (8, 9)  # numbered after the largest index
    assert first.stereo_frames == list(range(10)) and second.stereo_frames == list(range(14, 24))
    assert {f for f, _, _ in first.observations} == set(range(10)) | {11, 12}  # the one-view frames go first
    assert {f for f, _, _ in second.observations} == set(range(14, 24))
    assert len(first.observations) + len(second.observations) == len(track.observations)
    assert (first.first_frame, first.last_frame, second.first_frame, second.last_frame) == (0, 12, 14, 23)
    assert first.side_votes == -10.0 and second.side_votes == 10.0
    assert np.all(first.joints == 9.0) and np.all(second.joints == 23.0)  # the part's last triangulated hand


def _track_passes_to_other_hand(n: int = 90, seed: int = 3):
    """Person 1's left hand is lost at frame 45; three frames later person 0's right hand, unseen until then,
    appears where it was (centre on centre) and moves back to its owner's side of the table."""
    hands = scene(n, seed=seed)
    left = hands["1/Left"].copy()
    shape = hand_pose("Right", np.zeros(3), np.array([1.0, 0.0, 0.0]), 0.5)
    start = np.nanmean(left[44], axis=0) - shape.mean(axis=0)
    path = smooth(n - 48, start, np.array([-280.0, 50.0, 1450.0]))
    right = np.full_like(left, np.nan)
    right[48:] = [hand_pose("Right", w, np.array([1.0, 0.0, 0.0]), 0.5) for w in path]
    left[45:] = np.nan
    return render_detections({"1/Left": left, "0/Right": right, "0/Left": hands["0/Left"],
                              "1/Right": hands["1/Right"]}, seed=seed)


def _hands(tracks, truth):
    m = tracks.merge(truth, on=["frame", "camera", "detection"])
    return m.groupby("hand_id").agg(keys=("key", lambda k: sorted(set(k))), person=("person", "first"),
                                    side=("side", "first"))


def test_a_track_that_takes_another_hand_is_cut_into_two_hands():
    landmarks, truth = _track_passes_to_other_hand()
    without = _hands(associate(landmarks, CAMERAS, replace(AssociationParams(), side_change_evidence=0.0)), truth)
    # the failure: one track holds both hands, with one side for both
    assert any(keys == ["0/Right", "1/Left"] for keys in without["keys"])
    hands = _hands(associate(landmarks, CAMERAS, AssociationParams()), truth)
    assert all(len(keys) == 1 for keys in hands["keys"])  # every hand_id is one true hand ...
    assert sorted(k[0] for k in hands["keys"]) == ["0/Left", "0/Right", "1/Left", "1/Right"]  # ... one each
    by_key = hands.set_index(hands["keys"].str[0])
    assert (by_key["side"] == by_key.index.str.split("/").str[1]).all()  # with its own side ...
    persons = by_key["person"]
    assert persons["0/Right"] == persons["0/Left"] != persons["1/Left"] == persons["1/Right"]  # ... and person


def _flat_stretch(curl_in_stretch: float, labels: str = "true", seed: int = 5):
    return render_detections(flat_stretch_scene(curl_in_stretch, seed=seed), seed=seed, labels=labels)


def test_a_stretch_whose_chirality_misleads_is_not_cut_off_when_both_views_label_the_hand_alike():
    landmarks, truth = _flat_stretch(-0.3)
    assert chirality(hand_pose("Right", np.zeros(3), np.array([1.0, 0.0, 0.0]), -0.3)) < 0  # left-looking
    without = associated(landmarks, truth, replace(AssociationParams(), agreeing_labels_side_weight=0.0))
    mine = without[without["key"] == "0/Right"]
    # the failure: the stretch is cut off into a hand of its own, of the wrong side
    assert mine["hand_id"].nunique() == 2 and "Left" in set(mine["side"])
    assert set(mine.loc[mine["frame"].between(30, 65), "side"]) == {"Left"}
    m = associated(landmarks, truth, AssociationParams())  # agreeing labels vote 0.5 by default
    for key, g in m.groupby("key"):
        assert g["hand_id"].nunique() == 1 and set(g["side"]) == {key.split("/")[1]}, key


def test_agreeing_labels_that_are_wrong_do_not_outvote_clear_geometry():
    """Both views label every hand wrongly (a mirrored camera setting): the side still comes from the geometry."""
    landmarks, truth = _flat_stretch(0.35, labels="swapped")
    m = associated(landmarks, truth, AssociationParams())
    for key, g in m.groupby("key"):
        assert g["hand_id"].nunique() == 1 and set(g["side"]) == {key.split("/")[1]}, key
    # at weight 1 the labels cancel a full geometric vote, and their tie-break then gives every hand the wrong side
    full = associated(landmarks, truth, replace(AssociationParams(), agreeing_labels_side_weight=1.0))
    wrong = full.groupby("key").apply(lambda g: (g["side"] != g.name.split("/")[1]).mean(), include_groups=False)
    assert (wrong > 0.5).all()


def test_pairs_whose_views_labels_agree_vote_towards_them_by_the_set_weight():
    landmarks, _ = _flat_stretch(-0.3)
    views = load_views(landmarks, CAMERAS)
    plain = stereo_candidates(views[0], views[1], replace(AssociationParams(), agreeing_labels_side_weight=0.0))
    cand = stereo_candidates(views[0], views[1], AssociationParams())
    a, b = views[0].label[cand.row_a], views[1].label[cand.row_b]
    agree = a * b > 0
    assert agree.any() and (~agree).any()  # pairs of one hand, and pairs of two hands labelled differently
    np.testing.assert_allclose(cand.side_vote[agree], np.clip(plain.side_vote[agree] + 0.5 * a[agree], -1.0, 1.0))
    np.testing.assert_array_equal(cand.side_vote[~agree], plain.side_vote[~agree])
