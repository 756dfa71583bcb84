"""The association alone with settings side by side: variants, known identity metrics of a synthetic session, and
the summary's counts."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from hands3d.analysis.association_alone import (
    changed_sessions,
    compare_variants,
    identity_alone,
    parse_variant,
    summary,
)
from hands3d.association.params import AssociationParams

from fixtures import CAMERAS, flat_stretch_scene, ground_truth_table, render_detections


def test_parse_variant():
    assert parse_variant("now") == ("now", {})
    assert parse_variant("before:agreeing_labels_side_weight=0, persons_together=false") == (
        "before", {"agreeing_labels_side_weight": 0, "persons_together": False})
    assert parse_variant("x:max_person_span_mm=null") == ("x", {"max_person_span_mm": None})
    for bad in (":a=1", "x:a", "x:=1"):
        with pytest.raises(ValueError, match="--variant"):
            parse_variant(bad)


def test_identity_alone_scores_a_stretch_cut_off_without_the_labels_vote_and_kept_with_it():
    hands = flat_stretch_scene(-0.3)
    landmarks, _ = render_detections(hands, seed=5)
    truth = ground_truth_table(hands)
    before = identity_alone(landmarks, CAMERAS, truth, replace(AssociationParams(), agreeing_labels_side_weight=0.0))
    now = identity_alone(landmarks, CAMERAS, truth, AssociationParams())
    # before: person 0's right hand has two hand_ids, the stretch's (frames 30-65, both views) of the wrong side
    assert before["ids_max"] == 2 and before["ids_per_hand"] == 1.25
    assert 0.5 < before["track_side_accuracy"] < 1.0
    assert now["ids_max"] == 1 and now["ids_per_hand"] == 1.0 and now["hands"] == 4
    assert now["track_side_accuracy"] == 1.0 and now["track_person_accuracy"] == 1.0
    assert now["frames_to_recover_max"] == 0 and now["confused_pair_fraction"] == 0.0
    assert np.isnan(now["one_view_person_accuracy"])  # every hand is seen by both cameras


def _table() -> pd.DataFrame:
    rows = []
    for session, (a, b) in {"s1": (0.98, 1.0), "s2": (1.0, 1.0), "s3": (0.995, 0.97)}.items():
        for variant, side in (("before", a), ("now", b)):
            rows.append({"session": session, "variant": variant, "track_person_accuracy": 1.0,
                         "track_side_accuracy": side, "one_view_person_accuracy": np.nan,
                         "frames_to_recover_max": 3 if session != "s3" else 9, "ids_per_hand": 1.0,
                         "confused_pair_fraction": 0.0, "ids_max": 1.0})
    return pd.DataFrame(rows)


def test_summary_counts_sessions_meeting_targets_and_changes_against_the_first_variant():
    s = summary(_table()).set_index(["variant", "metric"])
    side_before, side_now = s.loc[("before", "track_side_accuracy")], s.loc[("now", "track_side_accuracy")]
    assert (side_before["meet"], side_before["of"], side_before["worst"]) == (2, 3, 0.98)
    assert (side_now["meet"], side_now["better"], side_now["worse"]) == (2, 1, 1)
    assert pd.isna(side_before["better"])
    recover = s.loc[("now", "frames_to_recover_max")]
    assert (recover["meet"], recover["worst"], recover["better"], recover["worse"]) == (2, 9, 0, 0)
    assert s.loc[("now", "one_view_person_accuracy"), "of"] == 0
    assert pd.isna(s.loc[("now", "confused_pair_fraction"), "meet"])  # no target
    assert sorted(changed_sessions(_table())["session"].unique()) == ["s1", "s3"]


def test_the_command_refuses_a_workdir_without_the_sessions_and_an_unknown_setting(tmp_path, capsys):
    from hands3d.analysis.association_alone import main

    with pytest.raises(SystemExit) as exit_info:
        main(["--workdir", str(tmp_path), "--seeds", "7-8"])
    assert exit_info.value.code == 2
    assert f"{tmp_path}: no landmarks for seed7, seed8" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--workdir", str(tmp_path), "--seeds", "7", "--variant", "a:x=1", "--variant", "a"])
    assert "the names must differ" in capsys.readouterr().err
    # an unknown setting is refused by name before any session is read (there is none here)
    with pytest.raises(ValueError, match="no_such_setting"):
        compare_variants(tmp_path, ["seed7"], [("a", {"no_such_setting": 1})], {})
