"""Hand association across views and over time: which detection in which camera is which hand.

Method, per frame ``t``:

1. Cross-view pairing (cameras 1 and 2). Every pair (detection i of camera 1, detection j of camera 2) of
   the session is triangulated at once (all 21 landmarks, :func:`hands3d.geometry.triangulation.triangulate`).
   A pair is admissible when at least ``min_landmarks`` landmarks reproject within ``landmark_gate_px``
   and the triangulated palm (wrist to MCPs) is between ``min_palm_mm`` and ``max_palm_mm``. Its cost is
   the median landmark reprojection error (px), plus ``handedness_prior_weight_px`` when the two views'
   MediaPipe labels disagree (a weak prior), plus ``two_hands_penalty_px`` when the two views look like two hands
   (labels differing and MediaPipe world landmarks agreeing less than ``two_hands_world_agreement``,
   :func:`hands3d.association.pairing.look_like_two_hands`), plus ``conflict_weight`` times the 2D track
   conflict: how much worse one existing track explains both detections than the best track of each detection
   explains it alone (distances to the tracks' predicted projections, capped at ``mono_gate_px``). The conflict is
   about 0 for a true pair or a new hand and large for a "ghost" that joins two different tracked hands;
   only confirmed tracks (``min_track_frames`` triangulated frames) count. A globally optimal assignment
   (Hungarian, with "unpaired" options) keeps a pair only when its cost is below ``cross_view_gate_px``:
   a hand seen by one camera only is never forced onto another hand.
2. Tracks in 3D. Each pair is a triangulated hand; pairs are assigned to the tracks' predicted hands
   (alpha-beta constant-velocity model of the centroid, ``position_smoothing``, ``velocity_smoothing``,
   ``velocity_decay``; the hand's shape is carried along) by the Hungarian method on the median joint
   distance. The gate (``track_gate_mm`` growing by ``track_gate_growth_mm`` per missed frame up to
   ``track_gate_max_mm``) applies to that distance plus ``side_mismatch_mm`` times the contradiction
   between the pair's left/right vote and the track's side so far, plus ``slide_penalty`` times the slide
   below; the ranking also adds ``gap_penalty_mm`` per missed frame. Unmatched pairs start new tracks.
3. One-view detections. Detections not in a pair attach to confirmed tracks not updated in this frame by
   the median 2D distance to the track's predicted projection (Hungarian per camera, gate ``mono_gate_px``
   growing by ``mono_gate_growth_px`` per missed frame); a track takes at most one per frame. Such a track
   follows the image at its predicted depth and stops extrapolating along the viewing ray; its position
   along that ray becomes uncertain by ``mono_depth_growth_mm`` per frame (up to ``mono_depth_max_mm``).
   When another view or a pair sees the hand again, the track may slide along that ray to meet it (at a
   cost of ``slide_penalty`` mm, or px, per mm), and a pair only joins a one-view track if its detection
   in that view is within the one-view gate. Extra cameras (V > 2) join a stereo hand whose projection
   fits within ``landmark_gate_px``.
4. Offline: a track survives ``max_gap_frames`` frames without detections; tracks with fewer than
   ``min_track_frames`` triangulated frames are dropped; a track whose triangulated frames vote for one side and
   then for the other (``side_change_evidence`` votes each, :mod:`hands3d.association.side_changes`) has
   passed from one hand to another and is cut there; tracks that overlap in time without ever holding
   detections of the same camera in the same frame, and whose detections lie where the other's hand
   projects (within the one-view gate), are merged (``merge_overlapping``: one hand that got a second
   track while its first one had lost its depth); tracklets of one hand separated by a gap are stitched
   (Hungarian on ends x starts, ``stitch_*``; with ``stitch_stereo_gaps`` the gap is counted between
   triangulated frames, and where a one-view tail of one tracklet overlaps the next one, each frame's detection
   stays with the tracklet whose triangulated frame is nearer; two tracklets whose forearm anchors (step 6) lie
   at least ``stitch_person_margin_mm`` on opposite sides of the split between the two persons, made over the
   tracklets, are not stitched: the partner's hand, seen in stereo where a lost hand was, is not that hand);
   tracks are extended backwards in time with one-view detections before their first triangulated frame
   (``extend_backward``).
   Cross-view repair (``repair_splits``, :mod:`hands3d.association.repair`): once the session is tracked, a
   run of clear stereo pairs (each detection's unique best pair) whose two views sit on two different tracks,
   one of which holds an incompatible detection in the other view, is given the one track its 3D positions
   continue; the conflict penalty of step 1 cannot keep a past mistake.
   Ghosts: a hand whose stereo pairs' two views disagree in MediaPipe's world landmarks (median bone-direction
   dot product below ``ghost_min_world_agreement``) and whose pairs' views' labels differ in more than
   ``ghost_min_mixed_labels`` of them, or whose views' bones point apart (below ``ghost_opposed_world_agreement``)
   while its pairs reproject ``ghost_opposed_cost_ratio`` times worse (median) than the session's, or (off by
   default) whose pairs reproject ``ghost_cost_ratio`` times worse, is taken for two hands each seen by one
   camera; it is dropped and its detections left to step 8.
   One-view detections more than ``one_view_release_frames`` frames from every triangulated frame of their hand
   (:func:`hands3d.association.tracks.release_unverified`) are taken off it and left to step 8: only the image
   motion tied them to the hand, and a track followed by one camera alone may pass onto another hand; step 8
   joins them back when their person and side are the hand's.
   Once the sides are known (step 5), a run of at least ``label_release_min_frames`` consecutive frames in which a
   hand with a confident side holds one camera's detection alone is taken off it in the same way
   (:func:`hands3d.association.tracks.release_contradicting_labels`) when ``label_release_share`` of the run's
   score-weighted MediaPipe labels say the other side and its detections lie ``label_release_min_palms`` projected
   palm lengths or more from the hand's 3D interpolated between its triangulated frames: two weak pieces of
   evidence together that the track went on in that camera onto another hand.
5. Side per track (:mod:`hands3d.geometry.handedness`): each triangulated frame votes with its 3D chirality
   (``side_evidence_scale`` gives a full vote), with weight ``mixed_label_side_weight`` when the two views'
   MediaPipe labels disagree (one of them may be a mirror-image fit), and ``agreeing_labels_side_weight`` more
   towards the labels' side when they agree (the vote clipped to [-1, 1]: a flat or stretched hand's chirality
   misleads, two agreeing labels rarely do); otherwise MediaPipe's labels only break ties (``side_label_weight``).
6. Person per track: each person's hands live on their own side of the table, and a hand points away from
   its owner, so the "forearm anchor" (wrist moved ``forearm_mm`` back against the wrist->middle-MCP
   direction) of one person's hands clusters far from the other's. Tracks are split in two along the
   principal axis of all anchors (1D two-means, weighted by frames). Person 0 is the person whose hands
   (median wrist over the session) are nearer to camera 1's centre. Two persons are assumed. With
   ``persons_together``, once the one-view hands of step 8 are known, the persons of all hands, stereo and
   one-view, are decided again at once (:func:`hands3d.association.identity.persons_together`): of all splits into
   two persons, the one whose anchors spread least, with a price (``crowd_mm``) on every frame where a person
   would hold three hands (or two confident ones of one side); a one-view hand whose forearm points in its image
   at one person's stereo hands by ``one_view_pointing_pin``, or at its own person's by ``one_view_pointing_keep``,
   is kept with that person (:func:`hands3d.association.one_view.pointing_vote`), when the persons' stereo hands
   are trusted (their centres at least ``trusted_persons_min_separation_mm`` apart). Two stereo hands that point
   alike (median wrist->middle-MCP directions agreeing by ``pointing_alike_agreement``, each with
   ``pointing_alike_min_frames`` triangulated frames, anchors within ``max_person_span_mm``) are one person's: two
   persons across a table point their hands towards each other. When that makes every stereo hand one person's (or
   there is one, with ``pointing_alike_min_frames``), a one-view hand pointing back towards that person by
   ``one_view_pointing_alone`` (cosine in its image) is theirs, one pointing at them by as much the partner's.
7. Views filled in (``fill_gate_px``, :mod:`hands3d.association.fill_views`): a frame where a hand holds one
   camera's detection and the other camera's detection of it lies free (its pair cost was above
   ``cross_view_gate_px``, or it was released) gets that detection when the pair costs at most ``fill_gate_px``
   (its landmarks reprojecting consistently; its palm need not be of plausible size unless ``fill_checks_palm``),
   triangulates within the track gate of the hand's nearest triangulated frame, and its two views do not look like
   two hands (world landmarks agreeing less than ``two_hands_world_agreement`` and labels differing) unless it
   triangulates within ``fill_two_hands_max_mm`` of the hand's 3D interpolated between its triangulated frames (one
   view is then a mirror-image fit of the hand).
8. Hands seen by one camera only (``one_view_tracks``, :mod:`hands3d.association.one_view`): the detections
   no track took, linked per camera over time; a tracklet of ``one_view_min_frames`` or more is a hand of its
   own (cut where it moves from one person to the other), its person from its size-estimated forearm anchor (with
   each person's hand size in turn), its side the other one of its person's stereo hand, else its labels; with
   ``one_view_sides_together`` and trusted persons (``trusted_persons_min_separation_mm``), two one-view hands of one
   person seen together, where that person has no stereo hand, get opposite sides (the weaker labels turn).
9. One hand per person and side (``same_hand_max_overlap``, :func:`hands3d.association.tracks.same_stereo_hands`):
   once the persons are decided, two stereo hands of the same person and side sharing at most that share of their
   triangulated frames are one hand, cut where the tracker lost it and too far apart for the stitch; where the two
   hold different detections of one camera in one frame, the one with the nearer triangulated frame stays. The
   one-view hands of step 8 are then joined to a hand of their person and side by the same rule. A one-view hand
   not joined to a stereo hand (on its own, or joined to another one-view hand by person and side) whose detections
   pair consistently with a stereo hand's lone other view in at least ``one_view_pair_min_frames`` frames and in
   most of the frames where that hand holds the other camera alone is that hand, whatever person and side it was
   given (:func:`hands3d.association.one_view.hands_paired_in_stereo`): two views that triangulate into one hand
   outrank how each was tracked.

hand_id is numbered 0..n-1 in order of first appearance (frame, then camera order, then detection).
Only the first two cameras form pairs.
"""

from __future__ import annotations

import logging
import time
from typing import Mapping, Sequence

import numpy as np
import pandas as pd

from hands3d.association.fill_views import fill_missing_views
from hands3d.association.identity import (
    MAX_JOINT_HANDS,
    forearm_anchors,
    forearm_directions,
    hand_groups,
    person_positions,
    persons_of_hands,
    persons_together,
    pointing_alike,
    side_score,
)
from hands3d.association.one_per_view import held_records, one_detection_per_view
from hands3d.association.one_view import (
    OneViewHand,
    hands_paired_in_stereo,
    label_side,
    one_view_hands,
    one_view_sides,
    person_centres,
    persons_apart,
    pointing_back,
    pointing_vote,
    same_hands,
)
from hands3d.association.pairing import StereoCandidates, stereo_candidates
from hands3d.association.params import AssociationParams
from hands3d.association.repair import drop_ghost_hands, repair_groups
from hands3d.association.side_changes import split_side_changes
from hands3d.association.tracker import Tracker, extend_backward
from hands3d.association.tracks import (
    Track,
    hand_frames,
    merge_overlapping,
    nearest_index,
    release_contradicting_labels,
    release_unverified,
    resolve_overlaps,
    same_stereo_hands,
    stitch_tracks,
    triangulated_frames,
)
from hands3d.association.unpaired_views import release_unpaired_views
from hands3d.association.views import ViewDetections, empty_tracks, load_views
from hands3d.geometry.camera import Camera

log = logging.getLogger(__name__)

__all__ = ["AssociationParams", "ViewDetections", "associate", "empty_tracks", "load_views"]


def _persons_together(groups: list[list[Track]], hands: list[OneViewHand], views: list[ViewDetections],
                      persons: list[int], sides: list[str], scores: list[float], cameras: Sequence[Camera],
                      params: AssociationParams) -> list[int]:
    """The stereo hands' persons decided again together with the one-view hands' (whose persons and sides are
    updated in place): :func:`hands3d.association.identity.persons_together`. Stereo hands that point alike
    (:func:`hands3d.association.identity.pointing_alike`) are kept one person's; when that makes every stereo hand
    one person's (or there is one), the one-view hands are pinned by where they point relative to that person."""
    if len(groups) + len(hands) < 2:
        return persons
    anchors, wrists = forearm_anchors(groups, params)
    stereo_anchors = list(anchors)
    anchors += [h.anchors[np.isfinite(h.anchors).all(axis=1)] for h in hands]
    wrists += [h.wrists[np.isfinite(h.wrists).all(axis=1)] for h in hands]
    frames = [hand_frames(g) for g in groups] + [views[h.view].frame[h.rows] for h in hands]
    n_frames = int(max(f.max() for f in frames if f.size)) + 1
    presence = np.zeros((len(frames), n_frames), dtype=bool)
    for k, f in enumerate(frames):
        presence[k, f] = True
    confident = np.array([np.sign(s) if abs(s) >= params.side_min_evidence else 0.0 for s in scores]
                         + [label_side(views[h.view], h.rows, params.one_view_label_agreement) for h in hands])
    given = persons + [h.person for h in hands]
    directions, counts = forearm_directions(groups)
    alike = None
    if params.pointing_alike_agreement is not None:
        alike = pointing_alike(directions, counts, stereo_anchors, params.pointing_alike_agreement,
                               params.pointing_alike_min_frames, params.max_person_span_mm)
        if len(alike):
            log.info("association: stereo hands pointing alike, one person's: %s", alike.tolist())
    # every stereo hand one person's: the two-person split of them is void, and so are pins measured against it;
    # above MAX_JOINT_HANDS the hands keep the persons given (persons_together decides nothing)
    one = len(given) <= MAX_JOINT_HANDS and _one_person(stereo_anchors, counts, alike,
                                                        params.pointing_alike_min_frames)
    initial = [0] * len(groups) + given[len(groups):] if one else given
    pinned = np.full(len(hands), -1)
    if not one:
        pinned = _pointed_persons(hands, views, stereo_anchors, persons, params)
    elif params.one_view_pointing_alone is not None:
        pinned = _pointed_persons(hands, views, stereo_anchors, initial[:len(groups)], params, alone=True)
    new = persons_together(anchors, presence, confident, wrists, cameras, initial, params.crowd_mm,
                           np.r_[np.ones(len(groups), bool), np.zeros(len(hands), bool)], params.max_person_span_mm,
                           np.r_[np.full(len(groups), -1), pinned].astype(int), alike)
    if new != given:
        log.info("association: persons of the %d hands decided together: %s -> %s", len(new), given, new)
    for h, p in zip(hands, new[len(groups):]):
        h.person = p
    persons = new[:len(groups)]
    for h, side in zip(hands, one_view_sides(hands, views, groups, persons, sides, scores, stereo_anchors, params)):
        h.side = side
    return persons


def _one_person(stereo_anchors: list[np.ndarray], counts: np.ndarray, alike: np.ndarray | None,
                min_frames: int) -> bool:
    """Whether the stereo hands with forearm anchors (F_h, 3) are all one person's: there is one, with at least
    `min_frames` triangulated frames (`counts` (H,), :func:`hands3d.association.identity.forearm_directions`), or
    the pairs that point alike (K, 2) join them all."""
    known = [k for k, a in enumerate(stereo_anchors) if len(a)]
    if len(known) == 1:
        return bool(counts[known[0]] >= min_frames)
    if len(known) == 0 or alike is None or len(alike) == 0:
        return False
    return len(set(hand_groups(len(stereo_anchors), alike)[known].tolist())) == 1


def _pointed_persons(hands: list[OneViewHand], views: list[ViewDetections], stereo_anchors: list[np.ndarray],
                     persons: list[int], params: AssociationParams, alone: bool = False) -> np.ndarray:
    """(len(hands),) int per one-view hand: the person its forearm points to in its image
    (:func:`hands3d.association.one_view.pointing_vote` against the median forearm anchors of each person's stereo
    hands) when it points there by at least ``one_view_pointing_pin``, or its own person when it points there by at
    least ``one_view_pointing_keep``; -1 (free) otherwise, and for every hand when the stereo hands' persons are
    not trusted (:func:`hands3d.association.one_view.persons_apart`: nearer than
    ``trusted_persons_min_separation_mm``, both centres lie near one true person's hands, and the votes would point
    at the wrong person).

    alone: the stereo hands are all one person's, ``persons[0]`` (:func:`_one_person`). A one-view hand is then
    that person's when its forearm points back towards the median of their forearm anchors by at least
    ``one_view_pointing_alone`` (mean cosine, :func:`hands3d.association.one_view.pointing_back`), the
    partner's when it points at them by as much, free otherwise (None: all free)."""
    pinned = np.full(len(hands), -1)
    if alone:
        if params.one_view_pointing_alone is None or not hands:
            return pinned
        own = persons[0]
        centre = person_centres(stereo_anchors, persons)[own]
        for k, h in enumerate(hands):
            vote = pointing_back(views[h.view], h.rows, centre)
            if abs(vote) >= params.one_view_pointing_alone:
                pinned[k] = own if vote > 0 else 1 - own
        if (pinned >= 0).any():
            log.info("association: the stereo hands are one person's; one-view hands pointing back to them or at "
                     "them: %s", pinned.tolist())
        return pinned
    if params.one_view_pointing_pin is None and params.one_view_pointing_keep is None:
        return pinned  # off: no votes to compute
    centre = person_centres(stereo_anchors, persons)
    if len(centre) != 2:
        return pinned
    if not persons_apart(centre, params.trusted_persons_min_separation_mm):
        log.info("association: no one-view hand pinned by where it points: the persons' stereo hands lie nearer "
                 "than %.0f mm, not trusted", params.trusted_persons_min_separation_mm)
        return pinned
    for k, h in enumerate(hands):
        vote = pointing_vote(views[h.view], h.rows, centre)
        towards = 1 if vote > 0 else 0
        if params.one_view_pointing_pin is not None and abs(vote) >= params.one_view_pointing_pin:
            pinned[k] = towards
        elif params.one_view_pointing_keep is not None and abs(vote) >= params.one_view_pointing_keep \
                and towards == h.person:
            pinned[k] = h.person
    if (pinned >= 0).any():
        log.info("association: one-view hands pointing at a person, kept with them: %s", pinned.tolist())
    return pinned


def _held_rows(views: Sequence[ViewDetections], records: list[tuple[int, int, int, int]]
               ) -> tuple[list[tuple[int, int, int, int]], list[np.ndarray]]:
    """The records (frame, view, detection, group) of the first two views as (frame, view, row, group), row the
    detection's index in its view, and per view (N,) bool: the detections some record holds."""
    table = held_records(records)
    held, used = [], []
    for c, view in enumerate(views[:2]):
        rows = pd.DataFrame({"frame": view.frame, "detection": view.detection, "row": np.arange(len(view))})
        mine = table[table["view"] == c].merge(rows, on=["frame", "detection"])
        held += list(zip(mine["frame"], mine["view"], mine["row"], mine["group"]))
        taken = np.zeros(len(view), dtype=bool)
        taken[mine["row"].to_numpy()] = True
        used.append(taken)
    return held, used


def _fill_again(groups: list[list[Track]], views: Sequence[ViewDetections], candidates: StereoCandidates,
                records: list[tuple[int, int, int, int]], params: AssociationParams) -> list[tuple[int, int, int, int]]:
    """The fill (:func:`hands3d.association.fill_views.fill_missing_views`) once more, on the final records
    (frame, view, detection, group): the detections no hand holds are the free ones."""
    held, used = _held_rows(views, records)
    return fill_missing_views(groups, views, candidates, used, params, held=held)


def _join_same_hands(groups: list[list[Track]], persons: list[int], sides: list[str],
                     records: list[tuple[int, int, int, int]], max_overlap: float
                     ) -> tuple[list[list[Track]], list[int], list[str], list[tuple[int, int, int, int]]]:
    """Stereo hands of one person and side that never coexist joined into one
    (:func:`hands3d.association.tracks.same_stereo_hands`); records (frame, view, detection, group) renumbered.
    Where the joined hands hold different detections of one camera in one frame, the detection of the one with a
    triangulated frame nearer to that frame stays."""
    owner = same_stereo_hands(groups, persons, sides, max_overlap)
    if owner == list(range(len(groups))):
        return groups, persons, sides, records
    roots = sorted(set(owner))
    number = {r: i for i, r in enumerate(roots)}
    joined = [sorted([tr for k, o in enumerate(owner) if o == r for tr in groups[k]], key=lambda t: t.first_frame)
              for r in roots]
    log.info("association: %d stereo hands of the same person and side that never coexist joined into %d",
             len(groups), len(roots))
    table = pd.DataFrame(records, columns=["frame", "view", "detection", "group"])
    stereo = [triangulated_frames(g) for g in groups]
    distance = np.zeros(len(table), dtype=np.int64)
    for g, frames in enumerate(stereo):
        rows = np.flatnonzero(table["group"].to_numpy() == g)
        if rows.size and frames.size:
            f = table["frame"].to_numpy()[rows]
            distance[rows] = np.abs(frames[nearest_index(frames, f)] - f)
    table["group"] = np.array([number[o] for o in owner])[table["group"].to_numpy()]
    table["distance"] = distance
    table = table.sort_values("distance", kind="stable").drop_duplicates(["frame", "view", "group"])
    kept = [tuple(int(x) for x in r) for r in table[["frame", "view", "detection", "group"]].itertuples(index=False)]
    return joined, [persons[r] for r in roots], [sides[r] for r in roots], kept


def associate(landmarks: Mapping[str, pd.DataFrame], cameras: Sequence[Camera],
              params: AssociationParams) -> pd.DataFrame:
    """Assign detections to hands: the tracks table (frame, camera, detection, hand_id, person, side).

    landmarks: camera name -> landmarks table (several detections per frame; may be empty).
    cameras: in the order of the mapping's keys; the first two form the stereo pairs.
    Returns one row per detection assigned to a kept track, sorted by frame, camera (in `cameras` order),
    detection. See the module docstring for the method and the meaning of person 0.
    """
    started = time.perf_counter()
    cameras = list(cameras)
    if len(cameras) < 2:
        raise ValueError(f"association needs at least two cameras, got {[c.name for c in cameras]}")
    views = load_views(landmarks, cameras, params.min_detection_score)
    if len(views[0]) == 0 and len(views[1]) == 0:
        return empty_tracks()
    candidates = stereo_candidates(views[0], views[1], params)
    frames = np.unique(np.concatenate([v.frame for v in views]))
    tracker = Tracker(views, candidates, params)
    tracks = tracker.run(frames)
    kept = [tr for tr in tracks if tr.n_stereo >= params.min_track_frames]
    dropped = set(tr.index for tr in tracks) - set(tr.index for tr in kept)
    for tr in tracks:
        if tr.index in dropped:
            for _, c, row in tr.observations:
                tracker.used[c][row] = False
    kept = split_side_changes(kept, params.side_change_evidence)
    if not kept:
        log.info("association: no track with >= %d triangulated frames", params.min_track_frames)
        if not params.one_view_tracks:
            return empty_tracks()
    if params.merge_overlapping and kept:
        kept = merge_overlapping(kept, cameras, [v.pixels for v in views],
                                 [side_score([tr], views, params) for tr in kept],
                                 max_gap_frames=params.max_gap_frames, gate_px=params.mono_gate_px,
                                 growth_px=params.mono_gate_growth_px, min_side_evidence=params.side_min_evidence,
                                 min_agreement=params.merge_min_agreement)
    side_scores = [side_score([tr], views, params) for tr in kept]
    groups_idx = stitch_tracks(kept, side_scores, max_gap_frames=params.stitch_max_gap_frames,
                               gate_mm=params.stitch_gate_mm, speed_mm=params.stitch_speed_mm,
                               min_side_evidence=params.side_min_evidence, stereo_overlap=params.stitch_stereo_gaps,
                               persons=person_positions(forearm_anchors([[tr] for tr in kept], params)[0]),
                               person_margin_mm=params.stitch_person_margin_mm)
    groups = [[kept[k] for k in g] for g in groups_idx]
    if params.stitch_stereo_gaps:
        settled = sum(resolve_overlaps(g, tracker.used) for g in groups)
        if settled:
            log.info("association: %d one-view detections of stitched tracklets overlapping another's released",
                     settled)
    if params.extend_backward:
        extend_backward([g[0] for g in groups], views, tracker.used, params)
    if params.repair_splits:
        groups = repair_groups(groups, views, candidates, tracker.used, params)
    groups = drop_ghost_hands(groups, views, candidates, tracker.used, params)
    released = release_unverified(groups, tracker.used, params.one_view_release_frames)
    if released:
        log.info("association: %d one-view detections more than %d frames from their hand's triangulated frames "
                 "released", released, params.one_view_release_frames)
    persons = persons_of_hands(groups, cameras, params)
    scores = [side_score(g, views, params) for g in groups]
    sides = ["Right" if s >= 0 else "Left" for s in scores]
    confident = [float(np.sign(s)) if abs(s) >= params.side_min_evidence else 0.0 for s in scores]
    contradicting = release_contradicting_labels(groups, views, tracker.used, confident,
                                                 params.label_release_min_frames, params.label_release_share,
                                                 params.label_release_min_palms)
    if contradicting:
        log.info("association: %d one-view detections in runs whose labels say the other side released",
                 contradicting)

    records: list[tuple[int, int, int, int]] = []
    for g, group in enumerate(groups):
        for tr in group:
            for frame, c, row in tr.observations:
                records.append((frame, c, int(views[c].detection[row]), g))
    records += fill_missing_views(groups, views, candidates, tracker.used, params)  # step 8 won't see them
    hands: list[OneViewHand] = []
    if params.one_view_tracks:
        hands = one_view_hands(views, tracker.used, groups, persons, sides, scores, cameras, params)
        if params.persons_together:
            persons = _persons_together(groups, hands, views, persons, sides, scores, cameras, params)
    if params.same_hand_max_overlap is not None:
        groups, persons, sides, records = _join_same_hands(groups, persons, sides, records,
                                                           params.same_hand_max_overlap)
    if params.one_view_tracks:
        owners = same_hands(hands, views, groups, persons, sides)
        n_stereo = len(groups)
        kept_rows = [h.rows for h in hands]
        if params.one_view_pair_min_frames > 0 and hands:
            joined = [(int(views[h.view].frame[r]), h.view, int(views[h.view].detection[r]), g)
                      for h, g in zip(hands, owners) if g < n_stereo for r in h.rows]
            held, _ = _held_rows(views, records + joined)
            owners, kept_rows = hands_paired_in_stereo(hands, views, candidates, held, n_stereo, owners,
                                                       params.cross_view_gate_px, params.one_view_pair_min_frames)
        for k, (hand, g, rows) in enumerate(zip(hands, owners, kept_rows)):
            persons.append(hand.person)
            sides.append(hand.side)
            view = views[hand.view]
            records += [(int(view.frame[r]), hand.view, int(view.detection[r]), g) for r in rows]
        if hands:
            log.info("association: %d one-view hands, %d of them joined to a hand of the same person and side",
                     len(hands), sum(g != n_stereo + k for k, g in enumerate(owners)))
    if params.fill_after_one_view and records:
        records += _fill_again(groups, views, candidates, records, params)
    if not records:
        return empty_tracks()
    obs = one_detection_per_view(records, views) if params.one_detection_per_view else held_records(records)
    if params.release_unpaired_views:
        obs = release_unpaired_views(obs, views, candidates, params.one_view_release_frames)
    obs = obs.sort_values(["frame", "view", "detection"], kind="stable")
    first_seen = obs.drop_duplicates("group")["group"].to_numpy()
    renumber = {int(g): k for k, g in enumerate(first_seen)}
    group = obs["group"].to_numpy()
    out = pd.DataFrame({
        "frame": obs["frame"].to_numpy().astype(np.int32),
        "camera": np.array([c.name for c in cameras], dtype=object)[obs["view"].to_numpy()],
        "detection": obs["detection"].to_numpy().astype(np.int8),
        "hand_id": np.array([renumber[int(g)] for g in group], dtype=np.int32),
        "person": np.array([persons[int(g)] for g in group], dtype=np.int8),
        "side": np.array([sides[int(g)] for g in group], dtype=object),
    }).reset_index(drop=True)
    log.info("association: %d frames, %d detections -> %d tracklets, %d kept, %d hands, %d rows in %.2f s",
             frames.size, sum(len(v) for v in views), len(tracks), len(kept), len(groups), len(out),
             time.perf_counter() - started)
    return out
