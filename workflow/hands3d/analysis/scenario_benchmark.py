"""Scenario benchmark: render N random sessions, run the workflow on them, print the distribution of every metric.

    python -m hands3d.analysis.scenario_benchmark --seeds 1000-1029 --frames 150 --workdir DIR [--cores 2]
                                                  [--config-file extra.yaml ...] [--after-frames 25]

1. Renders each seed's random scenario (hands3d.synthetic.scenario) into DIR/renders/seed{seed}/ (videos,
   calibrations, ground truth, scenario.json). A session already rendered with the same seed, frames, renderer
   version and scenario is kept.
2. Writes DIR/sessions.tsv and runs the workflow on it: snakemake --directory DIR with this repository's
   Snakefile, asking for results/{session}/evaluation.json and results/summary.tsv only (no overlays, exports or
   plots), with --keep-going (a failed session is reported, the others scored).
3. Per session: evaluation.json's metrics; recall_vs_oracle, the recall over the recall of perfect association
   (hands3d.evaluation.oracle) through the same reconstruction and settings on the same detections (computed here,
   not by the workflow); and per event of its scenario, the metrics restricted to the event's hands from its
   start to `after_frames` frames after its stop (hands3d.evaluation.windows).
4. Prints and writes, into DIR: benchmark_sessions.tsv (one row per session), benchmark_events.tsv (one row per
   event), benchmark_table.{tsv,md} (rows = metrics, columns = worst, p10, median and the worst session; then per
   event kind). p10 is the 10th percentile on the bad side: of a metric where higher is better, the value 10 % of
   the sessions fall below; of one where lower is better, the value 10 % exceed (numpy's linear percentile).

Seeds >= 1000 are reporting seeds: never tune on them; development seeds are < 1000.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import re
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import pandas as pd

log = logging.getLogger(__name__)

REPO = Path(__file__).resolve().parents[3]
#: seeds from here on are for reporting only
REPORTING_SEEDS_FROM = 1000
CAMERAS = ("FC1", "FC2")
FPS = 25.0
#: frames after an event's stop still counted as the event's (recovery)
AFTER_FRAMES = 25
#: (metric, key in the per-session table, higher is better)
METRICS: tuple[tuple[str, str, bool], ...] = (
    ("recall", "recall", True),
    ("recall_vs_oracle", "recall_vs_oracle", True),
    ("recall_any_view", "recall_any_view", True),
    ("recall_detected", "recall_detected", True),
    ("ghost_rate", "ghost_rate", False),
    ("id_switches", "id_switches", False),
    ("ids_per_hand", "ids_per_gt_hand", False),
    ("person_accuracy", "person_accuracy", True),
    ("side_accuracy", "side_accuracy", True),
    ("track_person_accuracy", "track_person_accuracy", True),
    ("track_side_accuracy", "track_side_accuracy", True),
    ("one_view_person_accuracy", "one_view_person_accuracy", True),
    ("one_view_side_accuracy", "one_view_side_accuracy", True),
    ("split_pair_fraction", "split_pair_fraction", False),
    ("confusions", "confusions", False),
    ("frames_to_recover_max", "frames_to_recover_max", False),
    ("pair_frames_to_recover_max", "pair_frames_to_recover_max", False),
    ("mpjpe_stereo_mm", "mpjpe_stereo_mm", False),
    ("mpjpe_mono_mm", "mpjpe_mono_mm", False),
)
#: the demo scene's events (hands3d.synthetic.scene.EVENTS) and the hands each one moves
DEMO_EVENT_HANDS: dict[str, tuple[tuple[int, str], ...]] = {
    "reach": ((0, "Right"), (1, "Left")),
    "leave": ((1, "Right"),),
    "meet": ((0, "Left"), (1, "Left")),
    "cross": ((0, "Left"), (0, "Right")),
}
EVENT_COLUMNS = ["kind", "start", "stop", "hands"]
#: scenario events that also involve the partner's hand facing the acting one
PARTNER_EVENTS = ("handover", "touch")


def parse_seeds(text: str) -> list[int]:
    """'1000-1029', '1,2,3' or '1-3,7' -> the seeds, in order, each once."""
    seeds: list[int] = []
    for part in text.split(","):
        match = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if not match:
            raise ValueError(f"--seeds: cannot read {part!r} (expected e.g. 1000-1029 or 1,2,3)")
        first = int(match.group(1))
        last = int(match.group(2)) if match.group(2) else first
        if last < first:
            raise ValueError(f"--seeds: {part!r} runs backwards")
        seeds += [s for s in range(first, last + 1) if s not in seeds]
    return seeds


def session_name(seed: int) -> str:
    return f"seed{seed}"


# ------------------------------------------------------------------------------------------------ rendering


def render_session(render_dir: str | Path, seed: int, n_frames: int, cameras: Sequence[str] = CAMERAS,
                   fps: float = FPS) -> float:
    """Render the seed's random scenario into `render_dir` unless it is there already (same seed, frames, renderer
    version and scenario; anything else is refused); returns the seconds it took (0 when kept). A render of an
    earlier version that draws the same images (``SAME_INSIDE_THE_ROOM``: when every camera stands inside the room)
    is kept too."""
    from hands3d.io.tables import read_metadata
    from hands3d.synthetic.scenario import sample_scenario
    from hands3d.synthetic.scene import inside_room
    from hands3d.synthetic.session import GENERATOR_VERSION, SAME_INSIDE_THE_ROOM, synthesize_session

    render_dir = Path(render_dir)
    truth = render_dir / "ground_truth.parquet"
    scenario = sample_scenario(seed, n_frames)
    if truth.exists():
        meta = read_metadata(truth)
        if (int(meta.get("seed", -1)), int(meta.get("n_frames", -1))) != (seed, n_frames):
            raise ValueError(f"{truth}: rendered with seed {meta.get('seed')} and {meta.get('n_frames')} frames, "
                             f"not seed {seed} and {n_frames} frames; delete {render_dir} or use another --workdir")
        generator = f"hands3d.synthetic v{GENERATOR_VERSION}"
        same = {f"hands3d.synthetic v{v}" for v in SAME_INSIDE_THE_ROOM}
        inside = all(inside_room(place.position_mm()) for place in scenario.cameras[:len(cameras)])
        if meta.get("generator") != generator and not (meta.get("generator") in same and inside):
            raise ValueError(f"{truth}: rendered by {meta.get('generator') or 'an unversioned generator'}, not "
                             f"{generator} (it draws other images); delete {render_dir} or use another --workdir")
        if "scenario" not in meta:
            raise ValueError(f"{truth}: rendered without a scenario (the demo scene); delete {render_dir} or use "
                             "another --workdir")
        if json.loads(meta["scenario"]) != json.loads(json.dumps(scenario.to_json())):
            raise ValueError(f"{truth}: its scenario is not the one the generator draws today for seed {seed} (another "
                             f"version of hands3d.synthetic.scenario); delete {render_dir} or use another --workdir")
        return 0.0
    start = time.perf_counter()
    synthesize_session(render_dir, n_frames=n_frames, seed=seed, cameras=cameras, fps=fps, scenario=scenario)
    return time.perf_counter() - start


def _render_job(args: tuple[str, int, int]) -> float:
    return render_session(*args)


def render_sessions(workdir: Path, seeds: Sequence[int], n_frames: int, cores: int = 1) -> dict[str, float]:
    """Render every seed (in `cores` processes); session name -> seconds spent rendering it."""
    jobs = [(str(workdir / "renders" / session_name(s)), s, n_frames) for s in seeds]
    if cores <= 1 or len(jobs) <= 1:
        seconds = [_render_job(job) for job in jobs]
    else:
        with ProcessPoolExecutor(max_workers=cores) as pool:
            seconds = list(pool.map(_render_job, jobs))
    return {session_name(s): t for s, t in zip(seeds, seconds)}


def write_sheet(workdir: Path, seeds: Sequence[int], cameras: Sequence[str] = CAMERAS) -> Path:
    """DIR/sessions.tsv of the rendered sessions (paths relative to DIR)."""
    rows = ["session\tcamera\tvideo\tcalibration\tground_truth"]
    for seed in seeds:
        s = session_name(seed)
        rows += [f"{s}\t{c}\trenders/{s}/{c}.mp4\trenders/{s}/{c}.yaml\trenders/{s}/ground_truth.parquet"
                 for c in cameras]
    path = workdir / "sessions.tsv"
    path.write_text("\n".join(rows) + "\n")
    return path


def snakemake_command(workdir: Path, sessions: Sequence[str], cores: int, config_files: Sequence[str | Path] = ()
                      ) -> list[str]:
    targets = [f"results/{s}/evaluation.json" for s in sessions] + ["results/summary.tsv"]
    command = [sys.executable, "-m", "snakemake", *targets, "--snakefile", str(REPO / "Snakefile"),
               "--directory", str(workdir), "--cores", str(cores), "--keep-going", "--rerun-incomplete"]
    if config_files:
        command += ["--configfile", *(str(Path(p).resolve()) for p in config_files)]
    return command + ["--config", f"sessions={workdir / 'sessions.tsv'}"]


def run_workflow(workdir: Path, sessions: Sequence[str], cores: int, config_files: Sequence[str | Path] = ()) -> float:
    """Run the workflow on the sessions (this repository's library first on the path); returns its wall seconds.
    Its output goes to DIR/snakemake.log."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO / "workflow")] + [p for p in [env.get("PYTHONPATH")] if p])
    command = snakemake_command(workdir, sessions, cores, config_files)
    start = time.perf_counter()
    with open(workdir / "snakemake.log", "w") as out:
        code = subprocess.run(command, cwd=workdir, env=env, stdout=out, stderr=subprocess.STDOUT).returncode
    if code != 0:
        log.warning("snakemake exited with %d (see %s); scoring the sessions that finished", code,
                    workdir / "snakemake.log")
    return time.perf_counter() - start


def job_seconds(workdir: Path, session: str) -> float:
    """Wall seconds of the session's workflow jobs, summed over Snakemake's benchmark files (NaN if none)."""
    files = list((workdir / "benchmarks").glob(f"*/{session}.tsv")) + list(
        (workdir / "benchmarks").glob(f"*/{session}/*.tsv"))
    if not files:
        return float("nan")
    return float(sum(pd.read_csv(f, sep="\t")["s"].iloc[-1] for f in files))


# ------------------------------------------------------------------------------------------------ events


def session_events(render_dir: str | Path, n_frames: int) -> pd.DataFrame:
    """The session's events: kind, start, stop (frames, inclusive), hands (tuple of (person, side)).

    From scenario.json where the session has one (its `events`: kind, start, stop (exclusive there), person, side;
    the hands: the acting hand, with its partner (hands3d.synthetic.scene.partner_of) for a handover or touch; a
    side of null, as in "lean": both hands of the person); else the demo scene's events at their fixed fractions
    of the session (hands3d.synthetic.scene.EVENTS, before the render's +-1 % jitter) and the hands they move.
    """
    from hands3d.synthetic.scene import EVENTS, HAND_KEYS

    path = Path(render_dir) / "scenario.json"
    rows = []
    if path.exists():
        data = json.loads(path.read_text())
        events = data.get("events") if isinstance(data, Mapping) else None
        if not isinstance(events, list):
            raise ValueError(f"{path}: expected an object with a list 'events'")
        for i, event in enumerate(events):
            missing = {"kind", "start", "stop", "person"} - set(event)
            if missing:
                raise ValueError(f"{path}: event {i} lacks {sorted(missing)}")
            person, side = int(event["person"]), event.get("side")
            acting = {(person, str(side))} if side is not None else {(person, "Left"), (person, "Right")}
            if event["kind"] in PARTNER_EVENTS and side is not None:
                acting.add((1 - person, "Left" if side == "Right" else "Right"))  # scene.partner_of
            hands = tuple(key for key in HAND_KEYS if key in acting)
            rows.append((str(event["kind"]), int(event["start"]), int(event["stop"]) - 1, hands))
    else:
        for kind, (a, b) in EVENTS.items():
            rows.append((kind, int(round(a * n_frames)), min(int(round(b * n_frames)), n_frames - 1),
                         DEMO_EVENT_HANDS[kind]))
    return pd.DataFrame(rows, columns=EVENT_COLUMNS)


# ------------------------------------------------------------------------------------------------ scoring


@dataclass
class SessionData:
    """A finished session of the benchmark: what its stages after extraction saw, and what they wrote."""

    cameras: list
    landmarks: dict[str, pd.DataFrame]
    tracks: pd.DataFrame
    hands3d: pd.DataFrame
    ground_truth: pd.DataFrame
    evaluation: dict[str, Any]
    refined_calibration: list[str]  # the refined cameras' file where the run refined them, else empty


def load_session_data(workdir: Path, session: str, cameras: Sequence[str] = CAMERAS) -> SessionData:
    from hands3d.io.rig import recorded_cameras
    from hands3d.io.tables import read_table

    results = workdir / "results" / session
    renders = workdir / "renders" / session
    return SessionData(
        cameras=recorded_cameras([(c, renders / f"{c}.yaml") for c in cameras], results / "inputs.json"),
        landmarks={c: read_table(results / "landmarks" / f"{c}.parquet", "landmarks") for c in cameras},
        tracks=read_table(results / "tracks.parquet", "tracks"),
        hands3d=read_table(results / "hands3d.parquet", "hands3d"),
        ground_truth=read_table(renders / "ground_truth.parquet", "ground_truth"),
        evaluation=json.loads((results / "evaluation.json").read_text()),
        refined_calibration=[str(p) for p in [results / "calibration_refined.yaml"] if p.exists()],
    )


def score_benchmark_session(data: SessionData, events: pd.DataFrame, config: Mapping[str, Any],
                            after_frames: int = AFTER_FRAMES) -> tuple[dict[str, Any], pd.DataFrame]:
    """The session's row (evaluation.json's ground-truth metrics, recall_vs_oracle) and its events' rows.

    The oracle's reconstruction: perfect association of the same detections through the workflow's
    reconstruction with the run's settings (`config`, merged as the run merged it), scored the same way.
    """
    from hands3d.evaluation.oracle import associate_oracle
    from hands3d.evaluation.windows import score_session, window_metrics
    from hands3d.io.refined_calibration import cameras_in_use
    from hands3d.reconstruction.params import SECTIONS, ReconstructionParams
    from hands3d.reconstruction.pipeline import reconstruct_session

    threshold = float(config["evaluation"]["match_threshold"])
    row = evaluation_row(data.evaluation)
    oracle = associate_oracle(data.landmarks, data.cameras, data.ground_truth)
    params = ReconstructionParams.from_sections({s: config.get(s) for s in SECTIONS})
    cameras = cameras_in_use(data.cameras, data.refined_calibration if config["calibration"]["refine"] != "none"
                             else [])  # the cameras the run's triangulation used
    perfect = reconstruct_session(data.landmarks, oracle, cameras, params).hands3d
    ours = score_session(data.hands3d, data.ground_truth, data.cameras, threshold, oracle, data.tracks)
    best = score_session(perfect, data.ground_truth, data.cameras, threshold)
    last = int(data.ground_truth["frame"].max())
    every_hand = set(zip(ours.truth["person"], ours.truth["side"]))
    oracle_recall = window_metrics(best, every_hand, 0, last)["recall"]
    row["recall_oracle"] = oracle_recall
    row["recall_vs_oracle"] = _ratio(row.get("recall"), oracle_recall)
    event_rows = []
    for i, event in enumerate(events.itertuples(index=False)):
        window = (int(event.start), int(event.stop) + after_frames)
        metrics = window_metrics(ours, event.hands, *window)
        metrics["recall_oracle"] = window_metrics(best, event.hands, *window)["recall"]
        metrics["recall_vs_oracle"] = _ratio(metrics["recall"], metrics["recall_oracle"])
        event_rows.append({"event": i, "kind": event.kind, "start": int(event.start), "stop": int(event.stop),
                           "hands": " ".join(f"{p}{s[0]}" for p, s in event.hands), **metrics})
    return row, pd.DataFrame(event_rows)


def evaluation_row(evaluation: Mapping[str, Any]) -> dict[str, Any]:
    """The METRICS found among the ground-truth metrics of one evaluation.json (its parsed content)."""
    truth = evaluation.get("ground_truth") or {}
    return {key: truth[key] for _, key, _ in METRICS if key in truth}


def evaluation_table(paths: Mapping[str, str | Path]) -> pd.DataFrame:
    """One row per session (session -> its evaluation.json): session, then :func:`evaluation_row`'s metrics."""
    rows = []
    for session, path in paths.items():
        try:
            evaluation = json.loads(Path(path).read_text())
        except (OSError, json.JSONDecodeError) as error:
            raise ValueError(f"{path}: cannot read the evaluation of session {session}: {error}") from error
        rows.append({"session": session, **evaluation_row(evaluation)})
    return pd.DataFrame(rows)


def _ratio(a: Any, b: Any) -> float:
    a, b = float("nan") if a is None else float(a), float("nan") if b is None else float(b)
    return a / b if np.isfinite(a) and np.isfinite(b) and b > 0 else float("nan")


# ------------------------------------------------------------------------------------------------ the table


def distribution(rows: pd.DataFrame, metrics: Sequence[tuple[str, str, bool]] = METRICS,
                 name_column: str = "session") -> pd.DataFrame:
    """Per metric: n (rows with a value), worst, p10 (the bad-side 10th percentile, module docstring), median and
    the row name of the worst value (the first on a tie). rows: one row per session (or event), metric columns
    by their key (a missing column: no value), names in `name_column`. NaN values are left out."""
    out = []
    for metric, key, higher_better in metrics:
        values = pd.to_numeric(rows[key], errors="coerce") if key in rows else pd.Series(dtype=float)
        ok = values.notna().to_numpy()
        v = values.to_numpy(dtype=float)[ok]
        if not v.size:
            out.append({"metric": metric, "n": 0, "worst": np.nan, "p10": np.nan, "median": np.nan,
                        "worst_session": ""})
            continue
        worst_at = int(np.argmin(v) if higher_better else np.argmax(v))
        out.append({"metric": metric, "n": int(v.size), "worst": float(v[worst_at]),
                    "p10": float(np.percentile(v, 10 if higher_better else 90)), "median": float(np.median(v)),
                    "worst_session": str(rows[name_column].to_numpy()[ok][worst_at])})
    return pd.DataFrame(out)


def event_distribution(events: pd.DataFrame, metrics: Sequence[tuple[str, str, bool]] = METRICS) -> pd.DataFrame:
    """:func:`distribution` per event kind over the events' rows (session and event in the worst's name)."""
    if events.empty:
        return pd.DataFrame(columns=["kind", "metric", "n", "worst", "p10", "median", "worst_session"])
    named = events.assign(name=events["session"] + ":" + events["start"].astype(str) + "-"
                          + events["stop"].astype(str))
    parts = [distribution(group, metrics, "name").assign(kind=kind) for kind, group in named.groupby("kind", sort=True)]
    table = pd.concat(parts, ignore_index=True)
    return table[["kind", "metric", "n", "worst", "p10", "median", "worst_session"]]


def markdown(table: pd.DataFrame, digits: int = 3) -> str:
    """A pipe table of `table` (floats to `digits` decimals, NaN as -)."""
    def cell(value: Any) -> str:
        if isinstance(value, (float, np.floating)):
            return "-" if not np.isfinite(value) else (f"{value:.0f}" if float(value).is_integer()
                                                       else f"{value:.{digits}f}")
        return str(value)

    lines = ["| " + " | ".join(map(str, table.columns)) + " |", "|" + "---|" * len(table.columns)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in table.itertuples(index=False)]
    return "\n".join(lines) + "\n"


#: instruction sets whose presence changes the numerics of MediaPipe's (XNNPACK's) kernels
SIMD_FLAGS = ("avx2", "fma", "avx512f")


def cpu_description(cpuinfo: str) -> str:
    """'AMD EPYC (family 26, model 2, stepping 1; avx2 fma)' from the text of /proc/cpuinfo (its first CPU): the
    model name alone does not tell two CPUs apart (a virtual machine may report just 'AMD EPYC'). '' when the text
    names no model."""
    fields: dict[str, str] = {}
    for line in cpuinfo.splitlines():
        if not line.strip():
            break  # the first CPU's block only
        key, _, value = line.partition(":")
        fields.setdefault(key.strip().lower(), value.strip())
    model = fields.get("model name", "")
    if not model:
        return ""
    ids = ", ".join(f"{label} {fields[k]}" for k, label in (("cpu family", "family"), ("model", "model"),
                                                          ("stepping", "stepping")) if fields.get(k))
    flags = set(fields.get("flags", "").split())
    simd = " ".join(f for f in SIMD_FLAGS if f in flags) or "none of " + "/".join(SIMD_FLAGS)
    return f"{model} ({ids + '; ' if ids else ''}{simd})"


def machine_description() -> str:
    """'AMD EPYC (family 26, model 2, stepping 1; avx2 fma), 2 CPUs, mediapipe 0.10.21': the CPU
    (:func:`cpu_description` of /proc/cpuinfo, else the platform's name), the CPUs this process may use and
    MediaPipe's version. The same seeds and code give other landmarks, and other metrics, on another CPU (README,
    "Scenario benchmark"), so a table says where it was measured."""
    import platform
    from importlib.metadata import PackageNotFoundError, version

    try:
        model = cpu_description(Path("/proc/cpuinfo").read_text())
    except OSError:
        model = ""
    model = model or platform.processor() or platform.machine() or "unknown CPU"
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    try:
        mediapipe = f"mediapipe {version('mediapipe')}"
    except PackageNotFoundError:
        mediapipe = "mediapipe not installed"
    return f"{model}, {cpus} CPUs, {mediapipe}"


def write_outputs(workdir: Path, sessions: pd.DataFrame, events: pd.DataFrame, after_frames: int = AFTER_FRAMES,
                  machine: str | None = None) -> tuple[pd.DataFrame, pd.DataFrame]:
    """benchmark_sessions.tsv, benchmark_events.tsv, benchmark_table.tsv and .md into `workdir`; returns the two
    distribution tables (all sessions, per event kind). The .md's first line names the machine (`machine`,
    default :func:`machine_description`)."""
    overall = distribution(sessions)
    per_event = event_distribution(events)
    sessions.to_csv(workdir / "benchmark_sessions.tsv", sep="\t", index=False, float_format="%.4g", na_rep="")
    events.to_csv(workdir / "benchmark_events.tsv", sep="\t", index=False, float_format="%.4g", na_rep="")
    pd.concat([overall.assign(kind="all sessions"), per_event], ignore_index=True)[
        ["kind", "metric", "n", "worst", "p10", "median", "worst_session"]].to_csv(
        workdir / "benchmark_table.tsv", sep="\t", index=False, float_format="%.4g", na_rep="")
    text = f"Machine: {machine or machine_description()}\n\nAll sessions ({len(sessions)}):\n\n" + markdown(overall)
    for kind, group in per_event.groupby("kind", sort=True):
        text += f"\nEvent {kind} (its hands, from its start to {after_frames} frames after its stop):\n\n"
        text += markdown(group.drop(columns="kind"))
    (workdir / "benchmark_table.md").write_text(text)
    return overall, per_event


# ------------------------------------------------------------------------------------------------ command


def run_benchmark(workdir: str | Path, seeds: Sequence[int], n_frames: int, cores: int = 2,
                  config_files: Sequence[str | Path] = (), after_frames: int = AFTER_FRAMES
                  ) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """Render, run, score (module docstring); returns (sessions, events, overall table, per-event table)."""
    from hands3d.analysis.comparison import load_config

    workdir = Path(workdir).resolve()
    workdir.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    render_seconds = render_sessions(workdir, seeds, n_frames, cores)
    rendered = time.perf_counter() - start
    write_sheet(workdir, seeds)
    names = [session_name(s) for s in seeds]
    workflow_seconds = run_workflow(workdir, names, cores, config_files)
    config = load_config(REPO / "config" / "config.yaml", *config_files)
    session_rows, event_tables = [], []
    for seed, session in zip(seeds, names):
        row: dict[str, Any] = {"session": session, "seed": seed,
                               "scenario": (workdir / "renders" / session / "scenario.json").exists(),
                               "render_s": render_seconds[session], "workflow_jobs_s": job_seconds(workdir, session)}
        if not (workdir / "results" / session / "evaluation.json").exists():
            log.warning("%s: no evaluation.json (the workflow failed on it; see %s)", session,
                        workdir / "snakemake.log")
            session_rows.append({**row, "failed": True})
            continue
        data = load_session_data(workdir, session)
        metrics, events = score_benchmark_session(data, session_events(workdir / "renders" / session, n_frames),
                                                  config, after_frames)
        session_rows.append({**row, "failed": False, **metrics})
        event_tables.append(events.assign(session=session))
    sessions = pd.DataFrame(session_rows)
    events = pd.concat(event_tables, ignore_index=True) if event_tables else pd.DataFrame(columns=["session", "kind"])
    if not events.empty:
        events = events[["session"] + [c for c in events.columns if c != "session"]]
    overall, per_event = write_outputs(workdir, sessions, events, after_frames)
    log.info("rendering %.0f s, workflow %.0f s wall for %d sessions", rendered, workflow_seconds, len(seeds))
    return sessions, events, overall, per_event


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", required=True, help="e.g. 1000-1029 (reporting) or 1,2,3 (development, < 1000)")
    parser.add_argument("--frames", type=int, default=150, help="frames per session")
    parser.add_argument("--workdir", required=True, help="folder of the renders, the run and the tables")
    parser.add_argument("--cores", type=int, default=2)
    parser.add_argument("--config-file", nargs="+", default=[], help="config files merged over config/config.yaml")
    parser.add_argument("--after-frames", type=int, default=AFTER_FRAMES,
                        help="frames after an event's stop still counted as the event's")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    seeds = parse_seeds(args.seeds)
    if args.frames < 2:
        parser.error("--frames must be >= 2")
    kind = "reporting" if min(seeds) >= REPORTING_SEEDS_FROM else (
        "development" if max(seeds) < REPORTING_SEEDS_FROM else "MIXED development and reporting")
    log.info("%d %s seeds: %s", len(seeds), kind, args.seeds)
    sessions, _, overall, per_event = run_benchmark(args.workdir, seeds, args.frames, args.cores, args.config_file,
                                                    args.after_frames)
    failed = int(sessions.get("failed", pd.Series(dtype=bool)).fillna(False).sum())
    print(f"{kind} seeds {args.seeds}, {args.frames} frames, {len(sessions) - failed} sessions scored"
          + (f", {failed} FAILED" if failed else ""))
    print()
    print((Path(args.workdir) / "benchmark_table.md").read_text())


if __name__ == "__main__":
    main()
