"""Config sections to frozen settings dataclasses, with one error message for unknown keys."""

from __future__ import annotations

from dataclasses import fields
from typing import Any, Mapping, TypeVar

T = TypeVar("T")


def from_section(cls: type[T], section: str, values: Mapping[str, Any] | None) -> T:
    """Build a frozen settings dataclass from a config section; unknown keys are an error naming them."""
    values = dict(values or {})
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ValueError(f"{section}: unknown setting(s) {unknown}; known: {sorted(known)}")
    return cls(**values)
