"""One measurement of the crowdmocap benchmark, run in its own process.

The benchmark (``tests/benchmarks``) starts this script once per measurement and reads
the child's peak memory with ``os.wait4``; the script prints one JSON object on its
last stdout line with the times it measured inside the process.

usage:
  python scripts/bench_floor.py c3d-stream FILE      # the floor: stream every frame with c3d
  python scripts/bench_floor.py fromfile FILE        # the floor: numpy.fromfile of the file
  python scripts/bench_floor.py stages FILE OUT      # reconstruct --no-report in process,
                                                     # with each stage's time and peak RSS
  python scripts/bench_floor.py measure -- CMD...    # run CMD; print its wall time and peak RSS
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

PAGE = os.sysconf("SC_PAGE_SIZE")


def _self_peak_bytes() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def _patch_c3d_counts(c3d: Any) -> None:
    """Make the c3d package's point and analog counts Python ints.

    c3d 0.6 returns ``POINT:USED`` as a numpy ``uint16`` and computes the bytes per
    frame from it; under numpy 2 that product stays ``uint16`` and wraps past 65535, so
    a float file of more than 4095 points cannot be streamed (``buffer is smaller than
    requested size``). The streaming loop is otherwise unchanged.
    """
    reader = c3d.Reader
    for name in ("point_used", "analog_used"):
        original = getattr(reader, name, None)
        if isinstance(original, property) and original.fget is not None:
            getter = original.fget
            setattr(reader, name, property(lambda self, getter=getter: int(getter(self))))


def c3d_stream(path: str) -> dict[str, Any]:
    """Stream every frame of a C3D file with the ``c3d`` package (imports included)."""
    start = time.perf_counter()
    import warnings

    import c3d

    _patch_c3d_counts(c3d)
    imported = time.perf_counter()
    n_frames = 0
    with open(path, "rb") as handle, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        reader = c3d.Reader(handle)
        for _frame in reader.read_frames():
            n_frames += 1
    end = time.perf_counter()
    return {
        "seconds": end - start,
        "import_seconds": imported - start,
        "stream_seconds": end - imported,
        "n_frames": n_frames,
        "peak_rss_bytes": _self_peak_bytes(),
    }


def fromfile(path: str) -> dict[str, Any]:
    """Read the whole file with ``numpy.fromfile`` (imports included)."""
    start = time.perf_counter()
    import numpy as np

    imported = time.perf_counter()
    data = np.fromfile(path, dtype=np.uint8)
    end = time.perf_counter()
    return {
        "seconds": end - start,
        "import_seconds": imported - start,
        "read_seconds": end - imported,
        "n_bytes": int(data.size),
        "peak_rss_bytes": _self_peak_bytes(),
    }


class _Sampler:
    """Sample this process's resident memory every few milliseconds, per stage."""

    def __init__(self, interval_s: float = 0.005) -> None:
        self.interval_s = interval_s
        self.stage = "startup"
        self.peaks: dict[str, int] = {}
        self.cpu: dict[str, float] = {}
        self._cpu_start = time.process_time()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._statm = os.open("/proc/self/statm", os.O_RDONLY)

    def _rss(self) -> int:
        # pread: no shared file offset between the sampling and the main thread
        return int(os.pread(self._statm, 256, 0).split()[1]) * PAGE

    def _run(self) -> None:
        while not self._stop.is_set():
            self.note()
            time.sleep(self.interval_s)

    def note(self) -> None:
        rss = self._rss()
        if rss > self.peaks.get(self.stage, 0):
            self.peaks[self.stage] = rss

    def enter(self, stage: str) -> None:
        self.note()
        now = time.process_time()
        self.cpu[self.stage] = self.cpu.get(self.stage, 0.0) + now - self._cpu_start
        self._cpu_start = now
        self.stage = stage
        self.note()

    def __enter__(self) -> _Sampler:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.note()
        self._stop.set()
        self._thread.join()
        os.close(self._statm)


def _stages_by_hand(path: str, out: str, sampler: _Sampler) -> tuple[Any, dict[str, float], str]:
    """Run the stages of ``reconstruct`` one by one (when it fails: partial timings)."""
    import warnings

    from crowdmocap.io import read_capture
    from crowdmocap.pipeline import run_reconstruction, write_outputs

    timings: dict[str, float] = {}
    sampler.enter("read")
    start = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        capture = read_capture(path)
    timings["read"] = time.perf_counter() - start
    result = run_reconstruction(capture, on_stage=sampler.enter)
    timings.update(result.timings)
    sampler.enter("write")
    start = time.perf_counter()
    error = ""
    try:
        os.makedirs(out, exist_ok=True)
        write_outputs(result, Path(out), report=False)
    except Exception as exc:  # noqa: BLE001 - reported, the other stages still count
        error = f"write: {type(exc).__name__}: {exc}"
    timings["write"] = time.perf_counter() - start
    return result, timings, error


def stages(path: str, out: str) -> dict[str, Any]:
    """Reconstruct in this process (no report) and time every stage.

    When ``reconstruct`` fails, the stages are run one by one so that the time of
    those that work is still reported, with the error.
    """
    start = time.perf_counter()
    error = ""
    with _Sampler() as sampler:
        sampler.enter("import")
        from crowdmocap.pipeline import reconstruct

        imported = time.perf_counter()
        try:
            result = reconstruct(path, out, report=False, on_stage=sampler.enter)
            timings = {k: float(v) for k, v in result.timings.items()}
        except Exception as exc:  # noqa: BLE001 - measured again stage by stage
            error = f"reconstruct: {type(exc).__name__}: {exc}"
            result, timings, write_error = _stages_by_hand(path, out + "-by-hand", sampler)
            error = "; ".join(e for e in (error, write_error) if e)
        sampler.enter("done")
    end = time.perf_counter()
    capture = result.capture
    sub = result.labeling.info.get("timings") if isinstance(result.labeling.info, dict) else None
    return {
        "seconds": end - start,
        "import_seconds": imported - start,
        "timings": timings,
        "label_timings": {k: float(v) for k, v in sub.items()} if isinstance(sub, dict) else {},
        "stage_peak_rss_bytes": sampler.peaks,
        "stage_cpu_seconds": sampler.cpu,
        "peak_rss_bytes": _self_peak_bytes(),
        "n_frames": capture.n_frames,
        "n_points": capture.n_points,
        "n_fragments": capture.n_fragments,
        "n_samples": capture.n_samples,
        "n_participants": result.trajectories.n_participants,
        "error": error,
    }


def measure(command: list[str]) -> dict[str, Any]:
    """Run a command; return its wall time, exit status and peak RSS (``os.wait4``)."""
    start = time.perf_counter()
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    # read the pipes on threads so that a chatty child cannot block; then wait4 on it
    chunks: dict[str, bytes] = {}

    def drain(name: str, stream: Any) -> None:
        chunks[name] = stream.read()

    readers = [
        threading.Thread(target=drain, args=("stdout", process.stdout)),
        threading.Thread(target=drain, args=("stderr", process.stderr)),
    ]
    for reader in readers:
        reader.start()
    _, status, usage = os.wait4(process.pid, 0)
    wall = time.perf_counter() - start
    for reader in readers:
        reader.join()
    for stream in (process.stdout, process.stderr):
        if stream is not None:
            stream.close()
    process.returncode = os.waitstatus_to_exitcode(status)
    stdout, stderr = chunks.get("stdout", b""), chunks.get("stderr", b"")
    return {
        "seconds": wall,
        "returncode": process.returncode,
        "peak_rss_bytes": usage.ru_maxrss * 1024,
        "user_seconds": usage.ru_utime,
        "system_seconds": usage.ru_stime,
        "stdout": stdout.decode("utf-8", "replace")[-100_000:],
        "stderr": stderr.decode("utf-8", "replace")[-4000:],
    }


def main(argv: list[str]) -> int:
    if len(argv) >= 2 and argv[0] == "c3d-stream":
        result = c3d_stream(argv[1])
    elif len(argv) >= 2 and argv[0] == "fromfile":
        result = fromfile(argv[1])
    elif len(argv) >= 3 and argv[0] == "stages":
        result = stages(argv[1], argv[2])
    elif len(argv) >= 3 and argv[0] == "measure" and argv[1] == "--":
        result = measure(argv[2:])
    else:
        print(__doc__, file=sys.stderr)
        return 2
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
