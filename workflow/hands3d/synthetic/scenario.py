"""Randomised scenarios of the synthetic renderer: rig, events, motion and appearance drawn from a seed.

The demo sessions use one fixed rig and four scripted events (``scene.EVENTS``); a ``Scenario`` replaces
them with a random rig (angle between the first two cameras' optical axes 30-120 deg, distances 0.8-2 m,
focal lengths 0.7-1.4x the demo's, barrel distortion k1 in -0.4..0), a random list of events (``Event``:
handover, touch, hidden, leave, lean), faster or slower gestures, larger wrist rotations, and hands from
a child's to a large adult's, with other skin tones and sleeves. ``sample_scenario(seed, n_frames)`` is
deterministic; render it with ``SessionRenderer(..., scenario=...)`` or ``synthesize_session(...,
scenario=...)``. Seeds 0-999 are for development, seeds >= 1000 for reporting.

Command line: ``python -m hands3d.synthetic.scenario --seed S --frames N --out DIR [--cameras FC1 FC2]``
renders one scenario session and prints the scenario (JSON).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from hands3d.synthetic.scene import (
    EVENT_KINDS,
    HAND_KEYS,
    IMAGE_SIZE,
    LOOK_AT,
    TABLE_HALF_MM,
    Appearance,
    CameraPlacement,
    Event,
    MotionStyle,
    SceneRig,
    make_rig,
    partner_of,
)

__all__ = ["Event", "EVENT_KINDS", "Scenario", "sample_scenario", "camera_angle_deg", "in_view", "partner_of"]

#: demo focal length (px) that the sampled focal lengths scale
BASE_FOCAL_PX = 1700.0
ANGLE_RANGE_DEG = (30.0, 120.0)
DISTANCE_RANGE_MM = (800.0, 2000.0)
ELEVATION_RANGE_DEG = (15.0, 35.0)
FOCAL_SCALE_RANGE = (0.7, 1.4)
K1_RANGE = (-0.4, 0.0)
HAND_SCALE_RANGE = (0.75, 1.2)
GESTURE_PERIOD_RANGE_FRAMES = (15.0, 200.0)
LEAN_RANGE_MM = (150.0, 250.0)
#: event durations (frames, inclusive range) and how many of each kind a scenario has (0..max)
DURATIONS_FRAMES = {"handover": (20, 32), "touch": (25, 80), "leave": (50, 110), "lean": (40, 120)}
MAX_COUNT = {"handover": 2, "touch": 2, "hidden": 2, "leave": 2, "lean": 1}
#: skin tones from light to dark (RGB)
SKIN_RGB = ((255, 224, 196), (241, 194, 167), (224, 172, 138), (198, 134, 98), (160, 100, 70), (111, 72, 50),
            (80, 52, 38))
#: seed stream of the scenario (independent of the renderer's stream of the same seed)
_STREAM = 14


@dataclass(frozen=True)
class Scenario:
    """One randomised session setup; every per-hand tuple follows ``scene.HAND_KEYS`` order.

    cameras: three placements (FC1, FC2, FC3; sessions use the first ones). events: ``Event`` list, frames.
    hand_scale: (4,) hand sizes (1 = the demo's adult hand); skin_bgr, cloth_bgr: per person (3,) BGR 0-1;
    short_sleeves: per person. roll_deg, pitch_deg, yaw_deg: (4,) amplitudes of the wrist rotations;
    gesture_period_frames: (4,) (low, high) frames between gesture changes; lean_mm: per person.
    """

    seed: int
    n_frames: int
    cameras: tuple[CameraPlacement, ...]
    events: tuple[Event, ...]
    hand_scale: tuple[float, ...]
    skin_bgr: tuple[tuple[float, float, float], ...]
    cloth_bgr: tuple[tuple[float, float, float], ...]
    short_sleeves: tuple[bool, bool]
    roll_deg: tuple[float, ...]
    pitch_deg: tuple[float, ...]
    yaw_deg: tuple[float, ...]
    gesture_period_frames: tuple[tuple[float, float], ...]
    lean_mm: tuple[float, float]

    def camera_angle_deg(self) -> float:
        """Angle between the optical axes of the first two cameras (deg)."""
        return camera_angle_deg(self.cameras[0], self.cameras[1])

    def motion_style(self, fps: float) -> MotionStyle:
        """The motion parameters for ``scene.make_motion`` at ``fps`` frames per second."""
        periods = tuple((lo / fps, hi / fps) for lo, hi in self.gesture_period_frames)
        return MotionStyle(self.roll_deg, self.pitch_deg, self.yaw_deg, periods, self.hand_scale, self.lean_mm)

    def dress(self, appearance: Appearance) -> Appearance:
        """``appearance`` (room colours of the seed) with this scenario's skins, clothes and sleeves."""
        arm = tuple(float(np.mean(self.hand_scale[2 * p:2 * p + 2])) for p in (0, 1))
        return dataclasses.replace(appearance, skin=tuple(np.array(c) for c in self.skin_bgr),
                                   cloth=tuple(np.array(c) for c in self.cloth_bgr),
                                   short_sleeves=self.short_sleeves, arm_scale=arm)

    def hidden_hands(self, camera_index: int) -> set[tuple[int, str]]:
        """The hands a "hidden" event leaves out of camera ``camera_index``'s images."""
        return {(e.person, e.side) for e in self.events if e.kind == "hidden" and e.camera == camera_index}

    def to_json(self) -> dict[str, Any]:
        """Everything above as plain JSON types (events with their frames, per-camera geometry and lens)."""
        cams = []
        for i, c in enumerate(self.cameras):
            fx, fy, cx, cy, k1, k2, p1, p2, k3 = c.lens
            cams.append({"azimuth_deg": c.azimuth_deg, "elevation_deg": c.elevation_deg, "distance_mm": c.distance_mm,
                         "look_at_mm": list(c.look_at_mm), "focal_scale": fx / BASE_FOCAL_PX,
                         "angle_to_first_deg": camera_angle_deg(self.cameras[0], c),
                         "lens": {"fx": fx, "fy": fy, "cx": cx, "cy": cy, "k1": k1, "k2": k2, "p1": p1, "p2": p2,
                                  "k3": k3}})
        hands = [{"person": p, "side": s, "scale": self.hand_scale[i], "roll_deg": self.roll_deg[i],
                  "pitch_deg": self.pitch_deg[i], "yaw_deg": self.yaw_deg[i],
                  "gesture_period_frames": list(self.gesture_period_frames[i])} for i, (p, s) in enumerate(HAND_KEYS)]
        persons = [{"person": p, "skin_bgr": list(self.skin_bgr[p]), "cloth_bgr": list(self.cloth_bgr[p]),
                    "short_sleeves": self.short_sleeves[p], "lean_mm": self.lean_mm[p]} for p in (0, 1)]
        return {"seed": self.seed, "n_frames": self.n_frames, "camera_angle_deg": self.camera_angle_deg(),
                "cameras": cams, "events": [dataclasses.asdict(e) for e in self.events], "hands": hands,
                "persons": persons}


def camera_angle_deg(a: CameraPlacement, b: CameraPlacement) -> float:
    """Angle (deg) between the optical axes of two placements (each looks at its look-at point)."""
    da = np.asarray(a.look_at_mm) - a.position_mm()
    db = np.asarray(b.look_at_mm) - b.position_mm()
    cos = da @ db / (np.linalg.norm(da) * np.linalg.norm(db))
    return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))


def in_view(rig: SceneRig, points_scene: np.ndarray) -> np.ndarray:
    """(C, ...) whether each scene point (..., 3) is seen by each camera of ``rig``.

    Seen: in front of the camera, inside the image (within the lens' field of view, so barrel distortion
    cannot fold far points back in), and not behind the table top (the only occluder counted).
    """
    pts = np.asarray(points_scene, dtype=np.float64)
    out = []
    w, h = IMAGE_SIZE
    corners = np.array([[0, 0], [w - 1, 0], [0, h - 1], [w - 1, h - 1]], dtype=np.float64)
    for camera, (R, T) in zip(rig.cameras, rig.scene_cameras):
        pc = pts @ R.T + T
        z = pc[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            xy = pc[..., :2] / z[..., None]
        # field of view: the ideal (undistorted) extent of the image's corners
        ideal = cv2.undistortPoints(corners.reshape(-1, 1, 2), camera.K, camera.dist).reshape(-1, 2)
        lo, hi = ideal.min(axis=0), ideal.max(axis=0)
        in_fov = (z > 0) & np.all((xy >= lo) & (xy <= hi), axis=-1)
        uv, _ = cv2.projectPoints(np.where(in_fov[..., None], pc, 1.0).reshape(-1, 3), np.zeros(3), np.zeros(3),
                                  camera.K, camera.dist)
        uv = uv.reshape(pts.shape[:-1] + (2,))
        inside = in_fov & (uv[..., 0] >= 0) & (uv[..., 0] <= w - 1) & (uv[..., 1] >= 0) & (uv[..., 1] <= h - 1)
        # behind the table top: the segment camera -> point crosses z = 0 inside the table rectangle
        centre = -R.T @ T
        with np.errstate(divide="ignore", invalid="ignore"):
            s = centre[2] / (centre[2] - pts[..., 2])
        cross = centre[:2] + s[..., None] * (pts[..., :2] - centre[:2])
        behind = (pts[..., 2] < 0) & (centre[2] > 0) & (np.abs(cross[..., 0]) < TABLE_HALF_MM[0]) & \
            (np.abs(cross[..., 1]) < TABLE_HALF_MM[1])
        out.append(inside & ~behind)
    return np.stack(out)


def _lens(rng: np.random.Generator) -> tuple[float, ...]:
    f = BASE_FOCAL_PX * rng.uniform(*FOCAL_SCALE_RANGE)
    k1 = rng.uniform(*K1_RANGE)
    k2 = -0.5 * k1 * rng.uniform(0.8, 1.1)
    return (float(f), float(f * rng.uniform(0.995, 1.005)), float(640.0 + rng.uniform(-8, 8)),
            float(360.0 + rng.uniform(-8, 8)), float(k1), float(k2), float(rng.uniform(-8e-4, 8e-4)),
            float(rng.uniform(-8e-4, 8e-4)), 0.0)


#: resting hand positions (scene mm) that every sampled rig must see: each in at least one of FC1, FC2
_REST_POINTS = np.array([[sx * 255.0, sy * 175.0, 150.0] for sx in (-1, 1) for sy in (-1, 1)])
_HAND_EXTENT = np.array([[0, 0, 0], [90, 0, 0], [-90, 0, 0], [0, 90, 0], [0, -90, 0], [0, 0, 60], [0, 0, -60]], float)


def _sample_rig(rng: np.random.Generator) -> tuple[CameraPlacement, ...]:
    """Three placements; the first two at a random angle, every resting hand in the image of one of them."""
    for _ in range(1000):
        angle = rng.uniform(*ANGLE_RANGE_DEG)
        # both optical axes tilt down by their elevation: two axes are at most 180 - e1 - e2 apart
        el_hi = min(ELEVATION_RANGE_DEG[1], (180.0 - angle) / 2.0 - 2.0)
        e1, e2 = rng.uniform(ELEVATION_RANGE_DEG[0], el_hi, 2)
        r1, r2 = np.radians([e1, e2])
        cos_daz = (np.cos(np.radians(angle)) - np.sin(r1) * np.sin(r2)) / (np.cos(r1) * np.cos(r2))
        if abs(cos_daz) > 1.0:
            continue
        daz = np.degrees(np.arccos(cos_daz))
        mid = rng.uniform(-110.0, -70.0)  # the pair looks at the table from the -Y side, like UDIVA's
        sign = rng.choice([-1.0, 1.0])
        az = (mid - sign * daz / 2.0, mid + sign * daz / 2.0, mid + rng.uniform(-15.0, 15.0))
        el = (e1, e2, rng.uniform(*ELEVATION_RANGE_DEG))
        dist = rng.uniform(*DISTANCE_RANGE_MM, 3)
        target = tuple(float(v) for v in LOOK_AT + rng.uniform([-80, -80, -40], [80, 80, 40]))
        placements = tuple(CameraPlacement(float(a), float(e), float(d), target, _lens(rng))
                           for a, e, d in zip(az, el, dist))
        rig = make_rig(("FC1", "FC2", "FC3"), placements)
        seen = in_view(rig, _REST_POINTS[:, None, :] + _HAND_EXTENT[None])  # (3, 4, 7)
        if np.all(seen[:2].all(axis=-1).any(axis=0)) and np.all(seen[2].mean(axis=-1) > 0.5):
            return placements
    raise RuntimeError("no camera rig found that sees every resting hand")  # pragma: no cover


def _sample_events(rng: np.random.Generator, n_frames: int) -> tuple[Event, ...]:
    """Events at random times; one hand takes part in one event at a time, at most two run at once."""
    wanted = [kind for kind in EVENT_KINDS for _ in range(rng.integers(0, MAX_COUNT[kind] + 1))]
    wanted = [wanted[i] for i in rng.permutation(len(wanted))]
    events: list[Event] = []
    busy: list[tuple[int, int, set]] = []  # (start, stop, hands)
    hidden_hands: set = set()
    for kind in wanted:
        for _ in range(30):
            person = int(rng.integers(0, 2))
            side = str(rng.choice(["Left", "Right"]))
            camera = int(rng.integers(0, 2))
            if kind == "hidden":
                if (person, side) in hidden_hands:
                    continue
                hidden_hands.add((person, side))
                events.append(Event(kind, 0, n_frames, person, side, camera))
                break
            lo, hi = DURATIONS_FRAMES[kind]
            duration = min(int(rng.integers(lo, hi + 1)), n_frames)
            start = int(rng.integers(0, n_frames - duration + 1))
            stop = start + duration
            if kind == "lean":
                hands, side, camera = {(person, "Left"), (person, "Right")}, None, None
            elif kind == "leave":
                hands, camera = {(person, side)}, None
            else:
                hands = {(person, side), partner_of(person, side)}
            # a 5-frame gap between events of the same hand; never more than two events at once
            if any(s - 5 < stop and start < e + 5 and hands & h for s, e, h in busy):
                continue
            if max((sum(s <= f < e for s, e, _ in busy) for f in range(start, stop)), default=0) >= 2:
                continue
            busy.append((start, stop, hands))
            events.append(Event(kind, start, stop, person, side, camera))
            break
    return tuple(sorted(events, key=lambda e: (e.start, EVENT_KINDS.index(e.kind), e.person, e.side or "")))


def sample_scenario(seed: int, n_frames: int) -> Scenario:
    """A random scenario of ``n_frames`` frames, deterministic from ``seed``."""
    if n_frames < 1:
        raise ValueError(f"n_frames must be >= 1, got {n_frames}")
    rng = np.random.default_rng([int(seed), _STREAM])
    cameras = _sample_rig(rng)
    events = _sample_events(rng, n_frames)
    person_scale = rng.uniform(*HAND_SCALE_RANGE, 2)
    hand_scale = tuple(float(person_scale[p] * rng.uniform(0.98, 1.02)) for p, _ in HAND_KEYS)
    tones = rng.choice(len(SKIN_RGB), 2)
    skin = tuple(tuple(float(v) for v in np.clip(np.array(SKIN_RGB[i][::-1]) / 255.0 * rng.uniform(0.95, 1.05, 3),
                                                  0, 1)) for i in tones)
    cloth = tuple(tuple(float(v) for v in rng.uniform(0.08, 0.75, 3)) for _ in range(2))
    short = tuple(bool(v) for v in rng.random(2) < 0.35)
    roll = tuple(float(v) for v in rng.uniform(20.0, 75.0, 4))
    pitch = tuple(float(v) for v in rng.uniform(14.0, 40.0, 4))
    yaw = tuple(float(v) for v in rng.uniform(14.0, 40.0, 4))
    lo, hi = GESTURE_PERIOD_RANGE_FRAMES
    mean = np.exp(rng.uniform(np.log(lo), np.log(hi), 4))
    periods = tuple((float(max(lo, 0.7 * m)), float(min(hi, 1.3 * m))) for m in mean)
    lean = tuple(float(v) for v in rng.uniform(*LEAN_RANGE_MM, 2))
    return Scenario(int(seed), int(n_frames), cameras, events, hand_scale, skin, cloth, short, roll, pitch, yaw,
                    periods, lean)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m hands3d.synthetic.scenario",
                                     description="Render one randomised scenario session and print the scenario.")
    parser.add_argument("--seed", type=int, required=True, help="scenario and render seed (>= 1000: reporting)")
    parser.add_argument("--frames", type=int, required=True, help="number of frames")
    parser.add_argument("--out", required=True, help="output folder (videos, calibrations, ground truth, scenario)")
    parser.add_argument("--cameras", nargs="+", default=["FC1", "FC2"], help="camera names (2 or 3)")
    parser.add_argument("--fps", type=float, default=25.0)
    args = parser.parse_args(argv)
    if not 2 <= len(args.cameras) <= 3:
        parser.error(f"--cameras: 2 or 3 names, got {args.cameras}")
    if args.frames < 1:
        parser.error(f"--frames must be >= 1, got {args.frames}")
    from hands3d.synthetic.session import synthesize_session

    scenario = sample_scenario(args.seed, args.frames)
    synthesize_session(args.out, n_frames=args.frames, seed=args.seed, cameras=args.cameras, fps=args.fps,
                       scenario=scenario)
    json.dump(scenario.to_json(), sys.stdout, indent=1)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
