"""The demo scene: a table, two seated persons, their four hands' motion, the room and the cameras.

Scene frame ("table frame", mm): origin on the table top at its centre, +Z up, persons along X
(person 0 sits at -X facing +X, person 1 at +X facing -X), +Y completes a right-handed frame.
The world frame of every output is the frame of the first camera; ``SceneRig.scene_to_world``
maps scene points there.

Hands: person 0 has its Right hand at -Y and its Left at +Y; person 1 (facing the other way) its
Right at +Y and its Left at -Y. So person 0 Right faces person 1 Left across the table, and the
two persons' same-side hands sit diagonally opposite.

Events over a session (timing as fractions of the session, so they scale with n_frames):
- reach  (0.04-0.32): person 0's Right hand reaches across to the partner's side, palm up, and meets
  person 1's Left hand (a handover), then goes back.
- leave  (0.34-0.56): person 1 drops its Right hand beside the table edge, out of the view of the
  second camera while the first camera still sees it, then brings it back.
- meet   (0.56-0.78): the two Left hands meet near the table centre; seen from the second camera one
  occludes the other.
- cross  (0.80-1.00): person 0 crosses its hands (Left over Right), so their image tracks cross.

These are the defaults of ``make_rig`` and ``make_motion``; a randomised scenario (``scenario.py``) passes
its own camera placements, ``Event`` list and ``MotionStyle`` instead.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import cv2
import numpy as np

from hands3d.geometry.camera import Camera
from hands3d.synthetic.hand_model import HandPose, HandShape, rotation_about

if TYPE_CHECKING:
    from hands3d.synthetic.render import Solids

HAND_KEYS: tuple[tuple[int, str], ...] = ((0, "Left"), (0, "Right"), (1, "Left"), (1, "Right"))

IMAGE_SIZE = (1280, 720)
#: scene point the cameras look at (mm): above the table centre, at hand height
LOOK_AT = np.array([0.0, 0.0, 150.0])
CAMERA_DISTANCE_MM = 1300.0
CAMERA_ELEVATION_DEG = 30.0
#: azimuth of each camera position around LOOK_AT (deg, from +X towards +Y)
CAMERA_AZIMUTHS_DEG = (-135.0, -45.0, -90.0)
#: realistic, slightly different lenses (fx, fy, cx, cy, k1, k2, p1, p2, k3)
LENSES = (
    (1712.4, 1701.8, 643.1, 356.2, -0.382, 0.201, 0.0007, -0.0004, 0.0),
    (1694.0, 1688.5, 636.7, 363.4, -0.371, 0.188, -0.0005, 0.0006, 0.0),
    (1703.0, 1697.0, 639.5, 361.0, -0.378, 0.195, 0.0003, 0.0002, 0.0),
)

PERSON_X_MM = 640.0          # torso centre distance from the table centre
HAND_ANCHOR_X_MM = 255.0     # resting wrist distance from the table centre along X
HAND_ANCHOR_Y_MM = 175.0     # resting wrist offset across the table (half the hand spacing)
HAND_ANCHOR_Z_MM = 150.0     # resting wrist height above the table

#: event windows as fractions of the session
EVENTS: dict[str, tuple[float, float]] = {
    "reach": (0.04, 0.32),
    "leave": (0.34, 0.56),
    "meet": (0.56, 0.78),
    "cross": (0.80, 1.0),
}


def look_at(position: np.ndarray, target: np.ndarray, up: np.ndarray = np.array([0.0, 0.0, 1.0])
            ) -> tuple[np.ndarray, np.ndarray]:
    """OpenCV camera (x right, y down, z forward) at ``position`` looking at ``target``: (R, T)."""
    z = target - position
    z = z / np.linalg.norm(z)
    x = np.cross(z, up)
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return R, -R @ position


@dataclass(frozen=True)
class SceneRig:
    """Cameras of the scene.

    cameras: in the world frame (= first camera's frame, mm).
    scene_R, scene_T: scene -> world, ``x_world = scene_R @ x_scene + scene_T``.
    scene_cameras: (R, T) scene -> camera for each camera.
    """

    cameras: tuple[Camera, ...]
    scene_R: np.ndarray
    scene_T: np.ndarray
    scene_cameras: tuple[tuple[np.ndarray, np.ndarray], ...]

    def scene_to_world(self, points: np.ndarray) -> np.ndarray:
        """(..., 3) scene mm -> (..., 3) world (camera-1) mm."""
        return np.asarray(points) @ self.scene_R.T + self.scene_T


@dataclass(frozen=True)
class CameraPlacement:
    """Where one camera stands and its lens, scene frame.

    azimuth_deg: direction of the camera position seen from ``look_at_mm`` (from +X towards +Y);
    elevation_deg: above the horizontal; distance_mm: to ``look_at_mm`` (3,);
    lens: (fx, fy, cx, cy, k1, k2, p1, p2, k3) for a 1280x720 image.
    """

    azimuth_deg: float
    elevation_deg: float
    distance_mm: float
    look_at_mm: tuple[float, float, float]
    lens: tuple[float, ...]

    def position_mm(self) -> np.ndarray:
        """(3,) camera centre, scene frame."""
        el, az = np.radians(self.elevation_deg), np.radians(self.azimuth_deg)
        return np.asarray(self.look_at_mm) + self.distance_mm * np.array(
            [np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])


#: the fixed UDIVA-like rig of the demo sessions
DEFAULT_PLACEMENTS: tuple[CameraPlacement, ...] = tuple(
    CameraPlacement(az, CAMERA_ELEVATION_DEG, CAMERA_DISTANCE_MM, tuple(LOOK_AT), lens)
    for az, lens in zip(CAMERA_AZIMUTHS_DEG, LENSES))


def make_rig(names: tuple[str, ...], placements: tuple[CameraPlacement, ...] | None = None) -> SceneRig:
    """Cameras named ``names`` around the table (first = world frame), 1280x720, barrel lenses.

    placements: one per camera at least (the first ``len(names)`` are used); None for the demo rig.
    """
    placements = DEFAULT_PLACEMENTS if placements is None else tuple(placements)
    if not 1 <= len(names) <= len(placements):
        raise ValueError(f"the scene has 1 to {len(placements)} cameras, got {list(names)}")
    if len(set(names)) != len(names):
        raise ValueError(f"camera names must be unique, got {list(names)}")
    poses = []
    for place in placements[: len(names)]:
        poses.append(look_at(place.position_mm(), np.asarray(place.look_at_mm, dtype=np.float64)))
    R1, T1 = poses[0]
    cameras = []
    for name, (Rs, Ts), place in zip(names, poses, placements):
        fx, fy, cx, cy, *dist = place.lens
        K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
        R = Rs @ R1.T            # world (cam1) -> camera
        T = Ts - R @ T1
        if name == names[0]:
            R, T = np.eye(3), np.zeros(3)
        cameras.append(Camera(name, K, np.array(dist), R, T, IMAGE_SIZE))
    return SceneRig(tuple(cameras), R1, T1, tuple(poses))


# ----------------------------------------------------------------------------------------------
# appearance


@dataclass(frozen=True)
class Appearance:
    """Colours (BGR, 0-1) of one session."""

    skin: tuple[np.ndarray, np.ndarray]
    cloth: tuple[np.ndarray, np.ndarray]
    table: np.ndarray
    walls: tuple[np.ndarray, np.ndarray]
    floor: np.ndarray
    #: per person: short sleeves (bare forearms) and the thickness of the arms relative to an adult's
    short_sleeves: tuple[bool, bool] = (False, False)
    arm_scale: tuple[float, float] = (1.0, 1.0)


def make_appearance(rng: np.random.Generator) -> Appearance:
    """Two different skin tones and shirts, a grey table and light walls, jittered by the seed."""
    def bgr(rgb):
        return np.asarray(rgb[::-1], dtype=np.float64) / 255.0

    def jitter(c, amount):
        return np.clip(c * (1.0 + rng.uniform(-amount, amount, 3)), 0, 1)

    skins = [bgr((228, 182, 150)), bgr((196, 136, 100))]
    order = rng.permutation(2)
    skin = tuple(jitter(skins[i], 0.05) for i in order)
    cloths = [bgr((48, 66, 118)), bgr((124, 52, 48)), bgr((52, 96, 70)), bgr((70, 70, 78))]
    pick = rng.choice(len(cloths), size=2, replace=False)
    cloth = tuple(jitter(cloths[i], 0.08) for i in pick)
    table = jitter(bgr((150, 152, 150)), 0.06)
    walls = (jitter(bgr((206, 200, 188)), 0.04), jitter(bgr((186, 190, 196)), 0.04))
    floor = jitter(bgr((92, 84, 78)), 0.05)
    return Appearance(skin, cloth, table, walls, floor)


# ----------------------------------------------------------------------------------------------
# motion


def _smooth_window(t: np.ndarray, start: float, stop: float, ramp: float = 0.4) -> np.ndarray:
    """Weight 0..1: smooth rise over the first ``ramp`` of [start, stop], hold, smooth fall."""
    length = max(stop - start, 1e-9)
    r = ramp * length
    up = np.clip((t - start) / r, 0, 1)
    down = np.clip((stop - t) / r, 0, 1)
    w = np.minimum(up, down)
    return w * w * (3 - 2 * w)


def _sum_of_sines(rng: np.random.Generator, t_s: np.ndarray, amplitude: float, n: int = 3,
                  f_lo: float = 0.08, f_hi: float = 0.45) -> np.ndarray:
    """Smooth random signal (F,) with std about ``amplitude``/sqrt(2)."""
    freqs = rng.uniform(f_lo, f_hi, n)
    phases = rng.uniform(0, 2 * np.pi, n)
    amps = rng.uniform(0.5, 1.0, n)
    amps = amps / np.sqrt(np.sum(amps ** 2)) * amplitude
    return np.sum(amps[:, None] * np.sin(2 * np.pi * freqs[:, None] * t_s[None, :] + phases[:, None]), axis=0)


#: finger articulations (deg): flexion (5, 3) thumb first, abduction (5,), opposition
_GESTURES: dict[str, tuple[np.ndarray, np.ndarray, float]] = {
    "open": (np.array([[0, 5, 5], [4, 4, 2], [3, 3, 2], [4, 4, 2], [5, 4, 2]], float),
             np.array([8, 8, 0, -6, -13], float), 0.0),
    "relaxed": (np.array([[5, 15, 15], [18, 25, 12], [22, 30, 15], [25, 32, 16], [28, 34, 18]], float),
                np.array([0, 5, 0, -4, -9], float), 0.25),
    "grasp": (np.array([[10, 25, 25], [40, 50, 25], [45, 55, 28], [48, 58, 28], [50, 58, 28]], float),
              np.array([-5, 3, 0, -3, -6], float), 0.55),
    "point": (np.array([[12, 35, 30], [4, 6, 3], [75, 95, 45], [80, 95, 45], [82, 95, 45]], float),
              np.array([-8, 4, 0, -3, -6], float), 0.7),
    "fist": (np.array([[15, 40, 35], [75, 95, 50], [80, 95, 50], [82, 95, 50], [85, 95, 50]], float),
             np.array([-10, 2, 0, -2, -4], float), 0.8),
    "pinch": (np.array([[10, 25, 20], [35, 40, 22], [20, 25, 12], [24, 28, 14], [26, 30, 15]], float),
              np.array([-5, 6, 0, -5, -10], float), 0.85),
}
_GESTURE_NAMES = tuple(_GESTURES)
_GESTURE_WEIGHTS = np.array([0.28, 0.28, 0.14, 0.12, 0.08, 0.10])


def _gesture_track(rng: np.random.Generator, n_frames: int, fps: float,
                   period_s: tuple[float, float] = (1.0, 2.4)) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Finger articulation over time: a random gesture sequence with smooth transitions.

    period_s: range of the time between two gesture changes (s).
    Returns flexion (F, 5, 3) rad, abduction (F, 5) rad, opposition (F,).
    """
    t_s = np.arange(n_frames) / fps
    total = t_s[-1] if n_frames > 1 else 0.0
    keys_t, keys_g = [], []
    tk = -rng.uniform(0.0, 1.5)
    while tk <= total + 3.0 or len(keys_t) < 2:  # two keys at least, for slow gestures in short sessions
        keys_t.append(tk)
        keys_g.append(rng.choice(len(_GESTURE_NAMES), p=_GESTURE_WEIGHTS))
        tk += rng.uniform(*period_s)
    keys_t = np.asarray(keys_t)
    flex = np.stack([_GESTURES[_GESTURE_NAMES[g]][0] for g in keys_g])
    abd = np.stack([_GESTURES[_GESTURE_NAMES[g]][1] for g in keys_g])
    opp = np.array([_GESTURES[_GESTURE_NAMES[g]][2] for g in keys_g])
    idx = np.clip(np.searchsorted(keys_t, t_s, side="right") - 1, 0, len(keys_t) - 2)
    # hold each gesture, then blend to the next over the last 0.7 s of its slot
    slot = keys_t[idx + 1] - keys_t[idx]
    blend_s = np.minimum(0.7, 0.8 * slot)
    u = np.clip((t_s - (keys_t[idx + 1] - blend_s)) / blend_s, 0, 1)
    u = u * u * (3 - 2 * u)
    f = (1 - u)[:, None, None] * flex[idx] + u[:, None, None] * flex[idx + 1]
    a = (1 - u)[:, None] * abd[idx] + u[:, None] * abd[idx + 1]
    o = (1 - u) * opp[idx] + u * opp[idx + 1]
    # small independent finger wiggle
    wiggle = np.stack([np.stack([_sum_of_sines(rng, t_s, 5.0, 2, 0.2, 0.8) for _ in range(3)], axis=-1)
                       for _ in range(5)], axis=1)
    f = f + wiggle
    return np.radians(f), np.radians(a), o


@dataclass(frozen=True)
class HandMotion:
    """One hand over a session, scene frame.

    pose: HandPose with (F, ...) arrays; elbow_mm, shoulder_mm: (F, 3) arm anchors for the sleeve.
    """

    person: int
    side: str
    shape: HandShape
    pose: HandPose
    elbow_mm: np.ndarray
    shoulder_mm: np.ndarray


@dataclass(frozen=True)
class SceneMotion:
    """All hands and bodies of a session (scene frame)."""

    n_frames: int
    fps: float
    hands: dict[tuple[int, str], HandMotion]
    torso_mm: np.ndarray  # (2, 3) torso (chest) centre of each person (at rest)
    #: (2, F, 3) displacement of each person's chest when leaning in; None if nobody leans
    lean_mm: np.ndarray | None = None

    def hand(self, person: int, side: str) -> HandMotion:
        return self.hands[(person, side)]

    def leaning(self) -> tuple[int, ...]:
        """The persons who lean at some frame (their torsos move; the others' are static)."""
        if self.lean_mm is None:
            return ()
        return tuple(p for p in (0, 1) if np.any(self.lean_mm[p] != 0))


@dataclass(frozen=True)
class Event:
    """One event of a scenario over frames [start, stop) of the session.

    kind: "handover", "touch", "hidden", "leave" or "lean". person, side: the acting hand (side None for
    "lean", which moves the whole person). camera: index of the camera (0 = first) in whose image the
    hands come close ("handover", "touch") or where the hand is invisible ("hidden"); None otherwise.
    The partner hand of "handover" and "touch" is the other person's hand facing the acting one
    (``partner_of``).
    """

    kind: str
    start: int
    stop: int
    person: int
    side: str | None = None
    camera: int | None = None


EVENT_KINDS: tuple[str, ...] = ("handover", "touch", "hidden", "leave", "lean")


def partner_of(person: int, side: str) -> tuple[int, str]:
    """The other person's hand across the table from (person, side): person 0 Right faces person 1 Left."""
    return 1 - person, "Left" if side == "Right" else "Right"


@dataclass(frozen=True)
class MotionStyle:
    """How the hands move; one entry per hand in ``HAND_KEYS`` order. The defaults are the demo's.

    roll_deg, pitch_deg, yaw_deg: amplitude of the smooth random wrist rotations;
    gesture_period_s: (low, high) time between two gesture changes; hand_scale: size of each hand
    (None: drawn around an adult's, as in the demo); lean_mm: per person, how far a "lean" event
    moves the chest and both hands towards the table centre.
    """

    roll_deg: tuple[float, ...] = (22.0,) * 4
    pitch_deg: tuple[float, ...] = (14.0,) * 4
    yaw_deg: tuple[float, ...] = (14.0,) * 4
    gesture_period_s: tuple[tuple[float, float], ...] = ((1.0, 2.4),) * 4
    hand_scale: tuple[float, ...] | None = None
    lean_mm: tuple[float, float] = (200.0, 200.0)


def _facing(person: int) -> float:
    """+1 if the person faces +X (person 0), -1 otherwise."""
    return 1.0 if person == 0 else -1.0


def _anchor(person: int, side: str) -> np.ndarray:
    fx = _facing(person)
    # a person's right is -Y when facing +X
    lateral = -1.0 if side == "Right" else 1.0
    return np.array([-fx * HAND_ANCHOR_X_MM, fx * lateral * HAND_ANCHOR_Y_MM, HAND_ANCHOR_Z_MM])


def make_motion(rng: np.random.Generator, n_frames: int, fps: float, events: tuple[Event, ...] | None = None,
                style: MotionStyle | None = None, camera_centres_mm: np.ndarray | None = None) -> SceneMotion:
    """Smooth, seed-determined motion of both persons' hands.

    events: None for the demo's scripted events (``EVENTS``), else a scenario's events (``Event``);
    style: how the hands move (None: the demo's); camera_centres_mm: (C, 3) scene-frame camera centres,
    needed by events that bring hands together in one camera's image.
    """
    if n_frames < 1:
        raise ValueError(f"n_frames must be >= 1, got {n_frames}")
    style = MotionStyle() if style is None else style
    t_s = np.arange(n_frames) / fps
    tau = np.arange(n_frames) / max(n_frames - 1, 1)  # session fraction 0..1
    if events is None:
        jitter_events = {k: (a + rng.uniform(-0.01, 0.01), b + rng.uniform(-0.01, 0.01))
                         for k, (a, b) in EVENTS.items()}
        w = {k: _smooth_window(tau, a, b) for k, (a, b) in jitter_events.items()}

    # torsos are static (rendered once into the background)
    torso = np.zeros((2, 3))
    for p in (0, 1):
        torso[p] = np.array([-_facing(p) * PERSON_X_MM, rng.uniform(-20, 20), 300.0])

    hands = {}
    for i, (person, side) in enumerate(HAND_KEYS):
        anchor = _anchor(person, side)
        wrist = np.empty((n_frames, 3))
        wrist[:, 0] = anchor[0] + _sum_of_sines(rng, t_s, 45.0)
        wrist[:, 1] = anchor[1] + _sum_of_sines(rng, t_s, 35.0)
        wrist[:, 2] = anchor[2] + _sum_of_sines(rng, t_s, 28.0)
        roll = np.radians(rng.uniform(-12, 12)) + np.radians(_sum_of_sines(rng, t_s, style.roll_deg[i]))
        pitch = np.radians(_sum_of_sines(rng, t_s, style.pitch_deg[i]))
        yaw = np.radians(_sum_of_sines(rng, t_s, style.yaw_deg[i]))
        flex, abd, opp = _gesture_track(rng, n_frames, fps, style.gesture_period_s[i])
        scale = rng.uniform(0.94, 1.02)
        if style.hand_scale is not None:
            scale = style.hand_scale[i]
        hands[(person, side)] = dict(wrist=wrist, roll=roll, pitch=pitch, yaw=yaw, flex=flex, abd=abd, opp=opp,
                                     scale=scale)

    def blend(key: tuple[int, str], name: str, target, weight: np.ndarray) -> None:
        """Move one motion channel of a hand towards ``target`` with the event weight (F,)."""
        h = hands[key]
        wgt = weight.reshape((-1,) + (1,) * (h[name].ndim - 1))
        h[name] = (1 - wgt) * h[name] + wgt * target

    lean = None
    if events is None:
        _scripted_events(blend, w)
    else:
        lean = _scenario_events(blend, hands, events, n_frames, style, camera_centres_mm)

    out = {}
    for (person, side), h in hands.items():
        fx = _facing(person)
        lateral = -1.0 if side == "Right" else 1.0
        shoulder = np.broadcast_to(torso[person] + np.array([0.0, fx * lateral * 185.0, 90.0]), (n_frames, 3))
        if lean is not None:
            shoulder = shoulder + lean[person]
        # elbow: 250 mm from the wrist towards a point below and outside the shoulder
        elbow_target = shoulder + np.array([fx * 60.0, fx * lateral * 60.0, -260.0])
        to_elbow = elbow_target - h["wrist"]
        to_elbow /= np.linalg.norm(to_elbow, axis=-1, keepdims=True)
        elbow = h["wrist"] + 250.0 * to_elbow
        forward = -to_elbow
        # palm-down base frame: e2 along the forearm, e3 (palm normal) as close to -Z as possible
        down = np.array([0.0, 0.0, -1.0])
        e3 = down - np.sum(down * forward, axis=-1, keepdims=True) * forward
        e3 /= np.linalg.norm(e3, axis=-1, keepdims=True)
        e1 = np.cross(forward, e3)
        base = np.stack([e1, forward, e3], axis=-1)  # columns
        sgn = 1.0 if side == "Right" else -1.0  # mirror the sense of roll and yaw for the left hand
        Rroll = rotation_about(np.broadcast_to([0.0, 1.0, 0.0], (n_frames, 3)), sgn * h["roll"])
        Rpitch = rotation_about(np.broadcast_to([1.0, 0.0, 0.0], (n_frames, 3)), h["pitch"])
        Ryaw = rotation_about(np.broadcast_to([0.0, 0.0, 1.0], (n_frames, 3)), sgn * h["yaw"])
        R = base @ Rroll @ Rpitch @ Ryaw
        pose = HandPose(wrist_mm=h["wrist"], R=R, flexion_rad=h["flex"], abduction_rad=h["abd"],
                        opposition=np.clip(h["opp"], 0, 1))
        out[(person, side)] = HandMotion(person, side, HandShape(float(h["scale"])), pose, elbow, shoulder)
    return SceneMotion(n_frames, fps, out, torso, lean)


def _scripted_events(blend, w: dict[str, np.ndarray]) -> None:
    """The demo's fixed events (``EVENTS``); ``w`` holds each event's weight (F,) over the session."""
    # reach / handover: person 0 Right, palm up, to the partner's side; partner's Left comes over it
    wr = w["reach"]
    blend((0, "Right"), "wrist", np.array([70.0, -150.0, 135.0]), wr)
    blend((0, "Right"), "roll", np.radians(150.0), wr)
    blend((0, "Right"), "pitch", np.radians(8.0), wr)
    blend((1, "Left"), "wrist", np.array([215.0, -130.0, 235.0]), wr)
    blend((1, "Left"), "roll", np.radians(-5.0), wr)
    # leave: person 1 drops its Right hand beside the table edge (out of the second camera's view,
    # still in the first's)
    blend((1, "Right"), "wrist", np.array([595.0, 270.0, 45.0]), w["leave"])
    blend((1, "Right"), "pitch", np.radians(-20.0), w["leave"])
    # meet: both Left hands near the table centre, offset along camera 2's line of sight
    d2 = np.array([-np.sqrt(0.5), np.sqrt(0.5), 0.0])
    # (palm centres about 60 mm ahead of the wrists, along +X for person 0 and -X for person 1;
    # the nearer hand is higher by about depth offset * tan(elevation) so it covers the other)
    for key, height, sign in (((0, "Left"), 115.0, 1.0), ((1, "Left"), 205.0, -1.0)):
        blend(key, "wrist", np.array([-sign * 60.0, 0.0, height]) + sign * 65.0 * d2, w["meet"])
        for angle in ("roll", "pitch", "yaw"):
            blend(key, angle, 0.0, w["meet"])
    # cross: person 0 crosses its hands, Left above Right
    blend((0, "Left"), "wrist", np.array([-250.0, -110.0, 240.0]), w["cross"])
    blend((0, "Right"), "wrist", np.array([-240.0, 120.0, 140.0]), w["cross"])


#: a hand kept under the table: first out past the table edge and down, then in under the top
_UNDER_EDGE_MM = (590.0, -130.0)
_UNDER_PITCH_DEG = -15.0
#: where the hand may wait under the table, in order of preference: distance of the wrist from the table
#: centre along X (on the person's side), fraction of the resting wrist's offset across the table, height (mm)
_UNDER_TABLE_MM = tuple((x, y, z) for z in (-180.0, -150.0, -230.0) for x in (250.0, 320.0, 180.0)
                        for y in (0.5, 0.0, 1.0))
#: 3D gap between the two wrists of a handover / a touch, along the camera's line of sight
HANDOVER_GAP_MM = 90.0
TOUCH_GAP_MM = 50.0


def _line_of_sight(camera_centres_mm: np.ndarray | None, camera: int | None, point: np.ndarray) -> np.ndarray:
    """(3,) unit direction from the camera centre to ``point`` (scene frame)."""
    if camera_centres_mm is None or camera is None or not 0 <= camera < len(camera_centres_mm):
        raise ValueError(f"event in camera {camera}: the scene's camera centres are needed "
                         f"(got {None if camera_centres_mm is None else len(camera_centres_mm)} cameras)")
    v = point - np.asarray(camera_centres_mm[camera], dtype=np.float64)
    return v / np.linalg.norm(v)


def _under_table(person: int, side: str, camera_centres_mm: np.ndarray | None) -> np.ndarray:
    """(3,) wrist position under the table that the table top hides best from every camera centre (C, 3).

    The hand is approximated by points up to 190 mm ahead of the wrist (towards the table centre) and
    130 mm below it; the first candidate of ``_UNDER_TABLE_MM`` with the fewest points seen past the
    table's edges wins.
    """
    fx = _facing(person)
    y0 = _anchor(person, side)[1]
    candidates = np.array([[-fx * x, yf * y0, z] for x, yf, z in _UNDER_TABLE_MM])
    if camera_centres_mm is None or len(camera_centres_mm) == 0:
        return candidates[0]
    ahead, across, down = np.meshgrid([0.0, 95.0, 190.0], [-50.0, 50.0], [0.0, -65.0, -130.0], indexing="ij")
    offsets = np.stack([fx * ahead.ravel(), across.ravel(), down.ravel()], axis=-1)  # (P, 3)
    pts = candidates[:, None, :] + offsets[None]  # (N, P, 3)
    seen = np.zeros(len(candidates), dtype=int)
    for c in np.asarray(camera_centres_mm, dtype=np.float64):
        s = c[2] / (c[2] - pts[..., 2])  # where the line of sight crosses the table plane
        cross = c[:2] + s[..., None] * (pts[..., :2] - c[:2])
        covered = (np.abs(cross[..., 0]) < TABLE_HALF_MM[0]) & (np.abs(cross[..., 1]) < TABLE_HALF_MM[1])
        seen += np.sum(~covered, axis=-1)
    return candidates[int(np.argmin(seen))]


def _scenario_events(blend, hands: dict, events: tuple[Event, ...], n_frames: int, style: MotionStyle,
                     camera_centres_mm: np.ndarray | None) -> np.ndarray:
    """Apply a scenario's events to the hands' motion channels; returns the chest displacement (2, F, 3).

    handover: the acting hand reaches across, palm up, to the partner's side; the partner's hand comes
    over it. At the peak both wrists lie on one line of sight of ``camera``, ``HANDOVER_GAP_MM`` apart.
    touch: the two hands meet near the table centre, palms ``TOUCH_GAP_MM`` apart along that camera's line
    of sight, so one covers the other there. leave: the hand goes past the table edge and under the
    table top (where the top hides it best from the cameras: ``_under_table``), then comes back.
    lean: the chest and both hands move ``style.lean_mm`` towards the table centre (and 25 mm down; the
    hips stay). hidden: no motion (the renderer leaves the hand out of that camera's image).
    """
    frames = np.arange(n_frames, dtype=np.float64)
    lean = np.zeros((2, n_frames, 3))
    for ev in events:
        if ev.kind not in EVENT_KINDS:
            raise ValueError(f"unknown event kind {ev.kind!r}; expected one of {EVENT_KINDS}")
        if ev.kind == "hidden":
            continue
        stop = ev.stop - 1  # last frame of the event
        weight = _smooth_window(frames, ev.start, stop)
        if ev.kind == "lean":
            lean[ev.person] += weight[:, None] * np.array([_facing(ev.person) * style.lean_mm[ev.person], 0.0, -25.0])
            continue
        key = (ev.person, ev.side)
        fx = _facing(ev.person)
        if ev.kind == "leave":
            out_x, out_z = _UNDER_EDGE_MM
            under = _under_table(ev.person, ev.side, camera_centres_mm)
            blend(key, "wrist", np.array([-fx * out_x, under[1], out_z]), _smooth_window(frames, ev.start, stop, 0.25))
            quarter = 0.25 * (stop - ev.start)
            blend(key, "wrist", under, _smooth_window(frames, ev.start + quarter, stop - quarter))
            blend(key, "pitch", np.radians(_UNDER_PITCH_DEG), weight)
            continue
        partner = partner_of(*key)
        y = _anchor(*partner)[1]
        x_axis = np.array([fx, 0.0, 0.0])
        if ev.kind == "handover":
            meet = np.array([fx * 110.0, 0.85 * y, 175.0])
            v = _line_of_sight(camera_centres_mm, ev.camera, meet)
            blend(key, "wrist", meet + 0.5 * HANDOVER_GAP_MM * v, weight)
            blend(key, "roll", np.radians(150.0), weight)
            blend(key, "pitch", np.radians(8.0), weight)
            blend(partner, "wrist", meet - 0.5 * HANDOVER_GAP_MM * v, weight)
            blend(partner, "roll", np.radians(-5.0), weight)
        else:  # touch: palm centres (about 55 mm ahead of the wrists) meet
            meet = np.array([0.0, 0.6 * y, 165.0])
            v = _line_of_sight(camera_centres_mm, ev.camera, meet)
            blend(key, "wrist", meet - 55.0 * x_axis + 0.5 * TOUCH_GAP_MM * v, weight)
            blend(partner, "wrist", meet + 55.0 * x_axis - 0.5 * TOUCH_GAP_MM * v, weight)
            for hand in (key, partner):
                for angle in ("roll", "pitch", "yaw"):
                    blend(hand, angle, 0.0, weight)
    for (person, _), h in hands.items():
        h["wrist"] = h["wrist"] + lean[person]
    return lean


# ----------------------------------------------------------------------------------------------
# room


TABLE_HALF_MM = (500.0, 560.0)
ROOM_HALF_MM = 1750.0
FLOOR_Z_MM = -740.0


def inside_room(position_mm: np.ndarray) -> bool:
    """Whether a scene point (3,) (mm) lies between the room's walls."""
    return bool(np.all(np.abs(np.asarray(position_mm, dtype=np.float64)[:2]) < ROOM_HALF_MM))


def _room_hits(d: np.ndarray, origin: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nearest room surface along scene-frame rays ``d`` (..., 3) from ``origin``.

    Returns ray distance (...,) mm, surface index (...,) (0 table, 1 floor, 2/4 walls at +-X,
    3/5 walls at +-Y) and the scene point (..., 3).

    A wall is seen from inside the room only: a camera placed beyond a wall (a rig's distance of up to 2 m
    puts some outside the 3.5 m room) looks through it, as through an opening, instead of at its back, which
    would hide the whole scene.
    """
    inside = np.array([origin[0] < ROOM_HALF_MM, origin[1] < ROOM_HALF_MM,
                       origin[0] > -ROOM_HALF_MM, origin[1] > -ROOM_HALF_MM])
    with np.errstate(divide="ignore", invalid="ignore"):
        t_tab = -origin[2] / d[..., 2]
        p = origin + t_tab[..., None] * d
        on_table = (t_tab > 0) & (np.abs(p[..., 0]) < TABLE_HALF_MM[0]) & (np.abs(p[..., 1]) < TABLE_HALF_MM[1])
        cands = np.stack([
            np.where(on_table, t_tab, np.inf),
            (FLOOR_Z_MM - origin[2]) / d[..., 2],
            (ROOM_HALF_MM - origin[0]) / d[..., 0],
            (ROOM_HALF_MM - origin[1]) / d[..., 1],
            (-ROOM_HALF_MM - origin[0]) / d[..., 0],
            (-ROOM_HALF_MM - origin[1]) / d[..., 1],
        ])
    cands[2:][~inside] = np.inf
    cands = np.where(np.isfinite(cands) & (cands > 0), cands, np.inf)
    which = np.argmin(cands, axis=0)
    depth = np.take_along_axis(cands, which[None], axis=0)[0]
    p = origin + np.where(np.isfinite(depth), depth, 1e5)[..., None] * d
    return depth, which, p


def render_room(rays_cam: np.ndarray, R: np.ndarray, T: np.ndarray, appearance: Appearance,
                rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Background of one camera: table top, floor and two walls, softly lit and lightly textured.

    rays_cam: (H, W, 3) unit rays in the camera frame; (R, T) scene -> camera.
    Returns colour (H, W, 3) float32 BGR 0-255 and ray distance (H, W) float32 mm. The smooth
    colour is computed at half resolution and upsampled; the depth is exact per pixel.
    """
    h, w = rays_cam.shape[:2]
    origin = -R.T @ T
    depth, _, _ = _room_hits(rays_cam @ R.astype(np.float32), origin.astype(np.float32))
    d2 = rays_cam[::2, ::2].astype(np.float64) @ R
    _, which, p = _room_hits(d2, origin)

    def blotch(u, v, scale):
        phase = rng.uniform(0, 2 * np.pi, 4)
        return (np.sin(u / scale + phase[0]) * np.sin(v / (1.3 * scale) + phase[1])
                + 0.5 * np.sin((u + v) / (0.6 * scale) + phase[2])
                + 0.3 * np.sin((u - 2 * v) / (0.35 * scale) + phase[3]))

    # table: laminate with faint streaks along X, darker towards its edges, lit in the middle
    tex = 0.035 * blotch(p[..., 0], p[..., 1], 140.0) + 0.008 * np.sin(p[..., 1] / 3.0 + 0.3 * np.sin(p[..., 0] / 90.0))
    edge = np.clip(1.0 - 0.2 * (np.abs(p[..., 0]) / TABLE_HALF_MM[0]) ** 4, 0.7, 1.0)
    light_pool = 0.9 + 0.12 * np.exp(-(p[..., 0] ** 2 + p[..., 1] ** 2) / (2 * 600.0 ** 2))
    wall_tex = (1.0 + 0.02 * blotch(p[..., 0] + p[..., 1], p[..., 2], 300.0)) * \
        np.clip(0.85 + 0.15 * (p[..., 2] - FLOOR_Z_MM) / 2000.0, 0.7, 1.05)
    floor_tex = 1.0 + 0.05 * blotch(p[..., 0], p[..., 1], 200.0)
    albedo = np.stack([appearance.table, appearance.floor, appearance.walls[0], appearance.walls[1],
                       appearance.walls[0], appearance.walls[1]])[which]
    factor = np.where(which == 0, (1 + tex) * edge * light_pool, np.where(which == 1, floor_tex, wall_tex))
    colour = (albedo * factor[..., None] * 255.0).astype(np.float32)
    colour = cv2.resize(colour, (2 * colour.shape[1], 2 * colour.shape[0]), interpolation=cv2.INTER_LINEAR)[:h, :w]
    grain = rng.normal(0.0, 1.0, (h, w)).astype(np.float32)
    colour *= (1.0 + 0.012 * grain)[..., None]
    return np.clip(colour, 0, 255), depth.astype(np.float32)


def arm_solids(motion: SceneMotion, frame: int, appearance: Appearance,
               without_forearms: frozenset[tuple[int, str]] = frozenset()) -> "Solids":
    """Sleeved fore- and upper arms of both persons at ``frame`` (scene frame); the forearms of the hands in
    `without_forearms` (hidden from the camera being drawn) left out, so that no handless sleeve ends where the
    hand would be (MediaPipe finds "hands" on such stumps)."""
    from hands3d.synthetic.render import Solids

    solids = Solids()
    for (person, side), hand in motion.hands.items():
        cloth = np.append(appearance.cloth[person], 0.02)
        R = hand.pose.R[frame]
        wrist = hand.pose.wrist_mm[frame]
        cuff = wrist - R[:, 1] * 45.0 * hand.shape.scale
        elbow = hand.elbow_mm[frame]
        shoulder = hand.shoulder_mm[frame]
        k = appearance.arm_scale[person]
        forearm = np.append(appearance.skin[person], 0.06) if appearance.short_sleeves[person] else cloth
        if (person, side) not in without_forearms:
            solids.add_cones(cuff, elbow, 34.0 * k, 46.0 * k, forearm)
        solids.add_cones(elbow, shoulder, 46.0 * k, 56.0 * k, cloth)
    return solids


def torso_solids(motion: SceneMotion, appearance: Appearance, persons: tuple[int, ...] = (0, 1),
                 frame: int | None = None) -> "Solids":
    """Torsos and heads of ``persons`` (scene frame), at rest or, with ``frame``, leaning as at that frame
    (the hips stay, the chest, shoulders and head move)."""
    from hands3d.synthetic.render import Solids

    solids = Solids()
    for person in persons:
        cloth = np.append(appearance.cloth[person], 0.02)
        skin = np.append(appearance.skin[person], 0.06)
        base = motion.torso_mm[person]
        c = base if frame is None or motion.lean_mm is None else base + motion.lean_mm[person, frame]
        for dy in (-75.0, 75.0):
            solids.add_cones(base + [0.0, dy, -380.0], c + [0.0, dy, 60.0], 125.0, 125.0, cloth)
        solids.add_cones(c + [0.0, 0.0, 60.0], c + [0.0, 0.0, 120.0], 150.0, 60.0, cloth)
        solids.add_spheres(c + [0.0, 0.0, 330.0], 95.0, skin)
    return solids
