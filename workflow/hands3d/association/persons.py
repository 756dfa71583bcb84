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

Steps 1-2 are this module's (the identify_persons stage); steps 3-5, and the geometric association of a session
in which no body is seen by two cameras (the rendered demo: no bodies at all), are
:mod:`hands3d.association.body_tracks`' (the association stage). This module does not import the geometric
association, so that a change to it reruns the association onwards, not the persons and the hand detection that
depends on them.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np
import pandas as pd

from hands3d.association.body_identity import match_tracklets, triangulate_bodies
from hands3d.body_skeleton import HIPS, MIRROR, N_BODY_LANDMARKS, SHOULDERS, WRISTS
from hands3d.geometry.camera import Camera
from hands3d.io.tables import conform, empty_table
from hands3d.settings import Settings

log = logging.getLogger(__name__)

__all__ = ["BodyIdentityParams", "BodyPersons", "body_persons", "body_wrists", "confirmed_bodies", "persons_tables"]

SIDES = ("Left", "Right")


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
