"""Figures of a session: reprojection error per camera, track timeline, wrist trajectories, bone lengths.

Every function takes the session's tables, writes one PNG atomically (temporary file in the same
folder, then rename) and draws an explanatory message instead of failing when there is nothing to show.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from hands3d.handframes import stack_hands3d  # noqa: E402
from hands3d.io.atomic import atomic_output  # noqa: E402
from hands3d.skeleton import (
    BONES,  # noqa: E402
    bone_lengths,  # noqa: E402
)

STAGE_STYLE = {"unfiltered": dict(color="tab:gray", alpha=0.8), "filtered": dict(color="tab:red", alpha=0.9)}
#: colours of the hands3d `method` values; "2D only": tracked in 2D, not reconstructed
METHOD_COLOURS = {"stereo": "tab:blue", "mono": "tab:orange", "interpolated": "tab:purple",
                  "2D only": "lightgray"}
EXTRA_COLOURS = ("tab:brown", "tab:pink", "tab:olive", "tab:cyan")
SIDE_COLOURS = {"Left": "tab:green", "Right": "tab:red"}
FINGERS = ("thumb", "index", "middle", "ring", "pinky")
FINGER_COLOURS = ("tab:red", "tab:orange", "tab:green", "tab:blue", "tab:purple")


def plot_reprojection_error(errors: pd.DataFrame, cameras: Sequence[str], path: str | Path,
                            title: str = "") -> None:
    """One panel per camera (mean reprojection error per frame, filtered vs unfiltered) and a histogram.

    errors: the reprojection_errors table of one session.
    """
    n = len(cameras)
    fig, axes = plt.subplots(n + 1, 1, figsize=(10, 2.6 * (n + 1)), constrained_layout=True)
    axes = np.atleast_1d(axes)
    if errors.empty:
        for ax in axes:
            ax.text(0.5, 0.5, "no hand was reconstructed in this session", ha="center", va="center",
                    transform=ax.transAxes)
            ax.set_xticks([])
            ax.set_yticks([])
    else:
        frames = (errors["frame"].min(), errors["frame"].max())
        for ax, camera in zip(axes[:n], cameras):
            for stage, style in STAGE_STYLE.items():
                sel = errors[(errors["camera"] == camera) & (errors["stage"] == stage)]
                per_frame = sel.groupby("frame")["reprojection_error_px"].mean()
                ax.plot(per_frame.index, per_frame.to_numpy(), lw=1, label=f"{stage} (median "
                        f"{sel['reprojection_error_px'].median():.1f} px)" if len(sel) else stage, **style)
            ax.set_xlim(*frames)
            ax.set_ylabel("mean error (px)")
            ax.set_title(f"camera {camera}: reprojection error per frame")
            ax.legend(loc="upper right", fontsize=8)
        ax = axes[n]
        top = float(np.nanpercentile(errors["reprojection_error_px"], 99)) or 1.0
        bins = np.linspace(0, top, 50)
        for stage, style in STAGE_STYLE.items():
            values = errors.loc[errors["stage"] == stage, "reprojection_error_px"].clip(upper=top)
            ax.hist(values, bins=bins, histtype="stepfilled" if stage == "unfiltered" else "step", lw=1.5,
                    label=stage, **style)
        axes[n - 1].set_xlabel("frame")
        ax.set_xlabel("reprojection error per landmark and view (px, clipped at the 99th percentile)")
        ax.set_ylabel("count")
        ax.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    _save(fig, path)


def _save(fig: plt.Figure, path: str | Path) -> None:
    try:
        with atomic_output(path) as tmp:
            fig.savefig(tmp, dpi=100)
    finally:
        plt.close(fig)


def _nothing(path: str | Path, message: str, title: str) -> None:
    fig, ax = plt.subplots(figsize=(8, 3), constrained_layout=True)
    ax.text(0.5, 0.5, message, ha="center", va="center", transform=ax.transAxes)
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        fig.suptitle(title)
    _save(fig, path)


def method_colours(methods: Sequence[str]) -> dict[str, str]:
    """Colour of every method: METHOD_COLOURS, then EXTRA_COLOURS for others (e.g. "mono+stereo")."""
    known = [m for m in METHOD_COLOURS if m in methods]
    others = sorted(set(methods) - set(METHOD_COLOURS))
    colours = {m: METHOD_COLOURS[m] for m in known}
    colours.update({m: EXTRA_COLOURS[i % len(EXTRA_COLOURS)] for i, m in enumerate(others)})
    return colours


def hand_rows(hands3d: pd.DataFrame, tracks: pd.DataFrame) -> pd.DataFrame:
    """One row per hand_id: person, side, first frame; ordered by person, side, first frame (plot order)."""
    both = pd.concat([tracks[["frame", "hand_id", "person", "side"]], hands3d[["frame", "hand_id", "person", "side"]]])
    rows = (both.groupby("hand_id").agg(person=("person", lambda s: s.mode().iloc[0]),
                                        side=("side", lambda s: s.mode().iloc[0]), first=("frame", "min"))
            .reset_index().sort_values(["person", "side", "first", "hand_id"], kind="stable").reset_index(drop=True))
    return rows


def timeline_runs(frames: np.ndarray, row: np.ndarray, code: np.ndarray) -> pd.DataFrame:
    """Runs of consecutive frames with the same (row, code): columns row, code, start, length.

    frames, row, code: (N,) int, one entry per (row, frame), any order, no duplicates.
    """
    order = np.lexsort((frames, row))
    f, r, c = frames[order], row[order], code[order]
    if not len(f):
        return pd.DataFrame({"row": [], "code": [], "start": [], "length": []})
    new = np.r_[True, (r[1:] != r[:-1]) | (c[1:] != c[:-1]) | (np.diff(f) != 1)]
    starts = np.flatnonzero(new)
    ends = np.r_[starts[1:], len(f)] - 1
    return pd.DataFrame({"row": r[starts], "code": c[starts], "start": f[starts],
                         "length": f[ends] - f[starts] + 1})


def plot_track_timeline(hands3d: pd.DataFrame, tracks: pd.DataFrame, path: str | Path, title: str = "",
                        n_frames: int | None = None) -> None:
    """Which hand_id is seen when: one row per hand track, grouped by person, coloured by method.

    A frame is coloured by the hands3d `method` of the hand in that frame (stereo, mono,
    interpolated; "+"-joined where landmarks differ) and light grey where the hand was tracked in
    2D (some camera) but not reconstructed.
    """
    if tracks.empty and hands3d.empty:
        _nothing(path, "no hand was tracked in this session", title)
        return
    rows = hand_rows(hands3d, tracks)
    row_of = pd.Series(np.arange(len(rows)), index=rows["hand_id"].to_numpy())
    methods = (hands3d.groupby(["frame", "hand_id"])["method"].agg(lambda s: "+".join(sorted(set(s))))
               .reset_index() if len(hands3d) else pd.DataFrame(columns=["frame", "hand_id", "method"]))
    seen = tracks[["frame", "hand_id"]].drop_duplicates()
    seen = seen.merge(methods, on=["frame", "hand_id"], how="outer")
    seen["method"] = seen["method"].fillna("2D only")
    colours = method_colours(list(set(seen["method"])))
    names = list(colours)
    code_of = {m: i for i, m in enumerate(names)}
    runs = timeline_runs(seen["frame"].to_numpy(int), row_of.loc[seen["hand_id"].to_numpy()].to_numpy(),
                         seen["method"].map(code_of).to_numpy(int))
    height = min(2.0 + 0.32 * len(rows), 40.0)
    fig, ax = plt.subplots(figsize=(11, height), constrained_layout=True)
    for code, method in enumerate(names):
        sel = runs[runs["code"] == code]
        ax.barh(sel["row"], sel["length"], left=sel["start"] - 0.5, height=0.7, color=colours[method],
                label=method, linewidth=0)
    ax.set_yticks(np.arange(len(rows)))
    ax.set_yticklabels([f"id {h}  {s}" for h, s in zip(rows["hand_id"], rows["side"])], fontsize=8)
    ax.set_ylim(len(rows) - 0.5, -0.5)
    last = int(max(seen["frame"].max(), (n_frames or 0) - 1))
    ax.set_xlim(-0.5, last + 0.5)
    for person, group in rows.groupby("person", sort=False):
        lo, hi = group.index.min(), group.index.max()
        if lo > 0:
            ax.axhline(lo - 0.5, color="black", lw=0.8)
        ax.text(1.005, (lo + hi) / 2, f"person {person}", transform=ax.get_yaxis_transform(), rotation=90,
                va="center", ha="left", fontsize=9)
    ax.set_xlabel("frame")
    ax.set_title(f"hand tracks over time ({len(rows)} hand_ids), colour = how the 3D points were obtained",
                 loc="left", fontsize=10)
    ax.legend(loc="lower right", bbox_to_anchor=(1.0, 1.0), ncol=len(names), fontsize=8, frameon=False)
    if title:
        fig.suptitle(title)
    _save(fig, path)


def _with_gaps(frames: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Insert NaN between non-consecutive frames so a line breaks at gaps. values: (N, ...)"""
    gap = np.flatnonzero(np.diff(frames) > 1) + 1
    frames_out = np.insert(frames.astype(float), gap, np.nan)
    values_out = np.insert(values.astype(float), gap, np.nan, axis=0)
    return frames_out, values_out


def plot_wrist_trajectories(hands3d: pd.DataFrame, path: str | Path, title: str = "") -> None:
    """Per person: the wrist (landmark 0) of each hand track in 3D, and X, Y, Z over frames.

    The 3D panel is drawn as camera 1 sees the world (X right, -Y up, Z away from the camera);
    a circle marks where a track starts, a triangle where it ends; lines break where a hand is missing.
    """
    wrists = hands3d[hands3d["landmark"] == 0].sort_values(["hand_id", "frame"], kind="stable")
    if wrists.empty:
        _nothing(path, "no wrist was reconstructed in this session", title)
        return
    persons = sorted(wrists["person"].unique())
    fig = plt.figure(figsize=(12, 4.8 * len(persons)), constrained_layout=True)
    subfigs = np.atleast_1d(fig.subfigures(len(persons), 1))
    styles = ["-", "--", ":", "-."]
    for subfig, person in zip(subfigs, persons):
        mine = wrists[wrists["person"] == person]
        grid = subfig.add_gridspec(3, 2, width_ratios=[1.1, 1.4])
        ax3 = subfig.add_subplot(grid[:, 0], projection="3d")
        axes = [subfig.add_subplot(grid[i, 1]) for i in range(3)]
        for k, ((hand_id, side), track) in enumerate(mine.groupby(["hand_id", "side"], sort=True)):
            colour = SIDE_COLOURS.get(side, "tab:gray")
            style = styles[k // 2 % len(styles)]
            frames, xyz = _with_gaps(track["frame"].to_numpy(), track[["X", "Y", "Z"]].to_numpy())
            label = f"id {hand_id} {side} ({len(track)} frames)"
            ax3.plot(xyz[:, 0], xyz[:, 2], -xyz[:, 1], color=colour, ls=style, lw=1.2, marker="o", ms=1.5,
                     label=label)
            start, end = track[["X", "Y", "Z"]].to_numpy()[[0, -1]]
            ax3.scatter([start[0]], [start[2]], [-start[1]], color=colour, marker="o", s=20)
            ax3.scatter([end[0]], [end[2]], [-end[1]], color=colour, marker="^", s=28)
            for axis, (ax, name) in enumerate(zip(axes, "XYZ")):
                ax.plot(frames, xyz[:, axis], color=colour, ls=style, lw=1.0, marker="o", ms=1.5)
        ax3.set_xlabel("X (mm)")
        ax3.set_ylabel("Z (mm, depth)")
        ax3.set_zlabel("-Y (mm, up)")
        ax3.view_init(elev=20, azim=-60)
        # one scale on all three axes, at least 200 mm wide, so the paths keep their real shape
        shown = np.stack([mine["X"], mine["Z"], -mine["Y"]], axis=1)
        centre = (np.nanmin(shown, axis=0) + np.nanmax(shown, axis=0)) / 2
        half = max(float(np.nanmax(np.nanmax(shown, axis=0) - np.nanmin(shown, axis=0))) / 2, 100.0)
        ax3.set_xlim(centre[0] - half, centre[0] + half)
        ax3.set_ylim(centre[1] - half, centre[1] + half)
        ax3.set_zlim(centre[2] - half, centre[2] + half)
        ax3.set_box_aspect((1, 1, 1))
        ax3.tick_params(labelsize=7)
        ax3.legend(fontsize=7, loc="upper left")
        ax3.set_title(f"person {person}: wrist trajectories")
        for ax, name in zip(axes, "XYZ"):
            ax.set_ylabel(f"{name} (mm)")
            ax.grid(alpha=0.3)
        axes[0].set_title(f"person {person}: wrist coordinates per frame (world = camera 1)")
        axes[-1].set_xlabel("frame")
    if title:
        fig.suptitle(title)
    _save(fig, path)


def bone_length_table(hands3d: pd.DataFrame) -> tuple[pd.DataFrame, np.ndarray]:
    """Per hand-frame keys (frame, hand_id, person, side, method) and bone lengths (H, 20), NaN where a
    bone's end is missing; bones in BONES order (four per finger: thumb, index, middle, ring, pinky)."""
    stack = stack_hands3d(hands3d)
    return stack.keys, bone_lengths(stack.points)


def plot_bone_lengths(hands3d: pd.DataFrame, path: str | Path, title: str = "") -> None:
    """Bone lengths over frames, one panel per (person, side), one line per bone and hand track.

    Colour = finger, darker = closer to the wrist. A real bone does not change length, so flat
    lines mean consistent reconstructions; the panel title gives the median over bones of the
    coefficient of variation (std / mean over frames) of each track's bone length.
    """
    keys, lengths = bone_length_table(hands3d)
    if keys.empty:
        _nothing(path, "no hand was reconstructed in this session", title)
        return
    panels = keys[["person", "side"]].drop_duplicates().sort_values(["person", "side"]).to_numpy()
    fig, axes = plt.subplots(len(panels), 1, figsize=(11, 2.9 * len(panels)), squeeze=False,
                             constrained_layout=True, sharex=True)
    for ax, (person, side) in zip(axes[:, 0], panels):
        sel = np.flatnonzero((keys["person"].to_numpy() == person) & (keys["side"].to_numpy() == side))
        cvs = []
        for hand_id in np.unique(keys["hand_id"].to_numpy()[sel]):
            rows = sel[keys["hand_id"].to_numpy()[sel] == hand_id]
            frames, values = _with_gaps(keys["frame"].to_numpy()[rows], lengths[rows])
            marker = "o" if len(rows) < 50 else None
            with np.errstate(invalid="ignore", divide="ignore"):
                mean = np.nanmean(lengths[rows], axis=0)  # rows of a hand_id found in sel: never empty
                cvs.append(np.nanstd(lengths[rows], axis=0) / mean)
            for bone in range(len(BONES)):
                finger, segment = divmod(bone, 4)
                ax.plot(frames, values[:, bone], color=FINGER_COLOURS[finger], alpha=1.0 - 0.2 * segment, lw=0.9,
                        marker=marker, ms=1.5,
                        label=FINGERS[finger] if (segment == 0 and hand_id == keys["hand_id"].to_numpy()[sel][0])
                        else None)
        cv = np.concatenate(cvs)
        cv = cv[np.isfinite(cv)]
        ids = ", ".join(str(h) for h in np.unique(keys["hand_id"].to_numpy()[sel]))
        summary = f"median bone-length variation {100 * np.median(cv):.1f}%" if cv.size else "single frames"
        ax.set_title(f"person {person} {side} hand (hand_id {ids}): {summary}", fontsize=10)
        ax.set_ylabel("bone length (mm)")
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0), frameon=False)
    axes[-1, 0].set_xlabel("frame")
    if title:
        fig.suptitle(title)
    _save(fig, path)


def plot_depth_sigma_calibration(points: pd.DataFrame, path: str | Path, title: str = "") -> None:
    """The true error along the ray against the stated depth_sigma_mm, one panel per method.

    points: columns method, sigma_mm (stated), along_mm (true error along the reference ray), one row per
    point (:func:`hands3d.analysis.depth_sigma_calibration.calibration`). Each panel: |error| against the
    stated sigma per point, the line |error| = sigma (about 68 % of an honest Gaussian's points lie under it),
    and the RMS error per quantile bin of stated sigma (an honest sigma puts it near the line)."""
    methods = [m for m in method_colours(sorted(set(points["method"]))) if (points["method"] == m).any()]
    if not methods:
        _nothing(path, "no point matched to the ground truth", title or "Error along the ray against depth_sigma")
        return
    colours = method_colours(methods)
    fig, axes = plt.subplots(1, len(methods), figsize=(4.5 * len(methods), 4.2), constrained_layout=True,
                             squeeze=False)
    for ax, method in zip(axes[0], methods):
        part = points[points["method"] == method]
        sigma, error = part["sigma_mm"].to_numpy(), part["along_mm"].abs().to_numpy()
        ax.scatter(sigma, error, s=4, alpha=0.3, color=colours[method], label="points")
        top = float(max(np.nanpercentile(error, 99), sigma.max()) * 1.1)
        ax.plot([0, top], [0, top], color="black", lw=1, label="|error| = sigma")
        edges = np.unique(np.quantile(sigma, np.linspace(0, 1, 6)))
        if edges.size >= 2:
            bins = np.clip(np.searchsorted(edges, sigma, side="right") - 1, 0, edges.size - 2)
            stated = np.bincount(bins, sigma) / np.bincount(bins)
            rms = np.sqrt(np.bincount(bins, error ** 2) / np.bincount(bins))
            ok = np.bincount(bins) > 0
            ax.plot(stated[ok], rms[ok], "o-", color="tab:red", label="RMS error per bin")
        within = float((error <= sigma).mean())
        ax.set_xlim(0, top)
        ax.set_ylim(0, top)
        ax.set_xlabel("stated depth_sigma_mm")
        ax.set_ylabel("|true error along the ray| (mm)")
        ax.set_title(f"{method}: {len(part)} points, {100 * within:.1f} % within 1 sigma")
        ax.legend(loc="upper left", fontsize=8)
    if title:
        fig.suptitle(title)
    _save(fig, path)


def plot_calibration_refinement(report: dict, path: str | Path, title: str = "") -> None:
    """The calibration refinement report (calibration_refinement.json) as a figure: per non-reference camera,
    its per-window rotation change (deg) and centre change (mm) relative to the given calibration with their
    standard deviations, the detected change frame marked, and the windows' median epipolar residual with the
    given cameras and with the window's own rotation; the refinement's reprojection error before and after in
    the title."""
    drift = report.get("drift") or {}
    cameras = [c for c, d in drift.get("cameras", {}).items() if any("rotation_deg" in w for w in d["windows"])]
    error = report.get("reprojection_error_px", {})
    before, after = (error.get(k, {}).get("median") for k in ("before", "after"))
    heading = (f"{title}: " if title else "") + f"refinement {report.get('decision', '?')}"
    if before is not None and after is not None:
        heading += f", median reprojection error {before:.2f} -> {after:.2f} px"
    heading += f"\ndrift: {drift.get('detected', 'not run')}"
    if drift.get("change_frame") is not None:
        heading += f" of {drift['camera']} at frame {drift['change_frame']}"
    if not cameras:
        _nothing(path, "no window had enough landmarks for a drift estimate (or drift detection is off)", heading)
        return
    fig, axes = plt.subplots(3, len(cameras), figsize=(10 * len(cameras), 9), constrained_layout=True,
                             squeeze=False)
    for column, name in enumerate(cameras):
        camera = drift["cameras"][name]
        rows = [w for w in camera["windows"] if "rotation_deg" in w]
        centre = np.array([0.5 * (w["start"] + w["stop"] - 1) for w in rows])
        half = np.array([0.5 * (w["stop"] - w["start"]) for w in rows])
        panels = [("rotation_deg", "rotation_sigma_deg", "rotation change (deg)", "tab:blue"),
                  ("centre_change_mm", "centre_sigma_mm", "centre change (mm, baseline kept)", "tab:green")]
        for ax, (key, sigma, label, colour) in zip(axes[:2, column], panels):
            ax.errorbar(centre, [w[key] for w in rows], yerr=[w[sigma] for w in rows], xerr=half, fmt="o",
                        color=colour, ms=4, lw=1, capsize=2)
            ax.set_ylabel(label)
        axes[0, column].set_title(f"camera {name} relative to camera 1: {camera['detected']} "
                                  f"(step {camera['step_deg']:.2f} deg, statistic {camera['step_statistic']:.3g}; "
                                  f"trend {camera['trend_deg']:.2f} deg, {camera['trend_statistic']:.3g}; "
                                  f"threshold {camera['threshold']:g})" if camera["step_deg"] is not None
                                  and np.isfinite(camera["step_deg"]) else f"camera {name}: {camera['detected']}")
        ax = axes[2, column]
        ax.plot(centre, [w["residual_px"]["given"] for w in rows], "o-", color="tab:gray", ms=4,
                label="given cameras")
        ax.plot(centre, [w["residual_px"]["fitted"] for w in rows], "o-", color="tab:red", ms=4,
                label="the window's own rotation")
        ax.set_ylabel("median epipolar residual (px)")
        ax.set_xlabel("frame (window centre; bars: the window and one standard deviation)")
        ax.legend(fontsize=8)
        for ax in axes[:, column]:
            if camera["change_frame"] is not None:
                ax.axvline(camera["change_frame"], color="k", ls="--", lw=1)
    fig.suptitle(heading)
    _save(fig, path)
