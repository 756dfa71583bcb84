"""Snakemake adapter: the calibration refinement and drift figure of one session."""

import json

from hands3d.logs import log_to_file
from hands3d.viz.plots import plot_calibration_refinement

log_to_file(snakemake.log[0])
with open(snakemake.input.report) as handle:
    report = json.load(handle)
plot_calibration_refinement(report, snakemake.output[0], title=f"session {snakemake.wildcards.session}")
