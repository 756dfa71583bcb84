"""Tracks of the body-anchored detections: steps 3-5 of :mod:`hands3d.association.persons` (the association stage).

A detection anchored to a body belongs to that body's person and side; of a hand-frame seen by three or more views,
the view reprojecting worst is left out while it exceeds ``hand_gate_px``; detections no body leads to are dropped
or, with ``unanchored: strict``, kept only as strong geometric tracks of person -1. A session in which no body is
seen by two cameras is associated by :func:`hands3d.association.associate.associate` on every detection.
"""

from __future__ import annotations

import logging
import time
from typing import Mapping, Sequence

import numpy as np
import pandas as pd

from hands3d.association.associate import AssociationParams, associate, empty_tracks
from hands3d.association.persons import BodyIdentityParams, BodyPersons, body_persons
from hands3d.body_skeleton import N_BODY_LANDMARKS
from hands3d.geometry.camera import Camera
from hands3d.geometry.projection import project
from hands3d.geometry.triangulation import triangulate
from hands3d.nanstats import nanmedian_last
from hands3d.skeleton import N_LANDMARKS

log = logging.getLogger(__name__)

__all__ = ["associate_with_bodies"]

#: body joints a hand may touch: elbows, wrists and the pose's hand points
ARM_JOINTS = (13, 14, 15, 16, 17, 18, 19, 20, 21, 22)


def _body_hand_rows(landmarks: Mapping[str, pd.DataFrame], cameras: Sequence[Camera],
                    persons: BodyPersons) -> pd.DataFrame:
    """Step 3: one row per assigned body-anchored detection (frame, view, detection, hand_id, person, side)."""
    index = pd.Series(np.arange(len(persons.keys)), index=pd.MultiIndex.from_frame(persons.keys))
    out = []
    for v, camera in enumerate(cameras):
        table = landmarks.get(camera.name)
        if table is None or table.empty:
            continue
        det = table[table["body"] >= 0].drop_duplicates(["frame", "detection"])
        if det.empty:
            continue
        person = np.array([persons.person.get((v, int(b)), -1) for b in det["body"]])
        det, person = det[person >= 0], person[person >= 0]
        n = index.reindex(pd.MultiIndex.from_arrays([person, det["frame"].to_numpy()])).to_numpy()
        known = np.isfinite(n)
        n = np.where(known, n, 0).astype(int)
        seen_by = (persons.body[n] >= 0).sum(axis=1)
        # a body-frame this view saw alone keeps the view's labels; else the view must agree with the others
        usable = known & ((seen_by < 2) | persons.inlier[n, v])
        swapped = known & persons.swapped[n, v]
        side = det["body_side"].to_numpy()
        side = np.where(swapped, np.where(side == "Left", "Right", "Left"), side)
        out.append(pd.DataFrame({"frame": det["frame"].to_numpy(), "view": v, "detection": det["detection"].to_numpy(),
                                 "person": person, "side": side})[usable])
    if not out:
        return pd.DataFrame(columns=["frame", "view", "detection", "person", "side", "hand_id"])
    rows = pd.concat(out, ignore_index=True)
    rows["hand_id"] = 2 * rows["person"] + (rows["side"] == "Right").astype(int)
    # one detection per view and hand-frame (two slots on one person would give two): the first
    return rows.drop_duplicates(["frame", "hand_id", "view"]).reset_index(drop=True)


def _pixels_of(rows: pd.DataFrame, landmarks: Mapping[str, pd.DataFrame], cameras: Sequence[Camera],
               key: str) -> tuple[pd.DataFrame, np.ndarray, np.ndarray]:
    """Hand-frames (frame, `key`) of `rows` and their pixels (H, V, 21, 2); row_of (R,) hand-frame of each row."""
    hands = rows.drop_duplicates(["frame", key])[["frame", key]].sort_values(["frame", key]).reset_index(drop=True)
    index = pd.Series(np.arange(len(hands)), index=pd.MultiIndex.from_frame(hands))
    row_of = index.loc[pd.MultiIndex.from_frame(rows[["frame", key]])].to_numpy()
    pixels = np.full((len(hands), len(cameras), N_LANDMARKS, 2), np.nan)
    for v, camera in enumerate(cameras):
        sel = rows["view"].to_numpy() == v
        table = landmarks.get(camera.name)
        if not sel.any() or table is None:
            continue
        joined = table.merge(rows.loc[sel, ["frame", "detection"]].assign(hand=row_of[sel]), on=["frame", "detection"])
        pixels[joined["hand"].to_numpy(), v, joined["landmark"].to_numpy().astype(int)] = joined[["x", "y"]].to_numpy()
    return hands, pixels, row_of


def _consistent_views(rows: pd.DataFrame, landmarks: Mapping[str, pd.DataFrame], cameras: Sequence[Camera],
                      gate_px: float) -> pd.DataFrame:
    """Step 4: drop the worst view of hand-frames seen by three or more views while it reprojects beyond the gate."""
    if rows.empty:
        return rows
    hands, pixels, row_of = _pixels_of(rows, landmarks, cameras, "hand_id")
    seen = np.isfinite(pixels).all(axis=-1).any(axis=-1)  # (H, V)
    for _ in range(max(len(cameras) - 2, 0)):
        todo = np.flatnonzero(seen.sum(axis=1) >= 3)
        if todo.size == 0:
            break
        px = np.where(seen[todo, :, None, None], pixels[todo], np.nan)
        result = triangulate(px.transpose(0, 2, 1, 3).reshape(-1, len(cameras), 2), None, cameras, refine=False)
        points = result.points.reshape(todo.size, N_LANDMARKS, 3)
        error = np.stack([nanmedian_last(np.linalg.norm(project(points, c) - px[:, v], axis=-1))
                          for v, c in enumerate(cameras)], axis=1)  # (T, V)
        error = np.where(seen[todo], error, -np.inf)
        worst = np.argmax(error, axis=1)
        drop = error[np.arange(todo.size), worst] > gate_px
        if not drop.any():
            break
        seen[todo[drop], worst[drop]] = False
    keep = seen[row_of, rows["view"].to_numpy()]
    if (~keep).any():
        log.info("body hands: %d of %d detections left out, their view disagrees with the others", int((~keep).sum()),
                 len(rows))
    return rows[keep].reset_index(drop=True)


def _strict_rows(landmarks: Mapping[str, pd.DataFrame], cameras: Sequence[Camera], persons: BodyPersons,
                 association: AssociationParams, params: BodyIdentityParams, first_id: int) -> pd.DataFrame:
    """Step 5, ``strict``: the unanchored tracks with overwhelming evidence, as rows of the tracks table."""
    unanchored = {c.name: landmarks[c.name][landmarks[c.name]["body"] < 0] for c in cameras}
    tracks = associate(unanchored, cameras, association)
    if tracks.empty:
        return tracks
    view = {c.name: v for v, c in enumerate(cameras)}
    rows = tracks.assign(view=tracks["camera"].map(view))
    hands, pixels, _ = _pixels_of(rows, unanchored, cameras, "hand_id")
    result = triangulate(pixels.transpose(0, 2, 1, 3).reshape(-1, len(cameras), 2), None, cameras, refine=False)
    points = result.points.reshape(len(hands), N_LANDMARKS, 3)
    n_views = np.isfinite(pixels).all(axis=-1).any(axis=-1).sum(axis=1)
    stereo = np.isfinite(points).all(axis=-1).any(axis=-1) & (n_views >= 2)
    # clearance from every triangulated body's joints except its arms, in the same frame
    others = np.setdiff1d(np.arange(N_BODY_LANDMARKS), ARM_JOINTS)
    clearance = np.full(len(hands), np.inf)
    frame_of = persons.keys["frame"].to_numpy()
    for f in np.unique(hands["frame"]):
        near = persons.points[frame_of == f][:, others].reshape(-1, 3)
        near = near[np.isfinite(near).all(axis=1)]
        sel = np.flatnonzero(hands["frame"].to_numpy() == f)
        if near.size and sel.size:
            d = np.linalg.norm(points[sel][:, :, None] - near[None, None], axis=-1)
            clearance[sel] = np.nanmin(np.where(np.isfinite(d), d, np.inf).reshape(sel.size, -1), axis=1)
    kept = []
    for hand_id, group in hands.groupby("hand_id"):
        h = group.index.to_numpy()
        s = h[stereo[h]]
        if (s.size >= params.strict_min_frames and np.mean(n_views[s] >= params.strict_min_views) >= 0.5
                and clearance[h].min() > params.strict_clearance_mm):
            kept.append(hand_id)
    log.info("unanchored detections, strict: %d of %d geometric tracks kept", len(kept),
             tracks["hand_id"].nunique())
    out = tracks[tracks["hand_id"].isin(kept)].copy()
    number = {h: first_id + k for k, h in enumerate(sorted(kept))}
    out["hand_id"] = out["hand_id"].map(number).astype(np.int32)
    out["person"] = np.int8(-1)
    return out


def associate_with_bodies(landmarks: Mapping[str, pd.DataFrame], bodies: Mapping[str, pd.DataFrame],
                          cameras: Sequence[Camera], association: AssociationParams,
                          params: BodyIdentityParams) -> pd.DataFrame:
    """The tracks table (frame, camera, detection, hand_id, person, side) of a session (module docstring).

    landmarks, bodies: camera name -> landmarks / bodies table, for every camera in `cameras`.
    """
    started = time.perf_counter()
    cameras = list(cameras)
    persons = body_persons(bodies, cameras, params)
    if persons.n_persons == 0:
        log.info("no body seen by two cameras: geometric association of every detection")
        return associate(landmarks, cameras, association)
    rows = _consistent_views(_body_hand_rows(landmarks, cameras, persons), landmarks, cameras, params.hand_gate_px)
    names = np.array([c.name for c in cameras], dtype=object)
    tracks = pd.DataFrame({"frame": rows["frame"].to_numpy().astype(np.int32),
                           "camera": names[rows["view"].to_numpy().astype(int)],
                           "detection": rows["detection"].to_numpy().astype(np.int8),
                           "hand_id": rows["hand_id"].to_numpy().astype(np.int32),
                           "person": rows["person"].to_numpy().astype(np.int8),
                           "side": rows["side"].to_numpy().astype(object)}) if len(rows) else empty_tracks()
    unanchored = sum(int((landmarks[c.name]["body"] < 0).sum()) // N_LANDMARKS for c in cameras)
    if params.unanchored == "strict" and unanchored:
        extra = _strict_rows(landmarks, cameras, persons, association, params, 2 * persons.n_persons)
        tracks = pd.concat([tracks, extra[tracks.columns]], ignore_index=True)
    order = {c.name: v for v, c in enumerate(cameras)}
    tracks = tracks.sort_values(["frame", "camera", "detection"], key=lambda s: s.map(order) if s.name == "camera"
                                else s, kind="stable").reset_index(drop=True)
    log.info("association by bodies: %d persons, %d hands, %d rows; %d unanchored detections (%s) in %.2f s",
             persons.n_persons, tracks["hand_id"].nunique(), len(tracks), unanchored, params.unanchored,
             time.perf_counter() - started)
    return tracks
