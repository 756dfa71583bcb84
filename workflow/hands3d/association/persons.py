"""Hand identity from the bodies: person, side and hand_id of every body-anchored detection.

With bodies (:mod:`hands3d.detection.bodies`) in two or more cameras of a session:

1. persons: the body tracklets of all cameras are matched across views by their shoulders and hips
   (:func:`hands3d.association.body_identity.match_tracklets`); person 0 is the one seen in the most body-frames; a
   person must be of human size (step 2's 3D body: median shoulder width and torso length between
   ``min/max_shoulder_width_mm`` and ``min/max_torso_length_mm``, over at least ``min_person_frames``
   body-frames), else their
   tracklets belong to nobody (:func:`confirmed_bodies`: the bodies the palm detector's fallback trusts);
2. per person and frame, the views are made to agree on the body's left and right, and a view whose body
   disagrees with the others is left out of that body-frame
   (:func:`hands3d.association.body_identity.triangulate_bodies`);
3. a detection anchored to a body (``body`` >= 0 in the landmarks table) belongs to that body's person; its
   side is the side of the body's wrist it hangs on, as the views agree (the view's own label, swapped where
   that view's body was seen the other way round); MediaPipe's hand label and 3D chirality play no part. Its
   ``hand_id`` is ``2 * person + (0 Left, 1 Right)``: stable because the person is. A detection on a body
   that only one camera sees, or on a view left out in step 2, is not assigned;
4. of a hand-frame seen by three or more views, the view whose landmarks reproject worst (median over the
   landmarks, hand triangulated from all of its views) is left out while that error exceeds ``hand_gate_px``
   and three views remain;
5. detections no body leads to (``body`` -1): ``unanchored: drop`` assigns none of them (where bodies are
   found, a hand belongs to one); ``strict`` runs the geometric association (:mod:`hands3d.association.associate`) on
   them and keeps a track only on overwhelming evidence: at least ``strict_min_frames`` frames triangulated
   from two or more views, half of them from at least ``strict_min_views`` views, and in none of them a
   landmark within ``strict_clearance_mm`` of a joint of a triangulated body other than its arms (elbows,
   wrists, hand joints). Such a track gets person -1 (no body) and hand_ids after the bodies' hands.

A session in which no body is seen by two cameras (the rendered demo: no bodies at all) is associated as
before, by :func:`hands3d.association.associate.associate` on every detection.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np
import pandas as pd

from hands3d.association.associate import AssociationParams, associate, empty_tracks
from hands3d.association.body_identity import match_tracklets, triangulate_bodies
from hands3d.association.tracks import nanmedian_last
from hands3d.body_skeleton import HIPS, MIRROR, N_BODY_LANDMARKS, SHOULDERS, WRISTS
from hands3d.geometry.camera import Camera
from hands3d.geometry.projection import project
from hands3d.geometry.triangulation import triangulate
from hands3d.io.tables import conform, empty_table
from hands3d.settings import Settings
from hands3d.skeleton import N_LANDMARKS

log = logging.getLogger(__name__)

__all__ = ["BodyIdentityParams", "BodyPersons", "associate_with_bodies", "body_persons", "body_wrists",
           "confirmed_bodies", "persons_tables"]

SIDES = ("Left", "Right")
#: body joints a hand may touch: elbows, wrists and the pose's hand points
ARM_JOINTS = (13, 14, 15, 16, 17, 18, 19, 20, 21, 22)


@dataclass(frozen=True)
class BodyIdentityParams(Settings, section="body_identity"):
    """Config section ``body_identity`` (px of the raw images, mm of the calibration)."""

    min_visibility: float = 0.5  # body landmarks MediaPipe sees less are not used to match or triangulate bodies
    match_gate_px: float = 40.0  # two cameras' tracklets are one person when their torsos reproject within this
    min_common_frames: int = 3  # frames two tracklets must share to be compared
    max_view_error_px: float = 40.0  # a view whose body reprojects worse is left out of that body-frame
    hand_gate_px: float = 25.0  # a hand's view reprojecting worse is left out (while three views remain)
    unanchored: str = "drop"  # detections no body leads to, where bodies are found: drop or strict
    strict_min_frames: int = 10
    strict_min_views: int = 3
    strict_clearance_mm: float = 200.0
    # a person is a body of human size seen by two or more cameras in enough frames: median shoulder width and
    # shoulders-to-hips length (mm) within these ranges (the pose detector also finds "bodies" in clusters of
    # hands, e.g. on the rendered demo)
    min_person_frames: int = 5
    min_shoulder_width_mm: float = 200.0
    max_shoulder_width_mm: float = 650.0
    min_torso_length_mm: float = 300.0
    max_torso_length_mm: float = 900.0

    def __post_init__(self) -> None:
        if self.unanchored not in ("drop", "strict"):
            raise ValueError(f"body_identity.unanchored must be 'drop' or 'strict', not {self.unanchored!r}")



@dataclass(frozen=True)
class BodyPersons:
    """The session's persons from its bodies.

    person: (view index, body) -> person (-1: seen by one camera only).
    keys: DataFrame (person, frame), one row per body-frame (N rows); body: (N, V) the view's body tracklet
    (-1: not seen); swapped, inlier: (N, V) of :class:`hands3d.association.body_identity.BodyTriangulation`; points:
    (N, 33, 3) world.
    """

    person: dict[tuple[int, int], int]
    keys: pd.DataFrame
    body: np.ndarray
    swapped: np.ndarray
    inlier: np.ndarray
    points: np.ndarray

    @property
    def n_persons(self) -> int:
        return int(self.keys["person"].max()) + 1 if len(self.keys) else 0


def body_persons(bodies: Mapping[str, pd.DataFrame], cameras: Sequence[Camera],
                 params: BodyIdentityParams) -> BodyPersons:
    """Steps 1 and 2 of the module docstring. bodies: camera name -> bodies table."""
    tracklets, ids = [], []
    for v, camera in enumerate(cameras):
        table = bodies.get(camera.name)
        if table is None or table.empty:
            continue
        table = table.sort_values(["body", "frame", "landmark"], kind="stable")
        for body, group in table.groupby("body", sort=True):
            frames = group["frame"].to_numpy()[::N_BODY_LANDMARKS].astype(int)
            pixels = group[["x", "y"]].to_numpy().reshape(-1, N_BODY_LANDMARKS, 2)
            weights = (group["visibility"].to_numpy().reshape(-1, N_BODY_LANDMARKS) >= params.min_visibility)
            tracklets.append((v, frames, pixels, weights.astype(float)))
            ids.append((v, int(body)))
    persons = match_tracklets(tracklets, cameras, match_gate_px=params.match_gate_px,
                              min_common_frames=params.min_common_frames) if tracklets else []
    person = dict(zip(ids, persons))
    rows = [(p, f, v, k) for (v, frames, _, _), p, k in zip(tracklets, persons, range(len(tracklets)))
            if p >= 0 for f in frames]
    n_views = len(cameras)
    if not rows:
        empty = np.zeros((0, n_views), dtype=bool)
        return BodyPersons(person, pd.DataFrame({"person": [], "frame": []}, dtype=int), np.zeros((0, n_views), int),
                           empty, empty, np.zeros((0, N_BODY_LANDMARKS, 3)))
    table = pd.DataFrame(rows, columns=["person", "frame", "view", "tracklet"])
    keys = table.drop_duplicates(["person", "frame"]).sort_values(["person", "frame"])[["person", "frame"]]
    keys = keys.reset_index(drop=True)
    index = pd.Series(np.arange(len(keys)), index=pd.MultiIndex.from_frame(keys))
    n = index.loc[pd.MultiIndex.from_frame(table[["person", "frame"]])].to_numpy()
    pixels = np.full((len(keys), n_views, N_BODY_LANDMARKS, 2), np.nan)
    weights = np.zeros((len(keys), n_views, N_BODY_LANDMARKS))
    body = np.full((len(keys), n_views), -1)
    for k, (v, frames, px, w) in enumerate(tracklets):
        sel = (table["tracklet"] == k).to_numpy()
        if not sel.any():
            continue
        position = np.searchsorted(frames, table["frame"].to_numpy()[sel])
        pixels[n[sel], v] = px[position]
        weights[n[sel], v] = w[position]
        body[n[sel], v] = ids[k][1]
    result = triangulate_bodies(pixels, weights, cameras, max_view_error_px=params.max_view_error_px, refine=True)
    keys, body, result, person = _plausible_persons(keys, body, result, person, params)
    if not len(keys):
        empty = np.zeros((0, n_views), dtype=bool)
        return BodyPersons(person, keys, np.zeros((0, n_views), int), empty, empty, np.zeros((0, N_BODY_LANDMARKS, 3)))
    log.info("bodies: %d persons, %d body-frames; views swapped left/right in %s body-frames, left out in %s",
             int(keys["person"].max()) + 1, len(keys),
             dict(zip([c.name for c in cameras], result.swapped.sum(axis=0).tolist())),
             dict(zip([c.name for c in cameras], ((body >= 0) & ~result.inlier).sum(axis=0).tolist())))
    return BodyPersons(person, keys, body, result.swapped, result.inlier, result.points)


def _plausible_persons(keys: pd.DataFrame, body: np.ndarray, result: Any, person: dict[tuple[int, int], int],
                       params: BodyIdentityParams) -> tuple[pd.DataFrame, np.ndarray, Any, dict[tuple[int, int], int]]:
    """Keep the persons of human size (``min_person_frames``, ``min/max_shoulder_width_mm``,
    ``min/max_torso_length_mm``),
    renumbered in order; the tracklets of the others get person -1."""
    points = result.points
    shoulders = np.linalg.norm(points[:, SHOULDERS[0]] - points[:, SHOULDERS[1]], axis=-1)
    torso = np.linalg.norm(0.5 * (points[:, SHOULDERS[0]] + points[:, SHOULDERS[1]])
                           - 0.5 * (points[:, HIPS[0]] + points[:, HIPS[1]]), axis=-1)
    ids = keys["person"].to_numpy()
    kept = []
    for p in np.unique(ids):
        sel = (ids == p) & np.isfinite(shoulders) & np.isfinite(torso)
        width, length = (float(np.median(shoulders[sel])), float(np.median(torso[sel]))) if sel.any() else (0, 0)
        ok = (sel.sum() >= params.min_person_frames
              and params.min_shoulder_width_mm <= width <= params.max_shoulder_width_mm
              and params.min_torso_length_mm <= length <= params.max_torso_length_mm)
        log.info("bodies: person candidate %d: %d triangulated body-frames, shoulders %.0f mm, torso %.0f mm: %s",
                 p, int(sel.sum()), width, length, "a person" if ok else "not a person")
        if ok:
            kept.append(p)
    number = {p: k for k, p in enumerate(kept)}
    rows = np.isin(ids, kept)
    keys = keys[rows].assign(person=lambda t: t["person"].map(number)).reset_index(drop=True)
    person = {key: number.get(p, -1) for key, p in person.items()}
    result = type(result)(*(getattr(result, f)[rows] for f in ("points", "error_px", "swapped", "inlier",
                                                                 "view_error_px")))
    return keys, body[rows], result, person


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


def confirmed_bodies(persons: BodyPersons, cameras: Sequence[Camera]) -> pd.DataFrame:
    """The persons table: camera, body, person of every body tracklet (person -1: not a confirmed person)."""
    rows = [(cameras[v].name, body, p) for (v, body), p in sorted(persons.person.items())]
    return pd.DataFrame(rows, columns=["camera", "body", "person"]).astype(
        {"camera": object, "body": "int16", "person": "int8"})


def persons_tables(bodies: Mapping[str, pd.DataFrame], cameras: Sequence[Camera],
                   params: BodyIdentityParams) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The persons table (:func:`confirmed_bodies`) and the body_wrists table (:func:`body_wrists`) of a session,
    from one :func:`body_persons`.

    bodies: camera name -> bodies table, for every camera in `cameras`.
    """
    persons = body_persons(bodies, cameras, params)
    return confirmed_bodies(persons, cameras), body_wrists(persons, bodies, cameras, params)


def body_wrists(persons: BodyPersons, bodies: Mapping[str, pd.DataFrame], cameras: Sequence[Camera],
                params: BodyIdentityParams) -> pd.DataFrame:
    """The body_wrists table: every person's wrists in every view that sees the body (frame, person, side,
    camera, x, y raw px), for the depth of hands that one camera sees (:mod:`hands3d.reconstruction.body_wrists`).

    The side is the person's, as the views agree (a view that saw the body the other way round has its wrist
    labels swapped, as its hands' sides are, step 3 of the module docstring); a view left out of the body-frame
    (it disagrees with the others) or a wrist seen with visibility below ``min_visibility`` is not listed.
    Empty where the session has no person.
    """
    out = []
    frames = persons.keys["frame"].to_numpy()
    person = persons.keys["person"].to_numpy()
    for v, camera in enumerate(cameras):
        table = bodies.get(camera.name)
        seen = np.flatnonzero((persons.body[:, v] >= 0) & persons.inlier[:, v])
        if table is None or table.empty or seen.size == 0:
            continue
        wrists = table[table["landmark"].isin(list(WRISTS.values()))
                       & (table["visibility"] >= params.min_visibility)]
        for side, landmark in WRISTS.items():
            # the view's own label of this side's wrist: the mirror one where the view saw the body swapped
            want = pd.DataFrame({"frame": frames[seen], "body": persons.body[seen, v],
                                 "landmark": np.where(persons.swapped[seen, v], MIRROR[landmark], landmark),
                                 "person": person[seen]})
            found = want.merge(wrists[["frame", "body", "landmark", "x", "y"]], on=["frame", "body", "landmark"])
            out.append(found.assign(side=side, camera=camera.name))
    columns = ["frame", "person", "side", "camera", "x", "y"]
    if not out:
        return empty_table("body_wrists")
    table = pd.concat(out, ignore_index=True)[columns].sort_values(columns[:4], kind="stable")
    return conform(table, "body_wrists")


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
