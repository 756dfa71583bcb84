"""Benchmark: peak memory and wall time of association and reconstruction against the session's size.

    python -m hands3d.analysis.benchmark_memory [--frames 1500 15000 45000] [--cameras 2] [--hands 4]
                                                [--extra 15000:2:2 15000:3:4] [--stages ...] [--seed 0]
                                                [--workdir DIR] [--output table.tsv]

For every size (frames x cameras x hands) it writes a synthetic session to a scratch folder, as the workflow
has it before association: one landmarks table per camera, the cameras' calibrations and the ground truth.
The hands move as in the rendered demo (hands3d.synthetic.scene: two persons at a table, seen by its
cameras; their exact joints are the ground truth), projected through the lenses with 2 px of noise; a
hand leaves a view when fewer than 80 % of its landmarks are in the image, and 10 % of the remaining
detections are dropped at random (one-view frames, gaps). Each stage then runs in a fresh Python process
of its own exactly as its rule's script does (read the inputs, run the stage with the shipped config,
write the outputs), so the peak resident memory measured (the child's own VmHWM, see
:func:`peak_rss_kb`) is that stage's alone, interpreter and imports included, as a job's would be.

Stages: associate_hands, triangulate_hands and evaluate_session (against the ground truth), in that order.
Prints one table row per size and stage: frames, cameras, hands, landmark rows read, stage, wall s,
peak MB; then per stage the least-squares line peak_mb = base + per_unit x (frames x cameras x hands)
through the measurements. The workflow's memory requests (config section `memory`) come from that line.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # a job of the workflow runs on one core

import argparse  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import yaml  # noqa: E402

REPO = Path(__file__).resolve().parents[3]
STAGES = ("associate_hands", "triangulate_hands", "evaluate_session")
N_LANDMARKS = 21
NOISE_PX = 2.0
DROP_RATE = 0.1
MIN_INSIDE = 0.8


@dataclass(frozen=True)
class Size:
    """One session size: frames, cameras, hands."""

    frames: int
    cameras: int
    hands: int

    @property
    def units(self) -> int:
        """frames x cameras x hands: the model's variable."""
        return self.frames * self.cameras * self.hands

    @classmethod
    def parse(cls, text: str) -> "Size":
        """'frames:cameras:hands', e.g. '15000:3:4'."""
        frames, cameras, hands = (int(v) for v in text.split(":"))
        return cls(frames, cameras, hands)


def synthetic_landmarks(size: Size, seed: int = 0) -> tuple[list, dict[str, pd.DataFrame], pd.DataFrame]:
    """The cameras, landmarks and ground truth of a synthetic session of `size` (module docstring).

    Returns (cameras, camera name -> landmarks table, ground-truth table of the session's hands).
    """
    from hands3d.geometry.projection import project
    from hands3d.io.tables import conform
    from hands3d.synthetic.scene import HAND_KEYS, make_motion, make_rig
    from hands3d.synthetic.session import ground_truth_table, scene_joints

    if not 1 <= size.hands <= len(HAND_KEYS):
        raise ValueError(f"the synthetic scene has 1 to {len(HAND_KEYS)} hands, got {size.hands}")
    rng = np.random.default_rng(seed)
    rig = make_rig(tuple(f"FC{k + 1}" for k in range(size.cameras)))
    motion = make_motion(rng, size.frames, 25.0)
    joints = scene_joints(motion)
    keys = list(HAND_KEYS)[: size.hands]
    world = np.stack([rig.scene_to_world(joints[key]) for key in keys], axis=1)  # (F, H, 21, 3)
    sides = np.array([side for _, side in keys], dtype=object)  # (H,)
    tables = {}
    for camera in rig.cameras:
        uv = project(world.reshape(-1, 3), camera).reshape(world.shape[:3] + (2,))  # (F, H, 21, 2)
        uv = uv + rng.normal(0.0, NOISE_PX, uv.shape)
        width, height = camera.image_size
        inside = (uv[..., 0] >= 0) & (uv[..., 0] < width) & (uv[..., 1] >= 0) & (uv[..., 1] < height)
        local = camera.to_camera(world.reshape(-1, 3)).reshape(world.shape)  # (F, H, 21, 3)
        seen = (inside.mean(axis=2) >= MIN_INSIDE) & (local[..., 2].min(axis=2) > 0)  # (F, H)
        seen &= rng.random(seen.shape) >= DROP_RATE
        detection = np.cumsum(seen, axis=1) - 1  # (F, H): index among the frame's detections
        frame_idx, hand_idx = np.nonzero(seen)  # frame-major, as MediaPipe writes them
        n = frame_idx.size
        centred = local[frame_idx, hand_idx] - local[frame_idx, hand_idx].mean(axis=1, keepdims=True)  # (n, 21, 3)
        pixels = uv[frame_idx, hand_idx]  # (n, 21, 2)
        tables[camera.name] = conform(pd.DataFrame({
            "frame": np.repeat(frame_idx, N_LANDMARKS),
            "detection": np.repeat(detection[frame_idx, hand_idx], N_LANDMARKS),
            "landmark": np.tile(np.arange(N_LANDMARKS), n),
            "x": pixels[..., 0].ravel(), "y": pixels[..., 1].ravel(), "z": 0.0,
            "wx": centred[..., 0].ravel() / 1000.0, "wy": centred[..., 1].ravel() / 1000.0,
            "wz": centred[..., 2].ravel() / 1000.0,
            "handedness": np.repeat(sides[hand_idx], N_LANDMARKS),
            "handedness_score": np.repeat(rng.uniform(0.55, 0.99, n), N_LANDMARKS),
        }), "landmarks")
    truth = ground_truth_table(motion, rig)
    wanted = pd.MultiIndex.from_tuples(keys)
    truth = truth[pd.MultiIndex.from_arrays([truth["person"], truth["side"]]).isin(wanted)].reset_index(drop=True)
    return list(rig.cameras), tables, truth


def write_session(folder: Path, size: Size, seed: int = 0) -> int:
    """Write the synthetic session's landmarks and calibrations under `folder`; the landmark rows written."""
    from hands3d.io.calibration import write_opencv_yaml
    from hands3d.io.tables import write_table

    folder.mkdir(parents=True, exist_ok=True)
    cameras, tables, truth = synthetic_landmarks(size, seed)
    write_table(truth, folder / "ground_truth.parquet", "ground_truth")
    for camera in cameras:
        write_opencv_yaml(folder / f"{camera.name}.yaml", camera)
        write_table(tables[camera.name], folder / f"{camera.name}.parquet", "landmarks",
                    {"session": "bench", "camera": camera.name, "video_facts": {"frames": size.frames}})
    return sum(len(t) for t in tables.values())


def shipped_config() -> dict:
    return yaml.safe_load((REPO / "config" / "config.yaml").read_text())


def run_stage(stage: str, folder: Path) -> None:
    """One stage on the session in `folder`, as its rule's script runs it (this is the child process)."""
    from hands3d.io.calibration import load_cameras
    from hands3d.io.tables import empty_table, read_metadata, read_table, write_json, write_table

    names = sorted(p.stem for p in folder.glob("FC*.yaml"))
    cameras = load_cameras([(name, folder / f"{name}.yaml") for name in names])
    landmarks = {name: read_table(folder / f"{name}.parquet", "landmarks") for name in names}
    config = shipped_config()
    if stage == "associate_hands":
        from hands3d.association.body_tracks import associate_with_bodies
        from hands3d.association.params import AssociationParams
        from hands3d.association.persons import BodyIdentityParams

        bodies = {name: empty_table("bodies") for name in names}  # no bodies: the geometric association
        tracks = associate_with_bodies(landmarks, bodies, cameras, AssociationParams.from_dict(config["association"]),
                                       BodyIdentityParams.from_dict(config["body_identity"]))
        write_table(tracks, folder / "tracks.parquet", "tracks")
    elif stage == "triangulate_hands":
        from hands3d.reconstruction.params import SECTIONS, ReconstructionParams
        from hands3d.reconstruction.pipeline import reconstruct_session

        params = ReconstructionParams.from_sections({s: config[s] for s in SECTIONS})
        result = reconstruct_session(landmarks, read_table(folder / "tracks.parquet", "tracks"), cameras, params)
        write_table(result.hands3d, folder / "hands3d.parquet", "hands3d")
        write_table(result.raw, folder / "hands3d_raw.parquet", "hands3d")
        write_table(result.errors, folder / "reprojection_errors.parquet", "reprojection_errors")
    elif stage == "evaluate_session":
        from hands3d.evaluation.metrics import EvaluationParams, evaluate
        from hands3d.evaluation.summary import session_summary

        params = EvaluationParams.from_dict(config["evaluation"])
        frames = {name: read_metadata(folder / f"{name}.parquet")["video_facts"]["frames"] for name in names}
        hands3d = read_table(folder / "hands3d.parquet", "hands3d")
        raw = read_table(folder / "hands3d_raw.parquet", "hands3d")
        truth = read_table(folder / "ground_truth.parquet", "ground_truth")
        metrics = evaluate(hands3d, truth, cameras, match_threshold=params.match_threshold, landmarks=landmarks)
        raw_metrics = evaluate(raw, truth, cameras, match_threshold=params.match_threshold)
        summary = session_summary("bench", landmarks, frames, read_table(folder / "tracks.parquet", "tracks"),
                                  hands3d, metrics, raw, raw_metrics)
        write_json(summary, folder / "evaluation.json")
    else:
        raise ValueError(f"unknown stage {stage!r}; known: {STAGES}")


def peak_rss_kb() -> int:
    """This process' peak resident memory so far, kB: VmHWM of /proc/self/status (Linux).

    Not ru_maxrss: Linux carries the parent's high-water mark into a child's across fork and exec, so
    a child of this (large) benchmark process would report at least the parent's peak.
    """
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1])
    raise RuntimeError("no VmHWM in /proc/self/status: the benchmark needs Linux")


def measure(stage: str, folder: Path) -> tuple[float, float]:
    """(wall seconds, peak resident MB) of `stage` on `folder` in a fresh Python process."""
    cmd = [sys.executable, "-m", "hands3d.analysis.benchmark_memory", "--stage", stage, "--workdir", str(folder)]
    started = time.perf_counter()
    subprocess.run(cmd, check=True)
    wall = time.perf_counter() - started
    return wall, int((folder / f"{stage}.peak_kb").read_text()) / 1024.0


def fit_line(units: np.ndarray, peak_mb: np.ndarray) -> tuple[float, float]:
    """Least-squares (base MB, MB per unit) of peak_mb = base + per_unit x units; units, peak_mb: (N,)."""
    design = np.stack([np.ones_like(units, dtype=float), units.astype(float)], axis=1)  # (N, 2)
    (base, per_unit), *_ = np.linalg.lstsq(design, peak_mb.astype(float), rcond=None)
    return float(base), float(per_unit)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, nargs="+", default=[1500, 15000, 45000])
    parser.add_argument("--cameras", type=int, default=2)
    parser.add_argument("--hands", type=int, default=4)
    parser.add_argument("--extra", nargs="*", default=[], type=Size.parse,
                        help="further sizes as frames:cameras:hands (e.g. 15000:2:2 15000:3:4)")
    parser.add_argument("--stages", nargs="+", choices=STAGES, default=list(STAGES),
                        help="stages to measure, in workflow order (each needs the ones before it)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workdir", type=Path, help="scratch folder (default: a temporary one)")
    parser.add_argument("--output", type=Path, help="also write the table here (TSV)")
    parser.add_argument("--stage", choices=STAGES, help=argparse.SUPPRESS)  # the child process
    args = parser.parse_args(argv)
    if args.stage:
        run_stage(args.stage, args.workdir)
        (args.workdir / f"{args.stage}.peak_kb").write_text(str(peak_rss_kb()))
        return 0

    sizes = [Size(f, args.cameras, args.hands) for f in args.frames] + list(args.extra)
    with tempfile.TemporaryDirectory(dir=args.workdir) as scratch:
        rows = []
        for size in sizes:
            folder = Path(scratch) / f"{size.frames}x{size.cameras}x{size.hands}"
            n_rows = write_session(folder, size, args.seed)
            for stage in args.stages:
                wall, peak = measure(stage, folder)
                rows.append({"frames": size.frames, "cameras": size.cameras, "hands": size.hands,
                             "landmark_rows": n_rows, "stage": stage, "wall_s": round(wall, 1),
                             "peak_mb": round(peak)})
                print(f"{size.frames} frames x {size.cameras} cameras x {size.hands} hands ({n_rows} landmark "
                      f"rows): {stage} {wall:.1f} s, {peak:.0f} MB", flush=True)
    table = pd.DataFrame(rows)
    if args.output:
        table.to_csv(args.output, sep="\t", index=False)
    print()
    print(table.to_string(index=False))
    print()
    for stage, part in table.groupby("stage", sort=False):
        units = (part["frames"] * part["cameras"] * part["hands"]).to_numpy()
        base, per_unit = fit_line(units, part["peak_mb"].to_numpy())
        print(f"{stage}: peak_mb = {base:.0f} + {per_unit * 1000:.3f} x (frames x cameras x hands) / 1000")
    return 0


if __name__ == "__main__":
    sys.exit(main())
