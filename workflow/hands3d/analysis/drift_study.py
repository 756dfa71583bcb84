"""Is a camera bumped during a finished run's session found, and where? Drift detection on its real landmarks.

The bump is simulated exactly on the run's own detections: from frame ``--frames`` on, the landmark pixels of
camera ``--camera`` are warped as that camera turned by ``--degrees`` about an axis would have seen them
(undistorted to normalised rays with the camera's lens model, the rays turned, projected again; a pure rotation
needs no depth). Axes: the camera's own x, y and z and ``--random-axes`` random ones (``--seed``). The
session's tracks are the run's (the warp keeps every detection's identity) or, with ``--reassociate``, the
association rerun on the warped landmarks with the given cameras, as the workflow would. Drift detection then
runs with the given calibration and the run's config (:func:`hands3d.reconstruction.drift.detect_drift` on
:func:`hands3d.reconstruction.calibration_refinement.stereo_candidates`).

Printed: one row per case (no bump, then axis x frame): what was detected, of which camera, the change frame
and its error, the median shift of the bumped landmarks (px), the statistics against the threshold, the step;
then the worst case; then the drift time.

    python -m hands3d.analysis.drift_study --workdir RUN --session S
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from hands3d.analysis.comparison import finished_run
from hands3d.analysis.run_cli import run_parser
from hands3d.association.body_tracks import associate_with_bodies
from hands3d.association.params import AssociationParams
from hands3d.association.persons import BodyIdentityParams
from hands3d.geometry.camera import Camera
from hands3d.geometry.projection import project, undistort_normalized
from hands3d.geometry.refinement import rotation_exp
from hands3d.io.tables import read_table
from hands3d.reconstruction.calibration_refinement import RefinementParams, stereo_candidates
from hands3d.reconstruction.drift import detect_drift


def bumped_landmarks(table: pd.DataFrame, camera: Camera, rotation: np.ndarray, frame: int) -> pd.DataFrame:
    """The landmarks table of `camera` with the pixels (x, y) of frames >= `frame` as the camera turned by the
    rotation vector `rotation` (3,) rad, in its own frame (R <- exp([w]x) R), sees them."""
    out = table.copy()
    rows = (out["frame"] >= frame).to_numpy()
    xy = undistort_normalized(out.loc[rows, ["x", "y"]].to_numpy(dtype=np.float64), camera)
    rays = np.concatenate([xy, np.ones((len(xy), 1))], axis=1) @ rotation_exp(rotation).T
    at_origin = replace(camera, R=np.eye(3), T=np.zeros(3))
    out.loc[rows, ["x", "y"]] = project(rays, at_origin)
    return out


def axes(n_random: int, seed: int) -> dict[str, np.ndarray]:
    """Unit rotation axes (camera frame): x, y, z and `n_random` random ones."""
    out = {"x": np.eye(3)[0], "y": np.eye(3)[1], "z": np.eye(3)[2]}
    rng = np.random.default_rng(seed)
    for k in range(n_random):
        a = rng.normal(size=3)
        out[f"random{k + 1}"] = a / np.linalg.norm(a)
    return out


def main() -> None:
    parser = run_parser(__doc__)
    parser.add_argument("--camera", type=int, default=1, help="index of the bumped camera (0 is the reference)")
    parser.add_argument("--degrees", type=float, default=1.0)
    parser.add_argument("--frames", type=int, nargs="+", default=[40, 75, 110], help="first frames of the bump")
    parser.add_argument("--random-axes", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--reassociate", action="store_true", help="associate the warped landmarks again")
    args = parser.parse_args()
    if args.camera < 1:
        parser.error("--camera: camera 0 is the reference; bump another")
    run = finished_run(args.workdir, args.configfile, args.session)
    cameras, config = run.cameras, run.config
    params = RefinementParams.from_dict(config["refinement"])
    tracks = read_table(Path(args.workdir) / "results" / args.session / "tracks.parquet", "tracks")
    name = cameras[args.camera].name

    def detect(landmarks):
        used = tracks
        if args.reassociate:
            used = associate_with_bodies(landmarks, run.bodies, cameras,
                                         AssociationParams.from_dict(config["association"]),
                                         BodyIdentityParams.from_dict(config["body_identity"]))
        started = time.perf_counter()
        candidates = stereo_candidates(landmarks, used, cameras, params)
        gathered = time.perf_counter()
        drift = detect_drift(candidates, cameras, params)
        return drift, gathered - started, time.perf_counter() - gathered, len(candidates.frames)

    rows, times = [], []
    cases = [("none", None, None)] + [(axis, vector, frame)
                                      for axis, vector in axes(args.random_axes, args.seed).items()
                                      for frame in args.frames]
    for axis, vector, frame in cases:
        landmarks = dict(run.landmarks)
        shift = 0.0
        if vector is not None:
            landmarks[name] = bumped_landmarks(landmarks[name], cameras[args.camera],
                                               np.radians(args.degrees) * vector, frame)
            moved = (landmarks[name][["x", "y"]] - run.landmarks[name][["x", "y"]]).to_numpy()
            shift = float(np.median(np.linalg.norm(moved[(run.landmarks[name]["frame"] >= frame).to_numpy()],
                                                   axis=1)))
        drift, gather_s, drift_s, points = detect(landmarks)
        times.append((gather_s, drift_s))
        test = drift["cameras"][name]
        found = drift["change_frame"]
        rows.append({
            "axis": axis, "axis_xyz": "" if vector is None else np.array2string(vector, precision=2),
            "shift_px": shift, "bump_frame": frame, "candidates": points, "detected": drift["detected"],
            "camera": drift["camera"], "change_frame": found,
            "error_frames": (abs(found - frame) if frame is not None and found is not None else None),
            "step_deg": test["step_deg"], "step_stat": test["step_statistic"], "trend_deg": test["trend_deg"],
            "trend_stat": test["trend_statistic"], "dispersion": test["dispersion"], "threshold": test["threshold"],
        })
    table = pd.DataFrame(rows)
    with pd.option_context("display.width", 250, "display.max_columns", 30, "display.float_format", "{:.3f}".format):
        print(table.to_string(index=False))
    bumps = table[table["bump_frame"].notna()]
    missed = int((bumps["detected"] != "bump").sum())
    errors = bumps["error_frames"].dropna()
    quiet = table[table["bump_frame"].isna()]
    print(f"\nbumps of {args.degrees:g} deg: {len(bumps) - missed}/{len(bumps)} detected, worst localisation error "
          f"{errors.max() if len(errors) else float('nan'):g} frames, lowest step statistic "
          f"{bumps['step_stat'].min():.3g}; no bump: {'false alarm' if (quiet['detected'] != 'none').any() else 'none'}"
          f" (step statistic {quiet['step_stat'].max():.3g}, trend {quiet['trend_stat'].max():.3g}; threshold "
          f"{params.drift_threshold:g})")
    gather, drift_time = np.median(np.array(times), axis=0)
    print(f"time per case (median): candidates {gather:.3f} s, drift detection {drift_time:.3f} s")


if __name__ == "__main__":
    main()
