"""MediaPipe hand landmarks: the handedness convention, the settings, the tiles, and a real MediaPipe run."""

from __future__ import annotations

import numpy as np
import pytest

from hands3d.detection.hands import LandmarkParams, correct_handedness


def test_handedness_is_swapped_for_ordinary_cameras_only():
    assert correct_handedness("Left", mirrored=False) == "Right"
    assert correct_handedness("Right", mirrored=False) == "Left"
    assert correct_handedness("Left", mirrored=True) == "Left"


def test_unknown_landmark_setting_is_rejected():
    with pytest.raises(ValueError, match="max_hands"):
        LandmarkParams.from_dict({"max_hands": 2})


def test_tiles_cover_the_frame_and_overlap_by_the_asked_width():
    from hands3d.detection.hands import tile_boxes

    assert tile_boxes(1280, 720, 1, 0.25) == [(0, 0, 1280, 720)]
    assert tile_boxes(1280, 720, 2, 0.25) == [(0, 0, 800, 720), (480, 0, 800, 720)]
    boxes = tile_boxes(1920, 1080, 3, 0.2)
    assert boxes[0][0] == 0 and boxes[-1][0] + boxes[-1][2] == 1920  # frame border to frame border
    shared = [a[0] + a[2] - b[0] for a, b in zip(boxes, boxes[1:])]
    assert all(abs(s - 0.2 * 1920) <= 2 for s in shared)
    with pytest.raises(ValueError, match="tiles"):
        LandmarkParams(tiles=0)
    with pytest.raises(ValueError, match="tile_overlap"):
        LandmarkParams(tile_overlap=1.0)


def _detection(x0: float, y0: float, score: float) -> dict:
    """One hand's columns: 21 landmarks on a 100 px palm (wrist at (x0, y0), middle MCP 100 px above)."""
    offsets = np.linspace(0.0, 100.0, 21)
    x = x0 + np.sin(offsets) * 20.0
    y = y0 - offsets
    y[9] = y0 - 100.0
    x[9] = x0
    return {"frame": np.zeros(21, np.int32), "detection": np.zeros(21, np.int8), "landmark": np.arange(21),
            "x": x, "y": y, "handedness_score": np.full(21, score)}


def test_tile_detections_drop_cut_hands_and_keep_a_hand_seen_twice_once():
    from hands3d.detection.hands import merge_tile_detections, tile_boxes

    boxes = tile_boxes(1280, 720, 2, 0.25)  # (0..800) and (480..1280)
    whole_in_both = [_detection(600, 400, 0.9), _detection(603, 402, 0.95)]  # in the overlap, found twice
    cut = _detection(790, 300, 0.99)  # touches the inner edge of tile 0 at x = 800
    whole_right = _detection(1000, 300, 0.8)  # the same hand as `cut`? no: elsewhere, tile 1
    at_border = _detection(5, 500, 0.7)  # touches the frame's border, not an inner edge: kept
    detections = [*whole_in_both, cut, whole_right, at_border]
    params = LandmarkParams()
    kept = merge_tile_detections(detections, [0, 1, 0, 1, 0], boxes, 1280, params)
    assert [float(d["handedness_score"][0]) for d in kept] == [0.95, 0.8, 0.7]  # best first, duplicate gone
    # the left tile's inner edge is at x = 800 - margin; tile 1's at x = 480 + margin
    assert merge_tile_detections([_detection(470, 300, 0.9)], [1], boxes, 1280, params) == []
    assert len(merge_tile_detections([_detection(470, 300, 0.9)], [0], boxes, 1280, params)) == 1


def _fit(dx: float, turned: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """One hand's (21, 2) pixels on a 100 px palm, shifted by `dx` px, and its (21, 3) world landmarks (the same
    shape for every fit; `turned`: the hand turned by 90 degrees about the viewing axis)."""
    rng = np.random.default_rng(3)
    world = rng.normal(0.0, 0.03, (21, 3))
    world[9] = world[0] + (0.0, -0.09, 0.0)
    if turned:
        world = world @ np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]).T
    pixels = np.stack([600.0 + dx + np.linspace(-40, 40, 21), 400.0 - np.linspace(0, 100, 21)], axis=-1)
    pixels[0], pixels[9] = (600.0 + dx, 400.0), (600.0 + dx, 300.0)  # palm: 100 px
    return pixels, world


@pytest.mark.parametrize("dx, turned, max_palms, agreement, second_is_duplicate", [
    (30.0, True, 0.75, 0.5, True),     # within half a palm: one hand, whatever the world landmarks say
    (60.0, False, 0.75, 0.5, True),    # 0.6 palm apart, the same shape turned the same way: one hand twice
    (60.0, True, 0.75, 0.5, False),    # 0.6 palm apart, turned apart: two touching hands
    (60.0, False, 0.75, None, False),  # ... without the world test: only within half a palm
    (90.0, False, 0.75, 0.5, False),   # 0.9 palm apart: beyond the limit
    (90.0, False, 1.0, 0.5, True),     # ... within a wider one
])
def test_duplicate_fits_are_one_hand_fitted_twice(dx, turned, max_palms, agreement, second_is_duplicate):
    from hands3d.detection.hands import duplicate_fits

    first, world_first = _fit(0.0)
    second, world_second = _fit(dx, turned)
    pixels, world = np.stack([second, first]), np.stack([world_second, world_first])
    duplicate = duplicate_fits(pixels, world, np.array([0.7, 0.9]), max_palms, agreement)
    assert duplicate.tolist() == [second_is_duplicate, False]  # the higher score is kept
    duplicate = duplicate_fits(pixels, world, np.array([0.9, 0.7]), max_palms, agreement)
    assert duplicate.tolist() == [False, second_is_duplicate]


@pytest.mark.parametrize("dx, agreement", [(60.0, None), (90.0, 0.5)])
def test_the_candidates_own_palm_measures_the_distance(dx, agreement):
    from hands3d.detection.hands import duplicate_fits

    kept, world = _fit(0.0)
    kept[9] = (600.0, 200.0)  # its palm 200 px: the candidate lies within half (0.75) of that, not of its own 100 px
    candidate, _ = _fit(dx)
    duplicate = duplicate_fits(np.stack([kept, candidate]), np.stack([world, world]), np.array([0.9, 0.7]), 0.75,
                               agreement)
    assert duplicate.tolist() == [False, False]


def test_a_fit_is_a_duplicate_of_a_kept_fit_only():
    from hands3d.detection.hands import duplicate_fits

    # 0 and 2 lie 0.8 palm apart; 1, between them, is a duplicate of 0 and so does not remove 2
    pixels = np.stack([_fit(0.0)[0], _fit(40.0)[0], _fit(80.0)[0]])
    duplicate = duplicate_fits(pixels, np.full((3, 21, 3), np.nan), np.array([0.9, 0.8, 0.7]), 0.75, 0.5)
    assert duplicate.tolist() == [False, True, False]


class _FakeHands:
    """A MediaPipe Hands stand-in: every frame two hands (normalised centres (0.3, 0.5), (0.7, 0.5)), the second
    with the higher score; MediaPipe's labels "Left", "Right" (selfie convention)."""

    def __init__(self, duplicate: bool = False):
        self.duplicate = duplicate

    def process(self, rgb: np.ndarray):
        from types import SimpleNamespace as NS

        def hand(cx: float, cy: float):
            points = np.c_[cx + np.linspace(-0.02, 0.02, 21), cy - np.linspace(0.0, 0.1, 21), np.linspace(0, .01, 21)]
            return NS(landmark=[NS(x=x, y=y, z=z) for x, y, z in points])

        centres = [(0.3, 0.5), (0.7, 0.5)] + ([(0.705, 0.5)] if self.duplicate else [])
        labels = [("Left", 0.6), ("Right", 0.9), ("Right", 0.8)][:len(centres)]
        return NS(multi_hand_landmarks=[hand(*c) for c in centres],
                  multi_hand_world_landmarks=[hand(0.0, 0.0) for _ in centres],
                  multi_handedness=[NS(classification=[NS(label=lab, score=sc)]) for lab, sc in labels])


def test_one_tile_keeps_the_frames_pixels_and_numbers_detections_best_first():
    from hands3d.detection.hands import _tiled_frame_rows, tile_boxes

    bgr = np.zeros((720, 1280, 3), np.uint8)
    params = LandmarkParams(tiles=1)
    rows = _tiled_frame_rows(7, bgr, [_FakeHands()], tile_boxes(1280, 720, 1, 0.25), params)
    assert rows["detection"][::21].tolist() == [0, 1]
    assert rows["handedness_score"][::21].tolist() == [0.9, 0.6]  # best first
    assert rows["handedness"][::21].tolist() == ["Left", "Right"]  # MediaPipe's selfie labels swapped
    np.testing.assert_allclose(rows["x"][:21], 1280 * (0.7 + np.linspace(-0.02, 0.02, 21)))
    np.testing.assert_allclose(rows["y"][:21], 720 * (0.5 - np.linspace(0.0, 0.1, 21)))
    np.testing.assert_allclose(rows["z"][:21], np.linspace(0, 0.01, 21))  # one tile: MediaPipe's z unscaled
    assert (rows["frame"] == 7).all()
    # a third fit 6 px from the second, the same shape: one hand fitted twice, the lower score dropped
    rows = _tiled_frame_rows(7, bgr, [_FakeHands(duplicate=True)], tile_boxes(1280, 720, 1, 0.25), params)
    assert rows["handedness_score"][::21].tolist() == [0.9, 0.6]


def test_duplicate_fits_without_world_landmarks_merge_within_half_a_palm_only():
    from hands3d.detection.hands import duplicate_fits

    pixels = np.stack([_fit(0.0)[0], _fit(60.0)[0], _fit(20.0)[0]])
    world = np.full((3, 21, 3), np.nan)
    assert duplicate_fits(pixels, world, np.array([0.9, 0.8, 0.7]), 0.75, 0.5).tolist() == [False, False, True]
    assert duplicate_fits(pixels[:1], world[:1], np.array([0.9]), 0.75, 0.5).tolist() == [False]


def test_duplicate_settings_out_of_range_are_refused():
    with pytest.raises(ValueError, match="duplicate_max_palms"):
        LandmarkParams(duplicate_max_palms=0.4)
    with pytest.raises(ValueError, match="duplicate_min_world_agreement"):
        LandmarkParams(duplicate_min_world_agreement=1.5)
    assert LandmarkParams(duplicate_min_world_agreement=None).duplicate_min_world_agreement is None


@pytest.mark.slow
def test_tiled_mediapipe_finds_the_rendered_hands_in_frame_pixels(tmp_path):
    pytest.importorskip("mediapipe")
    import pandas as pd

    from hands3d.detection.hands import extract_landmarks
    from hands3d.geometry.projection import project
    from hands3d.io.calibration import load_camera
    from hands3d.synthetic import synthesize_session

    synthesize_session(tmp_path, n_frames=6, seed=5)
    camera = load_camera(tmp_path / "FC2.yaml", "FC2")
    truth = pd.read_parquet(tmp_path / "ground_truth.parquet").sort_values(["frame", "person", "side", "landmark"])
    uv = project(truth[["X", "Y", "Z"]].to_numpy().reshape(-1, 21, 3), camera)  # (hands, 21, 2)
    frames = truth["frame"].to_numpy()[::21]
    table, facts = extract_landmarks(tmp_path / "FC2.mp4", LandmarkParams(tiles=2))
    assert facts["frames"] == 6
    placed = []
    for (frame, _), det in table.groupby(["frame", "detection"]):
        xy = det.sort_values("landmark")[["x", "y"]].to_numpy()
        errors = np.median(np.linalg.norm(uv[frames == frame] - xy, axis=-1), axis=-1)
        if errors.min() < 20.0:
            placed.append((int(frame), xy[:, 0].min()))
    assert {f for f, _ in placed} == set(range(6))  # well-placed hands in every frame, in the frame's pixels
    # a hand wholly right of x = 800 is only in the second tile (x 480-1280): its shift is right too
    assert sum(x_min > 800 for _, x_min in placed) >= 4
    assert table.groupby("frame")["detection"].nunique().max() <= 2 * 4
