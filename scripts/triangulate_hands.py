"""Snakemake adapter: triangulate and filter the tracked hands of one session."""

from hands3d.calibration import load_cameras
from hands3d.logs import log_to_file
from hands3d.reconstruction import FilterParams, TriangulationParams, reconstruct
from hands3d.tables import read_table, write_table

log_to_file(snakemake.log[0])
names = list(snakemake.params.cameras)
cameras = load_cameras(list(zip(names, snakemake.input.calibrations)))
landmarks = {name: read_table(path, "landmarks") for name, path in zip(names, snakemake.input.landmarks)}
hands3d, errors = reconstruct(
    landmarks,
    read_table(snakemake.input.tracks, "tracks"),
    cameras,
    TriangulationParams.from_dict(snakemake.params.triangulation),
    FilterParams.from_dict(snakemake.params.filtering),
)
meta = {"session": snakemake.wildcards.session, "cameras": names,
        "params": {"triangulation": snakemake.params.triangulation, "filtering": snakemake.params.filtering}}
write_table(hands3d, snakemake.output.hands3d, "hands3d", meta)
write_table(errors, snakemake.output.errors, "reprojection_errors", meta)
