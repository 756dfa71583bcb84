"""Ground-truth metrics restricted to some hands over a window of frames (e.g. an event of a scenario and the
frames after it).

The session is matched once, as a whole (:func:`score_session`: the same matching as
:func:`hands3d.evaluation.metrics.evaluate`, the same pair frames and confusions as
:mod:`hands3d.evaluation.identity`); :func:`window_metrics` then keeps the ground-truth hand-frames of the given
hands inside the window. Over the whole session and every hand it gives evaluate's values. Restricted:
recall, recall_any_view, recall_detected (with an oracle), MPJPE per method, person and side accuracy and IDs
per hand over the window's ground-truth hand-frames of those hands (person accuracy with the label permutation
that is best over the whole session); an ID switch counts when either of its two matched hand-frames is one of
them; ghost rate over the reconstructed hand-frames of the window's frames (a ghost belongs to no hand);
split_pair_fraction over the window's pair frames of those hands; confusions that start in the window, with
their frames to recover however long after the window they end.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable, Sequence

import numpy as np
import pandas as pd

from hands3d.evaluation.identity import confusions, pair_frames, pairing_summary, view_assignments
from hands3d.evaluation.metrics import detected_by_oracle, inside_views, match_hands
from hands3d.geometry.camera import Camera
from hands3d.handframes import stack_points

__all__ = ["ScoredSession", "score_session", "window_metrics"]


@dataclass(frozen=True)
class ScoredSession:
    """One session matched against its ground truth.

    truth: (G) frame, person, side of the ground-truth hand-frames; visible, visible_any: (G,) bool, inside every /
    at least one image; rec: (R) frame, hand_id, person, side, method of the reconstructed hand-frames; matches:
    rec, gt (rows of rec and truth), frame, error (mm); person_flipped: the session's best person permutation
    swaps the labels; detected: (G,) bool, perfect association put a detection on it; pairs, episodes:
    :func:`pair_frames`, :func:`confusions` (these three None without an oracle).
    """

    truth: pd.DataFrame
    visible: np.ndarray
    visible_any: np.ndarray
    rec: pd.DataFrame
    matches: pd.DataFrame
    person_flipped: bool
    detected: np.ndarray | None
    pairs: pd.DataFrame | None
    episodes: pd.DataFrame | None


def score_session(hands3d: pd.DataFrame, ground_truth: pd.DataFrame, cameras: Sequence[Camera],
                  match_threshold: float = 100.0, oracle: pd.DataFrame | None = None,
                  tracks: pd.DataFrame | None = None) -> ScoredSession:
    """Match a session's reconstruction (hands3d table) to its ground truth; with the perfect association of its
    detections (`oracle`, :func:`associate_oracle`) and its `tracks`, also its pair frames and confusions."""
    rec = stack_points(hands3d, ["frame", "hand_id"])
    truth = stack_points(ground_truth, ["frame", "person", "side"])
    inside = inside_views(truth.points, cameras)
    matches = match_hands(rec, truth, match_threshold)
    meta = (hands3d.drop_duplicates(["frame", "hand_id"]).set_index(["frame", "hand_id"])[["person", "side", "method"]]
            .reindex(pd.MultiIndex.from_frame(rec.keys[["frame", "hand_id"]])).reset_index())
    truth_keys = truth.keys.reset_index(drop=True).astype({"person": int})
    flipped = False
    if len(matches):
        same = np.mean(meta["person"].to_numpy()[matches["rec"]].astype(int)
                       == truth_keys["person"].to_numpy()[matches["gt"]])
        flipped = bool(same < 0.5)
    pairs = episodes = detected = None
    if oracle is not None:
        detected = detected_by_oracle(oracle, truth_keys)
    if oracle is not None and tracks is not None:
        assignments = view_assignments(oracle, tracks)
        pairs = pair_frames(assignments)
        episodes = confusions(pairs, assignments)
    return ScoredSession(truth_keys, inside.all(axis=1), inside.any(axis=1), meta, matches, flipped, detected, pairs,
                         episodes)


def _hand_mask(frame: np.ndarray, person: np.ndarray, side: np.ndarray, hands: set[tuple[int, str]],
               first: int, last: int) -> np.ndarray:
    in_window = (frame >= first) & (frame <= last)
    of_hand = np.array([(int(p), str(s)) in hands for p, s in zip(person, side)], dtype=bool)
    return in_window & of_hand if len(frame) else np.zeros(0, dtype=bool)


def window_metrics(scored: ScoredSession, hands: Iterable[tuple[int, str]], first: int, last: int
                   ) -> dict[str, Any]:
    """The metrics (module docstring) over the ground-truth hand-frames of `hands` ((person, side) pairs) in frames
    first..last (inclusive)."""
    hands = {(int(p), str(s)) for p, s in hands}
    t, m, rec = scored.truth, scored.matches, scored.rec
    nan = float("nan")
    mask = _hand_mask(t["frame"].to_numpy(), t["person"].to_numpy(), t["side"].to_numpy(), hands, first, last)
    gt_rows = m["gt"].to_numpy().astype(int)
    rec_rows = m["rec"].to_numpy().astype(int)
    matched = np.zeros(len(t), dtype=bool)
    matched[gt_rows] = True
    visible, visible_any = scored.visible & mask, scored.visible_any & mask
    out: dict[str, Any] = {
        "ground_truth_hand_frames": int(mask.sum()),
        "recall": float((matched & visible).sum() / visible.sum()) if visible.any() else nan,
        "recall_any_view": float((matched & visible_any).sum() / visible_any.sum()) if visible_any.any() else nan,
    }
    if scored.detected is not None:
        detected = scored.detected & mask
        out["recall_detected"] = float((matched & detected).sum() / detected.sum()) if detected.any() else nan
    rec_frame = rec["frame"].to_numpy()
    in_frames = (rec_frame >= first) & (rec_frame <= last)
    rec_matched = np.zeros(len(rec), dtype=bool)
    rec_matched[rec_rows] = True
    out["ghost_rate"] = float((in_frames & ~rec_matched).sum() / in_frames.sum()) if in_frames.any() else nan

    keep = mask[gt_rows]
    method = rec["method"].to_numpy()[rec_rows]
    error = m["error"].to_numpy()
    for name in ("stereo", "mono"):
        sel = keep & (method == name)
        out[f"mpjpe_{name}_mm"] = float(error[sel].mean()) if sel.any() else nan
    rec_person = rec["person"].to_numpy()[rec_rows].astype(int)
    gt_person = t["person"].to_numpy()[gt_rows]
    person_ok = (rec_person == gt_person) != scored.person_flipped
    side_ok = rec["side"].to_numpy()[rec_rows] == t["side"].to_numpy()[gt_rows]
    out["person_accuracy"] = float(person_ok[keep].mean()) if keep.any() else nan
    out["side_accuracy"] = float(side_ok[keep].mean()) if keep.any() else nan
    gt_hand = t["person"].astype(str).to_numpy()[gt_rows] + "/" + t["side"].astype(str).to_numpy()[gt_rows]
    hand_id = rec["hand_id"].to_numpy()[rec_rows]
    out["ids_per_gt_hand"] = (float(pd.Series(hand_id[keep]).groupby(gt_hand[keep]).nunique().mean())
                              if keep.any() else nan)
    order = np.lexsort((m["frame"].to_numpy(), hand_id))
    same_track = hand_id[order][1:] == hand_id[order][:-1]
    switch = same_track & (gt_hand[order][1:] != gt_hand[order][:-1])
    out["id_switches"] = int((switch & (keep[order][1:] | keep[order][:-1])).sum())

    if scored.pairs is not None and scored.episodes is not None:
        p, e = scored.pairs, scored.episodes
        pairs = p[_hand_mask(p["frame"].to_numpy(), p["person"].to_numpy(), p["side"].to_numpy(), hands, first,
                             last)]
        episodes = e[_hand_mask(e["start"].to_numpy(), e["person"].to_numpy(), e["side"].to_numpy(), hands, first,
                                last)]
        out.update(pairing_summary(pairs, episodes))
    return out
