"""Hand association: hard cases with known answers built from synthetic detections.

A rigid template hand (right hand; the left is its mirror image) with finger curl is moved along smooth
trajectories, projected through a UDIVA-like rig with cv2.projectPoints, perturbed with pixel noise,
dropped detections and wrong MediaPipe labels, and associated; the known hand of every detection is
compared with the result.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from hands3d.analysis.baselines import associate_detection_order
from hands3d.association.associate import AssociationParams, associate
from hands3d.association.tracks import Track, merge_overlapping
from hands3d.evaluation.oracle import associate_oracle
from hands3d.geometry.handedness import chirality

from fixtures import (  # noqa: F401
    CAMERAS,
    HEIGHT,
    WIDTH,
    ghost_scene,
    ground_truth_table,
    hand_pose,
    hand_template,
    look_at,
    project_cv2,
    render_detections,
    scene,
    smooth,
    wobble,
)


# ---------------------------------------------------------------------------------------------- scoring
def score(tracks: pd.DataFrame, truth: pd.DataFrame) -> dict[str, float]:
    """Compare a tracks table with the known hand of every detection."""
    merged = truth.merge(tracks, on=["frame", "camera", "detection"], how="left")
    assigned = merged.dropna(subset=["hand_id"])
    # majority true hand per hand_id
    owner = assigned.groupby("hand_id")["key"].agg(lambda s: s.value_counts().index[0])
    wrong = (assigned["key"] != assigned["hand_id"].map(owner)).sum()
    ids_per_hand = assigned.groupby("key")["hand_id"].nunique()
    person_true = assigned["key"].str[0].astype(int)
    same_person = float((assigned["person"].astype(int) == person_true).mean())
    side_ok = float((assigned["side"] == assigned["key"].str.split("/").str[1]).mean())
    return {"coverage": len(assigned) / len(truth), "wrong": int(wrong), "ids_per_hand": ids_per_hand.to_dict(),
            "person": max(same_person, 1 - same_person), "person_raw": same_person, "side": side_ok,
            "n_ids": int(tracks["hand_id"].nunique())}


def _pairs_consistent(tracks: pd.DataFrame, truth: pd.DataFrame) -> bool:
    """No hand_id has detections of two different true hands in the same frame."""
    merged = truth.merge(tracks, on=["frame", "camera", "detection"])
    return bool((merged.groupby(["frame", "hand_id"])["key"].nunique() <= 1).all())


PARAMS = AssociationParams()


# ------------------------------------------------------------------------------------------------ tests
def test_chirality_sign_of_template_hands():
    for curl in (0.0, 0.3, 0.9):
        for pointing in (np.array([1.0, 0, 0]), np.array([-1.0, 0, 0.3]), np.array([0.2, 0, 1.0])):
            right = hand_pose("Right", np.array([0.0, 50, 1300]), pointing, curl)
            left = hand_pose("Left", np.array([0.0, 50, 1300]), pointing, curl)
            assert chirality(right) > 0
            assert chirality(left) < 0


def test_params_from_dict_rejects_unknown_keys():
    assert AssociationParams.from_dict({}) == AssociationParams()
    assert AssociationParams.from_dict({"max_gap_frames": 7}).max_gap_frames == 7
    with pytest.raises(ValueError, match="bogus_gate"):
        AssociationParams.from_dict({"bogus_gate": 1.0, "max_gap_frames": 3})
    with pytest.raises(ValueError, match="mono_gate_px"):
        AssociationParams.from_dict({"mono_gate_px": -1})
    with pytest.raises(ValueError, match="min_landmarks"):
        AssociationParams.from_dict({"min_landmarks": 30})


def test_empty_input_gives_empty_typed_table():
    empty = pd.DataFrame({c: pd.Series(dtype=d) for c, d in {
        "frame": "int32", "detection": "int8", "landmark": "int8", "x": "float64", "y": "float64", "z": "float64",
        "wx": "float64", "wy": "float64", "wz": "float64", "handedness": "object",
        "handedness_score": "float64"}.items()})
    out = associate({"FC1": empty, "FC2": empty}, CAMERAS, PARAMS)
    assert list(out.columns) == ["frame", "camera", "detection", "hand_id", "person", "side"]
    assert len(out) == 0
    assert [str(t) for t in out.dtypes] == ["int32", "object", "int8", "int32", "int8", "object"]


def test_four_hands_ids_person_side_and_dtypes():
    hands = scene(60, seed=1)
    landmarks, truth = render_detections(hands, seed=1, labels="random")
    tracks = associate(landmarks, CAMERAS, PARAMS)
    assert [str(t) for t in tracks.dtypes] == ["int32", "object", "int8", "int32", "int8", "object"]
    assert tracks.equals(tracks.sort_values(["frame", "camera", "detection"]).reset_index(drop=True))
    s = score(tracks, truth)
    assert s["coverage"] > 0.97
    assert s["wrong"] == 0
    assert all(v == 1 for v in s["ids_per_hand"].values())
    assert s["n_ids"] == 4
    assert sorted(tracks["hand_id"].unique()) == [0, 1, 2, 3]
    assert s["person"] == 1.0 and s["side"] == 1.0
    # person 0 is the person whose hands are nearer camera 1 (here person "0": z of its hands is the same,
    # so check the documented rule directly)
    merged = truth.merge(tracks, on=["frame", "camera", "detection"])
    near = {key: np.linalg.norm(np.median(hands[key][:, 0], axis=0)) for key in hands}
    per_person = {p: np.median([near[k] for k in hands if k[0] == p]) for p in "01"}
    nearer = min(per_person, key=per_person.get)
    assert (merged[merged["key"].str[0] == nearer]["person"] == 0).all()


def test_two_hands_crossing_keep_their_ids():
    n = 60
    # person 0's right hand and person 1's right hand swap places along z, crossing at frame 30
    a = smooth(n, np.array([-120.0, 40.0, 1150.0]), np.array([-120.0, 60.0, 1450.0]))
    b = smooth(n, np.array([120.0, 60.0, 1450.0]), np.array([120.0, 40.0, 1150.0]))
    hands = scene(n, seed=2, paths={"0/Right": a, "1/Right": b})
    landmarks, truth = render_detections(hands, seed=2)
    tracks = associate(landmarks, CAMERAS, PARAMS)
    s = score(tracks, truth)
    assert s["wrong"] == 0
    assert s["ids_per_hand"]["0/Right"] == 1 and s["ids_per_hand"]["1/Right"] == 1
    assert s["person"] == 1.0 and s["side"] == 1.0


def test_handover_two_hands_meet_and_part():
    n = 70
    # person 0's right hand reaches across to person 1's left hand, they meet (10 cm apart) and part
    meet = np.array([60.0, 50.0, 1300.0])
    a = np.concatenate([smooth(35, np.array([-280.0, 50, 1450]), meet - (50, 0, 0)),
                        smooth(35, meet - (50, 0, 0), np.array([-280.0, 50, 1450]))])
    b = np.concatenate([smooth(35, np.array([280.0, 50, 1450]), meet + (50, 0, 0)),
                        smooth(35, meet + (50, 0, 0), np.array([280.0, 50, 1450]))])
    hands = scene(n, seed=3, paths={"0/Right": a, "1/Left": b})
    landmarks, truth = render_detections(hands, seed=3, drop_rate=0.1)
    tracks = associate(landmarks, CAMERAS, PARAMS)
    s = score(tracks, truth)
    assert s["wrong"] == 0
    assert s["ids_per_hand"]["0/Right"] == 1 and s["ids_per_hand"]["1/Left"] == 1
    assert s["person"] == 1.0 and s["side"] == 1.0


def test_hand_in_one_view_only_keeps_id_and_rows():
    n = 70
    hands = scene(n, seed=4)
    hidden = np.zeros(n, dtype=bool)
    hidden[25:45] = True  # camera 2 misses person 1's right hand for 20 frames
    landmarks, truth = render_detections(hands, seed=4, drop={("1/Right", 1): hidden})
    tracks = associate(landmarks, CAMERAS, PARAMS)
    s = score(tracks, truth)
    assert s["wrong"] == 0
    assert s["ids_per_hand"]["1/Right"] == 1
    mono = truth[(truth["key"] == "1/Right") & truth["frame"].between(25, 44)]
    kept = mono.merge(tracks, on=["frame", "camera", "detection"])
    assert len(kept) == len(mono) == 20  # the one-view detections are in the table, same hand_id
    assert kept["hand_id"].nunique() == 1
    assert _pairs_consistent(tracks, truth)


def test_lone_detection_is_not_paired_with_another_hand():
    n = 40
    hands = scene(n, seed=5)
    # from frame 20 on, camera 1 sees only 0/Left and camera 2 sees only 1/Right (of these two hands)
    late = np.arange(n) >= 20
    drop = {("0/Left", 1): late, ("1/Right", 0): late}
    landmarks, truth = render_detections(hands, seed=5, drop=drop)
    tracks = associate(landmarks, CAMERAS, PARAMS)
    assert _pairs_consistent(tracks, truth)
    s = score(tracks, truth)
    assert s["wrong"] == 0


def test_lone_detections_at_session_start_are_not_paired():
    n = 30
    hands = {k: v for k, v in scene(n, seed=6).items() if k in ("0/Left", "1/Right")}
    drop = {("0/Left", 1): np.ones(n, bool), ("1/Right", 0): np.ones(n, bool)}
    landmarks, truth = render_detections(hands, seed=6, drop=drop)
    assert len(associate(landmarks, CAMERAS, replace(PARAMS, one_view_tracks=False))) == 0
    tracks = associate(landmarks, CAMERAS, PARAMS)
    # each camera's lone hand is a hand of its own, seen by that camera only: never paired with the other
    assert tracks.groupby("hand_id")["camera"].nunique().max() == 1
    s = score(tracks, truth)
    assert s["wrong"] == 0 and set(s["ids_per_hand"].values()) == {1}


def test_same_side_hands_of_both_persons_close_together():
    n = 60
    # both right hands come within ~9 cm of each other in the middle of the table and stay a while
    a = np.concatenate([smooth(25, np.array([-280.0, 50, 1450]), np.array([-45.0, 50, 1310])),
                        np.repeat([[-45.0, 50, 1310]], 10, axis=0),
                        smooth(25, np.array([-45.0, 50, 1310]), np.array([-280.0, 50, 1450]))])
    b = np.concatenate([smooth(25, np.array([280.0, 50, 1150]), np.array([45.0, 50, 1290])),
                        np.repeat([[45.0, 50, 1290]], 10, axis=0),
                        smooth(25, np.array([45.0, 50, 1290]), np.array([280.0, 50, 1150]))])
    hands = scene(n, seed=7, paths={"0/Right": a, "1/Right": b})
    landmarks, truth = render_detections(hands, seed=7)
    tracks = associate(landmarks, CAMERAS, PARAMS)
    s = score(tracks, truth)
    assert s["wrong"] == 0
    assert s["ids_per_hand"]["0/Right"] == 1 and s["ids_per_hand"]["1/Right"] == 1
    assert s["person"] == 1.0 and s["side"] == 1.0


def test_swapped_handedness_labels_still_give_true_side():
    hands = scene(50, seed=8)
    landmarks, truth = render_detections(hands, seed=8, labels="swapped")
    tracks = associate(landmarks, CAMERAS, PARAMS)
    s = score(tracks, truth)
    assert s["wrong"] == 0
    assert s["side"] == 1.0


def test_short_gap_in_both_views_keeps_id():
    n = 60
    hands = scene(n, seed=9)
    gap = np.zeros(n, dtype=bool)
    gap[20:28] = True
    landmarks, truth = render_detections(hands, seed=9, drop={("0/Right", 0): gap, ("0/Right", 1): gap})
    tracks = associate(landmarks, CAMERAS, PARAMS)
    s = score(tracks, truth)
    assert s["wrong"] == 0
    assert s["ids_per_hand"]["0/Right"] == 1


def test_long_gap_in_both_views_is_stitched():
    n = 80
    hands = scene(n, seed=17)
    gap = np.zeros(n, dtype=bool)
    gap[25:55] = True  # 30 frames unseen, twice max_gap_frames: the track ends and a new one is stitched on
    landmarks, truth = render_detections(hands, seed=17, drop={("1/Left", 0): gap, ("1/Left", 1): gap})
    tracks = associate(landmarks, CAMERAS, PARAMS)
    s = score(tracks, truth)
    assert s["wrong"] == 0
    assert s["ids_per_hand"]["1/Left"] == 1
    no_stitch = associate(landmarks, CAMERAS, AssociationParams(stitch_max_gap_frames=0, same_hand_max_overlap=None))
    assert score(no_stitch, truth)["ids_per_hand"]["1/Left"] == 2
    # without the stitch, the two tracks are still one hand by their person and side
    joined = associate(landmarks, CAMERAS, AssociationParams(stitch_max_gap_frames=0))
    assert score(joined, truth)["ids_per_hand"]["1/Left"] == 1 and score(joined, truth)["wrong"] == 0


def test_detection_order_baseline_and_oracle():
    hands = scene(30, seed=10)
    landmarks, truth = render_detections(hands, seed=10)
    naive = associate_detection_order(landmarks, CAMERAS)
    assert [str(t) for t in naive.dtypes] == ["int32", "object", "int8", "int32", "int8", "object"]
    assert (naive.groupby(["frame", "hand_id"]).size() == 2).all()
    oracle = associate_oracle(landmarks, CAMERAS, ground_truth_table(hands))
    merged = truth.merge(oracle, on=["frame", "camera", "detection"])
    assert len(merged) == len(truth)
    expected = merged["key"].str[0].astype(int) * 2 + (merged["key"].str.split("/").str[1] == "Right")
    assert (merged["hand_id"] == expected).all()


def test_ghost_pair_consistent_with_both_views_is_rejected_by_the_tracks():
    # Hands A and B are placed so that A in camera 1 and B in camera 2 triangulate exactly to one plausible
    # hand G (A = G pushed along camera 1's rays, B = G pulled along camera 2's rays). While both cameras
    # see both hands the tracks are established; then camera 1 loses B and camera 2 loses A: the geometric
    # "ghost" pair (A in camera 1, B in camera 2) must not be formed.
    hands, drop = ghost_scene()
    landmarks, truth = render_detections(hands, seed=11, drop=drop, noise_px=2.0)
    # the ghost really is geometrically consistent: pairing without tracks would accept it
    lone = {k: v[20:] for k, v in hands.items()}
    lone_landmarks, _ = render_detections(lone, seed=12, drop={k: v[20:] for k, v in drop.items()}, noise_px=2.0)
    assert len(associate(lone_landmarks, CAMERAS, PARAMS)) > 0
    tracks = associate(landmarks, CAMERAS, PARAMS)
    assert _pairs_consistent(tracks, truth)
    s = score(tracks, truth)
    assert s["wrong"] == 0


def test_one_camera_without_detections_gives_empty_table():
    landmarks, _ = render_detections(scene(10, seed=13), seed=13)
    landmarks["FC2"] = landmarks["FC2"].iloc[:0]
    out = associate(landmarks, CAMERAS, PARAMS)
    assert len(out) == 0 and list(out.columns) == ["frame", "camera", "detection", "hand_id", "person", "side"]


def test_missing_camera_table_is_named():
    landmarks, _ = render_detections(scene(5, seed=14), seed=14)
    del landmarks["FC2"]
    with pytest.raises(ValueError, match="FC2"):
        associate(landmarks, CAMERAS, PARAMS)


def test_third_camera_joins_the_stereo_hands():
    cam3 = look_at("FC3", np.array([1300.0, -300.0, 1300.0]), np.array([0.0, 50.0, 1300.0]))
    cameras = CAMERAS + [cam3]
    hands = scene(40, seed=15)
    landmarks, truth = render_detections(hands, seed=15, cameras=cameras)
    assert (truth["camera"] == "FC3").sum() > 100
    tracks = associate(landmarks, cameras, PARAMS)
    s = score(tracks, truth)
    assert s["wrong"] == 0 and s["coverage"] > 0.95
    assert (tracks["camera"] == "FC3").sum() >= 0.95 * (truth["camera"] == "FC3").sum()


def _track_from(index: int, joints: np.ndarray, stereo: range, mono: range, mono_view: int,
                pixels: list[list[np.ndarray]]) -> Track:
    """A Track holding `joints` (F, 21, 3) as triangulated in `stereo` frames and seen by one view in `mono`."""
    first = min(list(stereo) + list(mono))
    track = Track(index=index, joints=joints[first], velocity=np.zeros(3), first_frame=first,
                  last_frame=max(list(stereo) + list(mono)))
    for f in sorted(set(stereo) | set(mono)):
        views = (0, 1) if f in stereo else (mono_view,)
        for c in views:
            pixels[c].append(project_cv2(joints[f], CAMERAS[c]))
            track.observations.append((f, c, len(pixels[c]) - 1))
        if f in stereo:
            track.stereo_frames.append(f)
            track.stereo_joints.append(joints[f])
            track.stereo_votes.append(1.0)
    return track


def test_overlapping_tracks_of_one_hand_merge_but_two_hands_do_not():
    hands = scene(40, seed=16)
    # one hand: track a triangulated in 0-14, then seen by camera 1 only in 15-29 (every other frame);
    # track b started by pairs of the same hand in the other frames from 16 on
    pixels: list[list[np.ndarray]] = [[], []]
    a = _track_from(0, hands["0/Right"], range(0, 15), range(15, 30, 2), 0, pixels)
    b = _track_from(1, hands["0/Right"], range(16, 40, 2), range(0), 0, pixels)
    # another hand, interleaved in the same way with a
    c = _track_from(2, hands["1/Left"], range(16, 40, 2), range(0), 0, pixels)
    arrays = [np.array(p) for p in pixels]
    kw = dict(max_gap_frames=15, gate_px=60.0, growth_px=8.0, min_side_evidence=3.0, min_agreement=0.6)
    merged = merge_overlapping([a, b], CAMERAS, arrays, [15.0, 12.0], **kw)
    assert len(merged) == 1 and merged[0].n_stereo == 15 + 12
    assert merged[0].stereo_frames == sorted(merged[0].stereo_frames)
    a2 = _track_from(0, hands["0/Right"], range(0, 15), range(15, 30, 2), 0, pixels)
    arrays = [np.array(p) for p in pixels]
    assert len(merge_overlapping([a2, c], CAMERAS, arrays, [15.0, 12.0], **kw)) == 2


@pytest.mark.parametrize("labels", ["true", "swapped"])
def test_a_hand_one_camera_never_sees_has_one_track_with_its_person_and_side(labels):
    n = 60
    hands = scene(n, seed=8)
    hidden = ("1/Right", 1)  # camera 2 never sees person 1's right hand
    landmarks, truth = render_detections(hands, seed=8, drop={hidden: np.ones(n, bool)}, labels=labels, world=True)
    tracks = associate(landmarks, CAMERAS, PARAMS)
    s = score(tracks, truth)
    assert s["wrong"] == 0
    assert set(s["ids_per_hand"].values()) == {1}  # every hand one track, the hidden one too
    mine = truth[truth["key"] == "1/Right"].merge(tracks, on=["frame", "camera", "detection"])
    assert len(mine) >= 0.9 * (truth["key"] == "1/Right").sum()
    assert set(mine["camera"]) == {CAMERAS[0].name}
    partner = truth[truth["key"] == "1/Left"].merge(tracks, on=["frame", "camera", "detection"])
    assert mine["person"].nunique() == 1 and mine["person"].iloc[0] == partner["person"].iloc[0]
    # the person's other hand is confidently Left, so this one is Right, whatever MediaPipe's labels say
    assert set(mine["side"]) == {"Right"}
    assert len(associate(landmarks, CAMERAS, replace(PARAMS, one_view_tracks=False))
               .merge(truth[truth["key"] == "1/Right"], on=["frame", "camera", "detection"])) == 0
