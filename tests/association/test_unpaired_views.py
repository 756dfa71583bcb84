"""Two views that do not pair are two hands (hands3d.association.unpaired_views): of a hand-frame holding a detection
of each stereo camera that do not reproject consistently together, the view farther from the hand's 3D is left
free; a hand without a consistent stereo frame keeps both."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from hands3d.association.pairing import stereo_candidates
from hands3d.association.params import AssociationParams
from hands3d.association.unpaired_views import release_unpaired_views
from hands3d.association.views import ViewDetections
from hands3d.geometry.projection import project

from fixtures import CAMERAS, hand_points

FRAMES = 10
INTRUDED = 5  # the frame in which one camera's detection is another hand's


def _hand(frame: int, x0: float) -> np.ndarray:
    """(21, 3) a hand moving 5 mm a frame along x, 900 mm in front of camera 1 (mm)."""
    return hand_points(np.array([x0 + 5.0 * frame, 0.0, 900.0]))


def _view(camera: int, hands: list[tuple[int, int, np.ndarray]]) -> ViewDetections:
    """Camera `camera`'s detections (frame, detection, (21, 3) hand it sees), sorted by frame then detection."""
    hands = sorted(hands, key=lambda h: (h[0], h[1]))
    pixels = np.stack([project(points, CAMERAS[camera]) for _, _, points in hands])
    n = len(hands)
    return ViewDetections(CAMERAS[camera], np.array([f for f, _, _ in hands]), np.array([d for _, d, _ in hands]),
                          pixels, pixels / 1000.0, np.ones(n), np.zeros(n, dtype=np.int8))


def test_the_view_of_another_hand_is_left_free_and_the_hands_own_views_stay():
    # hand 0 (x from -150 mm) is seen by both cameras, except that in frame 5 camera 2 sees only hand 2 (250 mm
    # away, detection 1) and hand 0 holds it; hand 1 (x from +150 mm, detection 2) the same with camera 1 in frame 5
    # (hand 3, detection 3); hand 4 (detection 4) holds a single frame, whose two views are two hands far apart
    hand0 = {f: _hand(f, -150.0) for f in range(FRAMES)}
    hand1 = {f: _hand(f, 150.0) for f in range(FRAMES)}
    other0, other1 = _hand(INTRUDED, 100.0), _hand(INTRUDED, 400.0)
    far_a, far_b = _hand(8, -600.0), _hand(8, 600.0)
    view0 = _view(0, [(f, 0, hand0[f]) for f in range(FRAMES)]
                  + [(f, 2, hand1[f]) for f in range(FRAMES) if f != INTRUDED]
                  + [(INTRUDED, 3, other1), (8, 4, far_a)])
    view1 = _view(1, [(f, 0, hand0[f]) for f in range(FRAMES) if f != INTRUDED]
                  + [(INTRUDED, 1, other0)] + [(f, 2, hand1[f]) for f in range(FRAMES)] + [(8, 4, far_b)])
    records = ([(f, 0, 0, 0) for f in range(FRAMES)] + [(f, 1, 0, 0) for f in range(FRAMES) if f != INTRUDED]
               + [(INTRUDED, 1, 1, 0)]
               + [(f, 0, 2, 1) for f in range(FRAMES) if f != INTRUDED] + [(INTRUDED, 0, 3, 1)]
               + [(f, 1, 2, 1) for f in range(FRAMES)]
               + [(8, 0, 4, 4), (8, 1, 4, 4)])
    table = pd.DataFrame(records, columns=["frame", "view", "detection", "group"])
    cand = stereo_candidates(view0, view1, AssociationParams())
    at = cand.frame == INTRUDED
    pairs = set(zip(view0.detection[cand.row_a[at]], view1.detection[cand.row_b[at]], cand.fill_cost[at]))
    assert len(pairs) == 4 and not any(np.isfinite(cost) for _, _, cost in pairs)  # two hands in each camera
    at = cand.frame == 8
    assert not np.isfinite(cand.fill_cost[at][(view0.detection[cand.row_a[at]] == 4)
                                              & (view1.detection[cand.row_b[at]] == 4)]).any()
    kept = release_unpaired_views(table, [view0, view1], cand, max_frames=15)

    released = table.drop(index=kept.index)
    assert sorted(map(tuple, released[["frame", "view", "detection", "group"]].to_numpy())) == [
        (INTRUDED, 0, 3, 1), (INTRUDED, 1, 1, 0)]
    assert kept.index.is_monotonic_increasing  # the rows keep their order
    assert ((kept["group"] == 4).sum()) == 2  # no consistent stereo frame: nothing says which view is its own


def test_a_hand_whose_views_all_pair_keeps_every_record():
    hand = [_hand(f, 0.0) for f in range(FRAMES)]
    view0 = _view(0, [(f, 0, hand[f]) for f in range(FRAMES)])
    view1 = _view(1, [(f, 0, hand[f]) for f in range(FRAMES)])
    table = pd.DataFrame([(f, v, 0, 0) for f in range(FRAMES) for v in (0, 1)],
                         columns=["frame", "view", "detection", "group"])
    kept = release_unpaired_views(table, [view0, view1], stereo_candidates(view0, view1, AssociationParams()),
                                  max_frames=15)
    assert kept.equals(table)


def _hand_then_two_hands(far_frame: int) -> tuple[pd.DataFrame, list[ViewDetections]]:
    """Hand 0 in both cameras in frames 0-4, then in frame `far_frame` its own detection in camera 1 (where it
    moved on to, 600 mm from frame 4) and, in camera 2, another hand where hand 0 was in frame 4."""
    hand = {f: _hand(f, 0.0) for f in range(5)}
    moved, left_behind = _hand(far_frame, 600.0), hand[4]
    view0 = _view(0, [(f, 0, hand[f]) for f in range(5)] + [(far_frame, 0, moved)])
    view1 = _view(1, [(f, 0, hand[f]) for f in range(5)] + [(far_frame, 0, left_behind)])
    table = pd.DataFrame([(f, v, 0, 0) for f in [*range(5), far_frame] for v in (0, 1)],
                         columns=["frame", "view", "detection", "group"])
    return table, [view0, view1]


def test_a_hand_whose_3d_is_known_only_far_away_keeps_both_views():
    # the hand's 3D is held after its last consistent frame (4), not followed: 100 frames later it says nothing
    # (it would release the hand's own detection, far from where the hand was)
    for far_frame, released in ((10, [(10, 0)]), (104, [])):
        table, views = _hand_then_two_hands(far_frame)
        kept = release_unpaired_views(table, views, stereo_candidates(*views, AssociationParams()), max_frames=15)
        assert sorted(map(tuple, table.drop(index=kept.index)[["frame", "view"]].to_numpy())) == released


def test_the_distance_is_counted_in_palm_lengths_of_each_detection():
    # in frame 5 both cameras' detections lie off the hand's 3D (held from frame 4): camera 1's by more pixels,
    # camera 2's by more of its own (smaller) palm lengths; camera 2's is left free
    hand = {f: _hand(f, 0.0) for f in range(5)}
    palm = {}
    for v in (0, 1):
        pixels = project(hand[4], CAMERAS[v])
        palm[v] = float(np.median(np.linalg.norm(pixels[[5, 9, 13, 17]] - pixels[0], axis=-1)))
    shift = {0: np.array([0.0, 1.5 * palm[0]]), 1: np.array([2.0 * palm[1], 0.0])}  # unlike a 3D move
    assert np.linalg.norm(shift[0]) > np.linalg.norm(shift[1])  # camera 1's is farther in pixels
    views = []
    for v in (0, 1):
        view = _view(v, [(f, 0, hand[f]) for f in range(5)] + [(5, 0, hand[4])])
        view.pixels[-1] += shift[v]
        views.append(view)
    cand = stereo_candidates(*views, AssociationParams())
    assert np.isfinite(cand.fill_cost[:5]).all() and not np.isfinite(cand.fill_cost[5])  # frame 5 does not pair
    table = pd.DataFrame([(f, v, 0, 0) for f in range(6) for v in (0, 1)],
                         columns=["frame", "view", "detection", "group"])
    kept = release_unpaired_views(table, views, cand, max_frames=15)
    assert sorted(map(tuple, table.drop(index=kept.index)[["frame", "view"]].to_numpy())) == [(5, 1)]


def test_a_hand_frame_with_two_detections_of_one_camera_is_refused():
    hand = _hand(0, 0.0)
    view0 = _view(0, [(0, 0, hand), (0, 1, hand + 5.0)])
    view1 = _view(1, [(0, 0, hand)])
    table = pd.DataFrame([(0, 0, 0, 0), (0, 0, 1, 0), (0, 1, 0, 0)], columns=["frame", "view", "detection", "group"])
    with pytest.raises(ValueError, match="two detections of one camera"):
        release_unpaired_views(table, [view0, view1], stereo_candidates(view0, view1, AssociationParams()), 15)
    with pytest.raises(ValueError, match="needs one_detection_per_view"):
        AssociationParams(one_detection_per_view=False)
    AssociationParams(one_detection_per_view=False, release_unpaired_views=False)
