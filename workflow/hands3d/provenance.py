"""Fingerprints of the library code behind each stage.

Snakemake reruns a job when its `params` change but does not look into the modules a script
imports. Each rule therefore carries, as a param, a hash of the source files of the modules it
runs: editing the library reruns exactly the stages that use the edited code.
"""

from __future__ import annotations

import hashlib
import importlib.util
from pathlib import Path
from typing import Iterable


def source_hash(modules: Iterable[str]) -> str:
    """SHA-256 (first 16 hex digits) over the source of the named modules, e.g. "hands3d.triangulation"."""
    digest = hashlib.sha256()
    for name in sorted(set(modules)):
        spec = importlib.util.find_spec(name)
        if spec is None or spec.origin is None:
            raise ModuleNotFoundError(f"cannot fingerprint {name}: module not found")
        digest.update(name.encode())
        digest.update(Path(spec.origin).read_bytes())
    return digest.hexdigest()[:16]
