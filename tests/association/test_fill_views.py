"""A hand-frame that one view alone holds gets the other view's free detection of it (fill_gate_px), and not a free
detection that pairs as cheaply but puts the hand elsewhere (hands3d.association.fill_views)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from hands3d.association.associate import AssociationParams, associate
from hands3d.association.fill_views import fill_missing_views
from hands3d.association.pairing import stereo_candidates
from hands3d.association.tracks import Track
from hands3d.association.views import load_views

from fixtures import CAMERAS, detection_keys, render_detections, scene

N = 60
NOISY = slice(20, 40)


def _noisy_in_camera_2(noise_px: float = 45.0, seed: int = 2, world: bool = False):
    """Four hands in stereo; camera 2's landmarks of person 0's right hand get `noise_px` of extra noise in frames
    20-39, so that the pair of its two views costs about as much as cross_view_gate_px."""
    landmarks, truth = render_detections(scene(N, seed=seed), seed=seed, world=world)
    table = landmarks[CAMERAS[1].name]
    mine = truth[(truth["camera"] == CAMERAS[1].name) & (truth["key"] == "0/Right")
                 & truth["frame"].between(NOISY.start, NOISY.stop - 1)]
    rows = table.set_index(["frame", "detection"]).index.isin(mine.set_index(["frame", "detection"]).index)
    rng = np.random.default_rng(0)
    table.loc[rows, ["x", "y"]] += rng.normal(0.0, noise_px, (int(rows.sum()), 2))
    return landmarks, truth


def _unused(views):
    return [np.zeros(len(view), dtype=bool) for view in views]


def test_the_other_views_free_detection_of_a_hand_frame_is_given_to_the_hand():
    landmarks, truth = _noisy_in_camera_2()
    views = load_views(landmarks, CAMERAS)
    cand = stereo_candidates(views[0], views[1], AssociationParams())
    key_a, key_b = detection_keys(truth, views)
    true = (key_a[cand.row_a] == "0/Right") & (key_b[cand.row_b] == "0/Right") & (cand.frame >= 20) & (cand.frame < 40)
    assert (cand.cost[true] > AssociationParams().cross_view_gate_px).sum() >= 6  # above the pairing gate ...
    assert (cand.cost[true] <= 25.0).all()  # ... and below the fill gate

    def unassigned(params):
        m = associate(landmarks, CAMERAS, params).merge(truth, on=["frame", "camera", "detection"], how="right")
        hand = m[m["key"] == "0/Right"]
        assert hand["hand_id"].nunique() == 1
        noisy = hand[hand["frame"].between(20, 39)]
        return int(noisy["hand_id"].isna().sum()), m

    missing, _ = unassigned(replace(AssociationParams(), fill_gate_px=0.0))
    assert missing >= 6  # the failure: those frames are held by camera 1 alone, camera 2's detection left free
    missing, m = unassigned(AssociationParams())
    assert missing == 0
    for key, g in m.dropna(subset=["hand_id"]).groupby("key"):  # nobody holds another hand's detection
        assert g["hand_id"].nunique() == 1, key
    assert m["hand_id"].isna().sum() == 0


def test_a_free_detection_that_pairs_cheaply_but_puts_the_hand_elsewhere_is_not_taken():
    hands = scene(N, seed=5)
    decoy = np.full_like(hands["0/Right"], np.nan)
    decoy[NOISY] = hands["0/Right"][NOISY] * (1.0 + 300.0 / 1450.0)  # along camera 1's rays, 300 mm deeper
    hands["2/Right"] = decoy
    drop = {("0/Right", 1): np.isin(np.arange(N), np.arange(20, 40)), ("2/Right", 0): np.ones(N, bool)}
    landmarks, truth = render_detections(hands, seed=5, drop=drop)
    views = load_views(landmarks, CAMERAS)
    params = AssociationParams()
    cand = stereo_candidates(views[0], views[1], params)
    key_a, key_b = detection_keys(truth, views)
    lure = (key_a[cand.row_a] == "0/Right") & (key_b[cand.row_b] == "2/Right")
    assert lure.sum() >= 10 and (cand.cost[lure] <= params.fill_gate_px).all()  # the decoy pairs with the hand
    # the hand as tracked: both views outside frames 20-39, camera 1 alone inside them; the other hands' tracks
    # hold their views (without triangulated frames here: they are not filled)
    def track(key: str, stereo: list[int]) -> Track:
        observations = [(int(view.frame[r]), v, int(r)) for v, (view, keys) in enumerate(zip(views, (key_a, key_b)))
                        for r in np.flatnonzero(keys == key)]
        return Track(index=0, joints=hands[key][-1], velocity=np.zeros(3), first_frame=0, last_frame=N - 1,
                     observations=observations, stereo_frames=stereo, stereo_joints=[hands[key][f] for f in stereo])

    groups = [[track("0/Right", [f for f in range(N) if not 20 <= f < 40])]]
    groups += [[track(key, [])] for key in ("0/Left", "1/Left", "1/Right")]
    used = _unused(views)
    assert fill_missing_views(groups, views, cand, used, params) == []  # 300 mm from the hand: not taken
    assert not any(u.any() for u in used)
    near = replace(params, track_gate_mm=400.0, track_gate_max_mm=400.0)
    # with a gate that lets it in, it would be
    filled = fill_missing_views(groups, views, cand, used, near)
    assert len(filled) == lure.sum() and {v for _, v, _, _ in filled} == {1}
    assert used[1].sum() == len(filled) and not used[0].any()  # the filled detections are marked taken


def test_a_free_detection_that_looks_like_another_hand_in_world_landmarks_and_label_is_not_taken():
    from fixtures import hand_pose, mediapipe_world

    landmarks, truth = _noisy_in_camera_2(world=True)
    table = landmarks[CAMERAS[1].name]
    mine = truth[(truth["camera"] == CAMERAS[1].name) & (truth["key"] == "0/Right")
                 & truth["frame"].between(NOISY.start, NOISY.stop - 1)]
    turned = mediapipe_world(hand_pose("Left", np.zeros(3), np.array([-1.0, 0.0, -0.2]), 0.4), CAMERAS[1])
    for _, row in mine.iterrows():  # camera 2 took it for a left hand pointing the other way
        at = (table["frame"] == row["frame"]) & (table["detection"] == row["detection"])
        table.loc[at, ["wx", "wy", "wz"]] = turned
        table.loc[at, "handedness"] = "Left"

    def unassigned(params):
        m = associate(landmarks, CAMERAS, params).merge(truth, on=["frame", "camera", "detection"], how="right")
        noisy = m[(m["key"] == "0/Right") & m["frame"].between(20, 39)]
        return int(noisy["hand_id"].isna().sum())

    assert unassigned(replace(AssociationParams(), two_hands_world_agreement=None)) == 0  # filled without the check
    assert unassigned(AssociationParams()) >= 6  # world landmarks and label both say another hand: left free


def _seen_by_camera_2_once(frame: int = 30, seed: int = 3):
    """Four hands; person 0's right hand is seen by camera 1 all session and by camera 2 in one frame only."""
    hands = scene(N, seed=seed)
    drop = {("0/Right", 1): np.arange(N) != frame}
    landmarks, truth = render_detections(hands, seed=seed, drop=drop)
    return hands, landmarks, truth


def test_the_final_records_fill_a_stereo_hands_frame_and_never_a_one_view_hands():
    """fill_after_one_view: the fill once more on the final records (held), where a one-view detection joined to a
    stereo hand may hold a frame whose other view lies free. A one-view hand of its own (a group beyond the stereo
    hands) has no 3D track to check the pair against and is never filled: within the tracker's own gate such fills
    took another hand's or a false detection in 24 of 26 cases on seeds 1000-1029."""
    hands, landmarks, truth = _seen_by_camera_2_once()
    views = load_views(landmarks, CAMERAS)
    params = AssociationParams()
    cand = stereo_candidates(views[0], views[1], params)
    key_a, key_b = detection_keys(truth, views)
    free = np.flatnonzero(key_b == "0/Right")
    assert free.size == 1 and int(views[1].frame[free[0]]) == 30
    mine = np.flatnonzero(key_a == "0/Right")  # camera 1's detections of the hand, as the final records hold them
    stereo = [f for f in range(N) if f != 30]  # (its triangulated frames: the 3D track the fill checks against)
    group = [Track(index=0, joints=hands["0/Right"][-1], velocity=np.zeros(3), first_frame=0, last_frame=N - 1,
                   observations=[], stereo_frames=stereo, stereo_joints=[hands["0/Right"][f] for f in stereo])]
    # the other three hands hold their own detections in both views (as hands without triangulated frames)
    others = [(int(view.frame[r]), v, int(r), 1 + k) for k, key in enumerate(("0/Left", "1/Left", "1/Right"))
              for v, (view, keys) in enumerate(zip(views, (key_a, key_b))) for r in np.flatnonzero(keys == key)]
    groups = [group] + [[replace(group[0], stereo_frames=[], stereo_joints=[])] for _ in range(3)]
    for g, expected in ((0, [(30, 1, int(views[1].detection[free[0]]), 0)]), (4, [])):  # stereo hand, one-view hand
        used = _unused(views)
        held = [(int(views[0].frame[r]), 0, int(r), g) for r in mine] + others
        assert fill_missing_views(groups, views, cand, used, params, held=held) == expected
        assert used[1].sum() == len(expected) and not used[0].any()


def test_a_one_view_hand_of_its_own_keeps_its_lone_stereo_frame_split():
    """The same hand end to end: its one frame seen by both cameras is a one-frame stereo piece, dropped as too
    short; it becomes a one-view hand of camera 1 with camera 2's detection free, and stays so (above)."""
    _, landmarks, truth = _seen_by_camera_2_once()
    m = associate(landmarks, CAMERAS, AssociationParams()).merge(truth, on=["frame", "camera", "detection"],
                                                                 how="right")
    hand = m[m["key"] == "0/Right"]
    lone = hand[hand["camera"] == CAMERAS[1].name]
    assert len(lone) == 1 and lone["hand_id"].isna().all()
    assert hand.loc[hand["camera"] == CAMERAS[0].name, "hand_id"].nunique() == 1


def test_a_pair_of_implausible_palm_size_still_fills_its_hands_frame_unless_fill_checks_palm():
    """A pair that reprojects consistently but triangulates a palm outside min_palm_mm..max_palm_mm cannot start or
    continue a track (inadmissible: cost inf), yet it says which hand it is: on development seeds, the true pairs
    that began long splits triangulated palms of 23-39 mm (once 194), one view's detection being 12-40 px off. The
    fill checks such a pair against the hand's 3D track instead; with fill_checks_palm it needs the plausible palm
    too."""
    hands, landmarks, truth = _seen_by_camera_2_once()
    views = load_views(landmarks, CAMERAS)
    key_a, key_b = detection_keys(truth, views)
    free = int(np.flatnonzero(key_b == "0/Right")[0])
    mine = np.flatnonzero(key_a == "0/Right")
    held_row = int(mine[views[0].frame[mine] == 30][0])
    plausible = stereo_candidates(views[0], views[1], AssociationParams())
    k = int(np.flatnonzero((plausible.row_a == held_row) & (plausible.row_b == free))[0])
    palm = float(np.median(np.linalg.norm(plausible.points[k, [5, 9, 13, 17]] - plausible.points[k, 0], axis=-1)))
    assert 60.0 < palm < 120.0 and np.isfinite(plausible.cost[k]) and plausible.fill_cost[k] == plausible.cost[k]
    # the same detections with a palm range this hand's pair falls below
    params = replace(AssociationParams(), min_palm_mm=palm + 5.0, max_palm_mm=palm + 100.0)
    cand = stereo_candidates(views[0], views[1], params)
    assert np.isinf(cand.cost[k]) and cand.fill_cost[k] == plausible.fill_cost[k]
    stereo = [f for f in range(N) if f != 30]
    group = [Track(index=0, joints=hands["0/Right"][-1], velocity=np.zeros(3), first_frame=0, last_frame=N - 1,
                   observations=[], stereo_frames=stereo, stereo_joints=[hands["0/Right"][f] for f in stereo])]
    # the other three hands hold their own detections in both views (as hands without triangulated frames)
    others = [(int(view.frame[r]), v, int(r), 1 + n) for n, key in enumerate(("0/Left", "1/Left", "1/Right"))
              for v, (view, keys) in enumerate(zip(views, (key_a, key_b))) for r in np.flatnonzero(keys == key)]
    held = [(int(views[0].frame[r]), 0, int(r), 0) for r in mine] + others
    groups = [group] + [[replace(group[0], stereo_frames=[], stereo_joints=[])] for _ in range(3)]
    used = _unused(views)
    assert fill_missing_views(groups, views, cand, used, params, held=held) == [
        (30, 1, int(views[1].detection[free]), 0)]
    used = _unused(views)
    assert fill_missing_views(groups, views, cand, used, replace(params, fill_checks_palm=True), held=held) == []
    assert not any(u.any() for u in used)
    # a pair whose landmarks do not reproject consistently has no fill cost either
    shifted = replace(views[1], pixels=views[1].pixels + np.array([0.0, 200.0]))
    assert np.isinf(stereo_candidates(views[0], shifted, params).fill_cost[k])
