"""Cross-view repair of diverged tracks: geometry outranks temporal continuity.

The forward pass (:mod:`hands3d.association.tracker`) follows each view's detections in time. After a near miss
in one view (a handover: the reaching hand passes a few centimetres from the partner's hand in one camera only)
that camera's detections of one hand can continue on the other hand's track while the other camera's stay on the
right one. The two views of the hand then sit on different tracks, never pair again, and the tracker's penalty on
"a pair that joins two tracked hands" keeps the mistake. This pass, run once the whole session is known, undoes it:

1. *Clear pairs.* A same-frame pair of camera-1 and camera-2 detections is clear when it is admissible (12
   landmarks reproject, plausible palm), its cost (median reprojection error, px) is within
   ``repair_gate_px``, and it is the best pair of both detections by at least ``repair_margin_px`` over any
   other admissible pair of either. Near misses are not clear (both hands fit the ray); the frames after are.
2. *Split runs.* A clear pair whose two detections do not carry the same track is split. Split pairs with the
   same two labels (camera 1's, camera 2's; -1 for a detection no track holds) form runs over time (gaps up to
   ``max_gap_frames``); runs of fewer than ``repair_min_frames`` pairs are left alone. A run is repaired only
   where the tracks contradict themselves: in at least half of its frames one of its two tracks holds a
   detection in each view and the two are not a clear pair (the handover's signature: camera 2's detection of
   the reaching hand on the partner's track, whose camera-1 detection is the partner's). Without
   that, the clear pair may be a "ghost": two hands, each seen by one camera, whose views happen to
   triangulate into one plausible hand, while each track is consistent on its own.
3. *The run's hand.* Each of the run's labels is a candidate: its agreed stereo hands (frames where both views
   carry it) nearest the run, before and after, are compared in 3D with the run's own first and last
   triangulated hand; the centroid distance must be within ``stitch_gate_mm`` + ``stitch_speed_mm`` per frame
   between them. The candidate closest relative to that gate takes the run: both views' detections get its
   label. A run no candidate reaches is left alone.
4. *Collisions.* A detection that carried a run's label in the same frame and view, but is not in a repaired
   pair, loses it (it is free for the one-view hands).

Every repaired hand's tracks are then rebuilt from its detections: its stereo frames are the frames where both
views carry its label and the pair is admissible, with that pair's triangulated hand and side vote.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from hands3d.association.pairing import StereoCandidates, labels_differ, world_agreement
from hands3d.association.params import AssociationParams
from hands3d.association.tracks import Track
from hands3d.association.views import ViewDetections

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Repair:
    """What the repair changed: runs (label camera 1, label camera 2, first frame, last frame, chosen label)
    and the detections relabelled per view."""

    runs: list[tuple[int, int, int, int, int]]
    relabelled: list[int]


def _best_two(rows: np.ndarray, cost: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Per detection row (0..n-1) the lowest and second lowest cost of its pairs (inf if none)."""
    best = np.full(n, np.inf)
    second = np.full(n, np.inf)
    order = np.lexsort((cost, rows))
    r, c = rows[order], cost[order]
    first = np.r_[True, r[1:] != r[:-1]]
    best[r[first]] = c[first]
    nxt = np.r_[False, first[:-1]] & ~first  # the second entry of each row
    second[r[nxt]] = c[nxt]
    return best, second


def clear_pairs(cand: StereoCandidates, n_a: int, n_b: int, gate_px: float, margin_px: float) -> np.ndarray:
    """(P,) bool: the candidate pairs that are admissible, within `gate_px`, and each detection's best pair by
    at least `margin_px` over its next admissible pair."""
    cost = cand.cost
    ok = np.isfinite(cost) & (cost <= gate_px)
    if not ok.any():
        return ok
    admissible = np.isfinite(cost)
    idx = np.flatnonzero(admissible)
    best_a, second_a = _best_two(cand.row_a[idx], cost[idx], n_a)
    best_b, second_b = _best_two(cand.row_b[idx], cost[idx], n_b)
    a, b = cand.row_a, cand.row_b
    return (ok & (cost <= best_a[a]) & (cost <= best_b[b])
            & (second_a[a] >= cost + margin_px) & (second_b[b] >= cost + margin_px))


def _runs(keys: np.ndarray, frames: np.ndarray, max_gap: int) -> list[np.ndarray]:
    """Indices of runs: same key (K, 2), consecutive frames at most `max_gap` apart."""
    order = np.lexsort((frames, keys[:, 1], keys[:, 0]))
    k, f = keys[order], frames[order]
    brk = np.r_[True, (k[1:] != k[:-1]).any(axis=1) | (f[1:] - f[:-1] > max_gap + 1)]
    starts = np.flatnonzero(brk)
    return np.split(order, starts[1:])


def _agreed(labels_a: np.ndarray, labels_b: np.ndarray, cand: StereoCandidates) -> np.ndarray:
    """(P,) bool: admissible pairs whose two detections carry the same track."""
    la, lb = labels_a[cand.row_a], labels_b[cand.row_b]
    return (la >= 0) & (la == lb) & np.isfinite(cand.cost)


def _distance_ratio(label: int, agreed_frame: np.ndarray, agreed_label: np.ndarray, agreed_centre: np.ndarray,
                    first: tuple[int, np.ndarray], last: tuple[int, np.ndarray], params: AssociationParams) -> float:
    """Centroid distance of the run's ends to the label's nearest agreed stereo hands, over the gate (min of the
    two sides; inf when the label has no agreed hand)."""
    mine = agreed_label == label
    if label < 0 or not mine.any():
        return np.inf
    f, c = agreed_frame[mine], agreed_centre[mine]
    ratios = []
    before = f < first[0]
    if before.any():
        k = np.argmax(np.where(before, f, -np.inf))
        gap = first[0] - f[k]
        ratios.append(np.linalg.norm(c[k] - first[1]) / (params.stitch_gate_mm + params.stitch_speed_mm * gap))
    after = f > last[0]
    if after.any():
        k = np.argmin(np.where(after, f, np.inf))
        gap = f[k] - last[0]
        ratios.append(np.linalg.norm(c[k] - last[1]) / (params.stitch_gate_mm + params.stitch_speed_mm * gap))
    return float(min(ratios)) if ratios else np.inf


def _contradicted(label: int, frames: np.ndarray, labels: list[np.ndarray], views: list[ViewDetections],
                  clear: set[tuple[int, int]]) -> int:
    """Frames of `frames` where track `label` holds a detection in views 0 and 1 that are not a clear pair."""
    if label < 0:
        return 0
    rows = [np.flatnonzero(labels[v] == label) for v in (0, 1)]
    at = [dict(zip(views[v].frame[rows[v]].tolist(), rows[v].tolist())) for v in (0, 1)]
    return sum(1 for f in frames.tolist()
               if f in at[0] and f in at[1] and (at[0][f], at[1][f]) not in clear)


def repair_labels(labels: list[np.ndarray], views: list[ViewDetections], cand: StereoCandidates,
                  params: AssociationParams) -> Repair:
    """Repair split runs in place (module docstring). labels: per view (N_v,) int track label, -1 none; only
    views 0 and 1 change."""
    la_all, lb_all = labels[0], labels[1]
    clear = clear_pairs(cand, len(views[0]), len(views[1]), params.repair_gate_px, params.repair_margin_px)
    split = clear & (la_all[cand.row_a] != lb_all[cand.row_b])
    split &= (la_all[cand.row_a] >= 0) | (lb_all[cand.row_b] >= 0)
    idx = np.flatnonzero(split)
    if idx.size == 0:
        return Repair([], [0, 0])
    agreed = np.flatnonzero(_agreed(la_all, lb_all, cand))
    agreed_frame = cand.frame[agreed]
    agreed_label = la_all[cand.row_a[agreed]]
    with np.errstate(invalid="ignore"):
        centres = np.nanmean(cand.points, axis=1)  # (P, 3)
    agreed_centre = centres[agreed]
    keys = np.stack([la_all[cand.row_a[idx]], lb_all[cand.row_b[idx]]], axis=1)
    runs: list[tuple[int, int, int, int, int]] = []
    assigned_a: dict[int, int] = {}
    assigned_b: dict[int, int] = {}
    clear_set = set(zip(cand.row_a[clear].tolist(), cand.row_b[clear].tolist()))
    for run in _runs(keys, cand.frame[idx], params.max_gap_frames):
        if run.size < params.repair_min_frames:
            continue
        pairs = idx[run]  # sorted by frame within the run
        frames = cand.frame[pairs]
        if 2 * max(_contradicted(int(x), frames, labels, views, clear_set) for x in keys[run[0]]) < frames.size:
            continue
        first = (int(cand.frame[pairs[0]]), centres[pairs[0]])
        last = (int(cand.frame[pairs[-1]]), centres[pairs[-1]])
        options = {int(x) for x in keys[run[0]] if x >= 0}
        ratios = {lab: _distance_ratio(lab, agreed_frame, agreed_label, agreed_centre, first, last, params)
                  for lab in options}
        label = min(ratios, key=lambda k: (ratios[k], k))
        if not ratios[label] <= 1.0:
            continue
        for p in pairs:
            assigned_a[int(cand.row_a[p])] = label
            assigned_b[int(cand.row_b[p])] = label
        runs.append((int(keys[run[0], 0]), int(keys[run[0], 1]), first[0], last[0], label))
    relabelled = [0, 0]
    for v, assigned in ((0, assigned_a), (1, assigned_b)):
        if not assigned:
            continue
        rows = np.fromiter(assigned, dtype=np.int64)
        new = np.fromiter(assigned.values(), dtype=np.int64)
        lab = labels[v]
        relabelled[v] = int((lab[rows] != new).sum())
        # collisions: another detection of the same frame and view holding a label now given to a repaired one
        width = int(max(lab.max(), new.max())) + 2
        key = views[v].frame.astype(np.int64) * width + lab + 1  # (frame, label) as one integer
        lose = ~np.isin(np.arange(lab.size), rows) & (lab >= 0) & np.isin(key, key[rows] - lab[rows] + new)
        lab[rows] = new
        lab[lose] = -1
    return Repair(runs, relabelled)


def tracks_from_labels(labels: list[np.ndarray], views: list[ViewDetections], cand: StereoCandidates,
                       n_tracks: int) -> list[Track | None]:
    """One track per label 0..n_tracks-1 from its detections (None for a label left without a stereo frame):
    observations from every view, stereo frames where views 0 and 1 carry it and the pair is admissible."""
    agreed = np.flatnonzero(_agreed(labels[0], labels[1], cand))
    agreed_label = labels[0][cand.row_a[agreed]]
    out: list[Track | None] = []
    for g in range(n_tracks):
        pairs = agreed[agreed_label == g]
        if pairs.size == 0:
            out.append(None)
            continue
        pairs = pairs[np.unique(cand.frame[pairs], return_index=True)[1]]
        observations = [(int(views[c].frame[r]), c, int(r)) for c in range(len(views))
                        for r in np.flatnonzero(labels[c] == g)]
        observations.sort()
        frames = [f for f, _, _ in observations]
        track = Track(index=g, joints=cand.points[pairs[-1]].copy(), velocity=np.zeros(3),
                      first_frame=min(frames), last_frame=max(frames), observations=observations,
                      stereo_frames=[int(f) for f in cand.frame[pairs]],
                      stereo_joints=[cand.points[p].copy() for p in pairs],
                      stereo_votes=[float(cand.side_vote[p]) for p in pairs])
        track.side_votes = float(np.sum(track.stereo_votes))
        out.append(track)
    return out


def group_labels(groups: list[list[Track]], views: list[ViewDetections]) -> list[np.ndarray]:
    """Per view (N_v,) the index of the hand (group of tracklets) holding each detection, -1 for none."""
    labels = [np.full(len(v), -1, dtype=np.int64) for v in views]
    for g, group in enumerate(groups):
        for tr in group:
            for _, c, row in tr.observations:
                labels[c][row] = g
    return labels


def repair_groups(groups: list[list[Track]], views: list[ViewDetections], cand: StereoCandidates,
                  used: list[np.ndarray], params: AssociationParams) -> list[list[Track]]:
    """The hands (groups of tracklets) after the cross-view repair, each changed one as one rebuilt track; `used`
    (per view (N_v,) bool, detections a track holds) is updated. Changed hands left without a stereo frame are
    dropped and their detections freed."""
    labels = group_labels(groups, views)
    before = [lab.copy() for lab in labels]
    repair = repair_labels(labels, views, cand, params)
    if not repair.runs:
        return groups
    changed = set()
    for b, lab in zip(before, labels):
        diff = b != lab
        changed |= set(np.unique(b[diff]).tolist()) | set(np.unique(lab[diff]).tolist())
    rebuilt = tracks_from_labels(labels, views, cand, len(groups))
    out: list[list[Track]] = []
    for g, track in enumerate(rebuilt):
        if g not in changed:
            out.append(groups[g])
        elif track is None:
            for c in range(len(views)):
                labels[c][labels[c] == g] = -1
        else:
            out.append([track])
    for c in range(len(views)):
        used[c][:] = labels[c] >= 0
    log.info("association: cross-view repair of %d split runs (%s), %d + %d detections relabelled, %d freed; "
             "%d of %d hands kept", len(repair.runs),
             ", ".join(f"{a}|{b} frames {s}-{e} -> {lab}" for a, b, s, e, lab in repair.runs[:8]),
             repair.relabelled[0], repair.relabelled[1],
             sum(int(((b >= 0) & (lab < 0)).sum()) for b, lab in zip(before, labels)), len(out), len(groups))
    return out


def ghost_hands(groups: list[list[Track]], views: list[ViewDetections], cand: StereoCandidates, ratio: float,
                min_agreement: float | None = None, min_mixed_labels: float | None = None,
                opposed: tuple[float, float] | None = None) -> tuple[list[int], np.ndarray]:
    """Hands whose stereo pairs reproject `ratio` times worse than the session's pairs: two hands, each seen by
    one camera, whose views happen to triangulate into a plausible hand (a hand never seen by both cameras pairs
    with another such hand more easily than with nothing).

    A hand's pairs are the frames where it holds a detection of views 0 and 1 that form an admissible pair; its
    cost is their median reprojection error (px); the session's is the median over every hand's pairs.
    With `min_agreement`, a hand whose pairs' median :func:`world_agreement` is below it is a ghost too: its two
    views are two differently posed hands; with `min_mixed_labels` as well, only when also more than that fraction
    of its pairs have views whose MediaPipe labels differ (the two hands of a ghost are often a left and a right
    one; a true hand's views may disagree in world landmarks, or in labels, but seldom in both).
    With `opposed` (agreement, cost ratio), a hand whose pairs' median world agreement is below that agreement
    (the two views' bones point apart) and whose cost is at least that ratio times the session's is a ghost
    whatever its labels: two hands whose labels agree by chance (one of them mislabelled).
    Returns (the ghost groups' indices, (G,) each group's median pair cost, NaN without pairs)."""
    labels = group_labels(groups, views)
    pairs = np.flatnonzero(_agreed(labels[0], labels[1], cand))
    owner = labels[0][cand.row_a[pairs]]
    cost = cand.cost[pairs]
    medians = np.array([np.median(cost[owner == g]) if (owner == g).any() else np.nan for g in range(len(groups))])
    if pairs.size == 0:
        return [], medians
    ghosts = set()
    reference = float(np.median(cost))
    if ratio > 0:
        ghosts |= {g for g in range(len(groups)) if medians[g] > ratio * reference}
    if min_agreement is None and opposed is None:
        return sorted(ghosts), medians
    agreement = world_agreement(views, cand.row_a[pairs], cand.row_b[pairs])  # the hands' own pairs only
    mixed = labels_differ(views[0], views[1], cand.row_a[pairs], cand.row_b[pairs])
    for g in range(len(groups)):
        mine = agreement[(owner == g) & np.isfinite(agreement)]
        if not mine.size:
            continue
        agree = float(np.median(mine))
        mislabelled = min_mixed_labels is None or float(mixed[owner == g].mean()) > min_mixed_labels
        if min_agreement is not None and agree < min_agreement and mislabelled:
            ghosts.add(g)
        if opposed is not None and agree < opposed[0] and medians[g] >= opposed[1] * reference:
            ghosts.add(g)
    return sorted(ghosts), medians


def drop_ghost_hands(groups: list[list[Track]], views: list[ViewDetections], cand: StereoCandidates,
                     used: list[np.ndarray], params: AssociationParams) -> list[list[Track]]:
    """The hands without the ghosts of :func:`ghost_hands` (``ghost_min_world_agreement`` with
    ``ghost_min_mixed_labels``, ``ghost_opposed_world_agreement`` with ``ghost_opposed_cost_ratio``,
    ``ghost_cost_ratio``); their detections are freed for the one-view hands (`used` is updated)."""
    if (params.ghost_cost_ratio <= 0 and params.ghost_min_world_agreement is None
            and params.ghost_opposed_world_agreement is None) or not groups:
        return groups
    opposed = (None if params.ghost_opposed_world_agreement is None
               else (params.ghost_opposed_world_agreement, params.ghost_opposed_cost_ratio))
    ghosts, medians = ghost_hands(groups, views, cand, params.ghost_cost_ratio, params.ghost_min_world_agreement,
                                  params.ghost_min_mixed_labels, opposed)
    if not ghosts:
        return groups
    for g in ghosts:
        for tr in groups[g]:
            for _, c, row in tr.observations:
                used[c][row] = False
    finite = medians[np.isfinite(medians)]
    log.info("association: %d hand(s) dropped as ghosts of two one-view hands (their views' world landmarks "
             "and labels disagree, or their views' bones point apart, or their median pair error: %s px against the "
             "session's hands' %s px)", len(ghosts),
             ", ".join(f"{medians[g]:.1f}" for g in ghosts), ", ".join(f"{m:.1f}" for m in finite))
    dropped = set(ghosts)
    return [group for g, group in enumerate(groups) if g not in dropped]
