"""2D hand landmarks per camera with MediaPipe Hands, in one streaming pass over a video."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import cv2
import numpy as np
import pandas as pd

from hands3d.tables import SCHEMAS, conform, empty_table
from hands3d.settings import from_section
from hands3d.video import iter_frames, probe_video
from hands3d.skeleton import N_LANDMARKS

log = logging.getLogger(__name__)



@dataclass(frozen=True)
class LandmarkParams:
    """MediaPipe Hands settings (config section `landmarks`)."""

    max_num_hands: int = 4
    model_complexity: int = 1
    # below MediaPipe's 0.5: the cross-view and track checks downstream reject false detections
    min_detection_confidence: float = 0.2
    min_tracking_confidence: float = 0.2
    mirrored: bool = False  # True only for selfie-mirrored footage; MediaPipe's labels assume mirroring
    progress_every: int = 50  # frames between progress lines in the log

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> "LandmarkParams":
        return from_section(cls, "landmarks", values)


def correct_handedness(label: str, mirrored: bool) -> str:
    """MediaPipe labels handedness as if the image were a mirrored selfie; undo that for ordinary cameras."""
    if mirrored:
        return label
    return {"Left": "Right", "Right": "Left"}[label]


def extract_landmarks(video: str | Path, params: LandmarkParams,
                      max_frames: int | None = None) -> tuple[pd.DataFrame, dict[str, Any]]:
    """Run MediaPipe Hands (video mode) over every frame of `video` (the first `max_frames` if given).

    Returns the landmarks table (README, "landmarks/{camera}.parquet"; 21 rows per detection, x, y in
    pixels of the raw image) and video facts (frame count actually decoded, fps, width, height,
    seconds, frames per second of processing).
    """
    import mediapipe as mp  # heavy import, only where it is used

    info = probe_video(video)
    hands = mp.solutions.hands.Hands(
        static_image_mode=False,
        max_num_hands=params.max_num_hands,
        model_complexity=params.model_complexity,
        min_detection_confidence=params.min_detection_confidence,
        min_tracking_confidence=params.min_tracking_confidence,
    )
    chunks: list[dict[str, np.ndarray]] = []
    start = time.perf_counter()
    n_frames = 0
    try:
        for frame_index, bgr in iter_frames(video, max_frames):
            height, width = bgr.shape[:2]
            result = hands.process(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
            n_frames = frame_index + 1
            if result.multi_hand_landmarks:
                chunks.append(_frame_rows(frame_index, result, width, height, params.mirrored))
            if n_frames % params.progress_every == 0:
                elapsed = time.perf_counter() - start
                log.info("%s: %d/%d frames, %.1f frames/s", video, n_frames, info.frame_count, n_frames / elapsed)
    finally:
        hands.close()
    seconds = time.perf_counter() - start
    expected = min(info.frame_count, max_frames or info.frame_count)
    if info.frame_count > 0 and n_frames < expected:
        log.warning("%s: decoded only %d of the %d frames the container announces: truncated video?",
                    video, n_frames, expected)
    log.info("%s: done, %d frames in %.1f s (%.1f frames/s), %d detections", video, n_frames, seconds,
             n_frames / max(seconds, 1e-9), sum(len(c["frame"]) for c in chunks) // N_LANDMARKS)
    if chunks:
        table = pd.DataFrame({k: np.concatenate([c[k] for c in chunks]) for k in SCHEMAS["landmarks"]})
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
