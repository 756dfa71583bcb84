"""Calibration files: reading, validation and writing of cameras.

(First piece only: writing. The readers and validation follow.)
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from hands3d.camera import Camera


def write_opencv_yaml(path: str | Path, camera: Camera) -> None:
    """Write one camera as OpenCV FileStorage YAML with keys K, D, R, T, image_width, image_height."""
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    try:
        fs.write("camera_name", camera.name)
        if camera.image_size is not None:
            fs.write("image_width", int(camera.image_size[0]))
            fs.write("image_height", int(camera.image_size[1]))
        fs.write("K", camera.K)
        fs.write("D", camera.dist.reshape(1, -1))
        fs.write("R", camera.R)
        fs.write("T", camera.T.reshape(3, 1))
    finally:
        fs.release()
