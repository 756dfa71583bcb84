"""From 2D landmarks and hand tracks to 3D hand landmarks: the reconstruction as a list of steps.

Every tracked (frame, hand_id) is gathered with its landmarks in every view
(:func:`hands3d.reconstruction.state.gather_observations`); then each step of :data:`STEPS` takes the
reconstructed hand-frames so far and returns them, extended or refined:

1. stereo (:mod:`hands3d.reconstruction.stereo`): all landmarks triangulated in one batch and filtered;
2. bones (:mod:`hands3d.reconstruction.bones`): per track, 20 bone lengths (and 8 palm distances) from its
   best stereo frames; the stereo hands refined again as whole hands with the bone lengths as soft constraints;
3. mono (:mod:`hands3d.reconstruction.mono`): tracked hand-frames seen by one confident view, solved with
   the track's bone lengths, a prior from its nearest stereo frames and MediaPipe's bone directions; further
   from stereo, from the hand's size (:mod:`hands3d.reconstruction.mono_size`) and its body's wrist in the other
   views (:mod:`hands3d.reconstruction.body_wrists`);
4. interpolation (:mod:`hands3d.reconstruction.interpolation`): short gaps between two stereo hand-frames;
5. smoothing (:mod:`hands3d.reconstruction.smoothing`): every track over its runs of consecutive frames,
   bone lengths restored afterwards; the points before it are kept (``hands3d_raw.parquet``);
6. sides (:mod:`hands3d.reconstruction.sides`): each track's side decided again from its final stereo hands.

Every step has the signature ``step(hands, observations, cameras, params) -> hands`` and is switched off by
its section's ``enabled: false`` (stereo always runs); with every other step off the result is stereo only.

Every point carries ``depth_sigma_mm``, its standard deviation along the ray of its reference view (stereo: the
triangulation's covariance; mono and interpolated: measured models; smoothing passes it through unchanged, so
it is an upper bound of the smoothed point's); with ``filtering.max_depth_sigma_mm`` the points stated less
certain than that are dropped after every step.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, replace
from typing import Callable, Mapping, Sequence

import numpy as np
import pandas as pd

from hands3d.geometry.camera import Camera
from hands3d.handframes import unstack, view_distances
from hands3d.io.tables import conform, empty_table
from hands3d.reconstruction.bones import bones
from hands3d.reconstruction.interpolation import interpolation
from hands3d.reconstruction.mono import mono
from hands3d.reconstruction.params import ReconstructionParams
from hands3d.reconstruction.sides import final_sides
from hands3d.reconstruction.smoothing import smoothing
from hands3d.reconstruction.state import HandObservations, Hands, gather_observations
from hands3d.reconstruction.stereo import errors_table, stereo, unfiltered_errors
from hands3d.skeleton import N_BONES, N_LANDMARKS

log = logging.getLogger(__name__)

Step = Callable[[Hands, HandObservations, Sequence[Camera], ReconstructionParams], Hands]

#: the steps in order, by the config section that switches each on (stereo always runs)
STEPS: tuple[tuple[str, Step], ...] = (
    ("triangulation", stereo),
    ("bones", bones),
    ("mono", mono),
    ("interpolation", interpolation),
    ("smoothing", smoothing),
    ("sides", final_sides),
)




@dataclass(frozen=True)
class Reconstruction:
    """The result of :func:`reconstruct_session`.

    hands3d: the hands3d table (smoothed where smoothing is on).
    raw: the same hand-frames before smoothing (hands3d schema; interpolated rows linear).
    errors: the reprojection_errors table.
    bone_lengths: hand_id -> (20,) bone lengths (mm) from the track's best stereo frames.
    """

    hands3d: pd.DataFrame
    raw: pd.DataFrame
    errors: pd.DataFrame
    bone_lengths: dict[int, np.ndarray]


def reconstruct_session(landmarks: Mapping[str, pd.DataFrame], tracks: pd.DataFrame, cameras: Sequence[Camera],
                        params: ReconstructionParams = ReconstructionParams(),
                        wrists: pd.DataFrame | None = None) -> Reconstruction:
    """Every step of :data:`STEPS` that `params` switches on (module docstring).

    wrists: the persons' body wrists per view (the body_wrists table, :func:`hands3d.association.persons.body_wrists`),
    for the one-view hands the stereo prediction did not place (`mono.from_body`); None: the session has no bodies.

    The errors table holds, per landmark and camera, the reprojection error before filtering
    (`stage` = "unfiltered": every view, every point seen by two or more views, triangulated) and
    after it (`stage` = "filtered": exactly the points of hands3d, in the views they were
    reconstructed from).
    """
    started = time.perf_counter()
    cameras = list(cameras)
    obs = gather_observations(landmarks, tracks, cameras, wrists)
    if len(obs) == 0:
        log.info("hands3d: no tracked hand-frame, nothing to reconstruct")
        return Reconstruction(empty_table("hands3d"), empty_table("hands3d"), empty_table("reprojection_errors"), {})
    hands = run_steps(obs, cameras, params)
    if len(hands) == 0:
        views = np.isfinite(obs.scores).sum(axis=1)
        log.warning("hands3d: %d tracked hand-frames, none reconstructed (seen by two or more views: %d): a "
                    "hand-frame needs two views that pass the filters, or one view near a stereo frame of its "
                    "track (mono), or mono.from_size, or its body's wrist in another view (mono.from_body)", len(obs),
                    int((views >= 2).sum()))
    raw = hands.raw if hands.raw is not None else hands.points
    hands3d, view_errors = hands_table(hands, hands.points, cameras)
    raw_table, _ = hands_table(hands, raw, cameras)
    names = [c.name for c in cameras]
    unfiltered, triangulated = unfiltered_errors(obs, cameras, params)
    errors = pd.concat([
        errors_table(obs.keys, unfiltered, triangulated, names, "unfiltered"),
        errors_table(hands.keys, view_errors.reshape(-1, len(names)),
                     np.ones(view_errors.shape[0] * N_LANDMARKS, bool), names, "filtered"),
    ], ignore_index=True)
    errors = errors.sort_values(["stage", "frame", "hand_id", "landmark", "camera"], kind="stable")
    counts = hands3d.drop_duplicates(["frame", "hand_id"])["method"].value_counts().to_dict()
    log.info("hands3d: %s hand-frames by method, smoothing %s, %.1f s", counts,
             "on" if params.smoothing.enabled else "off", time.perf_counter() - started)
    return Reconstruction(conform(hands3d, "hands3d"), conform(raw_table, "hands3d"),
                          conform(errors, "reprojection_errors"),
                          {hand_id: value[:N_BONES] for hand_id, value in hands.lengths.items()})


def run_steps(obs: HandObservations, cameras: Sequence[Camera], params: ReconstructionParams) -> Hands:
    """The hand-frames after every step of :data:`STEPS` that `params` switches on, then the depth filter."""
    hands = Hands.empty(len(cameras))
    for section, step in STEPS:
        if params.enabled(section):
            hands = step(hands, obs, cameras, params)
    return drop_uncertain(hands, params.filtering.max_depth_sigma_mm)


def drop_uncertain(hands: Hands, max_depth_sigma_mm: float | None) -> Hands:
    """The hand-frames with every point whose depth_sigma exceeds `max_depth_sigma_mm` made NaN (a point with
    no stated sigma is kept); hand-frames left with no point are dropped. None: unchanged."""
    if max_depth_sigma_mm is None or not len(hands):
        return hands
    drop = hands.depth_sigma > max_depth_sigma_mm  # NaN compares False
    if not drop.any():
        return hands
    points = np.where(drop[..., None], np.nan, hands.points)
    raw = None if hands.raw is None else np.where(drop[..., None], np.nan, hands.raw)
    log.info("filtering: %d points with depth_sigma above %g mm dropped", int(drop.sum()), max_depth_sigma_mm)
    kept = replace(hands, points=points, raw=raw, depth_sigma=np.where(drop, np.nan, hands.depth_sigma),
                   error_px=np.where(drop, np.nan, hands.error_px))
    return kept.take(np.flatnonzero(np.isfinite(points).all(axis=-1).any(axis=1)))


def reconstruct(landmarks: Mapping[str, pd.DataFrame], tracks: pd.DataFrame, cameras: Sequence[Camera],
                params: ReconstructionParams = ReconstructionParams()) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(hands3d, reprojection_errors) of :func:`reconstruct_session`."""
    result = reconstruct_session(landmarks, tracks, cameras, params)
    return result.hands3d, result.errors


def hands_table(hands: Hands, points: np.ndarray, cameras: Sequence[Camera]) -> tuple[pd.DataFrame, np.ndarray]:
    """The hands3d table of `points` (R, 21, 3) and its per-view reprojection errors (R, 21, V), NaN where a
    view was not used."""
    reconstructed = np.isfinite(points).all(axis=-1)
    view_errors = np.where(reconstructed[..., None], view_distances(points, hands.pixels, cameras, hands.used), np.nan)
    seen = np.isfinite(view_errors)
    w = np.where(seen, hands.weights[:, None, :], 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        error = (w * np.nan_to_num(view_errors)).sum(axis=-1) / w.sum(axis=-1)
    keys = hands.keys.assign(method=hands.method)
    table = unstack(keys, {"X": points[..., 0], "Y": points[..., 1], "Z": points[..., 2],
                           "n_views": seen.sum(axis=-1), "reprojection_error_px": error,
                           "depth_sigma_mm": hands.depth_sigma}, reconstructed)
    table = table[["frame", "hand_id", "person", "side", "landmark", "X", "Y", "Z", "n_views",
                   "reprojection_error_px", "method", "depth_sigma_mm"]]
    return table.sort_values(["frame", "hand_id", "landmark"], kind="stable"), view_errors
