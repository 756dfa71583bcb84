"""The hand-frame model: one array layout for every stage.

Every table hands3d writes is long: one row per landmark of a hand in a frame (and, for 2D tables, a
camera). The stages compute on hand-frames instead: a keys table with one row per hand-frame, sorted by
its key columns, and arrays of shape (H, 21, ...) of the landmarks' values, NaN where a landmark has no
row. :func:`stack` turns a long table into hand-frames, :func:`unstack` turns them back;
:func:`group_starts` and :func:`runs` find groups and runs of consecutive frames in sorted rows;
:func:`project_views` projects hand-frames through every view.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
import pandas as pd

from hands3d.geometry.camera import Camera
from hands3d.geometry.projection import project
from hands3d.skeleton import N_LANDMARKS


@dataclass(frozen=True)
class HandFrames:
    """Hand-frames stacked from a long table.

    keys: (H rows) the key columns, sorted by them, then the per-hand attribute columns (taken from the
        hand-frame's first row in key and landmark order).
    values: name -> (H, 21) or (H, 21, d) array of the landmarks' values (`fill` where a landmark has no row).
    present: (H, 21) bool, the landmark has a row.
    """

    keys: pd.DataFrame
    values: dict[str, np.ndarray]
    present: np.ndarray

    def __len__(self) -> int:
        return len(self.keys)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.values[name]

    def __getattr__(self, name: str) -> np.ndarray:
        values = self.__dict__.get("values", {})
        if name in values:
            return values[name]
        raise AttributeError(name)


def group_starts(*columns: np.ndarray) -> np.ndarray:
    """(N,) bool: True where a row of sorted rows starts a new group (any of the columns changes)."""
    n = len(columns[0]) if columns else 0
    if n == 0:
        return np.zeros(0, dtype=bool)
    new = np.zeros(n, dtype=bool)
    new[0] = True
    for column in columns:
        column = np.asarray(column)
        new[1:] |= column[1:] != column[:-1]
    return new


def runs(track: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """(N,) run index of rows sorted by (track, frame): rows share a run while the frames are consecutive."""
    track, frames = np.asarray(track), np.asarray(frames)
    if len(track) == 0:
        return np.zeros(0, dtype=np.int64)
    new = group_starts(track)
    new[1:] |= frames[1:] != frames[:-1] + 1
    return np.cumsum(new) - 1


def stack(table: pd.DataFrame, by: Sequence[str], values: Mapping[str, str | Sequence[str]],
          attributes: Sequence[str] = (), fill: Mapping[str, float] | None = None,
          dtypes: Mapping[str, str] | None = None) -> HandFrames:
    """Group a long table (column ``landmark``, 0-20) into hand-frames keyed by the columns `by`.

    values: name -> one column (an (H, 21) array) or several columns (an (H, 21, d) array).
    attributes: per-hand columns copied into the keys. fill: name -> value where a landmark has no row
    (default NaN); dtypes: name -> array dtype (default float64).
    """
    by = list(by)
    fill, dtypes = dict(fill or {}), dict(dtypes or {})
    ordered = table.sort_values(by + ["landmark"], kind="stable") if len(table) else table
    new = group_starts(*(ordered[c].to_numpy() for c in by))
    row = np.cumsum(new) - 1
    first = np.flatnonzero(new)
    keys = ordered.iloc[first][by + [a for a in attributes if a not in by]].reset_index(drop=True)
    n = len(first)
    landmark = ordered["landmark"].to_numpy().astype(int)
    present = np.zeros((n, N_LANDMARKS), dtype=bool)
    present[row, landmark] = True
    out: dict[str, np.ndarray] = {}
    for name, columns in values.items():
        single = isinstance(columns, str)
        shape = (n, N_LANDMARKS) if single else (n, N_LANDMARKS, len(columns))
        array = np.full(shape, fill.get(name, np.nan), dtype=dtypes.get(name, np.float64))
        array[row, landmark] = ordered[columns].to_numpy(dtype=array.dtype)
        out[name] = array
    return HandFrames(keys, out, present)


def stack_points(table: pd.DataFrame, by: Sequence[str]) -> HandFrames:
    """A 3D table (columns landmark, X, Y, Z: hands3d, ground truth) as hand-frames keyed by `by`, with
    ``points`` (H, 21, 3)."""
    return stack(table, by, {"points": ["X", "Y", "Z"]})


def stack_hands3d(hands3d: pd.DataFrame) -> HandFrames:
    """The hands3d table as hand-frames keyed by (frame, hand_id).

    keys: frame, hand_id, person, side, method (the landmarks' methods joined with "+" where they differ).
    values: points (H, 21, 3); error_px (H, 21) reprojection error (NaN where missing, and for interpolated
    landmarks); n_views (H, 21) int16 views used (0 where missing); depth_sigma (H, 21) mm (NaN where missing
    or not stated, as in a table written before the column existed).
    """
    if "depth_sigma_mm" not in hands3d.columns:
        hands3d = hands3d.assign(depth_sigma_mm=np.nan)
    frames = stack(hands3d, ["frame", "hand_id"],
                   {"points": ["X", "Y", "Z"], "error_px": "reprojection_error_px", "n_views": "n_views",
                    "depth_sigma": "depth_sigma_mm"},
                   attributes=["person", "side"], fill={"n_views": 0}, dtypes={"n_views": "int16"})
    ordered = hands3d.sort_values(["frame", "hand_id", "landmark"], kind="stable")
    row = np.cumsum(group_starts(ordered["frame"].to_numpy(), ordered["hand_id"].to_numpy())) - 1
    methods = (ordered.groupby(row, sort=True)["method"].agg(lambda s: "+".join(sorted(set(s)))).to_numpy()
               if len(ordered) else np.zeros(0, dtype=object))
    keys = frames.keys.astype({"frame": np.int32, "hand_id": np.int32, "person": np.int8})
    keys["side"] = keys["side"].astype(object)
    keys["method"] = np.asarray(methods, dtype=object)
    return HandFrames(keys, frames.values, frames.present)


def stack_detections(landmarks: pd.DataFrame) -> HandFrames:
    """A landmarks table as hand-frames keyed by (frame, detection), with ``pixels`` (H, 21, 2) raw pixels, where
    the table has them ``world`` (H, 21, 3) MediaPipe's world landmarks (m), and the attributes handedness and
    handedness_score."""
    values: dict[str, list[str]] = {"pixels": ["x", "y"]}
    if all(c in landmarks.columns for c in ("wx", "wy", "wz")):
        values["world"] = ["wx", "wy", "wz"]
    return stack(landmarks, ["frame", "detection"], values,
                 attributes=[c for c in ("handedness", "handedness_score") if c in landmarks.columns])


def key_rows(keys: pd.DataFrame, table: pd.DataFrame, by: Sequence[str]) -> np.ndarray:
    """(len(table),) float: the row of `keys` holding each row of `table` (matched on the columns `by`), NaN
    where keys has none."""
    index = pd.Series(np.arange(len(keys)), index=pd.MultiIndex.from_frame(keys[list(by)]))
    return index.reindex(pd.MultiIndex.from_frame(table[list(by)])).to_numpy(dtype=np.float64)


def unstack(keys: pd.DataFrame, columns: Mapping[str, np.ndarray], mask: np.ndarray) -> pd.DataFrame:
    """Hand-frames back to a long table: one row per (hand-frame, landmark) where `mask` (H, 21) is True.

    keys: (H rows) columns repeated on every landmark row; columns: name -> (H, 21) values.
    Returns the key columns, ``landmark``, then `columns`, in (hand-frame, landmark) order.
    """
    row, landmark = np.nonzero(mask)
    out = keys.iloc[row].reset_index(drop=True)
    out["landmark"] = landmark
    for name, values in columns.items():
        out[name] = values[row, landmark]
    return out


def project_views(points: np.ndarray, cameras: Sequence[Camera], views: np.ndarray | None = None) -> np.ndarray:
    """Project hand-frames into every camera.

    points: (H, 21, 3) world; views: optional (H, V) bool, project hand-frame h into camera v only where True.
    Returns (H, 21, V, 2) raw pixels, NaN where not projected (or behind the camera).
    """
    points = np.asarray(points, dtype=np.float64)
    n = points.shape[0]
    out = np.full((n, points.shape[1], len(cameras), 2), np.nan)
    for v, camera in enumerate(cameras):
        rows = np.arange(n) if views is None else np.flatnonzero(views[:, v])
        if rows.size:
            out[rows, :, v] = project(points[rows], camera)
    return out


def view_distances(points: np.ndarray, pixels: np.ndarray, cameras: Sequence[Camera],
                   views: np.ndarray | None = None) -> np.ndarray:
    """(H, 21, V) distance (px) between each hand-frame's projection and its pixels (H, 21, V, 2) in every
    view (only where `views` (H, V) is True, if given); NaN where either is missing."""
    return np.linalg.norm(project_views(points, cameras, views) - pixels, axis=-1)
