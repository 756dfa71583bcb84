"""Synthesise one demo session: two videos, their calibrations and the exact 3D ground truth."""

from __future__ import annotations

import json
import logging
import time
from contextlib import ExitStack
from pathlib import Path
from typing import TYPE_CHECKING, Iterator, Sequence

import cv2
import numpy as np
import pandas as pd

from hands3d.geometry.camera import Camera
from hands3d.io.atomic import atomic_output
from hands3d.io.calibration import write_opencv_yaml
from hands3d.io.tables import write_table
from hands3d.synthetic.hand_model import forward_kinematics, hand_solids
from hands3d.synthetic.render import Lighting, Rasterizer, Solids, lens_warp
from hands3d.synthetic.scene import (
    HAND_KEYS,
    Appearance,
    SceneMotion,
    SceneRig,
    arm_solids,
    make_appearance,
    make_motion,
    make_rig,
    render_room,
    torso_solids,
)

if TYPE_CHECKING:
    from hands3d.synthetic.scenario import Scenario

log = logging.getLogger(__name__)

#: bumped whenever the rendered output of a given seed changes
GENERATOR_VERSION = "3"  # 2: a hidden hand's forearm is hidden with it; 3: walls are seen from inside the room only
#: earlier versions whose images are the same as today's for sessions whose cameras all stand inside the room
SAME_INSIDE_THE_ROOM = ("2",)
NOISE_SIGMA = 2.2
#: light direction in the scene frame (towards the light): above, slightly behind the cameras
LIGHT_SCENE = np.array([-0.25, -0.45, 1.0])
#: the palm side is lighter and pinker than the back of the hand; nails pinkish white (BGR 0-1)
PALM_BGR = np.array([0.80, 0.82, 0.98])
NAIL_BGR = np.array([0.86, 0.86, 0.97])


def scene_joints(motion: SceneMotion) -> dict[tuple[int, str], np.ndarray]:
    """(F, 21, 3) scene-frame joints of every hand."""
    return {key: forward_kinematics(h.shape, h.pose, h.side) for key, h in motion.hands.items()}


def ground_truth_table(motion: SceneMotion, rig: SceneRig) -> pd.DataFrame:
    """One row per (frame, person, side, landmark), world = first camera's frame, mm, sorted."""
    joints = scene_joints(motion)
    n = motion.n_frames
    parts = []
    for person, side in sorted(HAND_KEYS):
        xyz = rig.scene_to_world(joints[(person, side)])  # (F, 21, 3)
        parts.append(pd.DataFrame({
            "frame": np.repeat(np.arange(n, dtype=np.int32), 21),
            "person": np.full(n * 21, person, dtype=np.int8),
            "side": np.full(n * 21, side, dtype=object),
            "landmark": np.tile(np.arange(21, dtype=np.int8), n),
            "X": xyz[..., 0].ravel(), "Y": xyz[..., 1].ravel(), "Z": xyz[..., 2].ravel(),
        }))
    df = pd.concat(parts, ignore_index=True)
    return df.sort_values(["frame", "person", "side", "landmark"], kind="mergesort").reset_index(drop=True)


class SessionRenderer:
    """Renders the frames of one synthetic session, camera by camera (deterministic from the seed).

    scenario: None for the demo scene (fixed rig and scripted events), else a ``Scenario`` (rig, events,
    motion style and appearance; its ``n_frames`` must match). The seed still drives the smooth random motion,
    colours and noise.
    """

    def __init__(self, n_frames: int, seed: int, cameras: Sequence[str] = ("FC1", "FC2"), fps: float = 25.0,
                 scenario: "Scenario | None" = None):
        if n_frames < 1:
            raise ValueError(f"n_frames must be >= 1, got {n_frames}")
        if scenario is not None and scenario.n_frames != n_frames:
            raise ValueError(f"scenario of seed {scenario.seed} has {scenario.n_frames} frames, asked for {n_frames}")
        self.seed = int(seed)
        self.scenario = scenario
        rng = np.random.default_rng(self.seed)
        self.rig = make_rig(tuple(cameras), None if scenario is None else scenario.cameras)
        self.appearance: Appearance = make_appearance(rng)
        if scenario is None:
            self.motion = make_motion(rng, n_frames, fps)
        else:
            self.appearance = scenario.dress(self.appearance)
            centres = np.stack([-R.T @ T for R, T in self.rig.scene_cameras])
            self.motion = make_motion(rng, n_frames, fps, scenario.events, scenario.motion_style(fps), centres)
        self.joints = scene_joints(self.motion)

    @property
    def cameras(self) -> tuple[Camera, ...]:
        return self.rig.cameras

    def arm_solids(self, frame: int, camera_index: int | None = None) -> Solids:
        """Sleeved arms at ``frame``, scene frame (rendered at half resolution); without the forearms of the hands
        hidden from camera ``camera_index``."""
        hidden = frozenset() if camera_index is None else frozenset(self.hidden_hands(camera_index))
        return arm_solids(self.motion, frame, self.appearance, hidden)

    def hidden_hands(self, camera_index: int) -> set[tuple[int, str]]:
        """The hands the scenario leaves out of this camera's images (their ground truth is unchanged)."""
        if self.scenario is None:
            return set()
        return self.scenario.hidden_hands(camera_index)

    def solids(self, frame: int, camera_index: int | None = None) -> Solids:
        """The hands at ``frame``, scene frame (without those hidden from camera ``camera_index``)."""
        solids = Solids()
        hidden = set() if camera_index is None else self.hidden_hands(camera_index)
        for (person, side), hand in self.motion.hands.items():
            if (person, side) in hidden:
                continue
            hs = hand_solids(hand.shape, self.joints[(person, side)][frame], hand.pose.R[frame], side)
            tone = self.appearance.skin[person]
            skin = np.append(tone, 0.07)
            palm = np.concatenate([hs.palm_normal, np.clip(0.62 * tone + 0.38 * PALM_BGR, 0, 1)])
            nail = np.append(np.clip(0.55 * tone + 0.45 * NAIL_BGR, 0, 1), 0.25)
            solids.add_cones(hs.cone_a, hs.cone_b, hs.cone_ra, hs.cone_rb, skin)
            solids.add_ellipsoids(hs.ellipsoid_center, hs.ellipsoid_axes, skin, palm)
            solids.add_ellipsoids(hs.nail_center, hs.nail_axes, nail)
        return solids

    def frames(self, camera_index: int) -> Iterator[np.ndarray]:
        """The distorted BGR frames (720, 1280, 3) uint8 of one camera, in order."""
        camera = self.rig.cameras[camera_index]
        R, T = self.rig.scene_cameras[camera_index]
        warp = lens_warp(camera)
        rng = np.random.default_rng([self.seed, camera_index])
        colour, depth = render_room(warp.rays, R, T, self.appearance, rng)
        light = R @ (LIGHT_SCENE / np.linalg.norm(LIGHT_SCENE))
        raster = Rasterizer(warp, colour, depth, Lighting(to_light=light))
        leaning = self.motion.leaning()
        still = tuple(p for p in (0, 1) if p not in leaning)
        raster.add_static(torso_solids(self.motion, self.appearance, still).transformed(R, T))
        w, h = camera.image_size
        pad = 64
        noise_field = np.clip(np.round(rng.normal(0.0, NOISE_SIGMA, (h + pad, w + pad, 3))), -8, 8).astype(np.int16)
        for frame in range(self.motion.n_frames):
            coarse = self.arm_solids(frame, camera_index)
            if leaning:  # a leaning torso moves: drawn every frame with the sleeves
                coarse.extend(torso_solids(self.motion, self.appearance, leaning, frame))
            canvas = raster.render(self.solids(frame, camera_index).transformed(R, T), coarse.transformed(R, T))
            oy, ox = rng.integers(0, pad, 2)
            yield raster.finish(canvas, noise_field[oy:oy + h, ox:ox + w])


def synthesize_session(out_dir: str | Path, *, n_frames: int, seed: int, cameras: Sequence[str] = ("FC1", "FC2"),
                       fps: float = 25.0, scenario: "Scenario | None" = None) -> None:
    """Render a synthetic two-person session into ``out_dir``.

    Writes ``{camera}.mp4`` (1280x720, ``fps``, mp4v), ``{camera}.yaml`` (OpenCV calibration,
    world = first camera's frame, mm) and ``ground_truth.parquet`` (frame, person, side, landmark,
    X, Y, Z mm). With a ``scenario`` also ``scenario.json`` (``Scenario.to_json``), which the ground
    truth's metadata repeats under ``scenario`` (a JSON string). Every file is written under a temporary
    name and renamed at the end. Deterministic from ``seed`` (and the scenario).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    cameras = tuple(str(c) for c in cameras)
    renderer = SessionRenderer(n_frames, seed, cameras, fps, scenario)
    # every output under a temporary name, all renamed when the last is written, all removed on failure
    with ExitStack() as outputs:
        for index, camera in enumerate(renderer.cameras):
            tmp = outputs.enter_context(atomic_output(out_dir / f"{camera.name}.mp4"))
            writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), float(fps), camera.image_size)
            if not writer.isOpened():
                raise OSError(f"camera {camera.name}: cannot open video writer for {tmp}")
            start = time.perf_counter()
            try:
                for i, frame in enumerate(renderer.frames(index)):
                    writer.write(frame)
                    if (i + 1) % 50 == 0 and i + 1 < n_frames:
                        elapsed = time.perf_counter() - start
                        log.info("camera %s: %d/%d frames (%.1f frames/s)", camera.name, i + 1, n_frames,
                                 (i + 1) / max(elapsed, 1e-9))
            finally:
                writer.release()
            elapsed = time.perf_counter() - start
            log.info("camera %s: rendered %d frames in %.1f s (%.1f frames/s)", camera.name, n_frames, elapsed,
                     n_frames / max(elapsed, 1e-9))
            write_opencv_yaml(outputs.enter_context(atomic_output(out_dir / f"{camera.name}.yaml")), camera)
        gt = ground_truth_table(renderer.motion, renderer.rig)
        metadata = {"world_frame": f"camera {cameras[0]} (mm)", "cameras": list(cameras),
                    "seed": int(seed), "n_frames": int(n_frames), "fps": float(fps),
                    "generator": f"hands3d.synthetic v{GENERATOR_VERSION}"}
        if scenario is not None:
            text = json.dumps(scenario.to_json(), indent=1)
            metadata["scenario"] = text
            outputs.enter_context(atomic_output(out_dir / "scenario.json")).write_text(text + "\n")
        write_table(gt, outputs.enter_context(atomic_output(out_dir / "ground_truth.parquet")), "ground_truth",
                    metadata=metadata)
    log.info("session %s: %d frames, cameras %s, seed %d", out_dir, n_frames, ", ".join(cameras), seed)
