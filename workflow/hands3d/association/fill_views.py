"""The other view of a hand-frame that one view alone holds, when it is free and pairs with it.

After tracking, a hand often holds one camera's detection in a frame while the other camera's detection of the
same hand lies unassigned: its pair cost was above ``cross_view_gate_px`` (MediaPipe placed a few landmarks
differently in the two views), or the tracker had given the frame's pairs otherwise. The track then goes on by
one view, and that frame's views are split between a hand and nothing.

:func:`fill_missing_views` gives such a free detection to the hand when, in that frame,

- its pair with the hand's detection reprojects consistently (at least ``min_landmarks`` landmarks within
  ``landmark_gate_px``) and costs at most ``fill_gate_px`` (median landmark reprojection error, px). Its palm need
  not lie within ``min_palm_mm``-``max_palm_mm`` (``fill_checks_palm`` false, the default): the next test puts the
  pair against the hand's own 3D track, stronger evidence than a plausible size. On development seeds, the true pairs
  that began long splits were consistent but triangulated a palm of 23-39 mm, once 194 mm (the truth's: 71-98 mm;
  one view's detection 12-40 px off): such a pair says which hand it is even where it places it poorly;
- the pair's triangulation lies within ``track_gate_mm`` (growing by ``track_gate_growth_mm`` per frame, up to
  ``track_gate_max_mm``) of the hand's nearest triangulated frame (median joint distance): the hand is where the
  pair puts it;
- its two views do not look like two different hands: MediaPipe's world landmarks agreeing less than
  ``two_hands_world_agreement`` and labels differing, both (:func:`hands3d.association.pairing.look_like_two_hands`,
  the candidates' ``two_hands``), unless it triangulates within ``fill_two_hands_max_mm`` (median joint distance) of
  the hand's 3D interpolated between its triangulated frames
  (:func:`hands3d.reconstruction.mono.predict_landmarks`). Such a pair is then most likely the hand itself with one
  view a mirror-image fit (label and world landmarks both wrong). On seeds 9000-9029, many confusions longer than 5
  frames began at a single frame of this kind. Of the fills such pairs would have made there (within the track
  gate), 29 within 20 mm took the hand's own detection, 8 another hand's (4 sessions, touching hands) and 35 one
  that perfect association puts on no hand (a duplicate or stray fit); beyond 20 mm, 6, 23 and 35;
- it is the cheapest such pair of that hand-frame and of that free detection.

It runs before the hands seen by one camera only are linked (:mod:`hands3d.association.one_view`): a detection
that pairs with a stereo hand's other view this way is that hand's, not the start of a one-view hand of its own
(on development seeds, filling before rather than after the one-view hands halved the worst confused pair fraction
of seeds 7-24, 0.178 -> 0.110). With ``fill_after_one_view`` it runs once more when the one-view hands have
been linked and joined to the stereo hands (``held``: the final records): a one-view detection joined to a stereo
hand may hold a frame whose other view still lies free, and a lone free detection otherwise starts a split that
lasts while the hand is seen by one camera. Hands without a triangulated frame (one-view hands of their own) are
left as they are: no 3D track tells their pairs apart.
"""

from __future__ import annotations

import logging
from collections import Counter
from typing import Sequence

import numpy as np
import pandas as pd

from hands3d.association.pairing import StereoCandidates
from hands3d.association.params import AssociationParams
from hands3d.association.tracks import Track, nanmedian_last, nearest_index
from hands3d.association.views import ViewDetections
from hands3d.reconstruction.mono import predict_landmarks

log = logging.getLogger(__name__)

__all__ = ["fill_missing_views"]


def fill_missing_views(groups: Sequence[Sequence[Track]], views: Sequence[ViewDetections], cand: StereoCandidates,
                       used: Sequence[np.ndarray], params: AssociationParams,
                       held: Sequence[tuple[int, int, int, int]] | None = None) -> list[tuple[int, int, int, int]]:
    """New records (frame, view, detection, group) for the first two views (module docstring); `used` (per view
    (N,) bool) is updated with the filled detections.

    groups: the stereo hands, each a group of tracklets (a group without a triangulated frame is not filled).
    held: the detections the hands hold, as records (frame, view, row, group) with row the detection's index in
    its view (None: the groups' observations); a group numbered beyond `groups` (a one-view hand of its own) has no
    triangulated frame and is not filled."""
    if not groups or len(cand.cost) == 0 or params.fill_gate_px <= 0:
        return []
    if held is None:
        held = [(int(f), int(c), int(row), g) for g, group in enumerate(groups) for tr in group
                for f, c, row in tr.observations]
    owner = [np.full(len(v), -1, dtype=np.int64) for v in views[:2]]
    seen: set[tuple[int, int, int]] = set()
    for f, c, row, g in held:
        if c < 2:
            owner[c][row] = g
            seen.add((g, int(f), int(c)))
    taken = [o >= 0 for o in owner]
    # hand-frames held by one of the two views only
    views_held = Counter((g, f) for g, f, _ in seen)
    single = {key for key, n in views_held.items() if n == 1}
    cost = cand.cost if params.fill_checks_palm else cand.fill_cost
    ok = np.isfinite(cost) & (cost <= params.fill_gate_px)
    g_a, g_b = owner[0][cand.row_a], owner[1][cand.row_b]
    from_a = ok & taken[0][cand.row_a] & ~taken[1][cand.row_b]
    from_b = ok & taken[1][cand.row_b] & ~taken[0][cand.row_a]
    pick = np.flatnonzero(from_a | from_b)
    if pick.size == 0:
        return []
    group = np.where(from_a[pick], g_a[pick], g_b[pick])
    frame = cand.frame[pick]
    keep = np.array([(int(g), int(f)) in single for g, f in zip(group, frame)], dtype=bool)
    pick, group, frame = pick[keep], group[keep], frame[keep]
    # the hand's nearest triangulated frame, and the gate at that distance; for a pair whose views look like two
    # hands, its distance from the hand's 3D interpolated between its triangulated frames
    near = np.ones(pick.size, dtype=bool)
    from_hand = np.full(pick.size, np.inf)
    for g in np.unique(group):
        at = np.flatnonzero(group == g)
        if g >= len(groups):
            # a one-view hand of its own: no 3D track to check the pair against. Filled within the tracker's own
            # gate, 12 of 26 such fills on seeds 1000-1029 took another hand's detection and 12 a false one
            near[at] = False
            continue
        stereo_frames = np.concatenate([np.asarray(tr.stereo_frames, dtype=np.int64) for tr in groups[g]])
        joints = np.concatenate([np.asarray(tr.stereo_joints).reshape(-1, 21, 3) for tr in groups[g]])
        if stereo_frames.size == 0:
            near[at] = False
            continue
        order = np.argsort(stereo_frames, kind="stable")
        stereo_frames, joints = stereo_frames[order], joints[order]
        k = nearest_index(stereo_frames, frame[at])
        gap = np.abs(stereo_frames[k] - frame[at])
        gate = np.minimum(params.track_gate_mm + params.track_gate_growth_mm * gap, params.track_gate_max_mm)
        d = np.linalg.norm(cand.points[pick[at]] - joints[k], axis=-1)
        near[at] = nanmedian_last(np.where(np.isfinite(d), d, np.nan)) <= gate
        flagged = at[cand.two_hands[pick[at]]]
        if flagged.size and params.fill_two_hands_max_mm is not None:
            hand, _ = predict_landmarks(frame[flagged], np.zeros(flagged.size, int), stereo_frames,
                                        np.zeros(stereo_frames.size, int), joints)
            d = np.linalg.norm(cand.points[pick[flagged]] - hand, axis=-1)
            from_hand[flagged] = np.nan_to_num(nanmedian_last(np.where(np.isfinite(d), d, np.nan)), nan=np.inf)
    pick, group, frame, from_hand = pick[near], group[near], frame[near], from_hand[near]
    alike = ~cand.two_hands[pick]  # without world landmarks: nothing against
    if params.fill_two_hands_max_mm is not None:
        alike |= from_hand <= params.fill_two_hands_max_mm
    pick, group, frame = pick[alike], group[alike], frame[alike]
    if pick.size == 0:
        return []
    free_view = np.where(from_a[pick], 1, 0)
    free_row = np.where(free_view == 1, cand.row_b[pick], cand.row_a[pick])
    table = pd.DataFrame({"k": pick, "group": group, "frame": frame, "view": free_view, "row": free_row,
                          "cost": cost[pick]}).sort_values("cost", kind="stable")
    table = table.drop_duplicates(["group", "frame"]).drop_duplicates(["view", "row"])
    for v in (0, 1):
        used[v][table.loc[table["view"] == v, "row"].to_numpy()] = True
    out = [(int(f), int(v), int(views[v].detection[r]), int(g))
           for f, v, r, g in zip(table["frame"], table["view"], table["row"], table["group"])]
    log.info("association: %d hand-frames held by one view got the other view's free detection (pair cost <= %g px)",
             len(out), params.fill_gate_px)
    return out
