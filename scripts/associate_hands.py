"""Snakemake adapter: associate detections across cameras and over time into hand tracks (by the bodies where
the body stage found them)."""

from hands3d.association.body_tracks import associate_with_bodies
from hands3d.association.params import AssociationParams
from hands3d.association.persons import BodyIdentityParams
from hands3d.io.session import load_session
from hands3d.io.tables import read_table, write_table
from hands3d.logs import log_to_file

log_to_file(snakemake.log[0])
session = load_session(snakemake)
bodies = {name: read_table(path, "bodies") for name, path in zip(session.camera_names, snakemake.input.bodies)}
tracks = associate_with_bodies(session.landmarks, bodies, session.cameras,
                               AssociationParams.from_dict(snakemake.params.association),
                               BodyIdentityParams.from_dict(snakemake.params.body_identity))
meta = {**session.metadata, "params": snakemake.params.association, "body_identity": snakemake.params.body_identity}
write_table(tracks, snakemake.output[0], "tracks", meta)
