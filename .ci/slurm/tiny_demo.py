"""The tiny demo of the Slurm CI check: make its working directory, compare two runs' results.

    python .ci/slurm/tiny_demo.py make WORKDIR
    python .ci/slurm/tiny_demo.py compare WORKDIR_A WORKDIR_B

`make` writes sessions.tsv and config.yaml exactly like tests/test_workflow.py does (one rendered
session "tiny", cameras FC1 and FC2, 16 frames, seed 5). `compare` checks that both runs produced
the same Parquet files under results/ with equal values (pandas, exact; file metadata such as
timestamps is not compared) and an equal results/summary.tsv; it exits 1 naming every difference.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd
import yaml

REPO = Path(__file__).resolve().parents[2]
SESSION = "tiny"
CAMERAS = ["FC1", "FC2"]
N_FRAMES = 16
SEED = 5


def make_workdir(workdir: Path) -> None:
    workdir.mkdir(parents=True, exist_ok=True)
    rows = ["session\tcamera\tvideo\tcalibration\tground_truth"]
    rows += [f"{SESSION}\t{c}\tresources/demo/{SESSION}/{c}.mp4\tresources/demo/{SESSION}/{c}.yaml\t"
             f"resources/demo/{SESSION}/ground_truth.parquet" for c in CAMERAS]
    (workdir / "sessions.tsv").write_text("\n".join(rows) + "\n")
    config = yaml.safe_load((REPO / "config" / "config.yaml").read_text())
    config["sessions"] = str(workdir / "sessions.tsv")
    config["demo"]["sessions"] = {SESSION: {"seed": SEED, "n_frames": N_FRAMES}}
    (workdir / "config.yaml").write_text(yaml.safe_dump(config))


def result_tables(workdir: Path) -> dict[str, pd.DataFrame]:
    """Every Parquet under results/ and results/summary.tsv, by path relative to `workdir`."""
    results = workdir / "results"
    tables = {str(p.relative_to(workdir)): pd.read_parquet(p) for p in sorted(results.rglob("*.parquet"))}
    summary = results / "summary.tsv"
    if summary.exists():
        tables[str(summary.relative_to(workdir))] = pd.read_csv(summary, sep="\t")
    return tables


def compare(a: Path, b: Path) -> list[str]:
    """Differences between the results of two runs; empty when they agree."""
    tables_a, tables_b = result_tables(a), result_tables(b)
    problems = [f"{name}: only in {a}" for name in sorted(set(tables_a) - set(tables_b))]
    problems += [f"{name}: only in {b}" for name in sorted(set(tables_b) - set(tables_a))]
    if "results/summary.tsv" not in tables_a:
        problems.append(f"results/summary.tsv missing in {a}")
    if not any(name.endswith(".parquet") for name in tables_a):
        problems.append(f"no Parquet file under {a / 'results'}")
    for name in sorted(set(tables_a) & set(tables_b)):
        try:
            pd.testing.assert_frame_equal(tables_a[name], tables_b[name], check_exact=True, obj=name)
        except AssertionError as error:
            problems.append(f"{name} differs: {error}")
    return problems


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    commands.add_parser("make").add_argument("workdir", type=Path)
    compare_parser = commands.add_parser("compare")
    compare_parser.add_argument("a", type=Path)
    compare_parser.add_argument("b", type=Path)
    args = parser.parse_args(argv)
    if args.command == "make":
        make_workdir(args.workdir)
        return 0
    problems = compare(args.a, args.b)
    for problem in problems:
        print(f"MISMATCH {problem}", file=sys.stderr)
    if problems:
        return 1
    names = ", ".join(result_tables(args.a))
    print(f"Slurm and local runs agree: {len(result_tables(args.a))} tables equal ({names})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
