"""Two views of one hand that the tracking left on two tracks, or on a track and none, are joined by their pairs:

- a free detection whose pair with the hand's other view "looks like two hands" (one view a mirror-image fit:
  label and world landmarks both wrong) fills the hand-frame when the pair triangulates within
  ``fill_two_hands_max_mm`` of the hand's 3D interpolated between its triangulated frames (fill_views);
- a one-view hand not joined to a stereo hand (on its own, or joined to another one-view hand by person and side)
  whose detections pair consistently with a stereo hand's lone other view is that hand (``one_view_pair_min_frames``,
  :func:`hands3d.association.one_view.hands_paired_in_stereo`).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from hands3d.association.associate import AssociationParams
from hands3d.association.fill_views import fill_missing_views
from hands3d.association.one_view import OneViewHand, hands_paired_in_stereo
from hands3d.association.pairing import stereo_candidates
from hands3d.association.tracks import Track
from hands3d.association.views import load_views

from fixtures import CAMERAS, detection_keys, hand_pose, mediapipe_world, render_detections, scene

N = 60
MIRRORED = np.arange(20, 40)  # frames where camera 2's fit of person 0's right hand is a mirror image


def _mirrored_in_camera_2():
    """Four hands seen by both cameras (3 px noise, exact world landmarks); in frames 20-39 camera 2 took person 0's
    right hand for a left hand pointing the other way (label and world landmarks), so that its pair looks like two
    hands."""
    hands = scene(N, seed=4)
    landmarks, truth = render_detections(hands, seed=4, world=True)
    table = landmarks[CAMERAS[1].name]
    mine = truth[(truth["camera"] == CAMERAS[1].name) & (truth["key"] == "0/Right") & truth["frame"].isin(MIRRORED)]
    turned = mediapipe_world(hand_pose("Left", np.zeros(3), np.array([-1.0, 0.0, -0.2]), 0.4), CAMERAS[1])
    for _, row in mine.iterrows():
        at = (table["frame"] == row["frame"]) & (table["detection"] == row["detection"])
        table.loc[at, ["wx", "wy", "wz"]] = turned
        table.loc[at, "handedness"] = "Left"
    return hands, landmarks, truth


def _one_view_frames_of_hand(hands, views, keys, shift_mm: float = 0.0):
    """Person 0's right hand as tracked: camera 1's detections all session, triangulated outside MIRRORED (its 3D
    track there, moved by `shift_mm` along x), camera 1 alone inside; the other hands hold their own detections in
    both views (groups without triangulated frames)."""
    key_a, key_b = keys
    stereo = [f for f in range(N) if f not in MIRRORED]
    joints = [hands["0/Right"][f] + np.array([shift_mm, 0.0, 0.0]) for f in stereo]
    group = [Track(index=0, joints=hands["0/Right"][-1], velocity=np.zeros(3), first_frame=0, last_frame=N - 1,
                   observations=[], stereo_frames=stereo, stereo_joints=joints)]
    mine = np.flatnonzero(key_a == "0/Right")
    theirs = np.flatnonzero(key_b == "0/Right")
    held = [(int(views[0].frame[r]), 0, int(r), 0) for r in mine]
    held += [(int(views[1].frame[r]), 1, int(r), 0) for r in theirs if int(views[1].frame[r]) not in MIRRORED]
    held += [(int(view.frame[r]), v, int(r), 1 + k) for k, key in enumerate(("0/Left", "1/Left", "1/Right"))
             for v, (view, ks) in enumerate(zip(views, keys)) for r in np.flatnonzero(ks == key)]
    groups = [group] + [[replace(group[0], stereo_frames=[], stereo_joints=[])] for _ in range(3)]
    return groups, held


def test_a_mirror_image_fit_on_the_hands_3d_fills_its_frame_with_fill_two_hands_max_mm():
    hands, landmarks, truth = _mirrored_in_camera_2()
    views = load_views(landmarks, CAMERAS)
    params = AssociationParams()
    cand = stereo_candidates(views[0], views[1], params)
    keys = detection_keys(truth, views)
    true = (keys[0][cand.row_a] == "0/Right") & (keys[1][cand.row_b] == "0/Right") & np.isin(cand.frame, MIRRORED)
    assert true.sum() == MIRRORED.size and cand.two_hands[true].all()  # each pair looks like two hands
    assert (cand.fill_cost[true] <= params.fill_gate_px).all()  # and is consistent
    groups, held = _one_view_frames_of_hand(hands, views, keys)
    free = {(int(views[1].frame[r]), 1, int(views[1].detection[r]), 0) for r in np.flatnonzero(keys[1] == "0/Right")
            if int(views[1].frame[r]) in MIRRORED}

    def fill(limit, shift_mm=0.0):
        g, h = _one_view_frames_of_hand(hands, views, keys, shift_mm)
        used = [np.zeros(len(v), dtype=bool) for v in views]
        return set(fill_missing_views(g, views, cand, used, replace(params, fill_two_hands_max_mm=limit), held=h))

    assert fill(None) == set()  # the default: such a pair never fills
    assert fill(20.0) == free  # on the hand's 3D: every mirrored frame filled, with the hand's own detection
    # the hand's 3D 60 mm away: within the track gate (any other pair would fill), not within 20 mm
    assert fill(20.0, shift_mm=60.0) == set()
    assert fill(80.0, shift_mm=60.0) == free
    unflagged = replace(params, two_hands_world_agreement=None)
    cand_plain = stereo_candidates(views[0], views[1], unflagged)
    used = [np.zeros(len(v), dtype=bool) for v in views]
    g, h = _one_view_frames_of_hand(hands, views, keys, 60.0)
    assert set(fill_missing_views(g, views, cand_plain, used, unflagged, held=h)) == free


def _split_between_tracks():
    """Person 0's right hand seen by both cameras all session (no mirror fits); as tracked: a stereo hand (group 0)
    holding both views in frames 0-29 and camera 1 alone in 30-59, and a one-view hand of camera 2 made of camera
    2's detections of it in frames 30-59. Person 1's left hand in camera 2 is a second one-view hand."""
    hands = scene(N, seed=6)
    landmarks, truth = render_detections(hands, seed=6, world=True)
    views = load_views(landmarks, CAMERAS)
    params = AssociationParams()
    cand = stereo_candidates(views[0], views[1], params)
    key_a, key_b = detection_keys(truth, views)
    late = views[1].frame >= 30
    mine_a = np.flatnonzero(key_a == "0/Right")
    held = [(int(views[0].frame[r]), 0, int(r), 0) for r in mine_a]
    held += [(int(views[1].frame[r]), 1, int(r), 0) for r in np.flatnonzero((key_b == "0/Right") & ~late)]
    hand = OneViewHand(1, np.flatnonzero((key_b == "0/Right") & late))
    other = OneViewHand(1, np.flatnonzero((key_b == "1/Left") & late))
    return views, cand, params, held, hand, other


def test_a_one_view_hand_that_pairs_with_a_stereo_hands_lone_view_is_that_hand():
    views, cand, params, held, hand, other = _split_between_tracks()
    n_stereo = 1
    owners, kept = hands_paired_in_stereo([hand, other], views, cand, held, n_stereo, [1, 2],
                                          params.cross_view_gate_px, 3)
    assert owners == [0, 2]  # the hand's camera-2 detections are the stereo hand's; person 1's left hand is not
    assert np.array_equal(kept[0], hand.rows) and np.array_equal(kept[1], other.rows)
    # off, or too few pairs: unchanged
    assert hands_paired_in_stereo([hand, other], views, cand, held, n_stereo, [1, 2], params.cross_view_gate_px,
                                  0)[0] == [1, 2]
    assert hands_paired_in_stereo([hand, other], views, cand, held, n_stereo, [1, 2], params.cross_view_gate_px,
                                  31)[0] == [1, 2]
    # a hand already joined to another is left alone
    assert hands_paired_in_stereo([hand], views, cand, held, n_stereo, [0], params.cross_view_gate_px, 3)[0] == [0]


def test_a_one_view_hand_joined_to_another_by_person_and_side_alone_still_joins_the_stereo_hand_it_pairs_with():
    """The one-view hand of camera 2 (person 0's right hand, frames 30-59) was joined, by the person and side it was
    given, to an earlier one-view hand of camera 2 (person 1's left hand, frames 0-29, never at the same time). Its
    detections pair consistently with the stereo hand's lone camera-1 view: the pairs outrank that join (seed18011:
    a hand's camera-1 detections joined to another one-view hand for 36 frames)."""
    views, cand, params, held, hand, other = _split_between_tracks()
    hands = scene(N, seed=6)
    _, truth = render_detections(hands, seed=6, world=True)
    key_b = detection_keys(truth, views)[1]
    earlier = OneViewHand(1, np.flatnonzero((key_b == "1/Left") & (views[1].frame < 30)))
    assert earlier.rows.size == 30 and not np.isin(views[1].frame[earlier.rows], views[1].frame[hand.rows]).any()
    owners, kept = hands_paired_in_stereo([earlier, hand], views, cand, held, 1, [1, 1], params.cross_view_gate_px, 3)
    assert owners == [1, 0]  # the earlier hand stays itself; the later one is the stereo hand's
    assert np.array_equal(kept[1], hand.rows)
    # joined to another stereo hand (1 of 2) by person and side: left alone, though it pairs with stereo hand 0
    assert hands_paired_in_stereo([hand], views, cand, held, 2, [1], params.cross_view_gate_px, 3)[0] == [1]


def test_where_the_stereo_hand_already_holds_that_camera_the_one_view_detection_goes_to_no_hand():
    views, cand, params, held, hand, other = _split_between_tracks()
    # the stereo hand holds person 1's left hand's camera-2 detection in frames 30-34 (a wrong one): those frames
    # are not its lone view, and the one-view hand's detections there go to no hand
    wrong = [(int(views[1].frame[r]), 1, int(r), 0) for r in other.rows if int(views[1].frame[r]) < 35]
    owners, kept = hands_paired_in_stereo([hand], views, cand, held + wrong, 1, [1], params.cross_view_gate_px, 3)
    assert owners == [0]
    assert set(views[1].frame[kept[0]]) == set(range(35, N))
    # pairs that are not consistent (camera 2's landmarks moved 200 px) never join
    shifted = replace(views[1], pixels=views[1].pixels + np.array([0.0, 200.0]))
    far = stereo_candidates(views[0], shifted, params)
    assert hands_paired_in_stereo([hand], [views[0], shifted], far, held, 1, [1], params.cross_view_gate_px,
                                  3)[0] == [1]


def test_a_one_view_hand_that_pairs_with_the_stereo_hand_in_few_of_its_frames_is_not_that_hand():
    """Six consistent pairs are enough evidence only when they are most of the frames where the stereo hand holds
    the other camera alone: a one-view hand that follows person 0's right hand in camera 2 for 6 frames and then
    person 1's left hand for 24 stays a hand of its own."""
    views, cand, params, held, hand, other = _split_between_tracks()
    frames = views[1].frame
    mixed = OneViewHand(1, np.sort(np.r_[hand.rows[frames[hand.rows] < 36], other.rows[frames[other.rows] >= 36]]))
    assert mixed.rows.size == 30
    assert hands_paired_in_stereo([mixed], views, cand, held, 1, [1], params.cross_view_gate_px, 3)[0] == [1]
    first = OneViewHand(1, hand.rows[frames[hand.rows] < 36])  # the six frames alone: joined
    assert hands_paired_in_stereo([first], views, cand, held, 1, [1], params.cross_view_gate_px, 3)[0] == [0]


def test_a_one_view_hand_whose_pairs_look_like_two_hands_is_not_joined():
    """Camera 2's mirror-image fits of person 0's right hand (label and world landmarks wrong) pair consistently
    with camera 1's detections, but look like two hands: as a one-view hand they are not joined to the stereo hand
    (the fill, with its tighter test against the hand's 3D, is what takes such frames)."""
    hands, landmarks, truth = _mirrored_in_camera_2()
    views = load_views(landmarks, CAMERAS)
    params = AssociationParams()
    cand = stereo_candidates(views[0], views[1], params)
    keys = detection_keys(truth, views)
    _, held = _one_view_frames_of_hand(hands, views, keys)
    held = [h for h in held if h[3] == 0]
    mirrored = np.flatnonzero((keys[1] == "0/Right") & np.isin(views[1].frame, MIRRORED))
    plain = replace(params, two_hands_world_agreement=None)
    assert hands_paired_in_stereo([OneViewHand(1, mirrored)], views, cand, held, 1, [1], params.cross_view_gate_px,
                                  5)[0] == [1]
    # the same detections without the two-hands test: joined
    cand_plain = stereo_candidates(views[0], views[1], plain)
    assert hands_paired_in_stereo([OneViewHand(1, mirrored)], views, cand_plain, held, 1, [1],
                                  params.cross_view_gate_px, 5)[0] == [0]


def test_frames_where_the_stereo_hand_holds_both_cameras_neither_count_nor_keep_the_one_view_detections():
    """Only the frames where the stereo hand holds the other camera alone are evidence: where it holds both cameras
    (here frames 36-59, its own camera-2 detections), the one-view hand's detections of those frames (person 1's
    left hand) say nothing and go to no hand."""
    views, cand, params, held, hand, other = _split_between_tracks()
    frames = views[1].frame
    both = [(int(frames[r]), 1, int(r), 0) for r in hand.rows if frames[r] >= 36]
    mixed = OneViewHand(1, np.sort(np.r_[hand.rows[frames[hand.rows] < 36], other.rows[frames[other.rows] >= 36]]))
    owners, kept = hands_paired_in_stereo([mixed], views, cand, held + both, 1, [1], params.cross_view_gate_px, 3)
    assert owners == [0]
    assert np.array_equal(kept[0], hand.rows[frames[hand.rows] < 36])
