"""Figures of a session: reprojection error over frames per camera, filtered against unfiltered."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

STAGE_STYLE = {"unfiltered": dict(color="tab:gray", alpha=0.8), "filtered": dict(color="tab:red", alpha=0.9)}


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
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=100)
    plt.close(fig)
    tmp.replace(path)
