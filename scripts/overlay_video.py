"""Snakemake adapter: the overlay video of one session x camera."""

from hands3d.io.session import load_session
from hands3d.io.tables import read_metadata, read_table
from hands3d.logs import log_to_file
from hands3d.reconstruction.final_tracks import tracks_with_final_sides
from hands3d.viz.overlay import OverlayParams, render_overlay

log_to_file(snakemake.log[0])
session = load_session(snakemake, landmarks=False)
camera = session.cameras[session.camera_names.index(snakemake.wildcards.camera)]
hands3d = read_table(snakemake.input.hands3d, "hands3d")
# each detection labelled with its hand's side as decided from its final 3D hands, as hands3d has it
tracks = tracks_with_final_sides(read_table(snakemake.input.tracks, "tracks"), hands3d,
                                 f"{snakemake.input.hands3d} against {snakemake.input.tracks}")
render_overlay(
    snakemake.input.video,
    snakemake.output[0],
    camera,
    read_table(snakemake.input.landmarks, "landmarks"),
    tracks,
    hands3d,
    OverlayParams.from_dict(snakemake.params.overlays),
    session=session.name,
    max_frames=read_metadata(snakemake.input.landmarks)["video_facts"]["frames"],
)
