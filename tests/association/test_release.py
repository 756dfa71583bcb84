"""One-view detections far from every triangulated frame of their hand are released to the one-view hands
(hands3d.association.tracks.release_unverified): a track followed by one camera alone may have passed onto another
hand."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from hands3d.association.associate import AssociationParams
from hands3d.association.tracks import (
    Track,
    release_contradicting_labels,
    release_unverified,
    resolve_overlaps,
    stitch_tracks,
)
from hands3d.association.views import ViewDetections

from fixtures import CAMERAS, associated, hand_pose, project_cv2, render_detections, scene, smooth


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

    m, right_id = by_hand(replace(AssociationParams(), one_view_release_frames=0, label_release_min_frames=0))
    left = m[m["key"] == "1/Left"]
    assert (left["hand_id"] == right_id).all()  # the failure: the right hand's track holds the left hand's views
    for alone in (dict(label_release_min_frames=0), dict(one_view_release_frames=0)):  # each release alone mends it
        m, right_id = by_hand(replace(AssociationParams(), **alone))
        left = m[m["key"] == "1/Left"]
        assert (left["hand_id"] != right_id).mean() >= 0.7, alone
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


# ------------------------------------------------------------------ runs whose labels say the other side


def _view(camera, pixels: np.ndarray, label: np.ndarray, score: np.ndarray) -> ViewDetections:
    """One camera's detections, two per frame 0..N-1: row 2f a distractor (detection 0, its pixels 300 px off),
    row 2f + 1 the one given (detection 1). pixels: (N, 21, 2); label, score: (2N,) per row."""
    n = len(pixels)
    both = np.stack([pixels + 300.0, pixels], axis=1).reshape(2 * n, 21, 2)
    return ViewDetections(camera, np.repeat(np.arange(n), 2), np.tile([0, 1], n), both, both * 0.0, score, label)


def _right_hand_track(stereo: list[int], mono: list[int], wrist: np.ndarray, index: int = 0) -> Track:
    """A right hand at rest at `wrist`, triangulated in frames `stereo`, held by view 1 alone in frames `mono`
    (detection 1 of each frame: row 2f + 1)."""
    joints = hand_pose("Right", wrist, np.array([1.0, 0.0, 0.0]), 0.4)
    observations = [(f, c, 2 * f + 1) for f in stereo for c in (0, 1)] + [(f, 1, 2 * f + 1) for f in mono]
    return Track(index=index, joints=joints, velocity=np.zeros(3), first_frame=min(stereo + mono),
                 last_frame=max(stereo + mono), observations=observations, stereo_frames=stereo,
                 stereo_joints=[joints] * len(stereo), stereo_votes=[1.0] * len(stereo))


def test_a_one_view_run_labelled_the_other_side_and_away_from_the_hand_is_released():
    wrist = np.array([-280.0, 50.0, 1300.0])
    n = 40
    here = project_cv2(hand_pose("Right", wrist, np.array([1.0, 0.0, 0.0]), 0.4), CAMERAS[1])
    there = project_cv2(hand_pose("Left", wrist + [0.0, 0.0, -250.0], np.array([1.0, 0.0, 0.0]), 0.4), CAMERAS[1])
    palm = np.linalg.norm(here[9] - here[0])
    assert np.median(np.linalg.norm(there - here, axis=1)) > 1.5 * palm  # the other hand lies over a palm away
    pixels = np.repeat(here[None], n, axis=0)
    pixels[20:30] = there  # frames 20-29: view 1's detection 1 is another hand ...
    label = np.ones(2 * n, np.int8)
    label[2 * np.arange(20, 30) + 1] = -1  # ... labelled left (the distractors, detection 0, say right)
    label[2 * 26 + 1] = 1  # one frame's label alone does not decide (score-weighted share 0.9)
    score = np.full(2 * n, 0.8)
    views = [_view(CAMERAS[0], pixels.copy(), np.ones(2 * n, np.int8), score), _view(CAMERAS[1], pixels, label, score)]
    run = set(2 * np.arange(20, 30) + 1)

    def released(stereo=tuple(range(20)) + tuple(range(30, 35)), mono=tuple(range(20, 30)) + tuple(range(35, 40)),
                 extra=None, **kw):
        # by default stereo in frames 0-19 and 30-34, view 1 alone in 20-29 (the other hand's run) and 35-39 (the
        # hand's own)
        group = [_right_hand_track(list(stereo), list(mono), wrist)] + ([extra] if extra else [])
        used = [np.zeros(2 * n, bool), np.zeros(2 * n, bool)]
        for tr in group:
            for _, c, row in tr.observations:
                used[c][row] = True
        before = [u.copy() for u in used]
        side = kw.pop("side", 1.0)
        count = release_contradicting_labels([group], views, used, [side],
                                             **(dict(min_frames=3, min_share=0.7, min_palms=1.0) | kw))
        kept = {row for tr in group for _, c, row in tr.observations if c == 1}
        gone = set(np.flatnonzero(before[1])) - kept
        assert not used[1][sorted(gone)].any() and used[1][sorted(kept)].all() and (used[0] == before[0]).all()
        assert count == len(gone)
        return gone, group

    gone, (track,) = released()
    assert gone == run and (track.first_frame, track.last_frame) == (0, 39)  # the other hand's run goes, alone
    assert released(min_frames=10)[0] == run  # a run of exactly 10 frames ...
    assert released(min_frames=11)[0] == set()  # ... is shorter than 11
    assert released(min_share=0.95)[0] == set()  # 9 of 10 frames say left: below that share
    assert released(min_frames=0)[0] == set()  # off
    assert released(side=0.0)[0] == set()  # a hand whose side is not confident is left alone
    # a run at the end of the hand: its last frame moves back
    gone, (track,) = released(stereo=range(20), mono=range(20, 30))
    assert gone == run and (track.first_frame, track.last_frame) == (0, 19)
    # a second tracklet of the hand holding the distractor in two of the run's frames (labelled left too) does not
    # cut the run in three: 10 frames, and its detections go with it
    label[[2 * 22, 2 * 25]] = -1
    other = Track(index=1, joints=np.zeros((21, 3)), velocity=np.zeros(3), first_frame=22, last_frame=25,
                  observations=[(22, 1, 2 * 22), (25, 1, 2 * 25)])
    gone, _ = released(extra=other, min_frames=10)
    assert gone == run | {2 * 22, 2 * 25} and other.observations == []
    label[[2 * 22, 2 * 25]] = 1
    # the hand's own detections labelled the other side (a mirror-image fit) lie on its 3D: they stay ...
    views[1].pixels[2 * np.arange(20, 30) + 1] = here
    assert released()[0] == set()
    assert released(min_palms=0.0)[0] == run  # ... unless the geometry is not asked
