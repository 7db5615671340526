"""Support of the crowdmocap benchmark: the trials, their cache, the measurements.

Trials are simulated at fixed seeds and written once into a cache folder,
``$CROWDMOCAP_BENCH_DIR`` (default ``<tmp>/crowdmocap-bench``), beside a JSON
description (the spec: size, seed, scene changes; the crowdmocap version); a trial is
simulated again when its description changes or with ``CROWDMOCAP_BENCH_REFRESH=1``
(after a change of the simulator: the full scene and the hash of the simulator's source
are recorded beside each trial and in the results). Each
measurement runs in its own process (``scripts/bench_floor.py``) and its peak memory
is read with ``os.wait4``. ``CROWDMOCAP_BENCH_QUICK=1`` selects a short subset.
Results accumulate in ``$CROWDMOCAP_BENCH_RESULTS`` (default ``docs/performance.json``).
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import json
import math
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[2]
FLOOR_SCRIPT = REPO / "scripts" / "bench_floor.py"
QUICK = os.environ.get("CROWDMOCAP_BENCH_QUICK", "") not in ("", "0")
MB = 1024 * 1024

#: Scene of the "about a third lost" trial: the paper's Markov loss, a = 1/3, 0.5 s.
LOST_SCENE = {"loss_model": "markov", "markov_a": 0.33, "markov_tau_s": 0.5}
#: Scene of the 100-person trial: a ring of 5.5 m radius filmed by 20 cameras.
BIG_SCENE = {"radius_m": 5.5, "n_cameras": 20, "camera_fov_deg": 120.0, "camera_height_m": 4.0}

#: Targets asserted this round (the acceptance of issue 6).
MAX_RATIO_TO_C3D_STREAM = 4.0
MAX_PEAK_OVER_FILE = 5.0
#: Allowance for the interpreter and libraries on a small file (scaling series).
PEAK_ALLOWANCE_BYTES = 200 * MB
#: The issue's own targets, recorded but not asserted this round.
GOAL_RATIO_TO_C3D_STREAM = 2.0
GOAL_PEAK_OVER_FILE = 2.0
#: Largest log-log slope of time against valid samples called linear.
MAX_SCALING_EXPONENT = 1.2


@dataclass(frozen=True)
class TrialSpec:
    """One simulated benchmark trial.

    ``headline`` trials carry the acceptance targets (time ratio, memory); ``series``
    trials make the scaling series (written with points reused for later fragments).
    """

    name: str
    n_participants: int
    duration_s: float
    seed: int
    reuse_points: bool = False
    scene: dict[str, Any] = field(default_factory=dict)
    headline: bool = False
    series: bool = False

    def options(self) -> Any:
        from crowdmocap.simulation import SceneOptions

        return SceneOptions(
            n_participants=self.n_participants,
            duration_s=self.duration_s,
            reuse_points=self.reuse_points,
            **self.scene,
        )

    def describe(self) -> dict[str, Any]:
        """What identifies the cached trial: the spec (with its scene changes), the version.

        The full scene (every default included) is recorded beside it, but a new option
        or a changed default of the simulator does not invalidate the cache: refresh it
        with ``CROWDMOCAP_BENCH_REFRESH=1``.
        """
        from crowdmocap import __version__

        return {"spec": asdict(self), "version": __version__}


def simulator_sha256() -> str:
    """Hash of the simulator's and the C3D writer's source (recorded beside a trial)."""
    import crowdmocap

    package = Path(crowdmocap.__file__).parent
    digest = hashlib.sha256()
    sources = [*sorted((package / "simulation").glob("*.py")), package / "io" / "c3d_writer.py"]
    for source in sources:
        if source.is_file():
            digest.update(source.name.encode())
            digest.update(source.read_bytes())
    return digest.hexdigest()


FULL_SPECS = (
    TrialSpec("16x60", 16, 60.0, 1660, headline=True),
    TrialSpec("28x60-lost", 28, 60.0, 2860, scene=LOST_SCENE, headline=True),
    TrialSpec("28x60-reuse", 28, 60.0, 2861, reuse_points=True, series=True),
    TrialSpec("28x150-reuse", 28, 150.0, 28150, reuse_points=True, series=True),
    TrialSpec("28x300-reuse", 28, 300.0, 28300, reuse_points=True, series=True),
    TrialSpec("28x600-reuse", 28, 600.0, 28600, reuse_points=True, series=True),
    TrialSpec("100x120-reuse", 100, 120.0, 100120, True, BIG_SCENE, series=True),
)
QUICK_SPECS = (
    TrialSpec("16x20", 16, 20.0, 1620, headline=True),
    TrialSpec("28x20-lost", 28, 20.0, 2820, scene=LOST_SCENE, headline=True),
    TrialSpec("28x10-reuse", 28, 10.0, 2810, reuse_points=True, series=True),
    TrialSpec("28x20-reuse", 28, 20.0, 2821, reuse_points=True, series=True),
    TrialSpec("28x40-reuse", 28, 40.0, 2840, reuse_points=True, series=True),
)
SPECS = QUICK_SPECS if QUICK else FULL_SPECS
ROUNDS = 1 if QUICK else 3
SERIES_ROUNDS = 1


def bench_dir() -> Path:
    """The cache folder of the simulated trials."""
    env = os.environ.get("CROWDMOCAP_BENCH_DIR")
    folder = Path(env) if env else Path(tempfile.gettempdir()) / "crowdmocap-bench"
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def results_path() -> Path:
    """Where the results JSON goes."""
    env = os.environ.get("CROWDMOCAP_BENCH_RESULTS")
    if env:
        return Path(env)
    return bench_dir() / "results-quick.json" if QUICK else REPO / "docs" / "performance.json"


def missing_pipeline() -> str | None:
    """Why the benchmark cannot run yet, or None when the pipeline is importable."""
    needed = {
        "crowdmocap.simulation": ("simulate_trial", "SceneOptions"),
        "crowdmocap.io": ("read_capture", "write_c3d", "write_trajectories_csv"),
        "crowdmocap.geometry": ("align_capture",),
        "crowdmocap.labeling": ("label_capture",),
        "crowdmocap.reconstruction": ("estimate_trajectories_with_report",),
    }
    for module, names in needed.items():
        try:
            loaded = importlib.import_module(module)
        except ImportError as exc:
            return f"{module} is not importable yet ({exc})"
        for name in names:
            if not hasattr(loaded, name):
                return f"{module}.{name} does not exist yet"
    return None


def trial_path(spec: TrialSpec) -> Path:
    """The cached C3D of a trial, simulated and written when absent or outdated."""
    folder = bench_dir()
    path = folder / f"{spec.name}-s{spec.seed}.c3d"
    meta_path = path.with_suffix(".json")
    description = spec.describe()
    refresh = os.environ.get("CROWDMOCAP_BENCH_REFRESH", "") not in ("", "0")
    if path.is_file() and meta_path.is_file() and not refresh:
        with contextlib.suppress(ValueError):
            meta = json.loads(meta_path.read_text())
            if meta.get("description") == json.loads(json.dumps(description)):
                return path
    from crowdmocap.io import write_c3d
    from crowdmocap.simulation import simulate_trial

    start = time.perf_counter()
    trial = simulate_trial(spec.options(), rng=np.random.default_rng(spec.seed), seed=spec.seed)
    simulated = time.perf_counter() - start
    partial = path.with_suffix(".partial.c3d")
    write_c3d(partial, trial.capture, units="mm")
    os.replace(partial, path)
    capture = trial.capture
    meta = {
        "description": description,
        "scene": spec.options().to_dict(),
        "simulator_sha256": simulator_sha256(),
        "simulate_seconds": simulated,
        "n_frames": capture.n_frames,
        "n_points": capture.n_points,
        "n_fragments": capture.n_fragments,
        "n_samples": capture.n_samples,
        "loss_share": trial.loss_share,
        "file_bytes": path.stat().st_size,
    }
    meta_path.write_text(json.dumps(meta, indent=1, default=str) + "\n")
    return path


def trial_meta(spec: TrialSpec) -> dict[str, Any]:
    """The description written beside a cached trial."""
    return dict(json.loads(trial_path(spec).with_suffix(".json").read_text()))


def run_measured(command: list[str]) -> dict[str, Any]:
    """Run a command in a child process: wall time, exit status, peak RSS, output.

    The command is started by a small intermediate process (``bench_floor.py
    measure``): on Linux a child's ``ru_maxrss`` starts from its parent's resident size
    at fork, so a child of the (large) pytest process would report at least that.
    """
    completed = subprocess.run(
        [sys.executable, str(FLOOR_SCRIPT), "measure", "--", *command],
        capture_output=True,
        text=True,
        check=False,
    )
    if completed.returncode != 0:
        raise RuntimeError(f"bench_floor.py measure failed: {completed.stderr[-1500:]}")
    return dict(json.loads(completed.stdout.strip().splitlines()[-1]))


def _cpu(measured: dict[str, Any]) -> float:
    return float(measured["user_seconds"] + measured["system_seconds"])


def run_floor_child(mode: str, *args: str) -> dict[str, Any]:
    """Run ``scripts/bench_floor.py MODE ARGS`` and merge its own report in."""
    outer = run_measured([sys.executable, str(FLOOR_SCRIPT), mode, *args])
    if outer["returncode"] != 0:
        raise RuntimeError(
            f"bench_floor.py {mode} failed ({outer['returncode']}): {outer['stderr'][-1500:]}"
        )
    inner = json.loads(outer["stdout"].strip().splitlines()[-1])
    inner["process_seconds"] = outer["seconds"]
    inner["process_peak_rss_bytes"] = outer["peak_rss_bytes"]
    inner["process_cpu_seconds"] = _cpu(outer)
    return dict(inner)


def reconstruct_command(path: Path, out: Path) -> list[str]:
    """The user's command: ``crowdmocap reconstruct FILE --out DIR --no-report -q``."""
    script = Path(sys.executable).with_name("crowdmocap")
    head = [str(script)] if script.is_file() else [sys.executable, "-m", "crowdmocap.cli"]
    return [*head, "reconstruct", str(path), "--out", str(out), "--no-report", "-q"]


def warm_cache(path: Path) -> None:
    """Read the file once so that every measurement starts from the page cache."""
    np.fromfile(path, dtype=np.uint8)


def machine() -> dict[str, Any]:
    """Where and when the benchmark ran."""
    cpu = platform.processor()
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    memory = 0
    with contextlib.suppress(OSError, ValueError, IndexError):
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal"):
                memory = int(line.split()[1]) * 1024
    from crowdmocap import __version__

    return {
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "platform": platform.platform(),
        "cpu": cpu,
        "cpu_count": os.cpu_count(),
        "memory_bytes": memory,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "crowdmocap": __version__,
        "quick": QUICK,
    }


class Results:
    """Measurements, saved to JSON after each trial.

    The trials of an earlier run in the same file are kept unless measured again
    (each trial records when it was measured), so a run of a few trials (``-k``)
    updates the table without losing the others.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self.trials: dict[str, dict[str, Any]] = {}
        self.scaling: dict[str, Any] = {}
        with contextlib.suppress(OSError, ValueError, AttributeError):
            earlier = json.loads(path.read_text())
            names = {spec.name for spec in SPECS}
            self.trials = {k: v for k, v in earlier["trials"].items() if k in names}
            self.scaling = dict(earlier.get("scaling") or {})

    def save(self) -> None:
        content = {
            "machine": machine(),
            "targets": {
                "max_ratio_to_c3d_stream": MAX_RATIO_TO_C3D_STREAM,
                "max_peak_over_file": MAX_PEAK_OVER_FILE,
                "goal_ratio_to_c3d_stream": GOAL_RATIO_TO_C3D_STREAM,
                "goal_peak_over_file": GOAL_PEAK_OVER_FILE,
                "max_scaling_exponent": MAX_SCALING_EXPONENT,
            },
            "trials": {s.name: self.trials[s.name] for s in SPECS if s.name in self.trials},
            "scaling": self.scaling,
        }
        self.path.parent.mkdir(parents=True, exist_ok=True)
        partial = self.path.with_suffix(".partial")
        partial.write_text(json.dumps(content, indent=1) + "\n")
        os.replace(partial, self.path)


def measure_trial(spec: TrialSpec, path: Path, work: Path, benchmark: Any) -> dict[str, Any]:
    """Measure a trial: the floors, each stage, and the whole command (alternated).

    The whole command is timed by ``benchmark`` (pytest-benchmark, pedantic mode);
    before each of its rounds the c3d streaming floor is measured, so the two
    alternate in the same run.
    """
    warm_cache(path)
    file_bytes = path.stat().st_size
    floors: list[dict[str, Any]] = []
    commands: list[dict[str, Any]] = []
    command_out = work / "command-out"

    def before_round() -> None:
        shutil.rmtree(command_out, ignore_errors=True)
        floors.append(run_floor_child("c3d-stream", str(path)))

    def command() -> None:
        commands.append(run_measured(reconstruct_command(path, command_out)))

    rounds = SERIES_ROUNDS if spec.series else ROUNDS
    benchmark.pedantic(command, setup=before_round, rounds=rounds, iterations=1)
    shutil.rmtree(command_out, ignore_errors=True)

    fromfile = run_floor_child("fromfile", str(path))
    out = work / "stages-out"
    shutil.rmtree(out, ignore_errors=True)
    stages = run_floor_child("stages", str(path), str(out))
    shutil.rmtree(out, ignore_errors=True)
    shutil.rmtree(f"{out}-by-hand", ignore_errors=True)

    failed = [c for c in commands if c["returncode"] != 0]
    command_seconds = statistics.median(c["seconds"] for c in commands)
    floor_seconds = statistics.median(f["seconds"] for f in floors)
    command_peak = max(c["peak_rss_bytes"] for c in commands)
    meta = trial_meta(spec)
    result = {
        "spec": asdict(spec),
        "file_bytes": file_bytes,
        "loss_share": meta.get("loss_share"),
        "simulator_sha256": meta.get("simulator_sha256"),
        "simulator_changed_since": meta.get("simulator_sha256") != simulator_sha256(),
        "n_frames": stages["n_frames"],
        "n_points": stages["n_points"],
        "n_fragments": stages["n_fragments"],
        "n_samples": stages["n_samples"],
        "n_participants_found": stages["n_participants"],
        "stage_seconds": stages["timings"],
        "stages_error": stages.get("error", ""),
        "label_stage_seconds": stages["label_timings"],
        "stage_peak_rss_bytes": stages["stage_peak_rss_bytes"],
        "stage_cpu_seconds": stages.get("stage_cpu_seconds", {}),
        "import_seconds": stages["import_seconds"],
        "stages_process_seconds": stages["process_seconds"],
        "stages_peak_rss_bytes": stages["process_peak_rss_bytes"],
        "pipeline_seconds": float(sum(stages["timings"].values())),
        "command_seconds": command_seconds,
        "command_seconds_all": [c["seconds"] for c in commands],
        "command_peak_rss_bytes": command_peak,
        "command_cpu_seconds": statistics.median(_cpu(c) for c in commands),
        "command_failures": [c["stderr"][-500:] for c in failed],
        "c3d_stream_seconds": floor_seconds,
        "c3d_stream_seconds_all": [f["seconds"] for f in floors],
        "c3d_stream_only_seconds": statistics.median(f["stream_seconds"] for f in floors),
        "c3d_stream_process_seconds": statistics.median(f["process_seconds"] for f in floors),
        "c3d_stream_peak_rss_bytes": max(f["process_peak_rss_bytes"] for f in floors),
        "c3d_stream_cpu_seconds": statistics.median(f["process_cpu_seconds"] for f in floors),
        "fromfile_seconds": fromfile["seconds"],
        "fromfile_read_seconds": fromfile["read_seconds"],
        "fromfile_peak_rss_bytes": fromfile["process_peak_rss_bytes"],
        "ratio_to_c3d_stream": command_seconds / floor_seconds,
        "ratio_to_c3d_stream_process": command_seconds
        / statistics.median(f["process_seconds"] for f in floors),
        "ratio_cpu_to_c3d_stream": statistics.median(_cpu(c) for c in commands)
        / statistics.median(f["process_cpu_seconds"] for f in floors),
        "peak_over_file": command_peak / file_bytes,
        "rounds": rounds,
        "measured_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    benchmark.extra_info.update(
        {k: v for k, v in result.items() if not isinstance(v, dict | list)}
    )
    return result


def check_targets(spec: TrialSpec, result: dict[str, Any]) -> list[str]:
    """The targets a trial misses (empty when it meets them all)."""
    problems = []
    if result["stages_error"]:
        problems.append(f"in process: {result['stages_error']}")
    if result["command_failures"]:
        problems.append(f"reconstruct failed: {result['command_failures'][0]}")
    file_bytes = result["file_bytes"]
    peak = result["command_peak_rss_bytes"]
    if spec.headline:
        ratio = result["ratio_to_c3d_stream"]
        if ratio > MAX_RATIO_TO_C3D_STREAM:
            problems.append(
                f"reconstruct took {ratio:.2f} x the c3d stream "
                f"(target <= {MAX_RATIO_TO_C3D_STREAM})"
            )
        if peak > MAX_PEAK_OVER_FILE * file_bytes:
            problems.append(
                f"peak memory {peak / MB:.0f} MB is {peak / file_bytes:.2f} x the file "
                f"({file_bytes / MB:.0f} MB; target <= {MAX_PEAK_OVER_FILE} x)"
            )
    elif peak > MAX_PEAK_OVER_FILE * file_bytes + PEAK_ALLOWANCE_BYTES:
        problems.append(
            f"peak memory {peak / MB:.0f} MB exceeds {MAX_PEAK_OVER_FILE} x the file "
            f"({file_bytes / MB:.0f} MB) + {PEAK_ALLOWANCE_BYTES / MB:.0f} MB"
        )
    result["goal_ratio_met"] = result["ratio_to_c3d_stream"] <= GOAL_RATIO_TO_C3D_STREAM
    result["goal_peak_met"] = peak <= GOAL_PEAK_OVER_FILE * file_bytes + PEAK_ALLOWANCE_BYTES
    return problems


def scaling_exponent(samples: list[float], seconds: list[float]) -> float:
    """Least-squares slope of log(seconds) against log(samples)."""
    x = np.log(np.asarray(samples, dtype=float))
    y = np.log(np.maximum(np.asarray(seconds, dtype=float), 1e-6))
    if x.size < 2 or math.isclose(float(x.max()), float(x.min())):
        return float("nan")
    slope, _ = np.polyfit(x, y, 1)
    return float(slope)


def scaling(results: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Exponents of the pipeline's time (and each sizeable stage's) in valid samples.

    The exponents are fitted on CPU time, which other work on the machine disturbs
    less than wall-clock time; the wall-clock exponent is reported beside.
    """
    series = sorted(
        (r for r in results.values() if r["spec"]["series"]), key=lambda r: r["n_samples"]
    )
    samples = [float(r["n_samples"]) for r in series]

    def cpu(r: dict[str, Any], stage: str | None = None) -> float:
        table = r.get("stage_cpu_seconds") or r["stage_seconds"]
        if stage is not None:
            return float(table.get(stage, 0.0))
        return float(sum(table.get(s, 0.0) for s in r["stage_seconds"]))

    pipeline_cpu = [cpu(r) for r in series]
    out: dict[str, Any] = {
        "trials": [r["spec"]["name"] for r in series],
        "n_samples": samples,
        "pipeline_seconds": [r["pipeline_seconds"] for r in series],
        "pipeline_cpu_seconds": pipeline_cpu,
        "command_seconds": [r["command_seconds"] for r in series],
        "microseconds_per_sample": [
            1e6 * t / s for t, s in zip(pipeline_cpu, samples, strict=True)
        ],
        "pipeline_exponent": scaling_exponent(samples, pipeline_cpu),
        "pipeline_wall_exponent": scaling_exponent(
            samples, [r["pipeline_seconds"] for r in series]
        ),
        "command_exponent": scaling_exponent(samples, [r["command_seconds"] for r in series]),
        "stage_exponents": {},
    }
    if series:
        total = sum(pipeline_cpu)
        for stage in series[-1]["stage_seconds"]:
            times = [cpu(r, stage) for r in series]
            if sum(times) >= 0.1 * total:  # only the stages that matter
                out["stage_exponents"][stage] = scaling_exponent(samples, times)
    return out
