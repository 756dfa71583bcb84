"""Snakemake adapter: render one synthetic demo session (videos, calibrations, ground truth)."""

from pathlib import Path

from hands3d.logs import log_to_file
from hands3d.synthetic.session import synthesize_session

log_to_file(snakemake.log[0])
synthesize_session(
    Path(snakemake.output.ground_truth).parent,
    n_frames=snakemake.params.session["n_frames"],
    seed=snakemake.params.session["seed"],
    cameras=snakemake.params.cameras,
    fps=snakemake.params.fps,
)
