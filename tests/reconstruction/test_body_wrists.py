"""One-view hands at a body's wrist: the persons' wrists per view, the wrist triangulated with them, and a hand
that one camera sees for the whole session placed at its body's depth (mono.from_body), against exact
projections of known hands and bodies."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from hands3d.association.associate import AssociationParams
from hands3d.association.body_tracks import associate_with_bodies
from hands3d.association.persons import BodyIdentityParams, persons_tables
from hands3d.body_skeleton import MIRROR, N_BODY_LANDMARKS, WRISTS
from hands3d.geometry.projection import project
from hands3d.io.tables import check_schema, conform
from hands3d.reconstruction.body_wrists import at_body_depth, wrist_from_bodies
from hands3d.reconstruction.params import MonoParams, ReconstructionParams
from hands3d.reconstruction.pipeline import reconstruct_session

from fixtures import TEMPLATE_HAND, body_at, ring_rig

N_FRAMES = 40
SWAPPED_VIEW = 2  # this camera labels the body the other way round (from behind)


def _hand(body: np.ndarray, side: str, size: float = 1.0) -> np.ndarray:
    """(21, 3) a hand of `size` times the template hanging at the body's wrist (a left hand is the mirror)."""
    template = size * TEMPLATE_HAND * np.array([1.0, 1.0, 1.0] if side == "Right" else [-1.0, 1.0, 1.0])
    down = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], dtype=float)
    return template @ down.T + body[WRISTS[side]]


def _session(right_size: float = 1.0):
    """One person walking past four cameras, both hands seen by all; returns rig, bodies, landmarks, truth
    {(frame, side): (21, 3)}. The right hand is `right_size` times the left."""
    rig = ring_rig(4)
    bodies = {c.name: [] for c in rig}
    landmarks = {c.name: [] for c in rig}
    truth = {}
    for f in range(N_FRAMES):
        body = body_at((-400 + 20 * f, 0, 0), turn=0.03 * f)
        for v, camera in enumerate(rig):
            swap = v == SWAPPED_VIEW
            seen = project(body, camera)[MIRROR] if swap else project(body, camera)
            bodies[camera.name].append(pd.DataFrame({
                "frame": f, "body": 0, "landmark": np.arange(N_BODY_LANDMARKS), "x": seen[:, 0], "y": seen[:, 1],
                "z": 0.0, "visibility": 1.0, "wx": 0.0, "wy": 0.0, "wz": 0.0}))
            for d, side in enumerate(("Left", "Right")):
                hand = _hand(body, side, right_size if side == "Right" else 1.0)
                truth[(f, side)] = hand
                uv = project(hand, camera)
                depth = camera.to_camera(hand)[:, 2]  # MediaPipe's z: relative depth on the scale of x / width
                z = (depth - depth[0]) / depth[0] * camera.K[0, 0] / camera.image_size[0]
                labelled = {"Left": "Right", "Right": "Left"}[side] if swap else side
                landmarks[camera.name].append(pd.DataFrame({
                    "frame": f, "detection": d, "landmark": np.arange(21), "x": uv[:, 0], "y": uv[:, 1], "z": z,
                    "wx": np.nan, "wy": np.nan, "wz": np.nan,  # Holistic's hands: no world landmarks
                    "handedness": labelled, "handedness_score": 0.95, "body": 0, "body_side": labelled}))
    return (rig, {n: pd.concat(t, ignore_index=True) for n, t in bodies.items()},
            {n: conform(pd.concat(t, ignore_index=True), "landmarks") for n, t in landmarks.items()}, truth)


def body_wrists(bodies, rig):
    """The body_wrists table of the persons stage."""
    return persons_tables(bodies, rig, BodyIdentityParams())[1]


@pytest.fixture(scope="module")
def session():
    return _session()


def test_every_view_lists_the_persons_wrists_with_its_sides_as_the_views_agree(session):
    rig, bodies, _, truth = session
    wrists = body_wrists(bodies, rig)
    check_schema(wrists, "body_wrists")
    assert len(wrists) == N_FRAMES * 4 * 2 and set(wrists["person"]) == {0}
    names = {c.name: c for c in rig}
    for (frame, side, camera), row in wrists.set_index(["frame", "side", "camera"]).iterrows():
        expected = project(truth[(frame, side)][:1], names[camera])[0]  # the hand's wrist is the body's
        np.testing.assert_allclose(row[["x", "y"]].to_numpy(float), expected, atol=1e-6)


def test_a_wrist_the_body_pose_barely_sees_is_not_listed(session):
    rig, bodies, _, _ = session
    name = rig[1].name
    dimmed = dict(bodies)
    table = bodies[name].copy()
    table.loc[(table["frame"] == 3) & (table["landmark"] == WRISTS["Left"]), "visibility"] = 0.1
    dimmed[name] = table
    wrists = body_wrists(dimmed, rig)
    gone = wrists[(wrists["frame"] == 3) & (wrists["camera"] == name)]
    assert list(gone["side"]) == ["Right"]
    assert len(wrists) == N_FRAMES * 4 * 2 - 1


def test_wrist_from_bodies_is_exact_and_its_sigma_is_the_spread_under_noise():
    rig = ring_rig(4)
    wrist = np.array([150.0, -80.0, 1000.0])
    n = 2000
    hand_px = np.repeat(project(wrist[None], rig[0]), n, axis=0)
    body_px = np.full((n, 4, 2), np.nan)
    body_px[:, 1] = project(wrist[None], rig[1])[0]
    view = np.zeros(n, dtype=int)
    exact, sigma = wrist_from_bodies(hand_px, body_px, view, rig, sigma_px=10.0, gate_px=None)
    np.testing.assert_allclose(exact, np.repeat(wrist[None], n, axis=0), atol=1e-6)
    _, sigma_half = wrist_from_bodies(hand_px[:1], body_px[:1], view[:1], rig, sigma_px=5.0, gate_px=None)
    np.testing.assert_allclose(sigma_half[0], 0.5 * sigma[0], rtol=1e-9)
    # Gaussian noise of 10 px in both views: the spread of the depth along camera 1's ray is the stated sigma
    rng = np.random.default_rng(3)
    noisy, _ = wrist_from_bodies(hand_px + rng.normal(0, 10.0, (n, 2)), body_px + rng.normal(0, 10.0, (n, 4, 2)),
                                 view, rig, sigma_px=10.0, gate_px=None)
    ray = (wrist - rig[0].center) / np.linalg.norm(wrist - rig[0].center)
    along = (noisy - wrist) @ ray
    assert 0.85 < np.std(along) / sigma[0] < 1.15
    # no other view: nothing; a body wrist 150 px away from the hand's ray: beyond the gate
    none, _ = wrist_from_bodies(hand_px[:1], np.full((1, 4, 2), np.nan), view[:1], rig, 10.0, None)
    assert np.isnan(none).all()
    far = body_px[:1].copy()
    far[0, 1, 0] += 150.0
    gated, gated_sigma = wrist_from_bodies(hand_px[:1], far, view[:1], rig, 10.0, gate_px=20.0)
    assert np.isnan(gated).all() and np.isnan(gated_sigma).all()
    assert np.isfinite(wrist_from_bodies(hand_px[:1], far, view[:1], rig, 10.0, gate_px=None)[0]).all()


def _one_view_left_hand(rig, bodies, landmarks):
    """The tracks with the left hand's detections in every camera but the first removed, and the body wrists
    without that hand's in the cameras that saw it (the other cameras' pose still places the wrist)."""
    tracks = associate_with_bodies(landmarks, bodies, rig, AssociationParams(), BodyIdentityParams())
    left = tracks["side"] == "Left"
    tracks = tracks[~left | (tracks["camera"] == rig[0].name)].reset_index(drop=True)
    wrists = body_wrists(bodies, rig)
    wrists = wrists[~((wrists["side"] == "Left") & wrists["camera"].isin([rig[1].name, rig[3].name]))]
    return tracks, int(tracks.loc[tracks["side"] == "Left", "hand_id"].iloc[0]), wrists


def _wrist_errors(hands3d, hand_id, truth, camera):
    """Per frame, the hidden hand's wrist error along the camera's ray (mm) and its stated sigma."""
    rows = hands3d[(hands3d["hand_id"] == hand_id) & (hands3d["landmark"] == 0)]
    true = np.stack([truth[(f, "Left")][0] for f in rows["frame"]])
    got = rows[["X", "Y", "Z"]].to_numpy()
    ray = (true - camera.center) / np.linalg.norm(true - camera.center, axis=1, keepdims=True)
    return np.einsum("ri,ri->r", got - true, ray), rows["depth_sigma_mm"].to_numpy(), rows["method"].to_numpy()


@pytest.mark.parametrize("right_size", [1.0, 1.15])
def test_a_hand_one_camera_sees_all_session_is_placed_at_its_body_wrist(right_size):
    rig, bodies, landmarks, truth = _session(right_size)
    tracks, hand_id, wrists = _one_view_left_hand(rig, bodies, landmarks)
    params = replace(ReconstructionParams(), smoothing=replace(ReconstructionParams().smoothing, enabled=False))
    # without bodies nothing places it: never in stereo, no world landmarks for the size's start
    without = reconstruct_session(landmarks, tracks, rig, params).hands3d
    assert (without["hand_id"] == hand_id).sum() == 0
    result = reconstruct_session(landmarks, tracks, rig, params, wrists).hands3d
    along, sigma, method = _wrist_errors(result, hand_id, truth, rig[0])
    assert len(along) == N_FRAMES and set(method) == {"mono"}  # every frame camera 1 saw
    depth = np.linalg.norm(truth[(0, "Left")][0] - rig[0].center)
    if right_size == 1.0:
        # the person's other hand gives the exact size, the body the exact wrist: the depth is exact
        assert np.abs(along).max() < 1.0
    else:
        # the size from the other hand is 15 % too large (the hand put ~15 % too far); the body's wrist,
        # stated more certain than that size, keeps the depth within a fifth of that error
        assert np.median(along) < 0.03 * depth
        assert np.abs(along).max() < 0.2 * 0.15 * depth
    assert (sigma > 0).all() and (sigma < 0.08 * depth).all()  # well below the size's own (13 % of the distance)
    # off: as without bodies
    off = replace(params, mono=replace(params.mono, from_body=False))
    assert (reconstruct_session(landmarks, tracks, rig, off, wrists).hands3d["hand_id"] == hand_id).sum() == 0


def test_from_body_changes_nothing_without_bodies_or_persons(session):
    rig, bodies, landmarks, _ = session
    tracks, _, _ = _one_view_left_hand(rig, bodies, landmarks)
    empty = body_wrists({c.name: bodies[c.name].iloc[:0] for c in rig}, rig)
    assert empty.empty
    check_schema(empty, "body_wrists")
    a = reconstruct_session(landmarks, tracks, rig, ReconstructionParams()).hands3d
    b = reconstruct_session(landmarks, tracks, rig, ReconstructionParams(), empty).hands3d
    pd.testing.assert_frame_equal(a, b)


def test_mono_params_reject_a_bad_body_wrist_setting():
    with pytest.raises(ValueError, match="body_wrist_sigma_px"):
        MonoParams(body_wrist_sigma_px=0.0)
    with pytest.raises(ValueError, match="body_wrist_gate_px"):
        MonoParams(body_wrist_gate_px=-1.0)


def test_at_body_depth_moves_a_hand_along_its_rays_by_the_weighted_depths():
    rig = ring_rig(2)
    camera = rig[0]
    centre = camera.center
    ray = (np.array([0.0, 0.0, 900.0]) - centre) / np.linalg.norm(np.array([0.0, 0.0, 900.0]) - centre)
    hand = centre + 2000.0 * ray + TEMPLATE_HAND  # placed from its size 2000 mm out, wrist first
    points = hand[None]
    wrist_at = centre + 2600.0 * ray  # the body says 2600 mm
    size_sigma, body_sigma = np.array([300.0]), np.array([100.0])
    moved, sigma, ok = at_body_depth(points, size_sigma, wrist_at[None], body_sigma, np.array([0]), rig)
    expected = (2000.0 / 300.0 ** 2 + 2600.0 / 100.0 ** 2) / (1 / 300.0 ** 2 + 1 / 100.0 ** 2)
    assert ok[0] and np.isclose(np.linalg.norm(moved[0, 0] - centre), expected)
    np.testing.assert_allclose(sigma, 1.0 / np.sqrt(1 / 300.0 ** 2 + 1 / 100.0 ** 2))
    # scaled about the camera centre: every landmark stays on its ray (the image is unchanged)
    np.testing.assert_allclose(project(moved[0], camera), project(hand, camera), atol=1e-6)
    # no body wrist, or one behind the camera: returned as it was, not moved
    for wrist in (np.full((1, 3), np.nan), (centre - 500.0 * ray)[None]):
        same, same_sigma, moved_flag = at_body_depth(points, size_sigma, wrist, body_sigma, np.array([0]), rig)
        assert not moved_flag[0] and np.array_equal(same, points) and same_sigma[0] == size_sigma[0]
