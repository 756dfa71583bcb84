"""One-view detections far from every triangulated frame of their hand are released to the one-view hands
(hands3d.association.tracks.release_unverified): a track followed by one camera alone may have passed onto another
hand."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from hands3d.association.associate import AssociationParams
from hands3d.association.tracks import Track, release_unverified, resolve_overlaps, stitch_tracks

from fixtures import associated, hand_pose, render_detections, scene, smooth


def _track(index: int, stereo: list[int], mono: list[int]) -> Track:
    observations = [(f, c, 2 * f + c) for f in stereo for c in (0, 1)] + [(f, 1, 2 * f + 1) for f in mono]
    return Track(index=index, joints=np.zeros((21, 3)), velocity=np.zeros(3), first_frame=min(stereo + mono),
                 last_frame=max(stereo + mono), observations=observations, stereo_frames=list(stereo),
                 stereo_joints=[np.zeros((21, 3))] * len(stereo))


def test_release_takes_off_only_the_detections_far_from_the_hands_stereo_frames():
    first = _track(0, stereo=list(range(0, 10)), mono=list(range(10, 40)))  # one view only from frame 10 ...
    second = _track(1, stereo=list(range(60, 70)), mono=list(range(45, 60)))  # ... and before frame 60
    used = [np.ones(200, bool), np.ones(200, bool)]
    assert release_unverified([[first, second]], used, 15) == (40 - 25) + 0
    assert {f for f, _, _ in first.observations} == set(range(0, 25))  # frames 10..24 are within 15 of frame 9
    assert {f for f, _, _ in second.observations} == set(range(45, 70))  # within 15 of frame 60
    assert (first.first_frame, first.last_frame) == (0, 24)
    assert not used[1][2 * np.arange(25, 40) + 1].any() and used[1][2 * np.arange(0, 25) + 1].all()
    assert used[0].all()
    assert release_unverified([[first, second]], used, 0) == 0  # off


def _hand_taken_over_by_a_one_view_hand(n: int = 90, seed: int = 8):
    """Person 0's right hand is seen in stereo until frame 29 and then lost; from frame 31 person 1's left hand,
    which camera 1 never sees, appears in camera 2 where the right hand was and moves back to its owner."""
    hands = scene(n, seed=seed)
    right = hands["0/Right"].copy()
    right[30:] = np.nan
    shape = hand_pose("Left", np.zeros(3), np.array([-1.0, 0.0, 0.0]), 0.5)
    path = smooth(n - 31, np.nanmean(right[29], axis=0) - shape.mean(axis=0), hands["1/Left"][60][0])
    left = np.full_like(right, np.nan)
    left[31:] = [hand_pose("Left", w, np.array([-1.0, 0.0, 0.0]), 0.5) for w in path]
    return render_detections({"0/Right": right, "1/Left": left, "0/Left": hands["0/Left"],
                              "1/Right": hands["1/Right"]}, seed=seed, drop={("1/Left", 0): np.ones(n, bool)},
                             world=True)


def test_a_one_view_hand_that_a_lost_track_took_gets_its_own_track_person_and_side():
    landmarks, truth = _hand_taken_over_by_a_one_view_hand()

    def by_hand(params):
        m = associated(landmarks, truth, params)
        right_id = m.loc[m["key"] == "0/Right", "hand_id"].mode().iloc[0]
        return m, right_id

    m, right_id = by_hand(replace(AssociationParams(), one_view_release_frames=0))
    left = m[m["key"] == "1/Left"]
    assert (left["hand_id"] == right_id).all()  # the failure: the right hand's track holds the left hand's views
    m, right_id = by_hand(AssociationParams())
    left = m[m["key"] == "1/Left"]
    own = left[left["hand_id"] != right_id]
    assert len(own) >= 0.7 * len(left) and own["hand_id"].nunique() == 1  # most on one track of its own ...
    assert set(own["side"]) == {"Left"}  # ... with its side ...
    partner = m.loc[m["key"] == "1/Right", "person"]
    assert set(own["person"]) == set(partner)  # ... and its person
    assert (m.loc[m["key"] == "0/Right", "hand_id"] == right_id).all()  # the right hand keeps its own track


def _line_track(index: int, stereo: range, mono: range, start_row: int) -> Track:
    """A hand moving 1 mm per frame along x: stereo frames seen by both views, then one-view frames in view 0
    (detection rows start_row + frame)."""
    joints = [np.full((21, 3), [float(f), 0.0, 1000.0]) for f in stereo]
    observations = [(f, c, start_row + f) for f in stereo for c in (0, 1)] + [(f, 0, start_row + f) for f in mono]
    frames = list(stereo) + list(mono)
    return Track(index=index, joints=joints[-1], velocity=np.zeros(3), first_frame=min(frames), last_frame=max(frames),
                 observations=observations, stereo_frames=list(stereo), stereo_joints=joints,
                 stereo_votes=[1.0] * len(stereo))


def test_a_one_view_tail_reaching_into_the_next_tracklet_does_not_stop_the_stitch():
    first = _line_track(0, range(0, 20), range(20, 32), start_row=0)  # one view only for 12 frames after frame 19
    second = _line_track(1, range(28, 60), range(0), start_row=100)  # the hand seen in stereo again from frame 28
    kw = dict(max_gap_frames=100, gate_mm=150.0, speed_mm=10.0, min_side_evidence=3.0)
    assert stitch_tracks([first, second], [20.0, 32.0], **kw) == [[0], [1]]  # the tail overlaps: two hands
    assert stitch_tracks([first, second], [20.0, 32.0], stereo_overlap=True, **kw) == [[0, 1]]
    used = [np.ones(200, bool), np.ones(200, bool)]
    assert resolve_overlaps([first, second], used) == 4  # frames 28..31 of view 0: two detections of one hand
    assert {f for f, c, _ in first.observations if c == 0} == set(range(0, 28))  # the tail's detections there ...
    assert not used[0][28:32].any() and used[0][128:132].all()  # ... go, the stereo tracklet's stay
    assert (first.first_frame, first.last_frame) == (0, 27)
