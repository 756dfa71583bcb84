"""The tracks with each hand's side as its final 3D hands decided it (:mod:`hands3d.reconstruction.sides`), for the
outputs that label detections: the overlays, the track timeline and the track identity metrics. Only pandas: the
modules that import it (overlays, plots, evaluation) do not rerun when the reconstruction's code changes."""

from __future__ import annotations

import pandas as pd

__all__ = ["tracks_with_final_sides"]


def tracks_with_final_sides(tracks: pd.DataFrame, hands3d: pd.DataFrame, source: str) -> pd.DataFrame:
    """The tracks table with each hand's side as hands3d gives it (decided from its final 3D hands by
    :mod:`hands3d.reconstruction.sides`), for every hand_id that has hand-frames in hands3d, in all its rows; a hand
    without any (seen by one camera only and not placed, or every hand-frame filtered out) keeps the association's
    side. Rows, their order and every other column are unchanged.

    tracks: the tracks table (R rows); hands3d: the hands3d table reconstructed from it. Raises ValueError, naming
    `source` (the files, for the message), when hands3d gives one hand_id two sides, or a person or hand_id the
    tracks do not have: the two tables are not of one run.
    """
    identity = hands3d[["hand_id", "person", "side"]].drop_duplicates()
    twice = identity["hand_id"][identity["hand_id"].duplicated()].unique()
    if twice.size:
        raise ValueError(f"{source}: hand_id(s) {sorted(twice.tolist())} with more than one person or side")
    tracked = tracks[["hand_id", "person"]].drop_duplicates("hand_id").set_index("hand_id")["person"]
    unknown = sorted(set(identity["hand_id"].tolist()) - set(tracked.index.tolist()))
    if unknown:
        raise ValueError(f"{source}: hand_id(s) {unknown} that the tracks table does not have (not of one run)")
    if identity.empty:
        return tracks.copy()
    final = identity.set_index("hand_id")
    moved = final.index[final["person"].to_numpy() != tracked.loc[final.index].to_numpy()]
    if moved.size:
        raise ValueError(f"{source}: hand_id(s) {sorted(moved.tolist())} of another person than in the tracks table "
                         "(not of one run)")
    side = tracks["hand_id"].map(final["side"])
    return tracks.assign(side=side.where(side.notna(), tracks["side"]).astype(object))
