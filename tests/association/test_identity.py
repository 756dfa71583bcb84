"""Persons of all hands at once (hands3d.association.identity.persons_together): two persons, each with at most two
hands at a time, the one-view hands included."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from hands3d.association.associate import AssociationParams
from hands3d.association.identity import forearm_directions, persons_together, pointing_alike

from fixtures import CAMERAS, associated, render_detections, scene

CROWD_MM = AssociationParams().crowd_mm


def _cloud(centre, n: int, seed: int, spread: float = 30.0) -> np.ndarray:
    return np.asarray(centre, dtype=np.float64) + np.random.default_rng(seed).normal(0.0, spread, (n, 3))


def test_a_person_never_holds_three_hands_at_once():
    # three hands whose anchors sit together and one far off: by the anchors alone, 3 + 1
    anchors = [_cloud([-500, 0, 1300], 50, 0), _cloud([-480, 0, 1250], 50, 1), _cloud([-300, 0, 1300], 50, 2),
               _cloud([600, 0, 1300], 50, 3)]
    wrists = [a + [250.0, 0, 0] for a in anchors]
    sides = np.zeros(4)
    apart = np.zeros((4, 100), dtype=bool)
    apart[:2, :50] = True  # hands 0 and 1 never seen together with hand 2 ...
    apart[2, 50:] = True
    apart[3] = True  # ... hand 3 all the time
    assert persons_together(anchors, apart, sides, wrists, CAMERAS, [0, 0, 0, 1], CROWD_MM) == [0, 0, 0, 1]
    together = apart.copy()
    together[2] = True  # hand 2 seen all the time with hands 0 and 1: it is the other person's
    persons = persons_together(anchors, together, sides, wrists, CAMERAS, [0, 0, 0, 1], CROWD_MM)
    assert persons[0] == persons[1] != persons[2] == persons[3]
    # two confident right hands of one person at the same time are two persons' too
    right = np.array([1.0, 1.0, 0.0, 0.0])
    persons = persons_together(anchors, apart, right, wrists, CAMERAS, [0, 0, 0, 1], CROWD_MM)
    assert persons[0] != persons[1]


@pytest.mark.parametrize("seed", [8, 9, 10])
def test_one_person_in_stereo_and_the_other_seen_by_one_camera(seed):
    """Camera 2 never sees person 1's hands: the stereo hands are person 0's two, not two persons."""
    n = 60
    hands = scene(n, seed=seed)
    drop = {("1/Right", 1): np.ones(n, bool), ("1/Left", 1): np.ones(n, bool)}
    landmarks, truth = render_detections(hands, seed=seed, drop=drop, world=True)

    def persons(params):
        m = associated(landmarks, truth, params)
        assert (m.groupby("hand_id")["key"].nunique() == 1).all()  # every hand_id is one true hand
        return m.groupby("key")["person"].agg(lambda p: p.mode().iloc[0])

    alone = persons(replace(AssociationParams(), persons_together=False))
    assert alone["0/Left"] != alone["0/Right"]  # the failure: the stereo hands split into two persons
    p = persons(AssociationParams())
    assert p["0/Left"] == p["0/Right"] != p["1/Left"] == p["1/Right"]


def test_two_stereo_hands_far_apart_are_two_persons_whatever_the_one_view_hands_say():
    # two stereo hands 900 mm apart (two persons across the table) and two one-view hands placed, by a poor size
    # depth, between and beyond them: by the spread alone the two stereo hands would share a person
    anchors = [_cloud([-450, 0, 1300], 80, 0), _cloud([450, 0, 1300], 80, 1), _cloud([2500, 0, 1300], 40, 2),
               _cloud([2600, 0, 1300], 40, 3)]
    wrists = [a + [200.0, 0, 0] for a in anchors]
    presence = np.zeros((4, 100), dtype=bool)
    presence[:, :40] = True
    stereo = np.array([True, True, False, False])
    free = persons_together(anchors, presence, np.zeros(4), wrists, CAMERAS, [0, 1, 1, 1], CROWD_MM)
    assert free[0] == free[1]  # what the spread alone decides
    persons = persons_together(anchors, presence, np.zeros(4), wrists, CAMERAS, [0, 1, 1, 1], CROWD_MM, stereo,
                               AssociationParams().max_person_span_mm)
    assert persons[0] != persons[1]


def test_hands_pointing_alike_are_paired_and_hands_pointing_at_each_other_are_not():
    # hands 0 and 1 point +x side by side (one person's), hand 2 points -x across the table, hand 3 points +x but
    # has too few frames, hand 4 points +x from 900 mm away
    directions = np.array([[1.0, 0, 0], [0.96, 0.28, 0], [-1.0, 0, 0], [1.0, 0, 0], [1.0, 0, 0]])
    counts = np.array([50, 40, 60, 5, 50])
    anchors = [_cloud([-500, 0, 1150], 20, 0), _cloud([-500, 0, 1550], 20, 1), _cloud([500, 0, 1300], 20, 2),
               _cloud([-500, 0, 1300], 20, 3), _cloud([-500, 0, 2450], 20, 4)]
    pairs = pointing_alike(directions, counts, anchors, 0.5, 20, 600.0)
    assert pairs.tolist() == [[0, 1]]
    assert pointing_alike(directions, counts, anchors, 0.5, 20, None).tolist() == [[0, 1], [0, 4], [1, 4]]
    assert pointing_alike(directions, counts, anchors, 0.99, 20, 600.0).tolist() == []  # cos(0, 1) = 0.96
    nan = directions.copy()
    nan[1] = np.nan  # a hand without a finite direction points nowhere
    assert pointing_alike(nan, counts, anchors, 0.5, 20, 600.0).tolist() == []
    # a chain: hands 0-1 and 1-2 each within 600 mm, 0 and 2 700 mm apart: no person spans them, no pair stays
    chain = [_cloud([-350, 0, 1300], 20, 5, 1.0), _cloud([0, 0, 1300], 20, 6, 1.0), _cloud([350, 0, 1300], 20, 7, 1.0)]
    three = np.array([[1.0, 0, 0]] * 3)
    assert pointing_alike(three, np.full(3, 50), chain, 0.5, 20, 600.0).tolist() == []
    assert pointing_alike(three, np.full(3, 50), chain, 0.5, 20, None).tolist() == [[0, 1], [0, 2], [1, 2]]
    assert pointing_alike(three, np.full(3, 50), chain[:2], 0.5, 20, 600.0).tolist() == [[0, 1]]


class _Stereo:
    """A tracklet with triangulated joints only (all forearm_directions reads)."""

    def __init__(self, joints):
        self.stereo_joints = joints


def test_a_hands_direction_is_the_median_of_its_unit_wrist_to_middle_mcp_directions():
    joints = np.zeros((4, 21, 3))
    joints[0, 9], joints[1, 9], joints[2, 9] = [3.0, 0, 0], [0, 2.0, 0], [5.0, 5.0, 0]  # units (1,0,0), (0,1,0), ...
    joints[3] = np.nan  # a frame without joints
    flat = np.zeros((2, 21, 3))  # middle MCP on the wrist: no direction
    direction, count = forearm_directions([[_Stereo(joints[:2]), _Stereo(joints[2:])], [_Stereo(flat)]])
    np.testing.assert_allclose(direction[0], [np.sqrt(0.5), np.sqrt(0.5), 0.0], atol=1e-12)
    assert count.tolist() == [3, 0] and np.isnan(direction[1]).all()


def test_two_stereo_hands_pointing_alike_stay_one_person_whatever_the_spread_says():
    """One person's two stereo hands (seed14011) and the partner's two one-view hands, placed by a poor size depth
    next to them, one beside each: by the spread alone each stereo hand shares a person with the one-view hand
    beside it; pointing alike, the stereo hands are one person's and the one-view hands the other's."""
    anchors = [_cloud([-250, 0, 1300], 80, 0), _cloud([250, 0, 1300], 80, 1), _cloud([-300, 0, 1350], 40, 2),
               _cloud([300, 0, 1350], 40, 3)]
    wrists = [a + [0.0, 0, -250.0] for a in anchors]
    presence = np.ones((4, 100), dtype=bool)
    stereo = np.array([True, True, False, False])
    span = AssociationParams().max_person_span_mm
    free = persons_together(anchors, presence, np.zeros(4), wrists, CAMERAS, [0, 1, 0, 1], CROWD_MM, stereo, span)
    assert free[0] == free[2] != free[1] == free[3]  # what the spread alone decides
    alike = np.array([[0, 1]])
    persons = persons_together(anchors, presence, np.zeros(4), wrists, CAMERAS, [0, 1, 0, 1], CROWD_MM, stereo, span,
                               alike=alike)
    assert persons[0] == persons[1] != persons[2] == persons[3]
    # a pair no split can keep together (every split that does breaks max_span_mm) is left to the other costs
    far = [_cloud([-450, 0, 1300], 80, 0), _cloud([450, 0, 1300], 80, 1)] + anchors[2:]
    persons = persons_together(far, presence, np.zeros(4), wrists, CAMERAS, [0, 1, 0, 1], CROWD_MM, stereo, span,
                               alike=alike)
    assert persons[0] != persons[1]
