"""Scoring reconstructed 3D hands against exact ground truth.

Per frame, reconstructed hands are matched to ground-truth hands by the Hungarian method on mean
joint distance, accepting a pair under `match_threshold` (world units, mm). From the matches:
MPJPE (overall and per reconstruction method: stereo, mono, interpolated), recall over
ground-truth hand-frames whose 21 joints project inside every image and over those inside at least
one image, ghost rate, and the identity metrics (ID switches, IDs per ground-truth hand, person and
side accuracy). Without ground truth: jitter (mean joint acceleration, mm/frame^2) and the
coefficient of variation of the bone lengths, per track.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np
import pandas as pd

from hands3d.association.tracks import assign
from hands3d.evaluation.oracle import associate_oracle
from hands3d.geometry.camera import Camera
from hands3d.geometry.projection import project
from hands3d.handframes import HandFrames, stack_points
from hands3d.settings import Settings
from hands3d.skeleton import bone_lengths


@dataclass(frozen=True)
class EvaluationParams(Settings, section="evaluation"):
    """Config section `evaluation`: ground-truth matching."""

    match_threshold: float = 100.0  # mm; a reconstructed and a true hand further apart are not a match

    def __post_init__(self) -> None:
        if not self.match_threshold > 0:
            raise ValueError(f"evaluation.match_threshold must be > 0, got {self.match_threshold}")


#: hands3d `method` values, each with its own MPJPE
METHODS = ("stereo", "mono", "interpolated")
#: tracks with fewer hand-frames are left out of the bone-length variation summary
MIN_TRACK_FRAMES = 10


def inside_views(points: np.ndarray, cameras: Sequence[Camera]) -> np.ndarray:
    """(H, 21, 3) world points -> (H, V) bool: all 21 joints project inside camera v's image."""
    complete = np.isfinite(points).all(axis=(1, 2))
    out = np.zeros((points.shape[0], len(cameras)), dtype=bool)
    for v, camera in enumerate(cameras):
        if camera.image_size is None:
            raise ValueError(f"camera {camera.name}: the calibration gives no image size, needed for recall")
        width, height = camera.image_size
        uv = project(points, camera)
        inside = (uv[..., 0] >= 0) & (uv[..., 0] < width) & (uv[..., 1] >= 0) & (uv[..., 1] < height)
        out[:, v] = complete & inside.all(axis=1)
    return out


def visible_in_all_views(points: np.ndarray, cameras: Sequence[Camera]) -> np.ndarray:
    """(H, 21, 3) world points -> (H,) bool: all 21 joints project inside every camera's image."""
    return inside_views(points, cameras).all(axis=1)


def visible_in_any_view(points: np.ndarray, cameras: Sequence[Camera]) -> np.ndarray:
    """(H, 21, 3) world points -> (H,) bool: all 21 joints project inside at least one camera's image."""
    return inside_views(points, cameras).any(axis=1)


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
        with np.errstate(invalid="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN pairs: no common landmark
            cost = np.nanmean(np.linalg.norm(diff, axis=-1), axis=-1) if diff.size else np.zeros((0, 0))
        # assign gates before its Hungarian (a pair beyond the threshold is impossible, not merely expensive: with
        # its cost in the sum, a ghost could take a hand's truth and leave the hand unmatched); the mask keeps the
        # threshold strict (assign keeps cost <= gate)
        cost = np.where(np.isfinite(cost) & (cost < threshold), cost, np.inf)
        for i, j in assign(cost, threshold):
            out.append((int(rec_rows[i]), int(gt_rows[j]), int(frame), float(cost[i, j])))
    return pd.DataFrame(out, columns=["rec", "gt", "frame", "error"])


def evaluate(hands3d: pd.DataFrame, ground_truth: pd.DataFrame, cameras: Sequence[Camera],
             match_threshold: float = 100.0,
             landmarks: Mapping[str, pd.DataFrame] | None = None,
             detected: np.ndarray | None = None) -> dict[str, Any]:
    """Ground-truth metrics of one session (README, "Ground-truth metrics").

    With the session's `landmarks` tables, also the recall over the ground-truth hand-frames that
    MediaPipe detected in at least one view (each detection matched to the ground-truth hand whose
    projection it matches, hands3d.evaluation.oracle.associate_oracle): what any reconstruction that
    invents no hand can reach. `detected` gives that mask ((G,) bool, :func:`detected_hand_frames`)
    when it is already known, e.g. for several reconstructions of one session.
    """
    rec = stack_points(hands3d, ["frame", "hand_id"])
    truth = stack_points(ground_truth, ["frame", "person", "side"])
    inside = inside_views(truth.points, cameras)
    visible, visible_any = inside.all(axis=1), inside.any(axis=1)
    matches = match_hands(rec, truth, match_threshold)
    rec_meta = hands3d.drop_duplicates(["frame", "hand_id"]).set_index(["frame", "hand_id"])[["person", "side"]]

    gt_hand = truth.keys["person"].astype(str) + "/" + truth.keys["side"].astype(str)
    n_rec = len(rec.keys)
    n_visible = int(visible.sum())
    matched_visible = int(visible[matches["gt"].to_numpy()].sum()) if len(matches) else 0
    matched_any = int(visible_any[matches["gt"].to_numpy()].sum()) if len(matches) else 0
    n_visible_any = int(visible_any.sum())
    metrics: dict[str, Any] = {
        "reconstructed_hand_frames": n_rec,
        "ground_truth_hand_frames_visible": n_visible,
        "matched_hand_frames": int(len(matches)),
        "mpjpe_mm": float(matches["error"].mean()) if len(matches) else float("nan"),
        "median_hand_error_mm": float(matches["error"].median()) if len(matches) else float("nan"),
        "recall": matched_visible / n_visible if n_visible else float("nan"),
        "ghost_rate": (n_rec - len(matches)) / n_rec if n_rec else float("nan"),
        "ground_truth_hand_frames_visible_any_view": n_visible_any,
        "recall_any_view": matched_any / n_visible_any if n_visible_any else float("nan"),
    }
    if detected is None and landmarks is not None:
        detected = detected_hand_frames(landmarks, cameras, ground_truth, truth.keys)
    if detected is not None:
        n_detected = int(detected.sum())
        matched_detected = int(detected[matches["gt"].to_numpy()].sum()) if len(matches) else 0
        metrics["ground_truth_hand_frames_detected"] = n_detected
        metrics["recall_detected"] = matched_detected / n_detected if n_detected else float("nan")
    metrics.update(method_errors(hands3d, rec.keys, matches))
    metrics.update(identity_metrics(matches, rec.keys, truth.keys, gt_hand, rec_meta))
    metrics["jitter_ground_truth_mm_per_frame2"] = jitter(ground_truth, ["person", "side"])["mean"]
    return metrics


def detected_hand_frames(landmarks: Mapping[str, pd.DataFrame], cameras: Sequence[Camera],
                         ground_truth: pd.DataFrame, truth_keys: pd.DataFrame) -> np.ndarray:
    """(G,) bool per ground-truth hand-frame (truth_keys: frame, person, side): MediaPipe detected it in a view."""
    return detected_by_oracle(associate_oracle(landmarks, cameras, ground_truth), truth_keys)


def detected_by_oracle(oracle: pd.DataFrame, truth_keys: pd.DataFrame) -> np.ndarray:
    """(G,) bool per ground-truth hand-frame (truth_keys: frame, person, side): perfect association
    (`oracle`, :func:`associate_oracle`) put a detection of some view on it."""
    found = set(zip(oracle["frame"].astype(int), oracle["person"].astype(int), oracle["side"].astype(str)))
    return np.array([(int(f), int(p), str(s)) in found
                     for f, p, s in truth_keys[["frame", "person", "side"]].itertuples(index=False)], dtype=bool)


def method_errors(hands3d: pd.DataFrame, rec_keys: pd.DataFrame, matches: pd.DataFrame) -> dict[str, Any]:
    """Per method (stereo, mono, interpolated): matched hand-frames, MPJPE and median hand error (mm)."""
    method = (hands3d.drop_duplicates(["frame", "hand_id"]).set_index(["frame", "hand_id"])["method"]
              .reindex(pd.MultiIndex.from_frame(rec_keys[["frame", "hand_id"]])).to_numpy())
    matched_method = method[matches["rec"].to_numpy()] if len(matches) else np.array([], dtype=object)
    out: dict[str, Any] = {}
    for name in METHODS:
        errors = matches["error"].to_numpy()[matched_method == name] if len(matches) else np.zeros(0)
        out[f"matched_hand_frames_{name}"] = int(errors.size)
        out[f"mpjpe_{name}_mm"] = float(errors.mean()) if errors.size else float("nan")
        out[f"median_hand_error_{name}_mm"] = float(np.median(errors)) if errors.size else float("nan")
    return out


def jitter(table: pd.DataFrame, by: Sequence[str] = ("hand_id",)) -> dict[str, Any]:
    """Mean joint acceleration |X_{t+1} - 2 X_t + X_{t-1}| (mm/frame^2) of each track.

    table: long table with frame, landmark, X, Y, Z and the track columns `by`. Counted at every
    frame t where the track has rows at t - 1, t and t + 1, over the landmarks present in all three.
    Returns {"mean": over every such (frame, landmark) of every track, "per_track": {track: mean}}
    (track keys joined with "/" when `by` has several columns).
    """
    by = list(by)
    if table.empty:
        return {"mean": float("nan"), "per_track": {}}
    stack = stack_points(table, by + ["frame"])
    keys = stack.keys
    track = keys[by].astype(str).agg("/".join, axis=1).to_numpy() if len(by) > 1 else keys[by[0]].to_numpy()
    frame = keys["frame"].to_numpy()
    order = np.lexsort((frame, track))
    track, frame, points = track[order], frame[order], stack.points[order]
    if len(frame) < 3:
        return {"mean": float("nan"), "per_track": {}}
    mid = np.flatnonzero((track[:-2] == track[1:-1]) & (track[1:-1] == track[2:])
                         & (frame[1:-1] == frame[:-2] + 1) & (frame[2:] == frame[1:-1] + 1)) + 1
    acc = np.linalg.norm(points[mid + 1] - 2.0 * points[mid] + points[mid - 1], axis=-1)  # (M, 21)
    ok = np.isfinite(acc)
    per_track = {}
    for name in np.unique(track[mid]):
        sel = track[mid] == name
        if ok[sel].any():
            per_track[_key(name)] = float(acc[sel][ok[sel]].mean())
    return {"mean": float(acc[ok].mean()) if ok.any() else float("nan"), "per_track": per_track}


def track_metrics(hands3d: pd.DataFrame, min_track_frames: int = MIN_TRACK_FRAMES) -> dict[str, Any]:
    """Metrics that need no ground truth: jitter and bone-length coefficient of variation, per track.

    bone_length_cv_max / _median summarise the tracks with at least `min_track_frames` hand-frames
    (the variation of a handful of frames says little); the per-track values list every track.
    """
    hands = stack_points(hands3d, ["frame", "hand_id"])
    ids = hands.keys["hand_id"].to_numpy()
    cv = length_variation(ids, hands.points) if len(hands.keys) else {}
    counts = pd.Series(ids).value_counts()
    long_cv = [value for track, value in cv.items() if counts.get(track, 0) >= min_track_frames]
    shake = jitter(hands3d)
    return {
        "jitter_mm_per_frame2": shake["mean"],
        "jitter_per_track_mm_per_frame2": shake["per_track"],
        "bone_length_cv_per_track": cv,
        "hand_frames_per_track": {int(k): int(v) for k, v in counts.items()},
        "bone_length_cv_max": max(long_cv) if long_cv else float("nan"),
        "bone_length_cv_median": float(np.median(long_cv)) if long_cv else float("nan"),
    }


def length_variation(hand_id: np.ndarray, points: np.ndarray) -> dict[int, float]:
    """Coefficient of variation of the bone lengths per track: per bone std / mean over the hand-frames
    where it exists, averaged over the 20 bones. hand_id: (H,), points: (H, 21, 3). Tracks with fewer
    than two hand-frames are left out."""
    hand_id = np.asarray(hand_id)
    lengths = bone_lengths(points)
    out: dict[int, float] = {}
    for track in np.unique(hand_id):
        sel = lengths[hand_id == track]
        counts = np.isfinite(sel).sum(axis=0)
        if (counts >= 2).sum() == 0:
            continue
        with np.errstate(all="ignore"):
            cv = np.nanstd(sel[:, counts >= 2], axis=0) / np.nanmean(sel[:, counts >= 2], axis=0)
        out[int(track)] = float(np.mean(cv))
    return out


def _key(value: Any) -> Any:
    return int(value) if isinstance(value, (int, np.integer)) else str(value)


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
    changes = pairs.groupby("hand_id", sort=False)["gt_hand"].apply(
        lambda s: int((s.to_numpy()[1:] != s.to_numpy()[:-1]).sum()))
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


#: window (frames) of the ideal smoother of :func:`ideal_smoothing_error`
IDEAL_SMOOTHING_FRAMES = 9


def ideal_smoothing_error(hands3d: pd.DataFrame, ground_truth: pd.DataFrame, match_threshold: float = 100.0,
                          window: int = IDEAL_SMOOTHING_FRAMES) -> float:
    """MPJPE of the stereo rows after an ideal smoother: one that knows the truth and removes every part of
    the error that varies within `window` frames (moving average of the error over each run of
    consecutive matched frames of a track), leaving the motion untouched. No smoother can remove more
    of the error without distorting the motion: a bound on what smoothing can gain."""
    from scipy.ndimage import uniform_filter1d

    rec = stack_points(hands3d, ["frame", "hand_id"])
    truth = stack_points(ground_truth, ["frame", "person", "side"])
    matches = match_hands(rec, truth, match_threshold)
    method = (hands3d.drop_duplicates(["frame", "hand_id"]).set_index(["frame", "hand_id"])["method"]
              .reindex(pd.MultiIndex.from_frame(rec.keys[["frame", "hand_id"]])).to_numpy())
    matches = matches[method[matches["rec"].to_numpy()] == "stereo"] if len(matches) else matches
    if matches.empty:
        return float("nan")
    error = rec.points[matches["rec"].to_numpy()] - truth.points[matches["gt"].to_numpy()]  # (M, 21, 3)
    track = rec.keys["hand_id"].to_numpy()[matches["rec"].to_numpy()]
    frame = matches["frame"].to_numpy()
    order = np.lexsort((frame, track))
    error, track, frame = error[order], track[order], frame[order]
    starts = np.flatnonzero(np.r_[True, (track[1:] != track[:-1]) | (frame[1:] != frame[:-1] + 1)])
    smoothed = np.concatenate([uniform_filter1d(part, size=window, axis=0, mode="nearest")
                               for part in np.split(error, starts[1:])])
    return float(np.nanmean(np.linalg.norm(smoothed, axis=-1)))


def mono_errors(hands3d: pd.DataFrame, ground_truth: pd.DataFrame) -> pd.DataFrame:
    """The error of every one-view hand-frame of `hands3d` against the ground-truth hand of its track's person
    and side in that frame (no matching, so a far-off hand counts with its whole error).

    Returns one row per mono hand-frame: frame, hand_id, frames_from_stereo (to the track's nearest stereo
    frame; inf for a track without one), error_mm (mean joint distance; NaN where the ground truth has no
    such hand in that frame).
    """
    hands = stack_points(hands3d, ["frame", "hand_id"])
    meta = hands3d.drop_duplicates(["frame", "hand_id"]).set_index(["frame", "hand_id"])
    keys = hands.keys.join(meta[["person", "side", "method"]], on=["frame", "hand_id"])
    truth = stack_points(ground_truth, ["frame", "person", "side"])
    row_of = pd.Series(np.arange(len(truth.keys)), index=pd.MultiIndex.from_frame(truth.keys))
    is_mono = (keys["method"] == "mono").to_numpy()
    mono = keys[is_mono]
    gt_row = row_of.reindex(pd.MultiIndex.from_frame(mono[["frame", "person", "side"]])).to_numpy()
    found = np.isfinite(gt_row)
    error = np.full(len(mono), np.nan)
    error[found] = np.linalg.norm(hands.points[is_mono][found] - truth.points[gt_row[found].astype(int)],
                                  axis=-1).mean(axis=1)
    from hands3d.reconstruction.mono import (
        predict_landmarks,  # the reconstruction's own distance to a track's stereo frames
    )

    is_stereo = (keys["method"] == "stereo").to_numpy()
    _, distance = predict_landmarks(mono["frame"].to_numpy(), mono["hand_id"].to_numpy(),
                                    keys["frame"].to_numpy()[is_stereo], keys["hand_id"].to_numpy()[is_stereo],
                                    hands.points[is_stereo])
    return pd.DataFrame({"frame": mono["frame"].to_numpy(), "hand_id": mono["hand_id"].to_numpy(),
                         "frames_from_stereo": distance, "error_mm": error})
