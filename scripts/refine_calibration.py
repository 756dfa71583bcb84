"""Snakemake adapter: refine one session's cameras from its tracked hands; write them and the report."""

from hands3d.io.refined_calibration import write_refined_cameras
from hands3d.io.session import load_session
from hands3d.io.tables import read_table, write_json
from hands3d.logs import log_to_file
from hands3d.reconstruction.calibration_refinement import RefinementParams
from hands3d.reconstruction.drift import refine_and_detect

log_to_file(snakemake.log[0])
session = load_session(snakemake)
refined = refine_and_detect(session.landmarks, read_table(snakemake.input.tracks, "tracks"), session.cameras,
                            snakemake.params.mode, RefinementParams.from_dict(snakemake.params.refinement))
write_refined_cameras(snakemake.output.calibration, refined.cameras)
write_json({**session.metadata, **refined.report}, snakemake.output.report)
