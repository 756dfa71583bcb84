"""A hand that one view mislabels still votes for its side (pairing's ``mixed_label_side_weight``), and a one-view
hand whose image-only linking passed onto the partner's hand is cut where its size-placed anchors change person
(hands3d.association.one_view.split_person_changes)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from hands3d.association.associate import AssociationParams
from hands3d.association.one_view import OneViewHand, label_side, person_votes, place_by_person, split_person_changes
from hands3d.association.pairing import stereo_candidates
from hands3d.association.views import load_views

from fixtures import CAMERAS, associated, detection_keys, hand_pose, render_detections, scene, smooth

CENTRE = {0: np.array([-530.0, 0.0, 1300.0]), 1: np.array([530.0, 0.0, 1300.0])}


def _mislabelled_in_camera_2(key: str = "0/Right", n: int = 60, seed: int = 3):
    """Four hands in stereo with true MediaPipe labels, except that camera 2 labels `key` the other side in every
    frame (as if MediaPipe fitted the mirror image there)."""
    landmarks, truth = render_detections(scene(n, seed=seed), seed=seed)
    table = landmarks[CAMERAS[1].name]
    mine = truth[(truth["camera"] == CAMERAS[1].name) & (truth["key"] == key)]
    rows = table.set_index(["frame", "detection"]).index.isin(mine.set_index(["frame", "detection"]).index)
    table.loc[rows, "handedness"] = table.loc[rows, "handedness"].map({"Left": "Right", "Right": "Left"})
    return landmarks, truth


def test_pairs_whose_views_labels_differ_vote_for_the_side_at_the_set_weight():
    landmarks, truth = _mislabelled_in_camera_2()
    views = load_views(landmarks, CAMERAS)
    key_a, key_b = detection_keys(truth, views)
    votes = {}
    for weight in (0.0, 0.5, 1.0):
        cand = stereo_candidates(views[0], views[1], replace(AssociationParams(), mixed_label_side_weight=weight))
        true_pair = key_a[cand.row_a] == key_b[cand.row_b]
        votes[weight] = {k: cand.side_vote[true_pair & (key_a[cand.row_a] == k)] for k in ("0/Right", "1/Right",
                                                                                          "0/Left")}
    assert (votes[0.0]["0/Right"] == 0).all()  # the failure: a hand one view always mislabels casts no vote
    np.testing.assert_allclose(votes[0.5]["0/Right"], 0.5 * votes[1.0]["0/Right"])
    assert votes[0.5]["0/Right"].sum() > 0.3 * len(votes[0.5]["0/Right"])  # its geometry says Right
    for k in ("1/Right", "0/Left"):  # hands both views label alike vote in full, whatever the weight
        np.testing.assert_array_equal(votes[0.0][k], votes[1.0][k])
    assert (votes[1.0]["0/Left"] < 0).mean() > 0.9 and (votes[1.0]["1/Right"] > 0).mean() > 0.9


def test_a_hand_one_view_always_mislabels_gets_its_side_from_its_geometry():
    landmarks, truth = _mislabelled_in_camera_2(seed=5)

    def run(params):
        return associated(landmarks, truth, params)

    m = run(replace(AssociationParams(), mixed_label_side_weight=0.0))
    assert set(m.loc[m["key"] == "0/Right", "side"]) == {"Left"}  # the failure: the labels' tie falls wrong
    m = run(AssociationParams())
    for key, g in m.groupby("key"):
        assert g["hand_id"].nunique() == 1 and set(g["side"]) == {key.split("/")[1]}, key


def test_person_votes_are_the_distance_difference_in_half_the_persons_distance():
    anchors = np.array([[-530.0, 0, 1300], [0, 0, 1300], [132.5, 0, 1300], [900, 0, 1300], [np.nan, 0, 0]])
    np.testing.assert_allclose(person_votes(anchors, CENTRE), [-1.0, 0.0, 0.5, 1.0, 0.0])


def _moving_hand(n_first: int, n_second: int, noise_mm: float = 0.0, seed: int = 0) -> OneViewHand:
    rng = np.random.default_rng(seed)
    anchors = np.r_[np.repeat(CENTRE[0][None], n_first, 0), np.repeat(CENTRE[1][None], n_second, 0)]
    anchors = anchors + rng.normal(0.0, noise_mm, anchors.shape)
    return OneViewHand(0, np.arange(100, 100 + n_first + n_second), anchors=anchors, wrists=anchors.copy())


def test_a_one_view_hand_that_moves_to_the_other_person_is_cut_there():
    for seed in range(5):
        parts = split_person_changes([_moving_hand(40, 30, noise_mm=250.0, seed=seed)], CENTRE, 5.0, 25)
        assert [p.rows.size for p in parts] == [40, 30], seed  # cut at the change, even with 250 mm of noise
        assert parts[0].rows[0] == 100 and parts[1].rows[0] == 140
        np.testing.assert_array_equal(parts[1].anchors, _moving_hand(40, 30, 250.0, seed).anchors[40:])
    parts = split_person_changes([_moving_hand(40, 10)], CENTRE, 5.0, 25)
    assert [p.rows.size for p in parts] == [40]  # a 10-detection tail on the partner's side is dropped
    steady = _moving_hand(60, 0)
    steady.anchors[30:33] = CENTRE[1]  # three detections near the partner's hands: not a change
    assert [p.rows.size for p in split_person_changes([steady], CENTRE, 5.0, 25)] == [60]
    assert [p.rows.size for p in split_person_changes([_moving_hand(40, 30)], CENTRE, 0.0, 25)] == [70]  # off


def _one_view_hand_continued_by_the_partners(n: int = 110, seed: int = 4):
    """Person 0's left hand is seen by camera 1 only until frame 49 and then leaves; from frame 53 person 1's right
    hand, which camera 2 also never sees, appears in camera 1 where the left hand was and goes back to its owner.
    Person 0's right hand and person 1's left hand are seen in stereo throughout."""
    hands = scene(n, seed=seed)
    left = hands["0/Left"].copy()
    left[50:] = np.nan
    pointing = np.array([-1.0, 0.0, 0.0])
    shape = hand_pose("Right", np.zeros(3), pointing, 0.5)
    path = smooth(n - 53, np.nanmean(left[49], axis=0) - shape.mean(axis=0), hands["1/Right"][-1][0])
    right = np.full_like(left, np.nan)
    right[53:] = [hand_pose("Right", w, pointing, 0.5) for w in path]
    drop = {("0/Left", 1): np.ones(n, bool), ("1/Right", 1): np.ones(n, bool)}
    return render_detections({"0/Left": left, "1/Right": right, "0/Right": hands["0/Right"],
                              "1/Left": hands["1/Left"]}, seed=seed, drop=drop, world=True)


def test_a_one_view_hand_continued_by_the_partners_hand_is_cut_and_each_part_gets_its_person():
    landmarks, truth = _one_view_hand_continued_by_the_partners()

    def run(params):
        return associated(landmarks, truth, params)

    m = run(replace(AssociationParams(), one_view_person_change_evidence=0.0))
    left, right = m[m["key"] == "0/Left"], m[m["key"] == "1/Right"]
    assert set(left["hand_id"]) == set(right["hand_id"])  # the failure: one one-view hand holds both ...
    assert left["person"].iloc[0] == right["person"].iloc[0]  # ... and gives both one person
    m = run(AssociationParams())
    person = {key: g["person"].mode().iloc[0] for key, g in m.groupby("key")}
    assert person["0/Left"] == person["0/Right"] != person["1/Left"] == person["1/Right"]
    left, right = m[m["key"] == "0/Left"], m[m["key"] == "1/Right"]
    assert left["hand_id"].nunique() == 1 and right["hand_id"].nunique() == 1
    assert set(left["hand_id"]).isdisjoint(right["hand_id"])
    assert len(left) >= 45 and len(right) >= 0.6 * (110 - 53)  # each keeps most of its detections
    assert (left["person"] == person["0/Right"]).all() and (right["person"] == person["1/Left"]).all()


def test_a_one_view_hand_is_placed_with_its_persons_hand_size():
    """Person 0's left hand at half the template's size, seen by camera 2 (which looks along the table from behind
    person 0); MediaPipe's world landmarks at the template's size (it does not know the true size)."""
    n = 20
    hand = scene(n, seed=6)["0/Left"]
    hand = hand[:, :1] + 0.5 * (hand - hand[:, :1])
    landmarks, _ = render_detections({"0/Left": hand}, seed=6, world=True, noise_px=0.0)
    table = landmarks[CAMERAS[1].name]
    table[["wx", "wy", "wz"]] = table[["wx", "wy", "wz"]].to_numpy() * 2.0
    view = load_views(landmarks, CAMERAS)[1]
    centre = {0: np.array([-530.0, 50.0, 1300.0]), 1: np.array([530.0, 50.0, 1300.0])}
    one = OneViewHand(1, np.arange(len(view)))
    place_by_person(one, view, centre, {0: 0.5, 1: 1.3}, 250.0)
    assert one.person == 0  # with person 0's size it lies at person 0's place ...
    error = np.linalg.norm(one.wrists - hand[view.frame, 0], axis=1)
    assert error.max() < 1.0  # ... exactly where it is (no landmark noise)
    same = OneViewHand(1, np.arange(len(view)))
    place_by_person(same, view, centre, {0: 1.3, 1: 1.3}, 250.0)
    assert same.person == 1  # the failure: placed with one size for everyone, it lands on person 1's side
    assert np.median(np.linalg.norm(same.wrists - hand[view.frame, 0], axis=1)) > 500.0


def test_a_one_view_hands_labels_give_a_confident_side_only_when_they_mostly_agree():
    landmarks, _ = render_detections({"0/Left": scene(20, seed=2)["0/Left"]}, seed=2, labels="true")
    view = load_views(landmarks, CAMERAS)[0]
    rows = np.arange(len(view))
    assert (view.label == -1).all()
    assert label_side(view, rows, 0.9) == -1.0  # every label says left
    assert label_side(view, rows, None) == 0.0  # off
    flipped = replace(view, label=np.where(rows < 6, 1, -1))  # 6 of 20 say right: about 70 % left
    share = view.score[6:].sum() / view.score.sum()
    assert label_side(flipped, rows, 0.9) == 0.0 and label_side(flipped, rows, share - 1e-9) == -1.0
    unknown = replace(view, label=np.zeros_like(view.label))
    assert label_side(unknown, rows, 0.9) == 0.0  # no label, no side
