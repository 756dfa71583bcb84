"""The MediaPipe hand skeleton: landmark order, names, bones and palm links, and their lengths."""

from __future__ import annotations

import numpy as np

#: landmarks per hand, MediaPipe order: 0 wrist; 1-4 thumb; 5-8 index; 9-12 middle; 13-16 ring; 17-20 pinky
N_LANDMARKS = 21
#: MediaPipe's hand landmark names (mp.solutions.hands.HandLandmark), landmark order 0-20.
LANDMARK_NAMES = (
    "WRIST",
    "THUMB_CMC", "THUMB_MCP", "THUMB_IP", "THUMB_TIP",
    "INDEX_FINGER_MCP", "INDEX_FINGER_PIP", "INDEX_FINGER_DIP", "INDEX_FINGER_TIP",
    "MIDDLE_FINGER_MCP", "MIDDLE_FINGER_PIP", "MIDDLE_FINGER_DIP", "MIDDLE_FINGER_TIP",
    "RING_FINGER_MCP", "RING_FINGER_PIP", "RING_FINGER_DIP", "RING_FINGER_TIP",
    "PINKY_MCP", "PINKY_PIP", "PINKY_DIP", "PINKY_TIP",
)
#: (parent, child) landmark pairs; four per finger from the wrist out: thumb, index, middle, ring, pinky
BONES = np.array([(0, 1), (1, 2), (2, 3), (3, 4), (0, 5), (5, 6), (6, 7), (7, 8), (0, 9), (9, 10), (10, 11),
                  (11, 12), (0, 13), (13, 14), (14, 15), (15, 16), (0, 17), (17, 18), (18, 19), (19, 20)])
N_BONES = len(BONES)
#: distances across the palm (thumb CMC, index, middle, ring and pinky MCP): with the wrist-to-MCP
#: bones they make the palm a rigid body, whose known shape fixes its depth in a single view
PALM_LINKS = np.array([(1, 5), (5, 9), (9, 13), (13, 17), (1, 9), (5, 13), (9, 17), (5, 17)])
#: bones, then palm links: the landmark pairs whose distances a track keeps
LINKS = np.vstack([BONES, PALM_LINKS])


def link_lengths(points: np.ndarray, links: np.ndarray = BONES) -> np.ndarray:
    """(..., 21, 3) landmarks -> (..., K) distances of the K landmark pairs `links` (K, 2); NaN where an
    end is missing."""
    points = np.asarray(points, dtype=np.float64)
    if points.shape[-2:] != (N_LANDMARKS, 3):
        raise ValueError(f"points must have shape (..., 21, 3), got {points.shape}")
    return np.linalg.norm(points[..., links[:, 1], :] - points[..., links[:, 0], :], axis=-1)


def bone_lengths(points: np.ndarray) -> np.ndarray:
    """(..., 21, 3) landmarks -> (..., 20) bone lengths in BONES order; NaN where an end is missing."""
    return link_lengths(points, BONES)


def bone_directions(points: np.ndarray) -> np.ndarray:
    """(H, 21, 3) landmarks -> (H, 20, 3) unit directions of the bones in BONES order (base -> tip); NaN where an
    end is missing or a bone has no length."""
    vec = points[:, BONES[:, 1]] - points[:, BONES[:, 0]]
    with np.errstate(invalid="ignore", divide="ignore"):
        return vec / np.linalg.norm(vec, axis=-1, keepdims=True)
