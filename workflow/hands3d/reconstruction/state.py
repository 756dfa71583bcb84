"""What the reconstruction steps read and pass on: the tracked observations and the reconstructed hands."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Mapping, Sequence

import numpy as np
import pandas as pd

from hands3d.geometry.camera import Camera
from hands3d.handframes import key_rows, stack
from hands3d.reconstruction.body_wrists import wrist_pixels
from hands3d.skeleton import N_LANDMARKS

#: the per-hand-frame key columns of the reconstruction
KEY_COLUMNS = ["frame", "hand_id", "person", "side"]


@dataclass(frozen=True)
class HandObservations:
    """Every tracked (frame, hand_id) with its landmarks stacked over the views.

    keys: DataFrame with columns frame, hand_id, person, side, one row per hand-frame (H rows), sorted by
        frame then hand_id.
    pixels: (H, 21, V, 2) raw pixels, NaN where the view did not see the hand.
    scores: (H, V) detection confidence, NaN where the view did not see the hand.
    world: (H, 21, V, 3) MediaPipe world landmarks (metres), NaN where the view did not see the hand.
    image_depth: (H, 21, V) MediaPipe's relative depth of each landmark in pixels (its z times the image width;
        0 at the wrist, smaller nearer the camera), NaN where the view did not see the hand or has no image size.
    body_wrist: (H, V, 2) raw pixels of the wrist of the hand's person and side in the views that see the body
        (:mod:`hands3d.reconstruction.body_wrists`), NaN where none; None: the session has no bodies.
    """

    keys: pd.DataFrame
    pixels: np.ndarray
    scores: np.ndarray
    world: np.ndarray
    image_depth: np.ndarray | None = None
    body_wrist: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.keys)

    def view_weights(self, min_confidence: float) -> tuple[np.ndarray, np.ndarray]:
        """The views used for reconstruction: (kept (H, V) bool: seen with a score of at least
        `min_confidence`; weights (H, V): the score clipped to [1e-3, 1] where kept, 0 elsewhere)."""
        kept = np.isfinite(self.scores) & (self.scores >= min_confidence)
        return kept, np.where(kept, np.clip(self.scores, 1e-3, 1.0), 0.0)


def gather_observations(landmarks: Mapping[str, pd.DataFrame], tracks: pd.DataFrame,
                        cameras: Sequence[Camera], wrists: pd.DataFrame | None = None) -> HandObservations:
    """Stack each track's detections per frame over the cameras (in `cameras` order); with `wrists` (the table
    of :func:`hands3d.association.persons.body_wrists`), each hand-frame's body wrist too."""
    names = [c.name for c in cameras]
    keys = (tracks.groupby(["frame", "hand_id"], sort=True)
            .agg(person=("person", "first"), side=("side", "first")).reset_index())
    n_hands, n_views = len(keys), len(names)
    pixels = np.full((n_hands, N_LANDMARKS, n_views, 2), np.nan)
    scores = np.full((n_hands, n_views), np.nan)
    world = np.full((n_hands, N_LANDMARKS, n_views, 3), np.nan)
    image_depth = np.full((n_hands, N_LANDMARKS, n_views), np.nan)
    for v, name in enumerate(names):
        table = landmarks.get(name)
        assigned = tracks[tracks["camera"] == name].drop_duplicates(["frame", "hand_id"])
        if n_hands == 0 or table is None or table.empty or assigned.empty:
            continue
        joined = table.merge(assigned[["frame", "detection", "hand_id"]], on=["frame", "detection"], how="inner")
        if joined.empty:
            continue
        view = stack(joined, ["frame", "hand_id"], {"pixels": ["x", "y"], "world": ["wx", "wy", "wz"], "z": "z"},
                     attributes=["handedness_score"])
        rows = key_rows(keys, view.keys, ["frame", "hand_id"]).astype(int)
        pixels[rows, :, v] = view["pixels"]
        world[rows, :, v] = view["world"]
        if cameras[v].image_size is not None:
            image_depth[rows, :, v] = view["z"] * float(cameras[v].image_size[0])
        scores[rows, v] = view.keys["handedness_score"].to_numpy()
    return HandObservations(keys, pixels, scores, world, image_depth,
                            None if wrists is None else wrist_pixels(keys, wrists, cameras))


@dataclass(frozen=True)
class Hands:
    """The reconstructed hand-frames of a session as the steps pass them on (R rows).

    keys: frame, hand_id, person, side (R rows).
    row: (R,) the hand-frame's row in the observations; -1 for one filled in between others.
    points: (R, 21, 3) world (mm), NaN where a landmark is not reconstructed.
    method: (R,) "stereo", "mono" or "interpolated".
    used: (R, V) bool, the views it was reconstructed from; weights: (R, V) their weights.
    pixels: (R, 21, V, 2) the observed raw pixels (NaN for a filled hand-frame).
    error_px: (R, 21) reprojection error of a stereo landmark's triangulation, NaN elsewhere.
    raw: (R, 21, 3) the points before smoothing (None until smoothing runs).
    depth_sigma: (R, 21) standard deviation (mm) of each point along the ray of its reference view, NaN where
        not stated (None: NaN everywhere).
    reference: (R,) that view (index into the cameras), -1 where none (None: -1 everywhere).
    lengths: hand_id -> (28,) link lengths of the track (the 20 bones, then 8 palm links), from its best
        stereo hand-frames (empty unless the bones step ran).
    """

    keys: pd.DataFrame
    row: np.ndarray
    points: np.ndarray
    method: np.ndarray
    used: np.ndarray
    weights: np.ndarray
    pixels: np.ndarray
    error_px: np.ndarray
    raw: np.ndarray | None = None
    lengths: dict[int, np.ndarray] = field(default_factory=dict)
    depth_sigma: np.ndarray | None = None
    reference: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.depth_sigma is None:
            object.__setattr__(self, "depth_sigma", np.full(self.points.shape[:2], np.nan))
        if self.reference is None:
            object.__setattr__(self, "reference", np.full(len(self.row), -1))

    def __len__(self) -> int:
        return len(self.keys)

    @classmethod
    def empty(cls, n_views: int) -> "Hands":
        keys = pd.DataFrame({"frame": pd.Series(dtype=np.int64), "hand_id": pd.Series(dtype=np.int64),
                             "person": pd.Series(dtype=np.int64), "side": pd.Series(dtype=object)})[KEY_COLUMNS]
        return cls(keys, np.zeros(0, dtype=int),
                   np.zeros((0, N_LANDMARKS, 3)), np.zeros(0, dtype=object), np.zeros((0, n_views), dtype=bool),
                   np.zeros((0, n_views)), np.zeros((0, N_LANDMARKS, n_views, 2)), np.zeros((0, N_LANDMARKS)))

    def take(self, rows: np.ndarray) -> "Hands":
        """The hand-frames `rows` (indices into this one), in that order."""
        return replace(self, keys=self.keys.iloc[rows].reset_index(drop=True), row=self.row[rows],
                       points=self.points[rows], method=self.method[rows], used=self.used[rows],
                       weights=self.weights[rows], pixels=self.pixels[rows], error_px=self.error_px[rows],
                       raw=None if self.raw is None else self.raw[rows], depth_sigma=self.depth_sigma[rows],
                       reference=self.reference[rows])

    def concat(self, other: "Hands") -> "Hands":
        """These hand-frames, then `other`'s (which carries no lengths of its own)."""
        if self.raw is not None or other.raw is not None:
            raise ValueError("hand-frames are concatenated before smoothing")
        if not len(other):
            return self
        if not len(self):
            return replace(other, lengths=self.lengths)
        return replace(self, keys=pd.concat([self.keys, other.keys], ignore_index=True),
                       **{name: np.concatenate([getattr(self, name), getattr(other, name)])
                          for name in ("row", "points", "method", "used", "weights", "pixels", "error_px",
                                       "depth_sigma", "reference")})

    def in_observation_order(self) -> "Hands":
        """Hand-frames of the observations first, in their order, then the filled ones, in theirs."""
        order = np.lexsort((np.arange(len(self)), np.where(self.row >= 0, self.row, np.iinfo(np.int64).max)))
        return self.take(order)
