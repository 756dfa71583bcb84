"""One-view hands far from stereo: depth from the hand's size, where the size comes from, the pipeline step."""

from __future__ import annotations

import numpy as np
import pandas as pd

from hands3d.geometry.projection import project
from hands3d.io.tables import conform
from hands3d.reconstruction.mediapipe_shape import rays_through_centres
from hands3d.reconstruction.mono_size import SIZE_SOURCES, fit_from_size, hand_sizes
from hands3d.reconstruction.params import MonoParams, ReconstructionParams
from hands3d.reconstruction.pipeline import reconstruct_session
from hands3d.skeleton import LINKS, N_LANDMARKS, link_lengths

from fixtures import hand_pose, udiva_like_rig

CAMERAS = udiva_like_rig()


def _hands(n: int, seed: int) -> np.ndarray:
    """(n, 21, 3) right hands in front of both cameras of the rig, various poses (world, mm)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        wrist = np.array([rng.uniform(-150, 150), rng.uniform(-60, 80), rng.uniform(1150, 1450)])
        pointing = np.array([rng.uniform(-1, 1), rng.uniform(-0.3, 0.3), rng.uniform(-1, 0.2)])
        out.append(hand_pose("Right", wrist, pointing, curl=rng.uniform(0.0, 0.5), roll=rng.uniform(-0.6, 0.6)))
    return np.stack(out)


def _mediapipe_world(points: np.ndarray, camera, scale: float = 1.0) -> np.ndarray:
    """(H, 21, 3) world landmarks as MediaPipe gives them (metres, about the hand's centre, axes of a camera looking
    straight at the hand), of a hand `scale` times the true size."""
    pixels = project(points, camera)
    in_camera = camera.to_camera(points)
    centred = in_camera - in_camera.mean(axis=1, keepdims=True)
    rot = rays_through_centres(pixels, camera)  # optical axis -> ray; MediaPipe's frame is the ray's
    return scale * np.einsum("hyx,hly->hlx", rot, centred) / 1000.0


def test_a_hand_of_known_size_gets_its_exact_depth_from_one_view_even_when_mediapipe_misjudges_its_size():
    truth = _hands(40, 0)
    camera = CAMERAS[0]
    m = len(truth)
    pixels = np.full((m, N_LANDMARKS, 2, 2), np.nan)
    pixels[:, :, 0] = project(truth, camera)
    weights = np.zeros((m, 2))
    weights[:, 0] = 1.0
    world = _mediapipe_world(truth, camera, scale=0.85)  # MediaPipe: 15 % too small, so the start is too near
    lengths = link_lengths(truth, LINKS)
    params = ReconstructionParams()
    points, sigma = fit_from_size(pixels, weights, world, lengths, np.zeros(m, int), np.zeros(m, int), CAMERAS,
                                  params)
    depth_error = camera.to_camera(points)[..., 2].mean(axis=1) - camera.to_camera(truth)[..., 2].mean(axis=1)
    assert np.abs(depth_error).max() < 0.5  # mm, at 1.2-1.5 m
    assert np.linalg.norm(points - truth, axis=-1).max() < 1.0
    # stated: the size's own 7 % dominates the noise term at this distance
    expected = params.mono.size_sigma_track * np.linalg.norm(camera.to_camera(points).mean(axis=1), axis=1)
    assert np.all(sigma >= expected) and np.all(sigma < 1.3 * expected)


def test_the_size_comes_from_the_track_then_the_persons_other_hand_then_the_session_then_mediapipe():
    keys = pd.DataFrame({"frame": [0, 0, 0, 0, 1], "hand_id": [0, 1, 2, 3, 4], "person": [0, 0, 1, 1, 2],
                         "side": ["Left", "Right", "Left", "Right", "Left"]})
    own, other = np.full(len(LINKS), 80.0), np.full(len(LINKS), 70.0)
    world = np.full((5, N_LANDMARKS, 2, 3), np.nan)
    world[4, :, 1] = _mediapipe_world(_hands(1, 3), CAMERAS[1])[0]
    lengths, source = hand_sizes(keys, {0: own, 2: other}, world)
    assert [SIZE_SOURCES[s] for s in source] == ["track", "person", "track", "person", "session"]
    np.testing.assert_array_equal(lengths[1], own)  # person 0's other hand
    np.testing.assert_array_equal(lengths[3], other)
    np.testing.assert_array_equal(lengths[4], np.median(np.stack([own, other]), axis=0))
    lengths, source = hand_sizes(keys.iloc[[4]], {}, world[[4]])  # no stereo hand in the session at all
    assert SIZE_SOURCES[source[0]] == "mediapipe"
    np.testing.assert_allclose(lengths[0], link_lengths(world[4, :, 1] * 1000.0, LINKS))


def _table(points: np.ndarray, camera, hand_frames: range, world_scale: float) -> pd.DataFrame:
    uv = project(points, camera)
    world = _mediapipe_world(points, camera, world_scale)
    rows = [pd.DataFrame({"frame": f, "detection": 0, "landmark": np.arange(21), "x": uv[f, :, 0], "y": uv[f, :, 1],
                          "z": 0.0, "wx": world[f, :, 0], "wy": world[f, :, 1], "wz": world[f, :, 2],
                          "handedness": "Right", "handedness_score": 0.9}) for f in hand_frames]
    return conform(pd.concat(rows, ignore_index=True), "landmarks")


def _moving_hand(n: int) -> np.ndarray:
    """(n, 21, 3) a right hand moving slowly (a few mm per frame) and turning in front of the rig."""
    t = np.linspace(0.0, 1.0, n)
    return np.stack([hand_pose("Right", np.array([-100.0 + 80.0 * s, 20.0 * np.sin(3 * s), 1250.0 + 60.0 * s]),
                               np.array([np.cos(s), 0.1, -0.6 + 0.3 * s]), curl=0.2 + 0.2 * s, roll=0.3 * s)
                     for s in t])


def test_a_hand_never_seen_in_stereo_gets_3d_from_its_size_and_none_without_it():
    n = 30
    left = _moving_hand(n)  # person 0's stereo hand: its size is the one-view hand's
    right = left + np.array([180.0, 0.0, 40.0])  # the same hand's shape beside it, seen by camera 1 only
    landmarks = {}
    for camera in CAMERAS:
        table = _table(left, camera, range(n), 1.0)
        if camera is CAMERAS[0]:
            extra = _table(right, camera, range(n), 0.9).assign(detection=1)
            table = conform(pd.concat([table, extra], ignore_index=True), "landmarks")
        landmarks[camera.name] = table
    rows = [(f, c.name, 0, 0, 0, "Left") for f in range(n) for c in CAMERAS]
    rows += [(f, CAMERAS[0].name, 1, 1, 0, "Right") for f in range(n)]
    tracks = pd.DataFrame(rows, columns=["frame", "camera", "detection", "hand_id", "person", "side"])
    on = ReconstructionParams(mono=MonoParams(from_size=True))
    result = reconstruct_session(landmarks, tracks, CAMERAS, on)
    one_view = result.hands3d[(result.hands3d["hand_id"] == 1)]
    assert set(one_view["method"]) == {"mono"} and one_view["frame"].nunique() == n
    got = one_view.sort_values(["frame", "landmark"])[["X", "Y", "Z"]].to_numpy().reshape(n, 21, 3)
    assert np.abs(got - right).max() < 3.0  # mm at 1.3 m: exact projections, the person's other hand's exact size
    assert (one_view["depth_sigma_mm"] > 0.05 * 1300).all()  # the person's hand: 8 % of the distance
    off = ReconstructionParams()  # the default: off
    result = reconstruct_session(landmarks, tracks, CAMERAS, off)
    assert (result.hands3d["hand_id"] == 1).sum() == 0
