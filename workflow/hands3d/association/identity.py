"""Person and side of each hand (a group of tracklets): person from where the forearms point, side from the
hand's 3D chirality with MediaPipe's label as a tie-breaker (:mod:`hands3d.association.associate`, 5-6)."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from hands3d.association.params import AssociationParams
from hands3d.association.tracks import Track
from hands3d.association.views import ViewDetections
from hands3d.geometry.camera import Camera
from hands3d.geometry.handedness import side_from_evidence


def forearm_anchors(groups: list[list[Track]], params: AssociationParams) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Per hand (group of tracklets), its triangulated frames' forearm anchors (F, 3) (the wrist moved
    ``forearm_mm`` back against the wrist -> middle-MCP direction) and wrists (F, 3), finite rows only."""
    anchors, wrists = [], []
    for group in groups:
        joints = np.concatenate([np.array(tr.stereo_joints) for tr in group])  # (F, 21, 3)
        forward = joints[:, 9] - joints[:, 0]
        forward /= np.linalg.norm(forward, axis=-1, keepdims=True)
        anchor = joints[:, 0] - params.forearm_mm * forward
        anchors.append(anchor[np.isfinite(anchor).all(axis=1)])
        wrists.append(joints[:, 0][np.isfinite(joints[:, 0]).all(axis=1)])
    return anchors, wrists


def forearm_directions(groups: list[list[Track]]) -> tuple[np.ndarray, np.ndarray]:
    """Per hand (group of tracklets): (H, 3) the median over its triangulated frames of the unit direction from the
    wrist to the middle finger's MCP (renormalised; NaN without a finite frame), and (H,) how many frames it has."""
    direction = np.full((len(groups), 3), np.nan)
    count = np.zeros(len(groups), dtype=np.int64)
    for k, group in enumerate(groups):
        joints = np.concatenate([np.asarray(tr.stereo_joints, dtype=np.float64).reshape(-1, 21, 3) for tr in group])
        forward = joints[:, 9] - joints[:, 0]
        forward = forward[np.isfinite(forward).all(axis=1)]
        forward = forward[np.linalg.norm(forward, axis=1) > 0]
        if len(forward):
            median = np.median(forward / np.linalg.norm(forward, axis=1, keepdims=True), axis=0)
            length = float(np.linalg.norm(median))
            if length > 0:  # else it points every way alike: no direction
                direction[k] = median / length
                count[k] = len(forward)
    return direction, count


def median_anchors(anchors: list[np.ndarray]) -> np.ndarray:
    """(H, 3) per hand the median of its forearm anchors (F_h, 3); NaN for a hand without anchors."""
    return np.array([np.median(a, axis=0) if len(a) else np.full(3, np.nan) for a in anchors]).reshape(len(anchors), 3)


def pointing_alike(directions: np.ndarray, counts: np.ndarray, anchors: list[np.ndarray], min_agreement: float,
                   min_frames: int, max_span_mm: float | None) -> np.ndarray:
    """(K, 2) the pairs (i < j) of hands that point alike: each with at least `min_frames` frames (`counts` (H,)),
    their median directions (`directions` (H, 3), :func:`forearm_directions`) agreeing by at least `min_agreement`
    (cosine), their median forearm anchors (F_h, 3) at most `max_span_mm` apart (None: any distance). Pairs joined
    through shared hands into a group that holds two hands more than `max_span_mm` apart are all dropped: a chain
    of alike pairs must not make one person of hands no person spans.

    Two persons across a table point their hands towards each other, one person both hands away from the body. On
    development seeds 13000-14029, of the stereo hands with at least 20 triangulated frames, one person's two hands'
    median directions agreed by 0.48 to 0.98 (median 0.87; 59 of 60 pairs at least 0.5 and their anchors within
    600 mm), two persons' by -1.00 to -0.40 (119 pairs); the truth's, on seeds 9000-14029: 0.32 to 1.00 and -1.00
    to -0.14."""
    n = len(anchors)
    centre = median_anchors(anchors)
    i, j = np.triu_indices(n, 1)
    span = np.linalg.norm(centre[i] - centre[j], axis=1)  # NaN for a hand without anchors
    with np.errstate(invalid="ignore"):
        alike = np.sum(directions[i] * directions[j], axis=1) >= min_agreement
        alike &= (counts[i] >= min_frames) & (counts[j] >= min_frames)
        if max_span_mm is not None:
            alike &= span <= max_span_mm
            far = span > max_span_mm
    pairs = np.stack([i[alike], j[alike]], axis=1)
    if max_span_mm is not None and len(pairs):
        group = hand_groups(n, pairs)
        spread = np.unique(group[i[far & (group[i] == group[j])]])  # groups holding two hands too far apart
        pairs = pairs[~np.isin(group[pairs[:, 0]], spread)]
    return pairs


def hand_groups(n: int, pairs: np.ndarray) -> np.ndarray:
    """(n,) per hand the smallest index of the hands it is joined to through `pairs` (K, 2) (itself when alone)."""
    root = np.arange(n)

    def find(k: int) -> int:
        while root[k] != k:
            k = int(root[k])
        return k

    for a, b in np.asarray(pairs, dtype=np.int64).reshape(-1, 2):
        ra, rb = find(int(a)), find(int(b))
        root[max(ra, rb)] = min(ra, rb)
    return np.array([find(k) for k in range(n)], dtype=np.int64)


def persons_of_hands(groups: list[list[Track]], cameras: Sequence[Camera], params: AssociationParams) -> list[int]:
    """0/1 per hand (group of tracklets): split along the principal axis of the forearm anchors."""
    anchors, wrists = forearm_anchors(groups, params)
    return split_persons(anchors, wrists, cameras)


def split_persons(anchors: list[np.ndarray], wrists: list[np.ndarray], cameras: Sequence[Camera]) -> list[int]:
    """0/1 per hand from its forearm anchors (F, 3) and wrists (F, 3) (module docstring of
    :mod:`hands3d.association.associate`, 6)."""
    n = len(anchors)
    if n == 0:
        return []
    person = np.zeros(n, dtype=int)
    if n > 1 and sum(len(a) for a in anchors) >= 2:
        position = _positions_along_persons(anchors)
        filled = np.nan_to_num(position, nan=np.nanmedian(position))
        order = np.argsort(filled)
        weight = np.array([len(a) for a in anchors], dtype=np.float64)
        person[order[_two_means(filled[order], weight[order]):]] = 1
    return nearer_first(person, wrists, cameras)


def person_positions(anchors: list[np.ndarray]) -> np.ndarray:
    """(H,) per hand, where its forearm anchors (F, 3) lie between the two persons (mm): the median of their
    positions along the principal axis of all anchors, minus the threshold between the two persons that the
    two-means of :func:`split_persons` finds among the hands with anchors (halfway between the first person's last
    hand and the second's first). Hands of different persons have opposite signs (which is which is arbitrary);
    NaN for a hand without anchors, all NaN with fewer than two hands with anchors."""
    position = _positions_along_persons(anchors)
    known = np.flatnonzero(np.isfinite(position))
    if known.size < 2:
        return np.full(len(anchors), np.nan)
    order = known[np.argsort(position[known])]
    split = _two_means(position[order], np.array([len(anchors[k]) for k in order], dtype=np.float64))
    return position - 0.5 * float(position[order[split - 1]] + position[order[split]])


def _positions_along_persons(anchors: list[np.ndarray]) -> np.ndarray:
    """(H,) median position of each hand's forearm anchors (F, 3) along the principal axis of all anchors (NaN for a
    hand without anchors; all NaN without anchors at all)."""
    if not any(len(a) for a in anchors):
        return np.full(len(anchors), np.nan)
    all_anchors = np.concatenate([a for a in anchors if len(a)])
    centred = all_anchors - all_anchors.mean(axis=0)
    axis = np.linalg.svd(centred, full_matrices=False)[2][0]
    return np.array([np.median(a @ axis) if len(a) else np.nan for a in anchors])


def _two_means(pos: np.ndarray, w: np.ndarray) -> int:
    """1D two-means of sorted positions (H,) >= 2 with weights (H,): the index of the second part's first."""
    best, split = np.inf, 1
    for s in range(1, len(pos)):
        cost = 0.0
        for part, wp in ((pos[:s], w[:s]), (pos[s:], w[s:])):
            mean = np.average(part, weights=wp + 1e-9)
            cost += float(np.sum((wp + 1e-9) * (part - mean) ** 2))
        if cost < best:
            best, split = cost, s
    return split


def nearer_first(person: np.ndarray, wrists: list[np.ndarray], cameras: Sequence[Camera]) -> list[int]:
    """(H,) 0/1 per hand, numbered so that person 0 is the one whose hands (median wrist of all their (F, 3)
    `wrists`) are nearer to camera 1's centre."""
    person = np.asarray(person, dtype=int)
    centre = cameras[0].center
    dist = []
    for label in (0, 1):
        members = [w for w, p in zip(wrists, person) if p == label and len(w)]
        dist.append(np.linalg.norm(np.median(np.concatenate(members), axis=0) - centre) if members else np.inf)
    if dist[1] < dist[0]:
        person = 1 - person
    return [int(x) for x in person]


def _weighted_median(points: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """(H, 3) points, (S, H) weights -> (S, 3) per row of weights the weighted median of each coordinate."""
    out = np.empty((weights.shape[0], points.shape[1]))
    for axis in range(points.shape[1]):
        order = np.argsort(points[:, axis], kind="stable")
        cumulative = np.cumsum(weights[:, order], axis=1)  # (S, H)
        half = np.argmax(cumulative >= 0.5 * cumulative[:, -1:], axis=1)
        out[:, axis] = points[order[half], axis]
    return out


#: hands above which :func:`persons_together` keeps the persons it was given (2^(H-1) partitions are tried)
MAX_JOINT_HANDS = 14


def persons_together(anchors: list[np.ndarray], presence: np.ndarray, sides: np.ndarray, wrists: list[np.ndarray],
                     cameras: Sequence[Camera], initial: Sequence[int], crowd_mm: float,
                     stereo: np.ndarray | None = None, max_span_mm: float | None = None,
                     pinned: np.ndarray | None = None, alike: np.ndarray | None = None) -> list[int]:
    """0/1 per hand, every hand at once, stereo and one-view: two persons, each with at most two hands at a time.

    anchors: per hand its forearm anchors (F_h, 3) (finite rows); presence: (H, F) bool, the frames each hand is
    seen in; sides: (H,) +1 / -1 for a hand confidently right / left, 0 when unknown; wrists: per hand (F_h, 3);
    initial: the persons to keep when there are more than :data:`MAX_JOINT_HANDS` hands.
    Of all splits of the hands into two persons, the one with the least cost: the anchors' spread (sum over hands
    of frames x squared distance (mm^2) from the hand's median anchor to its person's centre, the weighted median
    of its hands' anchors; at most `crowd_mm`^2, so that one hand placed far off by a poor depth does not decide)
    plus `crowd_mm`^2 for every frame where a person would have three hands or more, or two confident hands of one
    side.
    stereo: (H,) bool, the hands placed by triangulation (their anchors are trusted); two of them whose median
    anchors lie more than `max_span_mm` apart are never one person (a person's forearm anchors, near the elbows,
    are closer), unless every split breaks that.
    pinned: (H,) int, -1 for a free hand, else the person (numbered as in `initial`) the hand belongs to: it is put
    with that person's stereo hand of the most anchors and apart from the other person's, unless every split left
    by `max_span_mm` breaks that (:func:`hands3d.association.one_view.pointing_vote`).
    alike: (K, 2) pairs of hands that point alike (:func:`pointing_alike`): each pair is one person, unless every
    split left by `max_span_mm` breaks that (before the pins: a pin is weaker evidence).
    Person 0 is the one nearer camera 1 (:func:`nearer_first`).
    """
    n = len(anchors)
    if n < 2 or n > MAX_JOINT_HANDS:
        return [int(p) for p in initial]
    weight = np.array([len(a) for a in anchors], dtype=np.float64)
    centre = median_anchors(anchors)
    known = np.isfinite(centre).all(axis=1)
    weight = np.where(known, weight, 0.0)
    centre = np.where(known[:, None], centre, 0.0)
    # every split with hand 0 in person 0: (S, H) membership of person 1
    codes = np.arange(2 ** (n - 1))
    member = ((codes[:, None] >> np.arange(n - 1)[None]) & 1).astype(bool)
    member = np.concatenate([np.zeros((codes.size, 1), bool), member], axis=1)  # (S, H)
    cost = np.zeros(codes.size)
    patterns, frames = np.unique(np.asarray(presence, bool).T, axis=0, return_counts=True)  # (P, H), (P,)
    present = patterns.T.astype(np.float64)  # (H, P): which hands each pattern of frames holds
    right, left = (sides > 0).astype(np.float64), (sides < 0).astype(np.float64)
    for mine in (member, ~member):
        w = mine * weight[None]  # (S, H)
        middle = _weighted_median(centre, w)  # (S, 3)
        far = np.minimum(np.sum((centre[None] - middle[:, None]) ** 2, axis=-1), crowd_mm ** 2)  # (S, H)
        cost += np.sum(w * far, axis=1)
        crowd = (mine @ present) >= 3  # (S, P): the pattern gives a person three hands or more
        crowd |= ((mine * right) @ present >= 2) | ((mine * left) @ present >= 2)
        cost += crowd_mm ** 2 * (crowd @ frames)
    if max_span_mm is not None and stereo is not None:
        trusted = np.flatnonzero(np.asarray(stereo, bool) & known)
        i, j = np.triu_indices(trusted.size, 1)
        far = np.linalg.norm(centre[trusted[i]] - centre[trusted[j]], axis=-1) > max_span_mm
        a, b = trusted[i[far]], trusted[j[far]]
        together = np.any(member[:, a] == member[:, b], axis=1)  # (S,) a split that puts such two in one person
        if not together.all():
            cost = np.where(together, np.inf, cost)
    if alike is not None and len(alike):
        kept = np.all(member[:, alike[:, 0]] == member[:, alike[:, 1]], axis=1)  # (S,)
        if (kept & np.isfinite(cost)).any():
            cost = np.where(kept, cost, np.inf)
    if pinned is not None and stereo is not None:
        ok = _pinned_splits(member, np.asarray(pinned), np.asarray(stereo, bool) & known, weight, initial)
        if (ok & np.isfinite(cost)).any():
            cost = np.where(ok, cost, np.inf)
    best = member[int(np.argmin(cost))].astype(int)
    return nearer_first(best, wrists, cameras)


def _pinned_splits(member: np.ndarray, pinned: np.ndarray, stereo: np.ndarray, weight: np.ndarray,
                   initial: Sequence[int]) -> np.ndarray:
    """(S,) bool: the splits `member` (S, H) that put every pinned hand (`pinned` (H,) >= 0, a person of `initial`)
    with that person's stereo hand of the largest `weight` and apart from the other person's."""
    initial = np.asarray(initial)
    ok = np.ones(member.shape[0], dtype=bool)
    for hand in np.flatnonzero(pinned >= 0):
        for person, same in ((pinned[hand], True), (1 - pinned[hand], False)):
            refs = np.flatnonzero(stereo & (initial == person))
            if refs.size:
                ref = refs[np.argmax(weight[refs])]
                ok &= (member[:, hand] == member[:, ref]) == same
    return ok


def side_score(tracks: Sequence[Track], views: list[ViewDetections], params: AssociationParams) -> float:
    votes = np.concatenate([np.asarray(tr.stereo_votes, dtype=np.float64) for tr in tracks])
    labels, scores = [], []
    for tr in tracks:
        for _, c, row in tr.observations:
            labels.append(views[c].label[row])
            scores.append(views[c].score[row])
    return side_from_evidence(votes, np.array(labels), np.array(scores), evidence_scale=1.0,
                              label_weight=params.side_label_weight)[1]
