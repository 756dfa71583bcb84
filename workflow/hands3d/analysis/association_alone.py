"""The association alone, with settings side by side, on a finished scenario benchmark's detections.

    python -m hands3d.analysis.association_alone --workdir DIR --seeds 8000-8029 \\
        --variant before:agreeing_labels_side_weight=0 --variant now

For every session of DIR (a :mod:`hands3d.analysis.scenario_benchmark` workdir whose workflow has run) and every
variant (NAME[:KEY=VALUE,...], each KEY an ``association`` setting overriding the config's; a variant without
overrides is the config itself), it runs the association on the session's landmarks and scores its tracks against
perfect association (:func:`hands3d.evaluation.oracle.associate_oracle`) on the detections:
track_person_accuracy, track_side_accuracy, one_view_person_accuracy
(:func:`hands3d.evaluation.identity.track_identity_metrics`), frames_to_recover_max and confused_pair_fraction
(as :func:`hands3d.evaluation.identity.identity_pairing_metrics`), and ids_per_hand: the mean over the true hands of
the number of hand_ids their detections carry (``ids_max`` the largest). No reconstruction runs, so this is seconds a
session: it measures what an association change does to identity, not to 3D (for that, the benchmark itself). Its
track_side_accuracy is the association's side; the workflow's evaluation.json scores each hand's side as its final
3D hands decided it (:mod:`hands3d.reconstruction.final_tracks`), which this does not reconstruct.

It prints, per variant, how many sessions meet each of the issue's targets that these metrics carry (track person
and side >= 0.99, one-view person >= 0.99, frames_to_recover <= 5, ids_per_hand <= 1.2), their mean and worst, and
for every other variant against the first, in how many sessions each metric is better and worse, and the sessions
that changed. With ``--out FILE`` the per-session table is written as TSV.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import pandas as pd

from hands3d.association.associate import associate
from hands3d.association.params import AssociationParams
from hands3d.evaluation.identity import (
    confusions,
    pair_frames,
    pairing_summary,
    track_identity_metrics,
    view_assignments,
)
from hands3d.evaluation.oracle import associate_oracle
from hands3d.geometry.camera import Camera

REPO = Path(__file__).resolve().parents[3]

#: (metric, higher is better, target: the issue's threshold, or None)
METRICS: tuple[tuple[str, bool, float | None], ...] = (
    ("track_person_accuracy", True, 0.99),
    ("track_side_accuracy", True, 0.99),
    ("one_view_person_accuracy", True, 0.99),
    ("frames_to_recover_max", False, 5),
    ("ids_per_hand", False, 1.2),
    ("confused_pair_fraction", False, None),
    ("ids_max", False, None),
)


def parse_variant(text: str) -> tuple[str, dict[str, Any]]:
    """'NAME' or 'NAME:KEY=VALUE,KEY=VALUE' -> (name, overrides); values read as YAML scalars (0.5, true, null)."""
    import yaml

    name, _, rest = text.partition(":")
    if not name.strip():
        raise ValueError(f"--variant {text!r}: a variant needs a name (NAME[:KEY=VALUE,...])")
    overrides: dict[str, Any] = {}
    for item in filter(None, (part.strip() for part in rest.split(","))):
        key, eq, value = item.partition("=")
        if not eq or not key.strip():
            raise ValueError(f"--variant {text!r}: cannot read {item!r} (expected KEY=VALUE)")
        overrides[key.strip()] = yaml.safe_load(value)
    return name.strip(), overrides


def identity_alone(landmarks: Mapping[str, pd.DataFrame], cameras: Sequence[Camera], ground_truth: pd.DataFrame,
                   params: AssociationParams, oracle: pd.DataFrame | None = None) -> dict[str, Any]:
    """The association's identity metrics on one session's detections (module docstring).

    oracle: :func:`associate_oracle` of the same detections, when already known (it does not depend on `params`)."""
    if oracle is None:
        oracle = associate_oracle(landmarks, cameras, ground_truth)
    tracks = associate(landmarks, cameras, params)
    assigned = view_assignments(oracle, tracks)  # once, for the pairing metrics and the IDs per hand
    pairs = pair_frames(assigned)
    out: dict[str, Any] = {**track_identity_metrics(oracle, tracks),
                           **pairing_summary(pairs, confusions(pairs, assigned))}
    ids = assigned[assigned["hand_id"] >= 0].groupby(["person", "side"])["hand_id"].nunique()
    out["ids_per_hand"] = float(ids.mean()) if len(ids) else float("nan")
    out["ids_max"] = float(ids.max()) if len(ids) else float("nan")
    out["hands"] = int(tracks["hand_id"].nunique()) if len(tracks) else 0
    return out


def compare_variants(workdir: str | Path, sessions: Sequence[str], variants: Sequence[tuple[str, Mapping[str, Any]]],
                     config: Mapping[str, Any]) -> pd.DataFrame:
    """One row per session and variant: session, variant, and :func:`identity_alone`'s metrics. config: the
    ``association`` section every variant's overrides apply to."""
    from hands3d.analysis.scenario_benchmark import load_session_data

    params = {name: AssociationParams.from_dict({**config, **overrides}) for name, overrides in variants}
    rows = []
    for session in sessions:
        data = load_session_data(Path(workdir), session)
        oracle = associate_oracle(data.landmarks, data.cameras, data.ground_truth)
        for name, _ in variants:
            metrics = identity_alone(data.landmarks, data.cameras, data.ground_truth, params[name], oracle)
            rows.append({"session": session, "variant": name, **metrics})
    return pd.DataFrame(rows)


def summary(table: pd.DataFrame) -> pd.DataFrame:
    """Per variant (rows, in first-seen order) and metric: sessions meeting the target ('meet', 'of' the sessions
    with a value), mean and worst; for every variant after the first, the sessions better and worse than in the
    first. Columns: variant, metric, meet, of, mean, worst, better, worse (meet, better, worse: NA where there is no
    target, or for the first variant)."""
    variants = list(dict.fromkeys(table["variant"]))
    first = table[table["variant"] == variants[0]].set_index("session")
    rows = []
    for name in variants:
        mine = table[table["variant"] == name].set_index("session")
        for metric, higher, target in METRICS:
            values = mine[metric].dropna()
            meet = (values >= target) if higher else (values <= target) if target is not None else None
            delta = (mine[metric] - first[metric]).reindex(mine.index).dropna()
            better = int((delta > 1e-12).sum() if higher else (delta < -1e-12).sum())
            worse = int((delta < -1e-12).sum() if higher else (delta > 1e-12).sum())
            rows.append({"variant": name, "metric": metric, "meet": int(meet.sum()) if meet is not None else None,
                         "of": int(values.size), "mean": float(values.mean()) if values.size else float("nan"),
                         "worst": float(values.min() if higher else values.max()) if values.size else float("nan"),
                         "better": better if name != variants[0] else None,
                         "worse": worse if name != variants[0] else None})
    return pd.DataFrame(rows).astype({"meet": "Int64", "better": "Int64", "worse": "Int64"})


def changed_sessions(table: pd.DataFrame) -> pd.DataFrame:
    """The sessions where any :data:`METRICS` value differs between variants: one row per session and variant."""
    values = table.set_index(["session", "variant"])[[m for m, _, _ in METRICS]]
    spread = values.groupby(level="session").agg(lambda s: np.nanmax(s) - np.nanmin(s) if s.notna().any() else 0)
    changed = spread.index[(spread.fillna(0) > 1e-12).any(axis=1)]
    return values.loc[values.index.get_level_values("session").isin(changed)].reset_index()


def main(argv: Sequence[str] | None = None) -> None:
    import yaml

    from hands3d.analysis.scenario_benchmark import parse_seeds, session_name

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--workdir", required=True, help="a scenario benchmark workdir whose workflow has run")
    parser.add_argument("--seeds", required=True, help="e.g. 8000-8029 or 1,2,3")
    parser.add_argument("--variant", action="append", default=[],
                        help="NAME[:KEY=VALUE,...] (association settings); repeat; the first is the reference. "
                             "Default: one variant, the config")
    parser.add_argument("--configfile", default=str(REPO / "config" / "config.yaml"),
                        help="config whose association section the variants override (default: the repo's)")
    parser.add_argument("--out", help="write the per-session table here (TSV)")
    args = parser.parse_args(argv)
    try:
        variants = [parse_variant(v) for v in args.variant] or [("config", {})]
        seeds = parse_seeds(args.seeds)
    except ValueError as error:
        parser.error(str(error))
    if len({name for name, _ in variants}) != len(variants):
        parser.error("--variant: the names must differ")
    workdir = Path(args.workdir)
    sessions = [session_name(s) for s in seeds]
    missing = [s for s in sessions if not (workdir / "results" / s / "landmarks").is_dir()]
    if missing:
        parser.error(f"{workdir}: no landmarks for {', '.join(missing)} (run the scenario benchmark first)")
    config = yaml.safe_load(Path(args.configfile).read_text())["association"]
    table = compare_variants(workdir, sessions, variants, config)
    if args.out:
        table.to_csv(args.out, sep="\t", index=False)
    pd.set_option("display.width", 200)
    print(f"association alone, {len(sessions)} sessions of {workdir}, variants: "
          + "; ".join(f"{n} {o or '(the config)'}" for n, o in variants))
    print(summary(table).to_string(index=False, float_format=lambda x: f"{x:.3f}"))
    changed = changed_sessions(table)
    print(f"\n{changed['session'].nunique()} sessions changed:")
    if len(changed):
        print(changed.to_string(index=False, float_format=lambda x: f"{x:.3f}"))


if __name__ == "__main__":
    main()
