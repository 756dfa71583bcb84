"""The command line shared by the studies of a finished run (--workdir, --configfile, --session)."""

from __future__ import annotations

import argparse


def run_parser(description: str | None, ground_truth: bool = False) -> argparse.ArgumentParser:
    """A parser with the finished run's --workdir, its --configfile (relative to it) and the --session."""
    parser = argparse.ArgumentParser(description=description, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--workdir", required=True, help="working directory of a finished run"
                        + (" with ground truth" if ground_truth else ""))
    parser.add_argument("--configfile", default="config.yaml", help="its config, relative to --workdir")
    parser.add_argument("--session", required=True)
    return parser
