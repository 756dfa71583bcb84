"""One-view hands on real MediaPipe landmarks: each hand hidden from one camera, reconstructed, and scored.

On a finished rendered run, the association is replaced by the perfect one (each detection given to the
ground-truth hand it matches, :func:`hands3d.evaluation.oracle.associate_oracle`), so only the
reconstruction is measured. Then, for every ground-truth hand and every camera, that camera's detections of
that hand are removed:

- ``whole``: for the whole session, so the hand is never seen in stereo (its size from the person's other
  hand, or further down :data:`hands3d.reconstruction.mono_size.SIZE_SOURCES`);
- ``late``: from frame ``--late-from`` on, so the track was seen in stereo before (its own size).

Then the same hiding end to end, with the workflow's own association (``one_view_tracks`` on and off): the
hidden detections are removed from the landmarks table, and association, reconstruction (``mono.from_size``
on and off with it) and the evaluation rerun; printed: the session's recall over detected hand-frames, ghost
rate, IDs per hand, person and side accuracy, stereo and one-view MPJPE.

Each variant of the first part is reconstructed with the run's settings and `mono.from_size` on (`--without-
size`: as the run). Printed per variant and in all: the recall of the hidden hand over the frames the
remaining camera detected it in, its median 3D error (mean joint distance), split by frames from the track's
nearest stereo frame, the fraction of its landmarks whose true error along the ray lies within +-1 stated
depth_sigma_mm, and the physical bound: the median depth error of the same placement
(:func:`hands3d.geometry.size_depth.place_shape`) given the TRUE 3D hand and its exact projections plus
independent Gaussian noise of MediaPipe's measured 2D error on this session.

    python -m hands3d.analysis.one_view_study --workdir RUN --session s150
"""

from __future__ import annotations

import logging
from dataclasses import replace
from typing import Sequence

import numpy as np
import pandas as pd

from hands3d.analysis.comparison import finished_run
from hands3d.analysis.run_cli import run_parser
from hands3d.evaluation.oracle import associate_oracle
from hands3d.geometry.camera import Camera
from hands3d.geometry.projection import project, undistort_normalized
from hands3d.geometry.size_depth import place_shape
from hands3d.handframes import stack_points
from hands3d.reconstruction.mono import predict_landmarks
from hands3d.reconstruction.params import SECTIONS, ReconstructionParams
from hands3d.reconstruction.pipeline import run_steps
from hands3d.reconstruction.state import gather_observations

#: a MediaPipe landmark further than this (px) from its projected ground truth is a wrong detection, not noise
OUTLIER_PX = 30.0


def hand_ids(truth_keys: pd.DataFrame) -> np.ndarray:
    """The oracle's hand_id of each ground-truth hand-frame: person * 2 + (side == Right)."""
    return truth_keys["person"].to_numpy().astype(int) * 2 + (truth_keys["side"].to_numpy() == "Right")


def score_hidden(hands, hidden: int, truth, cameras: Sequence[Camera], detected_frames: np.ndarray) -> dict:
    """The hidden hand's figures from the reconstructed hand-frames (a :class:`Hands`)."""
    ids = hands.keys["hand_id"].to_numpy()
    frames = hands.keys["frame"].to_numpy()
    gt_ids = hand_ids(truth.keys)
    row_of = pd.Series(np.arange(len(gt_ids)), index=pd.MultiIndex.from_arrays([truth.keys["frame"].to_numpy(),
                                                                                gt_ids]))
    mine = np.flatnonzero(ids == hidden)
    stereo = hands.method == "stereo"
    _, distance = predict_landmarks(frames[mine], ids[mine], frames[stereo & (ids == hidden)],
                                    ids[stereo & (ids == hidden)], hands.points[stereo & (ids == hidden)])
    g = row_of.reindex(pd.MultiIndex.from_arrays([frames[mine], ids[mine]])).to_numpy()
    ok = np.isfinite(g)
    mine, distance, g = mine[ok], distance[ok], g[ok].astype(int)
    points, true = hands.points[mine], truth.points[g]
    error = np.nanmean(np.linalg.norm(points - true, axis=-1), axis=1)
    centers = np.stack([c.center for c in cameras])[np.maximum(hands.reference[mine], 0)]
    ray = points - centers[:, None]
    ray /= np.linalg.norm(ray, axis=-1, keepdims=True)
    along = np.einsum("mli,mli->ml", points - true, ray)
    sigma = hands.depth_sigma[mine]
    one_view = hands.method[mine] == "mono"
    fin = np.isfinite(along) & np.isfinite(sigma)
    within = (np.abs(along) <= sigma)[fin & one_view[:, None]]
    recon_frames = np.unique(frames[mine])
    return {"recall": float(np.isin(detected_frames, recon_frames).mean()) if detected_frames.size else np.nan,
            "frames": int(detected_frames.size), "one_view": int(one_view.sum()),
            "error_mm": error[one_view], "distance": distance[one_view],
            "within_1_sigma": float(within.mean()) if within.size else np.nan,
            "median_sigma_mm": float(np.nanmedian(sigma[one_view])) if one_view.any() else np.nan}


def physical_bound(points: np.ndarray, camera: Camera, sigma_px: float, seed: int = 0) -> float:
    """Median |depth error| (mm) of the placement of the TRUE hands `points` (N, 21, 3) from their exact
    projections in `camera` plus N(0, sigma_px) per axis: what a one-view method could reach with a perfectly
    known hand and MediaPipe's noise, were that noise independent between landmarks."""
    rng = np.random.default_rng(seed)
    pixels = project(points, camera)
    noisy = undistort_normalized(pixels + rng.normal(0.0, sigma_px, pixels.shape), camera)
    in_camera = camera.to_camera(points)
    centre = in_camera.mean(axis=1)
    t, _, _ = place_shape(noisy, in_camera - centre[:, None])
    return float(np.nanmedian(np.abs(t[:, 2] - centre[:, 2])))


def mediapipe_noise_px(landmarks, tracks: pd.DataFrame, truth, cameras: Sequence[Camera]) -> float:
    """Robust (MAD) per-axis std of MediaPipe's 2D error against the projected truth, oracle-matched detections."""
    obs = gather_observations(landmarks, tracks, cameras)
    gt_ids = hand_ids(truth.keys)
    row_of = pd.Series(np.arange(len(gt_ids)), index=pd.MultiIndex.from_arrays([truth.keys["frame"].to_numpy(),
                                                                                gt_ids]))
    g = row_of.reindex(pd.MultiIndex.from_frame(obs.keys[["frame", "hand_id"]])).to_numpy()
    ok = np.isfinite(g)
    diffs = []
    for v, camera in enumerate(cameras):
        d = obs.pixels[ok, :, v] - project(truth.points[g[ok].astype(int)], camera)
        diffs.append(d[np.isfinite(d).all(axis=-1)])
    d = np.concatenate(diffs)
    d = d[(np.abs(d) < OUTLIER_PX).all(axis=1)]
    return float(np.mean(1.4826 * np.median(np.abs(d - np.median(d, axis=0)), axis=0)))


EVALUATION_KEYS = ("recall_detected", "ghost_rate", "ids_per_gt_hand", "id_switches", "person_accuracy",
                   "side_accuracy", "mpjpe_stereo_mm", "mpjpe_mono_mm")


def end_to_end(run, oracle: pd.DataFrame, params: ReconstructionParams) -> pd.DataFrame:
    """One row per (hidden hand, camera, one-view on/off): the evaluation's figures with the detections of that hand
    in that camera removed from the landmarks; the first rows hide nothing."""
    from hands3d.association.associate import associate
    from hands3d.association.params import AssociationParams
    from hands3d.evaluation.metrics import evaluate
    from hands3d.reconstruction.pipeline import reconstruct

    association = AssociationParams.from_dict(run.config["association"])
    cameras, landmarks = run.cameras, run.landmarks
    variants = [(None, None)] + [(int(h), c.name) for h in sorted(oracle["hand_id"].unique()) for c in cameras]
    rows = []
    for hidden, name in variants:
        tables = dict(landmarks)
        if hidden is not None:
            gone = oracle[(oracle["hand_id"] == hidden) & (oracle["camera"] == name)][["frame", "detection"]]
            marked = landmarks[name].merge(gone.assign(gone=True), on=["frame", "detection"], how="left")
            tables[name] = landmarks[name][marked["gone"].isna().to_numpy()].reset_index(drop=True)
        for one_view in (False, True):
            tracks = associate(tables, cameras, replace(association, one_view_tracks=one_view))
            hands3d, _ = reconstruct(tables, tracks, cameras,
                                     replace(params, mono=replace(params.mono, from_size=one_view)))
            metrics = evaluate(hands3d, run.ground_truth, cameras, landmarks=tables)
            rows.append({"hand": "none" if hidden is None else hidden, "hidden_from": name or "-",
                         "one_view": one_view, **{k: metrics.get(k) for k in EVALUATION_KEYS}})
    return pd.DataFrame(rows)


def main() -> None:
    parser = run_parser(__doc__, ground_truth=True)
    parser.add_argument("--without-size", action="store_true", help="the run's mono.from_size (default: on)")
    parser.add_argument("--late-from", type=float, default=0.5, help="'late' variant: hidden from this fraction on")
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING)
    run = finished_run(args.workdir, args.configfile, args.session)
    cameras, landmarks = run.cameras, run.landmarks
    truth = stack_points(run.ground_truth, ["frame", "person", "side"])
    params = ReconstructionParams.from_sections({s: run.config[s] for s in SECTIONS})
    if not args.without_size:
        params = replace(params, mono=replace(params.mono, from_size=True))
    oracle = associate_oracle(landmarks, cameras, run.ground_truth)
    n_frames = int(truth.keys["frame"].max()) + 1
    noise = mediapipe_noise_px(landmarks, oracle, truth, cameras)
    bound = physical_bound(truth.points, cameras[0], noise)
    rows, errors = [], []
    for variant, start in (("whole", 0), ("late", int(args.late_from * n_frames))):
        for hidden in sorted(oracle["hand_id"].unique()):
            for camera in cameras:
                drop = (oracle["hand_id"] == hidden) & (oracle["camera"] == camera.name) & (oracle["frame"] >= start)
                tracks = oracle[~drop]
                others = tracks[(tracks["hand_id"] == hidden) & (tracks["frame"] >= start)]
                detected = np.unique(others["frame"].to_numpy())
                hands = run_steps(gather_observations(landmarks, tracks, cameras), cameras, params)
                s = score_hidden(hands, int(hidden), truth, cameras, detected)
                rows.append({"variant": variant, "hand": int(hidden), "hidden_from": camera.name,
                             "recall": s["recall"], "frames": s["frames"], "one_view": s["one_view"],
                             "median_error_mm": float(np.nanmedian(s["error_mm"])) if s["one_view"] else np.nan,
                             "within_1_sigma": s["within_1_sigma"], "median_sigma_mm": s["median_sigma_mm"]})
                errors.append(pd.DataFrame({"variant": variant, "error_mm": s["error_mm"],
                                            "distance": s["distance"]}))
    table = pd.DataFrame(rows)
    errs = pd.concat(errors, ignore_index=True)
    with pd.option_context("display.width", 200, "display.float_format", "{:.3f}".format):
        print(f"session {args.session}: MediaPipe 2D noise (robust per-axis std) {noise:.2f} px; physical bound "
              f"(true hand, exact projections + that noise, independent): median depth error {bound:.1f} mm")
        print(table.to_string(index=False))
        print("\nworst and median over the variants:")
        print(table.groupby("variant").agg(worst_recall=("recall", "min"), median_recall=("recall", "median"),
                                           worst_error_mm=("median_error_mm", "max"),
                                           median_error_mm=("median_error_mm", "median"),
                                           within_1_sigma_min=("within_1_sigma", "min"),
                                           within_1_sigma_max=("within_1_sigma", "max")).to_string())
        bins = pd.cut(errs["distance"], [0, 2, 4, 8, 12, 50, np.inf], right=True)
        print("\none-view error by frames from the track's nearest stereo frame (inf: never seen in stereo):")
        print(errs.groupby(["variant", bins], observed=True)["error_mm"].agg(["size", "median"]).to_string())
        print("\nend to end, association included (one_view: association.one_view_tracks and mono.from_size):")
        print(end_to_end(run, oracle, params).to_string(index=False))


if __name__ == "__main__":
    main()
