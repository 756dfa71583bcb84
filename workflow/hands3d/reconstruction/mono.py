"""One-view (mono) hands: a tracked hand-frame seen by one confident view, solved with its track's knowledge.

One camera's rays fix where each landmark is in the image but hardly its depth. A tracked hand
seen in one view is therefore solved (:func:`hands3d.reconstruction.handfit.fit_hands`) together with what
its track knows:

- its 20 bone lengths and the 8 distances across its palm from the track's best stereo frames
  (:mod:`hands3d.reconstruction.bones`): a rigid palm of known size whose image size gives its depth;
- its landmarks predicted from the nearest stereo frames of the same track (linear interpolation
  between the stereo frames around a gap, the last one held beyond a track's end), a prior whose
  uncertainty grows with the distance in frames;
- optionally MediaPipe's metric world landmarks, whose bone directions (in a frame aligned with
  the camera) tell which end of a bone is nearer the camera.

Uncertainty: a one-view landmark's depth_sigma (along the ray of its view) is the measured model
``depth_sigma_mm + depth_sigma_growth_mm * d``, d the distance in frames from the track's nearest stereo frame
(tuned on a rendered session so that about 68 % of the true errors along the ray lie within it, README
"Measured", "Uncertainty"), a measured model rather than the fit's own covariance.
"""

from __future__ import annotations

import logging
from typing import Sequence

import numpy as np

from hands3d.geometry.camera import Camera
from hands3d.geometry.projection import undistort_normalized
from hands3d.handframes import view_distances
from hands3d.reconstruction.body_wrists import at_body_depth, wrist_from_bodies
from hands3d.reconstruction.bones import per_hand_frame
from hands3d.reconstruction.handfit import HandTerms, fit_hands
from hands3d.reconstruction.mediapipe_shape import image_shape, mediapipe_directions
from hands3d.reconstruction.mono_size import fit_from_size, hand_sizes
from hands3d.reconstruction.params import ReconstructionParams
from hands3d.reconstruction.state import HandObservations, Hands
from hands3d.reconstruction.stereo import filter_landmarks
from hands3d.skeleton import LINKS, N_BONES, N_LANDMARKS

log = logging.getLogger(__name__)


def predict_landmarks(frames: np.ndarray, hand_id: np.ndarray, known_frames: np.ndarray, known_ids: np.ndarray,
                      known_points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Landmarks of each (frame, hand_id) predicted from the known (stereo) hand-frames of the same track.

    frames, hand_id: (M,) queries; known_frames, known_ids: (K,); known_points: (K, 21, 3).
    Between two known frames of the track: linear interpolation per landmark; before the first or
    after the last: that frame held. Returns prior (M, 21, 3) (NaN for a track with no known frame)
    and distance (M,) in frames to the nearest known frame of the track (inf when none).
    """
    prior = np.full((len(frames), N_LANDMARKS, 3), np.nan)
    distance = np.full(len(frames), np.inf)
    for track in np.unique(hand_id):  # per-track loop; vectorised over the track's frames
        query = np.flatnonzero(hand_id == track)
        known = np.flatnonzero(known_ids == track)
        if known.size == 0:
            continue
        known = known[np.argsort(known_frames[known], kind="stable")]
        kf = known_frames[known].astype(float)
        f = frames[query].astype(float)
        after = np.clip(np.searchsorted(kf, f, side="left"), 0, kf.size - 1)
        before = np.clip(np.searchsorted(kf, f, side="right") - 1, 0, kf.size - 1)
        f0, f1 = kf[before], kf[after]
        span = f1 - f0
        with np.errstate(divide="ignore", invalid="ignore"):
            a = np.where(span > 0, (f - f0) / span, 0.0)
        a = np.clip(a, 0.0, 1.0)
        # beyond the ends both indices point at the same end frame, so the hold falls out of the formula
        p0, p1 = known_points[known[before]], known_points[known[after]]
        prior[query] = p0 + a[:, None, None] * (p1 - p0)
        distance[query] = np.minimum(np.abs(f - f0), np.abs(f1 - f))
    return prior, distance


def start_on_rays(prior: np.ndarray, pixels: np.ndarray, camera: Camera) -> np.ndarray:
    """Starting landmarks for a one-view fit: each on its viewing ray at the camera depth of its prior.

    prior: (H, 21, 3) world; pixels: (H, 21, 2) raw pixels of the view. Returns (H, 21, 3).
    """
    xy = undistort_normalized(pixels, camera)
    depth = camera.to_camera(prior)[..., 2]
    depth = np.where(depth > 1.0, depth, np.nanmedian(np.where(depth > 1.0, depth, np.nan)))
    cam = np.concatenate([xy * depth[..., None], depth[..., None]], axis=-1)
    return (cam - camera.T) @ camera.R  # R^T (x_cam - T)


#: the mono prior acts on each of the 21 landmarks: each with sqrt(21) times the hand's position uncertainty, so
#: that together they hold the hand's position (its depth) as tightly as `prior_sigma_mm` says, no tighter
PRIOR_SPREAD = float(np.sqrt(N_LANDMARKS))


def mono_depth_sigma(distance: np.ndarray, params: ReconstructionParams) -> np.ndarray:
    """(M,) frames from the track's nearest stereo frame -> (M,) the one-view depth_sigma (mm) of the model."""
    return params.mono.depth_sigma_mm + params.mono.depth_sigma_growth_mm * np.asarray(distance, dtype=float)


def mono(hands: Hands, obs: HandObservations, cameras: Sequence[Camera], params: ReconstructionParams) -> Hands:
    """The step: tracked hand-frames seen by one confident view (with `from_failed_stereo`, also those seen by
    two whose stereo result failed the filters, from the view that fits best), method "mono"."""
    n_hands = len(obs)
    kept_view, weights = obs.view_weights(params.filtering.min_confidence)
    stereo = np.zeros(n_hands, dtype=bool)
    complete = np.zeros(n_hands, dtype=bool)
    points = np.full((n_hands, N_LANDMARKS, 3), np.nan)
    is_stereo = hands.method == "stereo"
    rows = hands.row[is_stereo]
    stereo[rows] = True
    complete[rows] = np.isfinite(hands.points[is_stereo]).all(axis=(1, 2))
    points[rows] = hands.points[is_stereo]
    candidates = kept_view & ~stereo[:, None]
    if not params.mono.from_failed_stereo:
        candidates &= kept_view.sum(axis=1, keepdims=True) == 1  # seen by one (confident) view only
    track_lengths = (per_hand_frame(hands.lengths, obs.keys["hand_id"].to_numpy()) if params.bones.enabled
                     else None)
    fitted, view, keep, distance = _fit_views(obs, weights, candidates, complete, points, track_lengths,
                                              list(cameras), params)
    sigma = mono_depth_sigma(distance, params)
    if params.mono.from_size or params.mono.from_body:
        _fit_by_size_and_body(obs, weights, candidates, complete, hands, list(cameras), params,
                             (fitted, view, keep, sigma))
    found = np.flatnonzero(view >= 0)
    used = np.zeros((found.size, len(cameras)), dtype=bool)
    used[np.arange(found.size), view[found]] = True
    log.info("mono: %d hand-frames reconstructed from one view", found.size)
    new = Hands(obs.keys.iloc[found].reset_index(drop=True), found,
                np.where(keep[found, :, None], fitted[found], np.nan), np.full(found.size, "mono", dtype=object),
                used, weights[found], obs.pixels[found], np.full((found.size, N_LANDMARKS), np.nan),
                depth_sigma=np.repeat(sigma[found][:, None], N_LANDMARKS, axis=1),
                reference=view[found])
    return hands.concat(new).in_observation_order()


def _fit_views(obs: HandObservations, weights: np.ndarray, candidate_views: np.ndarray, complete: np.ndarray,
               points: np.ndarray, track_lengths: np.ndarray | None, cameras: list[Camera],
               params: ReconstructionParams) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One-view fits of every candidate (hand-frame, view); per hand-frame the best view that passes the filters.

    Arrays per hand-frame of the observations (H rows): weights (H, V), candidate_views (H, V) bool, complete (H,)
    bool (a complete stereo hand-frame, a prior for its track), points (H, 21, 3) (the stereo hands),
    track_lengths (H, 28) or None (no link-length terms). Returns points (H, 21, 3), view (H,) (-1: none),
    keep (H, 21) and distance (H,) in frames from the track's nearest stereo frame (inf where no fit).
    """
    mono, filtering = params.mono, params.filtering
    n_hands, n_views = candidate_views.shape
    out_points = np.full((n_hands, N_LANDMARKS, 3), np.nan)
    out_view = np.full(n_hands, -1)
    out_keep = np.zeros((n_hands, N_LANDMARKS), dtype=bool)
    out_distance = np.full(n_hands, np.inf)
    whole = np.isfinite(obs.pixels).all(axis=(1, 3))  # (H, V): all 21 landmarks in the view
    cand_h, cand_v = np.nonzero(candidate_views & whole)
    frames, ids = obs.keys["frame"].to_numpy(), obs.keys["hand_id"].to_numpy()
    prior, distance = predict_landmarks(frames[cand_h], ids[cand_h], frames[complete], ids[complete], points[complete])
    ok = distance <= mono.max_frames_from_stereo
    lengths = np.full((n_hands, len(LINKS)), np.nan) if track_lengths is None else track_lengths
    if track_lengths is not None:
        ok &= np.isfinite(lengths[cand_h]).all(axis=1)
    cand_h, cand_v, prior, distance = cand_h[ok], cand_v[ok], prior[ok], distance[ok]
    m = cand_h.size
    if m == 0:
        return out_points, out_view, out_keep, out_distance
    w = np.zeros((m, n_views))
    w[np.arange(m), cand_v] = weights[cand_h, cand_v]
    pixels = obs.pixels[cand_h]
    initial = np.empty((m, N_LANDMARKS, 3))
    directions = np.full((m, N_BONES, 3), np.nan)
    for v, camera in enumerate(cameras):
        sel = cand_v == v
        if not sel.any():
            continue
        initial[sel] = start_on_rays(prior[sel], pixels[sel, :, v], camera)
        if mono.shape_sigma_mm is not None and obs.world is not None:
            directions[sel] = mediapipe_directions(obs.world[cand_h[sel], :, v], pixels[sel, :, v], camera)
    sigma = (mono.prior_sigma_mm + mono.prior_sigma_growth_mm * distance) * PRIOR_SPREAD
    terms = HandTerms(pixels, w, lengths[cand_h], prior, sigma,
                      directions)
    fitted = fit_hands(initial, terms, cameras, shape_sigma_mm=mono.shape_sigma_mm, **params.hand_fit)
    error = view_distances(fitted, pixels, cameras, w > 0)[np.arange(m), :, cand_v]
    keep = filter_landmarks(fitted, error, np.isfinite(error), filtering)
    if mono.max_prior_sigmas is not None:
        # how far the fit moved the hand from its prediction, in units of the prediction's uncertainty: a
        # detection of another hand, or a hand that moved unlike its prediction, lands far from it
        moved = np.linalg.norm((fitted - prior).mean(axis=1), axis=-1) / (sigma / PRIOR_SPREAD)
        keep &= (moved <= mono.max_prior_sigmas)[:, None]
    with np.errstate(all="ignore"):
        score = np.where(keep.any(axis=1), np.where(keep, error, 0.0).sum(axis=1) / keep.sum(axis=1), np.inf)
    order = np.lexsort((score, cand_h))
    first = order[np.r_[True, cand_h[order][1:] != cand_h[order][:-1]]]
    first = first[np.isfinite(score[first])]
    out_points[cand_h[first]] = fitted[first]
    out_view[cand_h[first]] = cand_v[first]
    out_keep[cand_h[first]] = keep[first]
    out_distance[cand_h[first]] = distance[first]
    log.info("mono: %d candidate (hand-frame, view) pairs, %d hand-frames pass the filters", m, first.size)
    return out_points, out_view, out_keep, out_distance


def _view_shapes(obs: HandObservations, rows: np.ndarray, view: np.ndarray, cameras: list[Camera]) -> np.ndarray:
    """(R, 21, 3) the shape of hand-frames `rows` in their views `view` (R,): MediaPipe's world landmarks (m), or
    where a detection has none (MediaPipe Holistic's hands) the shape of its image landmarks and relative depth
    (:func:`hands3d.reconstruction.mediapipe_shape.image_shape`, arbitrary scale); NaN where neither."""
    shapes = obs.world[rows, :, view].copy()
    if obs.image_depth is None:
        return shapes
    missing = ~np.isfinite(shapes).all(axis=(1, 2)) & np.isfinite(obs.image_depth[rows, :, view]).all(axis=1)
    for v, camera in enumerate(cameras):
        sel = np.flatnonzero(missing & (view == v))
        if sel.size:
            shapes[sel] = image_shape(obs.pixels[rows[sel], :, v], obs.image_depth[rows[sel], :, v], camera)
    return shapes


def _fit_by_size_and_body(obs: HandObservations, weights: np.ndarray, candidates: np.ndarray, complete: np.ndarray,
                         hands: Hands, cameras: list[Camera], params: ReconstructionParams,
                         out: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]) -> None:
    """The one-view hand-frames the stereo prediction did not place, solved from their size and their body (in place).

    Hand-frames with a candidate view (candidates (H, V)) but no fit yet, in the candidate view with the highest
    weight, :func:`hands3d.reconstruction.mono_size.fit_from_size`: with `mono.from_body`, those whose body's
    wrist another view sees, the depth then combined with the wrist's
    (:func:`hands3d.reconstruction.body_wrists.at_body_depth`), however near a stereo frame (the body does not
    rest on the stereo prediction, which fails for a hand swinging fast); with `mono.from_size`, also those
    more than `mono.max_frames_from_stereo` frames from their track's nearest complete stereo frame (complete
    (H,)) or in a track without one, from their size alone. Then the reprojection filters. out: the (points
    (H, 21, 3), view (H,), keep (H, 21), depth_sigma (H,)) to fill.
    """
    points, view, keep, sigma = out
    mono = params.mono
    by_body = mono.from_body and obs.body_wrist is not None
    if not (mono.from_size or by_body):
        return
    whole = np.isfinite(obs.pixels).all(axis=(1, 3))
    usable = candidates & whole & (view < 0)[:, None]
    rows = np.flatnonzero(usable.any(axis=1))
    if rows.size == 0:
        return
    frames, ids = obs.keys["frame"].to_numpy(), obs.keys["hand_id"].to_numpy()
    _, distance = predict_landmarks(frames[rows], ids[rows], frames[complete], ids[complete],
                                    np.zeros((int(complete.sum()), N_LANDMARKS, 3)))
    far = distance > mono.max_frames_from_stereo
    if not by_body:
        rows, far = rows[far], far[far]
    best = np.argmax(np.where(usable[rows], weights[rows], -1.0), axis=1)
    wrist = np.full((rows.size, 3), np.nan)
    wrist_sigma = np.full(rows.size, np.nan)
    if by_body:
        wrist, wrist_sigma = wrist_from_bodies(obs.pixels[rows, 0, best], obs.body_wrist[rows], best, cameras,
                                               mono.body_wrist_sigma_px, mono.body_wrist_gate_px)
    at_wrist = np.isfinite(wrist).all(axis=1)
    lengths, source = hand_sizes(obs.keys, hands.lengths, obs.world)
    world = _view_shapes(obs, rows, best, cameras)  # (R, 21, 3)
    # a hand needs its lengths and a start: a shape, or its body's wrist; near stereo, or without from_size,
    # only the hands at a body's wrist
    has = np.isfinite(lengths[rows]).all(axis=1) & (np.isfinite(world).all(axis=(1, 2)) | at_wrist)
    has &= at_wrist | (far & mono.from_size)
    has = np.flatnonzero(has)
    rows, best, wrist, wrist_sigma, far = rows[has], best[has], wrist[has], wrist_sigma[has], far[has]
    if rows.size == 0:
        return
    w = np.zeros((rows.size, len(cameras)))
    w[np.arange(rows.size), best] = weights[rows, best]
    pixels = obs.pixels[rows]
    fitted, stated = fit_from_size(pixels, w, world[has], lengths[rows], source[rows], best, cameras, params,
                                   start=wrist)
    fitted, stated, placed = at_body_depth(fitted, stated, wrist, wrist_sigma, best, cameras)
    # a hand its body did not place after all (its depth along the ray disagreed) is kept only as the size's
    stated = np.where(placed | (far & mono.from_size), stated, np.nan)
    error = view_distances(fitted, pixels, cameras, w > 0)[np.arange(rows.size), :, best]
    passed = filter_landmarks(fitted, error, np.isfinite(error), params.filtering) & np.isfinite(stated)[:, None]
    ok = passed.any(axis=1)
    rows, best = rows[ok], best[ok]
    points[rows], view[rows], keep[rows], sigma[rows] = fitted[ok], best, passed[ok], stated[ok]
    log.info("mono: %d hand-frames solved from their size, %d of them at their body's wrist",
             rows.size, int(placed[ok].sum()))
