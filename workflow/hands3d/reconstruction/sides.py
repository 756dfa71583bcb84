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
this one, and :func:`tracks_with_final_sides` gives the tracks that side wherever their hand has 3D hand-frames
(the overlays, the track timeline and the track identity metrics read the tracks through it, so that a hand has
one side in every output).
"""

from __future__ import annotations

import logging
from dataclasses import replace
from typing import Sequence

import numpy as np
import pandas as pd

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


def tracks_with_final_sides(tracks: pd.DataFrame, hands3d: pd.DataFrame, source: str = "hands3d") -> pd.DataFrame:
    """The tracks table with each hand's side as hands3d gives it (decided from its final 3D hands, module
    docstring), for every hand_id that has hand-frames in hands3d; a hand without any (seen by one camera only and
    not placed, or every hand-frame filtered out) keeps the association's side. Rows, their order and every
    other column are unchanged.

    tracks: the tracks table (R rows); hands3d: the hands3d table reconstructed from it. Raises ValueError, naming
    `source` (the files, for the message), when hands3d gives one hand_id two sides, or a person or hand_id the
    tracks do not have: the two tables are not of one run.
    """
    if hands3d.empty or tracks.empty:
        return tracks.copy()
    identity = hands3d[["hand_id", "person", "side"]].drop_duplicates()
    twice = identity["hand_id"][identity["hand_id"].duplicated()].unique()
    if twice.size:
        raise ValueError(f"{source}: hand_id(s) {sorted(twice.tolist())} with more than one person or side")
    tracked = tracks[["hand_id", "person"]].drop_duplicates("hand_id").set_index("hand_id")["person"]
    unknown = sorted(set(identity["hand_id"].tolist()) - set(tracked.index.tolist()))
    if unknown:
        raise ValueError(f"{source}: hand_id(s) {unknown} that the tracks table does not have (not of one run)")
    final = identity.set_index("hand_id")
    moved = final.index[final["person"].to_numpy() != tracked.loc[final.index].to_numpy()]
    if moved.size:
        raise ValueError(f"{source}: hand_id(s) {sorted(moved.tolist())} of another person than in the tracks table "
                         "(not of one run)")
    side = tracks["hand_id"].map(final["side"])
    return tracks.assign(side=side.where(side.notna(), tracks["side"]).astype(object))
