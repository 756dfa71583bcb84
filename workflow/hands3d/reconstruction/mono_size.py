"""One-view hands that no stereo frame of their track is near: depth from the hand's size in the image.

A hand-frame seen by one camera, more than `mono.max_frames_from_stereo` frames from any stereo frame of its
track (or in a track never seen by two cameras), has no stereo prediction to lean on. Its depth then comes
from its size: the hand's 28 link lengths (20 bones and 8 distances across the palm, a nearly rigid body)
are known, and only one depth along the rays makes the landmarks that far apart. The lengths come, in this
order, from:

1. ``track``: the track's own stereo frames (:mod:`hands3d.reconstruction.bones`);
2. ``person``: the same person's other hand (left and right hands of one person differ by a few percent);
3. ``session``: the median of the session's tracks that have lengths (another person of the session);
4. ``mediapipe``: MediaPipe's metric world landmarks of the track itself (its model's idea of the hand's
   size), the population prior when the session has no stereo hand at all.

The hand is started on its rays at the depth that places MediaPipe's world-landmark shape, scaled to those
lengths (:func:`hands3d.geometry.size_depth.place_shape`), then fitted as a whole hand
(:func:`hands3d.reconstruction.handfit.fit_hands`: reprojection, link lengths, MediaPipe's bone directions;
no position prior). Its stated uncertainty along the ray, depth_sigma_mm, is the placement's covariance
with the landmark noise `filtering.landmark_sigma_px`, combined with the relative uncertainty of the
lengths' source (`mono.size_sigma_*`: measured, README "Measured", "One-view hands").
"""

from __future__ import annotations

import logging
import warnings
from typing import Sequence

import numpy as np
import pandas as pd

from hands3d.geometry.camera import Camera
from hands3d.geometry.projection import undistort_normalized
from hands3d.geometry.size_depth import depth_sigma, place_shape
from hands3d.reconstruction.handfit import HandTerms, fit_hands
from hands3d.reconstruction.mediapipe_shape import mediapipe_directions, rays_through_centres
from hands3d.reconstruction.params import ReconstructionParams
from hands3d.skeleton import LINKS, N_BONES, N_LANDMARKS, link_lengths

log = logging.getLogger(__name__)

#: where a hand's link lengths come from, best first (:data:`SIZE_SOURCES` index in the ``size_source`` arrays)
SIZE_SOURCES = ("track", "person", "session", "mediapipe")


def _nanmedian_rows(x: np.ndarray) -> np.ndarray:
    """(N, K) -> (K,) per-column median over the finite rows; NaN where none."""
    with np.errstate(all="ignore"):
        out = np.full(x.shape[1], np.nan)
        seen = np.isfinite(x).any(axis=0)
        if seen.any():
            out[seen] = np.nanmedian(x[:, seen], axis=0)
        return out


def hand_sizes(keys: pd.DataFrame, track_lengths: dict[int, np.ndarray], world: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """The link lengths each hand-frame's hand is taken to have, and where they come from.

    keys: (H rows) frame, hand_id, person, side; track_lengths: hand_id -> (28,) mm, tracks with stereo
    lengths; world: (H, 21, V, 3) MediaPipe world landmarks (m), NaN where a view did not see the hand.
    Returns lengths (H, 28) mm and source (H,) int, an index into :data:`SIZE_SOURCES` (-1: none).
    """
    n = len(keys)
    lengths = np.full((n, len(LINKS)), np.nan)
    source = np.full(n, -1)
    ids = keys["hand_id"].to_numpy()
    persons = keys["person"].to_numpy()
    track_of = {int(h): np.asarray(v, dtype=np.float64) for h, v in track_lengths.items()}
    person_of_track = pd.Series(persons, index=ids).groupby(level=0).first().to_dict()
    by_person: dict[int, list[np.ndarray]] = {}
    for h, value in track_of.items():
        if h in person_of_track and person_of_track[h] >= 0:
            by_person.setdefault(int(person_of_track[h]), []).append(value)
    session = _nanmedian_rows(np.stack(list(track_of.values()))) if track_of else np.full(len(LINKS), np.nan)
    # MediaPipe's world landmarks: the track's median link lengths over all its hand-frames and views
    world_links = link_lengths(np.moveaxis(world, 2, 1) * 1000.0, LINKS)  # (H, V, 28)
    for track in np.unique(ids):  # per-track loop: a handful of tracks
        rows = ids == track
        person = int(persons[rows][0])
        candidates = [track_of.get(int(track))]
        candidates.append(_nanmedian_rows(np.stack(by_person[person])) if by_person.get(person) else None)
        candidates.append(session)
        candidates.append(_nanmedian_rows(world_links[rows].reshape(-1, len(LINKS))))
        for k, value in enumerate(candidates):
            if value is not None and np.isfinite(value).all():
                lengths[rows] = value
                source[rows] = k
                break
    return lengths, source


def size_sigmas(params: ReconstructionParams) -> np.ndarray:
    """(4,) the relative size uncertainty of each of :data:`SIZE_SOURCES`."""
    return np.array([getattr(params.mono, f"size_sigma_{name}") for name in SIZE_SOURCES])


def fit_from_size(pixels: np.ndarray, weights: np.ndarray, world: np.ndarray, lengths: np.ndarray,
                  source: np.ndarray, view: np.ndarray, cameras: Sequence[Camera], params: ReconstructionParams,
                  start: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """One-view hands solved from their size.

    pixels: (M, 21, V, 2) raw pixels; weights: (M, V), only the hand-frame's one view nonzero; world:
    (M, 21, 3) MediaPipe world landmarks (m) of that view, NaN where it has none (MediaPipe Holistic's hands);
    lengths: (M, 28) mm; source: (M,) index into :data:`SIZE_SOURCES`; view: (M,) the view; start: (M, 3) world
    mm or None, a point near the hand (its body's wrist): a hand without world landmarks starts flat on its
    rays at that point's depth (without `start`, or where it is NaN, it is not solved). Returns points
    (M, 21, 3) world mm and depth_sigma (M,) mm, the stated standard deviation of the hand's depth along the
    ray through its centre.
    """
    m = len(view)
    points = np.full((m, N_LANDMARKS, 3), np.nan)
    sigma = np.full(m, np.nan)
    if m == 0:
        return points, sigma
    initial = np.full((m, N_LANDMARKS, 3), np.nan)
    directions = np.full((m, N_BONES, 3), np.nan)
    palm = slice(N_BONES, len(LINKS))
    for v, camera in enumerate(cameras):
        sel = np.flatnonzero(view == v)
        if sel.size == 0:
            continue
        px = pixels[sel, :, v]
        xy = undistort_normalized(px, camera)
        shape = np.einsum("hxy,hly->hlx", rays_through_centres(px, camera), world[sel] * 1000.0)
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # a hand without a shape (it starts flat, below)
            scale = np.nanmedian(lengths[sel][:, palm] / link_lengths(shape, LINKS[palm]), axis=1)
        t, _, _ = place_shape(xy, shape * scale[:, None, None])
        depth = shape[..., 2] * scale[:, None] + t[:, None, 2]
        flat = ~np.isfinite(world[sel]).all(axis=(1, 2))
        if start is not None and flat.any():  # no shape: every landmark at the start's depth
            depth[flat] = camera.to_camera(start[sel[flat]])[:, 2:3]
        cam = np.concatenate([xy * depth[..., None], depth[..., None]], axis=-1)
        initial[sel] = (cam - camera.T) @ camera.R
        if params.mono.shape_sigma_mm is not None:
            directions[sel] = mediapipe_directions(world[sel], px, camera)
    terms = HandTerms(pixels, weights, lengths, np.full((m, N_LANDMARKS, 3), np.nan), np.ones(m), directions)
    fitted = fit_hands(initial, terms, cameras, shape_sigma_mm=params.mono.shape_sigma_mm, **params.hand_fit)
    scale_sigma = size_sigmas(params)[np.clip(source, 0, len(SIZE_SOURCES) - 1)]
    for v, camera in enumerate(cameras):
        sel = np.flatnonzero(view == v)
        if sel.size == 0:
            continue
        xy = undistort_normalized(pixels[sel, :, v], camera)
        in_camera = camera.to_camera(fitted[sel])
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # a hand the fit left without any finite landmark
            centre = np.nanmean(in_camera, axis=1)
        t, cov, _ = place_shape(xy, in_camera - centre[:, None])
        noise = params.filtering.landmark_sigma_px / float(camera.K[0, 0])
        sigma[sel] = depth_sigma(t, cov, noise, scale_sigma[sel])
        points[sel] = fitted[sel]
    log.info("mono from size: %d hand-frames, lengths from %s", m,
             ", ".join(f"{name} {int((source == k).sum())}" for k, name in enumerate(SIZE_SOURCES)))
    return points, sigma
