"""The scenario benchmark: seeds, events, the distribution table (known worst, p10, median) and, slow, the command
on one tiny rendered session."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from hands3d.analysis.scenario_benchmark import (
    METRICS,
    cpu_description,
    distribution,
    evaluation_table,
    event_distribution,
    machine_description,
    markdown,
    parse_seeds,
    session_events,
    write_outputs,
)


def test_parse_seeds():
    assert parse_seeds("1000-1003") == [1000, 1001, 1002, 1003]
    assert parse_seeds("1,2,3") == [1, 2, 3]
    assert parse_seeds("1-3,7,2") == [1, 2, 3, 7]
    for bad in ("3-1", "a", "1-", ""):
        with pytest.raises(ValueError, match="--seeds"):
            parse_seeds(bad)


def write_evaluations(folder, recalls, ghost_rates):
    paths = {}
    for i, (recall, ghosts) in enumerate(zip(recalls, ghost_rates)):
        path = folder / f"s{i}" / "evaluation.json"
        path.parent.mkdir()
        path.write_text(json.dumps({"session": f"s{i}", "frames": 150, "ground_truth": {
            "recall": recall, "ghost_rate": ghosts, "mpjpe_mm": 12.0, "id_switches": i % 3}}))
        paths[f"s{i}"] = path
    return paths


def test_distribution_of_fabricated_evaluations(tmp_path):
    # 11 sessions: recall 1.00, 0.95, ..., 0.50 (worst s10); ghost rate 0.00 ... 0.10, worst s3 (0.10)
    recalls = [1.0 - 0.05 * i for i in range(11)]
    ghosts = [0.03, 0.01, 0.02, 0.10, 0.00, 0.04, 0.05, 0.06, 0.07, 0.08, 0.09]
    table = distribution(evaluation_table(write_evaluations(tmp_path, recalls, ghosts))).set_index("metric")
    assert table.loc["recall", ["worst", "p10", "median"]].tolist() == pytest.approx([0.50, 0.55, 0.75])
    assert table.loc["recall", "worst_session"] == "s10"
    assert table.loc["ghost_rate", ["worst", "p10", "median"]].tolist() == pytest.approx([0.10, 0.09, 0.05])
    assert table.loc["ghost_rate", "worst_session"] == "s3"
    assert table.loc["id_switches", ["worst", "median"]].tolist() == [2, 1]  # i % 3: 4 zeros, 4 ones, 3 twos
    assert table.loc["id_switches", "worst_session"] == "s2"  # the first of the worst
    # metrics no session has: no value, not an error; every metric gets a row
    assert table.loc["mpjpe_mono_mm", "n"] == 0 and np.isnan(table.loc["mpjpe_mono_mm", "worst"])
    assert list(table.index) == [name for name, _, _ in METRICS]


def test_distribution_leaves_nan_out_and_p10_interpolates():
    rows = pd.DataFrame({"session": ["a", "b", "c", "d"], "recall": [0.9, np.nan, 0.7, 0.8]})
    table = distribution(rows, [("recall", "recall", True)]).set_index("metric")
    assert table.loc["recall", "n"] == 3
    assert table.loc["recall", "p10"] == pytest.approx(0.7 + 0.2 * 0.1)  # linear between 0.7 and 0.8
    assert table.loc["recall", "worst_session"] == "c"


def test_the_table_names_the_machine_it_was_measured_on(tmp_path):
    """The same seeds and code give other figures on another CPU: the table's first line says where."""
    from importlib.metadata import version

    rows = pd.DataFrame({"session": ["seed1", "seed2"], "recall": [0.9, 0.7]})
    write_outputs(tmp_path, rows, pd.DataFrame(columns=["session", "kind"]), machine="Test CPU, 2 CPUs")
    text = (tmp_path / "benchmark_table.md").read_text()
    assert text.splitlines()[0] == "Machine: Test CPU, 2 CPUs"
    assert "| recall | 2 | 0.700 |" in text
    described = machine_description()
    assert described.endswith(f", mediapipe {version('mediapipe')}") and " CPUs, " in described
    cpuinfo = ("processor\t: 0\nvendor_id\t: AuthenticAMD\ncpu family\t: 26\nmodel\t\t: 2\nmodel name\t: AMD EPYC\n"
               "stepping\t: 1\nflags\t\t: fpu sse2 avx2 fma\n\nprocessor\t: 1\nmodel name\t: Other CPU\n")
    assert cpu_description(cpuinfo) == "AMD EPYC (family 26, model 2, stepping 1; avx2 fma)"
    other = cpuinfo.replace("avx2 fma", "sse2 avx512f")
    assert cpu_description(other) == "AMD EPYC (family 26, model 2, stepping 1; avx512f)"
    assert cpu_description("processor\t: 0\nflags\t: avx2\n") == ""  # no model named: the platform's name instead
    write_outputs(tmp_path, rows, pd.DataFrame(columns=["session", "kind"]))
    assert (tmp_path / "benchmark_table.md").read_text().splitlines()[0] == f"Machine: {described}"


def test_unreadable_evaluation_names_the_file(tmp_path):
    path = tmp_path / "evaluation.json"
    path.write_text("{not json")
    with pytest.raises(ValueError, match="evaluation.json"):
        evaluation_table({"s": path})


def test_event_distribution_per_kind():
    events = pd.DataFrame({"session": ["s1", "s1", "s2", "s2"], "kind": ["leave", "touch", "leave", "touch"],
                           "start": [10, 40, 12, 60], "stop": [20, 50, 30, 70],
                           "recall": [0.9, 0.5, 0.6, 0.7], "split_pair_fraction": [0.0, 0.2, 0.1, 0.0]})
    metrics = [("recall", "recall", True), ("split_pair_fraction", "split_pair_fraction", False)]
    table = event_distribution(events, metrics).set_index(["kind", "metric"])
    assert table.loc[("leave", "recall"), "worst"] == 0.6
    assert table.loc[("leave", "recall"), "worst_session"] == "s2:12-30"
    assert table.loc[("touch", "split_pair_fraction"), "worst_session"] == "s1:40-50"
    assert table.loc[("touch", "recall"), "median"] == pytest.approx(0.6)
    text = markdown(table.reset_index())
    assert text.splitlines()[0] == "| kind | metric | n | worst | p10 | median | worst_session |"
    assert "| leave | recall | 2 | 0.600 |" in text


def test_events_of_the_demo_scene_and_of_a_scenario(tmp_path):
    demo = session_events(tmp_path, 150).set_index("kind")
    assert demo.loc["leave", ["start", "stop"]].tolist() == [51, 84]  # 0.34 and 0.56 of 150 frames
    assert demo.loc["leave", "hands"] == ((1, "Right"),)
    (tmp_path / "scenario.json").write_text(json.dumps({"events": [
        {"kind": "hidden", "start": 5, "stop": 9, "person": 1, "side": "Left", "camera": 0},
        {"kind": "lean", "start": 20, "stop": 40, "person": 0, "side": None, "camera": None},
        {"kind": "handover", "start": 50, "stop": 70, "person": 0, "side": "Right", "camera": 1}]}))
    events = session_events(tmp_path, 150)
    assert events["kind"].tolist() == ["hidden", "lean", "handover"]
    assert events["stop"].tolist() == [8, 39, 69]  # the scenario's stop is exclusive
    assert events["hands"].tolist() == [((1, "Left"),), ((0, "Left"), (0, "Right")), ((0, "Right"), (1, "Left"))]
    (tmp_path / "scenario.json").write_text(json.dumps({"events": [{"kind": "leave", "start": 5}]}))
    with pytest.raises(ValueError, match="scenario.json: event 0 lacks"):
        session_events(tmp_path, 150)


@pytest.mark.slow
def test_the_command_on_one_tiny_session(tmp_path, capsys):
    """Render, run the workflow, score: the tables are written, and the whole session through the windowed
    metrics gives evaluation.json's values."""
    from hands3d.analysis.comparison import load_config
    from hands3d.analysis.scenario_benchmark import REPO, load_session_data, main
    from hands3d.evaluation.oracle import associate_oracle
    from hands3d.evaluation.windows import score_session, window_metrics

    main(["--seeds", "3", "--frames", "12", "--workdir", str(tmp_path), "--cores", "2"])
    out = capsys.readouterr().out
    assert "development seeds 3, 12 frames, 1 sessions scored" in out
    for name in ("benchmark_sessions.tsv", "benchmark_events.tsv", "benchmark_table.tsv", "benchmark_table.md"):
        assert (tmp_path / name).stat().st_size > 0
    sessions = pd.read_csv(tmp_path / "benchmark_sessions.tsv", sep="\t")
    assert sessions["session"].tolist() == ["seed3"] and 0 < sessions["recall_vs_oracle"].iloc[0] <= 1.5
    assert bool(sessions["scenario"].iloc[0])
    assert (tmp_path / "renders" / "seed3" / "scenario.json").exists()
    assert not (tmp_path / "results" / "seed3" / "overlay").exists()
    data = load_session_data(tmp_path, "seed3")
    threshold = load_config(REPO / "config" / "config.yaml")["evaluation"]["match_threshold"]
    scored = score_session(data.hands3d, data.ground_truth, data.cameras, threshold,
                           associate_oracle(data.landmarks, data.cameras, data.ground_truth), data.tracks)
    whole = window_metrics(scored, {(0, "Left"), (0, "Right"), (1, "Left"), (1, "Right")}, 0, 11)
    truth = data.evaluation["ground_truth"]
    for key in ("recall", "recall_any_view", "recall_detected", "ghost_rate", "id_switches", "ids_per_gt_hand",
                "person_accuracy", "side_accuracy", "mpjpe_stereo_mm", "split_pair_fraction", "confusions",
                "frames_to_recover_max", "pair_frames_to_recover_max"):
        assert whole[key] == pytest.approx(truth[key], nan_ok=True), key


def test_a_session_rendered_otherwise_is_not_kept(tmp_path):
    from hands3d.analysis.scenario_benchmark import render_session
    from hands3d.io.tables import empty_table, write_table
    from hands3d.synthetic.scenario import sample_scenario
    from hands3d.synthetic.scene import inside_room
    from hands3d.synthetic.session import GENERATOR_VERSION

    generator = f"hands3d.synthetic v{GENERATOR_VERSION}"

    def rendered(**metadata):
        write_table(empty_table("ground_truth"), tmp_path / "ground_truth.parquet", "ground_truth", metadata)

    rendered(seed=5, n_frames=10, generator=generator)
    with pytest.raises(ValueError, match="rendered with seed 5 and 10 frames, not seed 6"):
        render_session(tmp_path, 6, 10)
    with pytest.raises(ValueError, match="without a scenario"):
        render_session(tmp_path, 5, 10)
    today = sample_scenario(5, 10).to_json()
    rendered(seed=5, n_frames=10, generator=generator, scenario=json.dumps(today))
    assert render_session(tmp_path, 5, 10) == 0.0  # kept
    rendered(seed=5, n_frames=10, generator=generator, scenario=json.dumps({**today, "events": []}))
    with pytest.raises(ValueError, match="another version"):
        render_session(tmp_path, 5, 10)
    rendered(seed=5, n_frames=10, generator="hands3d.synthetic v1", scenario=json.dumps(today))
    with pytest.raises(ValueError, match="rendered by hands3d.synthetic v1, not hands3d.synthetic v"):
        render_session(tmp_path, 5, 10)
    # version 2 drew the same images while every rendered camera stood inside the room (seed 5; seed 3, whose FC3,
    # not rendered, stands outside), not otherwise (seed 4's FC2)
    rendered(seed=5, n_frames=10, generator="hands3d.synthetic v2", scenario=json.dumps(today))
    assert render_session(tmp_path, 5, 10) == 0.0
    seed3 = sample_scenario(3, 10)
    assert [inside_room(place.position_mm()) for place in seed3.cameras] == [True, True, False]
    rendered(seed=3, n_frames=10, generator="hands3d.synthetic v2", scenario=json.dumps(seed3.to_json()))
    assert render_session(tmp_path, 3, 10) == 0.0
    seed4 = json.dumps(sample_scenario(4, 10).to_json())
    rendered(seed=4, n_frames=10, generator="hands3d.synthetic v2", scenario=seed4)
    with pytest.raises(ValueError, match="rendered by hands3d.synthetic v2, not hands3d.synthetic v3"):
        render_session(tmp_path, 4, 10)
