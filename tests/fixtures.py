"""Shared test fixtures: a UDIVA-like calibrated stereo rig, synthetic hands with exact geometry, synthetic
MediaPipe output of known hands, and synthetic bodies with a ring of cameras (imported by the tests; the pytest
fixtures are in conftest.py)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from hands3d.association.associate import AssociationParams, associate
from hands3d.body_skeleton import N_BODY_LANDMARKS
from hands3d.geometry.camera import Camera
from hands3d.geometry.projection import project
from hands3d.io.tables import conform, empty_table
from hands3d.reconstruction.params import ReconstructionParams

#: the repository and the test data folder
REPO = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "data"


def _orthonormal(R: np.ndarray) -> np.ndarray:
    u, _, vt = np.linalg.svd(R)
    return u @ vt


def udiva_like_rig() -> list[Camera]:
    """Two cameras about 90 degrees apart with UDIVA's lenses (k1 about -0.38); world = camera 1, mm."""
    cam1 = Camera("FC1", K=[[1717.75, 0, 622.75], [0, 1537.85, 394.49], [0, 0, 1]],
                  dist=[-0.3789, 0.2004, 0, 0, 0], R=np.eye(3), T=np.zeros(3), image_size=(1280, 720))
    R2 = _orthonormal(np.array([[0.06783436, 0.16412933, -0.98410369],
                                [-0.1399054, 0.97819436, 0.15350007],
                                [0.98783854, 0.12726884, 0.08931777]]))
    cam2 = Camera("FC2", K=[[1699.26, 0, 653.08], [0, 1521.33, 388.14], [0, 0, 1]],
                  dist=[-0.3815, 0.2191, 0, 0, 0], R=R2, T=[1335.7205, -177.9507, 1135.2378],
                  image_size=(1280, 720))
    return [cam1, cam2]


#: a right hand, wrist at the origin, fingers along +y, palm facing -z (mm)
TEMPLATE_HAND = np.array([
    [0, 0, 0],
    [-25, 20, -5], [-40, 40, -10], [-52, 60, -12], [-62, 78, -14],
    [-22, 90, 0], [-25, 130, 0], [-26, 155, 0], [-27, 175, 0],
    [0, 92, 0], [0, 135, 0], [0, 162, 0], [0, 184, 0],
    [20, 88, 0], [22, 128, 0], [23, 152, 0], [24, 172, 0],
    [38, 80, 0], [42, 108, 0], [44, 126, 0], [45, 142, 0],
], dtype=float)


def hand_points(wrist: np.ndarray, angle: float = 0.0) -> np.ndarray:
    """(21, 3) landmarks of the template hand rotated by `angle` about the camera-1 z axis, at `wrist`."""
    c, s = np.cos(angle), np.sin(angle)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    return TEMPLATE_HAND @ R.T + np.asarray(wrist, float)


def landmarks_from_hands(hands: dict[int, list[np.ndarray | None]], camera: Camera,
                         noise_px: float = 0.0, seed: int = 0) -> pd.DataFrame:
    """Landmarks table of one camera from 3D hands: hands[frame] = list of (21, 3) arrays (None = not seen)."""
    rng = np.random.default_rng(seed)
    rows = []
    for frame, frame_hands in hands.items():
        detection = 0
        for points in frame_hands:
            if points is None:
                continue
            uv = project(points, camera) + rng.normal(0, noise_px, (21, 2)) * (noise_px > 0)
            rows.append(pd.DataFrame({
                "frame": frame, "detection": detection, "landmark": np.arange(21),
                "x": uv[:, 0], "y": uv[:, 1], "z": 0.0, "wx": 0.0, "wy": 0.0, "wz": 0.0,
                "handedness": "Right", "handedness_score": 0.9,
            }))
            detection += 1
    return conform(pd.concat(rows), "landmarks") if rows else empty_table("landmarks")


WIDTH, HEIGHT = 1280, 720


CAMERAS = udiva_like_rig()

# ---------------------------------------------------------------------------------------- synthetic hands
# Right hand in its own frame (mm): fingers along +y, back of the hand towards +z, thumb towards -x.
_MCP = {5: (-25.0, 85.0), 9: (-5.0, 88.0), 13: (15.0, 83.0), 17: (33.0, 75.0)}
_PHALANGES = {5: (40.0, 24.0, 20.0), 9: (45.0, 28.0, 22.0), 13: (42.0, 26.0, 21.0), 17: (33.0, 19.0, 18.0)}
_THUMB = np.array([[-20.0, 25.0, -8.0], [-38.0, 48.0, -14.0], [-50.0, 70.0, -18.0], [-58.0, 88.0, -20.0]])


def hand_template(side: str, curl: float) -> np.ndarray:
    """(21, 3) hand in its own frame; curl in radians per joint (flexion towards the palm, -z)."""
    joints = np.zeros((21, 3))
    joints[1:5] = _THUMB
    joints[1:5, 2] -= 20.0 * curl  # opposition: the thumb moves palmar as the hand closes
    for mcp, (x, y) in _MCP.items():
        joints[mcp] = (x, y, 0.0)
        angle, pos = 0.0, np.array([x, y, 0.0])
        for k, length in enumerate(_PHALANGES[mcp]):
            angle += curl * (0.8, 1.0, 0.7)[k]
            pos = pos + length * np.array([0.0, np.cos(angle), -np.sin(angle)])
            joints[mcp + 1 + k] = pos
    if side == "Left":
        joints[:, 0] *= -1.0
    return joints


def _rotation(yaw: float, pitch: float, roll: float) -> np.ndarray:
    return cv2.Rodrigues(np.array([pitch, yaw, roll]))[0]


def hand_pose(side: str, wrist: np.ndarray, pointing: np.ndarray, curl: float, roll: float = 0.0) -> np.ndarray:
    """(21, 3) world joints: wrist at `wrist`, fingers towards `pointing` (world direction), palm down."""
    f = pointing / np.linalg.norm(pointing)
    down = np.array([0.0, 1.0, 0.0])  # camera-1 y points down: "palm down" = palmar side towards +y
    dorsal = -down - np.dot(-down, f) * f
    dorsal /= np.linalg.norm(dorsal)
    x = np.cross(f, dorsal)  # local x completes (x, y=f, z=dorsal) as a right-handed frame
    basis = np.stack([x, f, dorsal], axis=1)
    if roll:
        basis = basis @ cv2.Rodrigues(np.array([0.0, roll, 0.0]))[0]
    return hand_template(side, curl) @ basis.T + wrist


def project_cv2(points: np.ndarray, camera: Camera) -> np.ndarray:
    rvec = cv2.Rodrigues(camera.R)[0]
    uv, _ = cv2.projectPoints(points.reshape(-1, 1, 3).astype(np.float64), rvec, camera.T, camera.K, camera.dist)
    return uv.reshape(points.shape[:-1] + (2,))


def look_at(name: str, centre: np.ndarray, target: np.ndarray) -> Camera:
    """A camera at `centre` looking at `target`, image rows along world +y (down)."""
    z = (target - centre) / np.linalg.norm(target - centre)
    y = np.array([0.0, 1.0, 0.0]) - z[1] * z
    y /= np.linalg.norm(y)
    R = np.stack([np.cross(y, z), y, z])
    return Camera(name, CAMERAS[0].K, np.array([-0.3, 0.15, 0.0, 0.0, 0.0]), R, -R @ centre, (WIDTH, HEIGHT))


def render_detections(hands: dict[str, np.ndarray], *, seed: int = 0, noise_px: float = 3.0,
                      drop: dict[tuple[str, int], np.ndarray] | None = None, drop_rate: float = 0.0,
                      labels: str = "true", shuffle: bool = True, cameras: list[Camera] | None = None,
                      world: bool = False) -> tuple[dict[str, pd.DataFrame], pd.DataFrame]:
    """Synthetic MediaPipe output of known hands (with `world`, exact MediaPipe world landmarks, else zeros).

    hands: key "person/side" -> (F, 21, 3) world joints (NaN frames = absent).
    drop: (key, camera index) -> (F,) bool, True where that camera misses that hand.
    labels: "true" (MediaPipe label = true side), "swapped" (always wrong) or "random".
    Returns (landmarks per camera, truth table: frame, camera, detection, key).
    """
    rng = np.random.default_rng(seed)
    keys = list(hands)
    n_frames = next(iter(hands.values())).shape[0]
    tables, truth = {}, []
    for c, camera in enumerate(cameras or CAMERAS):
        rows = []
        for f in range(n_frames):
            order = rng.permutation(len(keys)) if shuffle else np.arange(len(keys))
            det = 0
            for k in order:
                key = keys[k]
                joints = hands[key][f]
                if not np.isfinite(joints).all():
                    continue
                if drop and (key, c) in drop and drop[(key, c)][f]:
                    continue
                if drop_rate and rng.random() < drop_rate:
                    continue
                uv = project_cv2(joints, camera) + rng.normal(0.0, noise_px, (21, 2))
                inside = (uv[:, 0] >= 0) & (uv[:, 0] < WIDTH) & (uv[:, 1] >= 0) & (uv[:, 1] < HEIGHT)
                if inside.mean() < 0.8 or camera.to_camera(joints)[:, 2].min() <= 0:
                    continue
                side = key.split("/")[1]
                if labels == "swapped":
                    side = "Left" if side == "Right" else "Right"
                elif labels == "random":
                    side = rng.choice(["Left", "Right"])
                score = float(rng.uniform(0.55, 0.99))
                w = mediapipe_world(joints, camera) if world else np.zeros((21, 3))
                for lm in range(21):
                    rows.append((f, det, lm, uv[lm, 0], uv[lm, 1], 0.0, w[lm, 0], w[lm, 1], w[lm, 2], side, score))
                truth.append((f, camera.name, det, key))
                det += 1
        tables[camera.name] = pd.DataFrame(rows, columns=["frame", "detection", "landmark", "x", "y", "z", "wx",
                                                           "wy", "wz", "handedness", "handedness_score"]).astype(
            {"frame": "int32", "detection": "int8", "landmark": "int8"})
    return tables, pd.DataFrame(truth, columns=["frame", "camera", "detection", "key"])


def associated(landmarks: dict[str, pd.DataFrame], truth: pd.DataFrame, params: AssociationParams) -> pd.DataFrame:
    """The association's tracks table of :func:`render_detections`' output (CAMERAS), each row with its true hand
    (`key`)."""
    return associate(landmarks, CAMERAS, params).merge(truth, on=["frame", "camera", "detection"])


def mediapipe_world(joints: np.ndarray, camera: Camera) -> np.ndarray:
    """(21, 3) world joints -> (21, 3) exact MediaPipe world landmarks: metres, about the hand's centre, in the axes
    of a camera looking straight along the ray through that centre (as hands3d.reconstruction.mediapipe_shape
    reads them)."""
    from hands3d.reconstruction.mediapipe_shape import rays_through_centres

    in_camera = camera.to_camera(joints)
    rot = rays_through_centres(project_cv2(joints, camera)[None], camera)[0]
    return (in_camera - in_camera.mean(axis=0)) @ rot / 1000.0  # rot^T per row


def smooth(n: int, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """(n, 3) smooth path from start to end (cosine ease)."""
    s = 0.5 - 0.5 * np.cos(np.linspace(0.0, np.pi, n))
    return start + s[:, None] * (end - start)


def wobble(n: int, seed: int, amplitude: float = 25.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.arange(n)[:, None]
    phase = rng.uniform(0, 2 * np.pi, (1, 3))
    period = rng.uniform(40, 90, (1, 3))
    return amplitude * np.sin(2 * np.pi * t / period + phase)


def scene(n: int = 60, seed: int = 0, paths: dict[str, np.ndarray] | None = None) -> dict[str, np.ndarray]:
    """Two persons facing each other along camera-1 x, each with a left and a right hand above the table.

    Person 0 sits at -x (hands point +x), person 1 at +x (hands point -x).
    Default wrist positions may be overridden by `paths` (key -> (n, 3) wrist path).
    """
    base = {"0/Left": (-280.0, 50.0, 1150.0), "0/Right": (-280.0, 50.0, 1450.0),
            "1/Right": (280.0, 50.0, 1150.0), "1/Left": (280.0, 50.0, 1450.0)}
    hands = {}
    for k, (key, wrist) in enumerate(base.items()):
        person, side = key.split("/")
        pointing = np.array([1.0, 0.0, 0.0]) if person == "0" else np.array([-1.0, 0.0, 0.0])
        path = paths[key] if paths and key in paths else np.array(wrist) + wobble(n, seed * 10 + k)
        curl = 0.35 + 0.3 * np.sin(np.arange(n) / (7.0 + k))
        hands[key] = np.array([hand_pose(side, path[f], pointing, curl[f]) for f in range(n)])
    return hands


def flat_stretch_scene(curl_in_stretch: float, n: int = 90, seed: int = 5) -> dict[str, np.ndarray]:
    """:func:`scene` where person 0's right hand stretches its fingers back (curl `curl_in_stretch`, frames 30-65):
    with -0.3 its chirality looks like a left hand's (-0.13; the renders' flat hands triangulate to -0.1 to -0.4 from
    MediaPipe's landmarks), while :func:`render_detections` goes on labelling it by its side."""
    hands = scene(n, seed=seed)
    wrists = hands["0/Right"][:, 0].copy()
    curl = 0.35 + 0.3 * np.sin(np.arange(n) / 8.0)
    curl[30:66] = curl_in_stretch
    hands["0/Right"] = np.array([hand_pose("Right", wrists[f], np.array([1.0, 0.0, 0.0]), curl[f])
                                 for f in range(n)])
    return hands


def ground_truth_table(hands: dict[str, np.ndarray]) -> pd.DataFrame:
    """The ground_truth table (frame, person, side, landmark, X, Y, Z) of hands keyed "person/side" -> (F, 21, 3)
    (NaN frames absent)."""
    rows = []
    for key, joints in hands.items():
        person, side = key.split("/")
        for f in np.flatnonzero(np.isfinite(joints).all(axis=(1, 2))):
            rows += [(int(f), int(person), side, lm, *joints[f, lm]) for lm in range(21)]
    return pd.DataFrame(rows, columns=["frame", "person", "side", "landmark", "X", "Y", "Z"])


def write_video(path, n_frames: int = 5, size=(64, 48), fps: float = 25.0) -> None:
    """A small mp4 whose frame i is uniformly grey level 20 i."""
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, size)
    for i in range(n_frames):
        writer.write(np.full((size[1], size[0], 3), 20 * i, np.uint8))
    writer.release()


def steps(**sections) -> ReconstructionParams:
    """Reconstruction settings: stereo only, with the given sections (e.g. ``bones=BoneParams()``) replacing
    theirs; a given optional step is on as its settings say."""
    return replace(ReconstructionParams.stereo_only(), **sections)


# ---------------------------------------------------------------------------------------------- bodies
#: a person standing at the origin facing +y, z up (mm): MediaPipe Pose's 33 landmarks, their left at -x
STANDING = np.zeros((N_BODY_LANDMARKS, 3))
STANDING[0] = (0, 90, 1650)  # nose
for k, x in zip(range(1, 7), (-20, -35, -50, 20, 35, 50)):  # eyes inner/centre/outer, left then right
    STANDING[k] = (x, 80, 1680)
STANDING[7], STANDING[8] = (-75, 20, 1660), (75, 20, 1660)  # ears
STANDING[9], STANDING[10] = (-25, 85, 1610), (25, 85, 1610)  # mouth
for left, right, point in ((11, 12, (-180, 0, 1450)), (13, 14, (-220, 0, 1170)), (15, 16, (-240, 60, 920)),
                           (17, 18, (-250, 80, 850)), (19, 20, (-235, 95, 845)), (21, 22, (-225, 90, 880)),
                           (23, 24, (-100, 0, 950)), (25, 26, (-110, 30, 520)), (27, 28, (-115, 0, 90)),
                           (29, 30, (-115, -40, 40)), (31, 32, (-120, 130, 20))):
    STANDING[left] = point
    STANDING[right] = (-point[0], point[1], point[2])


def ring_rig(n: int = 4, radius: float = 3000.0, height: float = 1900.0) -> list[Camera]:
    """n cameras on a circle around the origin, 1088x1920 portrait, looking at (0, 0, 900)."""
    cameras = []
    for k in range(n):
        angle = 2 * np.pi * k / n + 0.3
        centre = np.array([radius * np.cos(angle), radius * np.sin(angle), height])
        forward = np.array([0.0, 0.0, 900.0]) - centre
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        down = np.cross(forward, right)
        R = np.stack([right, down, forward])
        cameras.append(Camera(f"cam{k + 1:02d}", K=[[1680, 0, 544], [0, 1680, 960], [0, 0, 1]],
                              dist=[-0.05, 0.14, 0.0, 0.0], R=R, T=-R @ centre, image_size=(1088, 1920)))
    return cameras


def body_at(offset: tuple[float, float, float], turn: float = 0.0) -> np.ndarray:
    """(33, 3) the standing body turned by `turn` radians about z, moved by `offset` (mm)."""
    c, s = np.cos(turn), np.sin(turn)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    return STANDING @ R.T + np.asarray(offset, dtype=float)


def views_of(body: np.ndarray, cameras: list[Camera]) -> np.ndarray:
    """(V, 33, 2) pixels of one body (33, 3) in every camera."""
    return np.stack([project(body, camera) for camera in cameras])


def ghost_scene(n: int = 50) -> tuple[dict[str, np.ndarray], dict[tuple[str, int], np.ndarray]]:
    """Hands A and B placed so that A in camera 1 and B in camera 2 triangulate exactly to one plausible hand G
    (A = G pushed along camera 1's rays, B = G pulled along camera 2's rays); from frame 20 camera 2 loses A
    and camera 1 loses B. Returns (hands, drop) for :func:`render_detections`."""
    c1, c2 = CAMERAS[0].center, CAMERAS[1].center
    g_path = np.array([0.0, 50.0, 1300.0]) + wobble(n, 11, amplitude=15.0)
    ghost = np.array([hand_pose("Right", g_path[f], np.array([1.0, 0.0, 0.2]), 0.4) for f in range(n)])
    hands = {"0/Right": c1 + 1.12 * (ghost - c1), "1/Left": c2 + 0.88 * (ghost - c2)}
    late = np.arange(n) >= 20
    return hands, {("0/Right", 1): late, ("1/Left", 0): late}


def detection_keys(truth: pd.DataFrame, views: list) -> list[np.ndarray]:
    """Per view (in CAMERAS order), the true hand key ("person/side") of each detection row: truth is
    :func:`render_detections`' truth table, views the loaded ViewDetections."""
    out = []
    for camera, view in zip(CAMERAS, views):
        key = truth[truth["camera"] == camera.name].set_index(["frame", "detection"])["key"]
        out.append(key.loc[list(zip(view.frame, view.detection))].to_numpy())
    return out
