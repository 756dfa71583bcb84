"""The shipped config: valid against its schema, and its defaults are the library's defaults."""

from __future__ import annotations

import copy
from dataclasses import asdict
from pathlib import Path

import pytest
import yaml
from snakemake.exceptions import WorkflowError
from snakemake.utils import validate

from hands3d.association import AssociationParams
from hands3d.inputs import InputParams
from hands3d.landmarks import LandmarkParams
from hands3d.reconstruction import FilterParams, TriangulationParams

REPO = Path(__file__).resolve().parents[1]
SCHEMA = str(REPO / "workflow" / "schemas" / "config.schema.yaml")
SECTIONS = {"inputs": InputParams, "landmarks": LandmarkParams, "association": AssociationParams,
            "triangulation": TriangulationParams, "filtering": FilterParams}


def shipped() -> dict:
    return yaml.safe_load((REPO / "config" / "config.yaml").read_text())


def test_shipped_config_is_valid():
    validate(shipped(), SCHEMA)


@pytest.mark.parametrize("section", sorted(SECTIONS))
def test_config_and_schema_defaults_are_the_library_defaults(section):
    cls = SECTIONS[section]
    assert cls.from_dict(shipped()[section]) == cls()
    schema = yaml.safe_load(Path(SCHEMA).read_text())["properties"][section]["properties"]
    defaults = {name: spec["default"] for name, spec in schema.items()}
    assert defaults == asdict(cls())
    filled = {"sessions": "x.tsv", section: {}}
    validate(filled, SCHEMA)  # an empty section gets every default from the schema
    assert cls.from_dict(filled[section]) == cls()


@pytest.mark.parametrize("section, key, value", [
    ("triangulation", "loss", "cubic"),
    ("triangulation", "max_iterations", -1),
    ("filtering", "min_confidence", 1.5),
    ("landmarks", "model_complexity", 2),
    ("association", "position_smoothing", 2.0),
    ("association", "min_landmarks", 30),
    ("inputs", "on_mismatch", "ignore"),
    ("evaluation", "match_threshold", 0),
])
def test_out_of_range_values_are_rejected_naming_the_setting(section, key, value):
    config = copy.deepcopy(shipped())
    config[section][key] = value
    with pytest.raises(WorkflowError, match=key):
        validate(config, SCHEMA)


def test_unknown_setting_is_rejected():
    config = copy.deepcopy(shipped())
    config["triangulation"]["los"] = "soft_l1"
    with pytest.raises(WorkflowError, match="los"):
        validate(config, SCHEMA)
