"""Each track's side decided again from its final 3D hands."""

from __future__ import annotations

import numpy as np
import pandas as pd

from hands3d.reconstruction.params import ReconstructionParams, SideParams
from hands3d.reconstruction.pipeline import reconstruct_session
from hands3d.reconstruction.sides import decide_sides

from fixtures import hand_pose, landmarks_from_hands, udiva_like_rig

CAMERAS = udiva_like_rig()


def test_strong_3d_evidence_relabels_a_track_and_weak_evidence_does_not():
    frames = np.arange(50)
    sides = decide_sides([(0, 0, "Left", 12.0, frames), (1, 1, "Right", -2.0, frames)], 3.0, 0.1)
    assert sides == {0: "Right", 1: "Right"}


def test_one_person_keeps_one_left_and_one_right_hand():
    both = np.arange(50)
    # person 0: two tracks at the same time, both voting Right; the weaker one is the left hand
    sides = decide_sides([(0, 0, "Right", 20.0, both), (1, 0, "Right", 5.0, both)], 3.0, 0.1)
    assert sides == {0: "Right", 1: "Left"}
    # one after the other they may both be right hands (one hand, two tracks)
    sides = decide_sides([(0, 0, "Right", 20.0, both), (1, 0, "Right", 5.0, both + 50)], 3.0, 0.1)
    assert sides == {0: "Right", 1: "Right"}
    # no body (person -1): no such check
    sides = decide_sides([(0, -1, "Right", 20.0, both), (1, -1, "Left", 5.0, both)], 3.0, 0.1)
    assert sides == {0: "Right", 1: "Right"}


def _right_hand_seen_by_both(n: int = 40) -> tuple[dict[str, pd.DataFrame], pd.DataFrame]:
    s = np.linspace(0.0, 1.0, n)
    hands = [hand_pose("Right", np.array([-80.0 + 60 * t, 30.0, 1300.0]), np.array([1.0, 0.1, -0.5]),
                       curl=0.4 + 0.2 * np.sin(6 * t)) for t in s]
    landmarks = {c.name: landmarks_from_hands({f: [h] for f, h in enumerate(hands)}, c, noise_px=1.0, seed=k)
                 for k, c in enumerate(CAMERAS)}
    tracks = pd.DataFrame([(f, c.name, 0, 0, 0, "Left") for f in range(n) for c in CAMERAS],
                          columns=["frame", "camera", "detection", "hand_id", "person", "side"])
    return landmarks, tracks


def test_a_right_hand_tracked_as_left_comes_out_right_and_stays_left_with_the_step_off():
    landmarks, tracks = _right_hand_seen_by_both()
    on = reconstruct_session(landmarks, tracks, CAMERAS, ReconstructionParams()).hands3d
    assert set(on["side"]) == {"Right"}
    off = reconstruct_session(landmarks, tracks, CAMERAS, ReconstructionParams(sides=SideParams(enabled=False)))
    assert set(off.hands3d["side"]) == {"Left"}
    np.testing.assert_array_equal(on[["X", "Y", "Z"]].to_numpy(), off.hands3d[["X", "Y", "Z"]].to_numpy())
