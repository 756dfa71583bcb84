"""Hand tracks in 3D over time: constant-velocity (alpha-beta) motion model, stereo and one-view updates,
and the offline passes on whole tracks: merging overlapping tracks of one hand, stitching tracklets
across gaps.

The per-frame association that feeds these tracks is in :mod:`hands3d.association.associate`; this module holds
the state of one track and the offline passes that work on whole tracks.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment

from hands3d.association.views import ViewDetections
from hands3d.geometry.camera import Camera
from hands3d.geometry.projection import project
from hands3d.nanstats import nanmedian_last
from hands3d.reconstruction.mono import predict_landmarks

log = logging.getLogger(__name__)

__all__ = ["Track", "assign", "stitch_tracks", "merge_overlapping", "nanmedian_last", "hand_frames", "nearest_index",
           "triangulated_frames", "release_unverified", "release_contradicting_labels", "palms_from_hand"]

_BIG = 1e9


def assign(cost: np.ndarray, gate: np.ndarray | float) -> list[tuple[int, int]]:
    """Globally optimal one-to-one assignment (Hungarian), keeping pairs with cost <= gate.

    cost: (R, C), NaN or inf = impossible; gate: scalar or broadcastable to (R, C).
    Returns (row, column) pairs.
    """
    cost = np.asarray(cost, dtype=np.float64)
    if cost.size == 0:
        return []
    allowed = np.isfinite(cost) & (cost <= gate)
    if not allowed.any():
        return []
    finite = np.where(allowed, cost, _BIG)
    rows, cols = linear_sum_assignment(finite)
    return [(int(r), int(c)) for r, c in zip(rows, cols) if allowed[r, c]]


def _centroid(joints: np.ndarray) -> np.ndarray:
    """(21, 3) -> (3,) mean of the finite joints (NaN if none)."""
    ok = np.isfinite(joints).all(axis=-1)
    if not ok.any():
        return np.full(3, np.nan)
    return joints[ok].mean(axis=0)


@dataclass
class Track:
    """One hand track.

    joints: (21, 3) filtered 3D joints (mm) at ``last_frame``; velocity: (3,) mm/frame of the centroid.
    observations: (frame, view index, detection row) of every detection assigned to the track.
    stereo_frames / stereo_joints: the frames where two or more views were triangulated and their (21, 3) joints.
    ray / ray_uncertainty_mm: after one-view updates, the unit viewing ray of the last view and how far (mm)
    the hand may have moved along it unobserved (0 after a stereo update).
    """

    index: int
    joints: np.ndarray
    velocity: np.ndarray
    first_frame: int
    last_frame: int
    observations: list[tuple[int, int, int]] = field(default_factory=list)
    stereo_frames: list[int] = field(default_factory=list)
    stereo_joints: list[np.ndarray] = field(default_factory=list)
    ray: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    ray_uncertainty_mm: float = 0.0
    ray_view: int = -1  # the view whose ray it is (-1: none)
    side_votes: float = 0.0  # running sum of per-frame left/right votes (> 0 right)
    stereo_votes: list[float] = field(default_factory=list)  # the vote of each triangulated frame

    @property
    def n_stereo(self) -> int:
        return len(self.stereo_frames)

    def gap(self, frame: int) -> int:
        return abs(frame - self.last_frame)

    def predict(self, frame: int, velocity_decay: float) -> np.ndarray:
        """(21, 3) joints predicted at `frame`: constant velocity whose persistence decays per missed frame."""
        dt = frame - self.last_frame
        n = abs(dt)
        if n == 0:
            return self.joints.copy()
        steps = n if velocity_decay >= 1.0 else (1.0 - velocity_decay**n) / (1.0 - velocity_decay)
        return self.joints + np.sign(dt) * steps * self.velocity

    def _filter(self, frame: int, measured: np.ndarray, alpha: float, beta: float, decay: float
                ) -> tuple[np.ndarray, np.ndarray]:
        """Alpha-beta update of the velocity; returns (predicted joints (21, 3), new centroid (3,))."""
        predicted = self.predict(frame, decay)
        c_pred = _centroid(predicted)
        residual = np.nan_to_num(measured - c_pred)
        dt = max(1, abs(frame - self.last_frame))
        direction = 1.0 if frame >= self.last_frame else -1.0
        self.velocity = self.velocity * (decay ** (dt - 1)) + direction * (beta / dt) * residual
        return predicted, c_pred + alpha * residual

    def update_stereo(self, frame: int, joints: np.ndarray, alpha: float, beta: float, decay: float) -> None:
        """Update with triangulated joints (21, 3), NaN where a landmark was not triangulated."""
        c_meas = _centroid(joints)
        predicted, c_new = self._filter(frame, c_meas, alpha, beta, decay)
        shape = np.where(np.isfinite(joints), joints - c_meas, predicted - _centroid(predicted))
        self.joints = shape + c_new
        self.last_frame = frame
        self.first_frame = min(self.first_frame, frame)
        self.ray_uncertainty_mm = 0.0
        self.ray_view = -1
        self.stereo_frames.append(frame)
        self.stereo_joints.append(joints)

    def slide(self, along_mm: float) -> None:
        """Move the hand by `along_mm` along its unobserved ray (another view has just resolved the depth)."""
        if along_mm:
            self.joints = self.joints + along_mm * self.ray
            self.ray_uncertainty_mm = 0.0

    def update_mono(self, frame: int, camera: Camera, normalized: np.ndarray, alpha: float, beta: float,
                    decay: float, depth_growth_mm: float = 0.0, view: int = -1) -> None:
        """Update with one view: normalized (21, 2) ideal image coordinates of the detection.

        The depth along the camera's viewing rays is not observed: every landmark moves within the plane
        of its predicted depth onto its ray, so the hand follows the image, and the track's uncertainty
        along the ray (``ray``, ``ray_uncertainty_mm``) grows by `depth_growth_mm`.
        """
        predicted = self.predict(frame, decay)
        pc = camera.to_camera(predicted)  # (21, 3)
        ok = np.isfinite(normalized).all(axis=-1) & np.isfinite(pc).all(axis=-1) & (pc[:, 2] > 0)
        if ok.any():
            depth = pc[:, 2:3]
            measured_c = np.concatenate([normalized * depth, depth], axis=-1)
            measured = np.where(ok[:, None], (measured_c - camera.T) @ camera.R, np.nan)  # R^T (x - T)
            c_meas = _centroid(measured)
            predicted, c_new = self._filter(frame, c_meas, alpha, beta, decay)
            shape = np.where(ok[:, None], measured - c_meas, predicted - _centroid(predicted))
            self.joints = shape + c_new
            ray = c_new - camera.center
            self.ray = ray / np.linalg.norm(ray)
            # motion along the ray is not observed: do not extrapolate it (the depth would drift)
            self.velocity = self.velocity - np.dot(self.velocity, self.ray) * self.ray
            if view != self.ray_view:
                self.ray_uncertainty_mm = 0.0
            self.ray_view = view
            self.ray_uncertainty_mm += depth_growth_mm * max(1, abs(frame - self.last_frame))
        else:
            self.joints = predicted
        self.last_frame = frame
        self.first_frame = min(self.first_frame, frame)


def nearest_index(sorted_frames: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """(N,) for each of `frames` (N,), the index into `sorted_frames` (S,) (ascending, S > 0) of the nearest one
    (ties: the later)."""
    after = np.minimum(np.searchsorted(sorted_frames, frames), sorted_frames.size - 1)  # the next one (or last)
    before = np.maximum(after - 1, 0)
    return np.where(np.abs(frames - sorted_frames[before]) < np.abs(frames - sorted_frames[after]), before, after)


def hand_frames(group: Sequence[Track]) -> np.ndarray:
    """The sorted unique frames in which a hand (group of tracklets) holds a detection in any view."""
    return np.unique([f for tr in group for f, _, _ in tr.observations]).astype(np.int64)


def triangulated_frames(group: Sequence[Track]) -> np.ndarray:
    """The sorted unique frames in which a hand (group of tracklets) was triangulated (empty for none)."""
    return np.unique(np.concatenate([np.asarray(tr.stereo_frames, dtype=np.int64) for tr in group]
                                    + [np.zeros(0, dtype=np.int64)]))


def stitch_tracks(tracks: Sequence[Track], sides: Sequence[float], *, max_gap_frames: int, gate_mm: float,
                  speed_mm: float, min_side_evidence: float, stereo_overlap: bool = False,
                  persons: Sequence[float] | None = None, person_margin_mm: float | None = None) -> list[list[int]]:
    """Join tracklets of the same hand separated by a gap, globally (Hungarian on ends x starts).

    tracks: confirmed tracks; sides: (T,) side score per track (> 0 Right). A tracklet's end may join a
    later tracklet's start when the gap is at most `max_gap_frames` frames, the centroid moved at most
    ``gate_mm + speed_mm * gap``, the two are not confidently of opposite sides and, with `persons` ((T,) where
    each tracklet lies between the two persons, mm, opposite signs for different persons, NaN unknown:
    :func:`hands3d.association.identity.person_positions`) and `person_margin_mm`, not both at least that far
    on opposite persons' sides. With `stereo_overlap`, the gap is counted between triangulated frames only
    (one-view detections of the two may overlap in time: settle them with :func:`resolve_overlaps`).
    Returns groups of indices into `tracks`, each group one hand, in time order.
    """
    n = len(tracks)
    if n == 0:
        return []
    ends = np.array([t.last_frame for t in tracks])
    starts = np.array([t.first_frame for t in tracks])
    end_c = np.array([_centroid(t.stereo_joints[-1]) for t in tracks])
    start_c = np.array([_centroid(t.stereo_joints[0]) for t in tracks])
    side = np.asarray(sides, dtype=np.float64)
    if stereo_overlap:
        # only the triangulated frames must not overlap: a one-view tail of a (perhaps of another hand) may
        # reach into b's first frames; resolve_overlaps settles those detections
        ends = np.array([max(t.stereo_frames) for t in tracks])
        starts = np.array([min(t.stereo_frames) for t in tracks])
    gap = starts[None, :] - ends[:, None]  # (end of a, start of b): the tracklets must not overlap
    # the centroids are those of the last / first triangulated frames: the motion allowance counts from them
    stereo_gap = np.array([t.stereo_frames[0] for t in tracks])[None, :] - np.array(
        [t.stereo_frames[-1] for t in tracks])[:, None]
    dist = np.linalg.norm(end_c[:, None, :] - start_c[None, :, :], axis=-1)
    ok = (gap > 0) & (gap <= max_gap_frames) & ~_confident_opposites(side, min_side_evidence) & np.isfinite(dist)
    if persons is not None and person_margin_mm is not None:
        ok &= ~_confident_opposites(np.asarray(persons, dtype=np.float64), person_margin_mm)
    cost = np.where(ok, dist, np.inf)
    links = assign(cost, gate_mm + speed_mm * np.maximum(stereo_gap, 0))
    nxt = {a: b for a, b in links}
    has_prev = {b for _, b in links}
    groups = []
    for a in sorted(range(n), key=lambda k: (starts[k], k)):
        if a in has_prev:
            continue
        chain = [a]
        while chain[-1] in nxt:
            chain.append(nxt[chain[-1]])
        groups.append(chain)
    if links:
        log.info("stitched %d tracklet gap(s): %d tracklets -> %d hands", len(links), n, len(groups))
    return groups


def _confident_opposites(score: np.ndarray, at_least: float) -> np.ndarray:
    """(T, T) bool: both scores (T,) at least `at_least` in size and of opposite signs (False where either is NaN)."""
    sure = np.abs(score) >= at_least
    return sure[:, None] & sure[None, :] & (np.sign(score[:, None]) != np.sign(score[None, :]))


def same_stereo_hands(groups: Sequence[Sequence[Track]], persons: Sequence[int], sides: Sequence[str],
                      max_overlap: float) -> list[int]:
    """Which hand each stereo hand (group of tracklets) is: the index of an earlier group of the same person and side
    whose triangulated frames it shares at most `max_overlap` of (of the shorter's), when there is exactly one;
    else its own index. Groups are taken in order of their first triangulated frame; a group joined to another
    adds its triangulated frames to that hand's.

    One person has one left and one right hand: two stereo hands of the same person and side that never coexist
    are one hand, cut in two where the tracker lost it (e.g. at a touch, where the stitch found no gap).
    """
    stereo = [triangulated_frames(g) for g in groups]
    order = sorted(range(len(groups)), key=lambda k: (stereo[k][0] if stereo[k].size else np.inf, k))
    owner = list(range(len(groups)))
    held: dict[int, np.ndarray] = {}  # hand (root group) -> its triangulated frames so far
    for k in order:
        key = (persons[k], sides[k])
        matches = [r for r, frames in held.items() if (persons[r], sides[r]) == key and stereo[k].size and frames.size
                   and np.isin(stereo[k], frames).sum() <= max_overlap * min(stereo[k].size, frames.size)]
        if len(matches) == 1:
            owner[k] = matches[0]
            held[matches[0]] = np.union1d(held[matches[0]], stereo[k])
        else:
            held[k] = stereo[k]
    return owner


def _agreement(a: Track, b: Track, cameras: Sequence[Camera], pixels: Sequence[np.ndarray], max_gap_frames: int,
               gate_px: float, growth_px: float) -> tuple[int, int]:
    """How many of a's detections near b's triangulated frames lie where b's hand projects: (passed, checked).

    Each detection of `a` (frame f, camera c) is compared with b's joints at b's triangulated frame nearest
    to f (at most `max_gap_frames` away), projected into c: median landmark distance within
    ``gate_px + growth_px * |frame difference|``.
    """
    frames = np.asarray(b.stereo_frames)
    joints = np.asarray(b.stereo_joints)
    passed = checked = 0
    for c, camera in enumerate(cameras):
        obs = [(f, row) for f, view, row in a.observations if view == c]
        if not obs:
            continue
        f = np.array([o[0] for o in obs])
        k = np.clip(np.searchsorted(frames, f), 1, max(1, frames.size - 1))
        k = np.where(np.abs(frames[k - 1] - f) <= np.abs(frames[np.minimum(k, frames.size - 1)] - f), k - 1,
                     np.minimum(k, frames.size - 1))
        dt = np.abs(frames[k] - f)
        near = dt <= max_gap_frames
        if not near.any():
            continue
        uv = project(joints[k[near]], camera)  # (N, 21, 2)
        det = pixels[c][np.array([o[1] for o in obs])[near]]
        d = np.linalg.norm(uv - det, axis=-1)
        median = nanmedian_last(np.where(np.isfinite(d), d, np.nan))
        checked += int(near.sum())
        passed += int(np.sum(median <= gate_px + growth_px * dt[near]))
    return passed, checked


def merge_overlapping(tracks: list[Track], cameras: Sequence[Camera], pixels: Sequence[np.ndarray],
                      sides: Sequence[float], *, max_gap_frames: int, gate_px: float, growth_px: float,
                      min_side_evidence: float, min_agreement: float) -> list[Track]:
    """Merge tracks that overlap in time but are one hand (a track that lost its depth while one view saw it,
    and a new track started by a pair of the same hand).

    Two tracks merge when they never hold two distinct detections of the same camera in the same frame
    (two detections within `gate_px` of each other are MediaPipe duplicates of one hand), are not
    confidently of opposite sides, and at least `min_agreement` of each one's detections near the other's
    triangulated frames lie where the other's hand projects (:func:`_agreement`; at least one check).
    pixels: per camera, (N_c, 21, 2) raw pixels indexed by the detection rows of the observations.
    Returns the tracks, merged ones combined into the earlier-starting track.
    """
    side = {t.index: float(s) for t, s in zip(tracks, sides)}
    tracks = sorted(tracks, key=lambda t: (t.first_frame, t.index))
    merged = True
    while merged:
        merged = False
        for ia, a in enumerate(tracks):
            for b in tracks[ia + 1:]:
                if b.first_frame > a.last_frame:
                    continue
                sa, sb = side[a.index], side[b.index]
                if min(abs(sa), abs(sb)) >= min_side_evidence and np.sign(sa) != np.sign(sb):
                    continue
                if _conflicts(a, b, pixels, gate_px):
                    continue
                p1, n1 = _agreement(a, b, cameras, pixels, max_gap_frames, gate_px, growth_px)
                p2, n2 = _agreement(b, a, cameras, pixels, max_gap_frames, gate_px, growth_px)
                if n1 + n2 == 0 or (p1 + p2) < min_agreement * (n1 + n2):
                    continue
                _absorb(a, b)
                side[a.index] = sa + sb
                tracks.remove(b)
                log.info("merged overlapping tracks %d and %d (%d/%d detections agree)", a.index, b.index,
                         p1 + p2, n1 + n2)
                merged = True
                break
            if merged:
                break
    return tracks


def _conflicts(a: Track, b: Track, pixels: Sequence[np.ndarray], gate_px: float) -> bool:
    """True if a and b hold different detections of one camera in one frame that are not duplicates."""
    rows_a = {(f, c): row for f, c, row in a.observations}
    for f, c, row in b.observations:
        other = rows_a.get((f, c))
        if other is None:
            continue
        d = np.linalg.norm(pixels[c][other] - pixels[c][row], axis=-1)
        if not nanmedian_last(np.where(np.isfinite(d), d, np.nan)[None])[0] <= gate_px:
            return True
    return False


def _absorb(a: Track, b: Track) -> None:
    """Move b's detections and triangulated frames into a (kept in frame order)."""
    a.observations += b.observations
    frames = a.stereo_frames + b.stereo_frames
    order = np.argsort(frames, kind="stable")
    a.stereo_frames = [frames[k] for k in order]
    a.stereo_joints = [(a.stereo_joints + b.stereo_joints)[k] for k in order]
    a.stereo_votes = [(a.stereo_votes + b.stereo_votes)[k] for k in order]
    a.side_votes += b.side_votes
    a.first_frame = min(a.first_frame, b.first_frame)
    a.last_frame = max(a.last_frame, b.last_frame)


def _take_off(tr: Track, drop: Sequence[bool], used: Sequence[np.ndarray]) -> int:
    """Take the observations of `tr` marked in `drop` (one bool per observation) off it: marked free in `used` (per
    view, (N,) bool), its first and last frame those of what remains. Returns how many were taken off."""
    if not any(drop):
        return 0
    for (_, c, row), gone in zip(tr.observations, drop):
        if gone:
            used[c][row] = False
    tr.observations = [o for o, gone in zip(tr.observations, drop) if not gone]
    if tr.observations:
        tr.first_frame, tr.last_frame = min(f for f, _, _ in tr.observations), max(f for f, _, _ in tr.observations)
    return int(sum(drop))


def release_unverified(groups: Sequence[Sequence[Track]], used: Sequence[np.ndarray], max_frames: int) -> int:
    """Take off each hand (group of tracks) the one-view detections more than `max_frames` frames from every one of
    its triangulated frames: nothing but the image motion ties them to the hand (a track followed by one camera
    alone may pass onto another hand there). They are marked free in `used` (per view, (N,) bool) for the
    one-view hands. Returns how many were released; max_frames 0 is off.
    """
    if max_frames <= 0:
        return 0
    released = 0
    for group in groups:
        stereo = triangulated_frames(group)
        if stereo.size == 0:
            continue
        for tr in group:
            if not tr.observations:
                continue
            frames = np.array([f for f, _, _ in tr.observations])
            released += _take_off(tr, np.abs(frames - stereo[nearest_index(stereo, frames)]) > max_frames, used)
    return released


def palms_from_hand(group: Sequence[Track], view: ViewDetections, frames: np.ndarray, rows: np.ndarray
                    ) -> np.ndarray:
    """(R,) how far detections `rows` of `view` (at `frames`, (R,)) lie from the hand's 3D in that view: the median
    landmark distance to the projection of its triangulated joints (interpolated between the triangulated frames
    around, the nearest one's held beyond them), in projected palm lengths (wrist to middle MCP); NaN without
    triangulated frames."""
    stereo = np.concatenate([np.asarray(tr.stereo_frames, dtype=np.int64) for tr in group])
    if stereo.size == 0 or frames.size == 0:
        return np.full(frames.size, np.nan)
    joints = np.concatenate([np.asarray(tr.stereo_joints).reshape(-1, 21, 3) for tr in group])
    hand, _ = predict_landmarks(frames, np.zeros(frames.size, int), stereo, np.zeros(stereo.size, int), joints)
    projected = project(hand.reshape(-1, 3), view.camera).reshape(-1, 21, 2)
    offset = np.linalg.norm(view.pixels[rows] - projected, axis=-1)
    distance = nanmedian_last(np.where(np.isfinite(offset), offset, np.nan))
    palm = np.linalg.norm(projected[:, 9] - projected[:, 0], axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return distance / palm


def release_contradicting_labels(groups: Sequence[Sequence[Track]], views: Sequence[ViewDetections],
                                 used: Sequence[np.ndarray], sides: Sequence[float], min_frames: int,
                                 min_share: float, min_palms: float = 0.0) -> int:
    """Take off each hand (group of tracks) with a confident side the runs of its one-view detections whose
    MediaPipe labels contradict that side: at least `min_frames` consecutive frames of one camera in which the hand
    holds that camera's detection alone, `min_share` or more of their score-weighted labels saying the other side.

    A stereo hand followed by one camera while the other loses it may pass onto the person's other hand or the
    partner's there. One label is weak evidence: of the one-view detections stereo hands held on seeds 4000-6029,
    9 % of their own hand's said the other side, and 60 % of another hand's. A run of them is stronger, and
    `min_palms` > 0 asks the geometry too: the run's detections lie at least that many projected palm lengths
    (median) from the hand's 3D there (:func:`palms_from_hand`), so that the hand's own detections with a
    mirror-image fit, which MediaPipe keeps for frames, stay. sides: (H,) +1 right, -1 left, 0 not confident (left
    alone). Released detections are marked free in `used` (per view, (N,) bool) for the one-view hands. Returns how
    many were released; min_frames 0 is off.
    """
    if min_frames <= 0:
        return 0
    released = 0
    for group, side in zip(groups, sides):
        if side == 0:
            continue
        held = [(f, c, row) for tr in group for f, c, row in tr.observations]
        views_of = {}
        for f, c, _ in held:
            views_of.setdefault(f, set()).add(c)
        drop: set[tuple[int, int, int]] = set()
        for c in {c for _, c, _ in held}:
            alone = sorted({(f, row) for f, cc, row in held if cc == c and len(views_of[f]) == 1})
            if len(alone) < min_frames:
                continue
            frames = np.array([f for f, _ in alone])
            rows = np.array([row for _, row in alone])
            # a run: consecutive frames (two tracklets of the hand may hold two detections of one frame)
            starts = np.flatnonzero(np.r_[True, np.diff(frames) > 1])
            for a, b in zip(starts, np.r_[starts[1:], frames.size]):
                if np.unique(frames[a:b]).size < min_frames:
                    continue
                run = rows[a:b]
                label, score = views[c].label[run], views[c].score[run]
                weight = float(np.sum(score * (label != 0)))
                if not (weight > 0 and float(np.sum(score * (label == -side))) / weight >= min_share):
                    continue
                if min_palms > 0:
                    away = nanmedian_last(palms_from_hand(group, views[c], frames[a:b], run)[None])[0]
                    if not away >= min_palms:  # NaN (no triangulated frame to compare with) keeps the run
                        continue
                drop |= {(int(f), c, int(r)) for f, r in zip(frames[a:b], run)}
        for tr in group:
            _take_off(tr, [o in drop for o in tr.observations], used)
        released += len(drop)
    return released


def resolve_overlaps(group: Sequence[Track], used: Sequence[np.ndarray]) -> int:
    """Where tracklets of one hand hold detections of the same camera in the same frame, keep the one of the
    tracklet with a triangulated frame nearest to that frame; the others are taken off (marked free in `used`).
    Returns how many were taken off."""
    if len(group) < 2:
        return 0
    holders: dict[tuple[int, int], list[tuple[int, int]]] = {}
    for k, tr in enumerate(group):
        for f, c, row in tr.observations:
            holders.setdefault((f, c), []).append((k, row))
    drop: set[tuple[int, int, int]] = set()
    for (f, c), held in holders.items():
        if len({row for _, row in held}) < 2:
            continue
        distance = [int(np.min(np.abs(np.asarray(group[k].stereo_frames) - f))) for k, _ in held]
        keep_row = held[int(np.argmin(distance))][1]
        for k, row in held:
            if row != keep_row:
                drop.add((k, f, c))
                used[c][row] = False
    for k, tr in enumerate(group):
        mine = [o for o in tr.observations if (k, o[0], o[1]) not in drop]
        if len(mine) != len(tr.observations):
            tr.observations = mine
            if mine:
                tr.first_frame, tr.last_frame = min(f for f, _, _ in mine), max(f for f, _, _ in mine)
    return len(drop)
