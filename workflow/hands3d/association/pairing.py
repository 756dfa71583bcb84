"""Cross-view pairing candidates: every same-frame pair of detections of two cameras, triangulated and scored."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
import pandas as pd

from hands3d.association.params import AssociationParams
from hands3d.association.tracks import nanmedian_last
from hands3d.association.views import ViewDetections
from hands3d.geometry.handedness import chirality
from hands3d.geometry.triangulation import triangulate
from hands3d.reconstruction.mediapipe_shape import mediapipe_directions
from hands3d.skeleton import N_LANDMARKS

PALM_MCPS = (5, 9, 13, 17)


def palm_lengths(points: np.ndarray) -> np.ndarray:
    """(..., 21, d) landmarks (mm or px) -> (...) the palm's length: the median distance from the wrist to the four
    finger MCPs (NaN-aware; NaN where none is known)."""
    return nanmedian_last(np.linalg.norm(points[..., PALM_MCPS, :] - points[..., :1, :], axis=-1))


@dataclass(frozen=True)
class StereoCandidates:
    """Every (camera-1 detection, camera-2 detection) pair of the same frame, triangulated.

    row_a, row_b: (P,) detection rows; frame: (P,); points: (P, 21, 3); cost: (P,) median landmark
    reprojection error px (inf if inadmissible), plus ``two_hands_penalty_px`` where two_hands; side_vote: (P,) in
    [-1, 1], the clipped :func:`hands3d.geometry.handedness.chirality` of the triangulated hand (> 0 right), times
    ``mixed_label_side_weight`` when the two views' MediaPipe labels disagree, plus ``agreeing_labels_side_weight``
    towards their side when they agree (clipped to [-1, 1] again); two_hands: (P,) bool, a pair whose
    landmarks reproject consistently (admissible or not) and whose two views look like two different hands
    (:func:`look_like_two_hands` with ``two_hands_world_agreement``). bounds: frame -> (start, stop) slice of the
    frame's pairs. fill_cost: (P,) the cost without the palm's plausible range (inf only where the pair's landmarks
    do not reproject consistently): the cost for :mod:`hands3d.association.fill_views`, which checks the pair
    against the hand's own 3D track instead.
    """

    row_a: np.ndarray
    row_b: np.ndarray
    frame: np.ndarray
    points: np.ndarray
    cost: np.ndarray
    side_vote: np.ndarray
    two_hands: np.ndarray
    bounds: dict[int, tuple[int, int]]
    fill_cost: np.ndarray


def labels_differ(view_a: ViewDetections, view_b: ViewDetections, row_a: np.ndarray, row_b: np.ndarray
                  ) -> np.ndarray:
    """(P,) bool per pair (detection row_a[p] of view_a, row_b[p] of view_b): their MediaPipe labels are opposite
    (an unknown label, 0, differs from nothing)."""
    return view_a.label[row_a] * view_b.label[row_b] < 0


def agreeing_label(view_a: ViewDetections, view_b: ViewDetections, row_a: np.ndarray, row_b: np.ndarray
                   ) -> np.ndarray:
    """(P,) per pair: +1 where both views' MediaPipe labels say "Right", -1 where both say "Left", 0 otherwise
    (labels differing or unknown)."""
    both = view_a.label[row_a] * view_b.label[row_b] > 0
    return np.where(both, view_a.label[row_a], 0).astype(np.float64)


def world_agreement(views: Sequence[ViewDetections], row_a: np.ndarray, row_b: np.ndarray) -> np.ndarray:
    """(P,) per pair (detection row_a[p] of view 0, row_b[p] of view 1), how well the two views' MediaPipe world
    landmarks agree on the hand's shape and orientation in the world: the median over the 20 bones of the dot
    product of the bone's direction from each view
    (:func:`hands3d.reconstruction.mediapipe_shape.mediapipe_directions`), 1 for the same directions; NaN without
    world landmarks. The two views of one hand agree (median 0.8 on rendered sessions); two different hands do
    not (median 0)."""
    if views[0].world is None or views[1].world is None or row_a.size == 0:
        return np.full(row_a.size, np.nan)
    a = mediapipe_directions(views[0].world[row_a], views[0].pixels[row_a], views[0].camera)
    b = mediapipe_directions(views[1].world[row_b], views[1].pixels[row_b], views[1].camera)
    return nanmedian_last(np.sum(a * b, axis=-1))


def look_like_two_hands(view_a: ViewDetections, view_b: ViewDetections, row_a: np.ndarray, row_b: np.ndarray,
                        max_agreement: float | None) -> np.ndarray:
    """(P,) bool per pair: its two views look like two different hands, both signs at once: their MediaPipe labels
    differ (:func:`labels_differ`) and their world landmarks agree less than `max_agreement`
    (:func:`world_agreement`). Either sign alone is common in true pairs (on development seeds 1-24, of the pairs
    under the pairing gate: labels differ in 17 % of true pairs and 87 % of pairs of two hands; world agreement
    below 0.2 in 6 % and 65 %; both in 2.3 % and 56 %). False without world landmarks or with `max_agreement` None.
    """
    out = np.zeros(row_a.size, dtype=bool)
    if max_agreement is None:
        return out
    mixed = np.flatnonzero(labels_differ(view_a, view_b, row_a, row_b))
    out[mixed] = world_agreement([view_a, view_b], row_a[mixed], row_b[mixed]) < max_agreement
    return out


def stereo_candidates(view_a: ViewDetections, view_b: ViewDetections, params: AssociationParams) -> StereoCandidates:
    """Triangulate all same-frame pairs of two views at once and score them (see module docstring)."""
    left = pd.DataFrame({"frame": view_a.frame, "row_a": np.arange(len(view_a))})
    right = pd.DataFrame({"frame": view_b.frame, "row_b": np.arange(len(view_b))})
    pairs = left.merge(right, on="frame").sort_values(["frame", "row_a", "row_b"], kind="stable")
    row_a = pairs["row_a"].to_numpy(dtype=np.int64)
    row_b = pairs["row_b"].to_numpy(dtype=np.int64)
    frame = pairs["frame"].to_numpy(dtype=np.int64)
    n = row_a.size
    if n == 0:
        return StereoCandidates(row_a, row_b, frame, np.zeros((0, N_LANDMARKS, 3)), np.zeros(0), np.zeros(0),
                                np.zeros(0, dtype=bool), {}, np.zeros(0))
    pixels = np.stack([view_a.pixels[row_a], view_b.pixels[row_b]], axis=2)  # (P, 21, 2, 2)
    result = triangulate(pixels.reshape(n * N_LANDMARKS, 2, 2), None, [view_a.camera, view_b.camera],
                         refine=False)
    points = result.points.reshape(n, N_LANDMARKS, 3)
    error = result.reprojection_error_px.reshape(n, N_LANDMARKS)
    with np.errstate(invalid="ignore"):
        n_good = np.sum(error <= params.landmark_gate_px, axis=1)
    palm = palm_lengths(points)
    median_error = nanmedian_last(np.where(np.isfinite(error), error, np.nan))
    consistent = (n_good >= params.min_landmarks) & np.isfinite(median_error)
    fill_cost = np.where(consistent, median_error, np.inf)
    # a pair whose views look like two hands costs more: on development seeds 1-24, with 5 px, hand-frames matching
    # no true hand 86 -> 57 and matching one 6331 -> 6357 (whole workflow)
    two_hands = np.zeros(n, dtype=bool)
    ok = np.flatnonzero(consistent)
    two_hands[ok] = look_like_two_hands(view_a, view_b, row_a[ok], row_b[ok], params.two_hands_world_agreement)
    fill_cost[two_hands] += params.two_hands_penalty_px
    cost = np.where((palm >= params.min_palm_mm) & (palm <= params.max_palm_mm), fill_cost, np.inf)  # admissible
    starts = np.flatnonzero(np.r_[True, frame[1:] != frame[:-1]])
    stops = np.r_[starts[1:], n]
    bounds = {int(frame[s]): (int(s), int(e)) for s, e in zip(starts, stops)}
    side_vote = np.nan_to_num(np.clip(chirality(points) / params.side_evidence_scale, -1.0, 1.0))
    # When the two views' MediaPipe labels disagree, one view may be a mirror-image fit (MediaPipe took a left
    # hand for a right one and placed thumb and pinky accordingly): that pair's geometry votes with less weight.
    # (On development seeds 1-24, the chirality of true pairs had the right sign in 98 % of pairs with agreeing
    # labels, 88 % with disagreeing ones: weak evidence, but a hand that one view mislabels most of the time
    # otherwise casts almost no vote.)
    side_vote[labels_differ(view_a, view_b, row_a, row_b)] *= params.mixed_label_side_weight
    # Two views labelling the hand alike are rarely both wrong, while a flat or stretched hand's chirality often is:
    # of the true pairs of seeds 4000-6029, agreeing labels were right in 98.4 %, the sign of chirality in 68 % where
    # |chirality| < 0.15 and 84 % where it is 0.15-0.3. Such a stretch once voted a whole part of a track to the
    # other side, and the side-change cut made it a hand of its own (seed6000, frames 56-90).
    agreeing = agreeing_label(view_a, view_b, row_a, row_b)
    side_vote = np.clip(side_vote + params.agreeing_labels_side_weight * agreeing, -1.0, 1.0)
    return StereoCandidates(row_a, row_b, frame, points, cost, side_vote, two_hands, bounds, fill_cost)


def median_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(K, 21, d) x (M, 21, d) -> (K, M) median over landmarks of the Euclidean distance (NaN-aware)."""
    if a.shape[0] == 0 or b.shape[0] == 0:
        return np.full((a.shape[0], b.shape[0]), np.inf)
    d = np.linalg.norm(a[:, None] - b[None], axis=-1)
    out = nanmedian_last(np.where(np.isfinite(d), d, np.nan))
    return np.where(np.isnan(out), np.inf, out)
