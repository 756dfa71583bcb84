"""Cross-view identity against ground truth: are the views of one true hand given one and the right hand_id?

Each detection is mapped to the ground-truth hand it shows by perfect association
(:func:`hands3d.evaluation.oracle.associate_oracle`, the `oracle` table below), and to the hand_id the
association gave it (tracks.parquet; a detection absent from it has none). A hand_id's *owner* is the
ground-truth hand that holds most of its detections over the session (ties: the first in (person, side)
order). Per ground-truth hand-frame detected in two or more views (a *pair frame*):

- *split*: at least one of its views has a hand_id and its views do not all have the same one (a view without a
  hand_id while another has one is a split);
- *wrong*: a view has a hand_id owned by another ground-truth hand (also when all views agree on it: a swap);
- *correct*: every view has the same hand_id, owned by this hand;
- none of these: no view has a hand_id (a miss, not a confusion).

A *confusion* starts at a pair frame that is split or wrong when the hand's previous pair frame was not (or it is
its first); it lasts until the hand's next correct pair frame, the *recovery*. frames_to_recover = recovery frame
- start frame (frames of the video, whatever happens in between); a confusion that never recovers counts until
the end of the hand's visibility: last frame the hand is detected in any view + 1 - start.
pair_frames_to_recover counts only the hand's pair frames from the start up to the recovery (up to the end when it
never recovers): the frames in which both views could have been paired. A hand seen by one camera only for 100
frames after a single split frame has frames_to_recover >= 101 but pair_frames_to_recover 1.

Metrics (README, "Ground-truth metrics"): split_pair_fraction = split pair frames / pair frames;
confused_pair_fraction = split or wrong pair frames / pair frames; confusions, unrecovered_confusions,
frames_to_recover_max (0 without confusions), frames_to_recover_median (NaN without) and
pair_frames_to_recover_max (0 without).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

__all__ = ["view_assignments", "pair_frames", "confusions", "identity_pairing_metrics", "pairing_summary",
           "track_identity_metrics"]

#: hand_id of a detection the association did not assign
UNASSIGNED = -1


def view_assignments(oracle: pd.DataFrame, tracks: pd.DataFrame) -> pd.DataFrame:
    """One row per detection perfect association put on a ground-truth hand.

    oracle: tracks table of :func:`associate_oracle` (frame, camera, detection, person, side: the true hand);
    tracks: the association's tracks table. Returns frame, camera, detection, person, side (the true hand),
    hand_id (the association's, UNASSIGNED for none), owner_person, owner_side (the owner of that hand_id, -1 and
    "" for none), sorted by frame, person, side, camera.
    """
    keys = ["frame", "camera", "detection"]
    truth = oracle[keys + ["person", "side"]].astype({"frame": int, "detection": int, "person": int})
    assigned = tracks[keys + ["hand_id"]].astype({"frame": int, "detection": int, "hand_id": int})
    if assigned.duplicated(keys).any():
        raise ValueError("tracks table: a detection (frame, camera, detection) appears twice")
    out = truth.merge(assigned, on=keys, how="left")
    out["hand_id"] = out["hand_id"].fillna(UNASSIGNED).astype(int)
    owned = out[out["hand_id"] != UNASSIGNED]
    counts = owned.groupby(["hand_id", "person", "side"]).size().rename("n").reset_index()
    counts = counts.sort_values(["hand_id", "n", "person", "side"], ascending=[True, False, True, True],
                                kind="stable")
    owners = counts.drop_duplicates("hand_id").set_index("hand_id")
    out["owner_person"] = out["hand_id"].map(owners["person"]).fillna(-1).astype(int)
    out["owner_side"] = out["hand_id"].map(owners["side"]).fillna("").astype(object)
    return out.sort_values(["frame", "person", "side", "camera"], kind="stable").reset_index(drop=True)


def pair_frames(assignments: pd.DataFrame) -> pd.DataFrame:
    """One row per ground-truth hand-frame detected in two or more views: frame, person, side, views (count),
    split, wrong, correct (bool; module docstring), confused (split or wrong). assignments: :func:`view_assignments`.
    """
    a = assignments
    own = (a["owner_person"] == a["person"]) & (a["owner_side"] == a["side"])
    frame = a.assign(has=a["hand_id"] != UNASSIGNED, wrong_view=(a["hand_id"] != UNASSIGNED) & ~own)
    g = frame.groupby(["frame", "person", "side"], sort=True)
    out = pd.DataFrame({
        "views": g.size(),
        "ids": g["hand_id"].nunique(),
        "any_id": g["has"].any(),
        "all_id": g["has"].all(),
        "wrong": g["wrong_view"].any(),
    }).reset_index()
    out = out[out["views"] >= 2].reset_index(drop=True)
    out["split"] = out["any_id"] & (out["ids"] > 1)
    out["correct"] = out["all_id"] & (out["ids"] == 1) & ~out["wrong"]
    out["confused"] = out["split"] | out["wrong"]
    return out[["frame", "person", "side", "views", "split", "wrong", "correct", "confused"]]


def confusions(pairs: pd.DataFrame, assignments: pd.DataFrame) -> pd.DataFrame:
    """One row per confusion (module docstring): person, side, start (frame), recovered (frame, -1 if never),
    frames_to_recover. pairs: :func:`pair_frames`; assignments: :func:`view_assignments` (for the last frame
    each hand is detected)."""
    last_seen = assignments.groupby(["person", "side"])["frame"].max()
    rows = []
    for (person, side), hand in pairs.sort_values("frame").groupby(["person", "side"], sort=True):
        frame = hand["frame"].to_numpy()
        confused, correct = hand["confused"].to_numpy(), hand["correct"].to_numpy()
        # between two correct pair frames, the first confused one starts a confusion; the next correct one ends it
        segment = np.cumsum(correct)
        confused_at = np.flatnonzero(confused)
        _, first = np.unique(segment[confused_at], return_index=True)
        starts = confused_at[first]
        correct_at = np.flatnonzero(correct)
        ends = np.searchsorted(correct_at, starts)  # the first correct pair frame after each start
        recovered = np.where(ends < correct_at.size, frame[correct_at[np.minimum(ends, correct_at.size - 1)]]
                             if correct_at.size else -1, -1)
        frames = np.where(recovered >= 0, recovered - frame[starts], int(last_seen[(person, side)]) + 1 - frame[starts])
        stop = np.where(recovered >= 0, np.searchsorted(frame, recovered), frame.size)
        pair_count = stop - starts  # the hand's pair frames from the start up to the recovery
        rows += [(int(person), str(side), int(f), int(r), int(n), int(k))
                 for f, r, n, k in zip(frame[starts], recovered, frames, pair_count)]
    return pd.DataFrame(rows, columns=["person", "side", "start", "recovered", "frames_to_recover",
                                       "pair_frames_to_recover"])


def pairing_summary(pairs: pd.DataFrame, episodes: pd.DataFrame) -> dict[str, Any]:
    """The metrics (module docstring) of the pair frames and confusions given (a session's, or a subset)."""
    n = len(pairs)
    recover = episodes["frames_to_recover"].to_numpy()
    return {
        "pair_frames": int(n),
        "split_pair_fraction": float(pairs["split"].mean()) if n else float("nan"),
        "confused_pair_fraction": float(pairs["confused"].mean()) if n else float("nan"),
        "confusions": int(len(episodes)),
        "unrecovered_confusions": int((episodes["recovered"] < 0).sum()),
        "frames_to_recover_max": int(recover.max()) if recover.size else 0,
        "frames_to_recover_median": float(np.median(recover)) if recover.size else float("nan"),
        "pair_frames_to_recover_max": int(episodes["pair_frames_to_recover"].max()) if recover.size else 0,
    }


def identity_pairing_metrics(oracle: pd.DataFrame, tracks: pd.DataFrame) -> dict[str, Any]:
    """split_pair_fraction, confusions and frames_to_recover of a session (module docstring).

    oracle: :func:`hands3d.evaluation.oracle.associate_oracle` of the session's detections; tracks: its
    tracks.parquet.
    """
    assignments = view_assignments(oracle, tracks)
    pairs = pair_frames(assignments)
    return pairing_summary(pairs, confusions(pairs, assignments))


def track_identity_metrics(oracle: pd.DataFrame, tracks: pd.DataFrame) -> dict[str, Any]:
    """Person and side of the tracks themselves, per detection, also where no 3D hand was made (a hand seen by
    one camera only has a track, a person and a side even without 3D).

    Over every detection perfect association puts on a ground-truth hand and the association gave a hand_id:
    track_person_accuracy (the persons' numbering may be swapped as a whole: the better of the two),
    track_side_accuracy; and the same over the detections of one-view tracks (hand_ids whose detections all lie
    in one camera), with the numbering of the whole session: one_view_person_accuracy, one_view_side_accuracy,
    one_view_detections. NaN where there is no such detection.
    """
    keys = ["frame", "camera", "detection"]
    truth = oracle[keys + ["person", "side"]].astype({"frame": int, "detection": int, "person": int})
    mine = tracks[keys + ["hand_id", "person", "side"]].astype({"frame": int, "detection": int, "hand_id": int,
                                                                 "person": int})
    m = truth.merge(mine, on=keys, suffixes=("_true", ""))
    nan = float("nan")
    if m.empty:
        return {"track_person_accuracy": nan, "track_side_accuracy": nan, "one_view_person_accuracy": nan,
                "one_view_side_accuracy": nan, "one_view_detections": 0}
    same = float((m["person"] == m["person_true"]).mean())
    person_ok = (m["person"] == m["person_true"]) if same >= 0.5 else (m["person"] == 1 - m["person_true"])
    side_ok = m["side"] == m["side_true"]
    cameras = mine.groupby("hand_id")["camera"].nunique()
    one = m["hand_id"].isin(cameras[cameras == 1].index).to_numpy()
    return {
        "track_person_accuracy": float(person_ok.mean()),
        "track_side_accuracy": float(side_ok.mean()),
        "one_view_person_accuracy": float(person_ok[one].mean()) if one.any() else nan,
        "one_view_side_accuracy": float(side_ok[one].mean()) if one.any() else nan,
        "one_view_detections": int(one.sum()),
    }

