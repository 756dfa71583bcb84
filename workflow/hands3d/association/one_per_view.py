"""A camera sees a hand once: the association's records with at most one detection of a camera per hand and frame.

The parts joined into one hand may overlap in a few frames: tracklets stitched across a gap, a one-view hand joined
to a stereo hand (at most ``same_hand_max_overlap`` of their frames). There the hand held two detections of one
camera in one frame (on the rendered seeds 11000-13029, 1-23 hand-frames in 21 of 90 sessions), and the
reconstruction took the one with the lower detection number. :func:`one_detection_per_view` keeps the detection
that continues the hand's own detections of that camera: the nearest (median landmark distance, px) to the mean of
the hand's single detections of that camera in the nearest frames before and after. Of the 93 such hand-frames of
development seeds 9000-12029 in which exactly one of the detections was the hand's own (perfect association), this
kept the hand's own in 60, the lower detection number in 54, the first part's in 23. The others are left free.
"""

from __future__ import annotations

import logging
import warnings
from typing import Sequence

import numpy as np
import pandas as pd

from hands3d.association.views import ViewDetections, detection_rows
from hands3d.nanstats import nanmedian_last

log = logging.getLogger(__name__)

__all__ = ["held_records", "one_detection_per_view"]

COLUMNS = ["frame", "view", "detection", "group"]


def held_records(records: Sequence[tuple[int, int, int, int]]) -> pd.DataFrame:
    """The records (frame, view, detection, group) as a table (those columns) in which each detection is on one
    hand: of the records of one detection, the first wins. The rows keep the records' order."""
    return pd.DataFrame(list(records), columns=COLUMNS).drop_duplicates(["frame", "view", "detection"])


def one_detection_per_view(records: Sequence[tuple[int, int, int, int]], views: Sequence[ViewDetections]
                           ) -> pd.DataFrame:
    """:func:`held_records` in which each hand also holds at most one detection of a camera in a frame (module
    docstring). The rows keep the records' order."""
    table = held_records(records)
    twice = table.duplicated(["frame", "view", "group"], keep=False).to_numpy()
    if not twice.any():
        return table
    own_of = dict(tuple(table[~twice].groupby(["view", "group"])))  # each hand's single detections per camera
    view_of = table["view"].to_numpy()
    row_of = pd.Series(np.zeros(len(table), dtype=np.int64), index=table.index)  # each record's row in its view
    for v in np.unique(view_of):
        row_of[view_of == v] = detection_rows(views[v], table[view_of == v])

    def pixels(v: int, rows: pd.DataFrame) -> np.ndarray:
        """(K, 21, 2) the pixels of camera v's detections in `rows` (records of `table`)."""
        return views[v].pixels[row_of.loc[rows.index].to_numpy()]

    drop: list[int] = []
    for (frame, v, group), rows in table[twice].groupby(["frame", "view", "group"], sort=False):
        own = own_of.get((v, group), table.iloc[:0])
        before, after = own[own["frame"] < frame], own[own["frame"] > frame]
        near = pd.concat([before.nlargest(1, "frame"), after.nsmallest(1, "frame")])
        if near.empty:
            drop += list(rows.index[1:])  # nothing to continue: the first stays
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # a landmark missing in both: NaN
            reference = np.nanmean(pixels(v, near), axis=0)
        distance = nanmedian_last(np.linalg.norm(pixels(v, rows) - reference, axis=-1))
        keep = int(np.argmin(np.where(np.isfinite(distance), distance, np.inf)))
        drop += [i for k, i in enumerate(rows.index) if k != keep]
    log.info("association: %d detections left free: their hand held another detection of that camera in that frame, "
             "nearer its own detections of the neighbouring frames", len(drop))
    return table.drop(index=drop)
