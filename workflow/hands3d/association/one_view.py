"""Hands that one camera only sees: tracks of their own, with a person and a side.

The stereo tracker (:mod:`hands3d.association.tracker`) starts a track only from a pair of views, so a hand
that the other camera never sees (hidden behind the body or an object for the whole session) would get no
track at all. After the stereo tracks are final, the detections no track took are linked over time, per
camera, into one-view tracklets:

- frame by frame, the Hungarian method on the median landmark distance (px) to each tracklet's last
  detection, gated by ``mono_gate_px`` growing by ``mono_gate_growth_px`` per missed frame up to
  ``mono_gate_max_px``; a tracklet ends after ``max_gap_frames`` frames without a detection;
- a tracklet is kept with at least ``one_view_min_frames`` detections, unless most of its detections lie on a
  detection a track already took in the same frame (a duplicate of a tracked hand);
- a tracklet whose size-placed forearm anchors move for good from near one person's stereo hands to near the
  other's (``one_view_person_change_evidence`` votes each side) is cut there: linked in the image alone, it has
  passed onto the partner's hand (:func:`split_person_changes`).

Each kept tracklet is one hand. Its position in 3D is estimated from its size
(:func:`hands3d.geometry.size_depth.place_shape` with MediaPipe's metric world landmarks, rescaled by how much
larger the session's stereo hands are than MediaPipe's world landmarks of them), so that it gets a person like the
stereo hands (here the person whose stereo hands' forearm anchors are nearest to its own; with
``one_view_person_sizes``, the hand is placed with each person's own hand size in turn, :func:`place_by_person`:
children's and adults' hands differ by half, and one size for everyone puts a child's hand twice as far; with
``persons_together`` the association then decides the persons of all hands at once,
:func:`hands3d.association.identity.persons_together`, and the sides again; a hand whose forearm points in
its image clearly at one person, :func:`pointing_vote`, stays with that person there, when the persons' stereo hands
are trusted, :func:`persons_apart`). Its side: if that
person has a stereo hand over most of its frames and that hand's side is confident, the other side (one person,
one left and one right hand); otherwise MediaPipe's labels, weighted by their scores, with two one-view hands of one
person seen together given opposite sides (:func:`one_view_sides`).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import pandas as pd

from hands3d.association.identity import forearm_anchors, split_persons
from hands3d.association.pairing import StereoCandidates
from hands3d.association.params import AssociationParams
from hands3d.association.side_changes import side_change_points
from hands3d.association.tracks import Track, assign, hand_frames, nanmedian_last
from hands3d.association.views import ViewDetections
from hands3d.geometry.camera import Camera
from hands3d.geometry.size_depth import place_shape
from hands3d.reconstruction.mediapipe_shape import rays_through_centres
from hands3d.skeleton import PALM_LINKS, link_lengths

log = logging.getLogger(__name__)


@dataclass
class OneViewHand:
    """A hand seen by one camera: view index, its detections' rows in that view (frame order), and once known
    its person, side and per-frame 3D forearm anchors (F, 3) and wrists (F, 3) (world, mm; NaN where unknown)."""

    view: int
    rows: np.ndarray
    person: int = 0
    side: str = "Right"
    anchors: np.ndarray | None = None
    wrists: np.ndarray | None = None


def link_tracklets(view: ViewDetections, free: np.ndarray, params: AssociationParams) -> list[np.ndarray]:
    """The free detections of one view linked over time: a list of row arrays, each in frame order.

    free: (N,) bool, the view's detections no track took.
    """
    rows = np.flatnonzero(free)
    if rows.size == 0:
        return []
    frames = view.frame[rows]
    active: list[list[int]] = []
    finished: list[list[int]] = []
    for f in np.unique(frames):  # per-frame loop over a view's frames; each step is vectorised
        now = rows[frames == f]
        alive = [t for t in active if f - view.frame[t[-1]] <= params.max_gap_frames + 1]
        finished += [t for t in active if f - view.frame[t[-1]] > params.max_gap_frames + 1]
        active = alive
        taken: set[int] = set()
        if active:
            last = np.array([t[-1] for t in active])
            d = np.linalg.norm(view.pixels[last][:, None] - view.pixels[now][None], axis=-1)  # (T, D, 21)
            cost = nanmedian_last(np.where(np.isfinite(d), d, np.nan))
            gaps = f - view.frame[last] - 1
            gate = np.minimum(params.mono_gate_px + params.mono_gate_growth_px * gaps, params.mono_gate_max_px)
            cost = np.where(np.isfinite(cost) & (cost <= gate[:, None]), cost, np.inf)
            for i, j in assign(cost, np.inf):
                active[i].append(int(now[j]))
                taken.add(int(now[j]))
        active += [[int(r)] for r in now if int(r) not in taken]
    return [np.array(t) for t in finished + active]


def duplicates_taken(view: ViewDetections, rows: np.ndarray, used: np.ndarray, gate_px: float) -> np.ndarray:
    """(R,) bool: each detection lies on (median landmark distance below `gate_px`) a detection of the same frame
    that a track took (used (N,) bool)."""
    out = np.zeros(rows.size, dtype=bool)
    taken = np.flatnonzero(used)
    if taken.size == 0:
        return out
    for k, r in enumerate(rows):  # per detection of a tracklet, a handful of candidates each
        same = taken[view.frame[taken] == view.frame[r]]
        if same.size:
            d = np.linalg.norm(view.pixels[same] - view.pixels[r][None], axis=-1)
            out[k] = bool((nanmedian_last(np.where(np.isfinite(d), d, np.nan)) < gate_px).any())
    return out


def _palm_ratio(world_mm: np.ndarray, stereo_joints: Sequence[np.ndarray]) -> float:
    """The ratio of the median palm link lengths of `stereo_joints` ((F, 21, 3) arrays) and of MediaPipe's world
    landmarks `world_mm` (N, 21, 3); NaN when either is missing or degenerate."""
    mp = np.nanmedian(link_lengths(world_mm, PALM_LINKS)) if len(world_mm) else np.nan
    joints = [j for j in stereo_joints if len(j)]
    st = np.nanmedian(link_lengths(np.concatenate(joints), PALM_LINKS)) if joints else np.nan
    return float(st / mp) if np.isfinite(st) and np.isfinite(mp) and mp > 0 else float("nan")


def size_scale(world_mm: np.ndarray, stereo_joints: Sequence[np.ndarray]) -> float:
    """How much larger the session's stereo hands are than MediaPipe's world landmarks: the ratio of the median
    palm sizes (1 without stereo hands). world_mm: (N, 21, 3); stereo_joints: (F, 21, 3) arrays."""
    ratio = _palm_ratio(world_mm, stereo_joints)
    return ratio if np.isfinite(ratio) else 1.0


def person_scales(groups: Sequence[Sequence[Track]], persons: Sequence[int], views: Sequence[ViewDetections]
                  ) -> dict[int, float]:
    """person -> how much larger that person's stereo hands are than MediaPipe's world landmarks of them (ratio of
    the median palm link lengths; persons without stereo hands or world landmarks are left out)."""
    out: dict[int, float] = {}
    for p in sorted(set(persons)):
        joints = [np.asarray(tr.stereo_joints).reshape(-1, 21, 3) for g, q in zip(groups, persons) if q == p
                  for tr in g if tr.n_stereo]
        world = [views[c].world[row] for g, q in zip(groups, persons) if q == p for tr in g
                 for _, c, row in tr.observations if views[c].world is not None]
        ratio = _palm_ratio(np.asarray(world).reshape(-1, 21, 3) * 1000.0, joints)
        if np.isfinite(ratio):
            out[p] = ratio
    return out


def place_by_person(hand: OneViewHand, view: ViewDetections, centre: dict[int, np.ndarray], scales: dict[int, float],
                    forearm_mm: float) -> None:
    """The person of a one-view hand tried as each person in turn: placed with that person's hand size
    (`scales`, :func:`person_scales`), the hand's median forearm anchor lies at some distance from that person's
    centre (median forearm anchor of their stereo hands); the nearest wins, and the hand keeps the wrists and
    anchors that person's size gives it (updated in place)."""
    best = None
    for p in centre:
        wrists, anchors = estimate_positions(view, hand.rows, view.world[hand.rows] * 1000.0, scales[p], forearm_mm)
        finite = anchors[np.isfinite(anchors).all(axis=1)]
        if not len(finite):
            continue
        distance = float(np.linalg.norm(np.median(finite, axis=0) - centre[p]))
        if best is None or distance < best[0]:
            best = (distance, p, wrists, anchors)
    if best is not None:
        _, hand.person, hand.wrists, hand.anchors = best


def estimate_positions(view: ViewDetections, rows: np.ndarray, world_mm: np.ndarray, scale: float,
                       forearm_mm: float) -> tuple[np.ndarray, np.ndarray]:
    """Per detection, the hand's wrist and forearm anchor in 3D from its size (world, mm).

    rows: (R,) detections of `view`; world_mm: (R, 21, 3) their MediaPipe world landmarks (mm). Returns wrists
    (R, 3) and anchors (R, 3), NaN where unknown.
    """
    camera: Camera = view.camera
    pixels = view.pixels[rows]
    shape = np.einsum("hxy,hly->hlx", rays_through_centres(pixels, camera), world_mm * scale)
    t, _, _ = place_shape(view.normalized[rows], shape)
    in_camera = shape + t[:, None, :]
    world = (in_camera - camera.T) @ camera.R
    forward = world[:, 9] - world[:, 0]
    with np.errstate(invalid="ignore", divide="ignore"):
        forward /= np.linalg.norm(forward, axis=-1, keepdims=True)
    return world[:, 0], world[:, 0] - forearm_mm * forward


def one_view_hands(views: list[ViewDetections], used: list[np.ndarray], groups: list[list[Track]],
                   persons: list[int], sides: list[str], side_scores: list[float], cameras: Sequence[Camera],
                   params: AssociationParams) -> list[OneViewHand]:
    """The hands only one camera sees (module docstring), with person and side, for the stereo hands `groups`
    (their `persons`, `sides`, `side_scores`); `used` (per view (N,) bool) marks the detections tracks took and
    is updated with the new hands' detections."""
    stereo_anchors, stereo_wrists = forearm_anchors(groups, params)
    stereo_joints = [np.array(tr.stereo_joints).reshape(-1, 21, 3) for g in groups for tr in g]
    hands: list[OneViewHand] = []
    for v, view in enumerate(views):
        if len(view) == 0 or view.world is None:
            continue
        free = ~used[v]
        for rows in link_tracklets(view, free, params):
            if rows.size < params.one_view_min_frames:
                continue
            if duplicates_taken(view, rows, used[v], 0.5 * params.mono_gate_px).mean() > 0.5:
                continue
            hands.append(OneViewHand(v, rows))
    if not hands:
        return []
    scale = size_scale(np.concatenate([views[h.view].world[h.rows] for h in hands]) * 1000.0, stereo_joints)
    for h in hands:
        view = views[h.view]
        h.wrists, h.anchors = estimate_positions(view, h.rows, view.world[h.rows] * 1000.0, scale, params.forearm_mm)
    centre = person_centres(stereo_anchors, persons)
    if len(centre) == 2 and params.one_view_person_change_evidence > 0:
        hands = split_person_changes(hands, centre, params.one_view_person_change_evidence,
                                     params.one_view_min_frames)
    for h in hands:
        used[h.view][h.rows] = True
    if not hands:
        return []
    finite = [a[np.isfinite(a).all(axis=1)] for a in (h.anchors for h in hands)]
    scales = person_scales(groups, persons, views) if params.one_view_person_sizes else {}
    if centre and len(scales) >= 2 and set(scales) >= set(centre):
        for h in hands:
            place_by_person(h, views[h.view], centre, scales, params.forearm_mm)
    elif centre:
        for h, a in zip(hands, finite):
            if len(a):
                here = np.median(a, axis=0)
                h.person = min(centre, key=lambda p: float(np.linalg.norm(centre[p] - here)))
    else:
        wrists = [w[np.isfinite(w).all(axis=1)] for w in (h.wrists for h in hands)]
        for h, p in zip(hands, split_persons(finite, wrists, cameras)):
            h.person = p
    decided = one_view_sides(hands, views, groups, persons, sides, side_scores, stereo_anchors, params)
    for h, side in zip(hands, decided):
        h.side = side
    log.info("association: %d hands seen by one camera only (%s)", len(hands),
             ", ".join(f"{cameras[h.view].name} {h.rows.size} frames, person {h.person} {h.side}" for h in hands))
    return hands


def person_votes(anchors: np.ndarray, centre: dict[int, np.ndarray]) -> np.ndarray:
    """(R,) per detection, in [-1, 1]: > 0 nearer the second person's centre (the larger person number), < 0 the
    first's; the difference of the distances in units of half the centres' distance (0 where the anchor is NaN).

    anchors: (R, 3) forearm anchors; centre: two persons -> (3,) median forearm anchor of their stereo hands."""
    first, second = (centre[p] for p in sorted(centre))
    half = 0.5 * float(np.linalg.norm(second - first))
    with np.errstate(invalid="ignore"):
        votes = (np.linalg.norm(anchors - first, axis=1) - np.linalg.norm(anchors - second, axis=1)) / max(half, 1.0)
    return np.clip(np.nan_to_num(votes), -1.0, 1.0)


def pointing_cosines(view: ViewDetections, rows: np.ndarray, point: np.ndarray) -> np.ndarray:
    """(R,) per detection, the cosine between the direction middle MCP -> wrist in the image (back along the
    forearm, towards the hand's owner) and the direction from the wrist to `point` (3,) world (mm), in ideal
    normalised image coordinates; NaN where unknown or where the point lies behind the camera.

    rows: (R,) the detections' rows in `view`."""
    ideal = view.normalized[rows]  # (R, 21, 2)
    wrist = ideal[:, 0]
    back = wrist - ideal[:, 9]  # (R, 2)
    here = view.camera.to_camera(np.asarray(point, dtype=np.float64)[None])[0]
    towards = (here[:2] / here[2] if here[2] > 0 else np.full(2, np.nan))[None] - wrist  # (R, 2)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.sum(back * towards, axis=1) / (np.linalg.norm(back, axis=1) * np.linalg.norm(towards, axis=1))


def pointing_votes(view: ViewDetections, rows: np.ndarray, centre: dict[int, np.ndarray]) -> np.ndarray:
    """(R,) per detection, in [-2, 2]: where its forearm points in the image, > 0 towards the second person (the
    larger person number), < 0 towards the first; NaN where unknown.

    A hand points away from its owner: seen from the wrist, the owner lies back along the forearm, the direction
    middle MCP -> wrist in the image. The vote is cos(angle between that direction and the direction from the
    wrist to the second person's centre) minus the same for the first person's (:func:`pointing_cosines`), in
    ideal normalised image coordinates (no depth needed: a one-view hand's depth is the weak part of its
    size-placed anchors). A centre behind the camera gives NaN.

    rows: (R,) the detections' rows in `view`; centre: two persons -> (3,) world (mm), the median forearm anchor of
    their stereo hands."""
    first, second = (centre[p] for p in sorted(centre))
    return pointing_cosines(view, rows, second) - pointing_cosines(view, rows, first)


def pointing_vote(view: ViewDetections, rows: np.ndarray, centre: dict[int, np.ndarray]) -> float:
    """The mean of :func:`pointing_votes` over a hand's detections (0 where none is known)."""
    return _known_mean(pointing_votes(view, rows, centre))


def pointing_back(view: ViewDetections, rows: np.ndarray, point: np.ndarray) -> float:
    """The mean of :func:`pointing_cosines` towards `point` (3,) over a hand's detections (0 where none is known):
    > 0 where its forearm points back towards the point, < 0 where it points at it."""
    return _known_mean(pointing_cosines(view, rows, point))


def _known_mean(votes: np.ndarray) -> float:
    """The mean of the finite values of (R,) `votes`, 0 without any."""
    votes = votes[np.isfinite(votes)]
    return float(votes.mean()) if votes.size else 0.0


def person_centres(anchors: Sequence[np.ndarray], persons: Sequence[int]) -> dict[int, np.ndarray]:
    """Person -> (3,) the median of the forearm anchors (F_h, 3) of that person's hands (persons without anchors
    left out)."""
    return {p: np.median(np.concatenate(mine), axis=0) for p in sorted(set(persons))
            if (mine := [a for a, q in zip(anchors, persons) if q == p and len(a)])}


def persons_apart(centre: dict[int, np.ndarray], min_separation_mm: float) -> bool:
    """Whether the persons' stereo hands are trusted: two persons' centres (:func:`person_centres` of their stereo
    hands) lying at least `min_separation_mm` apart (on every development session where they lay nearer, 144-591 mm
    against 666-1072 mm, both lay near one true person's hands)."""
    if len(centre) != 2:
        return False
    first, second = (centre[p] for p in sorted(centre))
    return bool(np.linalg.norm(second - first) >= min_separation_mm)


def split_person_changes(hands: list[OneViewHand], centre: dict[int, np.ndarray], min_evidence: float,
                         min_frames: int) -> list[OneViewHand]:
    """One-view hands cut where their detections move for good from near one person to near the other.

    A one-view tracklet is linked in the image alone: when its hand leaves (out of view, or hidden), the
    partner's hand passing nearby in that camera can continue it. Each detection votes for the person whose
    stereo hands' forearm anchors (`centre`) are nearer to its own size-placed anchor (:func:`person_votes`),
    and the votes are cut like a track's side votes (:func:`hands3d.association.side_changes.side_change_points`
    with `min_evidence`). Parts with fewer than `min_frames` detections are dropped (their detections stay free)."""
    out: list[OneViewHand] = []
    for h in hands:
        cuts = side_change_points(person_votes(h.anchors, centre), min_evidence)
        if not cuts:
            out.append(h)
            continue
        bounds = [0, *cuts, h.rows.size]
        parts = [OneViewHand(h.view, h.rows[a:b], anchors=h.anchors[a:b], wrists=h.wrists[a:b])
                 for a, b in zip(bounds[:-1], bounds[1:])]
        kept = [part for part in parts if part.rows.size >= min_frames]
        log.info("association: a one-view hand of %d detections moves between the persons at its "
                 "detections %s: %d of its %d parts kept", h.rows.size, cuts, len(kept), len(parts))
        out += kept
    return out


def label_side(view: ViewDetections, rows: np.ndarray, min_agreement: float | None) -> float:
    """+1 / -1 when the MediaPipe labels of a one-view hand's detections (`rows` of `view`) say right / left in at
    least `min_agreement` of their score-weighted votes, else 0 (also when `min_agreement` is None).

    The persons of all hands are decided together with such a side as confident
    (:func:`hands3d.association.identity.persons_together`: a person never holds two confident hands of one side
    at once). A stereo hand's side comes from its 3D chirality; a one-view hand has only its labels, which for
    one hand over a whole session rarely agree this much unless they are right."""
    if min_agreement is None or rows.size == 0:
        return 0.0
    weights = view.score[rows] * (view.label[rows] != 0)
    total = float(weights.sum())
    if total <= 0:
        return 0.0
    right = float(np.sum(weights * (view.label[rows] > 0))) / total
    return 1.0 if right >= min_agreement else -1.0 if 1.0 - right >= min_agreement else 0.0


def stereo_side(hand: OneViewHand, view: ViewDetections, groups: list[list[Track]], persons: list[int],
                sides: list[str], side_scores: list[float], params: AssociationParams) -> int:
    """+1 (right) / -1 (left) when the hand's person has a confident stereo hand of the other side over more than
    half of its frames (and none of that side over more than half), else 0."""
    frames = view.frame[hand.rows]
    covered = {"Left": np.zeros(frames.size, bool), "Right": np.zeros(frames.size, bool)}
    for group, person, side, score in zip(groups, persons, sides, side_scores):
        if person != hand.person or abs(score) < params.side_min_evidence:
            continue
        covered[side] |= np.isin(frames, hand_frames(group))
    share = {side: float(c.mean()) for side, c in covered.items()}
    if share["Left"] > 0.5 and share["Right"] <= 0.5:
        return 1
    if share["Right"] > 0.5 and share["Left"] <= 0.5:
        return -1
    return 0


def label_vote(view: ViewDetections, rows: np.ndarray) -> float:
    """The score-weighted sum of the MediaPipe labels of a hand's detections (`rows` of `view`): > 0 right."""
    return float(np.sum(view.label[rows] * view.score[rows]))


#: one-view hands of one person above which :func:`one_view_sides` decides their sides one at a time
MAX_JOINT_SIDES = 12


def one_view_sides(hands: list[OneViewHand], views: list[ViewDetections], groups: list[list[Track]],
                   persons: list[int], sides: list[str], side_scores: list[float], stereo_anchors: Sequence[np.ndarray],
                   params: AssociationParams) -> list[str]:
    """The sides of all one-view hands, decided per person together; stereo_anchors: per stereo hand (group) its
    forearm anchors (F_h, 3) (:func:`hands3d.association.identity.forearm_anchors`).

    Each hand alone: the other side of its person's confident stereo hand over most of its frames
    (:func:`stereo_side`, kept as decided), else the side of its labels' score-weighted vote (:func:`label_vote`).
    Two one-view hands of one person seen together in more than half of the shorter one's frames, in most of which
    that person has no stereo hand, are that person's two hands (one person, one left and one right hand): they get
    opposite sides. (With a stereo hand there too, the person would hold three hands: some person is wrong, and the
    sides are left to each hand.) Of the person's assignments of sides, the one that breaks fewest such pairs, then
    contradicts the least label evidence (the sum of |vote| of the hands given the side against their vote); ties
    keep each hand's own side. Only when the persons are trusted (:func:`persons_apart` with
    ``trusted_persons_min_separation_mm``; on development seeds, hands put with the wrong person turned right sides
    wrong); with more than :data:`MAX_JOINT_SIDES` free hands in one person, or ``one_view_sides_together`` off, each
    hand alone.
    """
    if not hands:
        return []
    forced = np.array([stereo_side(h, views[h.view], groups, persons, sides, side_scores, params) for h in hands])
    vote = np.array([label_vote(views[h.view], h.rows) for h in hands])
    alone = np.where(forced != 0, forced, np.where(vote >= 0, 1, -1))
    out = alone.copy()
    if params.one_view_sides_together and persons_apart(person_centres(stereo_anchors, persons),
                                                        params.trusted_persons_min_separation_mm):
        frames = [views[h.view].frame[h.rows] for h in hands]
        for person in sorted({h.person for h in hands}):
            stereo = np.unique(np.concatenate([hand_frames(g) for g, p in zip(groups, persons) if p == person]
                                              + [np.zeros(0, np.int64)]))
            free = [k for k, h in enumerate(hands) if h.person == person and forced[k] == 0]
            mine = [k for k, h in enumerate(hands) if h.person == person]
            if not free or len(free) > MAX_JOINT_SIDES:
                continue
            together = {(i, j): np.intersect1d(frames[i], frames[j]) for a, i in enumerate(mine) for j in mine[a + 1:]}
            pairs = [(i, j) for (i, j), shared in together.items()
                     if shared.size > 0.5 * min(frames[i].size, frames[j].size)
                     and np.isin(shared, stereo).mean() <= 0.5]
            if not pairs:
                continue
            codes = np.arange(2 ** len(free))
            choice = np.where((codes[:, None] >> np.arange(len(free))[None]) & 1, 1, -1)  # (S, m) sides of `free`
            side = np.tile(alone, (codes.size, 1))  # (S, H)
            side[:, free] = choice
            broken = sum((side[:, i] == side[:, j]).astype(np.int64) for i, j in pairs)  # (S,)
            against = np.sum(np.abs(vote[free])[None] * (choice * np.sign(vote[free])[None] < 0), axis=1)
            moved = np.sum(choice != alone[free][None], axis=1)
            best = np.lexsort((moved, against, broken))[0]
            out[free] = choice[best]
        changed = np.flatnonzero(out != alone)
        if changed.size:
            log.info("association: one-view hands seen together with another of their person given the other side: "
                     "%s", [(cameras_frames(views[hands[k].view], hands[k].rows), "Right" if out[k] > 0 else "Left")
                            for k in changed])
    return ["Right" if s > 0 else "Left" for s in out]


def cameras_frames(view: ViewDetections, rows: np.ndarray) -> str:
    """'FC1 frames 117-145' for a hand's detections (`rows` of `view`), for the log."""
    frames = view.frame[rows]
    return f"{view.camera.name} frames {int(frames.min())}-{int(frames.max())}" if frames.size else view.camera.name


def same_hands(hands: list[OneViewHand], views: list[ViewDetections], groups: list[list[Track]], persons: list[int],
               sides: list[str], max_overlap: float = 0.1) -> list[int]:
    """Which hand each one-view hand is: the index of a stereo hand (into `groups`) or of an earlier one-view hand
    (len(groups) + its index) of the same person and side that it does not overlap in time (at most
    `max_overlap` of its frames in common), or its own index (len(groups) + k) when there is none or more than one.

    One person has one left and one right hand: two tracks of the same person and side that never coexist are
    one hand seen at different times (e.g. by one camera, then the other, or before and after a long gap)."""
    owners_frames = [hand_frames(g) for g in groups]
    owners_key: list[tuple[int, str] | None] = [(p, s) for p, s in zip(persons, sides)]
    out: list[int] = []
    for k, hand in enumerate(hands):
        frames = views[hand.view].frame[hand.rows]
        matches = [i for i, (key, seen) in enumerate(zip(owners_key, owners_frames))
                   if key == (hand.person, hand.side) and np.isin(frames, seen).mean() <= max_overlap]
        target = len(groups) + k
        if len(matches) == 1:
            i = matches[0]
            target = i if i < len(groups) else out[i - len(groups)]
            owners_frames[i] = np.union1d(owners_frames[i], frames)
        out.append(target)
        owners_key.append((hand.person, hand.side) if target == len(groups) + k else None)
        owners_frames.append(frames)
    return out


def hands_paired_in_stereo(hands: list[OneViewHand], views: Sequence[ViewDetections], cand: StereoCandidates,
                           held: Sequence[tuple[int, int, int, int]], n_stereo: int, owners: Sequence[int],
                           gate_px: float, min_pairs: int) -> tuple[list[int], list[np.ndarray]]:
    """Which stereo hand a one-view hand not joined to a stereo hand is, by the pairs its detections make with that
    hand's.

    A one-view hand is made of detections no stereo hand took, so where the stereo hand holds the other camera's
    detection alone, the two may be one hand seen by both cameras and split between two tracks (a stereo track
    released by one camera and continued by the other's one-view hand). Two views that triangulate into one hand
    outrank how each was tracked: the one-view hand k (owners[k] >= n_stereo: joined to no stereo hand, on its own
    or joined to another one-view hand by their person and side alone) is stereo hand g's when, in at least
    `min_pairs` frames and in more than half of the frames where g holds the other camera's detection alone, that
    detection and k's pair consistently (candidates' ``fill_cost`` at most `gate_px`, the two views not looking like
    two hands). Of several such stereo hands, the one with the most such frames. The
    hands are taken in order, and a joined hand's detections count as g's for the next.

    held: the stereo hands' detections as records (frame, view, row, group), row the detection's index in its view;
    owners: :func:`same_hands`' result. Returns the owners updated, and per hand the rows (of its view) it keeps:
    where g already holds a detection of k's camera, k's detection goes to no hand.
    """
    owners = list(owners)
    kept = [h.rows for h in hands]
    table = pd.DataFrame(list(held), columns=["frame", "view", "row", "group"])
    table = table[(table["view"] < 2) & (table["group"] < n_stereo)].drop_duplicates(["frame", "view", "row"])
    if table.empty or len(cand.row_a) == 0 or min_pairs <= 0:
        return owners, kept
    alone = table[table.groupby(["group", "frame"])["view"].transform("nunique") == 1]
    index = pd.DataFrame({"row_a": cand.row_a, "row_b": cand.row_b, "k": np.arange(len(cand.row_a))})
    for k, hand in enumerate(hands):
        if owners[k] < n_stereo or hand.view > 1:
            continue
        mine = pd.DataFrame({"frame": views[hand.view].frame[hand.rows], "mine": hand.rows})
        other = alone[alone["view"] == 1 - hand.view].merge(mine, on="frame")
        if other.empty:
            continue
        a, b = ("mine", "row") if hand.view == 0 else ("row", "mine")
        pairs = other.merge(index, left_on=[a, b], right_on=["row_a", "row_b"], how="left")
        at = pairs["k"].to_numpy()
        found = np.isfinite(at)
        ok = np.zeros(len(pairs), dtype=bool)
        idx = at[found].astype(np.int64)
        ok[found] = (cand.fill_cost[idx] <= gate_px) & ~cand.two_hands[idx]
        count = pd.DataFrame({"group": pairs["group"].to_numpy(), "ok": ok}).groupby("group")["ok"].agg(["sum", "size"])
        good = count[(count["sum"] >= min_pairs) & (count["sum"] > 0.5 * count["size"])]
        if good.empty:
            continue
        g = int(good["sum"].idxmax())
        same_view = table[(table["group"] == g) & (table["view"] == hand.view)]["frame"].to_numpy()
        kept[k] = hand.rows[~np.isin(views[hand.view].frame[hand.rows], same_view)]
        owners[k] = g
        # g now holds these detections: a later one-view hand of this camera cannot take the same frames
        table = pd.concat([table, pd.DataFrame({"frame": views[hand.view].frame[kept[k]], "view": hand.view,
                                                "row": kept[k], "group": g})], ignore_index=True)
        alone = table[table.groupby(["group", "frame"])["view"].transform("nunique") == 1]
        log.info("association: a one-view hand of camera %d (%d detections) pairs with stereo hand %d in %d of %d "
                 "frames: joined to it", hand.view, hand.rows.size, g, int(good.loc[g, "sum"]),
                 int(good.loc[g, "size"]))
    return owners, kept
