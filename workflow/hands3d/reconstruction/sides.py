"""Each hand's side decided again from its final 3D hands, every stereo frame voting.

The association names a track's side from its own quick triangulations of each pair of detections and
MediaPipe's labels (:mod:`hands3d.association.identity`). In fast motion those triangulations are rough, and a
whole track can end up on the wrong side. After the reconstruction, the track's complete stereo hand-frames are
whole hands with the track's bone lengths: each votes with its 3D chirality
(:func:`hands3d.geometry.handedness.chirality`, clipped at ``sides.evidence_scale`` to one vote). A track whose
votes sum to at least ``sides.min_evidence`` for the other side is relabelled. One person has one left and one
right hand: per person, tracks are decided strongest evidence first, and a track that would share its side with
an already decided track of the same person over more than ``sides.max_overlap`` of its frames takes the other.
Tracks of person -1 (no body) are decided alone. The tracks table keeps the association's side; hands3d's is
this one, and :func:`hands3d.reconstruction.final_tracks.tracks_with_final_sides` gives the tracks that side
wherever their hand has 3D hand-frames (the overlays, the track timeline and the track identity metrics read the
tracks through it, so that a hand has one side in every output).
"""

from __future__ import annotations

import logging
from dataclasses import replace
from typing import Sequence

import numpy as np

from hands3d.geometry.camera import Camera
from hands3d.geometry.handedness import chirality
from hands3d.reconstruction.params import ReconstructionParams
from hands3d.reconstruction.state import HandObservations, Hands

log = logging.getLogger(__name__)


def side_votes(hand_id: np.ndarray, points: np.ndarray, stereo: np.ndarray, evidence_scale: float
               ) -> dict[int, float]:
    """hand_id -> the sum of its complete stereo hand-frames' clipped chirality votes (> 0: Right).

    hand_id: (H,); points: (H, 21, 3); stereo: (H,) bool, the hand-frames that vote."""
    complete = stereo & np.isfinite(points).all(axis=(1, 2))
    votes = np.clip(np.nan_to_num(chirality(points[complete])) / evidence_scale, -1.0, 1.0)
    ids = hand_id[complete]
    return {int(h): float(votes[ids == h].sum()) for h in np.unique(hand_id)}


def decide_sides(tracks: Sequence[tuple[int, int, str, float, np.ndarray]], min_evidence: float,
                 max_overlap: float) -> dict[int, str]:
    """hand_id -> side, from per track (hand_id, person, side so far, 3D vote, frames (F,)).

    Strongest |vote| first within each person: a vote of at least `min_evidence` sets the side, a weaker one
    keeps the side so far; either way a side already taken by a decided track of the person over more than
    `max_overlap` of this track's frames is swapped for the other (person -1: no such check)."""
    out: dict[int, str] = {}
    decided: dict[int, list[tuple[str, np.ndarray]]] = {}
    for hand_id, person, side, vote, frames in sorted(tracks, key=lambda t: -abs(t[3])):
        wanted = ("Right" if vote > 0 else "Left") if abs(vote) >= min_evidence else side
        if person >= 0:
            other = "Left" if wanted == "Right" else "Right"
            clash = [np.isin(frames, f).mean() > max_overlap for s, f in decided.get(person, []) if s == wanted]
            free = not any(np.isin(frames, f).mean() > max_overlap for s, f in decided.get(person, []) if s == other)
            if any(clash) and free:
                wanted = other
            decided.setdefault(person, []).append((wanted, frames))
        out[hand_id] = wanted
    return out


def final_sides(hands: Hands, obs: HandObservations, cameras: Sequence[Camera], params: ReconstructionParams
                ) -> Hands:
    """The step: every hand-frame's side is its track's, decided from the final 3D hands (module docstring)."""
    if not len(hands):
        return hands
    keys = hands.keys
    ids = keys["hand_id"].to_numpy()
    votes = side_votes(ids, hands.points, hands.method == "stereo", params.sides.evidence_scale)
    first = keys.drop_duplicates("hand_id")
    tracks = [(int(h), int(p), str(s), votes.get(int(h), 0.0), keys["frame"].to_numpy()[ids == h])
              for h, p, s in zip(first["hand_id"], first["person"], first["side"])]
    sides = decide_sides(tracks, params.sides.min_evidence, params.sides.max_overlap)
    changed = [h for h, _, s, _, _ in tracks if sides[h] != s]
    if changed:
        log.info("sides: %d track(s) relabelled from their 3D hands: %s", len(changed),
                 ", ".join(f"{h} -> {sides[h]} ({votes[h]:+.1f})" for h in changed))
    return replace(hands, keys=keys.assign(side=keys["hand_id"].map(sides).to_numpy()))
