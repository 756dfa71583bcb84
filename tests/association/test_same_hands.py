"""Two stereo hands of one person and side that never coexist are one hand cut in two
(hands3d.association.tracks.same_stereo_hands): a person has one left and one right hand."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from hands3d.association.associate import AssociationParams, _join_same_hands
from hands3d.association.tracks import Track, same_stereo_hands

from fixtures import associated, render_detections, scene, wobble


def _group(index: int, stereo: range) -> list[Track]:
    frames = list(stereo)
    track = Track(index=index, joints=np.zeros((21, 3)), velocity=np.zeros(3), first_frame=frames[0],
                  last_frame=frames[-1], observations=[(f, c, 2 * f + c) for f in frames for c in (0, 1)],
                  stereo_frames=frames, stereo_joints=[np.zeros((21, 3))] * len(frames))
    return [track]


def test_hands_of_one_person_and_side_that_never_coexist_are_one_hand():
    groups = [_group(0, range(0, 40)), _group(1, range(0, 90)), _group(2, range(45, 90)), _group(3, range(50, 90)),
              _group(4, range(30, 60))]
    persons = [0, 1, 0, 0, 1]
    sides = ["Right", "Right", "Right", "Left", "Right"]
    owner = same_stereo_hands(groups, persons, sides, 0.1)
    assert owner == [0, 1, 0, 3, 4]  # 2 continues 0; 3 is the other side; 4 coexists with 1 in all its frames
    # overlap allowed up to the share of the shorter hand's triangulated frames
    assert same_stereo_hands([_group(0, range(0, 44)), _group(1, range(40, 90))], [0, 0], ["Left"] * 2, 0.1) == [0, 0]
    assert same_stereo_hands([_group(0, range(0, 50)), _group(1, range(40, 90))], [0, 0], ["Left"] * 2, 0.1) == [0, 1]
    # two earlier candidates: not decided
    three = [_group(0, range(0, 30)), _group(1, range(20, 50)), _group(2, range(60, 90))]
    assert same_stereo_hands(three, [0, 0, 0], ["Left"] * 3, 0.1) == [0, 1, 2]


def test_where_joined_hands_hold_two_detections_of_one_view_the_nearer_to_its_stereo_frames_stays():
    groups = [_group(0, range(0, 40)), _group(1, range(45, 90))]
    # frame 42, camera 1: group 0 holds detection 7 (3 frames from its frame 39), group 1 detection 8 (3 from 45);
    # frame 44: group 0 holds 5 (5 frames away), group 1 holds 6 (1 frame away)
    records = [(42, 1, 7, 0), (42, 1, 8, 1), (44, 1, 5, 0), (44, 1, 6, 1), (10, 0, 20, 0), (50, 0, 1, 1)]
    joined, persons, sides, kept = _join_same_hands(groups, [1, 1], ["Left", "Left"], records, 0.1)
    assert len(joined) == 1 and persons == [1] and sides == ["Left"]
    assert {r[2] for r in kept if r[0] == 44} == {6}
    assert len([r for r in kept if r[0] == 42]) == 1  # a tie: one of the two, not both
    assert {(r[0], r[2]) for r in kept if r[0] in (10, 50)} == {(10, 20), (50, 1)}
    assert {r[3] for r in kept} == {0}


def test_a_hand_that_jumps_after_a_short_gap_keeps_one_id():
    """Person 0's right hand is lost for 5 frames and comes back 300 mm further from camera 1: too far for the
    tracker and the stitch, so two tracks of person 0's right hand, which are one hand."""
    n = 90
    path = np.array([-280.0, 50.0, 1450.0]) + wobble(n, 3)
    path[45:, 2] += 300.0
    hands = scene(n, seed=2, paths={"0/Right": path})
    hands["0/Right"][40:45] = np.nan
    landmarks, truth = render_detections(hands, seed=4, world=True)

    def ids(params):
        m = associated(landmarks, truth, params)
        return m.groupby("key")["hand_id"].nunique().to_dict(), m

    off, m_off = ids(replace(AssociationParams(), same_hand_max_overlap=None))
    assert off["0/Right"] == 2  # the failure without the join
    on, m = ids(AssociationParams())
    assert on == {"0/Left": 1, "0/Right": 1, "1/Left": 1, "1/Right": 1}
    assert m.groupby("key")["hand_id"].first().nunique() == 4
    right = m[m["key"] == "0/Right"]
    assert set(right["side"]) == {"Right"} and right["person"].nunique() == 1
    assert len(m) == len(m_off)  # no detection lost by the join
