"""Snakemake adapter: which body tracklets of the session's cameras are persons (matched across cameras, of
human size), and the persons' wrists in every view."""

from hands3d.association.persons import BodyIdentityParams, persons_tables
from hands3d.io.session import load_session
from hands3d.io.tables import read_table, write_table
from hands3d.logs import log_to_file

log_to_file(snakemake.log[0])
session = load_session(snakemake, landmarks=False)
bodies = {name: read_table(path, "bodies") for name, path in zip(session.camera_names, snakemake.input.bodies)}
persons, wrists = persons_tables(bodies, session.cameras, BodyIdentityParams.from_dict(snakemake.params.body_identity))
meta = {**session.metadata, "params": snakemake.params.body_identity}
write_table(persons, snakemake.output.persons, "persons", meta)
write_table(wrists, snakemake.output.wrists, "body_wrists", meta)
