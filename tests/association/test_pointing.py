"""A one-view hand's person from where its forearm points in its image (hands3d.association.one_view.pointing_votes):
a hand reaching into the partner's half of the table, seen by one camera, has its size-placed forearm anchor
nearer the partner, yet its forearm points back to its owner."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from hands3d.association.associate import AssociationParams, _one_person, _pointed_persons
from hands3d.association.identity import persons_together
from hands3d.association.one_view import OneViewHand, pointing_vote, pointing_votes
from hands3d.association.views import ViewDetections
from hands3d.geometry.camera import Camera

from fixtures import CAMERAS, associated, render_detections, scene, wobble

#: a pinhole camera at the origin looking along +z (world = camera frame)
PINHOLE = Camera("C", K=np.eye(3), dist=np.zeros(5), R=np.eye(3), T=np.zeros(3))
#: the persons' centres: person 0 straight right of the image centre (x/z = 0.5), person 1 straight below (y/z = 0.5)
CENTRE = {0: np.array([500.0, 0.0, 1000.0]), 1: np.array([0.0, 600.0, 1200.0])}
#: the rule on (the default: keep 0.5, pin 1.0), and off
POINTING = replace(AssociationParams(), one_view_pointing_keep=0.5, one_view_pointing_pin=1.0)
OFF = replace(AssociationParams(), one_view_pointing_keep=None, one_view_pointing_pin=None)


def _view(angles_deg: np.ndarray) -> ViewDetections:
    """One detection per angle: wrist at the image centre, middle MCP placed so that the direction MCP -> wrist
    makes that angle with the image x axis (ideal normalised coordinates; the other landmarks NaN)."""
    n = angles_deg.size
    ideal = np.full((n, 21, 2), np.nan)
    ideal[:, 0] = 0.0
    a = np.deg2rad(angles_deg)
    ideal[:, 9] = -0.05 * np.c_[np.cos(a), np.sin(a)]
    return ViewDetections(PINHOLE, np.arange(n), np.zeros(n, int), ideal.copy(), ideal, np.ones(n),
                          np.zeros(n, np.int8))


def test_the_vote_is_the_cosine_towards_the_second_person_minus_towards_the_first():
    view = _view(np.array([0.0, 45.0, 90.0, 180.0, 225.0, 135.0]))
    np.testing.assert_allclose(pointing_votes(view, np.arange(6), CENTRE),
                               [-1.0, 0.0, 1.0, 1.0, 0.0, np.sqrt(2.0)], atol=1e-12)
    np.testing.assert_allclose(pointing_vote(view, np.array([0, 2, 5]), CENTRE), np.sqrt(2.0) / 3.0)
    behind = {0: CENTRE[0], 1: np.array([0.0, 600.0, -1200.0])}  # person 1 behind the camera: no direction
    assert np.isnan(pointing_votes(view, np.arange(6), behind)).all()
    assert pointing_vote(view, np.arange(6), behind) == 0.0


def test_a_hand_is_pinned_to_the_person_it_points_to_or_kept_with_its_own_when_it_points_there_less():
    votes = np.array([-1.3, -0.7, -0.7, 0.3, 1.2, 0.7])  # at most sqrt(2) here: the centres lie 90 degrees apart
    view = _view(np.rad2deg(np.pi / 4 + np.arcsin(votes / np.sqrt(2.0))))  # vote = sin(a) - cos(a)
    np.testing.assert_allclose(pointing_votes(view, np.arange(6), CENTRE), votes, atol=1e-12)
    given = [1, 0, 1, 0, 0, 1]
    hands = [OneViewHand(0, np.array([k]), person=p) for k, p in enumerate(given)]
    stereo = [CENTRE[0][None], CENTRE[1][None]]  # one stereo hand per person, its anchors at the person's centre
    params = POINTING  # keep 0.5, pin 1.0
    np.testing.assert_array_equal(_pointed_persons(hands, [view], stereo, [0, 1], params), [0, 0, -1, -1, 1, 1])
    off = replace(params, one_view_pointing_keep=None, one_view_pointing_pin=None)
    np.testing.assert_array_equal(_pointed_persons(hands, [view], stereo, [0, 1], off), [-1] * 6)
    # one person without stereo hands: no centre to point to
    np.testing.assert_array_equal(_pointed_persons(hands, [view], stereo, [0, 0], params), [-1] * 6)
    # the persons' centres 806 mm apart: pins at 800 mm, none at 810 mm (nearer, the stereo hands' persons were one
    # true person's on every development session)
    near = replace(params, trusted_persons_min_separation_mm=810.0)
    np.testing.assert_array_equal(_pointed_persons(hands, [view], stereo, [0, 1], near), [-1] * 6)
    far = replace(params, trusted_persons_min_separation_mm=800.0)
    np.testing.assert_array_equal(_pointed_persons(hands, [view], stereo, [0, 1], far), [0, 0, -1, -1, 1, 1])


def test_with_one_person_in_stereo_a_hand_pointing_back_to_them_is_theirs_and_one_pointing_at_them_the_partners():
    """Every stereo hand one person's (seed14011, seed12022): no second centre to compare with, so the cosine
    towards that person's centre alone decides, by at least one_view_pointing_alone either way."""
    angles = np.array([0.0, 60.0, 80.0, 100.0, 110.0, 180.0])  # cosines 1, 0.5, 0.17, -0.17, -0.34, -1
    view = _view(angles)
    hands = [OneViewHand(0, np.array([k]), person=0) for k in range(angles.size)]
    stereo = [CENTRE[0][None], CENTRE[0][None] + 10.0]  # person 0's two stereo hands
    params = AssociationParams()
    assert params.one_view_pointing_alone == 0.3
    np.testing.assert_array_equal(_pointed_persons(hands, [view], stereo, [0, 0], params, alone=True),
                                  [0, 0, -1, -1, 1, 1])
    np.testing.assert_array_equal(_pointed_persons(hands, [view], stereo, [1, 1], params, alone=True),
                                  [1, 1, -1, -1, 0, 0])  # numbered 1, the partner is 0
    off = replace(params, one_view_pointing_alone=None)
    np.testing.assert_array_equal(_pointed_persons(hands, [view], stereo, [0, 0], off, alone=True), [-1] * 6)
    # not alone: one person's centre only, no pins (the two-person rule needs both)
    np.testing.assert_array_equal(_pointed_persons(hands, [view], stereo, [0, 0], params), [-1] * 6)


def test_the_stereo_hands_are_one_persons_when_there_is_one_or_pointing_alike_joins_them_all():
    a, none = np.zeros((5, 3)), np.zeros((0, 3))
    many = np.full(4, 50)
    assert _one_person([a], many[:1], None, 20)
    assert not _one_person([a], np.array([5]), None, 20)  # a lone fragment of 5 triangulated frames says nothing
    assert _one_person([a, none], many[:2], None, 20)  # a hand without anchors does not count
    assert not _one_person([a, a], many[:2], None, 20) and not _one_person([a, a], many[:2], np.zeros((0, 2), int), 20)
    assert _one_person([a, a], many[:2], np.array([[0, 1]]), 20)
    assert _one_person([a, none, a, a], many, np.array([[2, 3], [0, 3]]), 20)  # 0-3-2 joined
    assert not _one_person([a, a, a], many[:3], np.array([[0, 1]]), 20)  # hand 2 apart
    assert not _one_person([none], many[:1], None, 20)


@pytest.mark.parametrize(("name", "value"), [("one_view_pointing_alone", 0.0), ("one_view_pointing_alone", 1.5),
                                             ("pointing_alike_agreement", -0.1), ("pointing_alike_agreement", 1.1),
                                             ("pointing_alike_min_frames", 0)])
def test_a_cosine_threshold_outside_its_range_is_refused(name, value):
    with pytest.raises(ValueError, match=name):
        replace(AssociationParams(), **{name: value})


@pytest.mark.parametrize("value", [0.0, 2.5])
def test_a_pointing_threshold_outside_0_to_2_is_refused(value):
    # 0 would pin every hand (a vote of 0 included), and no vote exceeds 2
    for name in ("one_view_pointing_keep", "one_view_pointing_pin"):
        with pytest.raises(ValueError, match=name):
            replace(AssociationParams(), **{name: value})


def test_a_pinned_hand_goes_with_its_person_whatever_its_anchors_say():
    rng = np.random.default_rng(0)
    anchors = [np.array([-530.0, 0, 1300]) + rng.normal(0, 30, (60, 3)),  # person 0's stereo hand
               np.array([530.0, 0, 1300]) + rng.normal(0, 30, (60, 3)),  # person 1's stereo hand
               np.array([-300.0, 0, 1300]) + rng.normal(0, 30, (40, 3))]  # a one-view hand nearer person 0
    wrists = [a + [250.0, 0, 0] for a in anchors]
    presence = np.ones((3, 60), dtype=bool)
    crowd = AssociationParams().crowd_mm
    stereo = np.array([True, True, False])
    free = persons_together(anchors, presence, np.zeros(3), wrists, CAMERAS, [0, 1, 0], crowd, stereo, 600.0,
                            np.array([-1, -1, -1]))
    assert free[2] == free[0] != free[1]  # by the anchors: person 0's
    pinned = persons_together(anchors, presence, np.zeros(3), wrists, CAMERAS, [0, 1, 0], crowd, stereo, 600.0,
                              np.array([-1, -1, 1]))
    assert pinned[2] == pinned[1] != pinned[0]


def _reaching_hand(seed: int, n: int = 60):
    """Person 1's right hand reaches into person 0's half of the table (wrist at x = -300 mm, where person 0's
    right hand, out of view, would be), seen by camera 1 only; both left hands in stereo. Its forearm anchor
    (250 mm back from the wrist) lies at x = -50 mm: nearer person 0's hands than its owner's."""
    hands = scene(n, seed=seed, paths={"1/Right": np.array([-300.0, 50.0, 1450.0]) + wobble(n, seed)})
    del hands["0/Right"]
    return render_detections(hands, seed=seed, drop={("1/Right", 1): np.ones(n, bool)}, world=True)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_one_view_hand_reaching_across_gets_its_owners_person_from_where_it_points(seed):
    landmarks, truth = _reaching_hand(seed)

    def persons(params):
        m = associated(landmarks, truth, params)
        assert (m.groupby("key")["hand_id"].nunique() == 1).all() and len(m[m["key"] == "1/Right"]) == 60
        return m.groupby("key")["person"].agg(lambda p: p.mode().iloc[0]), m

    p, _ = persons(OFF)
    assert p["1/Right"] == p["0/Left"] != p["1/Left"]  # the failure: by its anchor, person 0's
    assert AssociationParams() == POINTING  # the default
    p, m = persons(POINTING)
    assert p["1/Right"] == p["1/Left"] != p["0/Left"]
    reaching = m[m["key"] == "1/Right"]
    assert (reaching["person"] == p["1/Left"]).all() and set(reaching["side"]) == {"Right"}
