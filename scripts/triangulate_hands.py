"""Snakemake adapter: reconstruct the tracked hands of one session (stereo, bones, mono, gaps, smoothing)."""

from hands3d.io.refined_calibration import cameras_in_use
from hands3d.io.session import load_session
from hands3d.io.tables import read_table, write_table
from hands3d.logs import log_to_file
from hands3d.reconstruction.params import SECTIONS, ReconstructionParams
from hands3d.reconstruction.pipeline import reconstruct_session

log_to_file(snakemake.log[0])
session = load_session(snakemake)
cameras = cameras_in_use(session.cameras, snakemake.input.refined_calibration)  # the refined ones, if any
params = ReconstructionParams.from_sections({s: getattr(snakemake.params, s) for s in SECTIONS})
# persons first: the persons' wrists in every view, the depth of one-view hands (mono.from_body)
wrists = read_table(snakemake.input.wrists, "body_wrists") if snakemake.input.wrists else None
result = reconstruct_session(session.landmarks, read_table(snakemake.input.tracks, "tracks"), cameras, params,
                             wrists)
meta = {**session.metadata, "params": params.to_sections(),
        "bone_lengths_mm": {str(k): v for k, v in result.bone_lengths.items()}}
write_table(result.hands3d, snakemake.output.hands3d, "hands3d", meta)
write_table(result.raw, snakemake.output.raw, "hands3d", {**meta, "smoothing_applied": False})
write_table(result.errors, snakemake.output.errors, "reprojection_errors", meta)
