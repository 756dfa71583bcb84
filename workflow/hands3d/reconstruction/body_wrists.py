"""The bodies' wrists, for one-view hands: the depth of a hand one camera sees, from its body in the others.

A hand that one camera detects and the others do not is often still at a wrist the others see: the body pose
(:mod:`hands3d.detection.bodies`) places the wrist in a view whose hand detector found nothing there (the hand
turned away, half hidden, blurred). That wrist in the other views, with the hand's own wrist in its one view,
triangulates the hand's depth (:func:`wrist_from_bodies`), which the hand's size alone gives only to 5-10 % of
the distance (:mod:`hands3d.reconstruction.mono_size`); :func:`at_body_depth` combines the two.

The wrists come from the persons stage (the body_wrists table,
:func:`hands3d.association.persons.body_wrists`): its persons and sides are the association's, so a hand's
person and side name the same wrist here as in its track.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import pandas as pd

from hands3d.geometry.camera import Camera
from hands3d.geometry.triangulation import point_covariance, ray_sigma, triangulate


def wrist_pixels(keys: pd.DataFrame, wrists: pd.DataFrame | None, cameras: Sequence[Camera]) -> np.ndarray:
    """(H, V, 2) each hand-frame's body wrist (its person's, of its side) in every view, NaN where none.

    keys: frame, person, side (H rows); wrists: the body_wrists table (None: no bodies).
    """
    out = np.full((len(keys), len(cameras), 2), np.nan)
    if wrists is None or wrists.empty or not len(keys):
        return out
    names = {c.name: v for v, c in enumerate(cameras)}
    rows = keys[["frame", "person", "side"]].assign(row=np.arange(len(keys)))
    joined = rows.merge(wrists[wrists["camera"].isin(list(names))], on=["frame", "person", "side"])
    view = joined["camera"].map(names).to_numpy().astype(int)
    out[joined["row"].to_numpy(), view] = joined[["x", "y"]].to_numpy()
    return out


def wrist_from_bodies(hand_wrist: np.ndarray, body_wrist: np.ndarray, view: np.ndarray, cameras: Sequence[Camera],
                      sigma_px: float, gate_px: float | None) -> tuple[np.ndarray, np.ndarray]:
    """The wrists of one-view hands, triangulated with their bodies' wrists in the other views.

    hand_wrist: (M, 2) the hand's wrist (landmark 0) in its view; body_wrist: (M, V, 2) the body's wrist in every
    view (the hand's own view is not used); view: (M,) the hand's view. Returns the wrist (M, 3) world mm, NaN
    where no other view sees the wrist or the triangulation reprojects worse than `gate_px` (mean over its views),
    and its standard deviation along the hand's ray (M,) mm, from Gaussian noise of `sigma_px` in every view
    (the offset between a body's wrist and a hand's is part of that noise).
    """
    m = body_wrist.shape[0]
    pixels = np.array(body_wrist, dtype=np.float64, copy=True)
    pixels[np.arange(m), view] = hand_wrist
    weights = np.isfinite(pixels).all(axis=-1).astype(np.float64)
    weights[(weights.sum(axis=1) < 2)] = 0.0
    wrist = np.full((m, 3), np.nan)
    sigma = np.full(m, np.nan)
    if m == 0 or not weights.any():
        return wrist, sigma
    result = triangulate(pixels, weights, cameras, refine=True)
    ok = np.isfinite(result.points).all(axis=1)
    if gate_px is not None:
        ok &= result.reprojection_error_px <= gate_px
    cov = point_covariance(result.points, weights, cameras, sigma_px)
    centres = np.stack([c.center for c in cameras])[view]
    wrist[ok] = result.points[ok]
    sigma[ok] = ray_sigma(cov[ok], result.points[ok], centres[ok])
    return wrist, sigma


def at_body_depth(points: np.ndarray, depth_sigma: np.ndarray, wrist: np.ndarray, wrist_sigma: np.ndarray,
                  view: np.ndarray, cameras: Sequence[Camera]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One-view hands placed from their size, moved along their rays to the depth their body's wrist agrees with.

    points: (M, 21, 3) world mm, each hand placed from its size in its view `view` (M,), with depth_sigma (M,)
    mm; wrist, wrist_sigma: (M, 3), (M,) the wrist from its body (:func:`wrist_from_bodies`, NaN: none). The two
    depths of the wrist along its ray are combined by their inverse variances, and the hand is scaled about the
    camera centre to that depth: its image is unchanged, its size follows the depth (the size is what was
    uncertain). Returns points (M, 21, 3), depth_sigma (M,) (the combined one where moved) and moved (M,) bool;
    a hand with no body wrist is returned as it was.
    """
    centres = np.stack([c.center for c in cameras])[view] if len(view) else np.zeros((0, 3))
    ray = points[:, 0] - centres
    size_depth = np.linalg.norm(ray, axis=-1)
    with np.errstate(all="ignore"):
        body_depth = np.einsum("mi,mi->m", wrist - centres, ray / size_depth[:, None])
        moved = (np.isfinite(body_depth) & np.isfinite(size_depth) & (body_depth > 0) & (wrist_sigma > 0)
                 & np.isfinite(depth_sigma) & (depth_sigma > 0))
        w_size, w_body = 1.0 / depth_sigma ** 2, 1.0 / wrist_sigma ** 2
        depth = (w_size * size_depth + w_body * body_depth) / (w_size + w_body)
        scale = np.where(moved, depth / size_depth, 1.0)
        sigma = np.where(moved, 1.0 / np.sqrt(w_size + w_body), depth_sigma)
    scaled = np.where(moved[:, None, None], centres[:, None] + scale[:, None, None] * (points - centres[:, None]),
                      points)
    return scaled, sigma, moved
