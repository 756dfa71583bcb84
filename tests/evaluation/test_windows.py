"""Metrics restricted to some hands over a window: the whole session gives evaluate's values; a window counts only
its hands' hand-frames."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from hands3d.evaluation.metrics import evaluate
from hands3d.evaluation.windows import score_session, window_metrics
from hands3d.io.tables import conform

from fixtures import hand_points

FRAMES = np.arange(10)
WRISTS = {(0, "Right"): [-150.0, -50.0, 1300.0], (1, "Left"): [150.0, 50.0, 1300.0]}


def long_table(points: np.ndarray, frames: np.ndarray, **columns) -> pd.DataFrame:
    n = len(frames)
    return pd.DataFrame({"frame": np.repeat(frames, 21), "landmark": np.tile(np.arange(21), n),
                         "X": points[..., 0].ravel(), "Y": points[..., 1].ravel(), "Z": points[..., 2].ravel(),
                         **columns})


def truth_points(key) -> np.ndarray:
    return np.stack([hand_points(np.add(WRISTS[key], [3.0 * f, 0, 0])) for f in FRAMES])


def session():
    """Two true hands over 10 frames. hand_id 0 follows (0, Right) on frames 0-5, then (1, Left) on 6-9 (a switch);
    hand_id 1 follows (1, Left) on 0-3 (mono on 2-3, 8 mm off), nothing on 4-5; hand_id 2 follows (0, Right) on 6-9;
    hand_id 9 is a ghost on frame 3."""
    truth = pd.concat([long_table(truth_points(k), FRAMES, person=k[0], side=k[1]) for k in WRISTS],
                      ignore_index=True)
    right, left = truth_points((0, "Right")), truth_points((1, "Left"))
    offset = np.array([2.0, 0.0, 0.0])
    parts = [
        long_table(right[:6] + offset, FRAMES[:6], hand_id=0, person=0, side="Right", method="stereo"),
        long_table(left[6:] + offset, FRAMES[6:], hand_id=0, person=0, side="Right", method="stereo"),
        long_table(left[:2] + offset, FRAMES[:2], hand_id=1, person=1, side="Left", method="stereo"),
        long_table(left[2:4] + 4 * offset, FRAMES[2:4], hand_id=1, person=1, side="Left", method="mono"),
        long_table(right[6:] + offset, FRAMES[6:], hand_id=2, person=0, side="Right", method="stereo"),
        long_table(right[3:4] + 900.0, FRAMES[3:4], hand_id=9, person=1, side="Right", method="stereo"),
    ]
    hands = conform(pd.concat(parts, ignore_index=True).assign(n_views=2, reprojection_error_px=1.0), "hands3d")
    return hands, conform(truth, "ground_truth")


def test_the_whole_session_gives_evaluates_values(rig):
    hands, truth = session()
    expected = evaluate(hands, truth, rig)
    whole = window_metrics(score_session(hands, truth, rig), WRISTS, 0, 9)
    for key in ("recall", "recall_any_view", "ghost_rate", "id_switches", "ids_per_gt_hand", "person_accuracy",
                "side_accuracy", "mpjpe_stereo_mm", "mpjpe_mono_mm"):
        assert whole[key] == pytest.approx(expected[key]), key
    assert whole["id_switches"] == 1 and whole["ghost_rate"] == pytest.approx(1 / 19)


def test_a_window_counts_its_hands_hand_frames_only(rig):
    hands, truth = session()
    scored = score_session(hands, truth, rig)
    left = window_metrics(scored, [(1, "Left")], 0, 5)
    assert left["ground_truth_hand_frames"] == 6
    assert left["recall"] == pytest.approx(4 / 6)  # frames 0-3 of (1, Left)
    assert left["mpjpe_mono_mm"] == pytest.approx(8.0) and left["mpjpe_stereo_mm"] == pytest.approx(2.0)
    assert left["ghost_rate"] == pytest.approx(1 / 11)  # frames 0-5: 6 + 4 + 1 reconstructed hand-frames
    assert left["id_switches"] == 0  # hand_id 0 reaches (1, Left) only at frame 6
    assert left["side_accuracy"] == 1.0
    late = window_metrics(scored, [(1, "Left")], 6, 9)
    assert late["id_switches"] == 1 and late["ids_per_gt_hand"] == 1.0
    assert late["side_accuracy"] == 0.0 and late["person_accuracy"] == 0.0  # hand_id 0 says person 0, Right
    assert np.isnan(window_metrics(scored, [(1, "Right")], 0, 9)["recall"])  # no such true hand
