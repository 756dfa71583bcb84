"""The calibration refinement's time against the reconstruction's, side by side in one process, on a finished
run's session and on a long session made of it.

``--tiles K`` repeats the session's landmarks and tracks K times one after the other (frames shifted by the
session's length, each copy's tracks their own hand ids): a session K times as long with the same hands, so
the parts of the refinement that grow with the session (gathering and triangulating the candidates, drift
detection's windows) show against the fixed bundle adjustments of ``max_points`` landmarks. Each repetition
(``--repeats``) times, in turn: the refinement as the workflow runs it (:func:`refine_and_detect`: candidates,
three adjustments, drift detection), its candidates and its drift detection alone, and the reconstruction
(:func:`reconstruct_session`); the medians are printed, with the ratio refinement / reconstruction.

    python -m hands3d.analysis.refinement_time --workdir RUN --session S [--tiles 100]
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Mapping

import numpy as np
import pandas as pd

from hands3d.analysis.comparison import finished_run
from hands3d.analysis.run_cli import run_parser
from hands3d.io.tables import read_table
from hands3d.reconstruction.calibration_refinement import RefinementParams, stereo_candidates
from hands3d.reconstruction.drift import detect_drift, refine_and_detect
from hands3d.reconstruction.params import SECTIONS, ReconstructionParams
from hands3d.reconstruction.pipeline import reconstruct_session


def tiled(landmarks: Mapping[str, pd.DataFrame], tracks: pd.DataFrame, tiles: int
          ) -> tuple[dict[str, pd.DataFrame], pd.DataFrame]:
    """The landmarks tables and tracks repeated `tiles` times, each copy's frames shifted by the session's
    length and its hand ids by the number of hand ids."""
    length = int(max(t["frame"].max() for t in landmarks.values() if len(t)) + 1)
    ids = int(tracks["hand_id"].max() + 1)
    out = {name: pd.concat([t.assign(frame=t["frame"] + k * length) for k in range(tiles)], ignore_index=True)
           for name, t in landmarks.items()}
    copies = [tracks.assign(frame=tracks["frame"] + k * length, hand_id=tracks["hand_id"] + k * ids)
              for k in range(tiles)]
    return out, pd.concat(copies, ignore_index=True)


def main() -> None:
    parser = run_parser(__doc__)
    parser.add_argument("--tiles", type=int, default=1, help="copies of the session one after the other")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--mode", default="extrinsics", choices=["extrinsics", "extrinsics+focal"])
    args = parser.parse_args()
    run = finished_run(args.workdir, args.configfile, args.session)
    tracks = read_table(Path(args.workdir) / "results" / args.session / "tracks.parquet", "tracks")
    landmarks, tracks = tiled(run.landmarks, tracks, args.tiles)
    params = RefinementParams.from_dict(run.config["refinement"])
    reconstruction = ReconstructionParams.from_sections({s: run.config[s] for s in SECTIONS})
    rows = []
    for _ in range(args.repeats):
        started = time.perf_counter()
        refined = refine_and_detect(landmarks, tracks, run.cameras, args.mode, params)
        refine_s = time.perf_counter() - started
        started = time.perf_counter()
        candidates = stereo_candidates(landmarks, tracks, run.cameras, params)
        candidates_s = time.perf_counter() - started
        started = time.perf_counter()
        detect_drift(candidates, run.cameras, params, args.mode)
        drift_s = time.perf_counter() - started
        started = time.perf_counter()
        reconstruct_session(landmarks, tracks, run.cameras, reconstruction)
        reconstruct_s = time.perf_counter() - started
        rows.append({"refine_s": refine_s, "of_which_candidates_s": candidates_s, "of_which_drift_s": drift_s,
                     "reconstruct_s": reconstruct_s, "ratio": refine_s / reconstruct_s})
    table = pd.DataFrame(rows)
    frames = int(tracks["frame"].nunique())
    print(f"session {args.session} x {args.tiles}: {frames} frames, {len(candidates.frames)} candidate landmarks, "
          f"decision {refined.report['decision']}, drift {refined.report.get('drift', {}).get('detected')}")
    with pd.option_context("display.width", 200, "display.float_format", "{:.3f}".format):
        print(table.to_string(index=False))
    median = table.median()
    print(f"median: refinement {median['refine_s']:.2f} s (candidates {median['of_which_candidates_s']:.2f} s, "
          f"drift {median['of_which_drift_s']:.2f} s), reconstruction {median['reconstruct_s']:.2f} s, "
          f"ratio {median['refine_s'] / median['reconstruct_s']:.3f} (per repetition: "
          f"{np.round(table['ratio'].to_numpy(), 3).tolist()})")


if __name__ == "__main__":
    main()
