"""The evaluation's two matchings gate before they assign: a pair beyond the threshold is impossible, not merely
expensive. With its cost in the Hungarian sum, a hand (or detection) that matches nothing can take the truth of
another and leave the better candidate unmatched (on development seed 9, frame 112: the detection 17.9 px from
person 1's right hand was given to a hand 255 px away and rejected, the one 28 px away kept)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from hands3d.evaluation.metrics import match_hands
from hands3d.evaluation.oracle import associate_oracle
from hands3d.geometry.projection import project
from hands3d.handframes import stack_points

from fixtures import CAMERAS, hand_points, render_detections


def _table(hands: dict[tuple, np.ndarray], keys: list[str]) -> pd.DataFrame:
    rows = [(*key, lm, *p) for key, points in hands.items() for lm, p in enumerate(points)]
    return pd.DataFrame(rows, columns=keys + ["landmark", "X", "Y", "Z"])


def test_a_3d_hand_is_matched_to_its_truth_even_when_a_worse_one_could_take_it():
    a = hand_points(np.array([0.0, 0.0, 1400.0]))
    b = a + np.array([1000.0, 0.0, 0.0])
    truth = stack_points(_table({(0, 0, "Left"): a, (0, 1, "Right"): b}, ["frame", "person", "side"]),
                         ["frame", "person", "side"])
    good = a + np.array([30.0, 0.0, 0.0])  # 30 mm from A, towards B
    worse = a - np.array([90.0, 0.0, 0.0])  # 90 mm from A, away from B
    rec = stack_points(_table({(0, 7): good, (0, 8): worse}, ["frame", "hand_id"]), ["frame", "hand_id"])
    m = match_hands(rec, truth, threshold=100.0)
    # without the gate the sum prefers good -> B (970, rejected) + worse -> A (90): 1060 < 30 + 1090
    assert len(m) == 1
    matched = m.iloc[0]
    assert rec.keys["hand_id"].iat[int(matched["rec"])] == 7
    assert truth.keys["side"].iat[int(matched["gt"])] == "Left"
    assert abs(matched["error"] - 30.0) < 1e-9


def test_perfect_association_gives_a_hand_its_nearest_detection_when_another_hand_has_none():
    wrist = np.array([0.0, 0.0, 1400.0])
    hands = {"0/Left": hand_points(wrist)[None], "0/Right": hand_points(wrist + np.array([300.0, 0.0, 0.0]))[None]}
    drop = {("0/Right", 0): np.array([True])}  # camera 1 misses person 0's right hand
    landmarks, _ = render_detections(hands, noise_px=0.0, drop=drop)
    table = landmarks[CAMERAS[0].name]
    near, far = table.copy(), table.copy()
    towards = np.sign(project(hands["0/Right"][0], CAMERAS[0])[:, 0].mean() - table["x"].mean())
    assert towards != 0
    near["x"] += 10.0 * towards  # 10 px off, towards where the missed hand is ...
    far["x"] -= 30.0 * towards  # ... and a duplicate 30 px off the other way
    far["detection"] = 1
    landmarks[CAMERAS[0].name] = pd.concat([near, far], ignore_index=True)
    gt = _table({(0, 0, "Left"): hands["0/Left"][0], (0, 0, "Right"): hands["0/Right"][0]},
                ["frame", "person", "side"])
    oracle = associate_oracle(landmarks, CAMERAS, gt)
    mine = oracle[oracle["camera"] == CAMERAS[0].name]
    assert mine[["detection", "side"]].values.tolist() == [[0, "Left"]]
