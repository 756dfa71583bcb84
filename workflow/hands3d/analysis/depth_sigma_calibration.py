"""How honest depth_sigma_mm is: the true error along the ray against the stated sigma, on a rendered session.

Reruns the reconstruction of a finished run (its landmarks and tracks, as the workflow does, with the run's
config or the settings given here) and matches its hand-frames to the ground truth (the evaluation's
matching). For every matched landmark the true error along the ray of its reference view is compared with its
depth_sigma_mm; printed per method: the fraction within +-1 sigma (about 68 % for an honest Gaussian
uncertainty), the RMS error along the ray over the RMS stated sigma, and the same by bins of stated sigma.
Also printed: MediaPipe's 2D error (detections against the projected ground truth) in the stereo hand-frames'
views, what ``filtering.landmark_sigma_px`` should be.

    python -m hands3d.analysis.depth_sigma_calibration --workdir RUN --session s1 --figure s1.png
    python -m hands3d.analysis.depth_sigma_calibration --workdir RUN --session s1 --landmark-sigma-px 3 \\
        --mono-depth-sigma-mm 15 --mono-depth-sigma-growth-mm 10
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Sequence

import numpy as np
import pandas as pd

from hands3d.analysis.comparison import finished_run
from hands3d.analysis.run_cli import run_parser
from hands3d.evaluation.metrics import match_hands
from hands3d.geometry.camera import Camera
from hands3d.handframes import HandFrames, project_views, stack_points
from hands3d.io.tables import read_table
from hands3d.reconstruction.params import SECTIONS, ReconstructionParams
from hands3d.reconstruction.pipeline import run_steps
from hands3d.reconstruction.state import Hands, gather_observations
from hands3d.viz.plots import plot_depth_sigma_calibration

#: a MediaPipe landmark further than this (px) from its projected ground truth is a wrong detection, not noise
OUTLIER_PX = 30.0


def calibration(hands: Hands, truth: pd.DataFrame, cameras: Sequence[Camera], threshold: float
                ) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Per matched landmark: method, stated sigma, true error along the reference ray (mm); and per
    (matched stereo landmark, used view) the 2D error of the detection (dx, dy px).

    hands: the reconstructed hand-frames (R rows); truth: the ground_truth table; threshold: the matching's
    (mean joint distance, mm)."""
    rec = HandFrames(hands.keys, {"points": hands.points}, np.isfinite(hands.points).all(axis=-1))
    gt = stack_points(truth, ["frame", "person", "side"])
    pairs = match_hands(rec, gt, threshold)
    r, g = pairs["rec"].to_numpy(int), pairs["gt"].to_numpy(int)
    points, true = hands.points[r], gt.points[g]  # (M, 21, 3)
    centers = np.stack([c.center for c in cameras])[np.maximum(hands.reference[r], 0)]  # (M, 3)
    ray = points - centers[:, None]
    ray /= np.linalg.norm(ray, axis=-1, keepdims=True)
    along = np.einsum("mli,mli->ml", points - true, ray)
    ok = np.isfinite(along) & np.isfinite(hands.depth_sigma[r]) & (hands.reference[r] >= 0)[:, None]
    method = np.repeat(hands.method[r][:, None], along.shape[1], axis=1)
    points_table = pd.DataFrame({"method": method[ok], "sigma_mm": hands.depth_sigma[r][ok],
                                 "along_mm": along[ok]})
    stereo = hands.method[r] == "stereo"
    seen = hands.used[r][stereo]  # (S, V)
    projected = project_views(true[stereo], cameras)  # (S, 21, V, 2)
    diff = hands.pixels[r][stereo] - projected
    sel = np.isfinite(diff).all(axis=-1) & seen[:, None, :]
    return points_table, pd.DataFrame(diff[sel], columns=["dx", "dy"])


def summary(points: pd.DataFrame) -> pd.DataFrame:
    """Per method: count, fraction within +-1 stated sigma, RMS error along the ray, RMS stated sigma."""
    within = (points["along_mm"].abs() <= points["sigma_mm"])
    grouped = points.assign(within=within, e2=points["along_mm"] ** 2, s2=points["sigma_mm"] ** 2).groupby("method")
    out = grouped.agg(points=("within", "size"), within_1_sigma=("within", "mean"), e2=("e2", "mean"),
                      s2=("s2", "mean"), median_sigma_mm=("sigma_mm", "median"))
    out["rms_error_mm"] = np.sqrt(out.pop("e2"))
    out["rms_sigma_mm"] = np.sqrt(out.pop("s2"))
    return out


def by_sigma(points: pd.DataFrame, n_bins: int = 4) -> pd.DataFrame:
    """Per method and quantile bin of the stated sigma: mean stated sigma against the RMS true error."""
    rows = []
    for method, part in points.groupby("method"):
        edges = np.unique(np.quantile(part["sigma_mm"], np.linspace(0, 1, n_bins + 1)))
        bins = np.clip(np.searchsorted(edges, part["sigma_mm"], side="right") - 1, 0, max(len(edges) - 2, 0))
        for b, chunk in part.groupby(bins):
            rows.append({"method": method, "bin": int(b), "points": len(chunk),
                         "stated_sigma_mm": chunk["sigma_mm"].mean(),
                         "rms_error_mm": float(np.sqrt((chunk["along_mm"] ** 2).mean())),
                         "within_1_sigma": float((chunk["along_mm"].abs() <= chunk["sigma_mm"]).mean())})
    return pd.DataFrame(rows)


def main() -> None:
    parser = run_parser(__doc__, ground_truth=True)
    parser.add_argument("--landmark-sigma-px", type=float, help="filtering.landmark_sigma_px")
    parser.add_argument("--mono-depth-sigma-mm", type=float, help="mono.depth_sigma_mm")
    parser.add_argument("--mono-depth-sigma-growth-mm", type=float, help="mono.depth_sigma_growth_mm")
    parser.add_argument("--interpolation-growth-mm", type=float, help="interpolation.depth_sigma_growth_mm")
    parser.add_argument("--figure", help="also write the error-against-sigma figure to this PNG")
    args = parser.parse_args()
    run = finished_run(args.workdir, args.configfile, args.session)
    config, cameras, landmarks, truth = run.config, run.cameras, run.landmarks, run.ground_truth
    tracks = read_table(Path(args.workdir) / "results" / args.session / "tracks.parquet", "tracks")
    params = ReconstructionParams.from_sections({s: config[s] for s in SECTIONS})
    overrides = {("filtering", "landmark_sigma_px"): args.landmark_sigma_px,
                 ("mono", "depth_sigma_mm"): args.mono_depth_sigma_mm,
                 ("mono", "depth_sigma_growth_mm"): args.mono_depth_sigma_growth_mm,
                 ("interpolation", "depth_sigma_growth_mm"): args.interpolation_growth_mm}
    for (section, key), value in overrides.items():
        if value is not None:
            params = replace(params, **{section: replace(getattr(params, section), **{key: value})})
    hands = run_steps(gather_observations(landmarks, tracks, cameras), cameras, params)
    points, pixels = calibration(hands, truth, cameras, config["evaluation"]["match_threshold"])
    inliers = pixels[(pixels.abs() < OUTLIER_PX).all(axis=1)]
    print(f"session {args.session}: landmark_sigma_px {params.filtering.landmark_sigma_px:g}, mono depth sigma "
          f"{params.mono.depth_sigma_mm:g} + {params.mono.depth_sigma_growth_mm:g}/frame, interpolation growth "
          f"{params.interpolation.depth_sigma_growth_mm:g}/frame")
    mad = 1.4826 * np.median(np.abs(inliers.to_numpy() - np.median(inliers.to_numpy(), axis=0)), axis=0)
    print(f"MediaPipe 2D error in the stereo views (detection - projected truth, {len(pixels)} landmarks, "
          f"{len(pixels) - len(inliers)} beyond {OUTLIER_PX:g} px left out): per-axis std "
          f"{inliers.to_numpy().std(axis=0).round(2).tolist()} px, robust (MAD) {mad.round(2).tolist()} px")
    with pd.option_context("display.width", 200, "display.max_columns", 20, "display.float_format", "{:.3f}".format):
        print("\nerror along the reference ray against depth_sigma_mm, per method:")
        print(summary(points).to_string())
        print("\nby bins of stated sigma:")
        print(by_sigma(points).to_string(index=False))
    if args.figure:
        plot_depth_sigma_calibration(points, args.figure, f"{args.session}: error along the ray against depth_sigma")
        print(f"\nfigure: {args.figure}")


if __name__ == "__main__":
    main()
