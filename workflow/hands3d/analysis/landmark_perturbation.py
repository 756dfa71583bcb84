"""How much a session's ground-truth figures move when MediaPipe's output moves, as it does between CPUs.

MediaPipe's compute kernels depend on the CPU (an AVX machine and an AVX2 machine give different landmarks
and, near a threshold, different detections); everything after it gives the same decisions and values to
about 1e-9 mm (README "Measured", "Figures that depend on the machine"). This reruns association,
reconstruction and evaluation of a finished run on landmarks changed as another machine might change them:
every landmark moved by Gaussian noise of ``--noise-px`` and a fraction ``--drop`` of the detections removed,
``--draws`` times, and prints each draw's figures and their range. The tests' margins on MediaPipe-dependent
figures come from this range.

    python -m hands3d.analysis.landmark_perturbation --workdir RUN --session tiny --draws 20
    python -m hands3d.analysis.landmark_perturbation --workdir RUN --session tiny --landmarks-from OTHER

--landmarks-from: no perturbation, but the landmarks tables of another run of the same session (another
machine's) in place of the run's own.
"""

from __future__ import annotations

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
from hands3d.reconstruction.params import SECTIONS, ReconstructionParams
from hands3d.reconstruction.pipeline import reconstruct_session

FIGURES = ["detections", "hands_reconstructed", "hands_stereo", "hands_mono", "mpjpe_mm", "recall", "ghost_rate",
           "reprojection_error_median_px", "side_accuracy", "person_accuracy"]


def perturb(table: pd.DataFrame, rng: np.random.Generator, noise_px: float, drop: float) -> pd.DataFrame:
    """A landmarks table with every landmark moved by N(0, noise_px) in x and y and a fraction `drop` of its
    detections (all 21 rows of each) removed."""
    keys = table[["frame", "detection"]].drop_duplicates()
    kept = keys[rng.random(len(keys)) >= drop]
    out = table.merge(kept, on=["frame", "detection"])
    out[["x", "y"]] = out[["x", "y"]].to_numpy() + rng.normal(0.0, noise_px, (len(out), 2))
    return out


def session_figures(landmarks: Mapping[str, pd.DataFrame], bodies: Mapping[str, pd.DataFrame],
                    cameras: Sequence[Camera], truth: pd.DataFrame, frames: Mapping[str, int],
                    config: Mapping[str, Any]) -> dict[str, Any]:
    """The summary figures (evaluation.json's) of a session from its landmarks, as the workflow computes them."""
    tracks = associate_with_bodies(landmarks, bodies, cameras, AssociationParams.from_dict(config["association"]),
                                   BodyIdentityParams.from_dict(config["body_identity"]))
    params = ReconstructionParams.from_sections({s: config[s] for s in SECTIONS})
    result = reconstruct_session(landmarks, tracks, cameras, params)
    threshold = EvaluationParams.from_dict(config["evaluation"]).match_threshold
    metrics = evaluate(result.hands3d, truth, cameras, match_threshold=threshold, landmarks=landmarks)
    raw = evaluate(result.raw, truth, cameras, match_threshold=threshold)
    return session_summary("", landmarks, frames, tracks, result.hands3d, metrics, result.raw, raw)


def main() -> None:
    parser = run_parser(__doc__)
    parser.add_argument("--draws", type=int, default=20)
    parser.add_argument("--noise-px", type=float, default=0.5)
    parser.add_argument("--drop", type=float, default=0.05)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--landmarks-from", help="working directory of another run of the session")
    args = parser.parse_args()
    run = finished_run(args.workdir, args.configfile, args.session, args.landmarks_from)
    landmarks, bodies, cameras, truth, frames, config = (run.landmarks, run.bodies, run.cameras, run.ground_truth,
                                                         run.frames, run.config)
    rng = np.random.default_rng(args.seed)
    draws = [session_figures(landmarks, bodies, cameras, truth, frames, config)]
    labels = ["as given" if not args.landmarks_from else f"landmarks of {args.landmarks_from}"]
    for i in range(0 if args.landmarks_from else args.draws):
        changed = {n: perturb(t, rng, args.noise_px, args.drop) for n, t in landmarks.items()}
        draws.append(session_figures(changed, bodies, cameras, truth, frames, config))
        labels.append(f"draw {i}")
    table = pd.DataFrame([{k: _value(d, k) for k in FIGURES} for d in draws], index=labels)
    with pd.option_context("display.width", 200, "display.max_columns", 20):
        print(table.to_string())
        if len(table) > 1:
            print("\nrange over the draws:")
            print(table.iloc[1:].agg(["min", "max"]).to_string())


def _value(summary: Mapping[str, Any], key: str) -> Any:
    return summary.get(key, summary.get("ground_truth", {}).get(key))


if __name__ == "__main__":
    main()
