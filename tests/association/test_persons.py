"""Identity from the bodies: person, side and hand_id of body-anchored detections; unanchored ones dropped or
kept only on overwhelming evidence; sessions without bodies associated exactly as before."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from hands3d.association.associate import AssociationParams, associate
from hands3d.association.body_tracks import associate_with_bodies
from hands3d.association.persons import BodyIdentityParams, body_persons
from hands3d.body_skeleton import MIRROR, N_BODY_LANDMARKS, WRISTS
from hands3d.geometry.projection import project
from hands3d.io.tables import conform, empty_table

from fixtures import TEMPLATE_HAND, body_at, hand_points, landmarks_from_hands, ring_rig

N_FRAMES = 12


def _hand(body: np.ndarray, side: str) -> np.ndarray:
    """(21, 3) a hand hanging at the body's wrist (the template is a right hand; a left one is its mirror)."""
    template = TEMPLATE_HAND * np.array([1.0, 1.0, 1.0] if side == "Right" else [-1.0, 1.0, 1.0])
    down = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], dtype=float)  # fingers pointing down
    return template @ down.T + body[WRISTS[side]]


def _rows(frame, detection, uv, body, body_side, label="Right"):
    return pd.DataFrame({"frame": frame, "detection": detection, "landmark": np.arange(21), "x": uv[:, 0],
                         "y": uv[:, 1], "z": 0.0, "wx": np.nan, "wy": np.nan, "wz": np.nan, "handedness": label,
                         "handedness_score": 0.9, "body": body, "body_side": body_side})


@pytest.fixture(scope="module")
def session():
    """One person walking past four cameras; camera 3 labels the body the other way round (from behind); in
    frame 5 camera 4's left-hand detection is another object; a foot-like detection at the left ankle in
    cameras 1 and 2, no body leading to it."""
    rig = ring_rig(4)
    bodies = {c.name: [] for c in rig}
    landmarks = {c.name: [] for c in rig}
    truth = []
    for f in range(N_FRAMES):
        body = body_at((-300 + 40 * f, 0, 0), turn=0.05 * f)
        for v, camera in enumerate(rig):
            swap = v == 2
            seen = project(body, camera)[MIRROR] if swap else project(body, camera)
            bodies[camera.name].append(pd.DataFrame({
                "frame": f, "body": 0, "landmark": np.arange(N_BODY_LANDMARKS), "x": seen[:, 0], "y": seen[:, 1],
                "z": 0.0, "visibility": 1.0, "wx": 0.0, "wy": 0.0, "wz": 0.0}))
            for d, side in enumerate(("Left", "Right")):
                uv = project(_hand(body, side), camera)
                if v == 3 and f == 5 and side == "Left":
                    uv = uv + 300.0
                labelled = {"Left": "Right", "Right": "Left"}[side] if swap else side
                landmarks[camera.name].append(_rows(f, d, uv, 0, labelled))
            if v in (0, 1):
                foot = project(hand_points(body[27] + np.array([0, 60, -60])), camera)
                landmarks[camera.name].append(_rows(f, 2, foot, -1, ""))
        truth.append(body)
    return (rig, {n: pd.concat(t, ignore_index=True) for n, t in bodies.items()},
            {n: conform(pd.concat(t, ignore_index=True), "landmarks") for n, t in landmarks.items()}, truth)


def test_persons_and_their_views(session):
    rig, bodies, _, truth = session
    persons = body_persons(bodies, rig, BodyIdentityParams())
    assert persons.n_persons == 1 and set(persons.person.values()) == {0}
    assert persons.swapped[:, 2].all() and not persons.swapped[:, [0, 1, 3]].any()
    np.testing.assert_allclose(persons.points, np.stack(truth), atol=1e-3)


def test_hands_get_person_side_and_a_stable_id_from_the_body(session):
    rig, bodies, landmarks, _ = session
    tracks = associate_with_bodies(landmarks, bodies, rig, AssociationParams(), BodyIdentityParams())
    assert set(tracks["person"]) == {0}
    by_id = tracks.groupby("hand_id")["side"].agg(set).to_dict()
    assert by_id == {0: {"Left"}, 1: {"Right"}}  # camera 3's swapped labels are corrected by its body
    assert (tracks["detection"] < 2).all()  # the foot-like detection belongs to no body: dropped
    # every view of every hand-frame, but camera 4's wrong detection of frame 5
    assert len(tracks) == N_FRAMES * 2 * 4 - 1
    wrong = tracks[(tracks["frame"] == 5) & (tracks["camera"] == "cam04") & (tracks["hand_id"] == 0)]
    assert wrong.empty
    assert list(tracks.columns) == ["frame", "camera", "detection", "hand_id", "person", "side"]


def test_strict_keeps_no_track_that_lies_on_a_leg(session):
    rig, bodies, landmarks, _ = session
    loose = BodyIdentityParams(unanchored="strict", strict_min_frames=3, strict_min_views=2)
    tracks = associate_with_bodies(landmarks, bodies, rig, AssociationParams(min_track_frames=3), loose)
    assert (tracks["detection"] < 2).all()  # seen by two views, but 60-90 mm from the ankle
    # far from every body, a strict track with enough frames and views stays, with person -1
    far = {name: table.copy() for name, table in landmarks.items()}
    for v, camera in enumerate(rig[:2]):
        extra = [_rows(f, 3, project(hand_points(np.array([1500.0, 1500.0, 900.0])), camera), -1, "")
                 for f in range(N_FRAMES)]
        far[camera.name] = conform(pd.concat([far[camera.name]] + extra, ignore_index=True), "landmarks")
    tracks = associate_with_bodies(far, bodies, rig, AssociationParams(min_track_frames=3), loose)
    kept = tracks[tracks["detection"] == 3]
    assert set(kept["person"]) == {-1} and set(kept["hand_id"]) == {2} and len(kept) == 2 * N_FRAMES
    tracks = associate_with_bodies(far, bodies, rig, AssociationParams(min_track_frames=3),
                                   BodyIdentityParams(unanchored="strict", strict_min_frames=3))  # needs 3 views
    assert (tracks["detection"] < 2).all()


def test_without_bodies_the_association_is_the_geometric_one(rig):
    hands = {f: [hand_points([0, 150, 1300], 0.1 * f), hand_points([250, 100, 1350], -0.2)] for f in range(10)}
    landmarks = {c.name: landmarks_from_hands(hands, c, noise_px=0.5, seed=k) for k, c in enumerate(rig)}
    no_bodies = {c.name: empty_table("bodies") for c in rig}
    expected = associate(landmarks, rig, AssociationParams())
    got = associate_with_bodies(landmarks, no_bodies, rig, AssociationParams(), BodyIdentityParams())
    assert len(expected) > 0
    pd.testing.assert_frame_equal(got, expected)
    # a body in one camera only identifies nobody: still the geometric association
    one = dict(no_bodies)
    one[rig[0].name] = pd.DataFrame({"frame": 0, "body": 0, "landmark": np.arange(N_BODY_LANDMARKS), "x": 100.0,
                                     "y": 100.0, "z": 0.0, "visibility": 1.0, "wx": 0.0, "wy": 0.0, "wz": 0.0})
    pd.testing.assert_frame_equal(associate_with_bodies(landmarks, one, rig, AssociationParams(),
                                                        BodyIdentityParams()), expected)


def test_bad_setting_is_named():
    with pytest.raises(ValueError, match="unanchored"):
        BodyIdentityParams(unanchored="keep")
