"""Sessions without persons keep the workflow before bodies: on the tiny rendered session (hands and forearms,
no whole persons) the landmarks the workflow writes with the body stage on are the palm detector's on every
frame, exactly as MediaPipe Hands alone gives them, and no body is a person."""

from __future__ import annotations

import pandas as pd
import pytest

from hands3d.detection.hands import LandmarkParams, extract_landmarks
from hands3d.io.tables import read_table

from tinyrun import CAMERAS, SESSION

pytestmark = pytest.mark.slow


def test_no_person_and_the_palm_detector_on_every_frame(tiny_reference):
    persons = read_table(tiny_reference / "results" / SESSION / "persons.parquet", "persons")
    assert (persons["person"] < 0).all()
    # no person, so no body wrist places a one-view hand (mono.from_body): the reconstruction is as before
    assert read_table(tiny_reference / "results" / SESSION / "body_wrists.parquet", "body_wrists").empty
    for camera in CAMERAS:
        written = read_table(tiny_reference / "results" / SESSION / "landmarks" / f"{camera}.parquet", "landmarks")
        alone, _ = extract_landmarks(tiny_reference / "resources" / "demo" / SESSION / f"{camera}.mp4",
                                     LandmarkParams())
        assert len(written) > 0 and (written["body"] == -1).all()
        pd.testing.assert_frame_equal(written.drop(columns=["body", "body_side"]),
                                      alone.drop(columns=["body", "body_side"]), check_exact=True)
