"""Two views that do not pair are two hands (hands3d.association.unpaired_views): of a hand-frame holding a detection
of each stereo camera that do not reproject consistently together, the view farther from the hand's 3D is left
free; a hand without a consistent stereo frame keeps both."""

from __future__ import annotations

import numpy as np
import pandas as pd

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
    kept = release_unpaired_views(table, [view0, view1], cand)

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
    kept = release_unpaired_views(table, [view0, view1], stereo_candidates(view0, view1, AssociationParams()))
    assert kept.equals(table)
