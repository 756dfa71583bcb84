"""Column schemas of every table hands3d writes, and atomic Parquet I/O with key-value metadata.

The schemas are the public interface of the workflow (README, "Outputs"): a table that does not
match its schema is a bug, so writers check it before anything reaches the disk.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from hands3d.io.atomic import atomic_output

SCHEMA_VERSION = "1"

#: the 3D position of a landmark in the calibration's world frame
_POINT = {"X": "float64", "Y": "float64", "Z": "float64"}
#: name -> ordered mapping column -> pandas dtype
SCHEMAS: dict[str, dict[str, str]] = {
    "landmarks": {
        "frame": "int32", "detection": "int8", "landmark": "int8",
        "x": "float64", "y": "float64", "z": "float64",  # raw pixels, MediaPipe's relative depth
        "wx": "float64", "wy": "float64", "wz": "float64",  # MediaPipe's world landmarks
        "handedness": "object", "handedness_score": "float64",
        "body": "int16", "body_side": "object",  # the body whose wrist the hand is at (-1: none)
    },
    "bodies": {
        "frame": "int32", "body": "int16", "landmark": "int8",
        "x": "float64", "y": "float64", "z": "float64", "visibility": "float64",
        "wx": "float64", "wy": "float64", "wz": "float64",
    },
    "persons": {
        "camera": "object", "body": "int16", "person": "int8",
    },
    "body_wrists": {  # each person's wrists in every view that sees the body, sides as the views agree
        "frame": "int32", "person": "int8", "side": "object", "camera": "object", "x": "float64", "y": "float64",
    },
    "tracks": {
        "frame": "int32", "camera": "object", "detection": "int8",
        "hand_id": "int32", "person": "int8", "side": "object",
    },
    "hands3d": {
        "frame": "int32", "hand_id": "int32", "person": "int8", "side": "object", "landmark": "int8",
        **_POINT,
        "n_views": "int8", "reprojection_error_px": "float64", "method": "object",
        "depth_sigma_mm": "float64",  # standard deviation along the ray of the point's reference view
    },
    "reprojection_errors": {
        "frame": "int32", "hand_id": "int32", "landmark": "int8", "camera": "object",
        "reprojection_error_px": "float64", "stage": "object",
    },
    "ground_truth": {
        "frame": "int32", "person": "int8", "side": "object", "landmark": "int8",
        **_POINT,
    },
}

#: name -> column -> value of a column that tables written before it existed lack (filled in by :func:`conform`)
DEFAULTS: dict[str, dict[str, Any]] = {
    "landmarks": {"body": -1, "body_side": ""},  # -1, "": a detection no body leads to
    "hands3d": {"depth_sigma_mm": float("nan")},  # written before points stated an uncertainty
}

UNITS: dict[str, dict[str, str]] = {
    "landmarks": {"x": "px", "y": "px", "z": "mediapipe relative depth", "wx": "m", "wy": "m", "wz": "m"},
    "bodies": {"x": "px", "y": "px", "z": "mediapipe relative depth", "wx": "m", "wy": "m", "wz": "m"},
    "body_wrists": {"x": "px", "y": "px"},
    "hands3d": {"X": "mm", "Y": "mm", "Z": "mm", "reprojection_error_px": "px",
                "depth_sigma_mm": "mm"},  # world frame of the calibration
    "reprojection_errors": {"reprojection_error_px": "px"},
    "ground_truth": {"X": "mm", "Y": "mm", "Z": "mm"},
}


class SchemaError(ValueError):
    """A table does not have the documented columns or dtypes."""


def empty_table(kind: str) -> pd.DataFrame:
    """An empty table of the given kind with the documented columns and dtypes."""
    return pd.DataFrame({c: pd.Series(dtype=d) for c, d in SCHEMAS[kind].items()})


def conform(df: pd.DataFrame, kind: str) -> pd.DataFrame:
    """Select and cast the documented columns, in order; raise SchemaError if one is missing (columns with a
    default in :data:`DEFAULTS` are filled with it)."""
    schema = SCHEMAS[kind]
    absent = {c: v for c, v in DEFAULTS.get(kind, {}).items() if c not in df.columns}
    if absent:
        df = df.assign(**absent)
    missing = [c for c in schema if c not in df.columns]
    if missing:
        raise SchemaError(f"{kind} table lacks columns {missing}; has {list(df.columns)}")
    out = df.loc[:, list(schema)].copy()
    for column, dtype in schema.items():
        if dtype == "object":
            out[column] = out[column].astype(str) if len(out) else out[column].astype(object)
        else:
            out[column] = out[column].astype(dtype)
    return out.reset_index(drop=True)


def check_schema(df: pd.DataFrame, kind: str, source: str | Path = "table") -> None:
    """Raise SchemaError naming `source` unless df has exactly the documented columns and dtypes."""
    schema = SCHEMAS[kind]
    if list(df.columns) != list(schema):
        raise SchemaError(f"{source}: expected columns {list(schema)}, found {list(df.columns)}")
    for column, dtype in schema.items():
        found = str(df[column].dtype)
        if dtype == "object":
            if found not in ("object", "string", "str"):
                raise SchemaError(f"{source}: column {column} should hold strings, has dtype {found}")
        elif found != dtype:
            raise SchemaError(f"{source}: column {column} should be {dtype}, has dtype {found}")


def write_table(df: pd.DataFrame, path: str | Path, kind: str, metadata: Mapping[str, Any] | None = None) -> None:
    """Write a documented table to Parquet atomically (temporary file in the same folder, then rename).

    The file's key-value metadata carries `hands3d.schema` (kind), `hands3d.schema_version`,
    `hands3d.units` (JSON) and every entry of `metadata` as JSON under `hands3d.<key>`.
    """
    path = Path(path)
    table_df = conform(df, kind)
    check_schema(table_df, kind, path)
    table = pa.Table.from_pandas(table_df, preserve_index=False)
    meta = dict(table.schema.metadata or {})
    meta[b"hands3d.schema"] = json.dumps(kind).encode()
    meta[b"hands3d.schema_version"] = json.dumps(SCHEMA_VERSION).encode()
    meta[b"hands3d.units"] = json.dumps(UNITS.get(kind, {})).encode()
    for key, value in (metadata or {}).items():
        meta[f"hands3d.{key}".encode()] = json.dumps(value, default=_json_default).encode()
    table = table.replace_schema_metadata(meta)
    with atomic_output(path) as tmp:
        pq.write_table(table, tmp)


def read_table(path: str | Path, kind: str) -> pd.DataFrame:
    """Read a documented table and check its schema; errors name the file."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    try:
        df = pd.read_parquet(path)
    except Exception as exc:  # pyarrow raises several types for a corrupt file
        raise SchemaError(f"{path}: not a readable Parquet file ({exc})") from exc
    df = conform(df, kind)
    check_schema(df, kind, path)
    return df


def read_metadata(path: str | Path) -> dict[str, Any]:
    """The `hands3d.*` key-value metadata of a Parquet file, JSON-decoded where possible."""
    raw = pq.read_schema(path).metadata or {}
    out: dict[str, Any] = {}
    for key, value in raw.items():
        k = key.decode()
        if not k.startswith("hands3d."):
            continue
        try:
            out[k[len("hands3d."):]] = json.loads(value)
        except json.JSONDecodeError:
            out[k[len("hands3d."):]] = value.decode()
    return out


def write_json(obj: Any, path: str | Path) -> None:
    """Write JSON atomically (sorted keys, NaN written as null)."""
    text = json.dumps(_nan_to_none(obj), indent=2, sort_keys=True, default=_json_default)
    with atomic_output(path) as tmp:
        tmp.write_text(text + "\n")


def _nan_to_none(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _nan_to_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_nan_to_none(v) for v in obj]
    if isinstance(obj, (float, np.floating)) and not np.isfinite(obj):
        return None
    return obj


def _json_default(value: Any) -> Any:
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")
