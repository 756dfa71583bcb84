"""Who is who across views: whole bodies matched between cameras, their left and right made to agree.

MediaPipe Pose follows one person per instance and labels their left and right itself, in each view on its
own; seen from behind it often swaps them. Two steps make the views agree:

1. :func:`triangulate_bodies`, per body-frame (one person at one frame, seen by V views): which views' labels
   to swap so that the views agree in 3D. Every swap pattern of the views (view 0 fixed; 2^(V-1) patterns) is
   triangulated at once on the left/right joint pairs of :data:`hands3d.body_skeleton.SIDE_JOINTS` (DLT), and
   the pattern with the lowest reprojection error wins. Which way round the whole body is, is then the
   majority of the views' own labels; a tie is broken by the body's 3D chirality (the nose is in front of
   the chest: ``((L_shoulder - R_shoulder) x (shoulders - hips)) . (nose - shoulders) > 0``). While a view's
   body reprojects worse than ``max_view_error_px`` (median over the landmarks it saw) and three views remain,
   the view without which the others agree best is left out (another person, a failed fit) and the body
   triangulated again; a view still beyond the gate at the end is not an inlier.
2. :func:`match_tracklets`: the bodies each camera followed over time (tracklets: one MediaPipe instance on one
   person, :mod:`hands3d.detection.bodies`) are matched across cameras by the median reprojection error of their
   shoulders and hips triangulated from the two views over the frames both saw (left/right-swap invariant),
   and joined into persons greedily, cheapest pair first, never joining two tracklets of one camera that
   overlap in time, only while every overlapping pair of the two groups stays under ``match_gate_px``.
"""

from __future__ import annotations

import itertools
import logging
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from hands3d.body_skeleton import HIPS, MIRROR, N_BODY_LANDMARKS, NOSE, SHOULDERS, SIDE_JOINTS, TORSO
from hands3d.geometry.camera import Camera
from hands3d.geometry.projection import project
from hands3d.geometry.triangulation import triangulate
from hands3d.nanstats import nanmedian_last

log = logging.getLogger(__name__)

__all__ = ["BodyTriangulation", "body_chirality", "match_tracklets", "triangulate_bodies"]


@dataclass(frozen=True)
class BodyTriangulation:
    """N body-frames seen by V views.

    points: (N, 33, 3) world, labels as the views agree (NaN where fewer than two views saw a landmark);
    error_px: (N, 33) mean reprojection error; swapped: (N, V) the view's left/right labels were swapped;
    inlier: (N, V) the view saw the body and agrees with the others; view_error_px: (N, V) median
    reprojection error of the view's landmarks (NaN where the view did not see the body).
    """

    points: np.ndarray
    error_px: np.ndarray
    swapped: np.ndarray
    inlier: np.ndarray
    view_error_px: np.ndarray


def body_chirality(points: np.ndarray) -> np.ndarray:
    """(..., 33, 3) bodies -> (...,) > 0 when the nose is in front of the chest as the left/right labels say,
    in units of the shoulder width times the torso length (NaN where a joint is missing)."""
    left, right = points[..., SHOULDERS[0], :], points[..., SHOULDERS[1], :]
    chest = 0.5 * (left + right)
    up = chest - 0.5 * (points[..., HIPS[0], :] + points[..., HIPS[1], :])
    forward = np.cross(left - right, up)
    return np.sum(forward * (points[..., NOSE, :] - chest), axis=-1) / np.maximum(
        np.linalg.norm(left - right, axis=-1) * np.linalg.norm(up, axis=-1), 1e-9) ** 1.5


def _mirrored(pixels: np.ndarray, weights: np.ndarray, swap: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Swap left and right in the views where swap (N or 1, V) is True. pixels (N, V, 33, 2), weights (N, V, 33)."""
    return (np.where(swap[..., None, None], pixels[:, :, MIRROR], pixels),
            np.where(swap[..., None], weights[:, :, MIRROR], weights))


def _view_errors(pixels: np.ndarray, weights: np.ndarray, cameras: Sequence[Camera], joints: Sequence[int],
                 refine: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Triangulate `joints` of N bodies: points (N, J, 3), mean error (N, J), per-view errors (N, J, V)."""
    n, v = pixels.shape[:2]
    joints = list(joints)
    sub = pixels[:, :, joints].transpose(0, 2, 1, 3).reshape(n * len(joints), v, 2)
    w = weights[:, :, joints].transpose(0, 2, 1).reshape(n * len(joints), v)
    result = triangulate(sub, w, cameras, refine=refine)
    return (result.points.reshape(n, len(joints), 3), result.reprojection_error_px.reshape(n, len(joints)),
            result.view_errors_px.reshape(n, len(joints), v))


def triangulate_bodies(pixels: np.ndarray, weights: np.ndarray, cameras: Sequence[Camera], *,
                       max_view_error_px: float = 40.0, refine: bool = False) -> BodyTriangulation:
    """Make the views of N body-frames agree on left and right, drop views that disagree, triangulate
    (module docstring, step 1).

    pixels: (N, V, 33, 2) raw pixels, NaN where view v did not see landmark l of body-frame n.
    weights: (N, V, 33) in [0, 1] (e.g. MediaPipe's visibility above a threshold), 0 = unused.
    """
    pixels = np.asarray(pixels, dtype=np.float64)
    weights = np.where(np.isfinite(pixels).all(axis=-1), np.nan_to_num(np.asarray(weights, dtype=np.float64)), 0.0)
    n, v = pixels.shape[:2]
    if pixels.shape[2:] != (N_BODY_LANDMARKS, 2) or weights.shape != (n, v, N_BODY_LANDMARKS) or v != len(cameras):
        raise ValueError(f"pixels must be (N, V, 33, 2) and weights (N, V, 33) with V = {len(cameras)} cameras, got "
                         f"{pixels.shape} and {weights.shape}")
    present = (weights > 0).any(axis=2)
    patterns = np.array([(False,) + p for p in itertools.product((False, True), repeat=v - 1)])  # (C, V)
    cost = np.full((len(patterns), n), np.inf)
    for c, pattern in enumerate(patterns):
        px, w = _mirrored(pixels, weights, pattern[None])
        _, error, _ = _view_errors(px, w, cameras, SIDE_JOINTS)
        cost[c] = _nanmean_rows(error, np.inf)
    swapped = patterns[np.argmin(cost, axis=0)] & present  # ties keep the first pattern: fewer swaps
    # which way round: the majority of the views' own labels, a tie broken by the body's chirality
    n_swapped, n_present = swapped.sum(axis=1), present.sum(axis=1)
    invert = 2 * n_swapped > n_present
    tie = 2 * n_swapped == n_present
    if tie.any():
        px, w = _mirrored(pixels[tie], weights[tie], swapped[tie])
        points, _, _ = _view_errors(px, w, cameras, range(N_BODY_LANDMARKS))
        invert[tie] = body_chirality(points) < 0
    swapped = np.where(invert[:, None], ~swapped, swapped) & present
    px, w = _mirrored(pixels, weights, swapped)
    points, error, _ = _view_errors(px, w, cameras, range(N_BODY_LANDMARKS), refine)
    view_error = _median_view_error(points, px, w, cameras)
    inlier = present.copy()
    # a view that disagrees pulls the others off too: leave out, one at a time, the view whose absence lets the
    # rest agree best, while some view is beyond the gate and three views remain
    for _ in range(max(v - 2, 0)):
        todo = np.flatnonzero((inlier & (view_error > max_view_error_px)).any(axis=1) & (inlier.sum(axis=1) >= 3))
        if todo.size == 0:
            break
        trial = np.full((todo.size, v), np.inf)
        for k in range(v):
            keep = inlier[todo].copy()
            keep[:, k] = False
            w_k = np.where(keep[:, :, None], w[todo], 0.0)
            p_k, _, _ = _view_errors(px[todo], w_k, cameras, range(N_BODY_LANDMARKS))
            e_k = np.where(keep, _median_view_error(p_k, px[todo], w_k, cameras), np.nan)
            trial[:, k] = np.where(inlier[todo, k], _nanmean_rows(e_k, np.inf), np.inf)
        drop = np.argmin(trial, axis=1)
        inlier[todo, drop] = False
        w_in = np.where(inlier[todo, :, None], w[todo], 0.0)
        points[todo], error[todo], _ = _view_errors(px[todo], w_in, cameras, range(N_BODY_LANDMARKS), refine)
        view_error[todo] = _median_view_error(points[todo], px[todo], w[todo], cameras)
    inlier &= ~(view_error > max_view_error_px)
    few = inlier.sum(axis=1) < 2
    points[few], error[few] = np.nan, np.nan
    return BodyTriangulation(points, error, swapped, inlier & ~few[:, None], view_error)


def _nanmean_rows(x: np.ndarray, empty: float) -> np.ndarray:
    """(N, K) -> (N,) mean of the finite values of each row; `empty` where a row has none."""
    ok = np.isfinite(x)
    count = ok.sum(axis=1)
    return np.where(count > 0, np.where(ok, x, 0.0).sum(axis=1) / np.maximum(count, 1), empty)


def _median_view_error(points: np.ndarray, pixels: np.ndarray, weights: np.ndarray,
                       cameras: Sequence[Camera]) -> np.ndarray:
    """(N, V) median distance of each view's seen landmarks to the projection of the 3D bodies (N, 33, 3)."""
    out = np.full(pixels.shape[:2], np.nan)
    for k, camera in enumerate(cameras):
        d = np.linalg.norm(project(points, camera) - pixels[:, k], axis=-1)
        out[:, k] = nanmedian_last(np.where(weights[:, k] > 0, d, np.nan))
    return out


def match_tracklets(tracklets: Sequence[tuple[int, np.ndarray, np.ndarray, np.ndarray]], cameras: Sequence[Camera],
                    *, match_gate_px: float = 40.0, min_common_frames: int = 3) -> list[int]:
    """Persons from per-camera body tracklets (module docstring, step 2).

    tracklets: (view index, frames (F,) sorted int, pixels (F, 33, 2), weights (F, 33)) per tracklet.
    Returns the person (0, 1, ...; -1 for a tracklet matched to no other camera) of each tracklet; persons are
    numbered by the number of body-frames they hold, most first.
    """
    n = len(tracklets)
    cost = np.full((n, n), np.inf)
    for a, b in itertools.combinations(range(n), 2):
        va, fa, pa, wa = tracklets[a]
        vb, fb, pb, wb = tracklets[b]
        if va == vb:
            continue
        common, ia, ib = np.intersect1d(fa, fb, return_indices=True)
        if common.size < min_common_frames:
            continue
        pair = [cameras[va], cameras[vb]]
        px = np.stack([pa[ia], pb[ib]], axis=1)  # (C, 2, 33, 2)
        w = np.stack([wa[ia], wb[ib]], axis=1)
        errors = []
        for swap in (np.array([False, False]), np.array([False, True])):
            p, ww = _mirrored(px, w, swap[None])
            _, error, _ = _view_errors(p, ww, pair, TORSO)
            with np.errstate(all="ignore"):
                errors.append(np.nanmean(error, axis=1))
        per_frame = np.fmin(*errors)
        if np.isfinite(per_frame).sum() >= min_common_frames:
            cost[a, b] = cost[b, a] = float(nanmedian_last(per_frame))
    group = list(range(n))
    members = {k: [k] for k in range(n)}

    def compatible(ga: int, gb: int) -> bool:
        for a in members[ga]:
            for b in members[gb]:
                va, fa = tracklets[a][0], tracklets[a][1]
                vb, fb = tracklets[b][0], tracklets[b][1]
                if va == vb and np.intersect1d(fa, fb).size:
                    return False
                if np.isfinite(cost[a, b]) and cost[a, b] > match_gate_px:
                    return False
        return True

    order = np.dstack(np.unravel_index(np.argsort(cost, axis=None), cost.shape))[0]
    for a, b in order:
        if a >= b or not cost[a, b] <= match_gate_px:
            continue
        ga, gb = group[a], group[b]
        if ga == gb or not compatible(ga, gb):
            continue
        for k in members[gb]:
            group[k] = ga
        members[ga] += members.pop(gb)
    persons = [g for g in members if len({tracklets[k][0] for k in members[g]}) >= 2]
    size = {g: sum(len(tracklets[k][1]) for k in members[g]) for g in persons}
    ranked = sorted(persons, key=lambda g: (-size[g], min(members[g])))
    number = {g: i for i, g in enumerate(ranked)}
    log.info("bodies: %d tracklets -> %d persons seen by two or more cameras", n, len(ranked))
    return [number.get(group[k], -1) for k in range(n)]
