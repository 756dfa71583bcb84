"""Front ends side by side on the same real footage, in one run: what each costs and what its 3D hands are worth.

* ``palm``: the palm detector alone (MediaPipe Hands on the whole frame in tiles, the workflow before bodies:
  ``bodies.enabled: false``), then the geometric association and the reconstruction;
* ``holistic``: the Holistic baseline (:func:`hands3d.evaluation.real_footage.run_holistic`, one instance per camera,
  hands triangulated per landmark, nothing else);
* ``bodies``: persons first (:mod:`hands3d.detection.bodies`, :mod:`hands3d.detection.body_hands`), identity from
  the bodies (:mod:`hands3d.association.persons`), then the same reconstruction;
* optional variants of ``bodies`` with the palm detector on every frame with fewer than ``max_persons``
  bodies, its unanchored detections dropped or kept on overwhelming evidence (``strict``).

Each camera's video is run by every front end in turn, in one process, so the costs compare: CPU seconds of
the process (all of MediaPipe's threads) and wall seconds per frame. Every front end's hands3d table is
scored against the same MediaPipe Pose reference (:func:`hands3d.evaluation.real_footage.score_hands`).
"""

from __future__ import annotations

import logging
import time
from dataclasses import replace
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import pandas as pd

from hands3d.association.associate import AssociationParams, associate
from hands3d.association.body_tracks import associate_with_bodies
from hands3d.association.persons import BodyIdentityParams
from hands3d.detection.bodies import BodyParams, extract_bodies
from hands3d.detection.body_hands import hands_with_bodies
from hands3d.detection.hands import LandmarkParams, extract_landmarks
from hands3d.evaluation.real_footage import RealMetricParams, holistic_hands3d, run_holistic, score_hands
from hands3d.geometry.camera import Camera
from hands3d.reconstruction.params import SECTIONS, ReconstructionParams
from hands3d.reconstruction.pipeline import reconstruct_session

log = logging.getLogger(__name__)

__all__ = ["compare_front_ends"]


def _timed(run: Callable[[], Any]) -> tuple[Any, float, float]:
    cpu, wall = time.process_time(), time.perf_counter()
    out = run()
    return out, time.process_time() - cpu, time.perf_counter() - wall


def _reconstruct(landmarks: Mapping[str, pd.DataFrame], tracks: pd.DataFrame, cameras: Sequence[Camera],
                 config: Mapping[str, Any]) -> pd.DataFrame:
    params = ReconstructionParams.from_sections({name: config[name] for name in SECTIONS})
    return reconstruct_session(landmarks, tracks, cameras, params).hands3d


def compare_front_ends(videos: Mapping[str, str | Path], cameras: Sequence[Camera], config: Mapping[str, Any],
                       reference: np.ndarray, metric: RealMetricParams, variants: bool = False,
                       max_frames: int | None = None) -> tuple[pd.DataFrame, pd.DataFrame, dict[str, pd.DataFrame]]:
    """Run the front ends of the module docstring on one session.

    videos: camera name -> video for every camera; config: the workflow's config (validated, defaults
    filled); reference: (P, F, 33, 3) bodies for :func:`hands3d.evaluation.real_footage.score_hands`.
    Returns (scores: one row per front end; costs: one row per front end and camera with cpu_ms and
    wall_ms per frame and frames; the hands3d table of each front end).
    """
    landmark_params = LandmarkParams.from_dict(config["landmarks"])
    body_params = BodyParams.from_dict(config["bodies"])
    association = AssociationParams.from_dict(config["association"])
    identity = BodyIdentityParams.from_dict(config["body_identity"])
    everywhere = replace(body_params, fallback_below_persons=body_params.max_persons)
    costs, palm, holistic, ours, ours_everywhere = [], {}, [], {}, {}
    for camera in cameras:
        video = videos[camera.name]
        (table, facts), cpu, wall = _timed(lambda: extract_landmarks(video, landmark_params, max_frames))
        palm[camera.name] = table
        n = facts["frames"]
        costs.append(("palm", camera.name, n, 1000 * cpu / n, 1000 * wall / n))
        hands, cpu, wall = _timed(lambda: run_holistic(video, max_frames))
        holistic.append(hands)
        costs.append(("holistic", camera.name, n, 1000 * cpu / n, 1000 * wall / n))

        def persons_first(params: BodyParams) -> pd.DataFrame:
            bodies, body_hands, body_facts = extract_bodies(video, params, max_frames)
            table, _ = hands_with_bodies(video, landmark_params, params, body_hands, bodies, body_facts["frames"],
                                         max_frames)
            return bodies, table

        (bodies, table), cpu, wall = _timed(lambda: persons_first(body_params))
        ours[camera.name] = (bodies, table)
        costs.append(("bodies", camera.name, n, 1000 * cpu / n, 1000 * wall / n))
        if variants:
            (bodies2, table2), cpu, wall = _timed(lambda: persons_first(everywhere))
            ours_everywhere[camera.name] = (bodies2, table2)
            costs.append(("bodies, palm detector below max_persons", camera.name, n, 1000 * cpu / n,
                          1000 * wall / n))
        log.info("%s: front ends done", camera.name)
    results = {
        "palm": _reconstruct(palm, associate(palm, cameras, association), cameras, config),
        "holistic": holistic_hands3d(holistic, cameras),
    }
    landmarks = {name: t for name, (_, t) in ours.items()}
    bodies = {name: b for name, (b, _) in ours.items()}
    results["bodies"] = _reconstruct(landmarks, associate_with_bodies(landmarks, bodies, cameras, association,
                                                                      identity), cameras, config)
    if variants:
        landmarks = {name: t for name, (_, t) in ours_everywhere.items()}
        bodies = {name: b for name, (b, _) in ours_everywhere.items()}
        for policy in ("drop", "strict"):
            tracks = associate_with_bodies(landmarks, bodies, cameras, association,
                                           replace(identity, unanchored=policy))
            results[f"bodies, palm detector below max_persons, unanchored {policy}"] = _reconstruct(
                landmarks, tracks, cameras, config)
    scores = pd.DataFrame({name: score_hands(table, reference, metric) for name, table in results.items()}).T
    cost_table = pd.DataFrame(costs, columns=["front_end", "camera", "frames", "cpu_ms", "wall_ms"])
    return scores, cost_table, results
