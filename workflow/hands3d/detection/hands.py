"""2D hand landmarks per camera with MediaPipe Hands, in one streaming pass over a video.

MediaPipe's palm detector sees the whole frame shrunk to 192x192 px, so in a wide frame a hand is a few
pixels wide there. With `tiles` > 1 each frame is instead cut into that many overlapping columns, each
run by its own MediaPipe instance (its own tracking over time): a hand is larger to the detector. A detection
that touches a tile's inner edge is a cut hand and is dropped (the neighbouring tile, overlapping by
`tile_overlap` of the frame width, sees it whole); the same hand found by two tiles is kept once.

One MediaPipe instance, or two tiles, can also fit one hand twice in a frame: two fits a fraction of a palm apart
(:func:`duplicate_fits`). Only the one with the higher handedness score is kept.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Container, Sequence

import cv2
import numpy as np
import pandas as pd

from hands3d.io.tables import conform, empty_table
from hands3d.io.video import iter_frames, probe_video
from hands3d.nanstats import nanmedian_last
from hands3d.settings import Settings
from hands3d.skeleton import N_LANDMARKS, bone_directions

log = logging.getLogger(__name__)

#: fits of one frame nearer than this many palm lengths (median landmark distance) are one hand
SAME_HAND_PALMS = 0.5


@dataclass(frozen=True)
class LandmarkParams(Settings, section="landmarks"):
    """MediaPipe Hands settings (config section `landmarks`)."""

    max_num_hands: int = 4
    model_complexity: int = 1
    # below MediaPipe's 0.5: the cross-view and track checks downstream reject false detections
    min_detection_confidence: float = 0.2
    min_tracking_confidence: float = 0.2
    mirrored: bool = False  # True only for selfie-mirrored footage; MediaPipe's labels assume mirroring
    progress_every: int = 50  # frames between progress lines in the log
    tiles: int = 2  # overlapping columns the frame is cut into, each its own MediaPipe instance; 1: whole frame
    tile_overlap: float = 0.25  # overlap of neighbouring tiles, as a fraction of the frame width
    # two fits of one frame within this many palm lengths (median landmark distance) whose world landmarks agree
    # at least this much (median bone-direction dot product) are one hand fitted twice (within half a palm:
    # always); None: only within half a palm
    duplicate_max_palms: float = 0.75
    duplicate_min_world_agreement: float | None = 0.5

    def __post_init__(self) -> None:
        if self.tiles < 1:
            raise ValueError(f"landmarks.tiles must be >= 1, got {self.tiles}")
        if not 0.0 < self.tile_overlap < 1.0:
            raise ValueError(f"landmarks.tile_overlap must be between 0 and 1, got {self.tile_overlap}")
        if self.duplicate_max_palms < SAME_HAND_PALMS:
            raise ValueError(f"landmarks.duplicate_max_palms must be >= {SAME_HAND_PALMS} (fits nearer are always one "
                             f"hand), got {self.duplicate_max_palms}")
        agreement = self.duplicate_min_world_agreement
        if agreement is not None and not -1.0 <= agreement <= 1.0:
            raise ValueError(f"landmarks.duplicate_min_world_agreement must be between -1 and 1 (or null), got "
                             f"{agreement}")



def correct_handedness(label: str, mirrored: bool) -> str:
    """MediaPipe labels handedness as if the image were a mirrored selfie; undo that for ordinary cameras."""
    if mirrored:
        return label
    return {"Left": "Right", "Right": "Left"}[label]


def tile_boxes(width: int, height: int, tiles: int, overlap: float) -> list[tuple[int, int, int, int]]:
    """(x0, y0, w, h) of `tiles` full-height columns covering the frame, neighbours overlapping by
    `overlap` * width px (one tile: the whole frame)."""
    if tiles == 1:
        return [(0, 0, width, height)]
    shared = int(round(overlap * width))
    tile_width = min(width, -(-(width + (tiles - 1) * shared) // tiles))  # ceil
    starts = np.linspace(0, width - tile_width, tiles).round().astype(int)
    return [(int(x0), 0, int(tile_width), height) for x0 in starts]


def duplicate_fits(pixels: np.ndarray, world: np.ndarray, score: np.ndarray, max_palms: float,
                   min_world_agreement: float | None) -> np.ndarray:
    """(D,) bool: which of one frame's D fits are a second fit of a hand another fit already holds.

    pixels: (D, 21, 2) image landmarks (px); world: (D, 21, 3) MediaPipe's world landmarks (NaN: none); score:
    (D,) handedness scores. In order of decreasing score, a fit is a duplicate of a kept one when their median
    landmark distance is below :data:`SAME_HAND_PALMS` of its palm length (wrist to middle-finger MCP), or below
    `max_palms` of it while their world landmarks agree at least `min_world_agreement` (median over the 20 bones of
    the dot product of their directions; fits without world landmarks never agree). Two fits of one hand a fraction
    of a palm apart see the same shape turned the same way; two touching hands are shaped or turned apart. On
    rendered sessions (seeds 13000-14029), of the pairs of fits 0.5-0.75 palm apart, 666 of the 775 pairs on one
    true hand agree by 0.5 or more, 34 of the 133 on two (README, "Scenario benchmark").
    """
    pixels = np.asarray(pixels, dtype=np.float64)
    world = np.asarray(world, dtype=np.float64)
    n = len(pixels)
    duplicate = np.zeros(n, dtype=bool)
    if n < 2:
        return duplicate
    palm = np.linalg.norm(pixels[:, 0] - pixels[:, 9], axis=-1)  # (D,)
    apart = nanmedian_last(np.linalg.norm(pixels[:, None] - pixels[None], axis=-1))  # (D, D)
    one_hand = apart < SAME_HAND_PALMS * palm[:, None]  # row: the candidate's own palm
    if min_world_agreement is not None:
        # the world landmarks as MediaPipe gives them, not turned onto each fit's ray (the pairing's
        # mediapipe_directions needs the camera): fits within a palm lie on nearly one ray
        bones = bone_directions(world)  # (D, 20, 3)
        agree = nanmedian_last(np.einsum("ibx,jbx->ijb", bones, bones))  # (D, D), NaN without world
        with np.errstate(invalid="ignore"):
            one_hand |= (apart < max_palms * palm[:, None]) & (agree >= min_world_agreement)
    kept: list[int] = []
    for i in np.argsort(-np.asarray(score, dtype=np.float64), kind="stable"):
        if any(one_hand[i, k] for k in kept):
            duplicate[i] = True
        else:
            kept.append(int(i))
    return duplicate


def merge_tile_detections(detections: list[dict[str, np.ndarray]], tile_of: Sequence[int],
                          boxes: Sequence[tuple[int, int, int, int]], width: int, params: LandmarkParams,
                          margin_px: float = 8.0) -> list[dict[str, np.ndarray]]:
    """The detections of one frame from several tiles (or the whole frame as one tile), as one frame's detections.

    detections: per detection the columns of one hand (21 rows each, x, y already in frame pixels; wx, wy, wz
    optional); tile_of: the tile each came from. A detection with a landmark within `margin_px` of an inner edge of
    its tile (one that is not the frame's border) is dropped; of the others, a second fit of a hand already kept
    (:func:`duplicate_fits`, within ``params.duplicate_max_palms``) is dropped: the one with the higher handedness
    score is kept. Returns the kept detections, best first.
    """
    whole: list[dict[str, np.ndarray]] = []
    for d, t in zip(detections, tile_of):
        x0, _, w, _ = boxes[t]
        if (x0 > 0 and d["x"].min() < x0 + margin_px) or (x0 + w < width and d["x"].max() > x0 + w - margin_px):
            continue  # cut by the tile's inner edge
        whole.append(d)
    if not whole:
        return []
    score = np.array([float(d["handedness_score"][0]) for d in whole])
    pixels = np.stack([np.stack([d["x"], d["y"]], axis=-1) for d in whole])
    world = np.stack([np.stack([d[k] for k in ("wx", "wy", "wz")], axis=-1) if "wx" in d
                      else np.full((N_LANDMARKS, 3), np.nan) for d in whole])
    duplicate = duplicate_fits(pixels, world, score, params.duplicate_max_palms,
                               params.duplicate_min_world_agreement)
    order = np.argsort(-score, kind="stable")
    return [whole[i] for i in order if not duplicate[i]]


def extract_landmarks(video: str | Path, params: LandmarkParams, max_frames: int | None = None,
                      frames: Container[int] | None = None) -> tuple[pd.DataFrame, dict[str, Any]]:
    """Run MediaPipe Hands (video mode) over every frame of `video` (the first `max_frames` if given), on the
    whole frame or, with `params.tiles` > 1, on overlapping columns of it (module docstring). With `frames`,
    only on those frames (the others are decoded and skipped).

    Returns the landmarks table (README, "landmarks/{camera}.parquet"; 21 rows per detection, x, y in
    pixels of the raw image) and video facts (frame count actually decoded, fps, width, height,
    seconds, frames per second of processing).
    """
    import mediapipe as mp  # heavy import, only where it is used

    info = probe_video(video)
    boxes: list[tuple[int, int, int, int]] = []  # from the first decoded frame's size
    instances = [mp.solutions.hands.Hands(
        static_image_mode=False,
        max_num_hands=params.max_num_hands,
        model_complexity=params.model_complexity,
        min_detection_confidence=params.min_detection_confidence,
        min_tracking_confidence=params.min_tracking_confidence,
    ) for _ in range(params.tiles)]
    chunks: list[dict[str, np.ndarray]] = []
    start = time.perf_counter()
    n_frames = 0
    try:
        for frame_index, bgr in iter_frames(video, max_frames):
            height, width = bgr.shape[:2]
            if not boxes:
                boxes = tile_boxes(width, height, params.tiles, params.tile_overlap)
            n_frames = frame_index + 1
            if frames is not None and frame_index not in frames:
                continue
            rows = _tiled_frame_rows(frame_index, bgr, instances, boxes, params)
            if rows is not None:
                chunks.append(rows)
            if n_frames % params.progress_every == 0:
                elapsed = time.perf_counter() - start
                log.info("%s: %d/%d frames, %.1f frames/s", video, n_frames, info.frame_count, n_frames / elapsed)
    finally:
        for hands in instances:
            hands.close()
    seconds = time.perf_counter() - start
    expected = min(info.frame_count, max_frames or info.frame_count)
    if info.frame_count > 0 and n_frames < expected:
        log.warning("%s: decoded only %d of the %d frames the container announces: truncated video?",
                    video, n_frames, expected)
    log.info("%s: done, %d frames in %.1f s (%.1f frames/s), %d detections", video, n_frames, seconds,
             n_frames / max(seconds, 1e-9), sum(len(c["frame"]) for c in chunks) // N_LANDMARKS)
    if chunks:
        table = pd.DataFrame({k: np.concatenate([c[k] for c in chunks]) for k in chunks[0]})
        table = conform(table, "landmarks")
    else:
        table = empty_table("landmarks")
    facts = {
        "frames": n_frames,
        "fps": info.fps,
        "width": info.width,
        "height": info.height,
        "seconds": seconds,
    }
    return table, facts


def _tiled_frame_rows(frame: int, bgr: np.ndarray, instances: Sequence[Any], boxes: Sequence[tuple[int, int, int, int]],
                      params: LandmarkParams) -> dict[str, np.ndarray] | None:
    """Columns for one frame's (BGR) detections over all tiles (one tile: the whole frame), duplicates merged
    (module docstring); None: none."""
    detections: list[dict[str, np.ndarray]] = []
    tile_of: list[int] = []
    for t, ((x0, y0, w, h), hands) in enumerate(zip(boxes, instances)):
        result = hands.process(cv2.cvtColor(bgr[y0:y0 + h, x0:x0 + w], cv2.COLOR_BGR2RGB))  # a new, contiguous tile
        if not result.multi_hand_landmarks:
            continue
        rows = _frame_rows(frame, result, w, h, params.mirrored)
        rows["x"] = rows["x"] + x0
        rows["y"] = rows["y"] + y0
        rows["z"] = rows["z"] * (w / bgr.shape[1])  # MediaPipe's z has the scale of x / image width
        for d in range(len(result.multi_hand_landmarks)):
            detections.append({k: v[d * N_LANDMARKS:(d + 1) * N_LANDMARKS] for k, v in rows.items()})
            tile_of.append(t)
    kept = merge_tile_detections(detections, tile_of, boxes, bgr.shape[1], params)
    if not kept:
        return None
    for d, columns in enumerate(kept):
        columns["detection"] = np.full(N_LANDMARKS, d, dtype=np.int8)
    return {k: np.concatenate([c[k] for c in kept]) for k in kept[0]}


def _frame_rows(frame: int, result: Any, width: int, height: int, mirrored: bool) -> dict[str, np.ndarray]:
    """Columns for every detection in one MediaPipe result (each detection 21 rows)."""
    n = len(result.multi_hand_landmarks)
    image = np.array([[(p.x, p.y, p.z) for p in hand.landmark] for hand in result.multi_hand_landmarks])
    if result.multi_hand_world_landmarks:
        world = np.array([[(p.x, p.y, p.z) for p in hand.landmark] for hand in result.multi_hand_world_landmarks])
    else:
        world = np.full((n, N_LANDMARKS, 3), np.nan)
    labels = [correct_handedness(h.classification[0].label, mirrored) for h in result.multi_handedness]
    scores = [float(h.classification[0].score) for h in result.multi_handedness]
    return {
        "frame": np.full(n * N_LANDMARKS, frame, dtype=np.int32),
        "detection": np.repeat(np.arange(n, dtype=np.int8), N_LANDMARKS),
        "landmark": np.tile(np.arange(N_LANDMARKS, dtype=np.int8), n),
        "x": (image[..., 0] * width).ravel(),
        "y": (image[..., 1] * height).ravel(),
        "z": image[..., 2].ravel(),
        "wx": world[..., 0].ravel(),
        "wy": world[..., 1].ravel(),
        "wz": world[..., 2].ravel(),
        "handedness": np.repeat(np.array(labels, dtype=object), N_LANDMARKS),
        "handedness_score": np.repeat(np.array(scores), N_LANDMARKS),
    }
