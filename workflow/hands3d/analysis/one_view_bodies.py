"""One-view hands on real footage: each hand left to one camera, placed by its size and its body, and scored
against its own stereo reconstruction.

Real footage has no ground truth, but a hand seen by several cameras has its stereo reconstruction. On a
finished persons-first run, for every hand track and every camera that detected it, the track's detections in
the other cameras are removed for the whole session (so the hand is never seen in stereo, its size from the
person's other hand), and so are the person's body wrists of that side in the views that detected the hand
in that frame: the body may then place the wrist only from views whose hand detector did not give this
hand (the case of a hand hidden from them). The hand is reconstructed with the run's settings in variants:

- ``neither``: both off (the workflow before bodies placed hands);
- ``body``: ``mono.from_body`` on, ``from_size`` off (the shipped defaults);
- ``size``: ``from_size`` on, ``from_body`` off (the size alone);
- ``size+body``: both on.

Reference: the run's own stereo hand-frames of that track (``hands3d_raw.parquet``, method stereo, from every
view). Printed per case and variant: the frames the remaining camera detected the hand in where the reference
exists, the fraction of them in which another camera still sees the body's wrist (body_view: what the body
can place, at most), the fraction of them with 3D (recall), the median mean-joint distance to the reference, the median
|error| of the wrist's depth along the camera's ray, the fraction whose wrist error along the ray lies within
+-1 stated depth_sigma_mm, and the median stated sigma. Then the physical bound of the size: the median depth
error of a hand of exactly known shape and size (the stereo hand itself) placed from its exact projections in
each camera plus independent Gaussian noise of MediaPipe's 2D error here (the stereo hands' median reprojection
error as a per-axis standard deviation), :func:`hands3d.analysis.one_view_study.physical_bound`.

    python -m hands3d.analysis.one_view_bodies --workdir RUN --session singleperson
"""

from __future__ import annotations

import logging
from dataclasses import replace
from typing import Mapping, Sequence

import numpy as np
import pandas as pd

from hands3d.analysis.comparison import finished_run
from hands3d.analysis.one_view_study import physical_bound
from hands3d.analysis.run_cli import run_parser
from hands3d.geometry.camera import Camera
from hands3d.handframes import stack_hands3d, stack_points
from hands3d.io.tables import read_table
from hands3d.reconstruction.params import SECTIONS, ReconstructionParams
from hands3d.reconstruction.pipeline import reconstruct_session

VARIANTS = {"neither": dict(from_body=False, from_size=False), "body": dict(from_body=True, from_size=False),
            "size": dict(from_body=False, from_size=True), "size+body": dict(from_body=True, from_size=True)}


def left_to_one_view(tracks: pd.DataFrame, wrists: pd.DataFrame, hand_id: int, camera: str
                     ) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The tracks without `hand_id`'s detections in every camera but `camera`, and the body wrists without that
    hand's person and side in the views that detected it in the same frame (other than `camera`)."""
    hand = tracks[tracks["hand_id"] == hand_id]
    removed = hand[hand["camera"] != camera]
    kept_tracks = tracks.drop(index=removed.index)
    person, side = int(hand["person"].iloc[0]), str(hand["side"].iloc[0])
    seen = removed[["frame", "camera"]].assign(person=person, side=side, hidden=True)
    marked = wrists.merge(seen, on=["frame", "person", "side", "camera"], how="left")
    return kept_tracks, wrists[marked["hidden"].isna().to_numpy()].reset_index(drop=True)


def score_case(result: pd.DataFrame, reference, hand_id: int, frames: np.ndarray, camera,
               body_frames: np.ndarray) -> dict:
    """Scores of the hand `hand_id` of `result` (hands3d table) on `frames` against `reference`
    (stack_points of the stereo reference: keys frame, hand_id; points (R, 21, 3)); body_frames: the frames
    in which another camera than `camera` still sees the hand's body wrist (the body can place it)."""
    ref_rows = reference.keys.reset_index(drop=True)
    ref_rows = ref_rows[(ref_rows["hand_id"] == hand_id) & ref_rows["frame"].isin(frames)]
    out = {"frames": len(ref_rows), "body_view": float(np.isin(ref_rows["frame"], body_frames).mean())
           if len(ref_rows) else np.nan}
    got = result[result["hand_id"] == hand_id]
    if got.empty or not len(ref_rows):
        return {**out, "recall": 0.0 if len(ref_rows) else np.nan, "error_mm": np.nan, "wrist_depth_mm": np.nan,
                "within_1_sigma": np.nan, "sigma_mm": np.nan}
    mine = stack_hands3d(got)
    index = pd.Series(np.arange(len(mine.keys)), index=mine.keys["frame"].to_numpy())
    both = ref_rows[ref_rows["frame"].isin(index.index)]
    m = index.loc[both["frame"]].to_numpy()
    truth = reference.points[both.index.to_numpy()]
    points = mine.points[m]
    error = np.nanmean(np.linalg.norm(points - truth, axis=-1), axis=1)
    centre = camera.center
    ray = (truth[:, 0] - centre) / np.linalg.norm(truth[:, 0] - centre, axis=-1, keepdims=True)
    along = np.einsum("ri,ri->r", points[:, 0] - truth[:, 0], ray)
    sigma = mine.depth_sigma[m, 0]
    ok = np.isfinite(along) & np.isfinite(sigma)
    return {**out, "recall": len(both) / len(ref_rows), "error_mm": float(np.nanmedian(error)),
            "wrist_depth_mm": float(np.nanmedian(np.abs(along))),
            "within_1_sigma": float(np.mean(np.abs(along[ok]) <= sigma[ok])) if ok.any() else np.nan,
            "sigma_mm": float(np.nanmedian(sigma)), "_along": along, "_sigma": sigma}


def one_view_cases(landmarks: Mapping[str, pd.DataFrame], cameras: Sequence[Camera], tracks: pd.DataFrame,
                   wrists: pd.DataFrame, reference, params: ReconstructionParams,
                   variants: Mapping[str, Mapping[str, bool]] = VARIANTS, min_frames: int = 10
                   ) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Every (hand track, camera) case of the module docstring, reconstructed in every variant (`mono` flags
    over `params`). Returns the per-case scores (hand_id, camera, variant, :func:`score_case`'s) and every
    one-view hand-frame's wrist error along the ray with its stated sigma (variant, along, sigma)."""
    rows, pooled = [], []
    for hand_id in sorted(tracks["hand_id"].unique()):
        for camera in cameras:
            kept, kept_wrists = left_to_one_view(tracks, wrists, int(hand_id), camera.name)
            hand = kept[(kept["hand_id"] == hand_id) & (kept["camera"] == camera.name)]
            if hand.empty:
                continue
            frames = np.unique(hand["frame"])
            if int(((reference.keys["hand_id"] == hand_id) & reference.keys["frame"].isin(frames)).sum()) < min_frames:
                continue  # score_case's frames, the same in every variant: too few to reconstruct for
            person, side = int(hand["person"].iloc[0]), str(hand["side"].iloc[0])
            body_frames = kept_wrists.loc[(kept_wrists["person"] == person) & (kept_wrists["side"] == side)
                                          & (kept_wrists["camera"] != camera.name), "frame"].unique()
            for name, flags in variants.items():
                variant = replace(params, mono=replace(params.mono, **flags))
                result = reconstruct_session(landmarks, kept, cameras, variant, kept_wrists).hands3d
                s = score_case(result, reference, int(hand_id), frames, camera, body_frames)
                if "_along" in s:
                    pooled.append(pd.DataFrame({"variant": name, "along": s.pop("_along"), "sigma": s.pop("_sigma")}))
                rows.append({"hand_id": int(hand_id), "camera": camera.name, "variant": name, **s})
    pooled_table = (pd.concat(pooled, ignore_index=True) if pooled
                    else pd.DataFrame({"variant": [], "along": [], "sigma": []}))
    return pd.DataFrame(rows), pooled_table


def main() -> None:
    parser = run_parser(__doc__)
    parser.add_argument("--min-frames", type=int, default=10, help="cases with fewer reference frames are skipped")
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING)
    run = finished_run(args.workdir, args.configfile, args.session)
    results = f"{args.workdir}/results/{args.session}"
    tracks = read_table(f"{results}/tracks.parquet", "tracks")
    raw = read_table(f"{results}/hands3d_raw.parquet", "hands3d")
    reference = stack_points(raw[raw["method"] == "stereo"], ["frame", "hand_id"])
    wrists = read_table(f"{results}/body_wrists.parquet", "body_wrists")
    params = ReconstructionParams.from_sections({s: run.config[s] for s in SECTIONS})
    table, p = one_view_cases(run.landmarks, run.cameras, tracks, wrists, reference, params,
                              min_frames=args.min_frames)
    errors = read_table(f"{results}/reprojection_errors.parquet", "reprojection_errors")
    stereo_rows = errors[errors["stage"] == "filtered"].merge(
        raw.loc[raw["method"] == "stereo", ["frame", "hand_id"]].drop_duplicates(), on=["frame", "hand_id"])
    # the median of a 2D Gaussian error's length is sqrt(2 ln 2) sigma
    noise = float(np.nanmedian(stereo_rows["reprojection_error_px"])) / np.sqrt(2.0 * np.log(2.0))
    whole = np.isfinite(reference.points).all(axis=(1, 2))
    bounds = [physical_bound(reference.points[whole], camera, noise) for camera in run.cameras]
    with pd.option_context("display.width", 200, "display.float_format", "{:.3f}".format):
        print(f"session {args.session}: each hand left to one camera for the whole session (its other views and "
              "their body wrists of that side removed)")
        print(table.to_string(index=False))
        print("\nper variant, over the cases (worst / median):")
        print(table.groupby("variant", sort=False).agg(
            cases=("recall", "size"), worst_recall=("recall", "min"), median_recall=("recall", "median"),
            worst_error_mm=("error_mm", "max"), median_error_mm=("error_mm", "median"),
            median_body_view=("body_view", "median"), median_wrist_depth_mm=("wrist_depth_mm", "median"),
            within_min=("within_1_sigma", "min"),
            within_max=("within_1_sigma", "max")).to_string())
        print(f"\nphysical bound of the size (exact hand, exact projections + {noise:.1f} px per axis): median depth "
              f"error {', '.join(f'{c.name} {b:.0f} mm' for c, b in zip(run.cameras, bounds))}")
        if len(p):
            print("\nall one-view hand-frames pooled: wrist depth error along the ray")
            print(p.groupby("variant", sort=False).apply(lambda g: pd.Series({
                "hand_frames": len(g), "median_abs_mm": np.nanmedian(np.abs(g["along"])),
                "p90_abs_mm": np.nanpercentile(np.abs(g["along"]), 90),
                "within_1_sigma": np.mean(np.abs(g["along"]) <= g["sigma"]),
                "median_sigma_mm": np.nanmedian(g["sigma"])}), include_groups=False).to_string())


if __name__ == "__main__":
    main()
