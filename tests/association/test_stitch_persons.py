"""Tracklets of two persons are not stitched into one hand (hands3d.association.tracks.stitch_tracks with
`persons`, ``stitch_person_margin_mm``): a hand of the other person that appears where a lost hand was, after a
gap, begins a hand of its own."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from hands3d.association.associate import AssociationParams
from hands3d.association.identity import person_positions, split_persons
from hands3d.association.tracks import Track, stitch_tracks

from fixtures import CAMERAS, associated, hand_pose, render_detections, scene, smooth


def _cloud(centre, n: int, seed: int, spread: float = 30.0) -> np.ndarray:
    return np.asarray(centre, dtype=np.float64) + np.random.default_rng(seed).normal(0.0, spread, (n, 3))


def test_person_positions_have_opposite_signs_for_the_two_persons_and_split_them_as_split_persons_does():
    anchors = [_cloud([-500, 0, 1300], 40, 0), _cloud([-450, 0, 1200], 40, 1), _cloud([500, 0, 1300], 40, 2),
               _cloud([450, 0, 1250], 40, 3), np.zeros((0, 3))]
    where = person_positions(anchors)
    assert np.isnan(where[4])  # no anchors: unknown
    assert np.sign(where[0]) == np.sign(where[1]) != np.sign(where[2]) == np.sign(where[3])
    # the split lies halfway between the persons' nearest hands (about x = 0): each hand is ~450-500 mm from it
    assert np.all((np.abs(where[:4]) > 400) & (np.abs(where[:4]) < 560))
    persons = split_persons(anchors[:4], [a + [250.0, 0, 0] for a in anchors[:4]], CAMERAS)
    assert persons[0] == persons[1] != persons[2] == persons[3]
    assert np.isnan(person_positions(anchors[:1])).all()  # one hand: no split


def _line(index: int, frames: range, x0: float) -> Track:
    """A tracklet at x0 + frame mm along x, stereo in every frame, voting Right."""
    joints = [np.full((21, 3), [x0 + f, 0.0, 1000.0]) for f in frames]
    return Track(index=index, joints=joints[-1], velocity=np.zeros(3), first_frame=frames[0],
                 last_frame=frames[-1], observations=[(f, c, 2 * f + c) for f in frames for c in (0, 1)],
                 stereo_frames=list(frames), stereo_joints=joints, stereo_votes=[1.0] * len(frames))


def test_tracklets_confidently_of_two_persons_are_not_stitched():
    first, second = _line(0, range(0, 20), 0.0), _line(1, range(40, 60), 0.0)  # 60 mm apart after a 21-frame gap
    kw = dict(max_gap_frames=100, gate_mm=150.0, speed_mm=10.0, min_side_evidence=3.0)
    assert stitch_tracks([first, second], [20.0, 20.0], **kw) == [[0, 1]]
    far = [-300.0, 250.0]  # each well beyond the margin, on opposite sides of the persons' split
    assert stitch_tracks([first, second], [20.0, 20.0], persons=far, person_margin_mm=100.0, **kw) == [[0], [1]]
    assert stitch_tracks([first, second], [20.0, 20.0], persons=far, person_margin_mm=None, **kw) == [[0, 1]]
    near = [-300.0, 60.0]  # the second lies near the split: no evidence against one hand
    assert stitch_tracks([first, second], [20.0, 20.0], persons=near, person_margin_mm=100.0, **kw) == [[0, 1]]
    unknown = [-300.0, np.nan]
    assert stitch_tracks([first, second], [20.0, 20.0], persons=unknown, person_margin_mm=100.0, **kw) == [[0, 1]]
    same = [-300.0, -250.0]
    assert stitch_tracks([first, second], [20.0, 20.0], persons=same, person_margin_mm=100.0, **kw) == [[0, 1]]


def _partner_hand_where_a_lost_hand_was(n: int = 100, seed: int = 3):
    """Person 1's right hand is seen in stereo until frame 29 and then leaves. Person 0's right hand is seen by camera
    2 alone until frame 54, reaching across the table, and from frame 55 by both cameras, 320 mm from where person
    1's right hand was last seen: within the stitch's gate after 25 frames (150 + 10 * 25 mm)."""
    hands = scene(n, seed=seed)
    gone = hands["1/Right"].copy()
    gone[30:] = np.nan
    start = np.nanmean(hands["0/Right"][0], axis=0)
    reach = np.r_[smooth(55, start, np.array([0.0, 50.0, 1300.0])), np.tile([0.0, 50.0, 1300.0], (n - 55, 1))]
    reach[55:] += 15.0 * np.sin(np.arange(n - 55) / 4.0)[:, None]
    reaching = np.array([hand_pose("Right", w, np.array([1.0, 0.0, 0.0]), 0.35 + 0.3 * np.sin(f / 8.0))
                         for f, w in enumerate(reach)])
    only_camera_2 = np.arange(n) < 55
    return render_detections({"1/Right": gone, "0/Right": reaching, "0/Left": hands["0/Left"],
                              "1/Left": hands["1/Left"]}, seed=seed, drop={("0/Right", 0): only_camera_2},
                             world=True)


def test_a_partner_hand_seen_in_stereo_after_a_lost_hand_left_is_not_stitched_to_it():
    landmarks, truth = _partner_hand_where_a_lost_hand_was()

    def hands_of(params):
        m = associated(landmarks, truth, params)
        lost = m.loc[m["key"] == "1/Right", "hand_id"].mode().iloc[0]
        reaching = m[(m["key"] == "0/Right") & (m["frame"] >= 55)]
        return m, lost, reaching

    m, lost, reaching = hands_of(replace(AssociationParams(), stitch_person_margin_mm=None))
    assert (reaching["hand_id"] == lost).mean() > 0.9  # the failure: the lost hand's track takes the partner's hand
    m, lost, reaching = hands_of(AssociationParams())
    assert not (reaching["hand_id"] == lost).any()
    assert reaching["hand_id"].nunique() == 1 and len(reaching) == 2 * 45  # one track, both views, every frame
    assert set(reaching["person"]) == set(m.loc[m["key"] == "0/Left", "person"])  # person 0's ...
    assert set(reaching["side"]) == {"Right"}  # ... right hand
    assert set(m.loc[m["key"] == "1/Right", "person"]) == set(m.loc[m["key"] == "1/Left", "person"])
