"""Randomised scenarios: determinism, rig ranges, events (geometry in the cameras), rendering and outputs.

Development seeds only (0-999); seeds >= 1000 are the benchmark's reporting seeds.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from hands3d.geometry.projection import project
from hands3d.synthetic.scenario import (
    ANGLE_RANGE_DEG,
    DISTANCE_RANGE_MM,
    EVENT_KINDS,
    FOCAL_SCALE_RANGE,
    K1_RANGE,
    Event,
    Scenario,
    in_view,
    main,
    partner_of,
    sample_scenario,
)
from hands3d.synthetic.scene import HAND_KEYS, TABLE_HALF_MM, make_motion, make_rig
from hands3d.synthetic.session import SessionRenderer, ground_truth_table, scene_joints

N_FRAMES = 150
SEEDS = range(200)


@pytest.fixture(scope="module")
def scenarios() -> list[Scenario]:
    return [sample_scenario(seed, N_FRAMES) for seed in SEEDS]


def _motion(scenario: Scenario, cameras=("FC1", "FC2")):
    """Rig, scene motion and world joints (F, 21, 3) per hand of a scenario (no rendering)."""
    rig = make_rig(cameras, scenario.cameras)
    centres = np.stack([-R.T @ T for R, T in rig.scene_cameras])
    motion = make_motion(np.random.default_rng(scenario.seed), scenario.n_frames, 25.0, scenario.events,
                         scenario.motion_style(25.0), centres)
    return rig, motion, scene_joints(motion)


@pytest.fixture(scope="module")
def motions(scenarios) -> dict[int, tuple]:
    """seed -> (rig, motion, scene joints) of every scenario (FC1, FC2)."""
    return {s.seed: _motion(s) for s in scenarios}


def _peak(event) -> int:
    """A frame where the event's smooth window holds its full weight."""
    return (event.start + event.stop - 1) // 2


# ---------------------------------------------------------------------------------------- sampling


def test_same_seed_same_scenario_different_seeds_differ(scenarios):
    assert sample_scenario(7, N_FRAMES) == scenarios[7]
    assert sample_scenario(7, N_FRAMES).to_json() == scenarios[7].to_json()
    events = {s.events for s in scenarios}
    rigs = {s.cameras for s in scenarios}
    assert len(events) > 190 and len(rigs) == len(scenarios)
    # to_json is plain JSON
    text = json.dumps(scenarios[3].to_json())
    assert json.loads(text) == scenarios[3].to_json()


def test_every_rig_in_range_and_sees_every_resting_hand(scenarios):
    angles = np.array([s.camera_angle_deg() for s in scenarios])
    assert np.all((angles >= ANGLE_RANGE_DEG[0]) & (angles <= ANGLE_RANGE_DEG[1]))
    assert angles.min() < 40 and angles.max() > 110  # the whole range is used
    for s in scenarios:
        for place in s.cameras:
            assert DISTANCE_RANGE_MM[0] <= place.distance_mm <= DISTANCE_RANGE_MM[1]
            assert np.isclose(np.linalg.norm(place.position_mm() - np.asarray(place.look_at_mm)), place.distance_mm)
            scale = place.lens[0] / 1700.0
            assert FOCAL_SCALE_RANGE[0] <= scale <= FOCAL_SCALE_RANGE[1]
            assert K1_RANGE[0] <= place.lens[4] <= K1_RANGE[1]
    # the angle is the one between the optical axes of the rendered FC1 and FC2
    rig = make_rig(("FC1", "FC2"), scenarios[5].cameras)
    z2 = rig.cameras[1].R[2]  # FC2's optical axis in the world (= FC1) frame
    assert np.degrees(np.arccos(z2[2])) == pytest.approx(scenarios[5].camera_angle_deg(), abs=1e-6)


def test_every_event_kind_occurs_and_events_are_well_formed(scenarios):
    kinds = {e.kind for s in scenarios for e in s.events}
    assert kinds == set(EVENT_KINDS)
    for s in scenarios:
        busy = np.zeros((4, N_FRAMES), dtype=int)  # events per hand and frame (hidden aside)
        for e in s.events:
            assert 0 <= e.start < e.stop <= N_FRAMES and e.person in (0, 1)
            if e.kind == "hidden":
                assert (e.start, e.stop) == (0, N_FRAMES) and e.camera in (0, 1)
                continue
            if e.kind == "lean":
                hands = [(e.person, "Left"), (e.person, "Right")]
            elif e.kind == "leave":
                hands = [(e.person, e.side)]
            else:
                hands = [(e.person, e.side), partner_of(e.person, e.side)]
                assert e.camera in (0, 1)
            for key in hands:
                busy[HAND_KEYS.index(key), e.start:e.stop] += 1
        assert busy.max(initial=0) <= 1, s.events  # one event per hand at a time
        hidden = [(e.person, e.side) for e in s.events if e.kind == "hidden"]
        assert len(hidden) == len(set(hidden))  # a hand stays visible in the other camera
    # never all at once: at most two events run at any frame
    for s in scenarios:
        timed = [e for e in s.events if e.kind != "hidden"]
        running = [sum(e.start <= f < e.stop for e in timed) for f in range(N_FRAMES)]
        assert max(running, default=0) <= 2


# ---------------------------------------------------------------------------------------- events


def test_handover_close_in_one_camera_image_only(scenarios, motions):
    checked = 0
    for s in scenarios:
        handovers = [e for e in s.events if e.kind == "handover"]
        if not handovers:
            continue
        rig, _, joints = motions[s.seed]
        for e in handovers:
            f = _peak(e)
            a = rig.scene_to_world(joints[(e.person, e.side)][f, 0])
            b = rig.scene_to_world(joints[partner_of(e.person, e.side)][f, 0])
            near = np.linalg.norm(project(a, rig.cameras[e.camera]) - project(b, rig.cameras[e.camera]))
            far = np.linalg.norm(project(a, rig.cameras[1 - e.camera]) - project(b, rig.cameras[1 - e.camera]))
            assert near < 2.0, (s.seed, e)                     # the wrists overlap in this camera's image
            assert far > 20.0 and far > 10 * near, (s.seed, e)  # but not in the other's
            assert np.linalg.norm(a - b) == pytest.approx(90.0, abs=1.0)  # a few cm apart in 3D
            # the acting hand reached across the table centre
            assert -np.sign(joints[(e.person, e.side)][0, 0, 0]) * joints[(e.person, e.side)][f, 0, 0] > 50.0
            checked += 1
    assert checked >= 100


def test_touch_overlaps_the_two_hands_in_its_camera(scenarios, motions):
    checked = 0
    for s in scenarios:
        touches = [e for e in s.events if e.kind == "touch"]
        if not touches:
            continue
        rig, _, joints = motions[s.seed]
        for e in touches:
            f = _peak(e)
            palms = [rig.scene_to_world(joints[k][f, [0, 5, 9, 13, 17]].mean(axis=0))
                     for k in ((e.person, e.side), partner_of(e.person, e.side))]
            gap_px = np.linalg.norm(project(palms[0], rig.cameras[e.camera]) - project(palms[1], rig.cameras[e.camera]))
            assert gap_px < 80.0, (s.seed, e)  # palm centres within a palm's width in the image
            assert np.linalg.norm(palms[0] - palms[1]) < 100.0  # touching in 3D
            checked += 1
    assert checked >= 100


def test_leave_takes_the_hand_under_the_table_out_of_every_view(scenarios, motions):
    leaves, unseen = 0, 0
    for s in scenarios:
        events = [e for e in s.events if e.kind == "leave"]
        if not events:
            continue
        rig, _, joints = motions[s.seed]
        for e in events:
            hand = joints[(e.person, e.side)]
            f = _peak(e)
            assert hand[f, 0, 2] < -100.0 and np.all(np.abs(hand[f, 0, :2]) < TABLE_HALF_MM)  # under the top
            assert in_view(rig, hand[max(e.start - 1, 0)]).any() or e.start == 0  # seen before it leaves
            leaves += 1
            unseen += not in_view(rig, hand[f]).any()
    # the table top hides the whole hand from both cameras in nearly every rig (a far, low camera behind a
    # person can look under the table's edge: the person's body, which would block it, is not counted)
    assert leaves > 100 and unseen / leaves > 0.9


def test_hands_stay_mostly_inside_one_image_at_least(scenarios, motions):
    worst = 1.0
    for s in scenarios[:100]:
        rig, _, joints = motions[s.seed]
        for key in HAND_KEYS:
            away = np.zeros(N_FRAMES, dtype=bool)
            for e in s.events:
                if e.kind == "leave" and (e.person, e.side) == key:
                    away[e.start:e.stop] = True
            seen = in_view(rig, joints[key]).mean(axis=-1).max(axis=0)  # (F,) best camera's share of landmarks
            worst = min(worst, np.mean(seen[~away] >= 0.8))
    assert worst > 0.8  # every hand, outside its leave events, in 80 % of the frames at least


def test_lean_moves_torso_and_both_hands_towards_the_table_centre():
    s = next(sample_scenario(seed, N_FRAMES) for seed in SEEDS
             if any(e.kind == "lean" for e in sample_scenario(seed, N_FRAMES).events))
    e = next(e for e in s.events if e.kind == "lean")
    still = dataclasses.replace(s, events=tuple(x for x in s.events if x is not e))
    _, motion, joints = _motion(s)
    _, motion0, joints0 = _motion(still)
    f = _peak(e)
    towards = np.sign(-motion.torso_mm[e.person, 0])  # from the person's seat to the table centre, along X
    assert towards * motion.lean_mm[e.person, f, 0] == pytest.approx(s.lean_mm[e.person])
    assert 150.0 <= s.lean_mm[e.person] <= 250.0
    for side in ("Left", "Right"):
        shift = joints[(e.person, side)][f, 0] - joints0[(e.person, side)][f, 0]
        assert towards * shift[0] == pytest.approx(s.lean_mm[e.person])
    assert motion.leaning() == (e.person,) and motion0.leaning() == ()
    # the other person does not move
    for side in ("Left", "Right"):
        np.testing.assert_array_equal(joints[(1 - e.person, side)], joints0[(1 - e.person, side)])


# ---------------------------------------------------------------------------------------- rendering


def test_hidden_hand_and_its_forearm_are_not_drawn_in_its_camera_and_keep_their_ground_truth():
    base = sample_scenario(3, 2)
    key, camera = (0, "Right"), 1
    others = tuple(e for e in base.events if e.kind != "hidden")
    shown = dataclasses.replace(base, events=others)
    hidden = dataclasses.replace(base, events=others + (Event("hidden", 0, 2, *key, camera),))
    a = SessionRenderer(2, 3, scenario=shown)
    b = SessionRenderer(2, 3, scenario=hidden)
    pd_a, pd_b = ground_truth_table(a.motion, a.rig), ground_truth_table(b.motion, b.rig)
    assert pd_a.equals(pd_b)
    assert b.hidden_hands(camera) == {key} and b.hidden_hands(0) == set()
    # the other camera renders exactly the same
    assert np.array_equal(next(a.frames(0)), next(b.frames(0)))
    fa, fb = next(a.frames(camera)), next(b.frames(camera))
    uv = project(a.rig.scene_to_world(a.joints[key][0]), a.rig.cameras[camera])
    inside = (uv[:, 0] >= 0) & (uv[:, 0] < 1280) & (uv[:, 1] >= 0) & (uv[:, 1] < 720)
    assert inside.sum() >= 15  # the hand is in this view when drawn
    px = np.round(uv[inside]).astype(int)
    changed = np.abs(fa[px[:, 1], px[:, 0]].astype(int) - fb[px[:, 1], px[:, 0]].astype(int)).max(axis=1) > 12
    assert changed.mean() > 0.6  # most landmarks now show what was behind the hand
    # the forearm goes too (no handless sleeve for MediaPipe to find a hand on): changes only around hand and forearm
    elbow = project(a.rig.scene_to_world(a.motion.hands[key].elbow_mm[:1]), a.rig.cameras[camera])
    region = np.vstack([uv[inside], elbow])
    diff = np.abs(fa.astype(int) - fb.astype(int)).max(axis=2) > 12
    ys, xs = np.nonzero(diff)
    assert np.all((xs > region[:, 0].min() - 80) & (xs < region[:, 0].max() + 80))
    assert np.all((ys > region[:, 1].min() - 80) & (ys < region[:, 1].max() + 80))
    wrist = uv[0]
    halfway = np.round(wrist + 0.5 * (elbow[0] - wrist)).astype(int)  # the middle of the forearm, if in view
    if 0 <= halfway[0] < 1280 and 0 <= halfway[1] < 720:
        assert diff[max(halfway[1] - 3, 0):halfway[1] + 4, max(halfway[0] - 3, 0):halfway[0] + 4].any()


def test_a_camera_beyond_a_wall_sees_the_room_through_it():
    from hands3d.synthetic.scene import ROOM_HALF_MM, _room_hits, inside_room

    # seed 4 draws FC2 1.78 m from the table's centre along -X, beyond the wall at 1.75 m
    scenario = sample_scenario(4, 2)
    assert inside_room(scenario.cameras[0].position_mm()) and not inside_room(scenario.cameras[1].position_mm())
    renderer = SessionRenderer(2, 4, scenario=scenario)
    for camera in (0, 1):
        frame = next(renderer.frames(camera)).astype(np.float64)
        assert frame.std() > 30.0, camera  # table, persons and far walls; the wall's back alone had std 6.6
    # from beyond the -Y wall: a ray towards the table's centre hits the table, one along +Y the far wall, one
    # towards -X the -X wall: only the wall the camera stands behind is left out
    outside = np.array([0.0, -ROOM_HALF_MM - 200.0, 500.0])
    towards = -outside / np.linalg.norm(outside)
    sideways = np.array([-1.0, 0.5, 0.0]) / np.linalg.norm([-1.0, 0.5, 0.0])
    depth, which, _ = _room_hits(np.stack([towards, [0.0, 1.0, 0.0], sideways]), outside)
    assert which.tolist() == [0, 3, 4]
    assert depth.tolist() == pytest.approx([np.linalg.norm(outside), 2 * ROOM_HALF_MM + 200.0,
                                            ROOM_HALF_MM / abs(sideways[0])])
    # from inside, rays hit the walls as before the change
    inside = np.array([0.0, -ROOM_HALF_MM + 200.0, 500.0])
    depth, which, _ = _room_hits(np.array([[0.0, -1.0, 0.0], [0.0, 1.0, 0.0]]), inside)
    assert which.tolist() == [5, 3] and depth.tolist() == pytest.approx([200.0, 2 * ROOM_HALF_MM - 200.0])


#: sha256 of the first 3 frames (FC1, FC2) and of the ground truth's X, Y, Z of seed 11, computed on main
#: (c7f0be1) before scenarios existed
SEED11_SHA256 = {
    "gt": "0f44d522cac434f46baee93352a1809f4e91271552c19aad7b5b525114afa345",
    "FC1": "d9e3f56a46d47d3128d678b7ae6702fe466bae68e6bdc7c66683d10ee3571972",
    "FC2": "02c86bb2ffda08974c79d73f355f333c4e45a7ccd8e648acb619e7311c89953b",
}


def test_no_scenario_renders_bit_identical_to_the_demo_renderer():
    renderer = SessionRenderer(3, 11, ("FC1", "FC2"), 25.0, scenario=None)
    gt = ground_truth_table(renderer.motion, renderer.rig)
    assert hashlib.sha256(np.ascontiguousarray(gt[["X", "Y", "Z"]].to_numpy()).tobytes()).hexdigest() == \
        SEED11_SHA256["gt"]
    for index, name in enumerate(("FC1", "FC2")):
        digest = hashlib.sha256()
        for frame in renderer.frames(index):
            digest.update(frame.tobytes())
        assert digest.hexdigest() == SEED11_SHA256[name], name


def test_command_line_writes_the_session_and_the_scenario(tmp_path: Path, capsys):
    assert main(["--seed", "4", "--frames", "2", "--out", str(tmp_path)]) == 0
    printed = json.loads(capsys.readouterr().out)
    expected = sample_scenario(4, 2).to_json()
    assert printed == expected
    assert json.loads((tmp_path / "scenario.json").read_text()) == expected
    meta = pq.read_schema(tmp_path / "ground_truth.parquet").metadata
    assert json.loads(json.loads(meta[b"hands3d.scenario"])) == expected
    for name in ("FC1", "FC2"):
        assert (tmp_path / f"{name}.mp4").stat().st_size > 0 and (tmp_path / f"{name}.yaml").exists()
    assert not list(tmp_path.glob(".*")), "temporary files left behind"


def test_scenario_frame_count_must_match():
    with pytest.raises(ValueError, match="scenario of seed 4 has 2 frames"):
        SessionRenderer(3, 4, scenario=sample_scenario(4, 2))
