"""How much depth a hand's size gives from one view: the limits of ``mono.from_size`` on rendered sessions.

A hand that one camera never sees has no stereo frame: its depth can only come from its size in the image
(README "One-view hands"). On the finished run of a scenario benchmark (renders with their ground truth), with
the perfect association (:func:`hands3d.evaluation.oracle.associate_oracle`, so that only sizes and placement
are measured), two figures bound what that route can reach:

1. **The size's source.** The method takes the link lengths of a hand never seen in stereo from the same
   person's other hand. For every person whose two hands both have stereo lengths (MediaPipe's convention,
   :mod:`hands3d.reconstruction.bones`), ``|log(lengths of one / lengths of the other)|`` (the 20 bones
   summed) is the relative depth error that taking one hand's size for the other's costs, since depth scales
   with size. Printed with the same after removing the renders' true size ratio (how much of it the renderer's
   own left/right difference explains).
2. **The placement, with the hand's own size.** Every complete stereo hand-frame is placed again from one of
   its views alone, with its own track's lengths, exactly as a one-view hand is
   (:func:`hands3d.reconstruction.mono_size.fit_from_size`); the log ratio of the stereo hand's centre depth to
   the placed one's, per frame; the same after a centred running median of that ratio over each track's frames
   (an ideal smoother, one that knows which part is error and which is motion: a bound on what temporal
   smoothness along the ray can gain); per track (the median over all its frames: what no smoothing removes);
   and how often the stereo depth lies within the stated depth_sigma_mm.

Then what the workflow's reconstruction makes of the one-view hand-frames, with ``mono.from_size`` on and the
same perfect association: per session and size source (:data:`hands3d.reconstruction.mono_size.SIZE_SOURCES`;
``stereo``: a track seen in stereo, placed near its stereo frames or from its own size), the median 3D error
(mean joint distance to the true hand), the relative depth error of the wrist along its view's ray, and how
often that error lies within the stated depth_sigma_mm.

Errors add: a hand never seen in stereo, placed with its person's other hand's size, is off by both at once.
Printed in mm at `--distance-mm` (the issue's 1.3 m) as well.

    python -m hands3d.analysis.size_limits --workdir BENCH --seeds 5000-5029
"""

from __future__ import annotations

import argparse
import json
import logging
import warnings
from dataclasses import replace
from pathlib import Path
from typing import Sequence

import numpy as np
import pandas as pd

from hands3d.analysis.one_view_study import hand_ids
from hands3d.evaluation.oracle import associate_oracle
from hands3d.geometry.camera import Camera
from hands3d.handframes import stack_points
from hands3d.reconstruction.bones import bones, per_hand_frame
from hands3d.reconstruction.mono_size import SIZE_SOURCES, fit_from_size, hand_sizes
from hands3d.reconstruction.params import SECTIONS, ReconstructionParams
from hands3d.reconstruction.pipeline import run_steps
from hands3d.reconstruction.state import HandObservations, Hands, gather_observations
from hands3d.reconstruction.stereo import stereo
from hands3d.skeleton import N_BONES

log = logging.getLogger(__name__)

#: running-median windows (frames) of the placement's error over each track's frames
WINDOWS = (1, 9, 25, 51)


def robust_sd(x: np.ndarray) -> float:
    """1.4826 times the median absolute deviation (the standard deviation of a Gaussian)."""
    x = np.asarray(x, dtype=float)
    return float(1.4826 * np.median(np.abs(x - np.median(x)))) if x.size else float("nan")


def other_hand_errors(lengths: pd.DataFrame) -> pd.DataFrame:
    """Per person with both hands measured: the relative depth error of taking one hand's size for the other's.

    lengths: rows session, person, side ("Left"/"Right"), bones (the sum of the 20 bone lengths, mm, from
    stereo), true_scale (the render's size of that hand). Returns rows session, person, log_ratio
    (log(bones Left / bones Right): a hand placed with its partner's lengths is that much too far or too
    near), log_ratio_true (the same for the true sizes), residual (their difference).
    """
    wide = lengths.pivot_table(index=["session", "person"], columns="side", values=["bones", "true_scale"])
    wide = wide.dropna()
    out = pd.DataFrame(index=wide.index)
    out["log_ratio"] = np.log(wide[("bones", "Left")] / wide[("bones", "Right")])
    out["log_ratio_true"] = np.log(wide[("true_scale", "Left")] / wide[("true_scale", "Right")])
    out["residual"] = out["log_ratio"] - out["log_ratio_true"]
    return out.reset_index()


def running_median(values: pd.Series, frames: np.ndarray, window: int) -> np.ndarray:
    """(N,) the centred running median over `window` frames of one track's values at `frames` (N,), missing
    frames skipped (the window counts frames, not values)."""
    series = pd.Series(np.asarray(values, dtype=float), index=np.asarray(frames))
    full = series.reindex(range(int(series.index.min()), int(series.index.max()) + 1))
    return full.rolling(window, center=True, min_periods=1).median().reindex(series.index).to_numpy()


def placement_errors(obs: HandObservations, hands: Hands, cameras: Sequence[Camera], params: ReconstructionParams
                     ) -> pd.DataFrame:
    """Every complete stereo hand-frame placed again from each of its views alone with its track's lengths.

    hands: after the stereo and bones steps. Returns rows hand_id, frame, view, log_ratio (log of the stereo
    centre's depth in that camera over the placed one's), depth_mm (the stereo centre's), depth_sigma_mm (the
    placement's stated sigma, with the track as the size's source).
    """
    is_stereo = (hands.method == "stereo") & np.isfinite(hands.points).all(axis=(1, 2))
    rows, reference = hands.row[is_stereo], hands.points[is_stereo]
    ids, frames = obs.keys["hand_id"].to_numpy()[rows], obs.keys["frame"].to_numpy()[rows]
    lengths = per_hand_frame(hands.lengths, ids)
    _, weights = obs.view_weights(params.filtering.min_confidence)
    parts = []
    for v, camera in enumerate(cameras):
        sel = np.flatnonzero((weights[rows, v] > 0) & np.isfinite(obs.pixels[rows, :, v]).all(axis=(1, 2))
                             & np.isfinite(obs.world[rows, :, v]).all(axis=(1, 2)) & np.isfinite(lengths).all(axis=1))
        if sel.size == 0:
            continue
        w = np.zeros((sel.size, len(cameras)))
        w[:, v] = weights[rows[sel], v]
        placed, sigma = fit_from_size(obs.pixels[rows[sel]], w, obs.world[rows[sel], :, v], lengths[sel],
                                      np.zeros(sel.size, dtype=int), np.full(sel.size, v), cameras, params)
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # a hand the fit left without any finite landmark
            depth = np.nanmean(camera.to_camera(reference[sel])[..., 2], axis=1)
            ratio = np.log(depth / np.nanmean(camera.to_camera(placed)[..., 2], axis=1))
        parts.append(pd.DataFrame({"hand_id": ids[sel], "frame": frames[sel], "view": v, "log_ratio": ratio,
                                   "depth_mm": depth, "depth_sigma_mm": sigma}))
    columns = ["hand_id", "frame", "view", "log_ratio", "depth_mm", "depth_sigma_mm"]
    table = pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=columns)
    return table[np.isfinite(table["log_ratio"].to_numpy(dtype=float))].reset_index(drop=True)


def smoothed_errors(placements: pd.DataFrame, windows: Sequence[int] = WINDOWS) -> pd.DataFrame:
    """The placements' log ratios after a running median over each (session, hand, view)'s frames: one column
    ``w{N}`` per window (``w1``: as placed) and ``track`` (the median over all its frames)."""
    out = placements.copy()
    groups = out.groupby(["session", "hand_id", "view"], sort=False)
    for window in windows:
        out[f"w{window}"] = np.nan
        for _, group in groups:
            out.loc[group.index, f"w{window}"] = running_median(group["log_ratio"], group["frame"].to_numpy(),
                                                                window)
    out["track"] = groups["log_ratio"].transform("median")
    return out


def one_view_errors(obs: HandObservations, lengths: dict[int, np.ndarray], truth: pd.DataFrame,
                    cameras: Sequence[Camera], params: ReconstructionParams) -> pd.DataFrame:
    """The one-view hand-frames of the workflow's reconstruction (``mono.from_size`` on) against the truth.

    obs: gathered with the perfect association (hand_id = person * 2 + (side == "Right")); lengths: the tracks'
    stereo lengths (the bones step). Returns rows hand_id, frame, source (a :data:`SIZE_SOURCES` name, or
    "stereo" for a track seen in stereo), error_mm (mean joint distance), depth_mm (the true wrist's distance
    from its view's centre), along_mm (the wrist's error along that ray), depth_sigma_mm (the wrist's).
    """
    hands = run_steps(obs, cameras, replace(params, mono=replace(params.mono, from_size=True)))
    ids = hands.keys["hand_id"].to_numpy()
    seen_in_stereo = set(ids[hands.method == "stereo"].tolist())
    _, source = hand_sizes(obs.keys, lengths, obs.world)
    source_of = pd.Series(source, index=obs.keys["hand_id"].to_numpy()).groupby(level=0).first()
    name_of = pd.Series([SIZE_SOURCES[s] if s >= 0 else "none" for s in source_of], index=source_of.index)
    name_of[name_of.index.isin(list(seen_in_stereo))] = "stereo"
    gt = stack_points(truth, ["frame", "person", "side"])
    gt_keys = pd.DataFrame({"frame": gt.keys["frame"].to_numpy(), "gt_row": np.arange(len(gt.keys)),
                            "hand_id": hand_ids(gt.keys)})
    one_view = np.flatnonzero((hands.method == "mono") & (hands.reference >= 0))
    keys = pd.DataFrame({"frame": hands.keys["frame"].to_numpy()[one_view], "hand_id": ids[one_view]})
    match = keys.merge(gt_keys, on=["frame", "hand_id"], how="left")["gt_row"].to_numpy()
    found = np.isfinite(match)
    one_view, match = one_view[found], match[found].astype(int)
    points, true = hands.points[one_view], gt.points[match]
    centres = np.stack([c.center for c in cameras])[hands.reference[one_view]]
    ray = true[:, 0] - centres
    depth = np.linalg.norm(ray, axis=1)
    along = np.einsum("mi,mi->m", points[:, 0] - true[:, 0], ray / depth[:, None])
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        error = np.nanmean(np.linalg.norm(points - true, axis=-1), axis=1)
    return pd.DataFrame({"hand_id": ids[one_view], "frame": hands.keys["frame"].to_numpy()[one_view],
                         "source": name_of.reindex(ids[one_view]).to_numpy(), "error_mm": error, "depth_mm": depth,
                         "along_mm": along, "depth_sigma_mm": hands.depth_sigma[one_view, 0]})


def session_figures(workdir: Path, session: str, params: ReconstructionParams
                    ) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """(lengths rows session, person, side, bones, true_scale; placements rows; one-view rows) of one rendered
    session."""
    from hands3d.analysis.scenario_benchmark import load_session_data

    data = load_session_data(workdir, session)
    tracks = associate_oracle(data.landmarks, data.cameras, data.ground_truth)
    obs = gather_observations(data.landmarks, tracks, data.cameras)
    hands = bones(stereo(Hands.empty(len(data.cameras)), obs, data.cameras, params), obs, data.cameras, params)
    drawn = pd.DataFrame(json.loads((workdir / "renders" / session / "scenario.json").read_text())["hands"])
    scale = dict(zip(hand_ids(drawn).tolist(), drawn["scale"].astype(float)))
    lengths = pd.DataFrame([{"session": session, "person": hand_id // 2, "side": "Right" if hand_id % 2 else "Left",
                             "bones": float(np.sum(value[:N_BONES])), "true_scale": scale[hand_id]}
                            for hand_id, value in hands.lengths.items() if np.isfinite(value).all()],
                           columns=["session", "person", "side", "bones", "true_scale"])
    placements = placement_errors(obs, hands, data.cameras, params)
    placements.insert(0, "session", session)
    one_view = one_view_errors(obs, hands.lengths, data.ground_truth, data.cameras, params)
    one_view.insert(0, "session", session)
    return lengths, placements, one_view


def one_view_table(one_view: pd.DataFrame) -> pd.DataFrame:
    """Per session and size source: hand-frames, median error_mm, median |along| as a share of the depth, the
    share within +-1 stated sigma; and the same pooled over the sessions (session "all")."""
    one_view = one_view.assign(relative=np.abs(one_view["along_mm"]) / one_view["depth_mm"],
                               within=np.abs(one_view["along_mm"]) <= one_view["depth_sigma_mm"])
    table = pd.concat([one_view, one_view.assign(session="all")])
    return table.groupby(["session", "source"]).agg(
        hand_frames=("error_mm", "size"), error_mm=("error_mm", "median"), depth_error=("relative", "median"),
        within_sigma=("within", "mean"), depth_mm=("depth_mm", "median")).reset_index()


def summary(lengths: pd.DataFrame, placements: pd.DataFrame, one_view: pd.DataFrame, distance_mm: float) -> str:
    """The printed figures (module docstring)."""
    pairs = other_hand_errors(lengths)
    smooth = smoothed_errors(placements)
    pct = lambda x: f"{100 * float(np.median(np.abs(x))):.1f} %"  # noqa: E731
    mm = lambda x: f"{distance_mm * float(np.median(np.abs(x))):.0f} mm"  # noqa: E731
    sessions = len(set(lengths["session"]) | set(placements["session"]) | set(one_view["session"]))
    lines = [f"sessions {sessions}, persons with both hands in stereo {len(pairs)}, "
             f"stereo hand-frames placed from one view {len(placements)} "
             f"({placements.groupby(['session', 'hand_id', 'view']).ngroups} hand x view)",
             "1. a person's other hand as the size (median |log ratio|, and at "
             f"{distance_mm:.0f} mm): {pct(pairs['log_ratio'])} = {mm(pairs['log_ratio'])}; "
             f"90th percentile {100 * np.quantile(np.abs(pairs['log_ratio']), 0.9):.1f} %; "
             f"without the renders' own size difference {pct(pairs['residual'])}",
             "2. placed from one view with the hand's own lengths (median |log ratio| = mm at that distance):"]
    for window in WINDOWS:
        column = smooth[f"w{window}"].to_numpy()
        label = "as placed" if window == 1 else f"an ideal smoother, the error's running median over {window} frames"
        lines.append(f"   {label}: {pct(column)} = {mm(column)} (robust sd {100 * robust_sd(column):.1f} %)")
    lines.append(f"   per track (its median over all frames, what no smoothing removes): {pct(smooth['track'])}"
                 f" = {mm(smooth['track'])}")
    error = np.abs(placements["depth_mm"] * (1.0 - np.exp(-placements["log_ratio"])))
    within = np.mean(error <= placements["depth_sigma_mm"])
    stated = 100 * np.median(placements["depth_sigma_mm"] / placements["depth_mm"])
    lines.append(f"   stereo depth within +-1 stated depth_sigma_mm: {within:.3f}; median stated sigma {stated:.1f} % "
                 "of the depth")
    table = one_view_table(one_view)
    lines.append("3. one-view hand-frames, the workflow's reconstruction with mono.from_size (depth_error: |along the "
                 "ray| / depth, median):")
    lines.append(table.to_string(index=False, float_format=lambda x: f"{x:.3f}"))
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> None:
    from hands3d.analysis.comparison import load_config
    from hands3d.analysis.scenario_benchmark import REPO, parse_seeds, session_name

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--workdir", required=True, help="a finished scenario benchmark run")
    parser.add_argument("--seeds", required=True, help="e.g. 5000-5029")
    parser.add_argument("--config-file", nargs="+", default=[], help="config files merged over config/config.yaml")
    parser.add_argument("--distance-mm", type=float, default=1300.0, help="distance the figures are given at")
    parser.add_argument("--out", help="also write the one-view hand-frames (TSV)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    config = load_config(REPO / "config" / "config.yaml", *args.config_file)
    params = ReconstructionParams.from_sections({s: config.get(s, {}) for s in SECTIONS})
    parts = [session_figures(Path(args.workdir), session_name(seed), params) for seed in parse_seeds(args.seeds)]
    lengths, placements, one_view = (pd.concat([p[k] for p in parts if len(p[k])], ignore_index=True)
                                     for k in range(3))
    if args.out:
        one_view.to_csv(args.out, sep="\t", index=False)
    print(summary(lengths, placements, one_view, args.distance_mm))


if __name__ == "__main__":
    main()
