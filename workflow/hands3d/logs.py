"""Logging set-up for the workflow's scripts: everything, C++ libraries included, goes to the rule's log."""

from __future__ import annotations

import logging
import os
import sys
from pathlib import Path


def log_to_file(path: str | Path) -> None:
    """Send Python logging, sys.stderr and the process' file descriptor 2 (MediaPipe's glog) to `path`."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    stream = open(path, "a", buffering=1)
    os.dup2(stream.fileno(), 2)
    sys.stderr = stream
    logging.basicConfig(level=logging.INFO, stream=stream, force=True,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
