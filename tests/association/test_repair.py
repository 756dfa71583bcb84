"""Cross-view repair (hands3d.association.repair): per-view tracks that diverged after a near miss in one view are
put back together by the geometry; a geometric "ghost" of two one-view hands is not formed."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd

from hands3d.association.associate import AssociationParams, associate
from hands3d.association.pairing import stereo_candidates, world_agreement
from hands3d.association.repair import clear_pairs, repair_groups, repair_labels
from hands3d.association.tracks import Track
from hands3d.association.views import load_views

from fixtures import CAMERAS, detection_keys, ghost_scene, hand_pose, render_detections, scene, smooth, wobble

PARAMS = AssociationParams()
KEYS = ("0/Right", "1/Left")


def _handover(seed: int = 5, n: int = 90) -> tuple[dict[str, pd.DataFrame], pd.DataFrame]:
    """Person 0's right hand reaches towards person 1's left hand, stays near it and goes back."""
    reach = np.concatenate([smooth(30, np.array([-280.0, 50, 1450]), np.array([20.0, 50, 1330])),
                            smooth(20, np.array([20.0, 50, 1330]), np.array([40.0, 60, 1320])),
                            smooth(n - 50, np.array([40.0, 60, 1320]), np.array([-280.0, 50, 1450]))])
    hands = scene(n, seed=seed, paths={"0/Right": reach})
    return render_detections({k: hands[k] for k in KEYS}, seed=seed)


def _diverged(cases):
    """The handover's views, candidates, true labels and labels changed by `cases(labels, late)` in camera 2
    from frame 50 on (a copy)."""
    views, cand, labels = _truth_labels(*_handover())
    diverged = [lab.copy() for lab in labels]
    cases(diverged[1], labels[1], views[1].frame >= 50)
    return views, cand, labels, diverged


def _truth_labels(landmarks, truth, keys=KEYS):
    """Views, candidates and the true label (index in `keys`) of every detection row."""
    views = load_views(landmarks, CAMERAS, 0.0)
    cand = stereo_candidates(views[0], views[1], PARAMS)
    labels = [np.array([list(keys).index(k) for k in found], dtype=np.int64) for found in detection_keys(truth, views)]
    return views, cand, labels


def test_clear_pairs_are_each_detections_unique_best():
    landmarks, truth = _handover()
    views, cand, labels = _truth_labels(landmarks, truth)
    clear = clear_pairs(cand, len(views[0]), len(views[1]), PARAMS.repair_gate_px, PARAMS.repair_margin_px)
    same = labels[0][cand.row_a] == labels[1][cand.row_b]
    assert clear.sum() > 0.9 * len(views[0])  # nearly every frame's true pairs are clear ...
    assert not (clear & ~same).any()  # ... and no pair of two different hands is
    for v, rows in ((0, cand.row_a), (1, cand.row_b)):
        assert np.bincount(rows[clear], minlength=len(views[v])).max() == 1


def _swap(diverged, truth, late):
    diverged[late] = 1 - truth[late]  # camera 2's detections sit on the other hand's track


def test_views_swapped_in_one_camera_after_a_near_miss_are_repaired():
    views, cand, labels, diverged = _diverged(_swap)
    repair = repair_labels(diverged, views, cand, PARAMS)
    assert sorted((a, b) for a, b, *_ in repair.runs) == [(0, 1), (1, 0)]
    assert all(start == 50 for _, _, start, _, _ in repair.runs)
    for v in (0, 1):
        np.testing.assert_array_equal(diverged[v], labels[v])


def test_a_reaching_hand_taken_by_the_partners_track_in_one_view_gets_both_views_back():
    def taken(diverged, truth, late):
        # camera 2's view of the reaching hand (0) continues on the partner's track (1); the partner's own view
        # there is left without a track
        diverged[late & (truth == 0)] = 1
        diverged[late & (truth == 1)] = -1

    views, cand, labels, diverged = _diverged(taken)
    repair_labels(diverged, views, cand, PARAMS)
    for v in (0, 1):
        np.testing.assert_array_equal(diverged[v], labels[v])


def test_repaired_hands_are_rebuilt_with_their_stereo_frames():
    views, cand, labels, diverged = _diverged(_swap)
    groups = []
    for g in (0, 1):
        track = Track(index=g, joints=np.zeros((21, 3)), velocity=np.zeros(3), first_frame=0, last_frame=89)
        track.observations = sorted((int(views[v].frame[r]), v, int(r)) for v in (0, 1)
                                    for r in np.flatnonzero(diverged[v] == g))
        groups.append([track])
    used = [np.ones(len(v), dtype=bool) for v in views]
    repaired = repair_groups(groups, views, cand, used, PARAMS)
    assert len(repaired) == 2
    for g, group in enumerate(repaired):
        (track,) = group
        both = np.intersect1d(views[0].frame[labels[0] == g], views[1].frame[labels[1] == g])
        assert track.stereo_frames == both.tolist()
        for frame, v, row in track.observations:
            assert labels[v][row] == g and views[v].frame[row] == frame
        assert len(track.stereo_joints) == len(track.stereo_votes) == both.size
    assert all(u.all() for u in used)


def test_ghost_of_two_one_view_hands_is_not_formed():
    # A (camera 1 only, from frame 20) and B (camera 2 only) triangulate exactly to one plausible hand; each
    # track is consistent on its own, so the clear pair they form is not taken for a split
    hands, drop = ghost_scene()
    landmarks, truth = render_detections(hands, seed=11, drop=drop, noise_px=2.0)
    views, cand, labels = _truth_labels(landmarks, truth)
    clear = clear_pairs(cand, len(views[0]), len(views[1]), PARAMS.repair_gate_px, PARAMS.repair_margin_px)
    assert (clear & (labels[0][cand.row_a] != labels[1][cand.row_b])).sum() >= 20  # the ghost is clear
    before = [lab.copy() for lab in labels]
    assert repair_labels(labels, views, cand, PARAMS).runs == []
    for v in (0, 1):
        np.testing.assert_array_equal(labels[v], before[v])


def test_association_with_and_without_repair_agree_where_nothing_diverged():
    landmarks, truth = _handover()
    on = associate(landmarks, CAMERAS, PARAMS)
    off = associate(landmarks, CAMERAS, replace(PARAMS, repair_splits=False))
    pd.testing.assert_frame_equal(on, off)
    merged = truth.merge(on, on=["frame", "camera", "detection"])
    assert (merged.groupby("key")["hand_id"].nunique() == 1).all()


def _ghost_partners(curl_b: float, n: int = 60) -> dict[str, np.ndarray]:
    """Two true hands, and hand A (person 0's right) with B (person 1's left) placed so that A in camera 1 and B in
    camera 2 triangulate into one plausible hand: B is camera 2's view of that hand with its fingers curled to
    `curl_b` (A's: 0.4), so the pair is admissible but reprojects worse than the true hands' pairs."""
    c1, c2 = CAMERAS[0].center, CAMERAS[1].center
    path = np.array([0.0, 50.0, 1300.0]) + wobble(n, 11, amplitude=15.0)
    ghost = {curl: np.array([hand_pose("Right", path[f], np.array([1.0, 0.0, 0.2]), curl) for f in range(n)])
             for curl in (0.4, curl_b)}
    hands = scene(n, seed=4)
    return {"0/Left": hands["0/Left"], "1/Right": hands["1/Right"],
            "0/Right": c1 + 1.12 * (ghost[0.4] - c1), "1/Left": c2 + 0.88 * (ghost[curl_b] - c2)}


def test_two_one_view_hands_paired_into_a_ghost_are_dropped():
    # hand A is seen by camera 1 only and hand B by camera 2 only, for the whole session; B is A's ghost partner
    # (camera 2's view of the hand that A's camera-1 view triangulates to) with its fingers curled further, so
    # the pair is admissible but reprojects worse than the two true hands' pairs
    hands = _ghost_partners(0.6)
    always = np.ones(60, dtype=bool)
    landmarks, truth = render_detections(hands, seed=4, noise_px=2.0,
                                         drop={("0/Right", 1): always, ("1/Left", 0): always})

    def ids(params):
        merged = truth.merge(associate(landmarks, CAMERAS, params), on=["frame", "camera", "detection"])
        return {k: set(merged.loc[merged["key"] == k, "hand_id"]) for k in hands}

    kept = ids(replace(PARAMS, ghost_cost_ratio=2.0))
    assert not kept["0/Right"] & kept["1/Left"]  # A and B never share a hand
    assert len(kept["0/Left"]) == len(kept["1/Right"]) == 1 and not kept["0/Left"] & kept["1/Right"]
    formed = ids(PARAMS)  # the check is off by default
    assert formed["0/Right"] & formed["1/Left"]  # without the check the ghost is a hand
    assert formed["0/Left"] == kept["0/Left"] and formed["1/Right"] == kept["1/Right"]


def _ghost_with_world(n: int = 60):
    """Two true hands seen by both cameras, and A (camera 1 only) with B (camera 2 only) whose views triangulate
    into one plausible hand (ghost_scene, for the whole session); MediaPipe's world landmarks are exact, B's
    those of its own pose: pointing back towards its owner, unlike the hand the pair triangulates to."""
    ghost, _ = ghost_scene(n)
    hands = scene(n, seed=4)
    hands = {"0/Left": hands["0/Left"], "1/Right": hands["1/Right"], **ghost}
    return (hands, *_rendered_with_b_pointing_back(hands))


def _rendered_with_b_pointing_back(hands: dict[str, np.ndarray], b_label: str | None = None):
    """The detections of `hands` (A, person 0's right, by camera 1 only; B, person 1's left, by camera 2 only;
    exact MediaPipe world landmarks), with B's world landmarks those of its own pose, pointing back towards its
    owner (unlike the hand the pair A-B triangulates to), and camera 2's label of B `b_label` if given.
    Returns (landmarks, truth)."""
    from fixtures import mediapipe_world

    always = np.ones(next(iter(hands.values())).shape[0], dtype=bool)
    landmarks, truth = render_detections(hands, seed=4, noise_px=2.0, world=True,
                                         drop={("0/Right", 1): always, ("1/Left", 0): always})
    table = landmarks[CAMERAS[1].name]
    for _, row in truth[(truth["key"] == "1/Left") & (truth["camera"] == CAMERAS[1].name)].iterrows():
        joints = hands["1/Left"][row["frame"]]
        own_pose = hand_pose("Left", joints[0], np.array([-1.0, 0.0, -0.2]), 0.4)  # pointing the other way
        own_pose += joints.mean(axis=0) - own_pose.mean(axis=0)
        at = (table["frame"] == row["frame"]) & (table["detection"] == row["detection"])
        table.loc[at, ["wx", "wy", "wz"]] = mediapipe_world(own_pose, CAMERAS[1])
        if b_label is not None:
            table.loc[at, "handedness"] = b_label
    return landmarks, truth


def test_a_ghost_whose_views_disagree_in_world_landmarks_is_dropped():
    hands, landmarks, truth = _ghost_with_world()
    views, cand, labels = _truth_labels(landmarks, truth, list(hands))
    agreement = world_agreement(views, cand.row_a, cand.row_b)
    same = labels[0][cand.row_a] == labels[1][cand.row_b]
    admissible = np.isfinite(cand.cost)
    assert np.all(agreement[same & admissible] > 0.95)  # exact world landmarks of one hand agree
    keys = list(hands)
    ghost_pair = (labels[0][cand.row_a] == keys.index("0/Right")) & (labels[1][cand.row_b] == keys.index("1/Left"))
    assert ghost_pair[admissible].sum() >= 50 and np.all(agreement[ghost_pair & admissible] < 0.35)  # A-B do not

    def ids(params):
        merged = truth.merge(associate(landmarks, CAMERAS, params), on=["frame", "camera", "detection"])
        return {k: set(merged.loc[merged["key"] == k, "hand_id"]) for k in hands}

    formed = ids(replace(PARAMS, ghost_min_world_agreement=None, ghost_opposed_world_agreement=None))
    assert formed["0/Right"] & formed["1/Left"]  # without the checks the ghost is a hand
    kept = ids(replace(PARAMS, ghost_min_world_agreement=0.35, ghost_opposed_world_agreement=None))
    assert not kept["0/Right"] & kept["1/Left"]  # A and B never share a hand ...
    assert len(kept["0/Right"]) == len(kept["1/Left"]) == 1  # ... each is a one-view hand of its own
    assert formed["0/Left"] == kept["0/Left"] and formed["1/Right"] == kept["1/Right"]  # the true hands stay


def test_a_true_hand_whose_views_disagree_in_world_landmarks_but_not_in_labels_is_kept():
    from fixtures import mediapipe_world

    hands, landmarks, truth = _ghost_with_world()
    table = landmarks[CAMERAS[1].name]
    for _, row in truth[(truth["key"] == "0/Left") & (truth["camera"] == CAMERAS[1].name)].iterrows():
        joints = hands["0/Left"][row["frame"]]  # camera 2's MediaPipe fits it pointing the other way
        turned = hand_pose("Left", joints[0], np.array([-1.0, 0.0, -0.2]), 0.4)
        at = (table["frame"] == row["frame"]) & (table["detection"] == row["detection"])
        table.loc[at, ["wx", "wy", "wz"]] = mediapipe_world(turned + joints.mean(0) - turned.mean(0), CAMERAS[1])
    views, cand, labels = _truth_labels(landmarks, truth, list(hands))
    keys = list(hands)
    own = (labels[0][cand.row_a] == keys.index("0/Left")) & (labels[1][cand.row_b] == keys.index("0/Left"))
    own &= np.isfinite(cand.cost)
    assert own.sum() >= 50 and np.median(world_agreement(views, cand.row_a[own], cand.row_b[own])) < 0.4
    assert not (views[0].label[cand.row_a[own]] * views[1].label[cand.row_b[own]] < 0).any()  # labels agree

    def run(params):
        merged = truth.merge(associate(landmarks, CAMERAS, params), on=["frame", "camera", "detection"])
        return {k: set(merged.loc[merged["key"] == k, "hand_id"]) for k in hands}, merged

    world_only, merged = run(replace(PARAMS, ghost_min_world_agreement=0.4, ghost_min_mixed_labels=None))
    cameras_of_left = merged[merged["key"] == "0/Left"].groupby("hand_id")["camera"].nunique()
    assert len(world_only["0/Left"]) == 2 and (cameras_of_left == 1).all()  # the failure: dropped as a ghost
    both, _ = run(PARAMS)  # the default: world landmarks and labels must both disagree
    assert len(both["0/Left"]) == 1  # the true hand stays one stereo hand ...
    assert not both["0/Right"] & both["1/Left"]  # ... and the ghost (a right and a left hand) is still dropped


def test_a_pair_whose_views_look_like_two_hands_loses_to_the_true_pair():
    """Hand A (person 0's right) is seen by both cameras; hand B (person 1's left) by camera 2 only, placed so that
    A's camera-1 view and B's camera-2 view triangulate exactly into one plausible hand (ghost_scene), and that
    ghost pair reprojects better than A's own pair (camera 2 places A's landmarks with 5 px more noise). Its labels
    differ and B's world landmarks are those of its own pose: with the two-hands penalty, A keeps its own pair."""
    rng = np.random.default_rng(3)
    from fixtures import mediapipe_world

    n = 60
    ghost, _ = ghost_scene(n)
    hands = {"0/Left": scene(n, seed=4)["0/Left"], **ghost}
    landmarks, truth = render_detections(hands, seed=6, noise_px=1.0, world=True,
                                         drop={("1/Left", 0): np.ones(n, dtype=bool)})
    table = landmarks[CAMERAS[1].name]
    for _, row in truth[truth["camera"] == CAMERAS[1].name].iterrows():
        at = (table["frame"] == row["frame"]) & (table["detection"] == row["detection"])
        if row["key"] == "0/Right":
            table.loc[at, ["x", "y"]] += rng.normal(0.0, 5.0, (int(at.sum()), 2))
        elif row["key"] == "1/Left":
            joints = ghost["1/Left"][row["frame"]]
            own_pose = hand_pose("Left", joints[0], np.array([-1.0, 0.0, -0.2]), 0.4)  # pointing the other way
            table.loc[at, ["wx", "wy", "wz"]] = mediapipe_world(own_pose + joints.mean(0) - own_pose.mean(0),
                                                                CAMERAS[1])
    views, cand, labels = _truth_labels(landmarks, truth, list(hands))
    keys = list(hands)
    a, b = keys.index("0/Right"), keys.index("1/Left")
    ghost_pair = (labels[0][cand.row_a] == a) & (labels[1][cand.row_b] == b)
    own_pair = (labels[0][cand.row_a] == a) & (labels[1][cand.row_b] == a)
    assert cand.two_hands[ghost_pair].all() and not cand.two_hands[own_pair].any()
    ghost_cost = np.median(cand.cost[ghost_pair] - PARAMS.two_hands_penalty_px)
    assert ghost_cost + PARAMS.handedness_prior_weight_px < np.median(cand.cost[own_pair]) < ghost_cost + 6

    def shared(params):
        """Frames where A's camera-1 detection shares its hand with A's own camera-2 detection, and with B's."""
        merged = truth.merge(associate(landmarks, CAMERAS, params), on=["frame", "camera", "detection"])
        hand = merged.set_index(["frame", "camera", "key"])["hand_id"]
        one, two = CAMERAS[0].name, CAMERAS[1].name
        frames = range(n)
        own = sum(hand.get((f, one, "0/Right"), -1) == hand.get((f, two, "0/Right"), -2) for f in frames)
        ghostly = sum(hand.get((f, one, "0/Right"), -1) == hand.get((f, two, "1/Left"), -2) for f in frames)
        return own, ghostly

    no_check = replace(PARAMS, ghost_min_world_agreement=None)  # the hand-level ghost check off: pairing alone
    own, ghostly = shared(replace(no_check, two_hands_penalty_px=0.0))
    assert ghostly >= n // 2  # the failure: the cheaper ghost pair wins
    own, ghostly = shared(no_check)
    assert ghostly == 0 and own >= n - 5


def _mislabelled_ghost(n: int = 60):
    """Two true hands seen by both cameras; A (person 0's right, camera 1 only) and B (person 1's left, camera 2
    only) placed so that their views triangulate into one plausible hand, B's fingers curled further (the pair
    reprojects worse than the true hands' pairs); B's world landmarks are its own pose's, pointing back towards its
    owner (the views' bones point apart), and camera 2 labels B Right, as camera 1 labels A."""
    hands = _ghost_partners(0.7, n)
    return (hands, *_rendered_with_b_pointing_back(hands, b_label="Right"))


def test_a_ghost_whose_labels_agree_by_chance_is_dropped_when_its_views_point_apart_and_reproject_worse():
    hands, landmarks, truth = _mislabelled_ghost()
    views, cand, labels = _truth_labels(landmarks, truth, list(hands))
    keys = list(hands)
    ghost = (labels[0][cand.row_a] == keys.index("0/Right")) & (labels[1][cand.row_b] == keys.index("1/Left"))
    ghost &= np.isfinite(cand.cost)
    true = (labels[0][cand.row_a] == labels[1][cand.row_b]) & np.isfinite(cand.cost)
    assert ghost.sum() >= 50 and np.median(world_agreement(views, cand.row_a[ghost], cand.row_b[ghost])) < -0.25
    assert (views[0].label[cand.row_a[ghost]] == views[1].label[cand.row_b[ghost]]).all()  # the labels agree
    assert np.median(cand.cost[ghost]) > 3 * np.median(cand.cost[true])

    def ids(params):
        merged = truth.merge(associate(landmarks, CAMERAS, params), on=["frame", "camera", "detection"])
        return {k: set(merged.loc[merged["key"] == k, "hand_id"]) for k in hands}

    formed = ids(replace(PARAMS, ghost_opposed_world_agreement=None))
    assert formed["0/Right"] & formed["1/Left"]  # the failure: the labels' rule keeps the ghost
    kept = ids(PARAMS)
    assert not kept["0/Right"] & kept["1/Left"]  # A and B never share a hand ...
    assert len(kept["0/Right"]) == len(kept["1/Left"]) == 1  # ... each is a one-view hand of its own
    assert formed["0/Left"] == kept["0/Left"] and formed["1/Right"] == kept["1/Right"]  # the true hands stay
    # a pair reprojecting no worse than that many times the session's is not taken
    lenient = ids(replace(PARAMS, ghost_opposed_cost_ratio=50.0))
    assert lenient["0/Right"] & lenient["1/Left"]
