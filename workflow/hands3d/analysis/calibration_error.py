"""What a calibration error costs a finished run's session, and how much of it the calibration refinement wins back.

One camera (``--camera``, default the second) is perturbed: turned about its own centre by ``--rotation-deg``
(about a random axis) and its centre moved by ``--translation-mm`` perpendicular to the baseline to camera 1
(a change of the baseline's length is a change of the rig's scale, which no image measures and the refinement
keeps). For each perturbation the session is associated and reconstructed with the perturbed cameras, without
and with the refinement (library calls, as the workflow runs them, with the run's config), and evaluated
against its ground truth with the true cameras. Printed per perturbation: the stereo MPJPE without and with
refinement, the median reprojection error, the refined camera's remaining rotation (deg) and centre (mm)
error, the guard's decision, and the refinement's and the reconstruction's times.

A second table separates the solver from the detector: the same session's candidate points (triangulated with
the true cameras) projected exactly through the true cameras plus Gaussian noise of ``--noise-px``, refined
from the perturbed cameras (no guard), and the perturbed camera's remaining error.

    python -m hands3d.analysis.calibration_error --workdir RUN --session S
    python -m hands3d.analysis.calibration_error --workdir RUN --session S --perturbations 0:0 1:20 --mode extrinsics
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import pandas as pd

from hands3d.analysis.comparison import finished_run
from hands3d.analysis.run_cli import run_parser
from hands3d.association.body_tracks import associate_with_bodies
from hands3d.association.params import AssociationParams
from hands3d.association.persons import BodyIdentityParams
from hands3d.evaluation.metrics import EvaluationParams, evaluate
from hands3d.evaluation.summary import session_summary
from hands3d.geometry.camera import Camera
from hands3d.geometry.projection import project
from hands3d.geometry.refinement import bundle_adjust, rotation_angle_deg, rotation_exp
from hands3d.geometry.triangulation import triangulate
from hands3d.io.tables import read_table
from hands3d.reconstruction.calibration_refinement import RefinementParams, refine_cameras, sample, stereo_landmarks
from hands3d.reconstruction.params import SECTIONS, ReconstructionParams
from hands3d.reconstruction.pipeline import reconstruct_session


def perturb_camera(camera: Camera, anchor: Camera, rotation_deg: float, translation_mm: float,
                   rng: np.random.Generator) -> Camera:
    """`camera` turned about its centre by `rotation_deg` about a random axis and its centre moved by
    `translation_mm` in a random direction perpendicular to the baseline from `anchor`'s centre, then put back
    at the baseline's length."""
    axis = rng.normal(size=3)
    R = rotation_exp(np.radians(rotation_deg) * axis / np.linalg.norm(axis)) @ camera.R
    baseline = camera.center - anchor.center
    direction = rng.normal(size=3)
    direction -= direction @ baseline / (baseline @ baseline) * baseline
    moved = baseline + translation_mm * direction / np.linalg.norm(direction)
    centre = anchor.center + np.linalg.norm(baseline) * moved / np.linalg.norm(moved)
    return replace(camera, R=R, T=-R @ centre)


def reconstruct(landmarks: Mapping[str, pd.DataFrame], bodies: Mapping[str, pd.DataFrame],
                cameras: Sequence[Camera], truth: pd.DataFrame, true_cameras: Sequence[Camera],
                frames: Mapping[str, int], config: Mapping[str, Any], mode: str) -> dict[str, Any]:
    """The session associated and reconstructed with `cameras` (refined first unless `mode` is "none"), evaluated
    with `true_cameras`: its summary figures, the cameras used, the report and the times (s)."""
    tracks = associate_with_bodies(landmarks, bodies, cameras, AssociationParams.from_dict(config["association"]),
                                   BodyIdentityParams.from_dict(config["body_identity"]))
    started = time.perf_counter()
    report: dict[str, Any] = {}
    if mode != "none":
        refined = refine_cameras(landmarks, tracks, cameras, mode, RefinementParams.from_dict(config["refinement"]))
        cameras, report = refined.cameras, refined.report
    refine_s = time.perf_counter() - started
    params = ReconstructionParams.from_sections({s: config[s] for s in SECTIONS})
    started = time.perf_counter()
    result = reconstruct_session(landmarks, tracks, cameras, params)
    reconstruct_s = time.perf_counter() - started
    threshold = EvaluationParams.from_dict(config["evaluation"]).match_threshold
    metrics = evaluate(result.hands3d, truth, true_cameras, match_threshold=threshold)
    summary = session_summary("", landmarks, frames, tracks, result.hands3d, metrics, result.raw,
                              evaluate(result.raw, truth, true_cameras, match_threshold=threshold))
    return {"summary": summary, "cameras": list(cameras), "report": report, "refine_s": refine_s,
            "reconstruct_s": reconstruct_s}


def _truth(summary: Mapping[str, Any], key: str) -> Any:
    return summary.get(key, summary.get("ground_truth", {}).get(key))


def study_row(rotation_deg: float, translation_mm: float, camera: int, true: dict[str, Any],
              plain: dict[str, Any], refined: dict[str, Any], truth_cameras: Sequence[Camera]) -> dict[str, Any]:
    """One line of the table."""
    fitted = refined["cameras"][camera]
    target = truth_cameras[camera]
    return {
        "rotation_deg": rotation_deg,
        "translation_mm": translation_mm,
        "mpjpe_stereo_true_mm": _truth(true["summary"], "mpjpe_stereo_mm"),
        "mpjpe_stereo_mm": _truth(plain["summary"], "mpjpe_stereo_mm"),
        "mpjpe_stereo_refined_mm": _truth(refined["summary"], "mpjpe_stereo_mm"),
        "reproj_median_px": plain["summary"]["reprojection_error_median_px"],
        "reproj_median_refined_px": refined["summary"]["reprojection_error_median_px"],
        "rotation_error_deg": rotation_angle_deg(fitted.R, target.R),
        "centre_error_mm": float(np.linalg.norm(fitted.center - target.center)),
        "decision": refined["report"]["decision"],
        "refine_s": refined["refine_s"],
        "reconstruct_s": refined["reconstruct_s"],
    }


def unbiased_row(points: np.ndarray, weights: np.ndarray, true_cameras: Sequence[Camera],
                 perturbed: Sequence[Camera], camera: int, noise_px: float, mode: str, params: RefinementParams,
                 rng: np.random.Generator) -> dict[str, Any]:
    """The solver alone: `points` (N, 3) projected through `true_cameras` plus N(0, noise_px) noise, refined from
    `perturbed`; the perturbed camera's remaining rotation (deg) and centre (mm) error and the time (s)."""
    pixels = np.stack([project(points, c) for c in true_cameras], axis=1)
    pixels = pixels + rng.normal(0.0, noise_px, pixels.shape)
    started = time.perf_counter()
    start = triangulate(pixels, weights, perturbed).points
    fit = bundle_adjust(start, pixels, weights, perturbed, mode=mode, loss=params.loss,
                        loss_scale_px=params.loss_scale_px, max_iterations=params.max_iterations,
                        min_points=1, max_condition=np.inf)
    fitted, target = fit.cameras[camera], true_cameras[camera]
    return {"noise_px": noise_px, "points": len(points), "rotation_error_deg": rotation_angle_deg(fitted.R, target.R),
            "centre_error_mm": float(np.linalg.norm(fitted.center - target.center)),
            "iterations": fit.iterations, "refine_s": time.perf_counter() - started}


def main() -> None:
    parser = run_parser(__doc__)
    parser.add_argument("--camera", type=int, default=1, help="index of the perturbed camera (0 is fixed)")
    parser.add_argument("--perturbations", nargs="+", default=["0:0", "0.5:10", "1:20", "2:40"],
                        help="rotation_deg:translation_mm pairs")
    parser.add_argument("--mode", default="extrinsics", choices=["extrinsics", "extrinsics+focal"])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--noise-px", type=float, nargs="*", default=[1.0, 2.0, 4.0],
                        help="noise of the solver-only table (none: no such table)")
    args = parser.parse_args()
    if args.camera < 1:
        parser.error("--camera: camera 0 is the refinement's fixed reference; perturb another")
    run = finished_run(args.workdir, args.configfile, args.session)
    landmarks, bodies, cameras, truth, frames, config = (run.landmarks, run.bodies, run.cameras, run.ground_truth,
                                                         run.frames, run.config)
    true = reconstruct(landmarks, bodies, cameras, truth, cameras, frames, config, "none")
    table, unbiased = [], []
    refinement = RefinementParams.from_dict(config["refinement"])
    tracks = read_table(Path(args.workdir) / "results" / args.session / "tracks.parquet", "tracks")
    candidates, _, candidate_weights, _ = stereo_landmarks(landmarks, tracks, cameras, refinement)
    chosen = sample(len(candidates), refinement.max_points, refinement.seed)
    for item in args.perturbations:
        rotation_deg, translation_mm = (float(x) for x in item.split(":"))
        rng = np.random.default_rng(args.seed)
        perturbed = list(cameras)
        perturbed[args.camera] = perturb_camera(cameras[args.camera], cameras[0], rotation_deg, translation_mm, rng)
        plain = reconstruct(landmarks, bodies, perturbed, truth, cameras, frames, config, "none")
        refined = reconstruct(landmarks, bodies, perturbed, truth, cameras, frames, config, args.mode)
        table.append(study_row(rotation_deg, translation_mm, args.camera, true, plain, refined, cameras))
        for noise_px in args.noise_px:
            row = unbiased_row(candidates[chosen], candidate_weights[chosen], cameras, perturbed, args.camera,
                               noise_px, args.mode, refinement, np.random.default_rng(args.seed))
            unbiased.append({"rotation_deg": rotation_deg, "translation_mm": translation_mm, **row})
    with pd.option_context("display.width", 250, "display.max_columns", 30, "display.float_format", "{:.3f}".format):
        print(pd.DataFrame(table).to_string(index=False))
        if unbiased:
            print("\nthe solver alone: the candidate points' exact projections plus noise, refined without a guard")
            print(pd.DataFrame(unbiased).to_string(index=False))


if __name__ == "__main__":
    main()
