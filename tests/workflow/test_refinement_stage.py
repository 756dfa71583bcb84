"""The optional calibration refinement in the real workflow: planned only when switched on, its two outputs, and
triangulation reading the refined cameras."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from hands3d.geometry.refinement import apply_increment
from hands3d.io.refined_calibration import read_refined_cameras, write_refined_cameras
from hands3d.io.tables import read_table

from tinyrun import CAMERAS, SESSION, copy_run, planned_jobs, snakemake

pytestmark = pytest.mark.slow

REPORT_KEYS = {"session", "cameras", "mode", "decision", "reason", "points", "candidate_points", "iterations",
               "condition", "robust_cost", "reprojection_error_px", "baseline_mm", "params", "halves_disagreement",
               "drift"}


def configure(workdir: Path, **sections) -> None:
    path = workdir / "config.yaml"
    config = yaml.safe_load(path.read_text())
    for section, values in sections.items():
        config[section] = {**config[section], **values}
    path.write_text(yaml.safe_dump(config))


def test_refine_none_plans_nothing_new_and_its_settings_rerun_nothing(tmp_path, tiny_reference):
    workdir = copy_run(tiny_reference, tmp_path / "run")
    assert planned_jobs(snakemake(workdir, "-n")) == {}
    configure(workdir, refinement={"max_points": 10, "loss": "huber"})
    assert planned_jobs(snakemake(workdir, "-n")) == {}
    configure(workdir, calibration={"refine": "extrinsics"})
    jobs = planned_jobs(snakemake(workdir, "-n"))
    assert jobs.get("refine_calibration") == 1 and jobs.get("triangulate_hands") == 1
    assert not {"check_inputs", "check_videos", "extract_landmarks", "associate_hands"} & set(jobs)


def test_the_refined_cameras_are_written_reported_and_triangulated_with(tmp_path, tiny_reference):
    workdir = copy_run(tiny_reference, tmp_path / "run")
    configure(workdir, calibration={"refine": "extrinsics"}, refinement={"min_points": 20})
    results = workdir / "results" / SESSION
    snakemake(workdir, f"results/{SESSION}/hands3d.parquet")
    report = json.loads((results / "calibration_refinement.json").read_text())
    assert set(report) == REPORT_KEYS
    assert report["drift"]["detected"] in ("bump", "drift", "none") and set(report["drift"]["cameras"]) == {CAMERAS[1]}
    assert report["decision"] in ("refined", "kept") and report["mode"] == "extrinsics"
    assert set(report["cameras"]) == set(CAMERAS)
    for change in report["cameras"].values():
        assert {"rotation_change_deg", "translation_change_mm", "reprojection_error_px"} <= set(change)
    assert set(report["reprojection_error_px"]["before"]) == {"median", "p95"}
    refined = read_refined_cameras(results / "calibration_refined.yaml", CAMERAS)
    assert [c.name for c in refined] == CAMERAS
    before = read_table(results / "hands3d.parquet", "hands3d")

    # triangulation reads the file: a camera moved in it moves the hands, and the refinement does not run again
    bumped = [refined[0], apply_increment(refined[1], np.r_[np.zeros(3), 30.0, 0.0, 0.0, 0.0])]
    write_refined_cameras(results / "calibration_refined.yaml", bumped)
    jobs = planned_jobs(snakemake(workdir, "-n", f"results/{SESSION}/hands3d.parquet"))
    assert jobs == {"triangulate_hands": 1}
    snakemake(workdir, f"results/{SESSION}/hands3d.parquet")
    after = read_table(results / "hands3d.parquet", "hands3d")
    assert read_refined_cameras(results / "calibration_refined.yaml", CAMERAS) == bumped
    assert not np.allclose(before[["X", "Y", "Z"]].to_numpy()[:10], after[["X", "Y", "Z"]].to_numpy()[:10])
