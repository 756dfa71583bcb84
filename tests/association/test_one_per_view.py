"""A camera sees a hand once (hands3d.association.one_per_view): of two detections of one camera that one hand holds
in one frame, the one continuing the hand's own detections of that camera stays."""

from __future__ import annotations

import numpy as np

from hands3d.association.one_per_view import one_detection_per_view
from hands3d.association.views import ViewDetections

from fixtures import CAMERAS

HAND = np.stack([np.linspace(0.0, 60.0, 21), np.linspace(0.0, 30.0, 21)], axis=-1)  # (21, 2) px


def _view(camera: int, detections: list[tuple[int, int, tuple[float, float]]]) -> ViewDetections:
    """A camera's detections (frame, detection, offset (px) of HAND), sorted by frame then detection."""
    detections = sorted(detections)
    pixels = np.stack([HAND + np.array(offset) for _, _, offset in detections])
    n = len(detections)
    return ViewDetections(CAMERAS[camera], np.array([f for f, _, _ in detections]),
                          np.array([d for _, d, _ in detections]), pixels, pixels / 1000.0, np.ones(n),
                          np.zeros(n, dtype=np.int8))


def test_of_two_detections_of_a_camera_the_one_continuing_the_hand_stays_and_the_other_is_left_free():
    # camera 0: hand 0 at x = 100 in frames 4 and 6 (102 in 6); in frame 5 a detection 45 px off (0) and its own (1);
    # hand 1 elsewhere (x = 600), holding in frame 8 two detections (2 at x = 600, 3 at x = 640)
    view0 = _view(0, [(4, 0, (100, 200)), (5, 0, (145, 200)), (5, 1, (101, 201)), (6, 0, (102, 200)),
                      (5, 2, (600, 200)), (8, 2, (600, 200)), (8, 3, (640, 200))])
    view1 = _view(1, [(5, 0, (300, 200)), (5, 1, (320, 200))])
    records = [(4, 0, 0, 0), (5, 0, 0, 0), (6, 0, 0, 0), (5, 1, 0, 0),  # the first part of hand 0
               (5, 0, 1, 0), (5, 1, 1, 0),  # a part joined to it, overlapping in frame 5 in both cameras
               (5, 0, 2, 1), (8, 0, 3, 1), (8, 0, 2, 1),  # hand 1
               (5, 0, 1, 1)]  # a detection hand 0 already holds
    kept = one_detection_per_view(records, [view0, view1])
    assert list(kept.columns) == ["frame", "view", "detection", "group"]
    assert not kept.duplicated(["frame", "view", "group"]).any()
    assert not kept.duplicated(["frame", "view", "detection"]).any()
    held = set(map(tuple, kept.to_numpy().tolist()))
    # camera 0, frame 5: detection 1 continues hand 0 (1.4 px from the mean of frames 4 and 6), detection 0 is 44 px off
    assert (5, 0, 1, 0) in held and (5, 0, 0, 0) not in held
    # camera 1 has no other frame of hand 0: the first one stays
    assert (5, 1, 0, 0) in held and (5, 1, 1, 0) not in held
    # hand 1, frame 8: its nearest own detection of camera 0, 3 frames before, lies at x = 600
    assert (5, 0, 2, 1) in held and (8, 0, 2, 1) in held and (8, 0, 3, 1) not in held
    assert (5, 0, 1, 1) not in held  # a detection is on one hand, the first record's
    assert len(kept) == 6


def test_records_without_such_frames_are_kept_as_they_are():
    view0 = _view(0, [(4, 0, (100, 200)), (5, 0, (101, 200))])
    records = [(4, 0, 0, 0), (5, 0, 0, 0), (5, 0, 0, 1)]
    kept = one_detection_per_view(records, [view0, _view(1, [(4, 0, (0, 0))])])
    assert kept.to_numpy().tolist() == [[4, 0, 0, 0], [5, 0, 0, 0]]

