"""Snakemake adapter: track timeline, wrist trajectories and bone lengths of one session."""

from hands3d.io.tables import read_metadata, read_table
from hands3d.logs import log_to_file
from hands3d.reconstruction.final_tracks import tracks_with_final_sides
from hands3d.viz.plots import plot_bone_lengths, plot_track_timeline, plot_wrist_trajectories

log_to_file(snakemake.log[0])
title = f"session {snakemake.wildcards.session}"
hands3d = read_table(snakemake.input.hands3d, "hands3d")
n_frames = max(read_metadata(path)["video_facts"]["frames"] for path in snakemake.input.landmarks)
tracks = tracks_with_final_sides(read_table(snakemake.input.tracks, "tracks"), hands3d,  # one side per hand
                                 f"{snakemake.input.hands3d} against {snakemake.input.tracks}")
plot_track_timeline(hands3d, tracks, snakemake.output.timeline, title, n_frames=n_frames)
plot_wrist_trajectories(hands3d, snakemake.output.wrists, title)
plot_bone_lengths(hands3d, snakemake.output.bones, title)
