"""NaN-aware statistics used across the stages (a missing observation is NaN)."""

from __future__ import annotations

import numpy as np

__all__ = ["nanmedian_last"]


def nanmedian_last(x: np.ndarray) -> np.ndarray:
    """Median over the last axis ignoring NaN (NaN where all are NaN); a fast np.nanmedian(x, axis=-1)."""
    x = np.sort(x, axis=-1)  # NaN sorts last
    n = np.sum(~np.isnan(x), axis=-1)
    lo = np.take_along_axis(x, np.maximum((n - 1) // 2, 0)[..., None], axis=-1)[..., 0]
    hi = np.take_along_axis(x, np.maximum(n // 2, 0)[..., None], axis=-1)[..., 0]
    return np.where(n > 0, 0.5 * (lo + hi), np.nan)
