"""Cut a track where its hands change side: the track has passed from one hand to another.

Two hands of different persons meet with opposite chirality: across a table, one person's left hand reaches
next to the other's right hand (a handover, a touch, a lean). When one of them is lost there, its track may
take the other hand in both views, and the tracker's side penalty cannot stop it once the first hand is
gone. The track's triangulated frames then vote for one side up to that moment and for the other one after
it (:attr:`hands3d.association.tracks.Track.stereo_votes`, each in [-1, 1], > 0 right).

:func:`side_change_points` gives each of a track's triangulated frames, in time order, the side of the best
piecewise-constant sequence (two-state Viterbi: the votes for the chosen side, minus twice `min_evidence` per
change), then gives any part whose votes sum to less than `min_evidence` for its side to its neighbours. A part at
either end of the track thus needs `min_evidence` votes of its own side, a part between two changes (the track left
its hand and came back to it: two mistakes) twice as many. :func:`split_side_changes` cuts the tracks there; the
parts then go to the offline passes like any tracklet (stitching joins each to the hand of its side, never to the
other).
"""

from __future__ import annotations

import logging
from typing import Sequence

import numpy as np

from hands3d.association.tracks import Track

log = logging.getLogger(__name__)

__all__ = ["side_change_points", "split_side_changes"]


def _viterbi_sides(votes: np.ndarray, switch_cost: float) -> np.ndarray:
    """(n,) votes -> (n,) side (+1 right, -1 left) per frame maximising sum(side * vote) - switch_cost * switches.
    Ties keep the earlier side (a change is placed at the first frame that votes for the new side)."""
    n = votes.size
    score = np.array([-votes[0], votes[0]])  # best total ending in left / right
    came_from = np.zeros((n, 2), dtype=np.int8)  # 0: stayed, 1: switched into this side at this frame
    for t in range(1, n):
        stay, switch = score, score[::-1] - switch_cost
        came_from[t] = switch > stay
        score = np.maximum(stay, switch) + np.array([-votes[t], votes[t]])
    side = np.empty(n, dtype=np.int64)
    state = int(np.argmax(score)) if score[0] != score[1] else int(votes.sum() >= 0)
    for t in range(n - 1, -1, -1):
        side[t] = 2 * state - 1
        if came_from[t, state]:
            state = 1 - state
    return side


def side_change_points(votes: np.ndarray, min_evidence: float) -> list[int]:
    """Indices where a sequence of side votes changes side for good (module docstring).

    votes: (n,) per triangulated frame in time order, in [-1, 1] (> 0 right, 0 no evidence).
    The sides are the best two-state sequence with a cost of twice `min_evidence` per change
    (:func:`_viterbi_sides`); then, weakest first, a part whose votes sum to less than `min_evidence` for its
    side is given to its neighbours. Returns the sorted indices k where a part starts (k > 0); empty when
    `min_evidence` is 0 or less (off).
    """
    votes = np.asarray(votes, dtype=np.float64)
    if min_evidence <= 0 or votes.size < 2:
        return []
    side = _viterbi_sides(votes, 2.0 * min_evidence)
    while True:
        starts = np.flatnonzero(np.r_[True, side[1:] != side[:-1]])
        if starts.size == 1:
            return []
        stops = np.r_[starts[1:], side.size]
        evidence = np.array([side[a] * votes[a:b].sum() for a, b in zip(starts, stops)])
        weakest = int(np.argmin(evidence))
        if evidence[weakest] >= min_evidence:
            return [int(k) for k in starts[1:]]
        side[starts[weakest]:stops[weakest]] *= -1


def _part(track: Track, index: int, lo: int, hi: int, order: np.ndarray, frames: np.ndarray) -> Track:
    """The part of `track` from frame `lo` up to, not including, `hi`, as a new track numbered `index`.
    order: the track's triangulated frames' order in time; frames: those frames in that order."""
    keep = order[(frames >= lo) & (frames < hi)]
    observations = [o for o in track.observations if lo <= o[0] < hi]
    seen = [f for f, _, _ in observations]
    votes = [track.stereo_votes[k] for k in keep]
    return Track(index=index, joints=np.array(track.stereo_joints[keep[-1]]), velocity=np.zeros(3),
                 first_frame=min(seen), last_frame=max(seen), observations=observations,
                 stereo_frames=[track.stereo_frames[k] for k in keep],
                 stereo_joints=[track.stereo_joints[k] for k in keep], side_votes=float(sum(votes)),
                 stereo_votes=votes)


def split_side_changes(tracks: Sequence[Track], min_evidence: float) -> list[Track]:
    """Cut every track at its side changes (module docstring): the tracks, a cut one replaced by its parts.

    A part runs from the triangulated frame where its side begins up to the next part's; the one-view
    detections between two parts' triangulated frames stay with the earlier part. The parts are numbered after
    the largest index in `tracks`. min_evidence: votes each side of a cut needs (0: never cut).
    """
    out: list[Track] = []
    next_index = max((t.index for t in tracks), default=-1) + 1
    for track in tracks:
        order = np.argsort(track.stereo_frames, kind="stable")
        votes = np.asarray(track.stereo_votes, dtype=np.float64)[order]
        cuts = side_change_points(votes, min_evidence)
        if not cuts:
            out.append(track)
            continue
        frames = np.asarray(track.stereo_frames)[order]
        seen = [f for f, _, _ in track.observations]
        bounds = [min(seen)] + [int(frames[k]) for k in cuts] + [max(seen) + 1]
        parts = [_part(track, next_index + k, lo, hi, order, frames)
                 for k, (lo, hi) in enumerate(zip(bounds, bounds[1:]))]
        next_index += len(parts)
        log.info("track %d changes side %d time(s) (frames %s): cut into %d tracks", track.index, len(cuts),
                 [int(frames[k]) for k in cuts], len(parts))
        out += parts
    return out
