"""MediaPipe's metric world landmarks of one view, turned into the camera's axes and the world frame.

MediaPipe reconstructs each hand as if seen along the optical axis (x right, y down, z away from the camera,
metres, origin near the hand's centre). A hand off the axis is seen along the ray through its centre, so its
world landmarks are turned by the rotation taking the optical axis onto that ray.
"""

from __future__ import annotations

import numpy as np

from hands3d.geometry.camera import Camera
from hands3d.geometry.projection import undistort_normalized
from hands3d.skeleton import bone_directions


def rays_through_centres(pixels: np.ndarray, camera: Camera) -> np.ndarray:
    """(H, 21, 2) raw pixels of one view -> (H, 3, 3) the rotations taking the optical axis onto the ray
    through each hand's centre (the mean of its landmarks), in the camera frame."""
    centre = undistort_normalized(np.nanmean(pixels, axis=1), camera)  # (H, 2)
    ray = np.concatenate([centre, np.ones((len(centre), 1))], axis=1)
    ray /= np.linalg.norm(ray, axis=1, keepdims=True)
    return _rotation_from_z(ray)


def mediapipe_directions(world_m: np.ndarray, pixels: np.ndarray, camera: Camera) -> np.ndarray:
    """Unit bone directions in the world frame from MediaPipe's world landmarks of one view.

    world_m: (H, 21, 3) MediaPipe world landmarks (metres, axes of the image: x right, y down, z away
    from the camera); pixels: (H, 21, 2) the detection's raw pixels. MediaPipe reconstructs the hand
    as if seen along the optical axis; it is turned by the rotation taking the optical axis onto the
    ray through the hand's centre, then into the world frame. Returns (H, 20, 3), NaN where missing.
    """
    d_cam = bone_directions(world_m)
    rot = rays_through_centres(pixels, camera)  # (H, 3, 3): optical axis -> ray
    d_cam = np.einsum("hxy,hby->hbx", rot, d_cam)
    return d_cam @ camera.R  # R^T d for row vectors: camera -> world


def image_shape(pixels: np.ndarray, image_depth: np.ndarray, camera: Camera) -> np.ndarray:
    """A hand's shape from MediaPipe's image landmarks alone, in the convention of its world landmarks.

    For hands without world landmarks (MediaPipe Holistic's): pixels (H, 21, 2) raw, image_depth (H, 21) the
    relative depth in pixels (MediaPipe's z has the scale of x). At unit depth, weak perspective, the hand is
    (x, y, z / f) in normalised units; centred and turned back from the ray through its centre onto the optical
    axis, as MediaPipe's world landmarks are. Returns (H, 21, 3) in arbitrary units (a shape: directions and
    ratios, no size), NaN where missing.
    """
    xy = undistort_normalized(pixels, camera)
    cam = np.concatenate([xy, (np.asarray(image_depth, dtype=np.float64) / float(camera.K[0, 0]))[..., None]],
                         axis=-1)
    cam = cam - np.nanmean(cam, axis=1, keepdims=True)
    return np.einsum("hyx,hly->hlx", rays_through_centres(pixels, camera), cam)  # R^T: ray -> optical axis


def _rotation_from_z(target: np.ndarray) -> np.ndarray:
    """(H, 3) unit vectors -> (H, 3, 3) the smallest rotations taking (0, 0, 1) onto them (Rodrigues)."""
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, target)
    s = np.linalg.norm(axis, axis=1)
    c = target[:, 2]
    k = np.zeros((len(target), 3, 3))
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -axis[:, 2], axis[:, 1], -axis[:, 0]
    k -= k.transpose(0, 2, 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.where(s > 1e-12, (1.0 - c) / np.where(s > 1e-12, s * s, 1.0), 0.5)
    return np.eye(3) + k + (k @ k) * f[:, None, None]
