"""Two views that do not pair are two hands: a hand-frame holding both, of which the view farther from the hand's 3D
is left free.

A hand may end up holding, in one frame, a detection of each of the two stereo cameras whose landmarks do not
reproject consistently together (fewer than ``min_landmarks`` within ``landmark_gate_px``: the candidates' fill cost
is inf). The steps that gave them (a one-view detection attached by its image position, a one-view hand joined to a
stereo hand) each looked at one camera. Two views that no 3D hand explains are not one hand: mostly the hand's own
detection in one camera and, in the other, the partner's hand passing next to it while the camera does not see the
hand itself. On development seeds 13000-16029 (120 sessions), of such hand-frames held at the end of the
association, 70 of the detections this leaves free were another hand's, 9 the hand's own and 4 no true hand's.

:func:`release_unpaired_views` leaves free, in each such hand-frame, the view whose detection lies farther (median
landmark distance, in palm lengths of that detection) from the projection of the hand's 3D interpolated between its
consistent stereo frames (:func:`hands3d.reconstruction.mono.predict_landmarks`). Where that says nothing, the hand
keeps both: no consistent stereo frame within ``max_frames`` frames (the 3D beyond its ends is held, not followed:
the association's ``one_view_release_frames``, the same limit as for a stereo hand's one-view detections), a
detection without a palm length or a projection, or both views equally far.
"""

from __future__ import annotations

import logging
from typing import Sequence

import numpy as np
import pandas as pd

from hands3d.association.pairing import StereoCandidates, palm_lengths
from hands3d.association.views import ViewDetections, detection_rows
from hands3d.geometry.projection import project
from hands3d.nanstats import nanmedian_last
from hands3d.reconstruction.mono import predict_landmarks

log = logging.getLogger(__name__)

__all__ = ["release_unpaired_views"]


def release_unpaired_views(table: pd.DataFrame, views: Sequence[ViewDetections], candidates: StereoCandidates,
                           max_frames: int) -> pd.DataFrame:
    """The held records `table` (columns frame, view, detection, group: (R,) each; at most one detection of a camera
    per hand-frame) without the detections left free (module docstring); the rows keep their order.

    views: the cameras' detections, the first two the stereo pair of `candidates` (the only views looked at);
    candidates: their pairs (:func:`hands3d.association.pairing.stereo_candidates`); max_frames: the farthest a
    consistent stereo frame of the hand may lie from the hand-frame to decide it."""
    twice = table[table["view"] < 2].duplicated(["frame", "view", "group"])
    if twice.any():
        raise ValueError("release_unpaired_views: a hand holds two detections of one camera in a frame (it needs "
                         "one_detection_per_view)")
    parts = []
    for v in (0, 1):
        held = table[table["view"] == v]
        parts.append(pd.DataFrame({"frame": held["frame"].to_numpy(), "group": held["group"].to_numpy(),
                                   f"row{v}": detection_rows(views[v], held), f"index{v}": held.index.to_numpy()}))
    both = parts[0].merge(parts[1], on=["frame", "group"])
    if both.empty or len(candidates.cost) == 0:
        return table
    pair = pd.Series(np.arange(len(candidates.row_a)),
                     index=pd.MultiIndex.from_arrays([candidates.row_a, candidates.row_b]))
    k = pair.reindex(pd.MultiIndex.from_frame(both[["row0", "row1"]])).to_numpy()
    found = np.isfinite(k)
    k = np.where(found, k, 0).astype(np.int64)
    consistent = found & np.isfinite(candidates.fill_cost[k])
    unpaired = np.flatnonzero(~consistent)
    if unpaired.size == 0:
        return table
    frame, group = both["frame"].to_numpy(), both["group"].to_numpy()
    hand, frames_away = predict_landmarks(frame[unpaired], group[unpaired], frame[consistent], group[consistent],
                                          candidates.points[k[consistent]])  # (U, 21, 3), (U,)
    off = []  # per view (U,): distance of its detection from the hand's projection, in palm lengths
    for v in (0, 1):
        pixels = views[v].pixels[both[f"row{v}"].to_numpy()[unpaired]]
        distance = nanmedian_last(np.linalg.norm(project(hand, views[v].camera) - pixels, axis=-1))
        with np.errstate(divide="ignore", invalid="ignore"):
            off.append(distance / palm_lengths(pixels))
    off_a, off_b = off
    decided = (frames_away <= max_frames) & np.isfinite(off_a) & np.isfinite(off_b) & (off_a != off_b)
    free_view = np.where(off_a > off_b, 0, 1)[decided]
    at = unpaired[decided]
    free = np.where(free_view == 0, both["index0"].to_numpy()[at], both["index1"].to_numpy()[at])
    log.info("association: %d hand-frames held two views that do not pair: the view farther from the hand's 3D "
             "left free in %d (in the others nothing said which)", unpaired.size, free.size)
    return table.drop(index=free)
