"""The sides of one-view hands decided per person together (hands3d.association.one_view.one_view_sides): one
person has one left and one right hand, so two one-view hands of one person seen at the same time are of opposite
sides, even when MediaPipe's labels say the same side for both (seed12012 with the pointing pins: camera 1's
tracklet of person 1's left hand, labelled Right, beside camera 2's tracklet of the right hand; the wrong side then
kept the right hand's tracklets from joining its stereo hand)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from hands3d.association.identity import forearm_anchors
from hands3d.association.one_view import OneViewHand, one_view_sides
from hands3d.association.params import AssociationParams
from hands3d.association.tracks import Track
from hands3d.association.views import ViewDetections

from fixtures import CAMERAS

PARAMS = AssociationParams()


def _views(hands: list[tuple[int, range, int, float]]) -> tuple[list[ViewDetections], list[np.ndarray]]:
    """Two views holding, per hand (view, frames, label +1 right / -1 left, score), one detection a frame; returns
    the views and each hand's rows (landmarks are not used by the sides)."""
    views, rows = [], [None] * len(hands)
    for v in range(2):
        mine = [(k, f) for k, (view, frames, _, _) in enumerate(hands) if view == v for f in frames]
        mine.sort(key=lambda kf: kf[1])
        frame = np.array([f for _, f in mine], dtype=np.int64)
        owner = np.array([k for k, _ in mine], dtype=np.int64)
        label = np.array([hands[k][2] for k in owner], dtype=np.int8)
        score = np.array([hands[k][3] for k in owner], dtype=np.float64)
        pixels = np.zeros((frame.size, 21, 2))
        views.append(ViewDetections(CAMERAS[v], frame, np.zeros(frame.size, np.int64), pixels, pixels.copy(), score,
                                    label))
        for k in set(owner.tolist()):
            rows[k] = np.flatnonzero(owner == k)
    return views, rows


def _stereo(x_mm: float, frames: range) -> list[Track]:
    """A stereo hand (one tracklet) triangulated in `frames` (view 0's detection row 0 each frame), its wrist at
    (x_mm, 0, 1000) and its fingers pointing along +y: its forearm anchors lie at (x_mm, -250, 1000)."""
    joints = np.zeros((21, 3))
    joints[:, 0] = x_mm
    joints[:, 2] = 1000.0
    joints[9, 1] = 100.0
    return [Track(0, joints, np.zeros(3), frames[0], frames[-1], observations=[(f, 0, 0) for f in frames],
                  stereo_frames=list(frames), stereo_joints=[joints] * len(frames))]


#: each person's confident stereo right hand, seen early (frames 0-9), 900 mm apart: the persons are trusted
PERSONS = ([_stereo(-450.0, range(0, 10)), _stereo(450.0, range(0, 10))], [0, 1], ["Right", "Right"], [10.0, 10.0])


def _sides(hands, persons, groups, group_persons, group_sides, group_scores, params=PARAMS):
    views, rows = _views(hands)
    one_view = [OneViewHand(v, r, person=p) for (v, *_), r, p in zip(hands, rows, persons)]
    anchors, _ = forearm_anchors(list(groups), params)
    return one_view_sides(one_view, views, list(groups), list(group_persons), list(group_sides),
                          list(group_scores), anchors, params)


def test_two_hands_of_one_person_seen_together_get_opposite_sides_the_weaker_labels_turned():
    hands = [(0, range(117, 146), 1, 0.6),  # camera 1: labelled Right, weakly
             (1, range(121, 150), 1, 0.95)]  # camera 2, at the same time: labelled Right, strongly
    assert _sides(hands, [0, 0], *PERSONS) == ["Left", "Right"]
    weaker_second = [hands[0][:3] + (0.95,), hands[1][:3] + (0.6,)]
    assert _sides(weaker_second, [0, 0], *PERSONS) == ["Right", "Left"]
    off = replace(PARAMS, one_view_sides_together=False)
    assert _sides(hands, [0, 0], *PERSONS, params=off) == ["Right", "Right"]  # each alone: its labels


def test_untrusted_persons_or_a_stereo_hand_there_too_leave_the_sides_to_each_hand():
    hands = [(0, range(117, 146), 1, 0.6), (1, range(121, 150), 1, 0.95)]
    groups, persons, sides, scores = PERSONS
    near = [groups[0], _stereo(100.0, range(0, 10))]  # the persons' stereo hands 550 mm apart: not trusted
    assert _sides(hands, [0, 0], near, persons, sides, scores) == ["Right", "Right"]
    assert _sides(hands, [0, 0], near, persons, sides, scores,
                  params=replace(PARAMS, trusted_persons_min_separation_mm=500.0)) == ["Left", "Right"]
    assert _sides(hands, [0, 0], [], [], [], []) == ["Right", "Right"]  # no stereo hands at all
    # person 0 has a stereo hand (of unsure side) in most frames where the two are seen together: three hands
    # at once, some person is wrong; each keeps its labels
    unsure = [*groups, _stereo(-450.0, range(110, 140))]
    assert _sides(hands, [0, 0], unsure, [0, 1, 0], [*sides, "Left"], [*scores, 1.0]) == ["Right", "Right"]


def test_hands_seen_at_other_times_or_of_the_other_person_keep_their_labels():
    hands = [(0, range(0, 31), 1, 0.9),  # person 0, frames 0-30
             (1, range(40, 71), 1, 0.9),  # person 0 again, later: may be the same hand
             (1, range(0, 31), 1, 0.9),  # person 1, with the first: the other person's hand
             (0, range(20, 60), -1, 0.9)]  # person 0, with the second in most of its frames: already the other side
    assert _sides(hands, [0, 0, 1, 0], *PERSONS) == ["Right", "Right", "Right", "Left"]


def test_a_hand_the_stereo_hand_decides_keeps_that_side_and_two_hands_seen_together_later_are_decided_jointly():
    groups = [_stereo(-450.0, range(0, 41)), PERSONS[0][1]]  # person 0's confident right hand in frames 0-40
    known = (groups, [0, 1], ["Right", "Right"], [10.0, 10.0])
    hands = [(1, range(0, 41), 1, 0.9),  # beside person 0's confident right stereo hand: left, whatever its labels
             (0, range(60, 101), -1, 0.5),  # later, two hands of person 0 together, both labelled Left:
             (1, range(60, 101), -1, 0.9)]  # the weaker labels turn
    assert _sides(hands, [0, 0, 0], *known) == ["Left", "Right", "Left"]
