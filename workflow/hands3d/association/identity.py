"""Person and side of each hand (a group of tracklets): person from where the forearms point, side from the
hand's 3D chirality with MediaPipe's label as a tie-breaker (:mod:`hands3d.association.associate`, 5-6)."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from hands3d.association.params import AssociationParams
from hands3d.association.tracks import Track
from hands3d.association.views import ViewDetections
from hands3d.geometry.camera import Camera
from hands3d.geometry.handedness import side_from_evidence


def forearm_anchors(groups: list[list[Track]], params: AssociationParams) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Per hand (group of tracklets), its triangulated frames' forearm anchors (F, 3) (the wrist moved
    ``forearm_mm`` back against the wrist -> middle-MCP direction) and wrists (F, 3), finite rows only."""
    anchors, wrists = [], []
    for group in groups:
        joints = np.concatenate([np.array(tr.stereo_joints) for tr in group])  # (F, 21, 3)
        forward = joints[:, 9] - joints[:, 0]
        forward /= np.linalg.norm(forward, axis=-1, keepdims=True)
        anchor = joints[:, 0] - params.forearm_mm * forward
        anchors.append(anchor[np.isfinite(anchor).all(axis=1)])
        wrists.append(joints[:, 0][np.isfinite(joints[:, 0]).all(axis=1)])
    return anchors, wrists


def persons_of_hands(groups: list[list[Track]], cameras: Sequence[Camera], params: AssociationParams) -> list[int]:
    """0/1 per hand (group of tracklets): split along the principal axis of the forearm anchors."""
    anchors, wrists = forearm_anchors(groups, params)
    return split_persons(anchors, wrists, cameras)


def split_persons(anchors: list[np.ndarray], wrists: list[np.ndarray], cameras: Sequence[Camera]) -> list[int]:
    """0/1 per hand from its forearm anchors (F, 3) and wrists (F, 3) (module docstring of
    :mod:`hands3d.association.associate`, 6)."""
    n = len(anchors)
    if n == 0:
        return []
    person = np.zeros(n, dtype=int)
    all_anchors = np.concatenate(anchors)
    if n > 1 and len(all_anchors) >= 2:
        centred = all_anchors - all_anchors.mean(axis=0)
        axis = np.linalg.svd(centred, full_matrices=False)[2][0]
        position = np.array([np.median(a @ axis) if len(a) else np.nan for a in anchors])
        weight = np.array([len(a) for a in anchors], dtype=np.float64)
        order = np.argsort(np.nan_to_num(position, nan=np.nanmedian(position)))
        pos, w = np.nan_to_num(position[order], nan=np.nanmedian(position)), weight[order]
        best, split = np.inf, 1
        for s in range(1, n):  # 1D two-means over the sorted positions
            cost = 0.0
            for part, wp in ((pos[:s], w[:s]), (pos[s:], w[s:])):
                mean = np.average(part, weights=wp + 1e-9)
                cost += float(np.sum((wp + 1e-9) * (part - mean) ** 2))
            if cost < best:
                best, split = cost, s
        person[order[split:]] = 1
    # person 0: the one whose hands (median wrist) are nearer to camera 1's centre
    centre = cameras[0].center
    dist = []
    for label in (0, 1):
        members = [wrists[g] for g in range(n) if person[g] == label and len(wrists[g])]
        dist.append(np.linalg.norm(np.median(np.concatenate(members), axis=0) - centre) if members else np.inf)
    if dist[1] < dist[0]:
        person = 1 - person
    return [int(x) for x in person]


def side_score(tracks: Sequence[Track], views: list[ViewDetections], params: AssociationParams) -> float:
    votes = np.concatenate([np.asarray(tr.stereo_votes, dtype=np.float64) for tr in tracks])
    labels, scores = [], []
    for tr in tracks:
        for _, c, row in tr.observations:
            labels.append(views[c].label[row])
            scores.append(views[c].score[row])
    return side_from_evidence(votes, np.array(labels), np.array(scores), evidence_scale=1.0,
                              label_weight=params.side_label_weight)[1]
