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
    """SHA-256 (first 16 hex digits) over the source of the named modules or packages.

    A package (e.g. "hands3d.synthetic") counts with every .py file below it.
    """
    digest = hashlib.sha256()
    for name in sorted(set(modules)):
        spec = importlib.util.find_spec(name)
        if spec is None or (spec.origin is None and not spec.submodule_search_locations):
            raise ModuleNotFoundError(f"cannot fingerprint {name}: module not found")
        if spec.submodule_search_locations:
            files = sorted(p for root in spec.submodule_search_locations for p in Path(root).rglob("*.py"))
        else:
            files = [Path(spec.origin)]
        for path in files:
            digest.update(f"{name}:{path.name}".encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()[:16]
