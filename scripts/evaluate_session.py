"""Snakemake adapter: per-session summary and, where ground truth exists, its metrics."""

from hands3d.evaluation.identity import identity_pairing_metrics, track_identity_metrics
from hands3d.evaluation.metrics import EvaluationParams, detected_by_oracle, evaluate
from hands3d.evaluation.oracle import associate_oracle
from hands3d.evaluation.summary import session_summary
from hands3d.handframes import stack_points
from hands3d.io.session import load_session
from hands3d.io.tables import read_metadata, read_table, write_json
from hands3d.logs import log_to_file
from hands3d.reconstruction.final_tracks import tracks_with_final_sides

log_to_file(snakemake.log[0])
session = load_session(snakemake)
params = EvaluationParams.from_dict(snakemake.params.evaluation)
frames = {name: read_metadata(path)["video_facts"]["frames"]
          for name, path in zip(session.camera_names, snakemake.input.landmarks)}
hands3d = read_table(snakemake.input.hands3d, "hands3d")
raw = read_table(snakemake.input.hands3d_raw, "hands3d")  # before temporal smoothing
metrics = raw_metrics = None
tracks = read_table(snakemake.input.tracks, "tracks")
# each hand's side as decided from its final 3D hands, for the tracks' own identity
final = tracks_with_final_sides(tracks, hands3d, f"{snakemake.input.hands3d} against {snakemake.input.tracks}")
if snakemake.input.ground_truth:
    truth = read_table(snakemake.input.ground_truth[0], "ground_truth")
    oracle = associate_oracle(session.landmarks, session.cameras, truth)  # each detection's true hand
    detected = detected_by_oracle(oracle, stack_points(truth, ["frame", "person", "side"]).keys)
    metrics = evaluate(hands3d, truth, session.cameras, match_threshold=params.match_threshold, detected=detected)
    metrics.update(identity_pairing_metrics(oracle, tracks))
    metrics.update(track_identity_metrics(oracle, final))
    raw_metrics = evaluate(raw, truth, session.cameras, match_threshold=params.match_threshold)
summary = session_summary(session.name, session.landmarks, frames, tracks,
                          hands3d, metrics, raw, raw_metrics)
write_json(summary, snakemake.output[0])
