"""hands3d: 3D hand landmarks from synchronised, calibrated multi-camera video."""

__version__ = "0.1.0"
