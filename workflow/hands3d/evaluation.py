"""Scoring reconstructed 3D hands against exact ground truth.

Per frame, reconstructed hands are matched to ground-truth hands by the Hungarian method on mean
joint distance, accepting a pair under `match_threshold` (world units, mm). From the matches:
MPJPE, recall over ground-truth hand-frames whose 21 joints project inside every image, ghost rate,
and the identity metrics (ID switches, IDs per ground-truth hand, person and side accuracy).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
import pandas as pd
from scipy.optimize import linear_sum_assignment

from hands3d.camera import Camera
from hands3d.projection import project

N_LANDMARKS = 21


@dataclass(frozen=True)
class HandFrames:
    """Hands stacked per (frame, hand): keys (H rows) and points (H, 21, 3), NaN where missing."""

    keys: pd.DataFrame
    points: np.ndarray


def stack_hands(table: pd.DataFrame, by: Sequence[str]) -> HandFrames:
    """Group a long table (one row per landmark, columns X, Y, Z) into hand-frames keyed by `by`."""
    keys = table[list(by)].drop_duplicates().sort_values(list(by), kind="stable").reset_index(drop=True)
    points = np.full((len(keys), N_LANDMARKS, 3), np.nan)
    if len(keys):
        row = pd.Series(np.arange(len(keys)), index=pd.MultiIndex.from_frame(keys))
        rows = row.loc[pd.MultiIndex.from_frame(table[list(by)])].to_numpy()
        points[rows, table["landmark"].to_numpy().astype(int)] = table[["X", "Y", "Z"]].to_numpy()
    return HandFrames(keys, points)


def visible_in_all_views(points: np.ndarray, cameras: Sequence[Camera]) -> np.ndarray:
    """(H, 21, 3) world points -> (H,) bool: all 21 joints project inside every camera's image."""
    ok = np.isfinite(points).all(axis=(1, 2))
    for camera in cameras:
        if camera.image_size is None:
            raise ValueError(f"camera {camera.name}: the calibration gives no image size, needed for recall")
        width, height = camera.image_size
        uv = project(points, camera)
        inside = (uv[..., 0] >= 0) & (uv[..., 0] < width) & (uv[..., 1] >= 0) & (uv[..., 1] < height)
        ok &= inside.all(axis=1)
    return ok


def match_hands(reconstructed: HandFrames, truth: HandFrames, threshold: float) -> pd.DataFrame:
    """Per-frame Hungarian matching on mean joint distance.

    Returns one row per accepted pair: rec (row in reconstructed), gt (row in truth), frame, error
    (mean joint distance over landmarks present in both).
    """
    rec_frames = reconstructed.keys["frame"].to_numpy()
    gt_frames = truth.keys["frame"].to_numpy()
    rec_order, gt_order = np.argsort(rec_frames, kind="stable"), np.argsort(gt_frames, kind="stable")
    rec_bounds = _group_bounds(rec_frames[rec_order])
    gt_bounds = _group_bounds(gt_frames[gt_order])
    out: list[tuple[int, int, int, float]] = []
    for frame, (r0, r1) in rec_bounds.items():
        if frame not in gt_bounds:
            continue
        g0, g1 = gt_bounds[frame]
        rec_rows, gt_rows = rec_order[r0:r1], gt_order[g0:g1]
        diff = reconstructed.points[rec_rows][:, None] - truth.points[gt_rows][None]  # (R, G, 21, 3)
        with np.errstate(invalid="ignore"):
            cost = np.nanmean(np.linalg.norm(diff, axis=-1), axis=-1) if diff.size else np.zeros((0, 0))
        cost = np.where(np.isfinite(cost), cost, np.inf)
        finite = np.where(np.isfinite(cost), cost, 1e12)
        for i, j in zip(*linear_sum_assignment(finite)):
            if cost[i, j] < threshold:
                out.append((int(rec_rows[i]), int(gt_rows[j]), int(frame), float(cost[i, j])))
    return pd.DataFrame(out, columns=["rec", "gt", "frame", "error"])


def evaluate(hands3d: pd.DataFrame, ground_truth: pd.DataFrame, cameras: Sequence[Camera],
             match_threshold: float = 100.0) -> dict[str, Any]:
    """Ground-truth metrics of one session (README, "Ground-truth metrics")."""
    rec = stack_hands(hands3d, ["frame", "hand_id"])
    truth = stack_hands(ground_truth, ["frame", "person", "side"])
    visible = visible_in_all_views(truth.points, cameras)
    matches = match_hands(rec, truth, match_threshold)
    rec_meta = hands3d.drop_duplicates(["frame", "hand_id"]).set_index(["frame", "hand_id"])[["person", "side"]]

    gt_hand = truth.keys["person"].astype(str) + "/" + truth.keys["side"].astype(str)
    n_rec = len(rec.keys)
    n_visible = int(visible.sum())
    matched_visible = int(visible[matches["gt"].to_numpy()].sum()) if len(matches) else 0
    metrics: dict[str, Any] = {
        "reconstructed_hand_frames": n_rec,
        "ground_truth_hand_frames_visible": n_visible,
        "matched_hand_frames": int(len(matches)),
        "mpjpe_mm": float(matches["error"].mean()) if len(matches) else float("nan"),
        "median_hand_error_mm": float(matches["error"].median()) if len(matches) else float("nan"),
        "recall": matched_visible / n_visible if n_visible else float("nan"),
        "ghost_rate": (n_rec - len(matches)) / n_rec if n_rec else float("nan"),
    }
    metrics.update(identity_metrics(matches, rec.keys, truth.keys, gt_hand, rec_meta))
    return metrics


def identity_metrics(matches: pd.DataFrame, rec_keys: pd.DataFrame, gt_keys: pd.DataFrame, gt_hand: pd.Series,
                     rec_meta: pd.DataFrame) -> dict[str, Any]:
    """ID switches, IDs per ground-truth hand, person accuracy (best label permutation), side accuracy."""
    if matches.empty:
        nan = float("nan")
        return {"id_switches": 0, "ids_per_gt_hand": nan, "person_accuracy": nan, "side_accuracy": nan}
    pairs = pd.DataFrame({
        "frame": matches["frame"].to_numpy(),
        "hand_id": rec_keys["hand_id"].to_numpy()[matches["rec"].to_numpy()],
        "gt_hand": gt_hand.to_numpy()[matches["gt"].to_numpy()],
        "gt_person": gt_keys["person"].to_numpy()[matches["gt"].to_numpy()].astype(int),
        "gt_side": gt_keys["side"].to_numpy()[matches["gt"].to_numpy()],
    }).sort_values(["hand_id", "frame"], kind="stable")
    meta = rec_meta.loc[pd.MultiIndex.from_frame(pairs[["frame", "hand_id"]])]
    person = meta["person"].to_numpy().astype(int)
    side = meta["side"].to_numpy()
    changes = pairs.groupby("hand_id", sort=False)["gt_hand"].apply(lambda s: int((s.to_numpy()[1:] != s.to_numpy()[:-1]).sum()))
    same = float(np.mean(person == pairs["gt_person"].to_numpy()))
    return {
        "id_switches": int(changes.sum()),
        "ids_per_gt_hand": float(pairs.groupby("gt_hand")["hand_id"].nunique().mean()),
        "person_accuracy": max(same, 1.0 - same),
        "side_accuracy": float(np.mean(side == pairs["gt_side"].to_numpy())),
    }


def _group_bounds(sorted_values: np.ndarray) -> dict[int, tuple[int, int]]:
    if sorted_values.size == 0:
        return {}
    starts = np.flatnonzero(np.r_[True, sorted_values[1:] != sorted_values[:-1]])
    ends = np.r_[starts[1:], sorted_values.size]
    return {int(sorted_values[s]): (int(s), int(e)) for s, e in zip(starts, ends)}
